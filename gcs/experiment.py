"""`gcs experiment`: fly one mission per controller through real sitl + fc processes.

For each controller: pick free ports, start `fc` and `sitl` as separate processes, wait for the
autopilot's heartbeat and for the HIL link, upload the gains with PARAM_SET (each read back),
upload the trajectory with the mission protocol, select MISSION mode and arm (the mission starts on the
arming step), log every message to DIR/<controller>.tlog until the mission time reaches the
duration, disarm, stop both processes, then analyse. Finally DIR/results.json, DIR/report.md
and the figures.
"""
from __future__ import annotations

import json
import math
import os
import time

from fc.common.files import write_atomic
from fc.modes import MISSION
from fc.laws import IDS as CTRL_IDS
from fc.params import gains_to_params

from . import analysis
from .trajectories import check_duration, check_seed
from .client import Client, GcsError
from .launcher import LaunchError, Pair


class Phases:
    """Wall time per phase of a run, for the breakdown printed at its end."""

    def __init__(self, t0=None):
        self.t0 = self.last = t0 if t0 is not None else time.monotonic()
        self.rows = []

    def done(self, name: str):
        now = time.monotonic()
        self.rows.append((name, now - self.last))
        self.last = now

    def total(self) -> float:
        return self.last - self.t0

    def line(self) -> str:
        return ", ".join(f"{n} {s:.1f} s" for n, s in self.rows)


class ExperimentError(RuntimeError):
    """The work failed or was refused (exit status 1)."""
    code = 1


class ConfigError(ExperimentError):
    """Bad input: arguments, config files (exit status 2)."""
    code = 2


def make_out_dir(path: str):
    """--out: created if need be; a clear error if it cannot be a directory."""
    try:
        os.makedirs(path, exist_ok=True)
    except FileExistsError:
        raise ConfigError(f"--out {path}: exists and is not a directory") from None
    except OSError as e:
        raise ConfigError(f"--out {path}: {e.strerror}") from None


def _load_yaml(path):
    from sitl.config import load_yaml_mapping
    return load_yaml_mapping(path, "file", ConfigError)


def load_config(path: str) -> dict:
    """Read an experiment YAML and the files it names; check everything before flying."""
    cfg = _load_yaml(path)
    base = os.path.dirname(os.path.abspath(path))

    def rel(p):
        return p if os.path.isabs(p) else os.path.normpath(os.path.join(base, p))

    known = {"name", "title", "duration", "seed", "controllers", "sitl", "trajectory", "gains",
             "params", "tables", "figures"}
    unknown = set(cfg) - known
    if unknown:
        raise ConfigError(f"{path}: unknown key(s) {sorted(unknown)}")
    out = {"path": os.path.abspath(path), "name": cfg.get("name") or os.path.splitext(os.path.basename(path))[0],
           "title": cfg.get("title", ""), "tables": cfg.get("tables") or {},
           "figures": cfg.get("figures") or {}}
    try:
        out["duration"] = float(cfg.get("duration", 500.0))
        out["seed"] = check_seed(cfg.get("seed", 1), "seed")
    except (TypeError, ValueError) as e:
        raise ConfigError(f"{path}: {e if 'seed' in str(e) else 'duration must be a number'}") from None
    if not isinstance(out["title"], str):
        raise ConfigError(f"{path}: title must be text")
    ctrls = [str(c).upper() for c in cfg.get("controllers", ["PD", "DSMC", "ISMC"])]
    for c in ctrls:
        if c not in CTRL_IDS:
            raise ConfigError(f"{path}: unknown controller {c!r}; known: {', '.join(CTRL_IDS)}")
    out["controllers"] = ctrls
    if "sitl" not in cfg:
        raise ConfigError(f"{path}: 'sitl' (the simulator config) is required")
    out["sitl_path"] = rel(cfg["sitl"])
    from sitl.config import ConfigError as SitlConfigError, load as load_sitl
    try:
        out["sitl"] = load_sitl(out["sitl_path"])
    except SitlConfigError as e:
        raise ConfigError(str(e)) from None
    tr = cfg.get("trajectory")
    if isinstance(tr, str):
        out["trajectory_path"] = rel(tr)
        tr = _load_yaml(rel(tr))
    if not isinstance(tr, dict):
        raise ConfigError(f"{path}: 'trajectory' must be a file name or a mapping")
    from .trajectories import from_dict
    try:
        out["trajectory_obj"] = from_dict(tr)
    except (TypeError, ValueError) as e:
        raise ConfigError(f"{path}: trajectory: {e}") from None
    out["trajectory"] = tr
    try:
        out["sample_dt"] = float(tr.get("sample_dt", 0.1))
        check_duration(out["duration"], out["sample_dt"], "duration")
    except (TypeError, ValueError) as e:
        raise ConfigError(f"{path}: {e}") from None
    g = cfg.get("gains") or {}
    gains = {}
    files = g.get("file", [])
    files = [files] if isinstance(files, str) else list(files)
    out["gains_paths"] = [rel(f) for f in files]
    from fc.params import ParamError, ParamStore
    for f in out["gains_paths"]:          # later files add to / override earlier ones
        content = _load_yaml(f)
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
    out["gains"] = gains
    out["gains_check"] = g.get("check")
    out["gains_synth"] = g.get("synth")
    params = dict(cfg.get("params") or {})
    try:
        out["params"] = {**gains_to_params(gains), **{str(k): float(v) for k, v in params.items()}}
    except (TypeError, ValueError, KeyError) as e:
        raise ConfigError(f"{path}: bad gains or params: {e}") from None
    store = ParamStore()
    for k, v in out["params"].items():
        try:
            store.set(k, v)
        except ParamError as e:
            raise ConfigError(f"{path}: {e}") from None
    return out


