"""`gcs experiment`: one mission per controller through real sitl + fc processes, then what the
report shows. The orchestrator: it reads the description (gcs.config.experiment), certifies the
gains before anything starts (gcs.design.certify), flies each controller (gcs.runs.flight),
checks each run against its log, its truth log and, from one in-process replay per run
(gcs.runs.replay), its promise; then hands the results and the figures' data to the report
(gcs.report.experiment), which computes nothing, and writes DIR/results.json."""
from __future__ import annotations

import dataclasses
import os

import numpy as np

from fc.laws import IDS as CTRL_IDS
from fc.signing import SigningError, load_key
from gcs.analysis import flags as run_flags
from gcs.analysis.checks import checks, truth_summary
from gcs.analysis.estimate import on_truth
from gcs.analysis.indices import hover_energy_floor
from gcs.analysis.promise import promise_of
from gcs.analysis.results import ExperimentResult
from gcs.analysis.tlog import load_tlog
from gcs.config.experiment import load, make_out_dir
from gcs.config.paper import PAPER, PAPER_ENERGY
from gcs.config.trajectories import check_duration, check_seed
from gcs.design.certify import before_flight
from gcs.errors import ConfigError, ExperimentError
from gcs.link.client import GcsError
from gcs.link.jsonio import json_safe, write_json
from gcs.link.outdir import holding
from gcs.report import experiment as report
from gcs.report.figures import FigureData
from gcs.runs.external import ARM_FOR, check_external, jmavsim_params, start_in_jmavsim
from gcs.runs.flight import Phases, fly_one, start_run
from gcs.runs.inprocess import warm
from gcs.runs.px4 import NAME as PX4, fly_px4, load_log as px4_log
from gcs.runs.replay import Replays
from sitl.truthlog import load as load_truth


AIRFRAME_NAME = "configs/airframes/jmavsim.params"


def mission_rows(path: str, duration: float):
    """A truth log's rows over the mission, [0, duration] of flight time (None: no log)."""
    if not os.path.exists(path):
        return None
    d = load_truth(path, mmap=True)
    return d[(d["t_flight"] >= 0) & (d["t_flight"] <= duration + 1e-9)]


def log_of(exp, out_dir: str, r):
    """A run's telemetry log as arrays (PX4's: in the simulator's frame, gcs.runs.px4)."""
    if "frame" in r.flight:
        return px4_log(exp, out_dir, r.flight)
    return load_tlog(os.path.join(out_dir, r.flight["tlog"]))


def _held_at(t_src, v, t):
    """v (sampled at t_src) held at the times t: the last sample at or before each (the first
    before it)."""
    i = np.clip(np.searchsorted(t_src, t + 5e-7, side="right") - 1, 0, len(t_src) - 1)
    return v[i]


def health_of(exp, c: str, r, d, log, rep):
    """A run's health (gcs.analysis.flags.health) from its truth rows over the mission d: the
    attitude command and the sliding variables at 1 kHz from its replay when it reproduced the
    flight (rep: (t, reference rows)), else the telemetry's held at each row; None without a
    truth log or attitude telemetry."""
    if d is None or not len(d) or "att_t" not in log:
        return None
    if rep is not None and len(rep[1]) == len(d):
        cmd, sigma = rep[1][:, 3:6], rep[1][:, 6:10]
    else:
        cmd = _held_at(log["att_t"], log["att_ref"], d["t_flight"])
        k = log.get("ctrl")
        sigma = (np.stack([_held_at(k["t"], k[f"sigma_{s}"], d["t_flight"]) for s in run_flags.SUBS], 1)
                 if k is not None and len(k["t"]) else None)
    veh = exp.sitl.vehicle
    motors = (r.truth_log or {}).get("motors")
    sat = motors["saturated_fraction"] if motors else None
    lim = None if exp.sitl.rotor_level else (veh.thrust_min, veh.thrust_max, veh.torque_max)
    est = r.scores.get("estimator")
    e = None
    if est:
        g = lambda k: (est.get(k) or {}).get("rms")      # noqa: E731
        e = {"horizontal_rms_m": g("horizontal_m"), "vertical_rms_m": g("vertical_m"),
             "roll_pitch_rms_rad": g("roll_pitch_rad"), "yaw_rms_rad": g("yaw_rad")}
    return run_flags.health(d, cmd, sigma, lim, sat, e)


