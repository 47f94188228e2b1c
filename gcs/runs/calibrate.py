"""`gcs calibrate SPACE.yaml --out DIR`: the reading of the open constants that brings our indices
closest to the paper's, and for each claim the reading that favours it most.

Distance (gcs.analysis.sensitivity.distance): the root mean square, over every entry of the
paper's Tables 3-5 and its energies that the space's experiments fly, of ln(ours) - ln(paper),
ours the mean over the space's seeds of ln(index): one reading for both experiments (the paper
flew one set-up). The optimiser is scipy's bounded Nelder-Mead on the unit cube of the factors
calibrated (`--factors`, default: the continuous factors that DIR/sensitivity.json's Morris ranks
first for the distance, `calibrate.factors` per experiment, else every continuous one), the others at default,
started from the best of ours and the closest readings the sensitivity analysis sampled (each
experiment's, whole, and the two merged), within `--evaluations` readings; each discrete factor is then tried at its other levels. Runs are shared
with `gcs sensitivity` (the same DIR/<experiment>/runs.jsonl), so a resumed calibration flies only
what it has not flown.

For each claim: whether some reading flown here or by the sensitivity analysis makes it hold, the
one with the largest margin, and the claim's verdict at the calibrated reading.
"""
from __future__ import annotations

import json
import math
import os
import time

import numpy as np
from scipy.optimize import minimize

from gcs.analysis import sensitivity as sa
from gcs.config.experiment import make_out_dir
from gcs.config.space import defaults, unit, value
from gcs.errors import ConfigError
from gcs.link.jsonio import write_json
from gcs.link.outdir import holding
from gcs.report.sensitivity import calibration_report
from gcs.runs.campaign import close_cluster, open_cluster
from gcs.runs.sensitivity import Flights, _best, run_flags


def _choose(space, out_dir, names):
    cont = [f for f in space.factors if not f.levels]
    if names is not None:
        want = [n.strip() for n in names.split(",") if n.strip()]
        if not want:
            raise ConfigError(f"--factors {names!r}: name at least one factor of the space")
        by = {f.name: f for f in space.factors}
        bad = [n for n in want if n not in by]
        if bad:
            raise ConfigError(f"--factors: {', '.join(bad)} not in the space (it has {', '.join(by)})")
        return [by[n] for n in want if not by[n].levels], "named with --factors"
    p = os.path.join(out_dir, "sensitivity.json")
    if not os.path.exists(p):
        return cont, "every continuous factor (no sensitivity.json in DIR)"
    with open(p) as f:
        sens = json.load(f)
    pick, names = [], {f.name for f in cont}
    for e in sens["experiments"].values():      # each experiment's own first k, together
        m = e["morris"]["indices"]["distance"]
        mine = [n for n in sorted(m, key=lambda k: -m[k]["mu_star"]) if n in names][:space.calibrate["factors"]]
        pick += [n for n in mine if n not in pick]
    return [f for f in cont if f.name in pick], "ranked first by Morris for the distance (sensitivity.json)"


@holding
def run_calibrate(space, out_dir: str, workers=None, scheduler=None, serial=False, log=print, evaluations=None,
                  factors=None) -> dict:
    t0 = time.monotonic()
    make_out_dir(out_dir, "gcs calibrate")
    budget = int(evaluations if evaluations is not None else space.calibrate["evaluations"])
    if not 1 <= budget <= 10000:
        raise ConfigError(f"--evaluations {budget}: from 1 to 10000")
    chosen, why = _choose(space, out_dir, factors)
    targets = sa.paper_targets(space.experiments)
    if not targets:
        raise ConfigError(f"{space.name}: its experiments print none of the paper's tables to calibrate against")
    session = None if serial else open_cluster(workers or os.cpu_count() or 1, scheduler)
    fls = [Flights(space, e, out_dir, workers, scheduler, serial, log, label="gcs calibrate", session=session)
           for e in space.experiments]
    base = defaults(space.factors)
    note = duration_note(space.duration)
    if note:
        log(f"gcs calibrate: warning: {note}")
    log(f"gcs calibrate: {space.name}: distance over {len(targets)} of the paper's entries; factors "
        f"{', '.join(f.name for f in chosen) or 'none'} ({why}); at most {budget} readings of "
        f"{sum(len(f.exp.controllers) for f in fls) * len(space.seeds)} runs each")
    tried = []

    def evaluate(reading, what):
        outs = {fl.exp.name: fl.outputs([{k: reading[k] for k in (f.name for f in fl.factors)}], what)[0]
                for fl in fls}
        d = sa.distance(outs, targets)
        tried.append({"reading": dict(reading), "distance": d, "outputs": outs})
        log(f"gcs calibrate: reading {len(tried)}: distance {d:.4f}")
        return d

    try:
        d0 = evaluate(base, "our reading")
        start, d_start = dict(base), d0
        sens = os.path.join(out_dir, "sensitivity.json")
        if os.path.exists(sens):        # the closest sampled readings: each whole, and merged
            with open(sens) as f:
                s = json.load(f)
            es = sorted(s["experiments"].values(),      # the most improved decides a shared factor
                        key=lambda e: e["default"]["distance"] - e["closest_sampled"]["distance"])
            merged, cands = dict(base), []
            for e in es:
                merged.update({k: v for k, v in e["closest_sampled"]["reading"].items() if k in base})
                cands.append(dict(base, **{k: v for k, v in e["closest_sampled"]["reading"].items() if k in base}))
            for i, c in enumerate([merged] + cands):
                if c != base and c not in [t["reading"] for t in tried] and len(tried) < budget:
                    d = evaluate(c, "the closest sampled, merged" if i == 0 else "the closest sampled")
                    if d < d_start:
                        start, d_start = c, d

        def objective(u):
            r = dict(start, **{f.name: value(f, x) for f, x in zip(chosen, u)})
            for t in tried:                  # Nelder-Mead may ask the same point twice
                if t["reading"] == r:
                    return t["distance"]
            if len(tried) >= budget:
                return math.inf
            return evaluate(r, "a calibration step")

        if chosen and len(tried) < budget:
            x0 = np.array([unit(f, start[f.name]) for f in chosen])
            minimize(objective, x0, method="Nelder-Mead", bounds=[(0.0, 1.0)] * len(chosen),
                     options={"maxfev": budget - len(tried), "xatol": 0.02, "fatol": 1e-3,
                              "initial_simplex": _simplex(x0)})
        best = min(tried, key=lambda t: t["distance"])
        for f in space.factors:                 # each discrete factor at its other levels
            for lv in f.levels:
                if lv != best["reading"][f.name] and len(tried) < budget + len(f.levels):
                    evaluate(dict(best["reading"], **{f.name: lv}), f"{f.name} = {lv:g}")
        best = min(tried, key=lambda t: t["distance"])
    finally:
        for fl in fls:
            fl.close()
        if session is not None:
            close_cluster(session)
    seen = {fl.exp.name: {"unseen": dict(fl.unseen), "cannot_see": list(fl.cannot_see), "gust_note": fl.gust_note,
                          "flags": run_flags(fl.store.rows[i] for i in fl.used)} for fl in fls}
    return _write(space, out_dir, chosen, why, targets, tried, best, time.monotonic() - t0, log, seen, note)


