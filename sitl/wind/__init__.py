"""The disturbance: a wind model (a plug-in) gives the gust velocity; the gust-to-force model and
the window turn it into the force Delta of eq. (1).

Gust-to-force model (not given by the paper, documented here and configurable):
    Delta = c * (w_gust - r * v_vehicle) * window(t)
with c = drag_coeff (N per m/s, per axis) and r = relative (0 by default: only the gust acts,
so that the disturbance is zero outside its window, as in the paper's figures; 1 makes it a
linear drag on the air-relative velocity while the window is open).
The window is [t_on, t_off] in flight time (seconds since arming).

Wind models, chosen by `wind.model` in the config: dryden (default, dryden.py), constant
(constant.py). A model is a module with ID, NAME, KEYS (its config keys), N_PARAMS, N_STATE,
N_DRAWS (its constants, state and unit normal draws per step, with named offsets inside),
configure(cfg, d), as_dict(cfg), describe(cfg), setup(cfg, h, rng) -> (constants, state), and
the kernel step(f, x, n) -> (state after the step, gust (u, v, w)), a pure function of its
constants f, state x and draws n (tuples of MAX_PARAMS, MAX_STATE, MAX_DRAWS, its own first; the
state it returns keeps x's length). Adding one: the module, and a line in MODELS below (or its
name in the environment variable QUAD_WIND_MODELS).

The disturbance's constants are a section of the simulator's array P (layout W_* below) and its
state a section of X.
"""
from __future__ import annotations

import importlib
from dataclasses import dataclass, field

import numpy as np

from fc.common.jit import kernel, plugin_modules

from . import constant, dryden
from .dryden import (KT, PAPER, DrydenGust, discretise, expm, mil8785c_low_altitude,  # noqa: F401
                     shaping_filter, solve_continuous_lyapunov)

MODELS = [dryden, constant]                         # the registration: one line each
MODELS += [importlib.import_module(m) for m in plugin_modules("QUAD_WIND_MODELS")]
MAX_MODELS = 4
MAX_PARAMS, MAX_STATE, MAX_DRAWS = 24, 6, 6      # a model's constants, state and draws, at most
BY_NAME = {m.NAME: m for m in MODELS}
if len(MODELS) > MAX_MODELS or len(BY_NAME) != len(MODELS) or len({m.ID for m in MODELS}) != len(MODELS):
    raise ImportError("sitl.wind: wind models need unique names and IDs, at most "
                      f"{MAX_MODELS} (the dispatch's slots)")
for _m in MODELS:
    if _m.N_PARAMS > MAX_PARAMS or _m.N_STATE > MAX_STATE or _m.N_DRAWS > MAX_DRAWS:
        raise ImportError(f"wind model {_m.NAME}: at most {MAX_PARAMS} constants, {MAX_STATE} states, "
                          f"{MAX_DRAWS} draws a step")

# the disturbance's section of the simulator's constants P: window (enabled, windowed, t_on,
# t_off), force model c (3) and r, the model's ID, then the model's own constants
W_ENABLED, W_WINDOWED, W_T_ON, W_T_OFF, W_C, W_R, W_MODEL, W_PARAMS = 0, 1, 2, 3, 4, 7, 8, 9
W_LEN = W_PARAMS + MAX_PARAMS
WX_LEN = MAX_STATE                                   # its section of the state X


@dataclass
class WindConfig:
    model: str = "dryden"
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
    extra: dict = field(default_factory=dict)   # other models' settings

    GENERAL = ("model", "drag_coeff", "relative", "window", "enabled")

    @classmethod
    def from_dict(cls, d: dict | None) -> "WindConfig":
        d = dict(d or {})
        cfg = cls()
        name = d.get("model", "dryden")
        if name not in BY_NAME:
            raise ValueError(f"wind.model must be one of {', '.join(BY_NAME)}, got {name!r}")
        cfg.model = name
        model = BY_NAME[name]
        unknown = set(d) - set(cls.GENERAL) - set(model.KEYS)
        if unknown:
            raise ValueError(f"unknown wind key(s) for the {name} model: {sorted(unknown)}")
        model.configure(cfg, {k: v for k, v in d.items() if k in model.KEYS})
        if name != "dryden":
            dryden.configure(cfg, {})       # the Dryden fields keep their defaults
        if "relative" in d:
            cfg.relative = float(d["relative"])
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
        return cfg

    def as_dict(self) -> dict:
        return {"model": self.model, **BY_NAME[self.model].as_dict(self),
                "drag_coeff": list(self.drag_coeff), "relative": self.relative,
                "window": list(self.window) if self.window else None, "enabled": self.enabled}

    def describe(self) -> list:
        """Rows (what, value) for the report: the model's, then the force model's and window's."""
        return BY_NAME[self.model].describe(self) + [
            ("Gust-to-force model", f"Delta = c (gust - {self.relative:g} v), c = {list(self.drag_coeff)} N/(m/s)"),
            ("Disturbance window", f"{list(self.window) if self.window else 'always'} s of flight time")]


