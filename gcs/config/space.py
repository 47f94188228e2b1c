"""A sensitivity space: configs/sensitivity/*.yaml, the open constants of the paper's scenario,
each with a plausible range and where that range comes from, and the experiments flown over it.

    name: paper
    experiments: [../experiments/paper_circle.yaml, ../experiments/paper_rose.yaml]
    seeds: 1-8                  # paired: the same gust realisations at every point
    duration: 500               # default: the experiments'
    morris: {trajectories: 4, levels: 4, seed: 1}
    sobol: {n: 8, factors: 3, seed: 1}      # Sobol over the `factors` that Morris ranks first
    calibrate: {evaluations: 24, factors: 2}  # readings tried; factors calibrated per experiment
    factors:
      drag:                     # one open constant
        target: wind.drag_coeff # what it sets (TARGETS below)
        range: [0.25, 4.0]
        default: 1.0            # our reading (the value the experiments fly)
        log: true               # sampled uniformly in its logarithm
        source: "..."           # where the range comes from
      ismc_form: {target: params.ISMC_FORM, levels: [0, 1], default: 0, controllers: [ISMC], source: ...}
      rho: {target: params.scale, params: [Z_RHO, PHI_RHO], range: [0.5, 2], default: 1, ...}

A factor is sampled as u in [0, 1] (SALib's unit cube) and read as a value by `value(f, u)`;
gcs.config.reading's `configure(exp, factors, reading)` gives the simulator config and FC
parameters of a run at that reading. `controllers` says which laws a factor acts on
(default all): a run of another law does not depend on it, so its runs are shared
(`effective`), and an experiment that flies none of them leaves the factor out.
"""
from __future__ import annotations

import dataclasses
import math
import os
from dataclasses import dataclass

from fc.param_table import BY_NAME, PARAMS, ParamError, ParamStore
from gcs.config.campaign import parse_seeds
from gcs.config.experiment import load as load_experiment, load_yaml
from gcs.config.space_bounds import BOUNDS, DESIGN_MAX, POSITIVE, RUNS_MAX, design_runs, trajectory_problem
from gcs.config.trajectories import check_duration
from gcs.errors import ConfigError

# what a factor can set: its target and what the value means
TARGETS = {
    "wind.drag_coeff": "c of the gust force Delta = c (gust - r v), N per m/s, on every axis",
    "wind.drag_z": "c on the vertical axis alone, N per m/s",
    "wind.relative": "r, the air-relative velocity term of the gust force (0 gust only, 1 full drag)",
    "wind.airspeed": "V of the Dryden shaping filters, m/s",
    "wind.sigma_scale": "the Dryden intensities sigma_u, sigma_v, sigma_w, times this",
    "wind.window_start": "the gust window's start, s of flight (its length kept)",
    "wind.window_length": "the gust window's length, s",
    "initial.offset_scale": "the initial position's offset from the reference's start, times this",
    "params.scale": "the listed FC parameters, each times this",
    "vehicle.motor_tau_scale": "every motor's time constants (up and down), times this",
    "sensors.noise_scale": "every sensor's white noise (gyro, accelerometer, magnetometer, barometer, GPS), times this",
    "trajectory.NAME": "a number of the experiment's reference (configs/trajectories/): the rose's a or omega",
}
KEYS = {"target", "range", "default", "log", "levels", "params", "controllers", "experiments", "source"}


@dataclass(frozen=True)
class Factor:
    name: str
    target: str
    lo: float
    hi: float
    default: float
    log: bool = False
    levels: tuple = ()          # a discrete factor's values (u in [0, 1] picks one)
    params: tuple = ()          # params.scale: the parameters it multiplies; params.NAME: (NAME,)
    controllers: tuple = ()     # the laws it acts on (empty: all)
    source: str = ""
    experiments: tuple = ()     # the experiments it belongs to (empty: all; the paper fixes the circle)

    def acts_on(self, controller: str) -> bool:
        return not self.controllers or controller in self.controllers

    def describe(self) -> str:
        rng = (" or ".join(f"{v:g}" for v in self.levels) if self.levels else
               f"{self.lo:g} .. {self.hi:g}" + (" (log)" if self.log else ""))
        return rng