def results_of(exp, runs: dict, certs: dict, duration: float, seed: int, out_dir: str, replays: Replays):
    """The experiment's results (gcs.analysis.results), and the figures' data: every run's log
    read once, checked; its truth log summarised; its promise checked on its replay."""
    veh = exp.sitl.vehicle
    logs, truths, sliding = {}, {}, {}
    for c, r in runs.items():
        log = logs[c] = log_of(exp, out_dir, r)
        tp = os.path.join(out_dir, r.flight["truth"])
        d = truths[c] = mission_rows(tp, duration)
        r.checks = checks(log, exp, c, duration, d)
        if d is not None and exp.sitl.sensors is not None:     # the telemetry is the FC's estimate:
            sc, err = on_truth(log, d, duration)                 # score the truth, and the estimate
            r.scores["telemetry_indices"] = {g: r.scores[g] for g in sc if g in r.scores}
            r.scores.update(sc)
            r.scores["estimator"] = err
        if d is not None and c == PX4:         # its own controller: no law, no promise, no replay
            r.truth_log = truth_summary(tp, duration, veh.mass, veh.g)
            r.promise = {"why_not": "PX4's own controller: the promises are the laws'"}
        elif d is not None:
            r.truth_log = truth_summary(tp, duration, veh.mass, veh.g)
            try:
                r.promise = promise_of(exp, c, d, replays.of(c, d), duration)
            except Exception as e:   # an extra: the report says what failed
                r.promise = {"why_not": f"the check failed: {e}"}
            sliding[c] = replays.sliding(c, d)
        r.health = health_of(exp, c, r, d, log, replays.of(c, d) if d is not None and c != PX4 else None)
        if r.health is not None:
            bands = run_flags.sliding_bands(exp.full_params(c), c, exp.sitl.step) if c in CTRL_IDS else {}
            r.flags = run_flags.flags(r.health, bands, exp.sitl.wind.enabled)
        # as results.json will say them (non-finite numbers as null): the report reads these
        r.scores, r.checks = json_safe(r.scores), json_safe(r.checks)
        r.truth_log, r.promise = json_safe(r.truth_log), json_safe(r.promise)
        r.health, r.flags = json_safe(r.health), json_safe(r.flags)
    gust_s, gust_note = exp.gust_coverage(duration)
    summary = ExperimentResult(
        experiment=exp.name, title=exp.title, config=exp.path, duration=duration, seed=seed,
        step=exp.sitl.step, controllers=runs, gain_certificates=json_safe(certs), parameters=dict(exp.params),
        wind=exp.sitl.wind.as_dict(), hover_energy_floor=hover_energy_floor(veh.mass, veh.g, duration),
        paper={"tables": {k: v for k, v in PAPER.items()}, "energy": PAPER_ENERGY},
        open_constants=json_safe(report.open_constants(exp)), gusts={"seconds_in_mission": gust_s, "note": gust_note},
        vehicle=dict(veh.as_dict(), rotors=veh.n, rotor_positions=veh.as_dict()["rotors"]) if exp.sitl.rotor_level else None)
    return summary, FigureData(logs, truths, sliding)


def figure_data(exp, summary, out_dir: str) -> FigureData:
    """What the figures of a finished experiment draw, from its folder: the logs, the truth rows
    over the mission, the sliding variables of one replay per run (to draw them again)."""
    replays = Replays(exp, summary.seed, summary.duration)
    logs, truths, sliding = {}, {}, {}
    for c, r in summary.controllers.items():
        logs[c] = log_of(exp, out_dir, r)
        d = truths[c] = mission_rows(os.path.join(out_dir, r.flight["truth"]), summary.duration)
        if d is not None and c != PX4:
            sliding[c] = replays.sliding(c, d)
    return FigureData(logs, truths, sliding)


def certificates(exp, force: bool, log):
    """The gains certified (or synthesised) before any process starts: (the experiment with the
    parameters that follows from it, the record for results.json, the lines for the logs)."""
    c = before_flight(exp.params, exp.controllers, exp.gains_check, exp.gains_synth, force)
    synth = c.record.get("synth")
    if synth:
        log(f"gcs: synthesised k1 = {synth['k1']:.6g}, k2 = {synth['k2']:.6g} (alpha "
            f"{float(exp.gains_synth['alpha'])}, eps {float(exp.gains_synth['eps'])})")
    if c.forced:
        log(f"gcs: --force: {c.forced}")
    for line in c.lines:
        log(f"gcs: {line.strip()}")
    return exp.with_params(**c.params), c.record, c.lines


