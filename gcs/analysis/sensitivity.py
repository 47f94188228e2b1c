"""What a sensitivity analysis measures at each point of the space (pure: numpy, scipy, SALib).

At a point (one reading of the open constants) every controller flies the same seeds. For each
claim of gcs.analysis.claims (one controller has the least value of a metric among some) the
**margin** of seed s is

    d_s = ln(min over the others o of m_o,s) - ln(m_best,s)

(> 0: the claim holds on that seed, by a factor e^d_s), and the point's margin is its mean over
the seeds with a Student t 95 % interval: the claim **holds** at the point if the interval lies
above 0, is **reversed** below 0, else **not significant**. Each index of each controller is an
output too: the mean over the seeds of ln(metric). Logarithms make the outputs of indices that
span decades comparable, and a margin a relative one. A lost vehicle's indices are capped at
CAP (a finite output SALib can take; the cap is reported).

Morris's elementary effects (mu*, sigma, SALib's bootstrap interval of mu*) and Sobol's first-
order and total indices (S1, ST, their intervals) are SALib's, on the unit cube of the factors.
The share of the space where a claim holds is the share of a design's points where it does,
with a Wilson 95 % interval.
"""
from __future__ import annotations

import math

import numpy as np

from gcs.analysis import stats
from gcs.analysis.claims import for_experiment
from gcs.config.paper import PAPER, PAPER_ENERGY

CAP = 1e12          # a metric beyond this (or not finite: a lost vehicle) counts as this
TABLE_METRICS = ("attitude_IAE", "attitude_ISE", "attitude_ITAE", "attitude_ITSE", "altitude_IAE",
                 "altitude_ISE", "altitude_ITAE", "altitude_ITSE", "translation_IAE", "translation_ISE",
                 "translation_ITAE", "translation_ITSE", "energy")


def _ln(v) -> float:
    v = float(v)
    return math.log(CAP) if not math.isfinite(v) or v > CAP else math.log(max(v, 1e-300))


def claims_of(exp, claims_as=None) -> list:
    """The paper's claims an experiment tests: its own, or those of the paper's experiment it
    stands for (`claims_as`: a realistic vehicle flying Section 4.1's mission)."""
    return for_experiment(claims_as or exp.name, exp.controllers)


def point_outputs(exp, rows: dict, seeds, claims=None) -> dict:
    """rows[(controller, seed)] -> the run's row. Returns {"claims": {id: {...}}, "indices": {...}}."""
    out = {"claims": {}, "indices": {}, "capped": 0, "failed": {}}
    for c in exp.controllers:
        k = sum(1 for s in seeds if rows[(c, s)].get("failures"))
        if k:
            out["failed"][c] = k
        for m in TABLE_METRICS:
            vals = [rows[(c, s)][m] for s in seeds]
            out["capped"] += sum(1 for v in vals if not math.isfinite(v) or v > CAP)
            out["indices"][f"{c}:{m}"] = float(np.mean([_ln(v) for v in vals]))
    # every seed the same run (nothing random acted: no gust inside the runs, no sensor noise):
    # the seeds' interval is then of one run, not of a spread (said by the reports)
    out["seeds_identical"] = len(seeds) > 1 and all(
        rows[(c, s)][m] == rows[(c, seeds[0])][m] for c in exp.controllers for s in seeds for m in TABLE_METRICS)
    for cl in claims_of(exp) if claims is None else claims:
        others = [o for o in cl["among"] if o != cl["best"]]
        d = [min(_ln(rows[(o, s)][cl["metric"]]) for o in others) - _ln(rows[(cl["best"], s)][cl["metric"]])
             for s in seeds]
        sm = stats.summary(d)
        lo, hi = sm["ci95"]
        verdict = "holds" if lo > 0 else "reversed" if hi < 0 else "not significant"
        out["claims"][cl["id"]] = {"margin": sm["mean"], "ci95": [lo, hi], "verdict": verdict,
                                   "seeds_holding": int(sum(1 for x in d if x > 0))}
    return out


def output_names(exp, claims=None) -> list:
    return [f"claim:{cl['id']}" for cl in (claims_of(exp) if claims is None else claims)] + [f"{c}:{m}" for c in exp.controllers
                                                             for m in TABLE_METRICS]


def output_vector(po: dict, names) -> np.ndarray:
    return np.array([po["claims"][n[6:]]["margin"] if n.startswith("claim:") else po["indices"][n]
                     for n in names], float)


