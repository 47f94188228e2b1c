"""The report, the campaign report, the certification and the design map as units, against small
stored inputs (tests/data/reports: what a 20 s circle experiment and a 3 x 3 x 2 grid campaign
wrote): the same inputs give the same Markdown, with nothing flown.

To re-record after an intended change of a report's text: run
    gcs experiment configs/experiments/paper_circle.yaml --duration 20 --wind-window 8 14 --out X
and `gcs campaign tests/data/reports/grid.yaml --serial --out Y`, then copy X/results.json,
X/report.md, Y/campaign.json (gzip) and Y/campaign.md here (with the config paths relative)."""
import dataclasses
import gzip
import json
import math
import os

import pytest

from e2e_helpers import ROOT
from markdown_check import table_problems

DATA = os.path.join(ROOT, "tests", "data", "reports")


def _read(name):
    with open(os.path.join(DATA, name), encoding="utf-8") as f:
        return f.read()


def test_experiment_report_is_the_stored_one(tmp_path, monkeypatch):
    from gcs.analysis.results import ExperimentResult
    from gcs.config.experiment import load
    from gcs.report import experiment as report, figures
    stored = json.loads(_read("circle_results.json"))
    summary = ExperimentResult.from_dict(stored)
    assert summary.to_dict()["controllers"] == stored["controllers"]      # results.json read back whole
    exp = load(os.path.join(ROOT, "configs", "experiments", "paper_circle.yaml")).with_wind_window((8.0, 14.0))
    pngs = [line[2:].split("]")[0] for line in _read("circle_report.md").splitlines() if line.startswith("![")]
    drawn = []
    # the figures are drawn elsewhere (tests/test_e2e.py); here only the text is under test
    monkeypatch.setattr(figures, "make_all", lambda e, s, out, data: drawn.append(out) or
                        [os.path.join(out, p) for p in pngs])
    written = report.write_report(exp, summary, str(tmp_path), figures.FigureData({}, {}), log=lambda s: None)
    assert written[-1] == str(tmp_path / "report.md") and drawn == [str(tmp_path)]
    text = (tmp_path / "report.md").read_text()
    assert text == _read("circle_report.md")
    assert not table_problems(text)


def test_experiment_report_says_when_figures_fail(tmp_path, monkeypatch):
    from gcs.analysis.results import ExperimentResult
    from gcs.config.experiment import load
    from gcs.report import experiment as report, figures
    summary = ExperimentResult.from_dict(json.loads(_read("circle_results.json")))
    exp = load(os.path.join(ROOT, "configs", "experiments", "paper_circle.yaml"))

    def broken(*a):
        raise RuntimeError("no display")
    monkeypatch.setattr(figures, "make_all", broken)
    said = []
    report.write_report(exp, summary, str(tmp_path), figures.FigureData({}, {}), log=said.append)
    text = (tmp_path / "report.md").read_text()
    assert said == ["gcs: figures failed: no display"]
    assert "- figures failed: no display" in text and "## Figures" not in text


def _campaign():
    from gcs.config.campaign import load
    from gcs.runs.campaign import grid_points
    exp, s = load(os.path.join(DATA, "grid.yaml"))
    return exp, dataclasses.replace(s, points=tuple(grid_points(s.grid)))


def test_campaign_statistics_and_report_are_the_stored_ones(tmp_path):
    from gcs.analysis.campaign import analyse
    from gcs.link.jsonio import json_safe
    from gcs.report.campaign import write_report
    with gzip.open(os.path.join(DATA, "grid_campaign.json.gz"), "rt") as f:
        stored = json.load(f)
    exp, s = _campaign()
    assert [n for n, _ in s.points] == [p["name"] for p in stored["points"]]
    runs = stored["runs"]
    an = analyse(runs, s, stored["claims_note"] is None)

    def same(a):
        return json.loads(json.dumps(json_safe(a)))
    assert same(an["points"]) == stored["summary"]
    assert same(an["comparisons"]) == stored["comparisons"]
    assert same(an["claims"]) == stored["claims"]
    res = {k: stored[k] for k in ("flown", "reused", "missing", "backend", "workers", "wall_seconds",
                                  "flight_wall_seconds", "simulated_seconds", "simulated_seconds_per_wall_second",
                                  "run_seconds_sum", "worker_rss_mb_max")}
    res["runs"] = len(runs)
    written = write_report(str(tmp_path), s, res, an, runs, stored["gusts"]["note"], stored["claims_note"],
                           stored["mavlink_check"])
    text = (tmp_path / "campaign.md").read_text()
    assert text == _read("grid_campaign.md")
    assert not table_problems(text)
    png = [p for p in written if p.endswith(".png")]
    assert png and open(png[0], "rb").read(8) == b"\x89PNG\r\n\x1a\n"


