"""Reference harness for the unit tests: Python wrappers that step the compiled kernels one call
at a time (one law on one subsystem, the disturbance alone, the airframe's derivative and RK4
step), and pymavlink's own tlog reader, the reference of gcs.link.tlogread."""
from __future__ import annotations

import math
import os

import numpy as np

from fc.laws.base import MAX_GAINS, MAX_MEMORY
from gcs.analysis.tlog import TLOG_TYPES, LogError
from sitl.dynamics import Vehicle, clamp_k, derivative_k, rk4_k
from sitl.wind import MAX_DRAWS, WindConfig, disturbance_step, pack


class SubsystemLaw:
    """One law on one double integrator e'' = q u + zeta: `update(e, e', ff, h)` returns
    (v, continuous part of v, sliding variable) with v = q u normalised (a torque for laws
    whose PHYSICAL is true). Gains and memory are readable and settable by their names in the
    law's GAINS and MEMORY (law.nu, law.amp, ...)."""

    def __init__(self, law, gains, attitude_errors=(0.0, 0.0, 0.0)):
        gains = tuple(float(g) for g in gains)
        if len(gains) != len(law.GAINS):
            raise ValueError(f"{law.NAME}: {len(law.GAINS)} gains {law.GAINS}, got {len(gains)}")
        object.__setattr__(self, "law", law)
        object.__setattr__(self, "G", np.zeros(MAX_GAINS))
        object.__setattr__(self, "M", np.zeros(MAX_MEMORY))
        self.G[:len(gains)] = gains
        object.__setattr__(self, "ea", tuple(float(x) for x in attitude_errors))

    def reset(self, e=0.0, ed=0.0):
        self.M[:] = 0.0

    def update(self, e, ed, ff, h):
        v, vc, s, _, m = self.law.step(tuple(float(x) for x in self.G), tuple(float(x) for x in self.M),
                                       float(e), float(ed), float(ff), float(h), self.ea)
        self.M[:] = m
        return v, vc, s

    def __getattr__(self, key):
        law = object.__getattribute__(self, "law")
        if key in law.GAINS:
            return float(self.G[law.GAINS.index(key)])
        if key in law.MEMORY:
            return float(self.M[law.MEMORY.index(key)])
        raise AttributeError(key)

    def __setattr__(self, key, value):
        if key in self.law.GAINS:
            self.G[self.law.GAINS.index(key)] = value
        elif key in self.law.MEMORY:
            self.M[self.law.MEMORY.index(key)] = value
        else:
            raise AttributeError(f"{self.law.NAME} has no gain or memory {key!r}")


class Disturbance:
    """Wind model + force model + window alone: step(t_flight, v) -> (Delta, gust)."""

    BLOCK = 4096

    def __init__(self, cfg: WindConfig, h: float, seed: int):
        self.cfg = cfg
        self.P, self.X, self.rng, self.draws = pack(cfg, h, seed)
        self.noise = np.zeros((self.BLOCK, MAX_DRAWS))
        self.j = self.BLOCK

    def step(self, t: float, vel):
        """Advance the wind one step; returns (force Delta (N), gust velocity (m/s))."""
        if self.j >= self.BLOCK:
            self.noise[:, :self.draws] = self.rng.standard_normal((self.BLOCK, self.draws))
            self.j = 0
        d, g = disturbance_step(self.P, 0, self.X, 0, self.noise, self.j, float(t),
                                tuple(float(v) for v in vel))
        self.j += 1
        return d, g


def clamp_input(veh: Vehicle, u):
    """Actuator model: total thrust limited to [thrust_min, thrust_max], torques to +-torque_max."""
    return clamp_k(veh.params, tuple(u))


def derivative(veh: Vehicle, s, u, d):
    """Right-hand side of eqs. (1) and (3). s: state, u: clamped input, d: force Delta (N)."""
    return derivative_k(veh.params, tuple(s), tuple(u), tuple(d))


def rk4_step(veh: Vehicle, s, u, d, h: float):
    """One classical Runge-Kutta step of length h with u and d held constant."""
    return list(rk4_k(veh.params, tuple(s), tuple(u), tuple(d), h))


def hover_thrust(veh: Vehicle, phi: float = 0.0, theta: float = 0.0) -> float:
    """Thrust that holds altitude at the given tilt (the pre-control of Section 2.1 with u_zz=0)."""
    return veh.mass * veh.g / (math.cos(theta) * math.cos(phi))


def read_tlog_pymavlink(path: str) -> dict:
    """The same messages as gcs.link.tlogread.read, through pymavlink's reader (the reference)."""
    os.environ.setdefault("MAVLINK20", "1")
    from pymavlink import mavutil
    try:
        mlog = mavutil.mavlink_connection(path, dialect="common", robust_parsing=True)
    except Exception as e:  # pymavlink raises many kinds on unreadable files
        raise LogError(f"{path}: cannot open as a MAVLink log: {e}") from None
    out = {t: [] for t in TLOG_TYPES}
    while True:
        try:
            m = mlog.recv_match(type=list(TLOG_TYPES))
        except Exception:
            continue
        if m is None:
            break
        d = m.to_dict()
        d.pop("mavpackettype", None)
        out[m.get_type()].append((int(round(m._timestamp * 1e6)), d))
    return out