def problem(factors) -> dict:
    """SALib's problem: every factor on [0, 1] (gcs.config.space.value reads it)."""
    return {"num_vars": len(factors), "names": [f.name for f in factors], "bounds": [[0.0, 1.0]] * len(factors)}


def morris(factors, X, Y, names, levels: int, seed: int) -> dict:
    """{output: {factor: {mu_star, mu_star_conf, sigma, mu}}} by SALib's Morris method."""
    from SALib.analyze import morris as ma
    prob = problem(factors)
    out = {}
    for j, n in enumerate(names):
        si = ma.analyze(prob, X, Y[:, j], num_levels=levels, conf_level=0.95, num_resamples=1000, seed=seed)
        out[n] = {f.name: {"mu_star": float(si["mu_star"][i]), "mu_star_conf": float(si["mu_star_conf"][i]),
                           "sigma": float(si["sigma"][i]), "mu": float(si["mu"][i])}
                  for i, f in enumerate(factors)}
    return out


def sobol(factors, Y, names, seed: int) -> dict:
    """{output: {factor: {S1, S1_conf, ST, ST_conf}}} by SALib's Sobol (Saltelli) estimator."""
    from SALib.analyze import sobol as sa
    prob = problem(factors)
    out = {}
    for j, n in enumerate(names):
        y = Y[:, j]
        if np.ptp(y) == 0:          # the output does not move: every index 0
            out[n] = {f.name: {"S1": 0.0, "S1_conf": 0.0, "ST": 0.0, "ST_conf": 0.0} for f in factors}
            continue
        si = sa.analyze(prob, y, calc_second_order=False, conf_level=0.95, num_resamples=1000, seed=seed)
        out[n] = {f.name: {k: float(si[k][i]) for k in ("S1", "S1_conf", "ST", "ST_conf")}
                  for i, f in enumerate(factors)}
    return out


def ranking(mo: dict, names) -> list:
    """The factors by how much they move the claims' margins: for each claim mu* over its
    largest, then the largest over the claims (ties by the sum)."""
    claim_outputs = [n for n in names if n.startswith("claim:")] or list(names)
    score = {}
    for n in claim_outputs:
        top = max((v["mu_star"] for v in mo[n].values()), default=0.0) or 1.0
        for f, v in mo[n].items():
            s = score.setdefault(f, [0.0, 0.0])
            s[0] = max(s[0], v["mu_star"] / top)
            s[1] += v["mu_star"] / top
    return sorted(score, key=lambda f: (-score[f][0], -score[f][1]))


def wilson(k: int, n: int) -> list:
    """The Wilson 95 % interval of a share k / n."""
    if n == 0:
        return [0.0, 1.0]
    z = 1.959963984540054
    p = k / n
    d = 1 + z * z / n
    c = (p + z * z / (2 * n)) / d
    h = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / d
    return [max(0.0, c - h), min(1.0, c + h)]


def shares(point_outs: list, claim_ids) -> dict:
    """Per claim: the share of the points where it holds / is reversed / is not significant."""
    n = len(point_outs)
    out = {}
    for cid in claim_ids:
        v = [po["claims"][cid]["verdict"] for po in point_outs]
        out[cid] = {k: {"share": v.count(k) / n if n else 0.0, "ci95": wilson(v.count(k), n)}
                    for k in ("holds", "reversed", "not significant")}
        out[cid]["points"] = n
    return out


def distance(outs: dict, paper_values: list) -> float:
    """The calibration's distance: the root mean square of ln(ours) - ln(paper) over the paper's
    table entries and energies. outs: {experiment name: point_outputs}; paper_values: [(experiment,
    controller, metric, value)] (gcs.config.paper, via paper_targets)."""
    d = [outs[e]["indices"][f"{c}:{m}"] - math.log(v) for e, c, m, v in paper_values]
    return float(math.sqrt(np.mean(np.square(d)))) if d else math.nan


def paper_targets(exps) -> list:
    """[(experiment, controller, metric, paper's value)] of the tables and energies the paper
    prints for the experiments' controllers (Tables 3-5, eq. 71's energies)."""
    out = []
    for e in exps:
        for group, table in e.tables.items():
            if group == "energy":
                for c, v in PAPER_ENERGY[table].items():
                    if c in e.controllers:
                        out.append((e.name, c, "energy", float(v)))
                continue
            t = PAPER[table]
            for c, vals in t["rows"].items():
                if c in e.controllers:
                    for k, v in zip(("IAE", "ISE", "ITAE", "ITSE"), vals):
                        out.append((e.name, c, f"{t['group']}_{k}", float(v)))
    return out
