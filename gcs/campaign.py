"""`gcs campaign`: many in-process runs over controllers x gust seeds x grid points, on Dask.

A campaign config (configs/campaigns/*.yaml) names an experiment and what to vary:

    experiment: ../experiments/paper_circle.yaml    # vehicle, trajectory, gains, controllers
    seeds: 1-32                                     # gust realisations (or a list)
    controllers: [PD, DSMC, ISMC]                   # default: the experiment's
    duration: 500                                   # default: the experiment's
    grid:                                           # optional; the cross product is flown
      params: {REF_BW: [10, 20]}                    # any declared FC parameter
      synth: {alpha: [0.5, 0.89], eps: [0.05]}      # gcs synth points: their gains for z and angles
    keep_truth: false                               # 1 kHz truth logs in DIR/truth/ (large)

(An experiment config itself is accepted too: its controllers, seeds from --seeds.)

Each run is gcs.inprocess.simulate (the sitl and fc kernels in one compiled loop, bit for bit the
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

import hashlib
import itertools
import json
import math
import os
import sys
import time

import numpy as np

from fc.common.files import write_atomic

from .campaign_report import GROUPS, INDICES, METRICS, analyse, write_report  # noqa: F401 (METRICS re-exported)
from .trajectories import SEED_MAX, check_duration, check_seed
PARQUET_EVERY = 5.0          # s between rewrites of runs.parquet while the campaign runs


# ------------------------------------------------------------------ the config and the jobs

MAX_SEEDS = 100_000         # seeds in one campaign (32 settle the paper's claims)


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


def load(config_path: str, seeds=None, controllers=None, duration=None, wind_window=None):
    """The campaign: (cfg of its experiment, settings). Raises ConfigError with the reason."""
    from .experiment import CTRL_IDS, ConfigError, _load_yaml, load_config, set_wind_window
    raw = _load_yaml(config_path)
    if "experiment" in raw:
        known = {"name", "experiment", "seeds", "controllers", "duration", "grid", "keep_truth", "wind_window",
                 "mavlink_sample"}
        bad = set(raw) - known
        if bad:
            raise ConfigError(f"{config_path}: unknown key(s) {sorted(bad)} (known: {', '.join(sorted(known))})")
        base = os.path.dirname(os.path.abspath(config_path))
        exp = raw["experiment"]
        exp = exp if os.path.isabs(exp) else os.path.normpath(os.path.join(base, exp))
        cfg = load_config(exp)
        name = raw.get("name") or os.path.splitext(os.path.basename(config_path))[0]
    else:
        raw, cfg = {}, load_config(config_path)
        name = cfg["name"]
    set_wind_window(cfg, wind_window if wind_window is not None else raw.get("wind_window"))
    try:
        s = {"name": name, "config": os.path.abspath(config_path), "experiment": cfg["name"],
             "seeds": _seeds(seeds if seeds is not None else raw.get("seeds", "1-8")),
             "controllers": [str(c).upper() for c in (controllers or raw.get("controllers") or cfg["controllers"])],
             "duration": float(duration if duration is not None else raw.get("duration", cfg["duration"])),
             "keep_truth": bool(raw.get("keep_truth", False)), "grid": raw.get("grid") or {},
             "mavlink_sample": int(raw.get("mavlink_sample", 0))}
    except (TypeError, ValueError) as e:
        raise ConfigError(f"{config_path}: {e}") from None
    for c in s["controllers"]:
        if c not in CTRL_IDS:
            raise ConfigError(f"unknown controller {c!r}; known: {', '.join(CTRL_IDS)}")
    if not s["seeds"]:
        raise ConfigError("no seeds")
    try:
        check_duration(s["duration"], cfg["sample_dt"], "--duration" if duration is not None else "duration")
    except ValueError as e:
        raise ConfigError(str(e)) from None
    s["points"] = grid_points(s["grid"], cfg)
    return cfg, s


def grid_points(grid: dict, cfg) -> list:
    """[(point name, parameter overrides)] of the grid's cross product; [("base", {})] without one."""
    from .experiment import ConfigError
    from fc.params import BY_NAME, ParamError, ParamStore
    if not isinstance(grid, dict):
        raise ConfigError("grid: a mapping of params and / or synth")
    bad = set(grid) - {"params", "synth"}
    if bad:
        raise ConfigError(f"grid: unknown key(s) {sorted(bad)} (known: params, synth)")
    axes = []
    for name, vals in (grid.get("params") or {}).items():
        if name not in BY_NAME:
            raise ConfigError(f"grid.params: {name} is not an FC parameter")
        vals = vals if isinstance(vals, list) else [vals]
        for v in vals:
            try:
                ParamStore().set(name, v)
            except (ParamError, TypeError, ValueError) as e:
                raise ConfigError(f"grid.params.{name}: {e}") from None
        axes.append([(f"{name}={v:g}", {name: float(v)}) for v in vals])
    sy = grid.get("synth")
    if sy:
        from .lmi import LmiError, synthesize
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
    key = {"experiment": s["experiment"], "controller": controller, "seed": int(seed),
           "duration": s["duration"], "window": list(window) if window else None,
           "params": {k: float(v) for k, v in sorted({**base_params, **point_overrides}.items())}}
    return hashlib.sha256(json.dumps(key, sort_keys=True).encode()).hexdigest()[:16]


