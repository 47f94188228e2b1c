"""How a controller is drawn: its plug-in's PLOT style (fc/laws), or one of a cycle of colours."""
from __future__ import annotations

from fc import laws

_CYCLE = ("tab:purple", "tab:brown", "tab:pink", "tab:olive", "tab:cyan", "tab:gray")


def sty(c, **over):
    """Line style of a controller (its plug-in's PLOT, fc/laws), with overrides."""
    L = laws.BY_NAME.get(c)
    d = dict(L.PLOT) if L is not None else {"ls": "-", "color": _CYCLE[hash(c) % len(_CYCLE)]}
    d.update(over)
    return d
