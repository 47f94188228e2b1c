"""Trajectory reconstruction from time-stamped samples: r, r', r'' by cubic splines.

Horizontal positions arrive quantised to 0.1 mm (MISSION_ITEM_INT local x, y are metres * 1e4);
an interpolating spline would turn that quantisation into acceleration noise of order
1e-4 m * 6 / dt^2. So each axis is fitted by a least-squares cubic spline with a knot every
`m` samples (m = 1: the interpolating not-a-knot spline). The mission's timing item carries
m for the horizontal axes and for z / yaw (fc/mission.py).

Evaluation is Horner on the piecewise-polynomial form, a compiled kernel (traj_eval); before the first sample the
reference holds the first point, after the last it holds the last point (zero derivatives).
"""
from __future__ import annotations

import numpy as np
from scipy.interpolate import CubicSpline, PPoly, make_lsq_spline

from .jit import kernel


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
        self.x = np.append(x[keep], x[-1]).astype(float)
        self.c = np.ascontiguousarray(c[:, keep].T, dtype=float)
        self.y0 = float(pp(x[0]))
        self.y1 = float(pp(x[-1]))


@kernel
def _axis_eval(X, C, Y, i, xs, nb, t):
    if t < X[xs]:
        return Y[2 * i], 0.0, 0.0
    if t > X[xs + nb - 1]:
        return Y[2 * i + 1], 0.0, 0.0
    j = np.searchsorted(X[xs:xs + nb], t, side="right") - 1
    if j > nb - 2:
        j = nb - 2
    r = xs - i + j                    # axis i has nb - 1 polynomial pieces
    a, b, c, d = C[r, 0], C[r, 1], C[r, 2], C[r, 3]
    s = t - X[xs + j]
    return (((a * s + b) * s + c) * s + d, (3.0 * a * s + 2.0 * b) * s + c, 6.0 * a * s + 2.0 * b)


@kernel("UniTuple(float64, 12)(float64[:], float64[:, :], int64[:], float64[:], float64)")
def traj_eval(X, C, off, Y, t):
    """(x, y, z, x', y', z', x'', y'', z'', psi, psi', psi'') at t from the packed splines:
    X the breakpoints of the four axes one after the other (axis i from off[i] to off[i+1]),
    C their cubic pieces (a, b, c, d) in the same order, Y the held values before / after."""
    x, xd, xdd = _axis_eval(X, C, Y, 0, off[0], off[1] - off[0], t)
    y, yd, ydd = _axis_eval(X, C, Y, 1, off[1], off[2] - off[1], t)
    z, zd, zdd = _axis_eval(X, C, Y, 2, off[2], off[3] - off[2], t)
    p, pd, pdd = _axis_eval(X, C, Y, 3, off[3], off[4] - off[3], t)
    return (x, y, z, xd, yd, zd, xdd, ydd, zdd, p, pd, pdd)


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
        axes = [_Axis(_fit(t, xyz[:, 0], m_xy)), _Axis(_fit(t, xyz[:, 1], m_xy)),
                _Axis(_fit(t, xyz[:, 2], m_z)), _Axis(_fit(t, yaw, m_z))]
        self.X = np.concatenate([a.x for a in axes])
        self.C = np.ascontiguousarray(np.concatenate([a.c for a in axes]))
        self.off = np.cumsum([0] + [len(a.x) for a in axes]).astype(np.int64)
        self.Y = np.array([v for a in axes for v in (a.y0, a.y1)])

    @property
    def duration(self) -> float:
        return self.t1

    def eval_flat(self, t: float):
        return traj_eval(self.X, self.C, self.off, self.Y, t)

    def eval(self, t: float):
        r = traj_eval(self.X, self.C, self.off, self.Y, t)
        return r[0:3], r[3:6], r[6:9], r[9], r[10], r[11]
