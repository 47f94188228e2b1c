"""`gcs sensitivity SPACE.yaml --out DIR`: a global sensitivity analysis of the paper's claims and
indices over a declared space of open constants (gcs.config.space), flown as a campaign.

For each experiment of the space, over the factors acting on its controllers:
1. Morris screening (SALib: `morris.trajectories` trajectories on a grid of `morris.levels`), plus
   the default reading (ours);
2. Sobol indices (SALib's Saltelli sample of base size `sobol.n`, first-order and total) over the
   `sobol.factors` factors Morris ranks first for the claims' margins, the others at default.
Every point flies every controller of the experiment on the same seeds (paired), in process
(gcs.runs.inprocess.simulate) on Dask as `gcs campaign` does (gcs.runs.campaign.execute: a local
cluster, --scheduler ADDRESS, or --serial). A run is named by the hash of what decides it: the
experiment, controller, seed, duration and the reading of the factors acting on that controller
(a factor another law ignores does not make a new run), so designs share runs, a killed analysis
resumes where it stopped (DIR/<experiment>/runs.jsonl), and any worker gives the same numbers.
The cost (runs, simulated seconds, the wall time expected from a run's measured cost) is said
before each design flies.
"""
from __future__ import annotations

import hashlib
import json
import os
import time

import numpy as np

from fc.laws import IDS
from gcs.analysis import sensitivity as sa
from gcs.analysis.campaign import flag_counts
from gcs.config.experiment import make_out_dir
from gcs.config.reading import configure, items_for
from gcs.config.space import defaults, effective, value
from gcs.errors import ConfigError
from gcs.link.outdir import holding
from gcs.report.sensitivity import write_report
from gcs.runs.campaign import close_cluster, execute, fly, open_cluster
from gcs.runs.store import Progress, Store


def run_key(exp, controller: str, seed: int, duration: float, eff: dict) -> str:
    key = {"experiment": exp.name, "controller": controller, "seed": int(seed), "duration": float(duration),
           "reading": {k: float(v) for k, v in sorted(eff.items())},
           "base": {"sitl": exp.sitl.as_dict(), "params": {k: float(v) for k, v in sorted(exp.params.items())}}}
    return hashlib.sha256(json.dumps(key, sort_keys=True).encode()).hexdigest()[:16]


