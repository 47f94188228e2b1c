"""PD, eqs. (10), (15), (20): the nominal law of every subsystem.

On the normalised double integrator e'' = v + zeta (v = q u, q = 1 for z, 1 / J for the angles):

    v = -k1 e - k2 e' + ff

with the feed-forward ff = r'' of the attitude reference for the angles (eqs. 15, 20) and none
for the altitude (eq. 7). k1, k2 are the LMI-designed gains of Table 2 (Proposition 2), the
parameters <SUB>_K1, <SUB>_K2 that PD, DSMC and ISMC share (declared with the core table).
"""
from __future__ import annotations

from ..common.jit import kernel
from ..param_decl import name
from .base import NAN

ID = 0
NAME = "PD"
TITLE = "PD (eqs. 10, 15, 20)"
GAINS = ("k1", "k2", "use_ff")
MEMORY = ()
ANCHOR = None            # no memory that a new reference restarts
PHYSICAL = False         # v is the normalised input; the physical one is v / q
SIGMA = None             # no sliding variable
AUX = None               # no auxiliary output
PARAMS = ()              # k1, k2 are core parameters (fc/param_table.py)
GLOBAL_PARAMS = ()
SUBSYSTEM_LAWS = {}
CONFIG = {}
PLOT = {"ls": "-", "color": "tab:blue"}


def pack(p, sub, q):
    """The gain block of subsystem sub from the parameter values p."""
    return (p[name(sub, "K1")], p[name(sub, "K2")], 0.0 if sub == "z" else 1.0)


def open_constants(p):
    return []


@kernel
def step(g, m, e, ed, ff, h, ea):
    """(v, v, NaN, NaN, m): no switching part, no sliding variable, no memory."""
    v = -g[0] * e - g[1] * ed + (ff if g[2] != 0.0 else 0.0)
    return v, v, NAN, NAN, m