@holding
def run_experiment(config_path: str, out_dir: str, duration=None, controllers=None, seed=None,
                   log=lambda s: print(s, flush=True), wind_window=None, t0=None, signing_key=None,
                   force=False, px4=None, px4_speed=4.0, jmavsim=None, jmavsim_speed=4.0, drop_truth=False) -> dict:
    phases = Phases(t0)
    exp = load(config_path)
    if signing_key:                 # the runs' GCS links signed with this key (fc/signing.py)
        try:
            load_key(signing_key)
        except SigningError as e:
            raise ConfigError(str(e)) from None
    exp = exp.with_wind_window(wind_window)
    try:
        duration = check_duration(duration if duration is not None else exp.duration, exp.sample_dt,
                                  "--duration" if duration is not None else "duration")
        seed = check_seed(seed if seed is not None else exp.seed, "--seed" if seed is not None else "seed")
    except ValueError as e:
        raise ConfigError(str(e)) from None
    exp = dataclasses.replace(exp.with_controllers(controllers or exp.controllers), seed=seed)
    ctrls = exp.controllers
    check_external(exp, px4, jmavsim, px4_speed, jmavsim_speed)
    make_out_dir(out_dir, "gcs experiment")
    log(f"gcs: experiment {exp.name}: {', '.join(ctrls)}; {duration:g} s each, seed {seed}; "
        f"output in {out_dir}")
    _, note = exp.gust_coverage(duration)
    if note:
        log(f"gcs: note: {note}")
    took = warm()       # the kernels compiled here once (after an install or a change), so that
    if took > 5.0:      # sitl and fcu load them and answer at once
        log(f"gcs: kernels compiled in {took:.0f} s (once after an install or a change)")
    phases.done("start-up and config")
    exp, certs, lines = certificates(exp, force, log)     # before any process starts: nothing flies if refused
    phases.done("gain certificates")
    items = exp.items(duration)
    first = None if jmavsim else start_run(exp, ctrls[0], out_dir, seed, log, signing_key)
    over = jmavsim_params() if jmavsim else None
    runs = {}
    for i, c in enumerate(ctrls):
        try:
            started = (start_in_jmavsim(c, out_dir, jmavsim, jmavsim_speed, log, signing_key) if jmavsim
                       else first if i == 0 else None)
            runs[c] = fly_one(exp, c, out_dir, duration, seed, log, items=items, phases=phases,
                              started=started, runs_after=len(ctrls) - 1 - i, notes=lines,
                              signing_key=signing_key, params_over=over, arm_for=ARM_FOR if jmavsim else 0.0)
        except GcsError as e:
            raise ExperimentError(f"{c}: {e}") from None
        if jmavsim:
            runs[c].flight["simulator"] = {"name": "jMAVSim", "speed": jmavsim_speed, "airframe": AIRFRAME_NAME}
    if px4:                 # PX4's own controller on the same vehicle, sensors, gusts and reference
        runs[PX4] = fly_px4(exp, out_dir, duration, seed, px4, px4_speed, log, phases)
    replays = Replays(exp, seed, duration, items)
    summary, data = results_of(exp, runs, certs, duration, seed, out_dir, replays)
    truths = {c: os.path.join(out_dir, r.flight["truth"]) for c, r in runs.items() if r.flight.get("truth")}
    truths = {c: p for c, p in truths.items() if os.path.exists(p)}
    summary.truth_logs = {"bytes": {c: os.path.getsize(p) for c, p in truths.items()}, "kept": not drop_truth}
    phases.done("results")
    written = report.write_report(exp, summary, out_dir, data, log)
    del replays, data
    phases.done("figures and report")
    total = phases.total()
    summary.wall_time = {"seconds": total, "real_time_factor": duration * len(runs) / total,
                         "phases": [{"phase": n, "seconds": s} for n, s in phases.rows]}
    out = summary.to_dict()
    path = os.path.join(out_dir, "results.json")
    write_json(path, out, indent=2, safe=False)
    for p in [path] + written:
        log(f"gcs: wrote {p}")
    size = sum(summary.truth_logs["bytes"].values()) / 1e6
    if drop_truth:
        for p in truths.values():
            os.remove(p)
        log(f"gcs: --drop-truth: removed the {len(truths)} truth logs ({size:.0f} MB); the report, results.json, "
            "the figures and the .tlog files stay")
    elif truths:
        log(f"gcs: the {len(truths)} truth logs (*.truth.npy, every state, input and gust at 1 kHz) take {size:.0f} MB "
            f"of {out_dir}; the report and figures are made: delete them when done, or fly with --drop-truth")
    log(f"gcs: {total:.1f} s in all for {duration * len(runs):g} s of flight "
        f"({duration * len(runs) / total:.1f}x real time): {phases.line()}")
    return out
