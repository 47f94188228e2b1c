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

GROUPS = ("attitude", "altitude", "translation")
INDICES = ("IAE", "ISE", "ITAE", "ITSE")
METRICS = tuple(f"{g}_{k}" for g in GROUPS for k in INDICES) + ("energy",)
PARQUET_EVERY = 5.0          # s between rewrites of runs.parquet while the campaign runs


# ------------------------------------------------------------------ the config and the jobs

def _seeds(v):
    if isinstance(v, str):
        from .cli import _seeds as parse
        return parse(v)
    if isinstance(v, int):
        return [v]
    return [int(x) for x in v]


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
    if not (math.isfinite(s["duration"]) and s["duration"] > 0):
        raise ConfigError(f"duration must be > 0, got {s['duration']}")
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


# ------------------------------------------------------------------ the same runs over MAVLink

def sample(jobs, n: int) -> list:
    """n jobs spread over the controllers and points, the same ones every time (by run name)."""
    by = {}
    for j in sorted(jobs, key=lambda j: j["id"]):
        by.setdefault((j["point"], j["controller"]), []).append(j)
    out, groups = [], list(by.values())
    i = 0
    while len(out) < min(n, len(jobs)):
        g = groups[i % len(groups)]
        k = i // len(groups)
        if k < len(g):
            out.append(g[k])
        i += 1
    return out


def reflown(cfg, s, jobs, rows, n, out_dir, log=print) -> list:
    """Fly a sample of the campaign's runs through three processes (sitl + fc over MAVLink, as
    `gcs experiment`) and compare: the 1 kHz truth log with the in-process run's (bit for bit), the
    indices scored from it with the campaign's, and the FC's energy (float32 over MAVLink)."""
    import copy
    from fc.laws import IDS
    from sitl.truthlog import load as load_truth
    from .experiment import fly_one
    from .inprocess import score, simulate
    from .trajectories import mission_items
    out = []
    tr = cfg["trajectory"]
    items = mission_items(cfg["trajectory_obj"], s["duration"], float(tr.get("sample_dt", 0.1)),
                          int(tr.get("knots_xy", 10)), int(tr.get("knots_z", 1)))
    for job in sample(jobs, n):
        d = os.path.join(out_dir, "mavlink", job["id"])
        os.makedirs(d, exist_ok=True)
        c = copy.copy(cfg)
        c["params"] = dict(cfg["params"], **job["overrides"])
        c.pop("certificate_lines", None)
        log(f"gcs campaign: re-flying {job['controller']} seed {job['seed']} [{job['point']}] over MAVLink "
            f"(three processes) into {d}")
        r3 = fly_one(c, job["controller"], d, s["duration"], job["seed"], log=lambda m: None, items=items)
        truth = load_truth(os.path.join(d, f"{job['controller']}.truth.npy"))
        truth = truth[(truth["t_flight"] >= 0) & (truth["t_flight"] <= s["duration"] + 1e-9)]
        ip = simulate(cfg["sitl"], dict(c["params"], CTRL_TYPE=IDS[job["controller"]]), items,
                      s["duration"], seed=job["seed"])
        m = min(len(truth), len(ip["truth"]))
        cols = ("px", "py", "pz", "vx", "vy", "vz", "phi", "theta", "psi", "u_z", "tau_phi", "tau_theta",
                "tau_psi", "delta_x", "delta_y", "delta_z")
        same = m > 1 and all(np.array_equal(truth[k][:m], ip["truth"][k][:m]) for k in cols)
        sc = score({"truth": truth[:m], "reference": ip["reference"][:m], "energy": ip["energy"]}, s["duration"])
        row = rows[job["id"]]
        worst = max(abs(sc[g][k] - row[f"{g}_{k}"]) / max(abs(row[f"{g}_{k}"]), 1e-300)
                    for g in GROUPS for k in INDICES)
        e32 = float(np.float32(row["energy"]))
        tl = {f"{g}_ISE": r3.get(g, {}).get("ISE") for g in GROUPS}
        out.append({"id": job["id"], "controller": job["controller"], "seed": job["seed"], "point": job["point"],
                    "truth_rows": int(m), "truth_bit_identical": bool(same),
                    "indices_worst_relative_difference": worst, "energy_mavlink": r3.get("energy"),
                    "energy_campaign": row["energy"],
                    "energy_equal_to_float32": bool(r3.get("energy") == e32),
                    "tlog_ISE_50Hz": tl, "campaign_ISE_1kHz": {f"{g}_ISE": row[f"{g}_ISE"] for g in GROUPS},
                    "wall_seconds": r3.get("wall_seconds")})
        log(f"gcs campaign:   truth {'bit-identical' if same else 'DIFFERENT'} over {m} rows; indices within "
            f"{worst:.1e} (relative); energy {r3.get('energy')} over MAVLink (float32) against "
            f"{row['energy']:.10g} ({'equal' if r3.get('energy') == e32 else 'NOT equal'} to float32 rounding)")
    return out


