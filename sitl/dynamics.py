"""Quadrotor model of the paper, eqs. (1)-(3), integrated by RK4.

Frame: the paper's right-handed, z-up world frame (x, y horizontal, z up) with Z-Y-X Euler
angles eta = (phi, theta, psi). The conversion to MAVLink's NED/FRD happens only at the link
boundary (fc/common/frames.py).

State vector (12 plain floats, a tuple or list):
    0-2   p_x, p_y, p_z        position, m
    3-5   v_x, v_y, v_z        velocity, m/s
    6-8   phi, theta, psi      Euler angles, rad
    9-11  phi', theta', psi'   Euler-angle rates, rad/s

Input: u = (u_z, tau_phi, tau_theta, tau_psi): total thrust (N) along body z and the
generalized torques along the Euler-angle coordinates (N m), as in eq. (2).

The Coriolis term C(eta, eta') of eq. (2) is not given in the paper; this model uses C = 0
(the paper treats it as a bounded uncertainty), so that eq. (3) is eta'' = J^-1 tau exactly.

The disturbance Delta = (Delta_x, Delta_y, Delta_z) is a force (N) held constant over one step
(zero-order hold of the gust force, computed by sitl/wind.py).

Everything here is plain floats and pure functions, compiled as kernels (fc/common/jit.py) that the
simulator process and the in-process runner share.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from fc.common.jit import kernel

STATE_NAMES = ("px", "py", "pz", "vx", "vy", "vz",
               "phi", "theta", "psi", "dphi", "dtheta", "dpsi")


@dataclass(frozen=True)
class Vehicle:
    """Table 1 of the paper, plus the actuator and ground model (documented choices)."""
    mass: float = 1.6          # kg
    j_phi: float = 1.2         # kg m^2 (the paper writes N m / rad^2)
    j_theta: float = 1.2
    j_psi: float = 1.2
    g: float = 9.8             # m/s^2
    thrust_min: float = 0.0    # N: rotors cannot pull
    thrust_max: float = 200.0  # N: the paper sets no limit; the paper's flights reach 36 N at most
    torque_max: float = 1000.0  # N m, each torque (none in the paper; its flights reach 245 N m):
    # these bounds (configs/sitl.yaml's, tested equal) keep forged or broken controls off the model

    @classmethod
    def from_dict(cls, d: dict | None) -> "Vehicle":
        d = dict(d or {})
        unknown = set(d) - set(cls.__dataclass_fields__)
        if unknown:
            raise ValueError(f"unknown vehicle key(s): {sorted(unknown)}")
        for k in ("thrust_max", "torque_max"):
            if k in d and d[k] is None:     # null: no limit (the paper's setting)
                d[k] = math.inf
        v = cls(**{k: float(x) for k, x in d.items()})
        if math.isnan(v.thrust_min) or math.isnan(v.thrust_max) or not v.torque_max > 0:
            raise ValueError("vehicle.thrust_min / thrust_max must be numbers, torque_max > 0")
        for name in ("mass", "j_phi", "j_theta", "j_psi", "g"):
            if not getattr(v, name) > 0:
                raise ValueError(f"vehicle.{name} must be > 0, got {getattr(v, name)}")
        if v.thrust_max < v.thrust_min:
            raise ValueError("vehicle.thrust_max must be >= thrust_min")
        return v

    @property
    def params(self) -> tuple:
        """(mass, j_phi, j_theta, j_psi, g, thrust_min, thrust_max, torque_max), as the kernels
        take them."""
        return (float(self.mass), float(self.j_phi), float(self.j_theta), float(self.j_psi),
                float(self.g), float(self.thrust_min), float(self.thrust_max), float(self.torque_max))


S12 = "UniTuple(float64, 12)"
S7 = "UniTuple(float64, 8)"     # Vehicle.params


@kernel("UniTuple(float64, 4)(" + S7 + ", UniTuple(float64, 4))")
def clamp_k(vp, u):
    """Actuator model: total thrust limited to [thrust_min, thrust_max], each torque to
    [-torque_max, torque_max]."""
    uz = u[0]
    if uz < vp[5]:
        uz = vp[5]
    elif uz > vp[6]:
        uz = vp[6]
    tm = vp[7]
    t1 = -tm if u[1] < -tm else (tm if u[1] > tm else u[1])
    t2 = -tm if u[2] < -tm else (tm if u[2] > tm else u[2])
    t3 = -tm if u[3] < -tm else (tm if u[3] > tm else u[3])
    return (uz, t1, t2, t3)


@kernel(S12 + "(" + S7 + ", " + S12 + ", UniTuple(float64, 4), UniTuple(float64, 3))")
def derivative_k(vp, s, u, d):
    """Right-hand side of eqs. (1) and (3); vp = Vehicle.params."""
    phi, theta, psi = s[6], s[7], s[8]
    cphi, sphi = math.cos(phi), math.sin(phi)
    cth, sth = math.cos(theta), math.sin(theta)
    cpsi, spsi = math.cos(psi), math.sin(psi)
    m = vp[0]
    a = u[0] / m
    return (
        s[3], s[4], s[5],
        a * (sphi * spsi + cphi * cpsi * sth) + d[0] / m,
        a * (cphi * sth * spsi - cpsi * sphi) + d[1] / m,
        a * cth * cphi - vp[4] + d[2] / m,
        s[9], s[10], s[11],
        u[1] / vp[1], u[2] / vp[2], u[3] / vp[3],
    )


@kernel
def _axpy(s, a, k):
    return (s[0] + a * k[0], s[1] + a * k[1], s[2] + a * k[2], s[3] + a * k[3], s[4] + a * k[4],
            s[5] + a * k[5], s[6] + a * k[6], s[7] + a * k[7], s[8] + a * k[8], s[9] + a * k[9],
            s[10] + a * k[10], s[11] + a * k[11])


@kernel(S12 + "(" + S7 + ", " + S12 + ", UniTuple(float64, 4), UniTuple(float64, 3), float64)")
def rk4_k(vp, s, u, d, h):
    """One classical Runge-Kutta step of length h with u and d held constant."""
    k1 = derivative_k(vp, s, u, d)
    h2 = 0.5 * h
    k2 = derivative_k(vp, _axpy(s, h2, k1), u, d)
    k3 = derivative_k(vp, _axpy(s, h2, k2), u, d)
    k4 = derivative_k(vp, _axpy(s, h, k3), u, d)
    h6 = h / 6.0
    return (s[0] + h6 * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0]),
            s[1] + h6 * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1]),
            s[2] + h6 * (k1[2] + 2.0 * k2[2] + 2.0 * k3[2] + k4[2]),
            s[3] + h6 * (k1[3] + 2.0 * k2[3] + 2.0 * k3[3] + k4[3]),
            s[4] + h6 * (k1[4] + 2.0 * k2[4] + 2.0 * k3[4] + k4[4]),
            s[5] + h6 * (k1[5] + 2.0 * k2[5] + 2.0 * k3[5] + k4[5]),
            s[6] + h6 * (k1[6] + 2.0 * k2[6] + 2.0 * k3[6] + k4[6]),
            s[7] + h6 * (k1[7] + 2.0 * k2[7] + 2.0 * k3[7] + k4[7]),
            s[8] + h6 * (k1[8] + 2.0 * k2[8] + 2.0 * k3[8] + k4[8]),
            s[9] + h6 * (k1[9] + 2.0 * k2[9] + 2.0 * k3[9] + k4[9]),
            s[10] + h6 * (k1[10] + 2.0 * k2[10] + 2.0 * k3[10] + k4[10]),
            s[11] + h6 * (k1[11] + 2.0 * k2[11] + 2.0 * k3[11] + k4[11]))


@kernel("Tuple((" + S12 + ", boolean, UniTuple(float64, 4)))(" + S7 + ", " + S12
        + ", boolean, UniTuple(float64, 4), UniTuple(float64, 3), float64)")
def airframe_step(vp, s, landed, u, d, h):
    """One step of the vehicle with its ground contact (see Airframe): (state, landed, input)."""
    uc = clamp_k(vp, u)
    if landed:
        lift = uc[0] * math.cos(s[6]) * math.cos(s[7]) + d[2]
        if lift <= vp[0] * vp[4]:
            return s, True, uc
    s = rk4_k(vp, s, uc, d, h)
    if s[2] < 0.0 and s[5] < 0.0:
        return (s[0], s[1], 0.0, 0.0, 0.0, 0.0, s[6], s[7], s[8], 0.0, 0.0, 0.0), True, uc
    return s, False, uc


class Airframe:
    """The vehicle with its ground contact: integrates one step at a time.

    Ground model (documented choice, the paper flies from p_z = 0 without one): while landed the
    vehicle rests at its state with zero velocities and rates; it lifts off on the first step in
    which the vertical force exceeds its weight. A step that ends below z = 0 while descending
    is a touch-down: z = 0, velocities and rates zero, landed again.
    """

    def __init__(self, veh: Vehicle, state0, landed: bool = True):
        if len(state0) != 12:
            raise ValueError("initial state needs 12 values")
        self.veh = veh
        self.vp = veh.params
        self.s = tuple(float(x) for x in state0)
        self.landed = landed and self.s[2] <= 0.0

    def step(self, u, d, h: float):
        self.s, self.landed, uc = airframe_step(self.vp, self.s, self.landed, tuple(u), tuple(d), h)
        return uc
