"""`gcs campaign`: many in-process runs over controllers x gust seeds x grid points, on Dask.

What is flown is a campaign config (configs/campaigns/*.yaml, read by gcs.config.campaign: an
experiment and what to vary over it, seeds, controllers, duration, a grid of parameters and synth
points), or an experiment config itself (its controllers, seeds from --seeds).

Each run is gcs.runs.inprocess.simulate (the sitl and fc kernels in one compiled loop, bit for bit the
three-process run) scored as it flies (the error indices streamed step by step, no truth kept),
on a dask.distributed cluster: a local one with one single-threaded worker process per core
unless --scheduler ADDRESS names a running scheduler (`dask scheduler` and `dask worker ADDRESS
--nthreads 1` on each machine, the project installed on each), or --serial in this process.
Results stream to DIR as runs finish: DIR/runs.jsonl, one JSON line per run, appended at once
(what a resumed campaign reads: finished runs are skipped), and DIR/runs.parquet, rewritten every
few seconds and at the end (pandas / pyarrow). Runs are named by a hash of what determines
them, so the same seed and parameters give the same numbers on any worker, and a resumed or
re-run campaign finds its runs. Then DIR/campaign.json, DIR/campaign.md (statistics, paired
comparisons, the paper's claims) and DIR/campaign_boxplots.png.
"""
from __future__ import annotations

import dataclasses
import hashlib
import logging
import itertools
import json
import math
import os
import resource
import socket
import time

import numpy as np

from fc.common.files import replace_with
from fc.laws import IDS
from fc.param_table import defaults
from gcs.analysis import flags
from gcs.analysis.campaign import analyse
from gcs.analysis.indices import GROUPS, INDEX_NAMES, METRICS  # noqa: F401 (METRICS re-exported)
from gcs.config.campaign import (Campaign, load, parse_seeds, sensors_name, vehicle_name,  # noqa: F401 (re-exported)
                                 with_sensors, with_vehicle)
from gcs.config.experiment import make_out_dir
from gcs.design.lmi import LmiError, synthesize
from gcs.errors import ConfigError
from gcs.link.jsonio import write_json
from gcs.link.outdir import holding
from gcs.report.campaign import write_report
from gcs.runs.experiment import certificates
from gcs.runs.inprocess import simulate
from gcs.runs.reflight import reflown
from gcs.runs.store import Progress, Store  # noqa: F401 (Progress: gcs.runs.sensitivity's too)



# ------------------------------------------------------------------ the points and the jobs

def grid_points(grid) -> list:
    """[(point name, parameter overrides)] of the grid's cross product (gcs.config.campaign has
    checked its form); [("base", {})] without one. A synth point's gains are synthesised here."""
    axes = []
    for name, vals in (grid.get("params") or {}).items():
        vals = vals if isinstance(vals, list) else [vals]
        axes.append([(f"{name}={v:g}", {name: float(v)}) for v in vals])
    vs = grid.get("vehicle")
    if vs is not None:      # the vehicle of the point's runs (with its airframe parameters)
        axes.append([(f"vehicle={vehicle_name(v)}", {"vehicle": v}) for v in (vs if isinstance(vs, list) else [vs])])
    ss = grid.get("sensors")
    if ss is not None:      # the true state, or sensors and the FC's estimator
        axes.append([(f"sensors={sensors_name(v)}", {"sensors": v}) for v in (ss if isinstance(ss, list) else [ss])])
    sy = grid.get("synth")
    if sy:
        try:
            al = [float(a) for a in (sy["alpha"] if isinstance(sy["alpha"], list) else [sy["alpha"]])]
            ep = [float(e) for e in (sy["eps"] if isinstance(sy["eps"], list) else [sy["eps"]])]
        except (KeyError, TypeError, ValueError):
            raise ConfigError("grid.synth: alpha and eps, numbers or lists of numbers") from None
        pts = []
        for a, e in itertools.product(al, ep):
            try:
                r = synthesize(a, e, objective=sy.get("objective", "min-gain"))
            except LmiError as err:
                raise ConfigError(f"grid.synth: {err}") from None
            if not r.get("feasible"):
                raise ConfigError(f"grid.synth: no certified gain at alpha {a:g}, eps {e:g}")
            ov = {}
            for p in ("Z", "PHI", "THE", "PSI"):
                ov[f"{p}_K1"], ov[f"{p}_K2"] = r["k1"], r["k2"]
            ov["LMI_ALPHA"], ov["LMI_EPS"] = a, e
            pts.append((f"alpha={a:g},eps={e:g}", ov))
        axes.append(pts)
    if not axes:
        return [("base", {})]
    out = []
    for combo in itertools.product(*axes):
        ov = {}
        for _, o in combo:
            ov.update(o)
        out.append((",".join(n for n, _ in combo), ov))
    return out


