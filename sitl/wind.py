"""Dryden wind gusts (MIL-F-8785C shaping filters) and the gust-to-force model.

Shaping filters, driven by unit white noise, with T = L / V:
    H_u(s) = sigma_u sqrt(2 L_u / (pi V)) / (1 + T_u s)
    H_v(s) = sigma_v sqrt(L_v / (pi V)) (1 + sqrt(3) T_v s) / (1 + T_v s)^2
    H_w(s) = sigma_w sqrt(L_w / (pi V)) (1 + sqrt(3) T_w s) / (1 + T_w s)^2

Discretisation: each filter is put in state-space form and discretised exactly for white-noise
input (Phi = exp(A h), process covariance by Van Loan's method), so that the sampled process has
the continuous filter's stationary statistics at every step size. The output map is scaled so
that the stationary standard deviation of each component is exactly its sigma (the continuous
filter's own variance, computed from its Lyapunov equation; the Dryden gains above give sigma
only up to the PSD convention, so the scaling is computed, not assumed). The filter starts from
its stationary distribution, so there is no start-up transient.

Gust axes: u, v, w are taken along the world x, y, z axes (the vehicle flies near level; the
paper does not say which axes it used).

Gust-to-force model (not given by the paper, documented here and configurable):
    Delta = c * (w_gust - r * v_vehicle) * window(t)
with c = drag_coeff (N per m/s, per axis) and r = relative (0 by default: only the gust acts,
so that the disturbance is zero outside its window, as in the paper's figures; 1 makes it a
linear drag on the air-relative velocity while the window is open).
The window is [t_on, t_off] in flight time (seconds since arming).

Parameter sets: `preset: paper` uses the paper's numbers (L_u = L_v = 200 m, L_w = 50 m,
sigma_u = sigma_v = 1.06 m/s, sigma_w = 0.7 m/s); `preset: mil8785c` derives L and sigma
from altitude and W20 with the MIL-F-8785C low-altitude formulas.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from fc.common.jit import kernel

FT = 0.3048
KT = 0.514444


def mil8785c_low_altitude(altitude_m: float, w20_mps: float) -> dict:
    """Turbulence scales and intensities below 1000 ft (MIL-F-8785C)."""
    h = max(altitude_m / FT, 1.0)  # formulas are in feet
    base = 0.177 + 0.000823 * h
    lu = h / base ** 1.2
    sigma_w = 0.1 * w20_mps
    sigma_u = sigma_w / base ** 0.4
    return {"L_u": lu * FT, "L_v": lu * FT, "L_w": h * FT,
            "sigma_u": sigma_u, "sigma_v": sigma_u, "sigma_w": sigma_w}


PAPER = {"L_u": 200.0, "L_v": 200.0, "L_w": 50.0,
         "sigma_u": 1.06, "sigma_v": 1.06, "sigma_w": 0.7}


def expm(M) -> np.ndarray:
    """Matrix exponential by scaling and squaring of the Taylor series (the matrices here are
    at most 4 x 4 with small norm; numpy only, so that the simulator needs no scipy)."""
    M = np.asarray(M, dtype=float)
    nrm = float(np.max(np.sum(np.abs(M), axis=1))) if M.size else 0.0
    j = max(0, int(math.ceil(math.log2(nrm)))) if nrm > 1.0 else 0
    X = M / (2.0 ** j)
    E = np.eye(len(M))
    term = np.eye(len(M))
    for k in range(1, 40):
        term = term @ X / k
        E = E + term
        if float(np.max(np.abs(term))) <= 1e-18 * float(np.max(np.abs(E))):
            break
    for _ in range(j):
        E = E @ E
    return E


def solve_continuous_lyapunov(A, Q) -> np.ndarray:
    """X with A X + X A^T = Q, through the Kronecker form (small A)."""
    A = np.asarray(A, dtype=float)
    n = len(A)
    K = np.kron(np.eye(n), A) + np.kron(A, np.eye(n))
    x = np.linalg.solve(K, np.asarray(Q, dtype=float).reshape(-1, order="F"))
    X = x.reshape((n, n), order="F")
    return 0.5 * (X + X.T)


def shaping_filter(kind: str, sigma: float, L: float, V: float):
    """Continuous state-space (A, B, C, P) of one Dryden filter, output scaled to std sigma.

    P is the stationary state covariance for unit white noise (A P + P A^T + B B^T = 0).
    """
    T = L / V
    if kind == "u":
        A = np.array([[-1.0 / T]])
        B = np.array([[1.0]])
        C = np.array([[math.sqrt(2.0 * L / (math.pi * V)) / T]])
    else:
        k = math.sqrt(L / (math.pi * V))
        A = np.array([[0.0, 1.0], [-1.0 / T ** 2, -2.0 / T]])
        B = np.array([[0.0], [1.0]])
        C = np.array([[k / T ** 2, k * math.sqrt(3.0) / T]])
    P = solve_continuous_lyapunov(A, -B @ B.T)
    var = float((C @ P @ C.T)[0, 0])
    C = C * (sigma / math.sqrt(var))
    return A, B, C, P


def discretise(A, B, h: float):
    """Exact discretisation of x' = A x + B n, n unit white noise: (Phi, Qd)."""
    n = A.shape[0]
    M = np.zeros((2 * n, 2 * n))
    M[:n, :n] = -A
    M[:n, n:] = B @ B.T
    M[n:, n:] = A.T
    E = expm(M * h)
    Phi = E[n:, n:].T
    Qd = Phi @ E[:n, n:]
    Qd = 0.5 * (Qd + Qd.T)
    return Phi, Qd