class Flights:
    """One experiment's runs at readings of the space: flown once, kept in DIR/<name>/runs.jsonl."""

    def __init__(self, space, exp, out_dir: str, workers=None, scheduler=None, serial=False, log=print,
                 label="gcs sensitivity", session=None):
        self.space, self.exp, self.log, self.label = space, exp, log, label
        self.session = session          # gcs.runs.campaign.open_cluster, kept open by the caller
        self.factors = space.factors_for(exp)
        self.unseen = space.unseen(exp)
        self.cannot_see = space.cannot_see(exp)
        self.gust_note = space.gust_note(exp)
        self.used = set()           # the ids of the runs this analysis reads (its flags are counted)
        by = {}
        for n, why in self.unseen.items():
            by.setdefault(why, []).append(n)
        for why, names in by.items():
            if set(names) <= set(self.cannot_see):
                log(f"{label}: warning: {exp.name}: cannot see {', '.join(names)}: {why}; they are left out")
            else:
                log(f"{label}: {exp.name}: not varied, they cannot change its runs: {', '.join(names)} ({why})")
        if self.gust_note:
            log(f"{label}: {exp.name}: note: {self.gust_note}")
        if not self.factors:
            raise ConfigError(f"{space.name}: no factor of the space can change a run of {exp.name} here")
        self.claims = sa.claims_of(exp, space.claims_as.get(exp.name))
        if exp.name in space.claims_as and not self.claims:
            raise ConfigError(f"{space.name}: {exp.name} tests the claims of {space.claims_as[exp.name]!r}: the "
                              f"paper has none for {', '.join(exp.controllers)} there (paper_circle: PD, DSMC, "
                              "ISMC; paper_rose: ISMC, ASMC, HINF)")
        self.seeds, self.duration = space.seeds, space.duration
        self.items = exp.items(self.duration)
        self.dir = os.path.join(out_dir, exp.name)
        os.makedirs(self.dir, exist_ok=True)
        self.store = Store(self.dir)
        if self.store.skipped:
            log(f"{label}: warning: {self.store.skipped} line(s) of {self.store.jsonl} are not a run's record (cut "
                "short, binary or another shape): skipped; their runs fly again")
        self.workers, self.scheduler, self.serial = workers or os.cpu_count() or 1, scheduler, serial
        self.shared = {"sitl_cfg": exp.sitl, "params": dict(exp.params), "items": self.items,
                       "duration": self.duration, "truth_dir": None}
        self.flown_wall = 0.0

    def reading(self, u) -> dict:
        return {f.name: value(f, x) for f, x in zip(self.factors, u)}

    def jobs(self, readings) -> tuple:
        """(every (point, controller, seed) -> run id, the distinct jobs not yet flown)."""
        ids, todo = [], {}
        for i, r in enumerate(readings):
            mine = {}
            for c in self.exp.controllers:
                eff = effective(self.factors, r, c)
                cfg = params = items = None
                for sd in self.seeds:
                    rid = run_key(self.exp, c, sd, self.duration, eff)
                    mine[(c, sd)] = rid
                    if rid not in self.store.rows and rid not in todo:
                        if cfg is None:
                            cfg, params = configure(self.exp, self.factors, eff)
                            items = items_for(self.exp, self.factors, eff, self.duration)
                        todo[rid] = {"id": rid, "point": f"p{i}", "controller": c, "seed": int(sd),
                                     "overrides": {}, "sitl_cfg": cfg, "params": params}
                        if items is not None:       # a reference of its own (a trajectory factor)
                            todo[rid]["items"] = items
            ids.append(mine)
        return ids, list(todo.values())

    def run_cost(self) -> float:
        """Seconds of one run here: the mean of those flown (0 before any: `outputs` flies one first)."""
        done = [r["wall_seconds"] for r in self.store.rows.values() if "wall_seconds" in r]
        return float(np.mean(done)) if done else 0.0

    def outputs(self, readings, design: str) -> list:
        """Fly what is missing (cost said first) and return each reading's point outputs."""
        ids, todo = self.jobs(readings)
        total = len(readings) * len(self.exp.controllers) * len(self.seeds)
        if todo and not self.run_cost():        # measure a run's cost on this machine first
            first = todo.pop(0)
            self.store.add(fly(self.shared, first))
        t_run = self.run_cost()
        w = 1 if self.serial else self.workers
        self.log(f"{self.label}: {self.exp.name}, {design}: {len(readings)} points x {len(self.exp.controllers)} "
                 f"controllers x {len(self.seeds)} seeds = {total} runs of {self.duration:g} s; {len(todo)} to fly "
                 f"({len(todo) * self.duration:.0f} simulated s), the rest shared or already in {self.store.jsonl}; "
                 f"a run costs {t_run:.2f} s here, so about {len(todo) * t_run / w / 60:.1f} min on {w} worker(s)")
        if todo:
            t0 = time.monotonic()
            try:
                execute(todo, self.shared, self.store, Progress(len(todo), self.log, name=self.label),
                        self.workers, self.scheduler, self.serial, self.log, self.session)
            finally:
                self.store.write_parquet()
            self.flown_wall += time.monotonic() - t0
        outs = []
        for mine in ids:
            self.used.update(mine.values())
            rows = {k: self.store.rows[rid] for k, rid in mine.items()}
            po = sa.point_outputs(self.exp, rows, self.seeds, self.claims)
            po["distance"] = sa.distance({self.exp.name: po}, sa.paper_targets([self.exp]))
            outs.append(po)
        return outs

    def close(self):
        self.store.close()


def _vectors(outs, names) -> np.ndarray:
    return np.array([np.append(sa.output_vector(po, names[:-1]), po["distance"]) for po in outs])