def run_id(s, controller, seed, point_overrides, base_params, window) -> str:
    """The hash of everything that determines a run's numbers."""
    key = {"experiment": s.experiment, "controller": controller, "seed": int(seed),
           "duration": s.duration, "window": list(window) if window else None,
           "params": {k: float(v) for k, v in sorted({**base_params, **point_overrides}.items())
                      if k not in ("vehicle", "sensors")}}
    for k in ("vehicle", "sensors"):
        if k in point_overrides:
            key[k] = point_overrides[k]
    return hashlib.sha256(json.dumps(key, sort_keys=True).encode()).hexdigest()[:16]


def jobs_of(exp, s) -> list:
    w = exp.sitl.wind.window
    out = []
    for pname, ov in s.points:
        for c in s.controllers:
            for sd in s.seeds:
                out.append({"id": run_id(s, c, sd, ov, exp.params, w), "point": pname,
                            "controller": c, "seed": int(sd), "overrides": ov})
    return out


# ------------------------------------------------------------------ one run (on a worker)

def fly(shared: dict, job: dict) -> dict:
    """One run, scored as it flies; returns its row (plain values)."""
    ov = dict(job["overrides"])
    # a sensitivity point carries its own simulator config and parameters (gcs.runs.sensitivity)
    cfg, params = job.get("sitl_cfg", shared["sitl_cfg"]), job.get("params", shared["params"])
    if "vehicle" in ov:
        cfg, params = with_vehicle(cfg, params, ov.pop("vehicle"))
    if "sensors" in ov:
        cfg = with_sensors(cfg, ov.pop("sensors"))
    p = dict(params, **ov, CTRL_TYPE=IDS[job["controller"]])
    t0 = time.perf_counter()
    keep = bool(shared.get("truth_dir"))
    r = simulate(cfg, p, job.get("items", shared["items"]), shared["duration"], seed=job["seed"], keep_truth=keep)
    row = {"id": job["id"], "point": job["point"], "controller": job["controller"], "seed": job["seed"]}
    sc = r["scores"]
    for g in GROUPS:
        for k in INDEX_NAMES:
            row[f"{g}_{k}"] = sc[g][k]
    row["energy"] = sc["energy"]
    if "estimator" in r:     # on sensors: the estimate's error
        row["estimate_horizontal_rms_m"] = r["estimator"]["horizontal_rms_m"]
        row["estimate_roll_pitch_rms_rad"] = r["estimator"]["roll_pitch_rms_rad"]
    if "rotors" in r:        # a rotor-level vehicle: how hard its motors were driven
        row["rotor_saturated_fraction"] = r["rotors"]["saturated_fraction"]
        row["motor_command_variation_per_s"] = r["rotors"]["command_variation_per_s"]
    row.update(health_columns(r["health"], p, job["controller"], cfg.step, cfg.wind.enabled))
    row["simulated_seconds"] = r["simulated_seconds"]
    row["run_seconds"] = r["wall_seconds"]
    row["wall_seconds"] = time.perf_counter() - t0
    row["worker"] = f"{socket.gethostname()}:{os.getpid()}"
    row["worker_rss_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    if keep:
        path = os.path.join(shared["truth_dir"], f"{job['id']}.truth.npy")
        replace_with(path, lambda f: np.save(f, r["truth"]))
        row["truth"] = os.path.relpath(path, os.path.dirname(shared["truth_dir"]))
    return row


def health_columns(h: dict, params: dict, controller: str, step: float, wind_enabled: bool) -> dict:
    """A run's health and flags as plain columns of its row (gcs.analysis.flags): the flags' ids
    and the failures' (comma-separated), and the numbers behind them."""
    full = defaults(**params)
    bands = flags.sliding_bands(full, controller, step)
    fl = flags.flags(h, bands, wind_enabled)
    sl = [s["max_after_climb"] / bands[k] for k, s in h["sliding"].items() if bands.get(k)]
    return {"flags": ",".join(dict.fromkeys(f["id"] for f in fl)),
            "failures": ",".join(dict.fromkeys(f["id"] for f in fl if f["severity"] == flags.FAILURE)),
            "lost_at_s": h["lost_at_s"],
            "roll_pitch_error_max_rad": h["roll_pitch_error_max_rad"], "yaw_error_max_rad": h["yaw_error_max_rad"],
            "saturated_share": h["saturated_share"], "gust_seconds": h["gust_seconds"],
            "sliding_bands_max": max(sl) if sl else None}


# ------------------------------------------------------------------ running them

def _local_cluster(workers: int):
    from dask.distributed import Client, LocalCluster        # (heavy, and only here)
    cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                           dashboard_address=None, silence_logs=logging.ERROR)
    return Client(cluster), cluster


