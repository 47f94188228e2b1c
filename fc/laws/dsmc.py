"""DSMC, dynamic sliding mode, eqs. (27)-(28) with (50)-(53), in the normalised input w = q u:

    sigma = k1 e + k2 e' + w                                  (27)
    w'    = -(k1 e' + k2 w + rho sign(sigma)),    w(0) = 0    (28)
    v     = w

so sigma' = k2 zeta - rho sign(sigma): sigma reaches 0 in finite time when rho > k2 max |zeta|,
and on sigma = 0 the law is the PD v = -(k1 e + k2 e'). The input is continuous (the sign acts
on its derivative). The integrator w is stepped by explicit Euler at the control period h, so
sigma settles in a discrete band of width about rho h.
"""
from __future__ import annotations

from ..common.jit import kernel
from ..param_decl import Spec, name, per_subsystem
from .base import NAN, sign

ID = 1
NAME = "DSMC"
TITLE = "dynamic sliding mode (eqs. 27-28)"
GAINS = ("k1", "k2", "rho")
MEMORY = ("w",)
ANCHOR = None
PHYSICAL = False
SIGMA = "sigma = k1 e + k2 e' + w (eq. 27)"
SIGMA_UNIT = {"z": "m/s^2", "angle": "rad/s^2"}
AUX = None
PARAMS = tuple(per_subsystem([
    Spec("RHO", {"z": 30.0, "phi": 40.0, "theta": 40.0, "psi": 40.0}, 0.0, 1e5, "",
         "DSMC switching gain rho (eq. 28, normalised units)")]))
GLOBAL_PARAMS = ()
SUBSYSTEM_LAWS = {}
CONFIG = {"rho": "RHO"}          # gain files: rho: {z: 30, ...}
PLOT = {"ls": "-.", "color": "tab:orange"}


def pack(p, sub, q):
    return (p[name(sub, "K1")], p[name(sub, "K2")], p[name(sub, "RHO")])


def band(p, sub, q, h):
    """Half-width of the band sigma settles in at step h (its discrete two-cycle is rho h)."""
    return 2.0 * p[name(sub, "RHO")] * h


def open_constants(p):
    return [("DSMC initial input u(0)", "0 (hover thrust at the start)")]


@kernel
def step(g, m, e, ed, ff, h, ea):
    """(w, w, sigma, NaN, memory with w advanced)."""
    k1, k2, rho = g[0], g[1], g[2]
    w = m[0]
    sigma = k1 * e + k2 * ed + w
    return w, w, sigma, NAN, (w - h * (k1 * ed + k2 * w + rho * sign(sigma)),) + m[1:]
