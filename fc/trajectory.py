"""Trajectory reconstruction from time-stamped samples: r, r', r'' by cubic splines.

Horizontal positions arrive quantised to 0.1 mm (MISSION_ITEM_INT local x, y are metres * 1e4);
an interpolating spline would turn that quantisation into acceleration noise of order
1e-4 m * 6 / dt^2. So each axis is fitted by a least-squares cubic spline with a knot every
`m` samples (m = 1: the interpolating not-a-knot spline). The mission's timing item carries
m for the horizontal axes and for z / yaw (fc/mission_encoding.py).

Evaluation is Horner on the piecewise-polynomial form, a compiled kernel (traj_eval); before the first sample the
reference holds the first point, after the last it holds the last point (zero derivatives).
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .common.jit import kernel


def _tridiag(lo, di, up, r):
    """Thomas algorithm: lo[i] x[i-1] + di[i] x[i] + up[i] x[i+1] = r[i] (lo[0], up[-1] unused)."""
    n = len(di)
    cp = [0.0] * n
    dp = [0.0] * n
    cp[0] = up[0] / di[0] if n > 1 else 0.0
    dp[0] = r[0] / di[0]
    for i in range(1, n):
        den = di[i] - lo[i] * cp[i - 1]
        cp[i] = up[i] / den if i < n - 1 else 0.0
        dp[i] = (r[i] - lo[i] * dp[i - 1]) / den
    x = [0.0] * n
    x[-1] = dp[-1]
    for i in range(n - 2, -1, -1):
        x[i] = dp[i] - cp[i] * x[i + 1]
    return np.array(x)


def interpolating_spline(t, y, natural: bool = False):
    """Cubic spline through (t, y): not-a-knot ends (natural: zero curvature) as
    scipy.interpolate.CubicSpline. Returns (breakpoints, pieces): pieces[i] = (a, b, c, d) of
    a s^3 + b s^2 + c s + d with s = t - t[i]. Second-derivative form, tridiagonal solve."""
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    n = len(t)
    h = np.diff(t)
    dl = np.diff(y) / h
    M = np.zeros(n)
    if n > 2:
        m = n - 2                               # unknowns M[1..n-2]
        lo = h[:-1].copy()
        di = 2.0 * (h[:-1] + h[1:])
        up = h[1:].copy()
        r = 6.0 * (dl[1:] - dl[:-1])
        if not natural and n >= 4:
            # not-a-knot: M0 = ((h0 + h1) M1 - h0 M2) / h1, and the mirror image at the end
            h0, h1 = h[0], h[1]
            di[0] += h0 * (h0 + h1) / h1
            up[0] -= h0 * h0 / h1
            g0, g1 = h[-1], h[-2]
            di[m - 1] += g0 * (g0 + g1) / g1
            lo[m - 1] -= g0 * g0 / g1
        M[1:-1] = _tridiag(lo, di, up, r)
        if not natural and n >= 4:
            M[0] = ((h[0] + h[1]) * M[1] - h[0] * M[2]) / h[1]
            M[-1] = ((h[-1] + h[-2]) * M[-2] - h[-1] * M[-3]) / h[-2]
    pieces = np.stack([(M[1:] - M[:-1]) / (6.0 * h), 0.5 * M[:-1],
                       dl - h * (2.0 * M[:-1] + M[1:]) / 6.0, y[:-1]], axis=1)
    return t, pieces


def _basis(tk, x, k=3):
    """The k+1 non-zero B-spline basis values at each x (Cox-de Boor) and the index of the
    first; tk is the full knot vector (end knots repeated k+1 times)."""
    x = np.asarray(x, dtype=float)
    nb = len(tk) - k - 1
    j = np.clip(np.searchsorted(tk, x, side="right") - 1, k, nb - 1)
    N = np.zeros((len(x), k + 1))
    N[:, 0] = 1.0
    left = np.zeros((len(x), k + 1))
    right = np.zeros((len(x), k + 1))
    for d in range(1, k + 1):
        left[:, d] = x - tk[j + 1 - d]
        right[:, d] = tk[j + d] - x
        saved = np.zeros(len(x))
        for r in range(d):
            den = right[:, r + 1] + left[:, d - r]
            tmp = np.where(den != 0, N[:, r] / np.where(den != 0, den, 1.0), 0.0)
            N[:, r] = saved + right[:, r + 1] * tmp
            saved = left[:, d - r] * tmp
        N[:, d] = saved
    return N, j - k


def lsq_spline(t, y, knots):
    """Least-squares cubic spline with the given interior-and-end knots (the first and last at
    t[0], t[-1]), as scipy.interpolate.make_lsq_spline; returns (breakpoints, pieces) like
    interpolating_spline. Normal equations, banded Cholesky (bandwidth 4)."""
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    tk = np.r_[[knots[0]] * 3, knots, [knots[-1]] * 3]
    nc = len(tk) - 4
    N, first = _basis(tk, t)
    # banded normal matrix: A[i, i + q] for q = 0..3, and right-hand side
    A = np.zeros((nc, 4))
    rhs = np.zeros(nc)
    for p in range(4):
        np.add.at(rhs, first + p, N[:, p] * y)
        for q in range(p, 4):
            np.add.at(A[:, q - p], first + p, N[:, p] * N[:, q])
    # Cholesky L L^T of the band, then the two triangular solves
    L = np.zeros((nc, 4))          # L[i, q] = L[i, i - q]
    Al = A.tolist()
    Ll = L.tolist()
    for i in range(nc):
        for q in range(3, -1, -1):
            jj = i - q
            if jj < 0:
                continue
            v = Al[jj][q]
            for r in range(1, 4 - q):
                if jj - r >= 0:
                    v -= Ll[i][q + r] * Ll[jj][r]
            if q == 0:
                if v <= 0:
                    raise ValueError("least-squares spline: too few samples between knots")
                Ll[i][0] = v ** 0.5
            else:
                Ll[i][q] = v / Ll[jj][0]
    z = [0.0] * nc
    for i in range(nc):
        v = rhs[i]
        for q in range(1, 4):
            if i - q >= 0:
                v -= Ll[i][q] * z[i - q]
        z[i] = v / Ll[i][0]
    c = [0.0] * nc
    for i in range(nc - 1, -1, -1):
        v = z[i]
        for q in range(1, 4):
            if i + q < nc:
                v -= Ll[i + q][q] * c[i + q]
        c[i] = v / Ll[i][0]
    c = np.array(c)
    # piecewise-polynomial form: value and derivatives at the left end of every knot interval
    x = np.asarray(knots, dtype=float)
    derivs = []
    ck, tkk, kk = c, tk, 3
    for d in range(4):
        Nd, fd = _basis(tkk, x[:-1], kk)
        derivs.append(np.sum(Nd * ck[fd[:, None] + np.arange(kk + 1)], axis=1))
        if kk == 0:
            break
        # derivative spline: degree kk - 1 on tkk[1:-1]
        ck = kk * (ck[1:] - ck[:-1]) / (tkk[kk + 1:-1] - tkk[1:-kk - 1])
        tkk = tkk[1:-1]
        kk -= 1
    v0, v1, v2, v3 = derivs
    pieces = np.stack([v3 / 6.0, v2 / 2.0, v1, v0], axis=1)
    return x, pieces


def _fit(t: np.ndarray, y: np.ndarray, m: int):
    n = len(t)
    if n < 2:
        raise ValueError("a trajectory needs at least 2 samples")
    if n < 4:
        return interpolating_spline(t, y, natural=True)
    if m <= 1 or n < 4 * m:
        return interpolating_spline(t, y)
    knots = t[::m]
    if knots[-1] != t[-1]:
        # end exactly at the last sample; drop the last regular knot if it would be too close
        short = (t[-1] - knots[-1]) < 0.5 * (knots[1] - knots[0])
        knots = np.append(knots[:-1] if short else knots, t[-1])
    return lsq_spline(t, y, knots)


class _Axis:
    __slots__ = ("x", "c", "y0", "y1")

    def __init__(self, fit):
        x, c = fit
        self.x = np.ascontiguousarray(x, dtype=float)
        self.c = np.ascontiguousarray(c, dtype=float)
        self.y0 = float(c[0, 3])
        a, b, cc, d = c[-1]
        s = x[-1] - x[-2]
        self.y1 = float(((a * s + b) * s + cc) * s + d)


@kernel
def _axis_eval(X, C, Y, off, i, t):
    xs = off[i]
    nb = off[i + 1] - xs
    if t < X[xs]:
        return Y[2 * i], 0.0, 0.0
    if t > X[xs + nb - 1]:
        return Y[2 * i + 1], 0.0, 0.0
    # the piece: the largest j with X[j] <= t (at most the last piece); off[5 + i] remembers the
    # last one found, and time mostly moves on by a step, so a binary search is rarely needed
    j = off[5 + i]
    if not (0 <= j <= nb - 2 and X[xs + j] <= t and t < X[xs + j + 1]):
        if 0 <= j + 1 <= nb - 2 and X[xs + j + 1] <= t and t < X[xs + j + 2]:
            j = j + 1
        else:
            j = np.searchsorted(X[xs:xs + nb], t, side="right") - 1
            if j > nb - 2:
                j = nb - 2
        off[5 + i] = j
    r = xs - i + j                    # axis i has nb - 1 polynomial pieces
    a, b, c, d = C[r, 0], C[r, 1], C[r, 2], C[r, 3]
    s = t - X[xs + j]
    return (((a * s + b) * s + c) * s + d, (3.0 * a * s + 2.0 * b) * s + c, 6.0 * a * s + 2.0 * b)


@kernel("UniTuple(float64, 12)(float64[:], float64[:, :], int64[:], float64[:], float64)")
def traj_eval(X, C, off, Y, t):
    """(x, y, z, x', y', z', x'', y'', z'', psi, psi', psi'') at t from the packed splines:
    X the breakpoints of the four axes one after the other (axis i from off[i] to off[i+1]),
    C their cubic pieces (a, b, c, d) in the same order, Y the held values before / after;
    off[5:9] the piece each axis used last (a search hint: the result does not depend on it)."""
    x, xd, xdd = _axis_eval(X, C, Y, off, 0, t)
    y, yd, ydd = _axis_eval(X, C, Y, off, 1, t)
    z, zd, zdd = _axis_eval(X, C, Y, off, 2, t)
    p, pd, pdd = _axis_eval(X, C, Y, off, 3, t)
    return (x, y, z, xd, yd, zd, xdd, ydd, zdd, p, pd, pdd)


class TrajArrays(NamedTuple):
    """A trajectory's arrays traj_eval takes (knots X, coefficients C, offsets off, ends Y)."""
    X: np.ndarray
    C: np.ndarray
    off: np.ndarray
    Y: np.ndarray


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
        self.off = np.append(np.cumsum([0] + [len(a.x) for a in axes]), [0, 0, 0, 0]).astype(np.int64)
        self.Y = np.array([v for a in axes for v in (a.y0, a.y1)])

    @property
    def arrays(self) -> TrajArrays:
        return TrajArrays(self.X, self.C, self.off, self.Y)

    @property
    def duration(self) -> float:
        return self.t1

    def eval_flat(self, t: float):
        return traj_eval(self.X, self.C, self.off, self.Y, t)

    def eval(self, t: float):
        r = traj_eval(self.X, self.C, self.off, self.Y, t)
        return r[0:3], r[3:6], r[6:9], r[9], r[10], r[11]
