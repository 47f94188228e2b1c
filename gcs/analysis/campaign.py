"""A campaign's statistics: per grid point, controller and metric (every declared index of every
group, and the energy: gcs.analysis.indices.METRICS) over the seeds; the runs' failure flags
counted per point and controller (gcs.analysis.flags, in each row's `flags`); paired comparisons
between every two controllers, Holm-corrected over all of them (a description); and the paper's
claims, each tested on its own seed-paired margin, Holm-corrected over the claims the campaign
tests (the family: gcs.analysis.stats.claim_test), with their verdicts."""
from __future__ import annotations

import itertools

from gcs.analysis import stats
from gcs.analysis.claims import for_experiment
from gcs.analysis.indices import METRICS, ROTOR_METRICS


def analyse(rows: list, c, claims_ok: bool) -> dict:
    """Statistics per point, controller and metric (gcs.analysis.indices.METRICS); paired
    comparisons (Holm over all of them); the paper's claims (only if claims_ok). c: the campaign
    (gcs.config.campaign.Campaign)."""
    by = {}
    for r in rows:
        by.setdefault(r["point"], {}).setdefault(r["controller"], {})[r["seed"]] = r
    out = {"points": {}, "comparisons": [], "claims": []}
    for pt, ctrls in by.items():
        # and, on a rotor-level vehicle, how hard its motors were driven (in every row of the point)
        rs_ = [r for rs in ctrls.values() for r in rs.values()]
        metrics = METRICS + tuple(m for m in ROTOR_METRICS if all(m in r for r in rs_))
        out["points"][pt] = {k: {m: stats.summary([rs[sd][m] for sd in sorted(rs)]) for m in metrics}
                             for k, rs in ctrls.items()}
        names = list(ctrls)
        for a, b in itertools.combinations(names, 2):
            common = sorted(set(ctrls[a]) & set(ctrls[b]))
            if len(common) < 2:
                continue
            for m in metrics:
                d = stats.paired([ctrls[a][sd][m] for sd in common], [ctrls[b][sd][m] for sd in common])
                out["comparisons"].append({"point": pt, "a": a, "b": b, "metric": m, **d})
    adj = stats.holm([c["p"] for c in out["comparisons"]]) if out["comparisons"] else []
    for cmp_, p in zip(out["comparisons"], adj):
        cmp_["p_holm"] = p
    out["flags"] = {pt: {k: flag_counts(rs.values()) for k, rs in ctrls.items()} for pt, ctrls in by.items()}
    if not claims_ok:
        return out
    comp = {(x["point"], x["a"], x["b"], x["metric"]): x for x in out["comparisons"]}
    for pt in by:
        for cl in for_experiment(c.experiment, by[pt]):
            vs = []
            for o in cl["among"]:
                if o == cl["best"]:
                    continue
                x = comp.get((pt, cl["best"], o, cl["metric"]))
                if x is None:
                    x2 = comp.get((pt, o, cl["best"], cl["metric"]))
                    if x2 is None:
                        continue
                    x = dict(x2, a=cl["best"], b=o, median_difference=-x2["median_difference"],
                             mean_difference=-x2["mean_difference"],
                             rank_biserial=-x2.get("rank_biserial", 0.0))
                vs.append(x)
            ours = {k: out["points"][pt][k][cl["metric"]] for k in cl["among"]}
            seeds = sorted(set.intersection(*(set(by[pt][k]) for k in cl["among"])))
            if len(seeds) < 2:
                continue
            test = stats.claim_test([by[pt][cl["best"]][sd][cl["metric"]] for sd in seeds],
                                    [[by[pt][o][sd][cl["metric"]] for sd in seeds] for o in cl["among"] if o != cl["best"]])
            failed = {k: out["flags"][pt][k]["failed"] for k in cl["among"] if out["flags"][pt][k]["failed"]}
            out["claims"].append({**cl, "point": pt, "ours": ours, "vs": vs, "test": test, "failed_runs": failed})
    m = len(out["claims"])
    for cl, p in zip(out["claims"], stats.holm([cl["test"]["p"] for cl in out["claims"]]) if m else []):
        cl["test"]["p_holm"] = p
        cl["verdict"] = stats.claim_verdict(cl["test"], m)
    out["family"] = {"claims": m, "alpha": stats.ALPHA, "seeds_needed": stats.seeds_needed(m) if m else None,
                     "test": "Wilcoxon signed-rank (exact, two-sided) of each claim's seed-paired margin, "
                             "Holm over the claims"}
    return out


def flag_counts(rows) -> dict:
    """Over one controller's runs at a point: how many runs, how many failed (a failure flag),
    and each flag's count (rows carry the flags' ids in `flags`, comma-separated, and the
    failures' in `failures`)."""
    rows = list(rows)
    each = {}
    for r in rows:
        for i in set((r.get("flags") or "").split(",")) - {""}:
            each[i] = each.get(i, 0) + 1
    return {"runs": len(rows), "failed": sum(1 for r in rows if r.get("failures")), "flags": each}
