"""Statistics of a campaign: per controller and metric over the gust seeds, and comparisons paired
by seed (pure: numpy and scipy.stats).

- summary: n, mean, standard deviation (ddof 1), median, min, max, and the 95 % confidence interval
  of the mean by Student's t (mean +- t_{0.975, n-1} s / sqrt(n)).
- paired: for controllers A and B flown on the same seeds, d = metric_A - metric_B per seed; the
  Wilcoxon signed-rank test (two-sided, scipy's exact distribution for small n without ties, else
  the normal approximation), its effect size, the matched-pairs rank-biserial correlation
  r = (W+ - W-) / (W+ + W-) in [-1, 1] (negative: A smaller), the median difference and the
  relative mean difference; p values then corrected for multiple comparisons by Holm's method
  over every comparison of the campaign (`holm`): a description of every pair, not the test of
  the paper's claims.
- claim_test: a claim of the paper ("B has the least metric among these") tested on its own
  margin, seed by seed d_s = ln(min over the others of m_o,s) - ln(m_B,s) (> 0: it holds on that
  seed, by a factor e^d_s): the Wilcoxon signed-rank test of d (two-sided: a reversal is a
  finding as much as a confirmation), the mean margin with its 95 % t interval (the effect size,
  as a ratio e^margin), the seeds on which it holds. The family of the Holm correction is the
  claims a campaign tests (`claim_verdict`), and `seeds_needed(m)` the fewest seeds with which
  a claim of a family of m can reach significance at all: the exact test's smallest two-sided
  p with n seeds all agreeing is 2 / 2^n, and Holm's first step asks p < ALPHA / m.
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
        out["ci95"] = [float(out["mean"] - h), float(out["mean"] + h)]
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


def smallest_p(n: int) -> float:
    """The exact signed-rank test's smallest two-sided p with n paired seeds (every seed agreeing,
    no ties): 2 / 2^n."""
    return 2.0 / 2.0 ** n if n > 0 else 1.0


def seeds_needed(m: int, alpha: float = ALPHA) -> int:
    """The fewest seeds with which a claim of a Holm family of m can reach significance: the
    smallest n with 2 / 2^n < alpha / m (Holm's strictest threshold, which the first rejection
    must pass)."""
    n = 1
    while smallest_p(n) >= alpha / max(m, 1):
        n += 1
    return n


def claim_test(best_values, others_values) -> dict:
    """A claim that `best` has the least value, on its per-seed margin (the module's docstring).
    best_values: the claimed best's metric per seed; others_values: a list, one per other
    controller, of theirs on the same seeds. The logarithms of values <= 0 or not finite are
    clipped to +-700 (a lost vehicle's index), so the margin stays a number."""
    def ln(v):
        v = np.asarray(v, float)
        out = np.where(np.isfinite(v), -700.0, 700.0)       # 0: a perfect index; NaN, inf: a lost vehicle
        pos = np.isfinite(v) & (v > 0)
        out[pos] = np.log(v[pos])
        return np.clip(out, -700.0, 700.0)
    b = ln(best_values)
    o = np.min(np.stack([ln(x) for x in others_values]), axis=0)
    d = o - b
    n = int(len(d))
    sm = summary(d)
    out = {"n": n, "margin": sm["mean"], "ci95": sm["ci95"], "ratio": math.exp(-sm["mean"]),
           "ratio_ci95": [math.exp(-sm["ci95"][1]), math.exp(-sm["ci95"][0])],
           "median_margin": sm["median"], "seeds_holding": int((d > 0).sum()), "seeds_reversed": int((d < 0).sum())}
    if n == 0 or not np.any(d != 0):
        out["p"] = 1.0
        return out
    out["p"] = float(sstats.wilcoxon(d, zero_method="wilcox", alternative="two-sided").pvalue)
    return out


def claim_verdict(t: dict, m: int, alpha: float = ALPHA) -> str:
    """The words of a tested claim (t: claim_test's, with p_holm over a family of m claims):
    'holds' / 'reversed' when significant; 'holds on every seed, n too small for the family'
    (or 'reversed ...') when every seed agrees but the seeds cannot reach significance in a
    family of m; else 'not significant'."""
    if t["p_holm"] < alpha:
        return "holds" if t["median_margin"] > 0 else "reversed"
    n = t["n"]
    if n and n < seeds_needed(m, alpha):
        if t["seeds_holding"] == n:
            return "holds on every seed, n too small for the family"
        if t["seeds_reversed"] == n:
            return "reversed on every seed, n too small for the family"
    return "not significant"