@dataclass(frozen=True)
class Space:
    name: str
    path: str
    experiments: tuple          # gcs.config.experiment.Experiment, each
    seeds: tuple
    duration: float
    factors: tuple              # Factor, each
    claims_as: dict             # experiment name -> the paper experiment whose claims it tests
    morris: dict
    sobol: dict
    calibrate: dict

    wind_window: tuple | None = None    # --wind-window: the gusts moved in every experiment

    def factors_for(self, exp) -> tuple:
        """The factors that can change a run of exp (`unseen` says why the others cannot)."""
        out = self.unseen(exp)
        return tuple(f for f in self.factors if f.name not in out)

    def cannot_see(self, exp) -> list:
        """The gust factors of exp that no gust inside these runs lets act (a subset of unseen's):
        what an analysis is blind to here, as opposed to factors of laws or experiments not flown."""
        return [n for n, why in self.unseen(exp).items() if n not in self._other(exp)]

    def unseen(self, exp) -> dict:
        """The factors that cannot change any run of exp, each with the reason: it acts on no law
        the experiment flies, belongs to another experiment, or is a gust factor while no gust can
        act inside these runs (the window beyond the mission at every reading, or the wind off).
        An analysis leaves them out of its designs and says so (their Morris effect would be 0 by
        construction, not by the physics)."""
        out = {}
        w = exp.sitl.wind
        starts = [f for f in self.factors if f.target == "wind.window_start" and f.name not in self._other(exp)]
        earliest = (min([f.lo for f in starts] + [w.window[0]]) if starts else w.window[0]) if w.window else None
        for f in self.factors:
            why = self._other(exp).get(f.name)
            if why is None and f.target.startswith("wind."):
                if not w.enabled:
                    why = "the wind is disabled in the experiment's simulator config"
                elif earliest is not None and earliest >= self.duration:
                    why = (f"no gust can act in these {self.duration:g} s runs: the gust window starts at "
                           f"{earliest:g} s at the earliest; move it with --wind-window")
            if why:
                out[f.name] = why
        return out

    def _other(self, exp) -> dict:
        out = {}
        for f in self.factors:
            if f.experiments and exp.name not in f.experiments:
                out[f.name] = f"a factor of {', '.join(f.experiments)} only"
            elif not any(f.acts_on(c) for c in exp.controllers):
                out[f.name] = f"acts on {', '.join(f.controllers)} only, which {exp.name} does not fly"
        return out

    def gust_note(self, exp) -> str | None:
        """A sentence when the gusts act over only part of their window in these runs."""
        w = exp.sitl.wind
        if not w.enabled or not w.window:
            return None
        on, off = w.window
        if off > self.duration > on:
            return (f"only {self.duration - on:g} s of the gust window {on:g}-{off:g} s fall inside these "
                    f"{self.duration:g} s runs")
        return None


def value(f: Factor, u: float) -> float:
    """The factor's value at u in [0, 1]: linear or logarithmic in its range, or a level."""
    u = min(max(float(u), 0.0), 1.0)
    if f.levels:
        return float(f.levels[min(int(u * len(f.levels)), len(f.levels) - 1)])
    if f.log:
        return f.lo * (f.hi / f.lo) ** u
    return f.lo + (f.hi - f.lo) * u


def unit(f: Factor, v: float) -> float:
    """value's inverse (a level: the middle of its share of [0, 1])."""
    if f.levels:
        i = list(f.levels).index(v)
        return (i + 0.5) / len(f.levels)
    if f.log:
        return math.log(v / f.lo) / math.log(f.hi / f.lo)
    return (v - f.lo) / (f.hi - f.lo)


def defaults(factors) -> dict:
    return {f.name: f.default for f in factors}


def effective(factors, reading: dict, controller: str) -> dict:
    """The reading as a run of `controller` sees it: factors that do not act on it at default."""
    return {f.name: (reading.get(f.name, f.default) if f.acts_on(controller) else f.default) for f in factors}


def _num(d, key, where):
    try:
        return float(d[key])
    except (TypeError, ValueError):
        raise ConfigError(f"{where}.{key}: a number, got {d[key]!r}") from None


