"""Controllers as plug-ins: one module per law, one registry.

A controller is a module with (see pd.py, the smallest):
    ID, NAME, TITLE    its CTRL_TYPE value, its short name, a line for reports
    equations          in its docstring
    GAINS              the names of its gain block, one per subsystem, packed by pack()
    MEMORY             the names of its memory slots per subsystem (integrators, adaptive gains)
    ANCHOR             the memory slot that a new reference in flight clears (or None)
    PHYSICAL           True if step() returns the physical input (a torque), else v = q u
    SIGMA, AUX         what its sliding variable and its auxiliary output are (or None);
                       SIGMA_UNIT {"z": unit, "angle": unit} of the sliding variable (figures)
    PARAMS             its per-subsystem parameter declarations (fc.param_decl)
    GLOBAL_PARAMS      its other parameter declarations
    SUBSYSTEM_LAWS     {subsystem: law module} where another law flies a subsystem (HINF: z by PD)
    CONFIG             its sections in the gain files (configs/gains/*.yaml)
    PLOT               its line style in the figures
    pack(p, sub, q)    its gain block for subsystem sub from the parameter values p (a mapping
                       name -> value) and the input gain q; ValueError for unusable values
    linear(p, sub, q)  optional: the normalised PD gains (k1, k2) of its linear part, for the
                       pre-arm check of (34) (fc/gaincheck.py); default its subsystem's K1, K2
    band(p, sub, q, h) optional: the band its sliding variable settles in (report checks)
    open_constants(p)  rows (what, value) for the report's table of choices the paper leaves open
    step(g, m, e, ed, ff, h, ea)
                       the kernel, a pure function: g its gains (a tuple of MAX_GAINS, its
                       GAINS first), m its memory (a tuple of MAX_MEMORY, its MEMORY first), the
                       error e, e', the feed-forward ff, the step h and the three attitude
                       errors ea; returns (v, continuous part of v, sliding variable, auxiliary
                       output, the memory after the step: m with its own slots replaced)

Adding a controller: write the module here and add it to LAWS below; or, from outside the
source tree, name its module in the environment variable QUAD_LAWS (comma separated) and it
is registered when this package is imported. Parameters, gain packing, telemetry, the
in-process runner, the report and the figures all read this registry.
"""
from __future__ import annotations

import importlib

from ..common.jit import kernel, plugin_modules
from ..param_decl import SUBSYSTEMS
from . import asmc, dsmc, hinf, ismc, pd
from .base import MAX_GAINS, MAX_MEMORY

LAWS = [pd, dsmc, ismc, asmc, hinf]                      # the registration: one line each
LAWS += [importlib.import_module(m) for m in plugin_modules("QUAD_LAWS")]
MAX_LAWS = 8                                             # the dispatch below has 8 slots

_REQUIRED = ("ID", "NAME", "TITLE", "GAINS", "MEMORY", "ANCHOR", "PHYSICAL", "SIGMA", "AUX", "PARAMS",
             "GLOBAL_PARAMS", "SUBSYSTEM_LAWS", "CONFIG", "PLOT", "pack", "open_constants", "step")


def _check(laws):
    if len(laws) > MAX_LAWS:
        raise ImportError(f"fc.laws: {len(laws)} controllers registered, the dispatch holds "
                          f"{MAX_LAWS} (raise MAX_LAWS and add slots to law_step)")
    by_id, by_name = {}, {}
    for L in laws:
        missing = [a for a in _REQUIRED if not hasattr(L, a)]
        if missing:
            raise ImportError(f"controller module {L.__name__} lacks {', '.join(missing)} (see fc/laws/__init__.py)")
        if not isinstance(L.ID, int) or L.ID < 0 or L.ID in by_id:
            raise ImportError(f"controller {L.NAME}: ID {L.ID!r} must be a new whole number >= 0")
        if L.NAME in by_name or not L.NAME.isidentifier():
            raise ImportError(f"controller {L.NAME!r}: the name must be new and one word")
        if len(L.GAINS) > MAX_GAINS or len(L.MEMORY) > MAX_MEMORY:
            raise ImportError(f"controller {L.NAME}: at most {MAX_GAINS} gains and {MAX_MEMORY} "
                              "memory slots (fc/laws/base.py)")
        if L.ANCHOR is not None and L.ANCHOR not in L.MEMORY:
            raise ImportError(f"controller {L.NAME}: ANCHOR {L.ANCHOR!r} is not one of its MEMORY")
        by_id[L.ID], by_name[L.NAME] = L, L
    return by_id, by_name