def _psd_sqrt(Q):
    """A square root S with S S^T = Q for a symmetric positive semi-definite Q."""
    w, V = np.linalg.eigh(Q)
    return V * np.sqrt(np.clip(w, 0.0, None))


@dataclass
class WindConfig:
    preset: str = "paper"
    L_u: float = PAPER["L_u"]
    L_v: float = PAPER["L_v"]
    L_w: float = PAPER["L_w"]
    sigma_u: float = PAPER["sigma_u"]
    sigma_v: float = PAPER["sigma_v"]
    sigma_w: float = PAPER["sigma_w"]
    altitude: float = 4.0          # m, used by the mil8785c preset (and reported)
    w20: float = 15.0 * KT         # m/s, wind at 20 ft, mil8785c preset
    airspeed: float = 1.0          # m/s, V of the shaping filters
    drag_coeff: tuple = (1.0, 1.0, 1.0)   # N per m/s, per world axis
    relative: float = 0.0          # 0: gust only; 1: drag on air-relative velocity
    window: tuple = (160.0, 200.0)  # s of flight time; None = always on
    enabled: bool = True
    extra: dict = field(default_factory=dict)

    @classmethod
    def from_dict(cls, d: dict | None) -> "WindConfig":
        d = dict(d or {})
        known = set(cls.__dataclass_fields__) - {"extra"}
        unknown = set(d) - known
        if unknown:
            raise ValueError(f"unknown wind key(s): {sorted(unknown)}")
        preset = d.get("preset", "paper")
        base: dict = {}
        if preset == "paper":
            base = dict(PAPER)
        elif preset == "mil8785c":
            base = mil8785c_low_altitude(float(d.get("altitude", 4.0)),
                                         float(d.get("w20", 15.0 * KT)))
        else:
            raise ValueError(f"wind.preset must be 'paper' or 'mil8785c', got {preset!r}")
        base.update({k: v for k, v in d.items() if k in PAPER})
        cfg = cls(preset=preset, **{k: float(v) for k, v in base.items()})
        for k in ("altitude", "w20", "airspeed", "relative"):
            if k in d:
                setattr(cfg, k, float(d[k]))
        if "enabled" in d:
            cfg.enabled = bool(d["enabled"])
        if "drag_coeff" in d:
            c = d["drag_coeff"]
            c = [c, c, c] if isinstance(c, (int, float)) else list(c)
            if len(c) != 3:
                raise ValueError("wind.drag_coeff needs 1 or 3 numbers")
            cfg.drag_coeff = tuple(float(x) for x in c)
        if "window" in d:
            w = d["window"]
            if w is None:
                cfg.window = None
            else:
                w = [float(x) for x in w]
                if len(w) != 2 or w[1] < w[0]:
                    raise ValueError("wind.window must be [t_on, t_off] with t_off >= t_on")
                cfg.window = tuple(w)
        for k in ("L_u", "L_v", "L_w", "airspeed"):
            if not getattr(cfg, k) > 0:
                raise ValueError(f"wind.{k} must be > 0")
        for k in ("sigma_u", "sigma_v", "sigma_w"):
            if getattr(cfg, k) < 0:
                raise ValueError(f"wind.{k} must be >= 0")
        return cfg

    def as_dict(self) -> dict:
        return {"preset": self.preset, "L_u": self.L_u, "L_v": self.L_v, "L_w": self.L_w,
                "sigma_u": self.sigma_u, "sigma_v": self.sigma_v, "sigma_w": self.sigma_w,
                "altitude": self.altitude, "w20": self.w20, "airspeed": self.airspeed,
                "drag_coeff": list(self.drag_coeff), "relative": self.relative,
                "window": list(self.window) if self.window else None,
                "enabled": self.enabled}