def open_cluster(workers=None, scheduler=None) -> tuple:
    """(client, local cluster or None, where): a running scheduler's, else a local cluster."""
    from dask.distributed import Client        # (heavy, and only here)
    if scheduler:
        return Client(scheduler, timeout="20s"), None, f"the Dask scheduler at {scheduler}"
    client, cluster = _local_cluster(workers)
    return client, cluster, f"a local Dask cluster of {workers} worker processes"


def close_cluster(session):
    client, cluster, _ = session
    client.close()
    if cluster is not None:
        cluster.close()


def execute(todo, shared, store: Store, progress: Progress, workers=None, scheduler=None,
            serial=False, log=print, session=None) -> dict:
    """Fly the jobs; rows go to the store as they finish. Returns where they ran. `session`: an
    open_cluster kept open by the caller across many calls (else one is opened and closed here)."""
    if serial:
        for job in todo:
            store.add(fly(shared, job))
            progress.step()
        return {"backend": "serial (this process)", "workers": 1}
    from dask.distributed import as_completed
    own = session is None
    client, _, where = session = open_cluster(workers, scheduler) if own else session
    try:
        n = len(client.scheduler_info(n_workers=-1)["workers"])
        log(f"{progress.name}: running on {where} ({n} workers)")
        sh = client.scatter(shared, broadcast=True)
        futs = [client.submit(fly, sh, job, key=f"run-{job['id']}", pure=False) for job in todo]
        for f in as_completed(futs):
            store.add(f.result())
            progress.step()
        return {"backend": where, "workers": n}
    finally:
        if own:
            close_cluster(session)


# ------------------------------------------------------------------ the command

