"""H-infinity attitude law, eqs. (67)-(68) (Razmavar, Talebi, Abdollahi 2021), in torque units:

    tau = b Y(e_phi, e_theta, e_psi) - a e'      per axis                       (67)
    Y   = ( sin psi sin theta cos phi - sin phi (cos psi + cos theta),
           -sin theta (1 + cos psi cos phi) - sin psi sin phi,
            cos psi sin theta sin phi - sin psi (cos phi + cos theta) )         (68)

with Y evaluated at the attitude errors and eta read as the attitude-rate error. Near zero
Y = -2 e, so tau ~ -(2 b) e - a e': a PD in torque units (a = k2 J, b = k1 J / 2 make it
Table 2's). The paper's H-infinity is attitude only: the altitude is flown by the PD law.
a and b are not given by the paper (configs/gains/robust.yaml).
"""
from __future__ import annotations

import math

from ..common.jit import kernel
from ..param_decl import ANGLES, Spec, name, per_subsystem
from . import pd
from .base import NAN

ID = 4
NAME = "HINF"
TITLE = "H-infinity (eqs. 67-68)"
GAINS = ("a", "b", "axis")
MEMORY = ()
ANCHOR = None
PHYSICAL = True          # step returns the torque itself
SIGMA = None
AUX = None
PARAMS = tuple(per_subsystem([
    Spec("HI_A", 9.49248, 0.0, 1e4, "N m s/rad", "H-infinity rate gain a, tau = b Y - a e' (eq. 67)"),
    Spec("HI_B", 6.64572, 0.0, 1e4, "N m", "H-infinity gain b on Y of eq. (68)")], ANGLES))
GLOBAL_PARAMS = ()
SUBSYSTEM_LAWS = {"z": pd}        # altitude by the PD law
CONFIG = {"hinf": {"a": "HI_A", "b": "HI_B"}}
PLOT = {"ls": "-", "color": "k"}


def pack(p, sub, q):
    return (p[name(sub, "HI_A")], p[name(sub, "HI_B")], float(ANGLES.index(sub)))


def linear(p, sub, q):
    """The normalised PD gains of the linearisation Y = -2 e: tau = -(2 b) e - a e', times q = 1 / J
    (fc/gaincheck.py)."""
    return 2.0 * p[name(sub, "HI_B")] * q, p[name(sub, "HI_A")] * q


def open_constants(p):
    return [("H-infinity (67)-(68)", "tau = b Y(e) - a e' with Y of (68) at the attitude errors, "
             "eta read as the attitude-rate error; altitude by the PD; " + "; ".join(
                 f"{sub}: a {p[name(sub, 'HI_A')]:g}, b {p[name(sub, 'HI_B')]:g}" for sub in ANGLES))]


@kernel
def Y68(phi, theta, psi):
    """The vector Y of eq. (68)."""
    sf, cf = math.sin(phi), math.cos(phi)
    st, ct = math.sin(theta), math.cos(theta)
    sp, cp = math.sin(psi), math.cos(psi)
    return (sp * st * cf - sf * (cp + ct),
            -st * (1.0 + cp * cf) - sp * sf,
            cp * st * sf - sp * (cf + ct))


@kernel
def step(g, m, e, ed, ff, h, ea):
    """(tau, tau, NaN, NaN, m) of the axis g[2] (0 roll, 1 pitch, 2 yaw); ea: the three errors."""
    Y = Y68(ea[0], ea[1], ea[2])
    axis = g[2]
    y = Y[0] if axis == 0.0 else (Y[1] if axis == 1.0 else Y[2])
    tau = g[1] * y - g[0] * ed
    return tau, tau, NAN, NAN, m
