"""A campaign's description: configs/campaigns/*.yaml, which names an experiment and what to vary,

    experiment: ../experiments/paper_circle.yaml    # vehicle, trajectory, gains, controllers
    seeds: 1-32                                     # gust realisations (or a list)
    controllers: [PD, DSMC, ISMC]                   # default: the experiment's
    duration: 500                                   # default: the experiment's
    grid:                                           # optional; the cross product is flown
      params: {REF_BW: [10, 20]}                    # any declared FC parameter
      synth: {alpha: [0.5, 0.89], eps: [0.05]}      # gcs synth points: their gains for z and angles
      vehicle: [paper, iris]                        # the paper's ideal vehicle, presets of configs/vehicles/
      sensors: [false, true]                        # the true state, or the sensors and the FC's estimator
    keep_truth: false                               # 1 kHz truth logs in DIR/truth/ (large)

read into one frozen `Campaign` (an experiment config is accepted too: its controllers, seeds
from --seeds). The grid's points are made by gcs.runs.campaign (a synth point needs the LMIs).
"""
from __future__ import annotations

import dataclasses
import os
from dataclasses import dataclass
from types import MappingProxyType

from fc.airframe import vehicle_params
from fc.param_table import BY_NAME, ParamError, ParamStore
from gcs.config.experiment import Experiment, load as load_experiment, load_yaml
from gcs.config.trajectories import SEED_MAX, check_duration, check_seed
from gcs.errors import ConfigError
from sitl.config import load as load_sitl, sensors_from_dict, vehicle_from_dict
from sitl.rotor_vehicle import RotorVehicle

MAX_SEEDS = 100_000         # seeds in one campaign (32 settle the paper's claims)


@dataclass(frozen=True)
class Campaign:
    name: str
    config: str                 # the file, absolute
    experiment: str             # its experiment's name
    seeds: tuple
    controllers: tuple
    duration: float
    keep_truth: bool
    grid: MappingProxyType
    mavlink_sample: int
    points: tuple = ()          # ((name, parameter overrides), ...): gcs.runs.campaign.grid_points


def parse_seeds(text: str) -> list:
    """'1-8' or '1,4,9' or '5' -> list of ints (ValueError with the reason): each a gust seed
    (0 .. 2^32 - 1), at most MAX_SEEDS of them, counted before any list is built."""
    out = []
    if len(text) > 100_000:
        raise ValueError("too long a list of seeds")
    for part in text.split(","):
        part = part.strip()
        if "-" in part[1:]:
            a, b = part.split("-", 1) if not part.startswith("-") else (part, part)
            try:
                lo, hi = check_seed(a.strip()), check_seed(b.strip())
            except ValueError:
                raise ValueError(f"{part!r}: a range of gust seeds is LO-HI, each a whole number from "
                                 f"0 to {SEED_MAX}") from None
            if hi < lo:
                raise ValueError(f"empty seed range {part}")
            if len(out) + hi - lo + 1 > MAX_SEEDS:
                raise ValueError(f"{hi - lo + 1 + len(out)} seeds: at most {MAX_SEEDS} in a campaign")
            out.extend(range(lo, hi + 1))
        else:
            out.append(check_seed(part))
            if len(out) > MAX_SEEDS:
                raise ValueError(f"more than {MAX_SEEDS} seeds in a campaign")
    return out


def _seeds(v):
    if isinstance(v, str):
        return parse_seeds(v)
    if isinstance(v, (list, tuple)):
        if len(v) > MAX_SEEDS:
            raise ValueError(f"{len(v)} seeds: at most {MAX_SEEDS} in a campaign")
        return [check_seed(x) for x in v]
    return [check_seed(v)]


def check_grid(grid) -> MappingProxyType:
    """The grid's form and its parameters' values (a synth point is checked when it is made)."""
    if not isinstance(grid, dict):
        raise ConfigError("grid: a mapping of params and / or synth")
    bad = set(grid) - {"params", "synth", "vehicle", "sensors"}
    if bad:
        raise ConfigError(f"grid: unknown key(s) {sorted(bad)} (known: params, synth, vehicle, sensors)")
    for key, check in (("sensors", point_sensors), ("vehicle", point_vehicle)):
        vs = grid.get(key, [])
        for i, v in enumerate(vs if isinstance(vs, list) else [vs]):
            try:
                check(v)
            except ValueError as e:
                raise ConfigError(f"grid.{key}[{i + 1}]: {e}") from None
    for name, vals in (grid.get("params") or {}).items():
        if name not in BY_NAME:
            raise ConfigError(f"grid.params: {name} is not an FC parameter")
        for v in (vals if isinstance(vals, list) else [vals]):
            try:
                ParamStore().set(name, v)
            except (ParamError, TypeError, ValueError) as e:
                raise ConfigError(f"grid.params.{name}: {e}") from None
    return MappingProxyType(dict(grid))