def _factor(name, d, where) -> Factor:
    if not isinstance(d, dict):
        raise ConfigError(f"{where}: a mapping (target, range or levels, default, source)")
    bad = set(d) - KEYS
    if bad:
        raise ConfigError(f"{where}: unknown key(s) {sorted(bad)} (known: {', '.join(sorted(KEYS))})")
    t = d.get("target")
    if not isinstance(t, str) or (t not in TARGETS and not t.startswith(("params.", "trajectory."))):
        raise ConfigError(f"{where}.target: one of {', '.join(TARGETS)} or params.NAME, got {t!r}")
    params = ()
    if t == "params.scale":
        ps = d.get("params")
        if not isinstance(ps, list) or not ps:
            raise ConfigError(f"{where}.params: the FC parameters it scales, a list")
        params = tuple(ps)
    elif t.startswith("params."):
        params = (t[len("params."):],)
    for p in params:
        if p not in BY_NAME:
            raise ConfigError(f"{where}: {p} is not an FC parameter")
    if not str(d.get("source", "")).strip():
        raise ConfigError(f"{where}.source: say where the range comes from")
    if "default" not in d:
        raise ConfigError(f"{where}.default: our reading (the value the experiments fly)")
    default = _num(d, "default", where)
    if "levels" in d:
        lv = d["levels"]
        if not isinstance(lv, list) or not 2 <= len(lv) <= 64:
            raise ConfigError(f"{where}.levels: a list of 2 to 64 values")
        if any(isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x) for x in lv):
            raise ConfigError(f"{where}.levels: finite numbers, got {lv!r}")
        levels = tuple(float(x) for x in lv)
        lo, hi = min(levels), max(levels)
        if default not in levels:
            raise ConfigError(f"{where}.default {default:g} is not one of its levels")
    else:
        r = d.get("range")
        if not isinstance(r, list) or len(r) != 2:
            raise ConfigError(f"{where}.range: [low, high]")
        lo, hi = _num({"range[0]": r[0]}, "range[0]", where), _num({"range[1]": r[1]}, "range[1]", where)
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
            raise ConfigError(f"{where}.range: low < high, both finite, got {r}")
        if not lo <= default <= hi:
            raise ConfigError(f"{where}.default {default:g} is outside its range {lo:g} .. {hi:g}")
        if d.get("log") and lo <= 0:
            raise ConfigError(f"{where}: a log range needs low > 0")
        levels = ()
    if not math.isfinite(default):
        raise ConfigError(f"{where}.default: a finite number, got {default!r}")
    if t in BOUNDS:
        a, b = BOUNDS[t]
        if not (a <= lo and hi <= b) or (t in POSITIVE and lo <= 0):
            raise ConfigError(f"{where}: {t} takes values in {'(' if t in POSITIVE else '['}{a:g}, {b:g}], got "
                              f"{lo:g} .. {hi:g} ({TARGETS[t]})")
    f = Factor(name, t, lo, hi, default, bool(d.get("log", False)), levels, params,
               tuple(d.get("controllers") or ()), str(d["source"]).strip(), tuple(d.get("experiments") or ()))
    if t.startswith("params.") and t != "params.scale":     # every value must be one the FC takes
        for v in (levels or (lo, hi)):
            try:
                ParamStore().set(params[0], v)
            except (ParamError, TypeError, ValueError) as e:
                raise ConfigError(f"{where}: {e}") from None
    return f


def _section(d, key, want: dict, where):
    s = d.get(key) or {}
    if not isinstance(s, dict) or set(s) - set(want):
        raise ConfigError(f"{where}.{key}: a mapping of {', '.join(want)}")
    out = dict(want)
    for k, v in s.items():
        top = DESIGN_MAX.get(key, {}).get(k)
        if isinstance(v, bool) or not isinstance(v, int) or v < 1 or (top is not None and v > top):
            raise ConfigError(f"{where}.{key}.{k}: a whole number from 1 to {top if top is not None else 'any'}, "
                              f"got {v!r}")
        out[k] = v
    if key == "morris" and out["levels"] < 2:
        raise ConfigError(f"{where}.morris.levels: at least 2")
    if key == "sobol" and out["n"] & (out["n"] - 1):
        raise ConfigError(f"{where}.sobol.n: a power of two (Saltelli's sample), got {out['n']}")
    return out


def moved(factors, window) -> tuple:
    """The factors after --wind-window T_ON T_OFF: a gust-start factor's range and default move
    with the window (its range is read about the paper's start), a gust-length factor's default
    is the new length (refused outside its range)."""
    if window is None:
        return tuple(factors)
    on, off = window
    out = []
    for f in factors:
        if f.target == "wind.window_start":
            d = on - f.default
            f = dataclasses.replace(f, lo=f.lo + d, hi=f.hi + d, default=on,
                                    source=f"{f.source} (moved with --wind-window by {d:+g} s)")
            if f.lo < 0:
                raise ConfigError(f"--wind-window {on:g} {off:g}: factor {f.name} would start the gusts before "
                                  f"0 s ({f.lo:g}); move the window later")
        elif f.target == "wind.window_length":
            if not f.lo <= off - on <= f.hi:
                raise ConfigError(f"--wind-window {on:g} {off:g}: its length {off - on:g} s lies outside factor "
                                  f"{f.name}'s range {f.lo:g} .. {f.hi:g}")
            f = dataclasses.replace(f, default=off - on)
        out.append(f)
    return tuple(out)


