"""The paper's claims tested as a statistician of paired designs would: each claim on its own
seed-paired margin (exact signed-rank test), Holm over the claims a campaign tests, the effect as
a ratio with its interval, and what n seeds can detect. The defect: an 8-seed campaign where one
law beat another on every seed printed "not significant" for every claim (Holm over 39 pairwise
comparisons, whose strictest threshold 0.05 / 39 no 8-seed test can pass: its smallest p is
2 / 2^8 = 0.0078), and nothing said how many seeds a verdict needs."""
import dataclasses
import gzip
import json
import os

import numpy as np
import pytest

from e2e_helpers import ROOT
from gcs.analysis import stats

DATA = os.path.join(ROOT, "tests", "data", "reports")


def test_the_smallest_p_and_the_seeds_a_family_needs():
    assert stats.smallest_p(8) == pytest.approx(2 / 256)
    assert stats.seeds_needed(10) == 9           # 2 / 2^9 = 0.0039 < 0.005 = 0.05 / 10; 2 / 2^8 is not
    assert stats.seeds_needed(39) == 11 and stats.seeds_needed(1) == 6
    t = stats.claim_test(np.ones(8), [np.full(8, 2.0)])
    assert t["p"] == pytest.approx(stats.smallest_p(8))          # scipy's exact test agrees


def test_a_claim_on_which_every_seed_agrees_says_n_is_too_small_not_just_not_significant():
    rng = np.random.default_rng(1)
    best = 1.0 + 0.1 * rng.random(8)
    t = stats.claim_test(best, [best * 1.5, best * 2.0])
    assert t["seeds_holding"] == 8 and t["ratio"] == pytest.approx(1 / 1.5) and t["margin"] == pytest.approx(np.log(1.5))
    assert t["ratio_ci95"][0] <= t["ratio"] <= t["ratio_ci95"][1]
    t["p_holm"] = min(1.0, 10 * t["p"])
    assert stats.claim_verdict(t, 10) == "holds on every seed, n too small for the family"
    t["p_holm"] = t["p"]
    assert stats.claim_verdict(t, 1) == "holds"
    r = stats.claim_test(best * 1.5, [best])
    r["p_holm"] = min(1.0, 10 * r["p"])
    assert stats.claim_verdict(r, 10) == "reversed on every seed, n too small for the family"
    mixed = stats.claim_test(best, [best * np.where(np.arange(8) % 2, 1.5, 0.7)])
    mixed["p_holm"] = mixed["p"]
    assert stats.claim_verdict(mixed, 10) == "not significant" and mixed["seeds_holding"] == 4
    lost = stats.claim_test([1.0, 1.0], [[np.inf, np.nan]])      # a lost vehicle's index: the claim holds there
    assert lost["seeds_holding"] == 2 and np.isfinite(lost["margin"])


def _campaign(name, seeds):
    from gcs.analysis.campaign import analyse
    from gcs.config.campaign import load
    from gcs.runs.campaign import grid_points
    with gzip.open(os.path.join(DATA, f"{name}_32_runs.jsonl.gz"), "rt") as f:
        rows = [json.loads(line) for line in f]
    rows = [r for r in rows if r["seed"] in seeds]
    _, s = load(os.path.join(ROOT, "configs", "campaigns", f"{name}.yaml"), seeds=list(seeds))
    s = dataclasses.replace(s, points=tuple(grid_points(s.grid)))
    return s, rows, analyse(rows, s, True)


VERDICTS_32 = {   # docs/RESULTS.md, "The paper's claims over 32 gust realisations"
    "paper_circle": ["reversed"] * 8 + ["holds", "holds"],
    "paper_rose": ["holds"] * 4 + ["reversed"] * 4 + ["holds", "holds"]}


@pytest.mark.parametrize("name", ["paper_circle", "paper_rose"])
def test_the_32_seed_verdicts_and_what_8_of_those_seeds_can_say(name, tmp_path):
    s, rows, an = _campaign(name, range(1, 33))
    assert [c["verdict"] for c in an["claims"]] == VERDICTS_32[name]
    assert an["family"]["claims"] == 10 and an["family"]["seeds_needed"] == 9
    s8, rows8, an8 = _campaign(name, range(1, 9))
    for cl in an8["claims"]:
        t = cl["test"]
        unanimous = t["seeds_holding"] in (0, 8)
        assert cl["verdict"] != "holds" and cl["verdict"] != "reversed"        # 8 seeds cannot give one
        assert cl["verdict"].endswith("n too small for the family") == unanimous, (cl["id"], cl["verdict"], t)
    from gcs.report.campaign import summary_lines
    res = {"runs": len(rows8)}
    text = "\n".join(summary_lines(s8, res, an8, None, None))
    assert "a verdict in this family needs at least 9 seeds: **these 8 cannot give one**" in text
    assert "n too small for the family" in text
    text32 = "\n".join(summary_lines(s, {"runs": len(rows)}, an, None, None))
    assert "these 32 can" in text32 and "cannot give one" not in text32


def test_failed_runs_are_counted_and_said_beside_the_claims(tmp_path):
    s, rows, _ = _campaign("paper_circle", range(1, 9))
    from gcs.analysis.campaign import analyse
    from gcs.report.campaign import summary_lines
    for r in rows:
        if r["controller"] == "ISMC" and r["seed"] <= 3:
            r["flags"], r["failures"] = "lost,saturated", "lost"
    an = analyse(rows, s, True)
    assert an["flags"]["base"]["ISMC"]["failed"] == 3 and an["flags"]["base"]["ISMC"]["flags"]["saturated"] == 8
    text = "\n".join(summary_lines(s, {"runs": len(rows)}, an, None, None))
    assert "**ISMC: failed on 3 of 8 seeds**: lost the vehicle 3 of 8, actuators saturated 8 of 8." in text
    assert "ISMC failed on 3 of 8 seeds" in text.split("**Verdicts**")[1]
    assert "- No run raised a flag." not in text