def set_wind_window(cfg, window):
    """--wind-window T_ON T_OFF: the gust window moved (s of flight time), for this run only."""
    import dataclasses
    if window is None:
        return
    on, off = (float(x) for x in window)
    if not (math.isfinite(on) and math.isfinite(off) and 0 <= on <= off):
        raise ConfigError(f"--wind-window {on:g} {off:g}: needs 0 <= T_ON <= T_OFF")
    s = cfg["sitl"]
    cfg["sitl"] = dataclasses.replace(s, wind=dataclasses.replace(s.wind, window=(on, off)))
    cfg["wind_window_arg"] = (on, off)


def gust_coverage(cfg, duration: float):
    """(seconds of the mission in which the gusts act, a sentence for the user, or None when the
    whole window lies inside the mission)."""
    w = cfg["sitl"].wind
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


def _gains_certificates(cfg, log):
    """Check (or synthesise) the LMI gains before flying; returns the certificates."""
    from .lmi import synthesize
    import warnings
    warnings.filterwarnings("ignore")
    res = {}
    if cfg["gains_synth"]:
        a, e = float(cfg["gains_synth"]["alpha"]), float(cfg["gains_synth"]["eps"])
        r = synthesize(a, e)
        if not r.get("feasible"):
            raise ExperimentError(f"gain synthesis infeasible at alpha = {a}, eps = {e}")
        for p in ("Z", "PHI", "THE", "PSI"):
            cfg["params"][f"{p}_K1"], cfg["params"][f"{p}_K2"] = r["k1"], r["k2"]
        log(f"gcs: synthesised k1 = {r['k1']:.6g}, k2 = {r['k2']:.6g} (alpha {a}, eps {e})")
        res["synth"] = r
    if cfg["gains_check"]:
        from .certify import certify, lines, refusal
        a, e = float(cfg["gains_check"]["alpha"]), float(cfg["gains_check"]["eps"])
        c = certify(cfg["params"], a, e, controllers=cfg["controllers"])
        cfg["params"]["LMI_ALPHA"], cfg["params"]["LMI_EPS"] = a, e   # the FC's check agrees
        cfg["certificate_lines"] = lines(c)
        if not c["ok"]:
            if not cfg.get("force"):
                raise ExperimentError(refusal(c, "--force flies them anyway, with the FC's LMI_ARM_CHK = 0"))
            cfg["params"]["LMI_ARM_CHK"] = 0
            cfg["certificate_lines"].append("--force: flying gains that are not certified "
                                            "(LMI_ARM_CHK = 0)")
            log(f"gcs: --force: {refusal(c, None)}")
        for line in cfg["certificate_lines"]:
            log(f"gcs: {line.strip()}")
        res["check"] = c
        res["lines"] = cfg["certificate_lines"]
    return res


def write_params_file(path, values: dict, sysid=1, compid=1):
    """QGroundControl / MAVProxy-loadable parameter file (tab separated, with types)."""
    from fc.params import BY_NAME, PARAMS
    from .params_file import write
    types = {n: PARAMS[BY_NAME[n]].type for n in values if n in BY_NAME}
    write(path, values, types, "qgc", sysid, compid)