def pack(cfg: WindConfig, h: float, seed: int):
    """The disturbance's sections of P and X for step h, its generator (seeded; the model's
    initial state is drawn from it first) and the model's draws per step."""
    model = BY_NAME[cfg.model]
    rng = np.random.default_rng(seed)
    f, x = model.setup(cfg, h, rng)
    w = cfg.window
    P = np.zeros(W_LEN)
    P[W_ENABLED:W_T_OFF + 1] = (1.0 if cfg.enabled else 0.0, 1.0 if w is not None else 0.0,
                                float(w[0]) if w else 0.0, float(w[1]) if w else 0.0)
    P[W_C:W_C + 3] = cfg.drag_coeff
    P[W_R] = cfg.relative
    P[W_MODEL] = model.ID
    P[W_PARAMS:W_PARAMS + len(f)] = f
    X = np.zeros(WX_LEN)
    X[:len(x)] = x
    return P, X, rng, model.N_DRAWS




_SLOTS = (MODELS + [MODELS[0]] * MAX_MODELS)[:MAX_MODELS]
M0, M1, M2, M3 = _SLOTS             # module globals: numba folds them into wind_step


@kernel(inline=True)
def wind_step(model, f, x, n):
    """The wind model `model` on its constants f, state x, draws n: (state, gust)."""
    if model == M0.ID:
        return M0.step(f, x, n)
    if model == M1.ID:
        return M1.step(f, x, n)
    if model == M2.ID:
        return M2.step(f, x, n)
    return M3.step(f, x, n)


@kernel
def window_active(enabled, windowed, w0, w1, t):
    return enabled and ((not windowed) or (w0 <= t and t < w1))


@kernel
def gust_force(c, r, g, vel):
    """Delta = c (gust - r v), per axis, N."""
    return (c[0] * (g[0] - r * vel[0]), c[1] * (g[1] - r * vel[1]), c[2] * (g[2] - r * vel[2]))


@kernel(inline=True)
def disturbance_step(P, p, X, x, noise, j, t, vel):
    """One step of the disturbance (its section of the constants at P[p:], of the state at X[x:])
    at flight time t and vehicle velocity vel: the wind model advances on the draws noise[j];
    the force acts inside the window. Returns (Delta, gust), both zero outside the window."""
    q = p + W_PARAMS
    f = (P[q], P[q + 1], P[q + 2], P[q + 3], P[q + 4], P[q + 5], P[q + 6], P[q + 7], P[q + 8], P[q + 9],
         P[q + 10], P[q + 11], P[q + 12], P[q + 13], P[q + 14], P[q + 15], P[q + 16], P[q + 17],
         P[q + 18], P[q + 19], P[q + 20], P[q + 21], P[q + 22], P[q + 23])
    xs = (X[x], X[x + 1], X[x + 2], X[x + 3], X[x + 4], X[x + 5])
    n = (noise[j, 0], noise[j, 1], noise[j, 2], noise[j, 3], noise[j, 4], noise[j, 5])
    xs, g = wind_step(P[p + W_MODEL], f, xs, n)
    X[x], X[x + 1], X[x + 2], X[x + 3], X[x + 4], X[x + 5] = xs
    if window_active(P[p + W_ENABLED] != 0.0, P[p + W_WINDOWED] != 0.0, P[p + W_T_ON], P[p + W_T_OFF], t):
        c = (P[p + W_C], P[p + W_C + 1], P[p + W_C + 2])
        return gust_force(c, P[p + W_R], g, vel), g
    return (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)
