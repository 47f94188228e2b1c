"""Statistics of a campaign: per controller and metric over the gust seeds, and comparisons paired
by seed (pure: numpy and scipy.stats).

- summary: n, mean, standard deviation (ddof 1), median, min, max, and the 95 % confidence interval
  of the mean by Student's t (mean +- t_{0.975, n-1} s / sqrt(n)).
- paired: for controllers A and B flown on the same seeds, d = metric_A - metric_B per seed; the
  Wilcoxon signed-rank test (two-sided, scipy's exact distribution for small n without ties, else
  the normal approximation), its effect size, the matched-pairs rank-biserial correlation
  r = (W+ - W-) / (W+ + W-) in [-1, 1] (negative: A smaller), the median difference and the
  relative mean difference; p values then corrected for multiple comparisons by Holm's method
  over every comparison of the campaign (`holm`).
"""
from __future__ import annotations

import math

import numpy as np
from scipy import stats as sstats

LEVEL = 0.95
ALPHA = 0.05


def summary(values) -> dict:
    v = np.asarray(values, float)
    n = len(v)
    out = {"n": n, "mean": float(v.mean()) if n else math.nan,
           "std": float(v.std(ddof=1)) if n > 1 else 0.0,
           "median": float(np.median(v)) if n else math.nan,
           "min": float(v.min()) if n else math.nan, "max": float(v.max()) if n else math.nan}
    if n > 1:
        h = sstats.t.ppf(0.5 + LEVEL / 2, n - 1) * out["std"] / math.sqrt(n)
        out["ci95"] = [out["mean"] - h, out["mean"] + h]
    else:
        out["ci95"] = [out["mean"], out["mean"]]
    return out


def paired(a, b) -> dict:
    """A against B over the same seeds (a[i], b[i] from seed i)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    if a.shape != b.shape or len(a) == 0:
        raise ValueError("paired: the two samples must be of the same seeds")
    d = a - b
    nz = d[d != 0]
    out = {"n": int(len(d)), "median_difference": float(np.median(d)),
           "mean_difference": float(d.mean()),
           "relative_mean_difference": float(d.mean() / b.mean()) if b.mean() != 0 else math.nan}
    if len(nz) == 0:
        out.update({"p": 1.0, "rank_biserial": 0.0, "W_plus": 0.0, "W_minus": 0.0})
        return out
    ranks = sstats.rankdata(np.abs(nz))
    wp, wm = float(ranks[nz > 0].sum()), float(ranks[nz < 0].sum())
    res = sstats.wilcoxon(a, b, zero_method="wilcox", alternative="two-sided")
    out.update({"p": float(res.pvalue), "W_plus": wp, "W_minus": wm,
                "rank_biserial": (wp - wm) / (wp + wm)})
    return out


def holm(pvalues) -> list:
    """Holm's step-down adjusted p values, in the order given."""
    p = np.asarray(pvalues, float)
    m = len(p)
    order = np.argsort(p)
    adj = np.empty(m)
    run = 0.0
    for rank, i in enumerate(order):
        run = max(run, min(1.0, (m - rank) * p[i]))
        adj[i] = run
    return adj.tolist()


def verdict(best: str, comparisons: list) -> str:
    """A claim that `best` has the smallest value: holds if it is significantly smaller than every
    other (Holm-adjusted p < ALPHA, negative median difference), reversed if some other is
    significantly smaller, else not significant."""
    if any(c["p_holm"] < ALPHA and c["median_difference"] > 0 for c in comparisons):
        return "reversed"
    if comparisons and all(c["p_holm"] < ALPHA and c["median_difference"] < 0 for c in comparisons):
        return "holds"
    return "not significant"
