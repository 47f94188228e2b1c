"""Trajectory reconstruction from time-stamped samples: r, r', r'' by cubic splines.

Horizontal positions arrive quantised to 0.1 mm (MISSION_ITEM_INT local x, y are metres * 1e4);
an interpolating spline would turn that quantisation into acceleration noise of order
1e-4 m * 6 / dt^2. So each axis is fitted by a least-squares cubic spline with a knot every
`m` samples (m = 1: the interpolating not-a-knot spline). The mission's timing item carries
m for the horizontal axes and for z / yaw (fc/mission.py).

Evaluation is plain-float Horner on the piecewise-polynomial form; before the first sample the
reference holds the first point, after the last it holds the last point (zero derivatives).
"""
from __future__ import annotations

import bisect

import numpy as np
from scipy.interpolate import CubicSpline, PPoly, make_lsq_spline


def _fit(t: np.ndarray, y: np.ndarray, m: int) -> PPoly:
    n = len(t)
    if n < 2:
        raise ValueError("a trajectory needs at least 2 samples")
    if n < 4:
        return CubicSpline(t, y, bc_type="natural")
    if m <= 1 or n < 4 * m:
        return CubicSpline(t, y)
    knots = t[::m]
    if knots[-1] != t[-1]:
        # end exactly at the last sample; drop the last regular knot if it would be too close
        short = (t[-1] - knots[-1]) < 0.5 * (knots[1] - knots[0])
        knots = np.append(knots[:-1] if short else knots, t[-1])
    tk = np.r_[[knots[0]] * 3, knots, [knots[-1]] * 3]
    return PPoly.from_spline(make_lsq_spline(t, y, tk, k=3))


class _Axis:
    __slots__ = ("x", "c", "y0", "y1")

    def __init__(self, pp: PPoly):
        x = np.asarray(pp.x)
        c = np.asarray(pp.c)
        keep = np.nonzero(np.diff(x) > 0)[0]
        self.x = [float(v) for v in x[keep]] + [float(x[-1])]
        self.c = [tuple(float(v) for v in c[:, i]) for i in keep]
        self.y0 = float(pp(x[0]))
        self.y1 = float(pp(x[-1]))

    def eval(self, t: float):
        x = self.x
        if t < x[0]:
            return self.y0, 0.0, 0.0
        if t > x[-1]:
            return self.y1, 0.0, 0.0
        i = min(bisect.bisect_right(x, t) - 1, len(self.c) - 1)
        a, b, c, d = self.c[i]
        s = t - x[i]
        return (((a * s + b) * s + c) * s + d, (3.0 * a * s + 2.0 * b) * s + c, 6.0 * a * s + 2.0 * b)


class Trajectory:
    """Reference r(t) in the paper frame: eval(t) -> (pos, vel, acc, yaw, yaw', yaw'')."""

    def __init__(self, t, xyz, yaw=None, m_xy: int = 1, m_z: int = 1):
        t = np.asarray(t, dtype=float)
        xyz = np.asarray(xyz, dtype=float)
        if t.ndim != 1 or xyz.shape != (len(t), 3):
            raise ValueError("trajectory: need N times and N x 3 positions")
        if len(t) < 2:
            raise ValueError("trajectory: need at least 2 samples")
        if not np.all(np.diff(t) > 0):
            raise ValueError("trajectory: times must increase")
        if not np.all(np.isfinite(xyz)):
            raise ValueError("trajectory: positions must be finite")
        yaw = np.zeros(len(t)) if yaw is None else np.unwrap(np.asarray(yaw, dtype=float))
        self.t0, self.t1 = float(t[0]), float(t[-1])
        self.axes = [_Axis(_fit(t, xyz[:, 0], m_xy)), _Axis(_fit(t, xyz[:, 1], m_xy)),
                     _Axis(_fit(t, xyz[:, 2], m_z)), _Axis(_fit(t, yaw, m_z))]

    @property
    def duration(self) -> float:
        return self.t1

    def eval(self, t: float):
        (x, xd, xdd), (y, yd, ydd), (z, zd, zdd), (p, pd, pdd) = (a.eval(t) for a in self.axes)
        return (x, y, z), (xd, yd, zd), (xdd, ydd, zdd), p, pd, pdd