BY_ID, BY_NAME = _check(LAWS)
NAMES = {L.ID: L.NAME for L in LAWS}
IDS = {L.NAME: L.ID for L in LAWS}

# the layout of one subsystem's block in the controller constants G and memory M (fc/control.py)
B_KIND, B_PHYSICAL, B_GAINS = 0, 1, 2
G_BLOCK = B_GAINS + MAX_GAINS
M_BLOCK = MAX_MEMORY


def law_for(ctrl: int, sub: str):
    """The law module that flies subsystem sub under controller ctrl."""
    if ctrl not in BY_ID:
        raise ValueError(f"unknown controller {ctrl} (known: {', '.join(f'{k} {v}' for k, v in NAMES.items())})")
    c = BY_ID[ctrl]
    return c.SUBSYSTEM_LAWS.get(sub, c)


def laws_of(ctrl: int) -> list:
    """The law modules a controller uses, its own first."""
    c = BY_ID[ctrl]
    return [c] + [L for L in dict.fromkeys(c.SUBSYSTEM_LAWS.values()) if L is not c]


def pack_block(ctrl: int, sub: str, p, q: float) -> tuple:
    """(kind, physical, gains...) of subsystem sub, padded to G_BLOCK."""
    L = law_for(ctrl, sub)
    g = tuple(float(x) for x in L.pack(p, sub, q))
    if len(g) != len(L.GAINS):
        raise ValueError(f"{L.NAME}.pack gave {len(g)} gains for {len(L.GAINS)} names")
    return (float(L.ID), 1.0 if L.PHYSICAL else 0.0, *g) + (0.0,) * (G_BLOCK - B_GAINS - len(g))


def subsystem_params() -> list:
    return [p for L in LAWS for p in L.PARAMS]


def global_params() -> list:
    return [p for L in LAWS for p in L.GLOBAL_PARAMS]


def anchor(kind: float):
    """Index in a memory block of the slot that a new reference clears, or None."""
    L = BY_ID[int(kind)]
    return None if L.ANCHOR is None else L.MEMORY.index(L.ANCHOR)


_SLOTS = (LAWS + [LAWS[0]] * MAX_LAWS)[:MAX_LAWS]
L0, L1, L2, L3, L4, L5, L6, L7 = _SLOTS         # module globals: numba folds them into law_step


@kernel(inline=True)
def law_step(kind, G, o, M, m, e, ed, ff, h, ea):
    """The law of the block's kind on its gains G[o:] and memory M[m:] (written back):
    (v, continuous part, sliding variable, auxiliary output)."""
    g = (G[o], G[o + 1], G[o + 2], G[o + 3], G[o + 4], G[o + 5], G[o + 6], G[o + 7])
    mem = (M[m], M[m + 1], M[m + 2], M[m + 3], M[m + 4], M[m + 5])
    if kind == L0.ID:
        v, vc, s, a, mem = L0.step(g, mem, e, ed, ff, h, ea)
    elif kind == L1.ID:
        v, vc, s, a, mem = L1.step(g, mem, e, ed, ff, h, ea)
    elif kind == L2.ID:
        v, vc, s, a, mem = L2.step(g, mem, e, ed, ff, h, ea)
    elif kind == L3.ID:
        v, vc, s, a, mem = L3.step(g, mem, e, ed, ff, h, ea)
    elif kind == L4.ID:
        v, vc, s, a, mem = L4.step(g, mem, e, ed, ff, h, ea)
    elif kind == L5.ID:
        v, vc, s, a, mem = L5.step(g, mem, e, ed, ff, h, ea)
    elif kind == L6.ID:
        v, vc, s, a, mem = L6.step(g, mem, e, ed, ff, h, ea)
    else:
        v, vc, s, a, mem = L7.step(g, mem, e, ed, ff, h, ea)
    M[m], M[m + 1], M[m + 2], M[m + 3], M[m + 4], M[m + 5] = mem
    return v, vc, s, a


__all__ = ["LAWS", "BY_ID", "BY_NAME", "NAMES", "IDS", "SUBSYSTEMS", "law_for", "laws_of", "law_step"]
