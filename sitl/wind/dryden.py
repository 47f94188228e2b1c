"""Dryden wind gusts: the MIL-F-8785C shaping filters, driven by unit white noise, T = L / V:

    H_u(s) = sigma_u sqrt(2 L_u / (pi V)) / (1 + T_u s)
    H_v(s) = sigma_v sqrt(L_v / (pi V)) (1 + sqrt(3) T_v s) / (1 + T_v s)^2
    H_w(s) = sigma_w sqrt(L_w / (pi V)) (1 + sqrt(3) T_w s) / (1 + T_w s)^2

Discretisation: each filter is put in state-space form and discretised exactly for white-noise
input (Phi = exp(A h), process covariance by Van Loan's method), so that the sampled process has
the continuous filter's stationary statistics at every step size. The output map is scaled so
that the stationary standard deviation of each component is exactly its sigma (the continuous
filter's own variance, computed from its Lyapunov equation; the Dryden gains above give sigma
only up to the PSD convention, so the scaling is computed, not assumed). The filter starts from
its stationary distribution, so there is no start-up transient. Gust axes: u, v, w along the
world x, y, z (the vehicle flies near level; the paper does not say which axes it used).

Parameter sets: `preset: paper` uses the paper's numbers (L_u = L_v = 200 m, L_w = 50 m,
sigma_u = sigma_v = 1.06 m/s, sigma_w = 0.7 m/s); `preset: mil8785c` derives L and sigma
from altitude and W20 with the MIL-F-8785C low-altitude formulas.

A wind model of sitl.wind: its constants (F_*) and state (S_*) layouts below, 5 unit draws a step.
"""
from __future__ import annotations

import math

import numpy as np

from fc.common.jit import kernel

ID = 0
NAME = "dryden"
KEYS = ("preset", "L_u", "L_v", "L_w", "sigma_u", "sigma_v", "sigma_w", "altitude", "w20", "airspeed")
# constants: the u filter (1st order: phi, noise gain, output gain), then the v and w filters
# (2nd order: Phi 2x2, noise gain L 2x2, output map C 1x2; row-major)
F_PU, F_LU, F_CU = 0, 1, 2
F_PHIV, F_LV, F_CV = 3, 7, 11
F_PHIW, F_LW, F_CW = 13, 17, 21
N_PARAMS = 23
S_U, S_V, S_W = 0, 1, 3            # filter states: x_u, x_v (2), x_w (2)
N_STATE = 5
N_DRAWS = 5                        # unit normal draws a step: u, v (2), w (2)

FT = 0.3048
KT = 0.514444
PAPER = {"L_u": 200.0, "L_v": 200.0, "L_w": 50.0,
         "sigma_u": 1.06, "sigma_v": 1.06, "sigma_w": 0.7}


def mil8785c_low_altitude(altitude_m: float, w20_mps: float) -> dict:
    """Turbulence scales and intensities below 1000 ft (MIL-F-8785C)."""
    h = max(altitude_m / FT, 1.0)  # formulas are in feet
    base = 0.177 + 0.000823 * h
    lu = h / base ** 1.2
    sigma_w = 0.1 * w20_mps
    sigma_u = sigma_w / base ** 0.4
    return {"L_u": lu * FT, "L_v": lu * FT, "L_w": h * FT,
            "sigma_u": sigma_u, "sigma_v": sigma_u, "sigma_w": sigma_w}


def configure(cfg, d: dict):
    """Set the Dryden fields of a WindConfig from the config mapping d (its KEYS)."""
    preset = d.get("preset", "paper")
    if preset == "paper":
        base = dict(PAPER)
    elif preset == "mil8785c":
        base = mil8785c_low_altitude(float(d.get("altitude", 4.0)), float(d.get("w20", 15.0 * KT)))
    else:
        raise ValueError(f"wind.preset must be 'paper' or 'mil8785c', got {preset!r}")
    base.update({k: v for k, v in d.items() if k in PAPER})
    cfg.preset = preset
    for k, v in base.items():
        setattr(cfg, k, float(v))
    for k in ("altitude", "w20", "airspeed"):
        if k in d:
            setattr(cfg, k, float(d[k]))
    for k in ("L_u", "L_v", "L_w", "airspeed"):
        if not getattr(cfg, k) > 0:
            raise ValueError(f"wind.{k} must be > 0")
    for k in ("sigma_u", "sigma_v", "sigma_w"):
        if getattr(cfg, k) < 0:
            raise ValueError(f"wind.{k} must be >= 0")


