"""Quadrotor model of the paper, eqs. (1)-(3), integrated by RK4.

Frame: the paper's right-handed, z-up world frame (x, y horizontal, z up) with Z-Y-X Euler
angles eta = (phi, theta, psi). The conversion to MAVLink's NED/FRD happens only at the link
boundary (fc/frames.py).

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

Everything here is plain floats and pure functions: no numpy on the 1 kHz path.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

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
    thrust_max: float = math.inf  # N: the paper sets no limit

    @classmethod
    def from_dict(cls, d: dict | None) -> "Vehicle":
        d = dict(d or {})
        unknown = set(d) - set(cls.__dataclass_fields__)
        if unknown:
            raise ValueError(f"unknown vehicle key(s): {sorted(unknown)}")
        if d.get("thrust_max") is None:
            d["thrust_max"] = math.inf
        v = cls(**{k: float(x) for k, x in d.items()})
        for name in ("mass", "j_phi", "j_theta", "j_psi", "g"):
            if not getattr(v, name) > 0:
                raise ValueError(f"vehicle.{name} must be > 0, got {getattr(v, name)}")
        if v.thrust_max < v.thrust_min:
            raise ValueError("vehicle.thrust_max must be >= thrust_min")
        return v


def clamp_input(veh: Vehicle, u):
    """Actuator model: total thrust limited to [thrust_min, thrust_max]; torques as commanded."""
    uz = u[0]
    if uz < veh.thrust_min:
        uz = veh.thrust_min
    elif uz > veh.thrust_max:
        uz = veh.thrust_max
    return (uz, u[1], u[2], u[3])


def derivative(veh: Vehicle, s, u, d):
    """Right-hand side of eqs. (1) and (3). s: state, u: clamped input, d: force Delta (N)."""
    phi, theta, psi = s[6], s[7], s[8]
    cphi, sphi = math.cos(phi), math.sin(phi)
    cth, sth = math.cos(theta), math.sin(theta)
    cpsi, spsi = math.cos(psi), math.sin(psi)
    a = u[0] / veh.mass
    m = veh.mass
    return (
        s[3], s[4], s[5],
        a * (sphi * spsi + cphi * cpsi * sth) + d[0] / m,
        a * (cphi * sth * spsi - cpsi * sphi) + d[1] / m,
        a * cth * cphi - veh.g + d[2] / m,
        s[9], s[10], s[11],
        u[1] / veh.j_phi, u[2] / veh.j_theta, u[3] / veh.j_psi,
    )


def rk4_step(veh: Vehicle, s, u, d, h: float):
    """One classical Runge-Kutta step of length h with u and d held constant."""
    k1 = derivative(veh, s, u, d)
    h2 = 0.5 * h
    s2 = [x + h2 * k for x, k in zip(s, k1)]
    k2 = derivative(veh, s2, u, d)
    s3 = [x + h2 * k for x, k in zip(s, k2)]
    k3 = derivative(veh, s3, u, d)
    s4 = [x + h * k for x, k in zip(s, k3)]
    k4 = derivative(veh, s4, u, d)
    h6 = h / 6.0
    return [x + h6 * (a + 2.0 * b + 2.0 * c + e) for x, a, b, c, e in zip(s, k1, k2, k3, k4)]


def hover_thrust(veh: Vehicle, phi: float = 0.0, theta: float = 0.0) -> float:
    """Thrust that holds altitude at the given tilt (the pre-control of Section 2.1 with u_zz=0)."""
    return veh.mass * veh.g / (math.cos(theta) * math.cos(phi))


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
        self.s = [float(x) for x in state0]
        self.landed = landed and self.s[2] <= 0.0

    def step(self, u, d, h: float):
        veh = self.veh
        uc = clamp_input(veh, u)
        if self.landed:
            lift = uc[0] * math.cos(self.s[6]) * math.cos(self.s[7]) + d[2]
            if lift <= veh.mass * veh.g:
                return uc
            self.landed = False
        s = rk4_step(veh, self.s, uc, d, h)
        if s[2] < 0.0 and s[5] < 0.0:
            s[2] = 0.0
            for i in (3, 4, 5, 9, 10, 11):
                s[i] = 0.0
            self.landed = True
        self.s = s
        return uc
