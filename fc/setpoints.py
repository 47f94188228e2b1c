"""Reference generators for the flight modes (pure): each has eval(t) -> the controller's ref.

A ref is (pos, vel, acc, yaw, yaw_rate, yaw_acc) in the paper frame (z up), as Trajectory gives.
  Hold          a fixed point
  Brake         from a reference in motion to rest without a step (a quintic per axis from its
                position, velocity and acceleration), then held: how HOLD begins in the air, so
                that the end of a timed mission does not step the outer loop's attitude command
  MinJerkPath   point-to-point moves with the minimum-jerk profile s = 10 u^3 - 15 u^4 + 6 u^5,
                at rest at both ends, chained with holds (takeoff, landing, plain waypoint
                missions flown at a cruise speed)
  Offboard      the latest SET_POSITION_TARGET_LOCAL_NED; velocity-only setpoints move the
                reference position at that velocity
"""
from __future__ import annotations

import bisect
import math
from dataclasses import dataclass

from .limits import AREA_RADIUS, ALT_MAX, ALT_MIN, wrap_pi

ZERO = (0.0, 0.0, 0.0)


class Hold:
    def __init__(self, pos, yaw=0.0):
        self.pos = tuple(float(v) for v in pos)
        self.yaw = float(yaw)
        self.duration = 0.0

    def eval(self, t):
        return self.pos, ZERO, ZERO, self.yaw, 0.0, 0.0


BRAKE_ACC = 1.5         # m/s^2: the braking's peak deceleration (PX4's MPC_ACC_HOR is 3)
BRAKE_JERK = 2.0        # m/s^3: and its peak jerk (PX4's MPC_JERK_AUTO is 4): the attitude command's rate
BRAKE_NEAR = 1.0        # m: a reference this close to the vehicle is braked from; farther, the vehicle's own position


class Brake:
    """Rest reached from (p0, v0, a0) along a quintic per axis (position, velocity and
    acceleration continuous at both ends), at `end` (default: where a smooth braking ends,
    p0 + v0 T / 2 + a0 T^2 / 12; given: there, passing it and coming back if need be), in the
    shortest T (from t_min, by quarter seconds) whose peak acceleration stays within BRAKE_ACC
    (or the start's, if larger) and peak jerk within BRAKE_JERK; then that point held."""

    def __init__(self, p0, v0, a0, yaw=0.0, end=None, t_min=1.0, t0=0.0):
        self.p0, self.v0, self.a0 = (tuple(float(x) for x in v) for v in (p0, v0, a0))
        self.end_yaw = self.yaw = float(yaw)
        self.t0 = 0.0
        limit = max(BRAKE_ACC, math.sqrt(sum(x * x for x in self.a0)))
        T = t_min
        while True:
            self._plan(T, end)
            if T >= 60.0 or (max(math.sqrt(sum(x * x for x in self.eval(T * k / 40)[2])) for k in range(41)) <= limit
                             and max(self._jerk(T * k / 40) for k in range(41)) <= BRAKE_JERK):
                break
            T += 0.25
        self.t0 = float(t0)                 # its t = 0 on the clock it is evaluated on
        self.duration = self.t0 + T
        self.t_end = 0.0                    # a hold (the telemetry's t_end: no mission of its own)

    def _plan(self, T, end):
        self.T = T
        self.end = (tuple(float(x) for x in end) if end is not None else
                    tuple(p + v * T / 2 + a * T * T / 12 for p, v, a in zip(self.p0, self.v0, self.a0)))
        self.c = []
        for p, v, a, p1 in zip(self.p0, self.v0, self.a0, self.end):
            D, V, A = p1 - p - v * T - a * T * T / 2, -v - a * T, -a
            self.c.append(((10 * D - 4 * V * T + A * T * T / 2) / T ** 3, (-15 * D + 7 * V * T - A * T * T) / T ** 4,
                           (6 * D - 3 * V * T + A * T * T / 2) / T ** 5))

    def _jerk(self, t):
        return math.sqrt(sum((6 * c3 + t * (24 * c4 + t * 60 * c5)) ** 2 for c3, c4, c5 in self.c))

    def eval(self, t):
        t -= self.t0
        if t >= self.T:
            return self.end, ZERO, ZERO, self.yaw, 0.0, 0.0
        t = max(t, 0.0)
        pos, vel, acc = [], [], []
        for p, v, a, (c3, c4, c5) in zip(self.p0, self.v0, self.a0, self.c):
            pos.append(p + t * (v + t * (a / 2 + t * (c3 + t * (c4 + t * c5)))))
            vel.append(v + t * (a + t * (3 * c3 + t * (4 * c4 + t * 5 * c5))))
            acc.append(a + t * (6 * c3 + t * (12 * c4 + t * 20 * c5)))
        return tuple(pos), tuple(vel), tuple(acc), self.yaw, 0.0, 0.0