def jobs_of(cfg, s) -> list:
    w = cfg["sitl"].wind.window
    out = []
    for pname, ov in s["points"]:
        for c in s["controllers"]:
            for sd in s["seeds"]:
                out.append({"id": run_id(s, c, sd, ov, cfg["params"], w), "point": pname,
                            "controller": c, "seed": int(sd), "overrides": ov})
    return out


# ------------------------------------------------------------------ one run (on a worker)

def fly(shared: dict, job: dict) -> dict:
    """One run, scored as it flies; returns its row (plain values)."""
    import resource
    import socket
    from fc.laws import IDS
    from .inprocess import simulate
    p = dict(shared["params"], **job["overrides"], CTRL_TYPE=IDS[job["controller"]])
    t0 = time.perf_counter()
    keep = bool(shared.get("truth_dir"))
    r = simulate(shared["sitl_cfg"], p, shared["items"], shared["duration"], seed=job["seed"],
                 keep_truth=keep)
    row = {"id": job["id"], "point": job["point"], "controller": job["controller"], "seed": job["seed"]}
    sc = r["scores"]
    for g in GROUPS:
        for k in INDICES:
            row[f"{g}_{k}"] = sc[g][k]
    row["energy"] = sc["energy"]
    row["simulated_seconds"] = r["simulated_seconds"]
    row["run_seconds"] = r["wall_seconds"]
    row["wall_seconds"] = time.perf_counter() - t0
    row["worker"] = f"{socket.gethostname()}:{os.getpid()}"
    row["worker_rss_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    if keep:
        path = os.path.join(shared["truth_dir"], f"{job['id']}.truth.npy")
        np.save(path + ".tmp.npy", r["truth"])
        os.replace(path + ".tmp.npy", path)
        row["truth"] = os.path.relpath(path, os.path.dirname(shared["truth_dir"]))
    return row


# ------------------------------------------------------------------ where rows go

class Store:
    """DIR/runs.jsonl (appended per run: the record a resume reads) and DIR/runs.parquet."""

    def __init__(self, out_dir: str):
        self.jsonl = os.path.join(out_dir, "runs.jsonl")
        self.parquet = os.path.join(out_dir, "runs.parquet")
        self.rows = {}
        self.last_parquet = 0.0
        if os.path.exists(self.jsonl):
            with open(self.jsonl) as f:
                for line in f:
                    try:
                        r = json.loads(line)
                    except ValueError:
                        continue            # a line cut short by a kill: that run flies again
                    if isinstance(r, dict) and "id" in r:
                        self.rows[r["id"]] = r
        self.f = open(self.jsonl, "a")
        if self.f.tell() > 0:
            with open(self.jsonl, "rb") as g:
                g.seek(-1, os.SEEK_END)
                if g.read(1) != b"\n":
                    self.f.write("\n")         # a line cut short stays alone: the next one is whole

    def add(self, row: dict):
        self.rows[row["id"]] = row
        self.f.write(json.dumps(row) + "\n")
        self.f.flush()
        if time.monotonic() - self.last_parquet >= PARQUET_EVERY:
            self.write_parquet()

    def write_parquet(self):
        import pandas as pd
        if self.rows:
            tmp = self.parquet + ".tmp"
            pd.DataFrame(list(self.rows.values())).to_parquet(tmp, index=False)
            os.replace(tmp, self.parquet)
        self.last_parquet = time.monotonic()

    def close(self):
        self.write_parquet()
        self.f.close()


class Progress:
    """A progress bar on stderr: runs done, rate and ETA (one line per tenth when not a terminal)."""

    def __init__(self, total: int, log=None, stream=sys.stderr):
        self.total, self.done, self.t0 = total, 0, time.monotonic()
        self.stream = stream
        self.tty = hasattr(stream, "isatty") and stream.isatty()
        self.next = 0
        self.log = log

    def line(self) -> str:
        el = time.monotonic() - self.t0
        rate = self.done / el if el > 0 else 0.0
        eta = (self.total - self.done) / rate if rate > 0 else math.inf
        n = 30
        fill = int(n * self.done / self.total) if self.total else n
        return (f"gcs campaign: [{'#' * fill}{'.' * (n - fill)}] {self.done}/{self.total} runs, "
                f"{rate:.2f} runs/s, ETA {eta:.0f} s" if math.isfinite(eta) else
                f"gcs campaign: [{'#' * fill}{'.' * (n - fill)}] {self.done}/{self.total} runs")

    def step(self):
        self.done += 1
        if self.tty:
            self.stream.write("\r" + self.line())
            if self.done == self.total:
                self.stream.write("\n")
            self.stream.flush()
        elif self.done >= self.next or self.done == self.total:
            (self.log or (lambda s: print(s, file=self.stream, flush=True)))(self.line())
            self.next = self.done + max(1, self.total // 10)


# ------------------------------------------------------------------ running them

def _local_cluster(workers: int):
    import logging
    from dask.distributed import Client, LocalCluster
    cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                           dashboard_address=None, silence_logs=logging.ERROR)
    return Client(cluster), cluster


def execute(todo, shared, store: Store, progress: Progress, workers=None, scheduler=None,
            serial=False, log=print) -> dict:
    """Fly the jobs; rows go to the store as they finish. Returns where they ran."""
    if serial:
        for job in todo:
            store.add(fly(shared, job))
            progress.step()
        return {"backend": "serial (this process)", "workers": 1}
    from dask.distributed import Client, as_completed
    cluster = None
    if scheduler:
        client = Client(scheduler, timeout="20s")
        where = f"the Dask scheduler at {scheduler}"
    else:
        client, cluster = _local_cluster(workers)
        where = f"a local Dask cluster of {workers} worker processes"
    try:
        n = len(client.scheduler_info(n_workers=-1)["workers"])
        log(f"gcs campaign: running on {where} ({n} workers)")
        sh = client.scatter(shared, broadcast=True)
        futs = [client.submit(fly, sh, job, key=f"run-{job['id']}", pure=False) for job in todo]
        for f in as_completed(futs):
            store.add(f.result())
            progress.step()
        return {"backend": where, "workers": n}
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


# ------------------------------------------------------------------ the command

def run_campaign(config_path: str, out_dir: str, seeds=None, controllers=None, duration=None,
                 workers=None, log=print, wind_window=None, scheduler=None, serial=False,
                 mavlink=None, keep_truth=None) -> dict:
    from .experiment import _gains_certificates, gust_coverage, make_out_dir
    from .report import json_safe
    from .trajectories import mission_items
    t_start = time.monotonic()
    cfg, s = load(config_path, seeds, controllers, duration, wind_window)
    cfg["controllers"] = s["controllers"]
    mavlink = s["mavlink_sample"] if mavlink is None else int(mavlink)
    if keep_truth is not None:
        s["keep_truth"] = bool(keep_truth)
    _gains_certificates(cfg, lambda m: None)
    tr = cfg["trajectory"]
    items = mission_items(cfg["trajectory_obj"], s["duration"], float(tr.get("sample_dt", 0.1)),
                          int(tr.get("knots_xy", 10)), int(tr.get("knots_z", 1)))
    jobs = jobs_of(cfg, s)
    make_out_dir(out_dir)
    store = Store(out_dir)
    todo = [j for j in jobs if j["id"] not in store.rows]
    reused = len(jobs) - len(todo)
    workers = workers or os.cpu_count() or 1
    gust_s, gust_note = gust_coverage(cfg, s["duration"])
    log(f"gcs campaign: {s['name']}: {', '.join(s['controllers'])} x {len(s['seeds'])} seeds x "
        f"{len(s['points'])} point(s) = {len(jobs)} runs of {s['duration']:g} s"
        + (f"; {reused} already in {store.jsonl}, {len(todo)} to fly" if reused else "")
        + f"; results stream to {store.jsonl} and {store.parquet}")
    if gust_note:
        log(f"gcs campaign: note: {gust_note}")
    truth_dir = os.path.join(out_dir, "truth") if s["keep_truth"] else None
    if truth_dir:
        os.makedirs(truth_dir, exist_ok=True)
    shared = {"sitl_cfg": cfg["sitl"], "params": cfg["params"], "items": items,
              "duration": s["duration"], "truth_dir": truth_dir}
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
        claims_note = f"the gusts do not act over their whole window in these {s['duration']:g} s runs"
    an = analyse(runs, s, claims_note is None)
    wall = time.monotonic() - t_start        # the campaign, start to finish (the re-flights are extra)
    if mavlink:
        from .reflight import reflown
        checks = reflown(cfg, s, jobs, store.rows, mavlink, out_dir, log)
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
    out = {"campaign": s["name"], "config": s["config"], "experiment": s["experiment"],
           "duration": s["duration"], "seeds": s["seeds"], "controllers": s["controllers"],
           "points": [{"name": n, "overrides": o} for n, o in s["points"]],
           "gusts": {"seconds_in_mission": gust_s, "window": list(cfg["sitl"].wind.window or []),
                     "note": gust_note},
           "claims_note": claims_note, "statistics": "mean, 95 % CI by Student t, median, std; paired "
           "Wilcoxon signed-rank, rank-biserial r, Holm-corrected", **res,
           "summary": an["points"], "comparisons": an["comparisons"], "claims": an["claims"],
           "mavlink_check": checks, "runs": runs}
    path = os.path.join(out_dir, "campaign.json")
    write_atomic(path, json.dumps(json_safe(out), indent=1).encode())
    written = write_report(out_dir, s, res, an, runs, gust_note, claims_note, checks)
    for cl in an["claims"]:
        log(f"gcs campaign: claim: {cl['text']} ({cl['metric']}): {cl['verdict']}")
    log(f"gcs campaign: {len(flown)} runs flown, {sim:.0f} simulated s in {wall:.1f} s wall start to finish "
        f"({res['simulated_seconds_per_wall_second']:.0f} per wall s); wrote {path}, "
        + ", ".join(written) + f", {store.parquet}")
    return out