# ------------------------------------------------------------------ statistics and report

def analyse(rows: list, s: dict, claims_ok: bool) -> dict:
    """Statistics per point, controller and metric; paired comparisons (Holm over all of them);
    the paper's claims (only if claims_ok)."""
    from . import stats
    from .claims import for_experiment
    by = {}
    for r in rows:
        by.setdefault(r["point"], {}).setdefault(r["controller"], {})[r["seed"]] = r
    out = {"points": {}, "comparisons": [], "claims": []}
    for pt, ctrls in by.items():
        out["points"][pt] = {c: {m: stats.summary([rs[sd][m] for sd in sorted(rs)]) for m in METRICS}
                             for c, rs in ctrls.items()}
        names = list(ctrls)
        for a, b in itertools.combinations(names, 2):
            common = sorted(set(ctrls[a]) & set(ctrls[b]))
            if len(common) < 2:
                continue
            for m in METRICS:
                d = stats.paired([ctrls[a][sd][m] for sd in common], [ctrls[b][sd][m] for sd in common])
                out["comparisons"].append({"point": pt, "a": a, "b": b, "metric": m, **d})
    adj = stats.holm([c["p"] for c in out["comparisons"]]) if out["comparisons"] else []
    for c, p in zip(out["comparisons"], adj):
        c["p_holm"] = p
    if not claims_ok:
        return out
    comp = {(c["point"], c["a"], c["b"], c["metric"]): c for c in out["comparisons"]}
    for pt in by:
        for cl in for_experiment(s["experiment"], by[pt]):
            vs = []
            for o in cl["among"]:
                if o == cl["best"]:
                    continue
                c = comp.get((pt, cl["best"], o, cl["metric"]))
                if c is None:
                    c2 = comp.get((pt, o, cl["best"], cl["metric"]))
                    if c2 is None:
                        continue
                    c = dict(c2, a=cl["best"], b=o, median_difference=-c2["median_difference"],
                             mean_difference=-c2["mean_difference"],
                             rank_biserial=-c2.get("rank_biserial", 0.0))
                vs.append(c)
            ours = {c: out["points"][pt][c][cl["metric"]] for c in cl["among"]}
            out["claims"].append({**cl, "point": pt, "ours": ours, "vs": vs,
                                  "verdict": stats.verdict(cl["best"], vs)})
    return out


def _f(v):
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "n/a"
    a = abs(v)
    return f"{v:.3e}" if a and (a >= 1e5 or a < 1e-3) else f"{v:.4g}"


def write_report(out_dir, s, res, an, runs, gust_note, claims_note, checks=()) -> list:
    lines = [f"# Campaign: {s['name']}", "",
             f"Experiment `{s['experiment']}`: {', '.join(s['controllers'])} x {len(s['seeds'])} gust seeds "
             f"({s['seeds'][0]}..{s['seeds'][-1]}) x {len(s['points'])} grid point(s) = {res['runs']} runs of "
             f"{s['duration']:g} s, on {res['backend']}; {res['wall_seconds']:.1f} s wall start to finish, "
             f"{res['simulated_seconds_per_wall_second']:.0f} simulated s per wall s"
             + (f" ({res['reused']} runs reused from an earlier run of this campaign)" if res.get("reused") else "") + ".",
             "", "Each run: the in-process loop of the sitl and fc kernels (bit for bit the three-process "
             "flight), its error indices (eq. 70) streamed at 1 kHz against the reference the FC flies, "
             "the energy of eq. (71). Statistics over the seeds: mean with its 95 % confidence interval "
             "(Student t), median, standard deviation. Comparisons paired by seed: Wilcoxon signed-rank "
             "test, effect size r (matched-pairs rank-biserial, negative: the first has less), p values "
             f"Holm-corrected over all {len(an['comparisons'])} comparisons.", ""]
    if gust_note:
        lines += [f"**Note: {gust_note}.**", ""]
    for pt, ctrls in an["points"].items():
        if len(an["points"]) > 1:
            lines += [f"## Grid point {pt}", ""]
        lines += ["| Controller | metric | mean [95 % CI] | median | std |", "|---|---|---|---|---|"]
        for c, ms in ctrls.items():
            for m in ("attitude_ISE", "altitude_ISE", "translation_ISE", "attitude_IAE", "altitude_IAE",
                      "translation_IAE", "energy"):
                v = ms[m]
                lines.append(f"| {c} | {m} | {_f(v['mean'])} [{_f(v['ci95'][0])}, {_f(v['ci95'][1])}] | "
                             f"{_f(v['median'])} | {_f(v['std'])} |")
        lines.append("")
    lines += ["## The paper's claims", ""]
    if claims_note:
        lines += [f"Not tested: {claims_note}.", ""]
    elif not an["claims"]:
        lines += ["This experiment has no claims of the paper (or not all their controllers were flown).", ""]
    else:
        lines += ["| Claim | source | paper | ours: mean [95 % CI] over the seeds | comparisons (median difference, r, Holm p) | verdict |",
                  "|---|---|---|---|---|---|"]
        for cl in an["claims"]:
            paper = ", ".join(f"{c} {_f(v)}" for c, v in cl["paper"].items()) or "stated, no value"
            ours = "; ".join(f"{c} {_f(v['mean'])} [{_f(v['ci95'][0])}, {_f(v['ci95'][1])}]"
                             for c, v in cl["ours"].items())
            vs = "; ".join(f"vs {c['b']}: {_f(c['median_difference'])}, r {c.get('rank_biserial', 0):+.2f}, "
                           f"p {_f(c['p_holm'])}" for c in cl["vs"])
            pt = f" [{cl['point']}]" if len(an["points"]) > 1 else ""
            lines.append(f"| {cl['text']} ({cl['metric']}){pt} | {cl['source']} | {paper} | {ours} | {vs} | "
                         f"**{cl['verdict']}** |")
        lines.append("")
    if checks:
        lines += ["## The same runs over MAVLink", "",
                  "A sample re-flown through three processes (`sitl` + `fc` over MAVLink, as `gcs experiment`): "
                  "the 1 kHz truth logs compared with the in-process runs', the indices scored from them with "
                  "the campaign's, the FC's energy (float32 in its telemetry) with the campaign's.", "",
                  "| run | controller | seed | truth rows | truth bit-identical | indices, worst relative difference | "
                  "energy over MAVLink | campaign energy | equal to float32 |", "|---|---|---|---|---|---|---|---|---|"]
        for c in checks:
            lines.append(f"| {c['id']} | {c['controller']} | {c['seed']} | {c['truth_rows']} | "
                         f"{'yes' if c['truth_bit_identical'] else '**no**'} | {c['indices_worst_relative_difference']:.1e} | "
                         f"{c['energy_mavlink']} | {c['energy_campaign']:.10g} | "
                         f"{'yes' if c['energy_equal_to_float32'] else '**no**'} |")
        lines.append("")
    lines += ["## Files", "", "- `runs.parquet`, `runs.jsonl`: one row per run (pandas: "
              "`pd.read_parquet('runs.parquet')`)", "- `campaign.json`: the statistics, comparisons and claims",
              "- `campaign_boxplots.png`: the distributions over the seeds", ""]
    md = os.path.join(out_dir, "campaign.md")
    with open(md, "w") as f:
        f.write("\n".join(lines) + "\n")
    png = os.path.join(out_dir, "campaign_boxplots.png")
    boxplots(runs, s, png)
    return [md, png]


