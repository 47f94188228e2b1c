"""An experiment's description: the YAML of configs/experiments/ and the files it names, read and
checked before anything flies, as one frozen object.

    name, title      the report's
    duration, seed   the mission's length (s) and gust realisation
    controllers      the laws flown, one run each
    sitl             the simulator's config (sitl.config.SitlConfig), from the file `sitl`
    trajectory       the reference (gcs.config.trajectories), sampled every sample_dt into the
                     timed mission every run flies (`items`)
    gains            the gain files' values (configs/gains/*.yaml), in `params` with the
                     experiment's own `params`; `gains_check` / `gains_synth`: certify or
                     synthesise them before flying (gcs.design.certify)
    tables, figures  which of the paper's tables and figure numbers the report puts beside ours

What changes for one run (a gust window moved, certified gains, a grid point's parameters) makes
a new description (`with_wind_window`, `with_params`): nothing writes into one.
"""
from __future__ import annotations

import dataclasses
import math
import os
from dataclasses import dataclass, field
from types import MappingProxyType

from fc.airframe import vehicle_params
from fc.laws import IDS as CTRL_IDS
from fc.param_table import ParamError, ParamStore, defaults, gains_to_params
from gcs.config.trajectories import check_duration, check_seed, from_dict, mission_items
from gcs.errors import ConfigError
from gcs.link.outdir import claim
from sitl.config import ConfigError as SitlConfigError
from sitl.config import load as load_sitl
from sitl.config import load_yaml_mapping


def load_yaml(path):
    return load_yaml_mapping(path, "file", ConfigError)


@dataclass(frozen=True)
class Experiment:
    path: str
    name: str
    title: str
    duration: float
    seed: int
    controllers: tuple
    sitl_path: str
    sitl: object                      # sitl.config.SitlConfig
    trajectory: MappingProxyType      # as written (the report prints it)
    trajectory_obj: object            # gcs.config.trajectories: its reference
    sample_dt: float
    knots_xy: int
    knots_z: int
    gains_paths: tuple
    gains: MappingProxyType
    gains_check: MappingProxyType | None
    gains_synth: MappingProxyType | None
    params: MappingProxyType          # every parameter the runs set (gains, the config's own, and a
                                      # rotor-level vehicle's airframe: fc/airframe.py)
    tables: MappingProxyType = field(default_factory=lambda: MappingProxyType({}))
    figures: MappingProxyType = field(default_factory=lambda: MappingProxyType({}))
    trajectory_path: str | None = None
    wind_window_arg: tuple | None = None     # --wind-window, when given (the simulator is told)

    # ------------------------------------------------------------------ what a run needs
    def items(self, duration: float | None = None) -> list:
        """The timed mission every run of this experiment flies (fc/mission_encoding.py's encoding)."""
        return mission_items(self.trajectory_obj, self.duration if duration is None else duration,
                             self.sample_dt, self.knots_xy, self.knots_z)

    def params_for(self, ctrl: str) -> dict:
        """The parameters of ctrl's run: the experiment's, and the controller's CTRL_TYPE."""
        return dict(self.params, CTRL_TYPE=CTRL_IDS[ctrl])

    def full_params(self, ctrl: str | None = None) -> dict:
        """Every FC parameter's value in a run: the defaults with the experiment's own."""
        return defaults(**(self.params_for(ctrl) if ctrl else self.params))

    @property
    def wind_window(self):
        """The gust window (s of flight time) when the gusts act, else None."""
        w = self.sitl.wind
        return w.window if w.enabled else None

    # ------------------------------------------------------------------ new descriptions
    def with_params(self, **over) -> "Experiment":
        return dataclasses.replace(self, params=MappingProxyType({**self.params, **over}))

    def with_controllers(self, controllers) -> "Experiment":
        for c in controllers:
            if c not in CTRL_IDS:
                raise ConfigError(f"unknown controller {c!r}; known: {', '.join(CTRL_IDS)}")
        return dataclasses.replace(self, controllers=tuple(controllers))

    def with_wind_window(self, window) -> "Experiment":
        """--wind-window T_ON T_OFF: the gust window moved (s of flight time), for these runs."""
        if window is None:
            return self
        on, off = (float(x) for x in window)
        if not (math.isfinite(on) and math.isfinite(off) and 0 <= on <= off):
            raise ConfigError(f"--wind-window {on:g} {off:g}: needs 0 <= T_ON <= T_OFF")
        s = self.sitl
        return dataclasses.replace(self, sitl=dataclasses.replace(s, wind=dataclasses.replace(s.wind, window=(on, off))),
                                   wind_window_arg=(on, off))

    def gust_coverage(self, duration: float):
        """(seconds of the mission in which the gusts act, a sentence for the user, or None when
        the whole window lies inside the mission)."""
        w = self.sitl.wind
        if not w.enabled:
            return 0.0, "the wind is disabled in the sitl config: no disturbance acts"
        if w.window is None:
            return duration, None
        on, off = w.window
        inside = max(0.0, min(off, duration) - on)
        if inside <= 0:
            return 0.0, (f"the gust window {on:g}-{off:g} s lies beyond this {duration:g} s mission: no "
                         "disturbance acts, every seed flies the same run (move it with --wind-window)")
        if off > duration:
            return inside, (f"only {inside:g} s of the gust window {on:g}-{off:g} s fall inside this "
                            f"{duration:g} s mission")
        return inside, None


