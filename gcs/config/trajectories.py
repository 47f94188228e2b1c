"""Reference trajectories (paper frame, z up) with analytic derivatives, and their missions.

circle (eq. 69):  r_x = R cos(w t), r_y = R sin(w t), r_z = H / (1 + exp(-a (t - t_c)))
                  paper: R = 5 m, w = 0.15 rad/s, H = 4 m, a = 0.9 1/s, t_c = 5 s; yaw 0.

A trajectory is sampled every dt into the mission encoding of fc/mission_encoding.py: a timing item
(MAV_CMD_USER_1) and one MAV_CMD_NAV_WAYPOINT per sample in MAV_FRAME_LOCAL_NED.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from fc.mission_encoding import CMD_TRAJ_TIMING, MAX_ITEMS, Item
from fc.param_table import f32

MAV_FRAME_MISSION = 2
MAV_FRAME_LOCAL_NED = 1
MAV_CMD_NAV_WAYPOINT = 16


def climb(t, height, rate, center):
    """The climb of eq. (69), z = H / (1 + exp(-a (t - t_c))), with its two derivatives."""
    sg = 1.0 / (1.0 + np.exp(-rate * (t - center)))
    return (height * sg, height * rate * sg * (1 - sg),
            height * rate * rate * sg * (1 - sg) * (1 - 2 * sg))


@dataclass
class Climbing:
    """The altitude profile of eq. (69) and a constant yaw, shared by the horizontal shapes."""
    height: float = 4.0
    climb_rate: float = 0.9
    climb_center: float = 5.0
    yaw: float = 0.0

    def _z(self, t):
        return climb(t, self.height, self.climb_rate, self.climb_center)


@dataclass
class Circle(Climbing):
    radius: float = 5.0
    omega: float = 0.15

    def eval(self, t):
        """t (array) -> pos, vel, acc as 3 x N arrays, and yaw (N)."""
        t = np.asarray(t, dtype=float)
        R, w = self.radius, self.omega
        c, s = np.cos(w * t), np.sin(w * t)
        z, zd, zdd = self._z(t)
        pos = np.array([R * c, R * s, z])
        vel = np.array([-R * w * s, R * w * c, zd])
        acc = np.array([-R * w * w * c, -R * w * w * s, zdd])
        return pos, vel, acc, np.full_like(t, self.yaw)


@dataclass
class Rose(Climbing):
    """Four-leaf rose in polar form, r = a cos(2 w t), at the circle's climb and altitude.

    x = a cos(2 w t) cos(w t), y = a cos(2 w t) sin(w t), z as eq. (69); the paper gives no numbers
    ("high manoeuvrability and high speed"); defaults a = 5 m, w = 0.3 rad/s: four leaves every
    21 s, speeds up to 2 a w = 3 m/s, accelerations up to 5 a w^2 = 2.25 m/s^2.
    """
    a: float = 5.0
    omega: float = 0.3

    def eval(self, t):
        t = np.asarray(t, dtype=float)
        a, w = self.a, self.omega
        c1, s1 = np.cos(w * t), np.sin(w * t)
        c2, s2 = np.cos(2 * w * t), np.sin(2 * w * t)
        z, zd, zdd = self._z(t)
        pos = np.array([a * c2 * c1, a * c2 * s1, z])
        vel = np.array([a * w * (-2 * s2 * c1 - c2 * s1), a * w * (-2 * s2 * s1 + c2 * c1), zd])
        acc = np.array([a * w * w * (-5 * c2 * c1 + 4 * s2 * s1), a * w * w * (-5 * c2 * s1 - 4 * s2 * c1), zdd])
        return pos, vel, acc, np.full_like(t, self.yaw)


KINDS = {"circle": Circle, "rose": Rose}


def from_dict(d: dict):
    d = dict(d or {})
    kind = d.pop("kind", "circle")
    if kind not in KINDS:
        raise ValueError(f"trajectory kind {kind!r} unknown; known: {sorted(KINDS)}")
    cls = KINDS[kind]
    unknown = set(d) - set(cls.__dataclass_fields__) - {"sample_dt", "knots_xy", "knots_z"}
    if unknown:
        raise ValueError(f"trajectory ({kind}): unknown key(s) {sorted(unknown)}")
    params = {k: float(v) for k, v in d.items() if k in cls.__dataclass_fields__}
    return cls(**params)


SEED_MAX = 2 ** 32 - 1          # a gust seed: a whole number 0 .. 2^32 - 1


def check_seed(v, what: str = "seed") -> int:
    """A gust seed as an int, or ValueError naming it."""
    try:
        f = float(v)
        ok = math.isfinite(f) and f == int(f) and 0 <= int(f) <= SEED_MAX
    except (TypeError, ValueError, OverflowError):
        ok = False
    if not ok or isinstance(v, bool):
        raise ValueError(f"{what} {v!r}: a gust seed is a whole number from 0 to {SEED_MAX}")
    return int(f)


def check_duration(duration, dt: float = 0.1, what: str = "duration") -> float:
    """A mission length in s that its timed mission can carry (the FC takes at most MAX_ITEMS
    items, one per dt), or ValueError naming it with the limit."""
    try:
        d = float(duration)
    except (TypeError, ValueError, OverflowError):
        raise ValueError(f"{what} {duration!r}: a number of seconds is needed") from None
    if not (math.isfinite(d) and d > 0):
        raise ValueError(f"{what} {duration!r}: must be a number of seconds > 0")
    if not (math.isfinite(dt) and dt > 0):
        raise ValueError(f"sample interval {dt!r}: must be > 0")
    longest = (MAX_ITEMS - 3) * dt
    if d > longest:
        raise ValueError(f"{what} {d:g} s: a timed mission sampled every {dt:g} s carries at most "
                         f"{longest:g} s (the FC takes {MAX_ITEMS} mission items)")
    return d


def mission_items(traj, duration: float, dt: float = 0.1, knots_xy: int = 10, knots_z: int = 1):
    """Sample traj over [0, duration] into the timed-trajectory mission (list of Item)."""
    if not duration > 0:
        raise ValueError("duration must be > 0")
    if not dt > 0:
        raise ValueError("sample interval must be > 0")
    check_duration(duration, dt)
    n = int(math.floor(duration / dt + 1e-9)) + 1
    t = np.arange(n) * dt
    if t[-1] < duration - 1e-9:
        t = np.append(t, t[-1] + dt)
    pos, _, _, yaw = traj.eval(t)
    # values are rounded to what the wire carries (float32), so that a download compares equal
    items = [Item(0, MAV_FRAME_MISSION, CMD_TRAJ_TIMING, 1, 1, f32(dt), float(knots_xy),
                  float(knots_z), 0.0, 0, 0, 0.0)]
    for i in range(len(t)):
        north, east, down = pos[0, i], -pos[1, i], -pos[2, i]
        items.append(Item(i + 1, MAV_FRAME_LOCAL_NED, MAV_CMD_NAV_WAYPOINT, 0, 1, 0.0, 0.0, 0.0,
                          f32(-math.degrees(yaw[i])), int(round(north * 1e4)),
                          int(round(east * 1e4)), f32(down)))
    return items