def _table2():
    from gcs.config.experiment import load
    return dict(load(os.path.join(ROOT, "configs", "experiments", "paper_circle.yaml")).params)


def test_certificates_before_flight_pass_refuse_force_and_synthesise():
    from fc.gaincheck import decay
    from gcs.design.certify import Certificates, before_flight
    from gcs.errors import ExperimentError
    p = _table2()
    ok = before_flight(p, ["PD", "DSMC", "ISMC"], check={"alpha": 0.89, "eps": 0.05})
    assert isinstance(ok, Certificates) and ok.forced is None and ok.record["check"]["ok"]
    assert ok.params == {"LMI_ALPHA": 0.89, "LMI_EPS": 0.05}          # the FC checks at the same point
    assert ok.lines[0] == "Proposition 2 at alpha 0.89, eps 0.05:" and ok.record["lines"] == list(ok.lines)
    with pytest.raises(dataclasses.FrozenInstanceError):
        ok.params = {}
    # the paper's gains decay at rate d: (34) holds for alpha < 2 d and for no alpha above
    d = decay(p["Z_K1"], p["Z_K2"])
    with pytest.raises(ExperimentError) as e:
        before_flight(p, ["PD"], check={"alpha": 2 * d + 0.2, "eps": 0.05})
    assert "not certified" in str(e.value) and "PD: z, phi, theta, psi" in str(e.value)
    forced = before_flight(p, ["PD"], check={"alpha": 2 * d + 0.2, "eps": 0.05}, force=True)
    assert forced.params["LMI_ARM_CHK"] == 0 and forced.forced.startswith("gains not certified")
    assert forced.lines[-1].startswith("--force")
    syn = before_flight(p, ["DSMC"], synth={"alpha": 1.5, "eps": 0.05}, check={"alpha": 1.5, "eps": 0.05})
    k1, k2 = syn.record["synth"]["k1"], syn.record["synth"]["k2"]
    assert all(syn.params[f"{s}_K1"] == k1 and syn.params[f"{s}_K2"] == k2 for s in ("Z", "PHI", "THE", "PSI"))
    assert syn.record["check"]["ok"] and 2 * decay(k1, k2) > 1.5


def test_design_map_numbers_and_figure(tmp_path):
    from fc.gaincheck import decay
    from gcs.design.design_map import compute, grid
    from gcs.report.design_map import figure
    p = _table2()
    a_max = 2 * decay(p["Z_K1"], p["Z_K2"])
    alphas = [0.5, round(a_max + 0.3, 3)]
    said = []
    m = compute(alphas, [0.01, 0.1], log=said.append)
    assert said[0].startswith("gcs synth: design map of 2 x 2 points") and said[-1].startswith("gcs synth: 4 points")
    name = next(iter(m["systems"]))
    bound = grid(m, "synthesis", name, "ultimate_bound_sq")
    assert bound.shape == (2, 2) and all(math.isfinite(v) and v > 0 for v in bound.ravel())
    gname = next(iter(m["gains"]))                                   # Table 2's gains: certified below 2 d only
    ver = grid(m, "verification", gname, "margin_rel")
    assert all(math.isfinite(v) for v in ver[0]) and all(math.isnan(v) for v in ver[1])
    figure(m, str(tmp_path / "map.png"))
    assert (tmp_path / "map.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