def _frozen(d):
    return MappingProxyType(dict(d or {}))


def load(path: str) -> Experiment:
    """Read an experiment YAML and the files it names; check everything before flying."""
    cfg = load_yaml(path)
    base = os.path.dirname(os.path.abspath(path))

    def rel(p):
        return p if os.path.isabs(p) else os.path.normpath(os.path.join(base, p))

    known = {"name", "title", "duration", "seed", "controllers", "sitl", "trajectory", "gains",
             "params", "tables", "figures"}
    unknown = set(cfg) - known
    if unknown:
        raise ConfigError(f"{path}: unknown key(s) {sorted(unknown)}")
    title = cfg.get("title", "")
    if not isinstance(title, str):
        raise ConfigError(f"{path}: title must be text")
    try:
        duration = float(cfg.get("duration", 500.0))
        seed = check_seed(cfg.get("seed", 1), "seed")
    except (TypeError, ValueError) as e:
        raise ConfigError(f"{path}: {e if 'seed' in str(e) else 'duration must be a number'}") from None
    ctrls = [str(c).upper() for c in cfg.get("controllers", ["PD", "DSMC", "ISMC"])]
    for c in ctrls:
        if c not in CTRL_IDS:
            raise ConfigError(f"{path}: unknown controller {c!r}; known: {', '.join(CTRL_IDS)}")
    if "sitl" not in cfg:
        raise ConfigError(f"{path}: 'sitl' (the simulator config) is required")
    sitl_path = rel(cfg["sitl"])
    try:
        sitl = load_sitl(sitl_path)
    except SitlConfigError as e:
        raise ConfigError(str(e)) from None
    tr = cfg.get("trajectory")
    tr_path = None
    if isinstance(tr, str):
        tr_path = rel(tr)
        tr = load_yaml(tr_path)
    if not isinstance(tr, dict):
        raise ConfigError(f"{path}: 'trajectory' must be a file name or a mapping")
    try:
        tr_obj = from_dict(tr)
    except (TypeError, ValueError) as e:
        raise ConfigError(f"{path}: trajectory: {e}") from None
    try:
        sample_dt = float(tr.get("sample_dt", 0.1))
        knots = int(tr.get("knots_xy", 10)), int(tr.get("knots_z", 1))
        check_duration(duration, sample_dt, "duration")
    except (TypeError, ValueError) as e:
        raise ConfigError(f"{path}: {e}") from None
    g = cfg.get("gains") or {}
    gains = {}
    files = g.get("file", [])
    files = [files] if isinstance(files, str) else list(files)
    gains_paths = [rel(f) for f in files]
    for f in gains_paths:          # later files add to / override earlier ones
        content = load_yaml(f)
        try:                              # each file's own values, checked against the file
            check = ParamStore()
            for k, v in gains_to_params(content).items():
                check.set(k, v)
        except (ParamError, TypeError, ValueError) as e:
            raise ConfigError(f"gain file {f}: {e}") from None
        for k, v in content.items():
            if isinstance(v, dict):
                gains.setdefault(k, {}).update(v)
            else:
                gains[k] = v
    params = dict(cfg.get("params") or {})
    try:
        params = {**gains_to_params(gains), **{str(k): float(v) for k, v in params.items()}}
    except (TypeError, ValueError, KeyError) as e:
        raise ConfigError(f"{path}: bad gains or params: {e}") from None
    if sitl.rotor_level:        # the FC's airframe for the vehicle (what an airframe file is to PX4)
        params = {**vehicle_params(sitl.vehicle.as_dict()), **params}
    store = ParamStore()
    for k, v in params.items():
        try:
            store.set(k, v)
        except ParamError as e:
            raise ConfigError(f"{path}: {e}") from None
    return Experiment(
        path=os.path.abspath(path), name=cfg.get("name") or os.path.splitext(os.path.basename(path))[0],
        title=title, duration=duration, seed=seed, controllers=tuple(ctrls), sitl_path=sitl_path, sitl=sitl,
        trajectory=_frozen(tr), trajectory_obj=tr_obj, sample_dt=sample_dt, knots_xy=knots[0], knots_z=knots[1],
        gains_paths=tuple(gains_paths), gains=_frozen(gains),
        gains_check=_frozen(g["check"]) if g.get("check") else None,
        gains_synth=_frozen(g["synth"]) if g.get("synth") else None,
        params=_frozen(params), tables=_frozen(cfg.get("tables")), figures=_frozen(cfg.get("figures")),
        trajectory_path=tr_path)


def make_out_dir(path: str, what: str | None = None):
    """--out: created if need be; a clear error if it cannot be a directory. With `what` (the
    command), held for it until its function returns (gcs.link.outdir: a second command on the
    same folder is refused with the first's process id)."""
    try:
        os.makedirs(path, exist_ok=True)
    except FileExistsError:
        raise ConfigError(f"--out {path}: exists and is not a directory") from None
    except OSError as e:
        raise ConfigError(f"--out {path}: {e.strerror}") from None
    if what:
        claim(path, what)
