"""A sixth controller, written as a user would, outside the source tree: a PD law with gains of its
own (TOY_KP, TOY_KD per subsystem) and the r'' feed-forward on the angles. Registered by naming
this module in QUAD_LAWS; with the defaults equal to Table 2's it is the PD law, step for step.

    v = -kp e - kd e' + ff
"""
from fc.common.jit import kernel
from fc.laws.base import NAN
from fc.param_decl import Spec, name, per_subsystem

ID = 5
NAME = "TOY"
TITLE = "toy PD law (a plug-in from the test tree)"
GAINS = ("kp", "kd", "use_ff")
MEMORY = ()
ANCHOR = None
PHYSICAL = False
SIGMA = None
AUX = None
PARAMS = tuple(per_subsystem([Spec("TOY_KP", 11.0762, 0.0, 1e4, "1/s^2", "toy law: gain on e"),
                              Spec("TOY_KD", 7.9104, 0.0, 1e4, "1/s", "toy law: gain on e'")]))
GLOBAL_PARAMS = ()
SUBSYSTEM_LAWS = {}
CONFIG = {"toy": {"kp": "TOY_KP", "kd": "TOY_KD"}}
PLOT = {"ls": "--", "color": "tab:purple"}


def pack(p, sub, q):
    return (p[name(sub, "TOY_KP")], p[name(sub, "TOY_KD")], 0.0 if sub == "z" else 1.0)


def open_constants(p):
    return [("Toy law", "v = -kp e - kd e' + ff")]


@kernel
def step(g, m, e, ed, ff, h, ea):
    v = -g[0] * e - g[1] * ed + (ff if g[2] != 0.0 else 0.0)
    return v, v, NAN, NAN, m