def analyse_experiment(fl: Flights, out_dir: str, methods=("morris", "sobol")) -> dict:
    space, exp, factors = fl.space, fl.exp, fl.factors
    names = sa.output_names(exp, fl.claims) + ["distance"]
    res = {"experiment": exp.name, "controllers": list(exp.controllers), "seeds": list(fl.seeds),
           "duration": fl.duration, "factors": [f.name for f in factors],
           "claims": {cl["id"]: {k: cl[k] for k in ("text", "metric", "best", "among", "source")}
                      for cl in fl.claims}, "claims_as": space.claims_as.get(exp.name, exp.name)}
    d = defaults(factors)
    res["default"] = {"reading": d, **fl.outputs([d], "our reading")[0]}
    from SALib.sample import morris as ms, sobol as ss         # (heavy, and only here)
    m = space.morris
    X = ms.sample(sa.problem(factors), N=m["trajectories"], num_levels=m["levels"], seed=m["seed"])
    readings = [fl.reading(u) for u in X]
    outs = fl.outputs(readings, f"Morris ({m['trajectories']} trajectories)")
    Y = _vectors(outs, names)
    mo = sa.morris(factors, X, Y, names, m["levels"], m["seed"])
    rank = sa.ranking(mo, names)
    res["morris"] = {"trajectories": m["trajectories"], "levels": m["levels"], "X": X.tolist(),
                     "readings": readings, "points": outs, "indices": mo, "ranking": rank,
                     "shares": sa.shares(outs, res["claims"])}
    if "sobol" in methods:
        s = space.sobol
        top = [f for f in factors if f.name in rank[:s["factors"]]]
        Xs = ss.sample(sa.problem(top), s["n"], calc_second_order=False, scramble=True, seed=s["seed"])
        rs = [dict(d, **{f.name: value(f, x) for f, x in zip(top, u)}) for u in Xs]
        outs_s = fl.outputs(rs, f"Sobol (base {s['n']}, {', '.join(f.name for f in top)})")
        Ys = _vectors(outs_s, names)
        res["sobol"] = {"n": s["n"], "factors": [f.name for f in top], "readings": rs, "points": outs_s,
                        "indices": sa.sobol(top, Ys, names, s["seed"]), "shares": sa.shares(outs_s, res["claims"])}
    pts = [(res["default"]["reading"], res["default"])] + list(zip(readings, outs))
    if "sobol" in res:
        pts += list(zip(res["sobol"]["readings"], res["sobol"]["points"]))
    res["best_for_claim"] = {cid: _best(pts, cid) for cid in res["claims"]}
    bd = min(pts, key=lambda p: p[1]["distance"])
    res["closest_sampled"] = {"reading": bd[0], "distance": bd[1]["distance"],
                              "claims": {c: bd[1]["claims"][c]["verdict"] for c in res["claims"]}}
    res["runs"] = len(fl.used)                # distinct runs behind every point (shared ones once)
    res["unseen"] = dict(fl.unseen)
    res["cannot_see"] = list(fl.cannot_see)
    res["gust_note"] = fl.gust_note
    res["flags"] = run_flags(fl.store.rows[i] for i in fl.used)
    return res


def run_flags(rows) -> dict:
    """Per controller over distinct runs: how many, how many failed, each flag's count."""
    by = {}
    for r in rows:
        by.setdefault(r["controller"], []).append(r)
    return {c: flag_counts(rs) for c, rs in by.items()}


def _best(pts, cid) -> dict:
    r, po = max(pts, key=lambda p: p[1]["claims"][cid]["margin"])
    c = po["claims"][cid]
    return {"reading": r, "margin": c["margin"], "ci95": c["ci95"], "verdict": c["verdict"],
            "of_points": len(pts)}


@holding
def run_sensitivity(space, out_dir: str, workers=None, scheduler=None, serial=False, log=print,
                    methods=("morris", "sobol")) -> dict:
    t0 = time.monotonic()
    make_out_dir(out_dir, "gcs sensitivity")
    log(f"gcs sensitivity: {space.name}: {len(space.factors)} factors, {len(space.experiments)} experiments, "
        f"{len(space.seeds)} seeds a point; runs stream to {out_dir}/<experiment>/runs.jsonl")
    res = {"space": space.name, "config": space.path, "seeds": list(space.seeds), "duration": space.duration,
           "wind_window": list(space.wind_window) if space.wind_window else None,
           "factors": [dict(name=f.name, target=f.target, range=f.describe(), default=f.default,
                            controllers=list(f.controllers), params=list(f.params), source=f.source)
                       for f in space.factors], "experiments": {}}
    walls = {}
    session = None if serial else open_cluster(workers or os.cpu_count() or 1, scheduler)
    try:
        for exp in space.experiments:
            for c in exp.controllers:
                if c not in IDS:
                    raise ValueError(f"{exp.name}: unknown controller {c}")
            fl = Flights(space, exp, out_dir, workers, scheduler, serial, log, session=session)
            te = time.monotonic()
            try:
                res["experiments"][exp.name] = analyse_experiment(fl, out_dir, methods)
            finally:
                fl.close()
            walls[exp.name] = {"wall_seconds": time.monotonic() - te, "flight_wall_seconds": fl.flown_wall}
    finally:
        if session is not None:
            close_cluster(session)
    res["cost"] = {"per_experiment": walls, "wall_seconds": time.monotonic() - t0,
                   "workers": 1 if serial else (workers or os.cpu_count() or 1),
                   "backend": f"Dask scheduler {scheduler}" if scheduler else "serial" if serial else "local Dask"}
    written = write_report(out_dir, space, res)
    for name, e in res["experiments"].items():
        for cid, b in e["best_for_claim"].items():
            dv = e["default"]["claims"][cid]
            log(f"gcs sensitivity: {name} {cid}: ours {dv['verdict']} (margin {dv['margin']:+.3f}); "
                f"holds at {e['morris']['shares'][cid]['holds']['share']:.0%} of the Morris points; "
                f"largest margin {b['margin']:+.3f} ({b['verdict']})")
    log(f"gcs sensitivity: {res['cost']['wall_seconds']:.0f} s wall; wrote " + ", ".join(written))
    return res