def load(path: str, seeds=None, duration=None, wind_window=None) -> Space:
    path = os.path.abspath(path)
    d = load_yaml(path)
    where = os.path.basename(path)
    bad = set(d) - {"name", "experiments", "seeds", "duration", "morris", "sobol", "calibrate", "factors"}
    if bad:
        raise ConfigError(f"{where}: unknown key(s) {sorted(bad)}")
    ex = d.get("experiments")
    if not isinstance(ex, list) or not ex:
        raise ConfigError(f"{where}.experiments: a list of experiment configs")
    exps, claims_as = [], {}
    for i, e in enumerate(ex):      # a path, or {config: path, claims: paper_circle}
        c = e.get("config") if isinstance(e, dict) else e
        if not isinstance(c, str) or (isinstance(e, dict) and set(e) - {"config", "claims"}):
            raise ConfigError(f"{where}.experiments[{i + 1}]: a config's path, or {{config: PATH, claims: NAME}}")
        exps.append(load_experiment(os.path.join(os.path.dirname(path), c)))
        if isinstance(e, dict) and e.get("claims"):     # checked by gcs.runs.sensitivity.Flights
            claims_as[exps[-1].name] = str(e["claims"])
    exps = tuple(e.with_wind_window(wind_window) for e in exps) if wind_window is not None else tuple(exps)
    try:
        sd = parse_seeds(str(seeds if seeds is not None else d.get("seeds", "1-8")))
    except ValueError as e:
        raise ConfigError(f"{where}.seeds: {e}") from None
    try:
        dur = check_duration(duration if duration is not None else d.get("duration", exps[0].duration))
    except ValueError as e:
        raise ConfigError(f"{where}.duration: {e}") from None
    fs = d.get("factors")
    if not isinstance(fs, dict) or not fs:
        raise ConfigError(f"{where}.factors: a mapping of factor names to their declarations")
    factors = moved(tuple(_factor(str(n), v, f"{where}.factors.{n}") for n, v in fs.items()), wind_window)
    for f in factors:
        bad = set(f.experiments) - {e.name for e in exps}
        if bad:
            raise ConfigError(f"{where}.factors.{f.name}.experiments: {', '.join(sorted(bad))} not among the "
                              f"space's ({', '.join(e.name for e in exps)})")
        for e in exps:
            if not any(f.acts_on(c) for c in e.controllers) or (f.experiments and e.name not in f.experiments):
                continue
            if f.target.startswith("vehicle.") and not e.sitl.rotor_level:
                raise ConfigError(f"{where}.factors.{f.name}: {e.name}'s vehicle has no motors")
            if f.target.startswith("sensors.") and e.sitl.sensors is None:
                raise ConfigError(f"{where}.factors.{f.name}: {e.name} flies on the true state, no sensors")
            if f.target.startswith("wind.window") and not e.sitl.wind.window:
                raise ConfigError(f"{where}.factors.{f.name}: {e.name}'s gusts have no window")
            if f.target.startswith("trajectory."):
                k = f.target[len("trajectory."):]
                if k not in getattr(e.trajectory_obj, "__dataclass_fields__", {}):
                    raise ConfigError(f"{where}.factors.{f.name}: {e.name}'s trajectory has no {k!r} (it has "
                                      f"{', '.join(e.trajectory_obj.__dataclass_fields__)})")
                why = trajectory_problem(e, f, dur)
                if why:
                    raise ConfigError(f"{where}.factors.{f.name}: {why}")
            if f.target == "params.scale":
                for p in f.params:
                    base = float(e.params.get(p, PARAMS[BY_NAME[p]].default))
                    for v in (f.levels or (f.lo, f.hi)):
                        try:
                            ParamStore().set(p, base * v)
                        except (ParamError, TypeError, ValueError) as err:
                            raise ConfigError(f"{where}.factors.{f.name}: x{v:g} of {e.name}'s {p} = {base:g}: "
                                              f"{err}") from None
    space = Space(str(d.get("name") or os.path.splitext(where)[0]), path, exps, tuple(sd), dur, factors, claims_as,
                  _section(d, "morris", {"trajectories": 4, "levels": 4, "seed": 1}, where),
                  _section(d, "sobol", {"n": 8, "factors": 3, "seed": 1}, where),
                  _section(d, "calibrate", {"evaluations": 24, "factors": 2}, where),
                  tuple(float(x) for x in wind_window) if wind_window is not None else None)
    n = design_runs(space)
    if n > RUNS_MAX:
        raise ConfigError(f"{where}: its designs ask up to {n:,} runs of {dur:g} s, more than {RUNS_MAX:,} (weeks of "
                          "a 2-core machine): fewer Morris trajectories, a smaller Sobol base, fewer seeds")
    return space
