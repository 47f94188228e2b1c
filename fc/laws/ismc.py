"""ISMC, integral sliding mode, eqs. (54)-(62), in the normalised input v = q u:

    v  = v1 + v2,   v1 = -k1 e - k2 e'                                         (61)
    s  = G (x - x(t0) - integral [e', v1] dt),   x = (e, e'),  G = [G1, G2]       (55)
    v2 = -amp sign(s)                                                          (56)

(56) is printed dimensionally loose (G is 1 x 2 since s is scalar). Two readings, chosen by
the parameter ISMC_FORM:
  0 (default) literal: with T = [N_B, B]^T, calB = T B = [0, q^2],
      u2 = -calB^T G^T rho sign(s), rho = R / (G G^T)   ->   amp = q^3 G2 R / (G G^T)
  1 textbook: u2 = -(G B)^-1 rho sign(s)                 ->   amp = R / (G G^T G2)
x(t0) is the error state at the first step of a reference; a new reference in flight restarts
the surface there (ANCHOR), the other memories are kept so that the input stays continuous.
"""
from __future__ import annotations

from ..common.jit import kernel
from ..param_decl import INT32, Param, Spec, inertia, input_gain, name, per_subsystem
from .base import NAN, sign

ID = 2
NAME = "ISMC"
TITLE = "integral sliding mode (eqs. 54-62)"
GAINS = ("k1", "k2", "g1", "g2", "amp")
MEMORY = ("z1", "z2", "e0", "ed0", "started")
ANCHOR = "started"
PHYSICAL = False
SIGMA = "s = G (x - x0 - integral [e', v1] dt) (eq. 55)"
SIGMA_UNIT = {"z": "m", "angle": "rad"}         # G2 taken in s
AUX = None
PARAMS = tuple(per_subsystem([
    Spec("R", {"z": 2.0, "phi": 1.0, "theta": 1.0, "psi": 2.0}, 0.0, 1e5, "", "ISMC gain R (eq. 56)"),
    Spec("G1", 0.1, -1e3, 1e3, "", "ISMC surface weight G[0] (eq. 55)"),
    Spec("G2", 0.1, -1e3, 1e3, "", "ISMC surface weight G[1] (eq. 55)")]))
GLOBAL_PARAMS = (Param("ISMC_FORM", INT32, 0, 0, 1, "",
                       "ISMC switching law: 0 literal eq. (56), 1 textbook -(G B)^-1 rho sign(s)"),)
SUBSYSTEM_LAWS = {}
CONFIG = {"R": "R", "G": ("G1", "G2")}
PLOT = {"ls": ":", "color": "tab:green", "lw": 1.6}


def amplitude(G, R, q, form):
    """The switching amplitude of v2, eq. (56) in the reading `form` (see above)."""
    gg = G[0] * G[0] + G[1] * G[1]
    if gg <= 0:
        raise ValueError("ISMC: G must not be zero")
    if form == 0:
        return q ** 3 * G[1] * R / gg
    if G[1] == 0:
        raise ValueError("ISMC textbook form needs G2 != 0")
    return R / (gg * G[1])


def _g(p, sub):
    return (p[name(sub, "G1")], p[name(sub, "G2")])


def pack(p, sub, q):
    G = _g(p, sub)
    return (p[name(sub, "K1")], p[name(sub, "K2")], G[0], G[1],
            amplitude(G, p[name(sub, "R")], q, p["ISMC_FORM"]))


def physical_amplitude(p, sub):
    """|u2| in N (altitude: times M) or N m (angles: times J), from the parameter values p."""
    amp = abs(amplitude(_g(p, sub), p[name(sub, "R")], input_gain(p, sub), p["ISMC_FORM"]))
    return amp * (p["VEH_MASS"] if sub == "z" else inertia(p, sub))


def band(p, sub, q, h):
    """Half-width of the band s settles in at step h: about |G2| amp h per step, times 3."""
    amp = amplitude(_g(p, sub), p[name(sub, "R")], q, p["ISMC_FORM"])
    return 3.0 * abs(p[name(sub, "G2")]) * amp * h


def open_constants(p):
    return [("ISMC switching law (56)", "literal: u2 = -calB^T G^T rho sign(s)" if int(p["ISMC_FORM"]) == 0
             else "textbook: u2 = -(G B)^-1 rho sign(s)"),
            ("ISMC x(t0)", "the error state at the mission start")]


@kernel
def step(g, m, e, ed, ff, h, ea):
    """(v1 + v2, v1, s, NaN, memory): the integrals z1, z2, x(t0) = (e0, ed0), started."""
    k1, k2, g1, g2, amp = g[0], g[1], g[2], g[3], g[4]
    if m[4] == 0.0:                # x(t0): the surface starts at the present error
        z1, z2, e0, ed0 = 0.0, 0.0, e, ed
    else:
        z1, z2, e0, ed0 = m[0], m[1], m[2], m[3]
    v1 = -k1 * e - k2 * ed
    s = g1 * (e - e0 - z1) + g2 * (ed - ed0 - z2)
    v2 = -amp * sign(s)
    return v1 + v2, v1, s, NAN, (z1 + h * ed, z2 + h * v1, e0, ed0, 1.0) + m[5:]