PAPER_DURATION = 500.0      # s: the missions of the paper's Tables 3-5 and energies


def duration_note(duration: float) -> str | None:
    """Why a calibration of runs of another length than the paper's compares unlike numbers."""
    if abs(duration - PAPER_DURATION) < 1e-9:
        return None
    r = duration / PAPER_DURATION
    return (f"these runs are {duration:g} s, the paper's tables of {PAPER_DURATION:g} s missions: an index "
            f"integrates over the mission (IAE and ISE over {r:.2g} of its span, ITAE and ITSE weigh by t, about "
            f"{r * r:.2g} of it) and the energies grow with it, so the distance compares unlike numbers and the "
            "closest reading here says nothing of the paper's; calibrate 500 s runs")


def _simplex(x0):
    """A start simplex a quarter of the cube wide, each vertex inside it."""
    pts = [x0]
    for i in range(len(x0)):
        x = x0.copy()
        x[i] = x[i] + 0.25 if x[i] + 0.25 <= 1.0 else x[i] - 0.25
        pts.append(x)
    return np.array(pts)


def _write(space, out_dir, chosen, why, targets, tried, best, wall, log, seen=None, note=None) -> dict:
    claims = {}
    sens = os.path.join(out_dir, "sensitivity.json")
    s = json.load(open(sens)) if os.path.exists(sens) else {"experiments": {}}
    for e in space.experiments:
        pts = [(t["reading"], t["outputs"][e.name]) for t in tried]
        se = s["experiments"].get(e.name)
        if se:
            pts += [(se["default"]["reading"], se["default"])]
            pts += list(zip(se["morris"]["readings"], se["morris"]["points"]))
            if "sobol" in se:
                pts += list(zip(se["sobol"]["readings"], se["sobol"]["points"]))
        for cl in sa.claims_of(e, space.claims_as.get(e.name)):
            cid = cl["id"]
            at = best["outputs"][e.name]["claims"][cid]
            claims[f"{e.name}:{cid}"] = {"experiment": e.name, "claim": cid, "text": cl["text"],
                                         "ours": tried[0]["outputs"][e.name]["claims"][cid],
                                         "calibrated": at, "best": _best(pts, cid),
                                         "holds_somewhere": any(p[1]["claims"][cid]["verdict"] == "holds" for p in pts)}
    per = [{"experiment": e, "controller": c, "metric": m, "paper": v,
            "ours": math.exp(tried[0]["outputs"][e]["indices"][f"{c}:{m}"]),
            "calibrated": math.exp(best["outputs"][e]["indices"][f"{c}:{m}"])} for e, c, m, v in targets]
    res = {"space": space.name, "config": space.path, "seeds": list(space.seeds), "duration": space.duration,
           "factors": [f.name for f in chosen], "why": why, "distance": {"ours": tried[0]["distance"],
           "calibrated": best["distance"]}, "reading": best["reading"], "entries": per, "claims": claims,
           "evaluations": [{"reading": t["reading"], "distance": t["distance"]} for t in tried],
           "wall_seconds": wall, "factor_table": [dict(name=f.name, range=f.describe(), default=f.default,
                                                       source=f.source) for f in space.factors],
           "duration_note": note, "experiments": seen or {},
           "wind_window": list(space.wind_window) if space.wind_window else None}
    js = os.path.join(out_dir, "calibration.json")
    write_json(js, res, indent=1)
    mdp = calibration_report(out_dir, res)
    log(f"gcs calibrate: distance ours {res['distance']['ours']:.4f}, closest {res['distance']['calibrated']:.4f} "
        f"after {len(tried)} readings, {wall:.0f} s; wrote {js}, {mdp}")
    return res