def point_vehicle(spec):
    """A grid point's vehicle: "paper" (Table 1's, the built-in simulator's), a preset's name
    of configs/vehicles/, or a `vehicle:` mapping as a simulator config has it (ValueError)."""
    if spec == "paper":
        return load_sitl(None).vehicle
    if isinstance(spec, str):
        spec = {"preset": spec}
    if not isinstance(spec, dict):
        raise ValueError(f"'paper', a preset's name or a vehicle mapping, got {spec!r}")
    return vehicle_from_dict(spec)


def point_sensors(spec):
    """A grid point's sensors: false (the FC gets the true state), true (the Iris's sensors of
    sitl/sensors.py) or a `sensors:` mapping (ValueError)."""
    if spec is False or spec is None:
        return None
    if spec is True:
        spec = {}
    if not isinstance(spec, dict):
        raise ValueError(f"true, false or a sensors mapping, got {spec!r}")
    return sensors_from_dict(spec, 0.001)


def sensors_name(spec) -> str:
    return "on" if spec is True else "off" if not spec else "custom"


def with_sensors(sitl_cfg, spec):
    """The simulator config of a run with the grid point's sensors."""
    c = point_sensors(spec)
    if c is not None:
        sensors_from_dict(dataclasses.asdict(c), sitl_cfg.step)      # its rate fits this step
    return dataclasses.replace(sitl_cfg, sensors=c)


def vehicle_name(spec) -> str:
    """A grid point's name for its vehicle."""
    if isinstance(spec, str):
        return spec
    return spec.get("preset", spec.get("name", "rotors")) + ("*" if set(spec) - {"preset"} else "")


def with_vehicle(sitl_cfg, params: dict, spec):
    """(the simulator config, the FC parameters) of a run on the grid point's vehicle: the
    experiment's own airframe parameters replaced by the point's (fc/airframe.py)."""
    v = point_vehicle(spec)
    old = vehicle_params(sitl_cfg.vehicle.as_dict()) if sitl_cfg.rotor_level else {}
    p = {k: x for k, x in params.items() if k not in old}
    new = vehicle_params(v.as_dict()) if isinstance(v, RotorVehicle) else {}
    return dataclasses.replace(sitl_cfg, vehicle=v), {**p, **new}


def load(config_path: str, seeds=None, controllers=None, duration=None, wind_window=None):
    """The campaign: (its experiment, Campaign). Raises ConfigError with the reason."""
    raw = load_yaml(config_path)
    if "experiment" in raw:
        known = {"name", "experiment", "seeds", "controllers", "duration", "grid", "keep_truth", "wind_window",
                 "mavlink_sample"}
        bad = set(raw) - known
        if bad:
            raise ConfigError(f"{config_path}: unknown key(s) {sorted(bad)} (known: {', '.join(sorted(known))})")
        base = os.path.dirname(os.path.abspath(config_path))
        exp = raw["experiment"]
        exp = exp if os.path.isabs(exp) else os.path.normpath(os.path.join(base, exp))
        e = load_experiment(exp)
        name = raw.get("name") or os.path.splitext(os.path.basename(config_path))[0]
    else:
        raw, e = {}, load_experiment(config_path)
        name = e.name
    e = e.with_wind_window(wind_window if wind_window is not None else raw.get("wind_window"))
    try:
        ctrls = [str(c).upper() for c in (controllers or raw.get("controllers") or e.controllers)]
        c = Campaign(name=name, config=os.path.abspath(config_path), experiment=e.name,
                     seeds=tuple(_seeds(seeds if seeds is not None else raw.get("seeds", "1-8"))),
                     controllers=tuple(ctrls),
                     duration=float(duration if duration is not None else raw.get("duration", e.duration)),
                     keep_truth=bool(raw.get("keep_truth", False)), grid=check_grid(raw.get("grid") or {}),
                     mavlink_sample=int(raw.get("mavlink_sample", 0)))
    except (TypeError, ValueError) as err:
        raise ConfigError(f"{config_path}: {err}") from None
    e = e.with_controllers(c.controllers)
    if not c.seeds:
        raise ConfigError("no seeds")
    try:
        check_duration(c.duration, e.sample_dt, "--duration" if duration is not None else "duration")
    except ValueError as err:
        raise ConfigError(str(err)) from None
    return e, c


__all__ = ["Campaign", "Experiment", "MAX_SEEDS", "check_grid", "load", "parse_seeds", "point_vehicle",
           "vehicle_name", "with_vehicle", "point_sensors", "sensors_name", "with_sensors"]