def start_run(cfg, ctrl: str, out_dir: str, seed: int, log=print):
    """The client listening on the GCS link, then sitl + fc started: (pair, client)."""
    win = cfg.get("wind_window_arg")
    key = cfg.get("signing_key")
    pair = Pair(sitl_config=cfg["sitl_path"], seed=seed, truth=os.path.join(out_dir, f"{ctrl}.truth.npy"),
                link_timeout=20, sitl_args=("--wind-window", *win) if win else (),
                fc_out=os.path.join(out_dir, f"{ctrl}.fc.log"),
                sitl_out=os.path.join(out_dir, f"{ctrl}.sitl.log"), log=log, signing_key=key)
    client = Client(f"udpin:127.0.0.1:{pair.gcs_port}", tlog=os.path.join(out_dir, f"{ctrl}.tlog"), log=log,
                    signing_key=key, peer=pair.gcs_peer)
    try:
        pair.start()
    except BaseException:
        client.close()
        pair.stop()
        raise
    return pair, client


ETA_AFTER = 3.0             # s of flight wall time before the run's end is estimated and said
RUN_OVERHEAD = 10.0         # s a run takes besides its flight (processes, parameters, the log)


def _span(s: float) -> str:
    return f"{s:.0f} s" if s < 90 else f"{s / 60:.0f} min"


def fly_one(cfg, ctrl: str, out_dir: str, duration: float, seed: int, log=print,
            items=None, phases=None, started=None, runs_after: int = 0) -> dict:
    """One controller's run through three processes. Returns its summary dict. runs_after: how
    many runs follow it (for the estimate of the experiment's end, said early)."""
    from .trajectories import mission_items
    tr = cfg["trajectory"]
    if items is None:
        items = mission_items(cfg["trajectory_obj"], duration, float(tr.get("sample_dt", 0.1)),
                              int(tr.get("knots_xy", 10)), int(tr.get("knots_z", 1)))
    tlog = os.path.join(out_dir, f"{ctrl}.tlog")
    truth = os.path.join(out_dir, f"{ctrl}.truth.npy")
    pair, client = started if started is not None else start_run(cfg, ctrl, out_dir, seed, log)
    phases = phases or Phases()
    wall0 = time.monotonic()
    try:

        def alive():
            try:
                pair.alive()
            except LaunchError as e:
                raise ExperimentError(str(e)) from None

        client.wait_heartbeat(timeout=20.0, alive=alive)
        if client.recv(["LOCAL_POSITION_NED"], timeout=15.0) is None:
            alive()
            raise ExperimentError("the FC sends no telemetry: the HIL link to sitl is not running")
        phases.done(f"{ctrl}: processes up")
        client.capabilities()
        params = client.fetch_params()
        values = dict(cfg["params"])
        values["CTRL_TYPE"] = CTRL_IDS[ctrl]
        for name, v in values.items():
            if name not in params:
                raise ExperimentError(f"the autopilot has no parameter {name}")
            client.set_param(name, v)
        final = client.fetch_params()
        for name, v in values.items():
            if client.param_types.get(name) == 9:
                import struct
                v = struct.unpack("<f", struct.pack("<f", v))[0]
            if final[name] != v:
                raise ExperimentError(f"parameter {name} reads back {final[name]}, expected {v}")
        write_params_file(os.path.join(out_dir, f"{ctrl}.params"), final)
        for line in cfg.get("certificate_lines", ()):     # the ground station's verdict, in the log
            client.note(line.strip())
        log(f"gcs: {ctrl}: {len(values)} parameters set and read back; uploading "
            f"{len(items)} mission items")
        phases.done("parameters")
        t_up = time.monotonic()
        client.upload_mission(items)
        log(f"gcs: {ctrl}: mission accepted in {time.monotonic() - t_up:.1f} s; MISSION mode, arming")
        client.set_mode(MISSION)
        client.arm(True)
        phases.done("mission upload")
        t_fly = time.monotonic()
        last_t, next_report = -1.0, 0.1 * duration
        eta_said = False
        while True:
            m = client.recv(["DEBUG_FLOAT_ARRAY"], timeout=10.0, cond=lambda m: m.name == "CTRL",
                            linger=0.02)
            if m is None:
                alive()
                raise ExperimentError(f"{ctrl}: telemetry stopped at mission time {last_t:.2f} s")
            last_t = m.data[0]
            w = time.monotonic() - t_fly
            rtf = last_t / max(w, 1e-9)
            if not eta_said and w >= ETA_AFTER and last_t > 0 and last_t < 0.5 * duration:
                eta_said = True         # how long it will take, early (a busy machine is slower)
                left = (duration - last_t) / rtf
                log(f"gcs: {ctrl}: flying at {rtf:.1f}x real time: this run ends in about {_span(left)}"
                    + (f", the experiment in about {_span(left + runs_after * (duration / rtf + RUN_OVERHEAD))}"
                       if runs_after else ""))
            if last_t >= next_report - 1e-6:
                log(f"gcs: {ctrl}: t = {last_t:6.1f} / {duration:g} s  ({rtf:.2f}x real time, "
                    f"about {_span(max(0.0, duration - last_t) / max(rtf, 1e-9))} left)")
                next_report += 0.1 * duration
            if last_t >= duration - 1e-6:
                break
        fly_wall = time.monotonic() - t_fly
        phases.done("flight")
        try:
            client.arm(False, force=True)
        except GcsError as e:
            log(f"gcs: {ctrl}: disarm: {e}")
    finally:
        codes = pair.stop()
        client.close()
    phases.done("stop")
    wall = time.monotonic() - wall0
    res = analysis.analyze(analysis.load_tlog(tlog), duration)
    phases.done("log analysis")
    res["wall_seconds"] = wall
    res["flight_wall_seconds"] = fly_wall
    res["simulated_seconds"] = duration
    res["real_time_factor"] = duration / fly_wall
    res["exit_codes"] = codes
    res["tlog"] = os.path.basename(tlog)
    res["truth"] = os.path.basename(truth)
    res["messages_received"] = client.received
    log(f"gcs: {ctrl}: done in {wall:.1f} s wall ({res['real_time_factor']:.2f}x real time in flight); "
        f"log {tlog}")
    return res