def boxplots(runs, s, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from .figures import sty
    ms = ("attitude_ISE", "altitude_ISE", "translation_ISE", "energy")
    pts = list(dict.fromkeys(r["point"] for r in runs))
    fig, axs = plt.subplots(len(pts), len(ms), figsize=(4 * len(ms), 3.6 * len(pts)), squeeze=False,
                            constrained_layout=True)
    for i, pt in enumerate(pts):
        for j, m in enumerate(ms):
            ax = axs[i][j]
            data = [[r[m] for r in runs if r["point"] == pt and r["controller"] == c] for c in s["controllers"]]
            bp = ax.boxplot(data, showmeans=True, patch_artist=True)
            ax.set_xticks(range(1, len(s["controllers"]) + 1), s["controllers"])
            for patch, c in zip(bp["boxes"], s["controllers"]):
                patch.set_facecolor(sty(c).get("color", "tab:blue"))
                patch.set_alpha(0.35)
            for k, (d, c) in enumerate(zip(data, s["controllers"])):
                ax.plot(np.full(len(d), k + 1) + np.linspace(-0.12, 0.12, len(d)), d, ".", ms=3,
                        color=sty(c).get("color", "k"))
            ax.set_title(f"{m}" + (f" [{pt}]" if len(pts) > 1 else ""), fontsize=10)
            ax.set_yscale("log")
    fig.suptitle(f"{s['name']}: {len(s['seeds'])} gust seeds, {s['duration']:g} s runs "
                 "(box: quartiles, line: median, triangle: mean)", fontsize=11)
    fig.savefig(path, dpi=100)
    plt.close(fig)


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
    checks = reflown(cfg, s, jobs, store.rows, mavlink, out_dir, log) if mavlink else []
    flown = [r for r in runs if r["id"] in {j["id"] for j in todo}]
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
    with open(path + ".tmp", "w") as f:
        json.dump(json_safe(out), f, indent=1)
    os.replace(path + ".tmp", path)
    written = write_report(out_dir, s, res, an, runs, gust_note, claims_note, checks)
    for cl in an["claims"]:
        log(f"gcs campaign: claim: {cl['text']} ({cl['metric']}): {cl['verdict']}")
    log(f"gcs campaign: {len(flown)} runs flown, {sim:.0f} simulated s in {wall:.1f} s wall start to finish "
        f"({res['simulated_seconds_per_wall_second']:.0f} per wall s); wrote {path}, "
        + ", ".join(written) + f", {store.parquet}")
    return out