@holding
def run_campaign(config_path: str, out_dir: str, seeds=None, controllers=None, duration=None,
                 workers=None, log=print, wind_window=None, scheduler=None, serial=False,
                 mavlink=None, keep_truth=None) -> dict:
    t_start = time.monotonic()
    exp, s = load(config_path, seeds, controllers, duration, wind_window)
    s = dataclasses.replace(s, points=tuple(grid_points(s.grid)))
    mavlink = s.mavlink_sample if mavlink is None else int(mavlink)
    if keep_truth is not None:
        s = dataclasses.replace(s, keep_truth=bool(keep_truth))
    exp, _, _ = certificates(exp, False, lambda m: None)
    items = exp.items(s.duration)
    jobs = jobs_of(exp, s)
    make_out_dir(out_dir, "gcs campaign")
    store = Store(out_dir)
    if store.skipped:
        log(f"gcs campaign: warning: {store.skipped} line(s) of {store.jsonl} are not a run's record (cut short, "
            "binary or another shape): skipped; their runs fly again")
    todo = [j for j in jobs if j["id"] not in store.rows]
    reused = len(jobs) - len(todo)
    workers = workers or os.cpu_count() or 1
    gust_s, gust_note = exp.gust_coverage(s.duration)
    log(f"gcs campaign: {s.name}: {', '.join(s.controllers)} x {len(s.seeds)} seeds x "
        f"{len(s.points)} point(s) = {len(jobs)} runs of {s.duration:g} s"
        + (f"; {reused} already in {store.jsonl}, {len(todo)} to fly" if reused else "")
        + f"; results stream to {store.jsonl} and {store.parquet}")
    if gust_note:
        log(f"gcs campaign: note: {gust_note}")
    truth_dir = os.path.join(out_dir, "truth") if s.keep_truth else None
    if truth_dir:
        os.makedirs(truth_dir, exist_ok=True)
    shared = {"sitl_cfg": exp.sitl, "params": dict(exp.params), "items": items,
              "duration": s.duration, "truth_dir": truth_dir}
    progress = Progress(len(todo), log)
    where = {"backend": "nothing to fly (every run already done)", "workers": 0}
    t_fly = time.monotonic()
    try:
        if todo:
            where = execute(todo, shared, store, progress, workers, scheduler, serial, log)
    finally:
        store.close()
    fly_wall = time.monotonic() - t_fly
    ids = {j["id"] for j in jobs}
    runs = [store.rows[j["id"]] for j in jobs if j["id"] in store.rows]
    missing = len(ids) - len(runs)
    claims_note = None
    if gust_note:
        claims_note = f"the gusts do not act over their whole window in these {s.duration:g} s runs"
    an = analyse(runs, s, claims_note is None)
    wall = time.monotonic() - t_start        # the campaign, start to finish (the re-flights are extra)
    if mavlink:
        checks = reflown(exp, s, jobs, store.rows, mavlink, out_dir, log)
    else:
        checks = []
    todo_ids = {j["id"] for j in todo}
    flown = [r for r in runs if r["id"] in todo_ids]
    sim = sum(r["simulated_seconds"] for r in flown)
    res = {"runs": len(runs), "flown": len(flown), "reused": reused, "missing": missing,
           "backend": where["backend"], "workers": where["workers"], "wall_seconds": wall,
           "flight_wall_seconds": fly_wall, "simulated_seconds": sim,
           "simulated_seconds_per_wall_second": sim / wall if wall > 0 else math.inf,
           "run_seconds_sum": sum(r["run_seconds"] for r in flown),
           "worker_rss_mb_max": max((r["worker_rss_mb"] for r in flown), default=None)}
    if s.grid.get("vehicle") is not None:      # said in the report: which vehicle flew
        vs = s.grid["vehicle"]
        res["vehicles"] = [vehicle_name(v) for v in (vs if isinstance(vs, list) else [vs])]
    elif exp.sitl.rotor_level:
        res["vehicle"] = {"name": exp.sitl.vehicle.name or "rotors", "rotors": exp.sitl.vehicle.n,
                          "source": exp.sitl.vehicle.source}
    out = {"campaign": s.name, "config": s.config, "experiment": s.experiment,
           "duration": s.duration, "seeds": list(s.seeds), "controllers": list(s.controllers),
           "points": [{"name": n, "overrides": o} for n, o in s.points],
           "gusts": {"seconds_in_mission": gust_s, "window": list(exp.sitl.wind.window or []),
                     "note": gust_note},
           "claims_note": claims_note, "statistics": "mean, 95 % CI by Student t, median, std; every pair: paired "
           "Wilcoxon signed-rank, rank-biserial r, Holm over every comparison (descriptive); the paper's claims: "
           "the Wilcoxon signed-rank test of each claim's seed-paired margin, Holm over the claims", **res,
           "summary": an["points"], "flags": an.get("flags"), "family": an.get("family"),
           "comparisons": an["comparisons"], "claims": an["claims"],
           "mavlink_check": checks, "runs": runs}
    path = os.path.join(out_dir, "campaign.json")
    write_json(path, out, indent=1)
    written = write_report(out_dir, s, res, an, runs, gust_note, claims_note, checks)
    for cl in an["claims"]:
        log(f"gcs campaign: claim: {cl['text']} ({cl['metric']}): {cl['verdict']}")
    log(f"gcs campaign: {len(flown)} runs flown, {sim:.0f} simulated s in {wall:.1f} s wall start to finish "
        f"({res['simulated_seconds_per_wall_second']:.0f} per wall s); wrote {path}, "
        + ", ".join(written) + f", {store.parquet}")
    return out
