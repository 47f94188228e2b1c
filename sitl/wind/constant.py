"""A steady wind: the gust velocity is a constant vector (m/s, world x, y, z), `mean` in the
config (`wind: {model: constant, mean: [1.0, 0.0, 0.0]}`). It takes no random draws, so runs of
every seed are the same. A wind model of sitl.wind, the smallest one: a template for others."""
from __future__ import annotations

from fc.common.jit import kernel

ID = 1
NAME = "constant"
KEYS = ("mean",)
F_MEAN = 0                 # constants: the wind vector (3)
N_PARAMS = 3
N_STATE = 0
N_DRAWS = 0


def configure(cfg, d: dict):
    m = d.get("mean", [0.0, 0.0, 0.0])
    m = [m, m, m] if isinstance(m, (int, float)) else list(m)
    if len(m) != 3:
        raise ValueError("wind.mean needs 1 or 3 numbers (m/s along world x, y, z)")
    cfg.extra["mean"] = tuple(float(x) for x in m)


def as_dict(cfg) -> dict:
    return {"mean": list(cfg.extra["mean"])}


def describe(cfg) -> list:
    return [("Wind model", f"constant wind {list(cfg.extra['mean'])} m/s along world x, y, z")]


def setup(cfg, h: float, rng):
    return list(cfg.extra["mean"]), []


@kernel
def step(f, x, n):
    return x, (f[F_MEAN], f[F_MEAN + 1], f[F_MEAN + 2])