def run_experiment(config_path: str, out_dir: str, duration=None, controllers=None, seed=None,
                   log=lambda s: print(s, flush=True), wind_window=None, t0=None, signing_key=None,
                   force=False) -> dict:
    phases = Phases(t0)
    cfg = load_config(config_path)
    cfg["force"] = force
    if signing_key:                 # the runs' GCS links signed with this key (fc/signing.py)
        from fc.signing import SigningError, load_key
        try:
            load_key(signing_key)
        except SigningError as e:
            raise ConfigError(str(e)) from None
        cfg["signing_key"] = signing_key
    set_wind_window(cfg, wind_window)
    try:
        duration = check_duration(duration if duration is not None else cfg["duration"], cfg["sample_dt"],
                                  "--duration" if duration is not None else "duration")
        seed = check_seed(seed if seed is not None else cfg["seed"], "--seed" if seed is not None else "seed")
    except ValueError as e:
        raise ConfigError(str(e)) from None
    ctrls = controllers or cfg["controllers"]
    for c in ctrls:
        if c not in CTRL_IDS:
            raise ConfigError(f"unknown controller {c!r}; known: {', '.join(CTRL_IDS)}")
    cfg["controllers"] = list(ctrls)
    make_out_dir(out_dir)
    log(f"gcs: experiment {cfg['name']}: {', '.join(ctrls)}; {duration:g} s each, seed {seed}; "
        f"output in {out_dir}")
    _, note = gust_coverage(cfg, duration)
    if note:
        log(f"gcs: note: {note}")
    phases.done("start-up and config")
    certs = _gains_certificates(cfg, log)      # before any process starts: nothing flies if refused
    phases.done("gain certificates")
    first = start_run(cfg, ctrls[0], out_dir, seed, log)
    results = {}
    for i, c in enumerate(ctrls):
        try:
            results[c] = fly_one(cfg, c, out_dir, duration, seed, log, phases=phases,
                                 started=first if i == 0 else None, runs_after=len(ctrls) - 1 - i)
        except GcsError as e:
            raise ExperimentError(f"{c}: {e}") from None
    from . import report
    summary = report.build_results(cfg, results, certs, duration, seed, out_dir)
    phases.done("results")
    written = report.write_report(cfg, summary, out_dir, log)
    phases.done("figures and report")
    total = phases.total()
    summary["wall_time"] = {"seconds": total, "real_time_factor": duration * len(ctrls) / total,
                            "phases": [{"phase": n, "seconds": s} for n, s in phases.rows]}
    path = os.path.join(out_dir, "results.json")
    write_atomic(path, json.dumps(summary, indent=2, default=report.json_default).encode())
    for p in [path] + written:
        log(f"gcs: wrote {p}")
    log(f"gcs: {total:.1f} s in all for {duration * len(ctrls):g} s of flight "
        f"({duration * len(ctrls) / total:.1f}x real time): {phases.line()}")
    return summary
