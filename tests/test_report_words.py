"""report.md's words follow from its numbers: each case fed to the stored 20 s circle experiment
(tests/data/reports) as the numbers that decide it, and the words read. The defects they mend:
a run that ran away still said to "reject the gusts", "dominated by the first seconds" said of
runs whose first seconds were a seventh of their error, the PD beside PX4 compared with "paper PD
(differs)", the DSMC said to track "like the PD" whatever the ratio."""
import copy
import json
import os

import pytest

from e2e_helpers import ROOT

DATA = os.path.join(ROOT, "tests", "data", "reports")


@pytest.fixture()
def stored():
    with open(os.path.join(DATA, "circle_results.json"), encoding="utf-8") as f:
        return json.load(f)


def _report(tmp_path, d, monkeypatch, controllers=None):
    from gcs.analysis.results import ExperimentResult
    from gcs.config.experiment import load
    from gcs.report import experiment as report, figures
    monkeypatch.setattr(figures, "make_all", lambda *a, **k: [])
    s = ExperimentResult.from_dict(d)
    exp = load(os.path.join(ROOT, "configs", "experiments", "paper_circle.yaml")).with_wind_window((8.0, 14.0))
    report.write_report(exp, s, str(tmp_path), figures.FigureData({}, {}), log=lambda m: None)
    text = (tmp_path / "report.md").read_text()
    return text, text.split("## What differs from the paper, and why")[1].split("## Constants")[0]


def _fail(d, c, fid="yaw_runaway"):
    d["controllers"][c]["flags"] = [{"id": fid, "severity": "failure", "at_s": 12.0, "max_rad": 3.1,
                                     "psi_max_abs_rad": 7.3, "bound_rad": 0.5}]


def test_the_summary_opens_the_report_with_what_flew_and_what_failed(stored, tmp_path, monkeypatch):
    text, _ = _report(tmp_path, stored, monkeypatch)
    head = text.split("## Attitude error indices")[0]
    assert "## Summary" in head and "**What flew**: PD, DSMC, ISMC, 20 s each" in head
    assert "gusts in 8-14 s of flight (6 s of them in the mission)" in head
    assert "- PD: flew the mission, no flag." in head
    # the literal ISMC asks for negative thrust half the time: the simulator's 0 N cuts it
    assert "- ISMC: flew the mission, with a warning: actuators saturated" in head
    assert "**Verdicts beside the paper**" in head and "Attitude (Table 3): ours PD < " in head
    assert "(failed)" not in text


def test_a_failed_run_is_named_marked_and_not_ranked(stored, tmp_path, monkeypatch):
    d = copy.deepcopy(stored)
    _fail(d, "ISMC")
    text, differs = _report(tmp_path, d, monkeypatch)
    assert "- **ISMC: failed**: yaw runaway: its yaw error passed 0.5 rad at t = 12.0 s" in text
    assert "| ISMC (failed) |" in text                              # in the index tables
    assert "**failed: yaw runaway**" in text                        # in the checks' status column
    assert "(ISMC failed: not ranked)" in text
    assert "Its run failed (Summary): this says nothing of the law's altitude loop." in differs
    assert "nominal response" not in differs and "reject" not in differs


def test_the_start_is_said_to_dominate_only_where_it_does(stored, tmp_path, monkeypatch):
    d = copy.deepcopy(stored)
    _, differs = _report(tmp_path, d, monkeypatch)
    shares = {c: r["checks"]["attitude_IAE_share_first_10s"] for c, r in d["controllers"].items()}
    assert all(v > 0.5 for v in shares.values())        # 20 s from a 4.2 m offset: the start dominates
    assert "the start dominates: the vehicle starts 4.2 m from the reference" in differs
    for r in d["controllers"].values():
        r["checks"]["attitude_IAE_share_first_10s"] = 0.15
    _, differs = _report(tmp_path, d, monkeypatch)
    assert "the start dominates:" not in differs and "In these runs the flight after the start dominates it." in differs
    assert "PD 15%, DSMC 15%, ISMC 15%" in differs


def test_no_gust_in_the_mission_is_said_and_no_rejection_claimed(stored, tmp_path, monkeypatch):
    d = copy.deepcopy(stored)
    for r in d["controllers"].values():
        r["health"]["gust_seconds"] = 0.0
    text, differs = _report(tmp_path, d, monkeypatch)
    assert "**no gust acted**" in text
    assert "No gust acted in this run: it says nothing here about rejecting them." in differs
    assert "nominal response" not in differs and "one seed with no gust in the mission" in differs


def test_the_ismc_is_said_to_hold_the_altitude_in_the_gusts_only_if_it_did(stored, tmp_path, monkeypatch):
    d = copy.deepcopy(stored)
    _, differs = _report(tmp_path, d, monkeypatch)
    assert "In the gusts its |e_z| stayed within" in differs and "the price is energy" in differs
    d["controllers"]["ISMC"]["checks"]["max_abs_ez_in_gust_window"] = 1.0
    _, differs = _report(tmp_path, d, monkeypatch)
    assert "it did not reject them better here" in differs and "stayed within" not in differs


def test_the_dsmc_is_said_to_track_like_the_pd_only_when_it_does(stored, tmp_path, monkeypatch):
    d = copy.deepcopy(stored)
    _, differs = _report(tmp_path, d, monkeypatch)
    assert "a faithful DSMC tracks altitude like the PD, as here" in differs
    d["controllers"]["DSMC"]["altitude"]["ISE"] = 5 * d["controllers"]["PD"]["altitude"]["ISE"]
    _, differs = _report(tmp_path, d, monkeypatch)
    assert "like the PD" not in differs and "ratio 5.00" in differs and "more than the DSMC's being the PD" in differs


def test_an_autopilot_not_in_the_paper_is_not_compared_with_a_paper_of_one(stored, tmp_path, monkeypatch):
    d = copy.deepcopy(stored)
    d["controllers"] = {"PD": d["controllers"]["PD"], "PX4": copy.deepcopy(d["controllers"]["PD"])}
    d["controllers"]["PX4"]["attitude"] = {k: v / 2 for k, v in d["controllers"]["PD"]["attitude"].items()}
    text, _ = _report(tmp_path, d, monkeypatch)
    assert "paper PD (differs)" not in text and "**differs**" not in text.split("Attitude (Table 3)")[1].split("\n")[0]
    assert "Attitude (Table 3): ours PX4 < PD; fewer than two of them are in the paper's table" in text
    assert "(PX4 not in the paper)" in text


def test_the_position_error_is_put_on_the_gusts_only_when_they_set_it(stored, tmp_path, monkeypatch):
    d = copy.deepcopy(stored)
    _, differs = _report(tmp_path, d, monkeypatch)      # 20 s, gusts 8-14 s: no calm after the climb
    assert "After the climb, the largest position error of a run that flew is" in differs
    assert "outside the gust window" not in differs
    for r in d["controllers"].values():
        r["checks"]["max_position_error_after_10s_outside_gusts"] = r["checks"]["max_position_error_after_10s"] / 10
    _, differs = _report(tmp_path, d, monkeypatch)
    assert "The gusts set it" in differs
    for r in d["controllers"].values():
        r["checks"]["max_position_error_after_10s_outside_gusts"] = r["checks"]["max_position_error_after_10s"]
    _, differs = _report(tmp_path, d, monkeypatch)
    assert "The gusts set it" not in differs and "the gusts do not set it" in differs