def hold_from(ref, s, end=None, t0=0.0):
    """Where HOLD begins in the air: from the reference flown until now (the controller's flat
    ref, or None), braked to rest (Brake; at `end` if given; its t = 0 at t0 of the clock it is
    evaluated on) if it is near the vehicle, else held at the vehicle."""
    if ref is not None and math.dist(ref[0:3], s[0:3]) <= BRAKE_NEAR and all(math.isfinite(x) for x in ref):
        if any(abs(x) > 1e-6 for x in ref[3:9]):
            return Brake(ref[0:3], ref[3:6], ref[6:9], ref[9], end=end, t0=t0)
        return Hold(ref[0:3] if end is None else end, ref[9])
    return Hold((s[0], s[1], s[2]), s[8])


@dataclass
class Leg:
    t0: float
    T: float
    p0: tuple
    p1: tuple
    yaw0: float
    yaw1: float
    seq: int = -1          # mission item this leg belongs to (-1: none)

    def eval(self, t):
        if self.T <= 0:
            return self.p1, ZERO, ZERO, self.yaw1, 0.0, 0.0
        u = min(max((t - self.t0) / self.T, 0.0), 1.0)
        s = u * u * u * (10.0 + u * (-15.0 + 6.0 * u))
        sd = 30.0 * u * u * (1.0 - u) ** 2 / self.T
        sdd = 60.0 * u * (1.0 - u) * (1.0 - 2.0 * u) / (self.T * self.T)
        d = tuple(b - a for a, b in zip(self.p0, self.p1))
        dy = self.yaw1 - self.yaw0
        return (tuple(a + s * x for a, x in zip(self.p0, d)), tuple(sd * x for x in d),
                tuple(sdd * x for x in d), self.yaw0 + s * dy, sd * dy, sdd * dy)


def move_time(p0, p1, speed: float, t_min: float = 1.0) -> float:
    """Duration of a minimum-jerk move whose peak speed (1.875 d / T) is `speed`."""
    d = math.dist(p0, p1)
    return max(1.875 * d / max(speed, 1e-6), t_min if d > 0 else 0.0)


class MinJerkPath:
    """Legs flown one after the other; holds are legs with p0 == p1."""

    def __init__(self, start, yaw=0.0):
        self.legs: list[Leg] = []
        self.starts: list[float] = []     # leg start times, for bisect on every control step
        self.end = tuple(float(v) for v in start)
        self.end_yaw = float(yaw)
        self.duration = 0.0

    def add(self, p1, speed, yaw=None, seq=-1, hold=0.0, t_min=1.0):
        p1 = tuple(float(v) for v in p1)
        yaw1 = self.end_yaw if yaw is None else float(yaw)
        if abs(yaw1 - self.end_yaw) > math.pi:      # turn the short way (a yaw of 36000 deg is 0)
            yaw1 = self.end_yaw + wrap_pi(yaw1 - self.end_yaw)
        T = move_time(self.end, p1, speed, t_min)
        if T > 0 or yaw1 != self.end_yaw:
            T = max(T, t_min)
            self.legs.append(Leg(self.duration, T, self.end, p1, self.end_yaw, yaw1, seq))
            self.starts.append(self.duration)
            self.duration += T
        if hold > 0:
            self.legs.append(Leg(self.duration, hold, p1, p1, yaw1, yaw1, seq))
            self.starts.append(self.duration)
            self.duration += hold
        self.end, self.end_yaw = p1, yaw1
        return self

    def leg_at(self, t):
        if not self.legs:
            return None
        i = bisect.bisect_right(self.starts, t) - 1
        return self.legs[max(0, min(i, len(self.legs) - 1))]

    def eval(self, t):
        if not self.legs or t >= self.duration:
            return self.end, ZERO, ZERO, self.end_yaw, 0.0, 0.0
        return self.leg_at(t).eval(t)


class Offboard:
    """Streamed setpoints (paper frame). update() stores one; eval(t, h) follows it."""

    def __init__(self, pos, yaw):
        self.pos = list(pos)
        self.vel = list(ZERO)
        self.acc = list(ZERO)
        self.yaw = yaw
        self.yaw_rate = 0.0
        self.use_pos = True
        self.last_t = None
        self.duration = 0.0

    def update(self, t, pos=None, vel=None, acc=None, yaw=None, yaw_rate=None):
        self.last_t = t
        self.use_pos = pos is not None
        if pos is not None:
            self.pos = list(pos)
        self.vel = list(vel) if vel is not None else list(ZERO)
        self.acc = list(acc) if acc is not None else list(ZERO)
        if yaw is not None:
            self.yaw = wrap_pi(yaw)
        self.yaw_rate = yaw_rate if yaw_rate is not None else 0.0

    def step(self, h):
        """Velocity-only setpoints move the reference position (called once per control step),
        up to the edge of the mission area (fc.limits), where it stops as at a fence."""
        if not self.use_pos:
            p = self.pos
            for i in range(3):
                p[i] += h * self.vel[i]
            r = math.hypot(p[0], p[1])
            if r > AREA_RADIUS:
                p[0], p[1] = p[0] * AREA_RADIUS / r, p[1] * AREA_RADIUS / r
            p[2] = min(max(p[2], ALT_MIN), ALT_MAX)
        if self.yaw_rate:
            self.yaw = wrap_pi(self.yaw + h * self.yaw_rate)

    def eval(self, t):
        return tuple(self.pos), tuple(self.vel), tuple(self.acc), self.yaw, self.yaw_rate, 0.0