class DrydenGust:
    """Seeded discrete Dryden gust generator: step() returns (u, v, w) in m/s."""

    def __init__(self, cfg: WindConfig, h: float, seed: int):
        self.h = h
        self.rng = np.random.default_rng(seed)
        self._blocks = []
        for kind, sigma, L in (("u", cfg.sigma_u, cfg.L_u), ("v", cfg.sigma_v, cfg.L_v),
                               ("w", cfg.sigma_w, cfg.L_w)):
            A, B, C, P = shaping_filter(kind, sigma, L, cfg.airspeed)
            Phi, Qd = discretise(A, B, h)
            Lq = _psd_sqrt(Qd)
            x0 = _psd_sqrt(P) @ self.rng.standard_normal(len(P))
            self._blocks.append((Phi, Lq, C[0].copy(), x0))
        # Unit-noise draws are taken in chunks for speed; the sequence is the same as one
        # draw per step from the same generator.
        self._chunk = []
        self._i = 0
        # the same matrices as plain floats for the 1 kHz step
        (Pu, Lu, Cu, xu), (Pv, Lv, Cv, xv), (Pw, Lw, Cw, xw) = self._blocks
        flat = lambda M: [float(x) for x in np.asarray(M).ravel()]   # noqa: E731
        self._f = tuple([float(Pu[0, 0]), float(Lu[0, 0]), float(Cu[0])] + flat(Pv) + flat(Lv)
                        + flat(Cv) + flat(Pw) + flat(Lw) + flat(Cw))
        self._x = (float(xu[0]), float(xv[0]), float(xv[1]), float(xw[0]), float(xw[1]))

    def _noise(self):
        if self._i >= len(self._chunk):
            self._chunk = [tuple(r) for r in self.rng.standard_normal((4096, 5)).tolist()]
            self._i = 0
        n = self._chunk[self._i]
        self._i += 1
        return n

    def step(self):
        """Advance one step; returns the gust (u, v, w) before the step."""
        self._x, g = dryden_step(self._f, self._x, self._noise())
        return g


@kernel("Tuple((UniTuple(float64, 5), UniTuple(float64, 3)))(UniTuple(float64, 23), "
        "UniTuple(float64, 5), UniTuple(float64, 5))")
def dryden_step(f, x, n):
    """One step of the three shaping filters, written out: the first-order u filter and the two
    second-order v, w filters. f = (phi_u, l_u, c_u, Phi_v (4), L_v (4), C_v (2), Phi_w (4),
    L_w (4), C_w (2)); x = (x_u, x_v (2), x_w (2)); n: five unit normal draws.
    Returns (x after the step, gust (u, v, w) before it)."""
    pu, lu, cu = f[0], f[1], f[2]
    xu, xv0, xv1, xw0, xw1 = x
    u = cu * xu
    v = f[11] * xv0 + f[12] * xv1
    w = f[21] * xw0 + f[22] * xw1
    xn = (pu * xu + lu * n[0],
          f[3] * xv0 + f[4] * xv1 + f[7] * n[1] + f[8] * n[2],
          f[5] * xv0 + f[6] * xv1 + f[9] * n[1] + f[10] * n[2],
          f[13] * xw0 + f[14] * xw1 + f[17] * n[3] + f[18] * n[4],
          f[15] * xw0 + f[16] * xw1 + f[19] * n[3] + f[20] * n[4])
    return xn, (u, v, w)


@kernel
def window_active(enabled, windowed, w0, w1, t):
    return enabled and ((not windowed) or (w0 <= t and t < w1))


@kernel
def gust_force(c, r, g, vel):
    """Delta = c (gust - r v), per axis, N."""
    return (c[0] * (g[0] - r * vel[0]), c[1] * (g[1] - r * vel[1]), c[2] * (g[2] - r * vel[2]))


WIN = "Tuple((boolean, boolean, float64, float64))"
V3 = "UniTuple(float64, 3)"
V5 = "UniTuple(float64, 5)"


@kernel("Tuple((" + V5 + ", " + V3 + ", " + V3 + "))(UniTuple(float64, 23), " + WIN + ", " + V3
        + ", float64, " + V5 + ", " + V5 + ", float64, " + V3 + ")")
def disturbance_step(f, win, c, r, x, n, t, vel):
    """One step of the disturbance at flight time t and vehicle velocity vel: the gust filters
    advance on the draws n; the force acts inside the window. Returns (x, Delta, gust); Delta and
    gust are zero outside the window."""
    x, g = dryden_step(f, x, n)
    if window_active(win[0], win[1], win[2], win[3], t):
        return x, gust_force(c, r, g, vel), g
    return x, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)


class Disturbance:
    """Gust generator + force model + window: force(t_flight, v) -> (Delta, gust)."""

    def __init__(self, cfg: WindConfig, h: float, seed: int):
        self.cfg = cfg
        self.gust = DrydenGust(cfg, h, seed)
        self.c = tuple(float(x) for x in cfg.drag_coeff)
        self.r = float(cfg.relative)
        w = cfg.window
        self._window = (bool(cfg.enabled), w is not None, float(w[0]) if w else 0.0,
                        float(w[1]) if w else 0.0)

    def active(self, t: float) -> bool:
        return window_active(*self._window, t)

    def step(self, t: float, vel):
        """Advance the gust one step; returns (force Delta (N), gust velocity (m/s))."""
        gu = self.gust
        gu._x, d, g = disturbance_step(gu._f, self._window, self.c, self.r, gu._x, gu._noise(), t,
                                       tuple(vel))
        return d, g