def as_dict(cfg) -> dict:
    return {k: getattr(cfg, k) for k in KEYS}


def describe(cfg) -> list:
    """Rows (what, value) for the report's table of the choices the paper leaves open."""
    return [("Dryden parameter set", f"{cfg.preset}: L_u = {cfg.L_u:.4g} m, L_v = {cfg.L_v:.4g} m, "
             f"L_w = {cfg.L_w:.4g} m, sigma = ({cfg.sigma_u:.3g}, {cfg.sigma_v:.3g}, {cfg.sigma_w:.3g}) m/s"),
            ("Dryden airspeed V", f"{cfg.airspeed:g} m/s"),
            ("Gust axes", "u, v, w along world x, y, z")]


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


def setup(cfg, h: float, rng):
    """The constants (N_PARAMS) and the initial state (N_STATE, drawn from the stationary
    distribution with rng: u first, then v, then w) of the filters at step h."""
    blocks = []
    for kind, sigma, L in (("u", cfg.sigma_u, cfg.L_u), ("v", cfg.sigma_v, cfg.L_v),
                           ("w", cfg.sigma_w, cfg.L_w)):
        A, B, C, P = shaping_filter(kind, sigma, L, cfg.airspeed)
        Phi, Qd = discretise(A, B, h)
        x0 = _psd_sqrt(P) @ rng.standard_normal(len(P))
        blocks.append((Phi, _psd_sqrt(Qd), C[0].copy(), x0))
    (Pu, Lu, Cu, xu), (Pv, Lv, Cv, xv), (Pw, Lw, Cw, xw) = blocks
    flat = lambda M: [float(x) for x in np.asarray(M).ravel()]   # noqa: E731
    f = [float(Pu[0, 0]), float(Lu[0, 0]), float(Cu[0])] + flat(Pv) + flat(Lv) + flat(Cv) \
        + flat(Pw) + flat(Lw) + flat(Cw)
    assert len(f) == N_PARAMS
    return f, [float(xu[0]), float(xv[0]), float(xv[1]), float(xw[0]), float(xw[1])]


@kernel
def step(f, x, n):
    """One step of the three filters on the unit draws n: constants f, state x (tuples, the
    layouts above first); returns (the state after the step, the gust (u, v, w) before it)."""
    xu, xv0, xv1, xw0, xw1 = x[S_U], x[S_V], x[S_V + 1], x[S_W], x[S_W + 1]
    u = f[F_CU] * xu
    v = f[F_CV] * xv0 + f[F_CV + 1] * xv1
    w = f[F_CW] * xw0 + f[F_CW + 1] * xw1
    xn = (f[F_PU] * xu + f[F_LU] * n[0],
          f[F_PHIV] * xv0 + f[F_PHIV + 1] * xv1 + f[F_LV] * n[1] + f[F_LV + 1] * n[2],
          f[F_PHIV + 2] * xv0 + f[F_PHIV + 3] * xv1 + f[F_LV + 2] * n[1] + f[F_LV + 3] * n[2],
          f[F_PHIW] * xw0 + f[F_PHIW + 1] * xw1 + f[F_LW] * n[3] + f[F_LW + 1] * n[4],
          f[F_PHIW + 2] * xw0 + f[F_PHIW + 3] * xw1 + f[F_LW + 2] * n[3] + f[F_LW + 3] * n[4])
    return xn + x[N_STATE:], (u, v, w)


class DrydenGust:
    """Seeded discrete Dryden gust generator alone: step() returns (u, v, w) in m/s."""

    BLOCK = 4096        # unit draws are taken in blocks; the sequence is one draw a step

    def __init__(self, cfg, h: float, seed: int):
        self.h = h
        self.rng = np.random.default_rng(seed)
        f, x = setup(cfg, h, self.rng)
        self.f, self.x = tuple(f), tuple(x)
        self.noise = []
        self.j = self.BLOCK

    def step(self):
        """Advance one step; returns the gust (u, v, w) before the step."""
        if self.j >= self.BLOCK:
            self.noise = [tuple(r) for r in self.rng.standard_normal((self.BLOCK, N_DRAWS)).tolist()]
            self.j = 0
        self.x, g = step(self.f, self.x, self.noise[self.j])
        self.j += 1
        return g
