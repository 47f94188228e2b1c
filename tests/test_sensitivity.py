"""gcs sensitivity and gcs calibrate: the declared space, the margins, SALib's methods on functions
with known answers, and short analyses flown end to end (resumed, the same on Dask as serially)."""
import json
import math
import re

import numpy as np
import pytest
import yaml
from cli_inprocess import call

from e2e_helpers import ROOT
from markdown_check import table_problems

from gcs.analysis import sensitivity as sa
from gcs.config import reading as sr
from gcs.config import space as sp
from gcs.errors import ConfigError

PAPER = f"{ROOT}/configs/sensitivity/paper.yaml"


def _space_file(tmp_path, name="s.yaml", **over):
    d = {"name": "tiny", "experiments": [f"{ROOT}/configs/experiments/paper_circle.yaml"], "seeds": "1-2",
         "duration": 6.0, "morris": {"trajectories": 2, "levels": 4, "seed": 3},
         "sobol": {"n": 2, "factors": 2, "seed": 3}, "calibrate": {"evaluations": 3},
         "factors": {"drag": {"target": "wind.drag_coeff", "range": [0.25, 4.0], "log": True, "default": 1.0,
                              "source": "a test"},
                     "offset": {"target": "initial.offset_scale", "range": [0.5, 1.5], "default": 1.0,
                                "source": "a test"},
                     "rho": {"target": "params.scale", "params": ["Z_RHO", "PHI_RHO", "THE_RHO", "PSI_RHO"],
                             "controllers": ["DSMC"], "range": [0.5, 2.0], "default": 1.0, "source": "a test"},
                     "form": {"target": "params.ISMC_FORM", "levels": [0, 1], "default": 0,
                              "controllers": ["ISMC"], "source": "a test"}}}
    d.update(over)
    p = tmp_path / name
    p.write_text(yaml.safe_dump(d))
    return str(p)


def test_the_paper_space_at_our_reading_is_the_experiment_itself():
    s = sp.load(PAPER)
    assert len(s.seeds) >= 8 and s.duration == 500.0
    circle, rose = s.experiments
    fc_ = [f.name for f in s.factors_for(circle)]
    fr = [f.name for f in s.factors_for(rose)]
    assert "rho" in fc_ and "asmc_kappa" not in fc_ and "hinf_gain" not in fc_
    assert "rho" not in fr and {"asmc_kappa", "asmc_eps", "hinf_gain", "ismc_r"} <= set(fr)
    assert "rose_size" in fr and "rose_size" not in fc_         # the circle is the paper's eq. (69)
    for e in (circle, rose):
        cfg, params = sr.configure(e, s.factors_for(e), sp.defaults(s.factors))
        assert cfg.as_dict() == e.sitl.as_dict() and params == dict(e.params)
    for f in s.factors:
        assert f.source and f.lo <= f.default <= f.hi


def test_a_reading_sets_what_its_factors_say():
    s = sp.load(PAPER)
    e = s.experiments[0]
    cfg, p = sr.configure(e, s.factors_for(e), {"drag": 2.0, "relative": 0.5, "airspeed": 3.0, "intensity": 2.0,
                                         "gust_start": 155.0, "offset": 0.5, "ref_bw": 10.0, "rho": 2.0})
    w0 = e.sitl.wind
    assert cfg.wind.drag_coeff == (2.0, 2.0, 2.0) and cfg.wind.relative == 0.5 and cfg.wind.airspeed == 3.0
    assert cfg.wind.sigma_u == 2 * w0.sigma_u and cfg.wind.sigma_w == 2 * w0.sigma_w
    assert cfg.wind.window == (155.0, 155.0 + w0.window[1] - w0.window[0])
    r0 = sr.start_of(e)
    for i in range(2):      # half as far from the path's start
        assert cfg.initial_state[i] == pytest.approx(r0[i] + 0.5 * (e.sitl.initial_state[i] - r0[i]))
    assert p["REF_BW"] == 10.0 and p["Z_RHO"] == 2 * e.params["Z_RHO"] and p["PHI_RHO"] == 2 * e.params["PHI_RHO"]
    assert e.sitl.wind.drag_coeff == w0.drag_coeff      # nothing written into the experiment
    # a law another factor does not act on sees that factor at default
    rd = {"rho": 2.0, "ismc_r": 0.5}
    assert sp.effective(s.factors, rd, "PD")["rho"] == 1.0 and sp.effective(s.factors, rd, "DSMC")["rho"] == 2.0


def test_a_trajectory_factor_gives_the_runs_their_own_reference():
    s = sp.load(PAPER)
    rose = s.experiments[1]
    f = s.factors_for(rose)
    assert sr.items_for(rose, f, sp.defaults(f), 50.0) is None        # ours: the experiment's items
    items = sr.items_for(rose, f, {"rose_size": 10.0, "rose_rate": 0.15}, 50.0)
    from gcs.config.trajectories import mission_items
    import dataclasses
    want = mission_items(dataclasses.replace(rose.trajectory_obj, a=10.0, omega=0.15), 50.0, rose.sample_dt,
                         rose.knots_xy, rose.knots_z)
    assert items == want and rose.trajectory_obj.a == 5.0
    assert sr.start_of(rose, sr.trajectory(rose, f, {"rose_size": 10.0}))[0] == pytest.approx(10.0)


def test_values_and_units_round_trip():
    lin = sp.Factor("a", "wind.relative", 0.0, 1.0, 0.0)
    lg = sp.Factor("b", "wind.airspeed", 0.5, 5.0, 1.0, log=True)
    lv = sp.Factor("c", "params.ISMC_FORM", 0, 1, 0, levels=(0.0, 1.0))
    assert sp.value(lg, 0.0) == 0.5 and sp.value(lg, 1.0) == pytest.approx(5.0)
    assert sp.value(lg, 0.5) == pytest.approx(math.sqrt(2.5))
    for f in (lin, lg):
        for u in (0.0, 0.3, 1.0):
            assert sp.unit(f, sp.value(f, u)) == pytest.approx(u)
    assert [sp.value(lv, u) for u in (0.0, 0.49, 0.5, 1.0)] == [0.0, 0.0, 1.0, 1.0]
    assert sp.value(lv, sp.unit(lv, 1.0)) == 1.0


@pytest.mark.parametrize("edit, text", [
    ({"factors": {"x": {"target": "wind.nope", "range": [0, 1], "default": 0, "source": "s"}}}, "target"),
    ({"factors": {"x": {"target": "wind.relative", "range": [0, 1], "default": 0}}}, "source"),
    ({"factors": {"x": {"target": "wind.relative", "range": [0, 1], "default": 2, "source": "s"}}}, "outside"),
    ({"factors": {"x": {"target": "wind.relative", "range": [1, 0], "default": 0, "source": "s"}}}, "low < high"),
    ({"factors": {"x": {"target": "wind.airspeed", "range": [0, 2], "log": True, "default": 1, "source": "s"}}},
     "log range"),
    ({"factors": {"x": {"target": "params.NOPE", "range": [0, 1], "default": 0, "source": "s"}}}, "not an FC"),
    ({"factors": {"x": {"target": "params.REF_BW", "range": [0.01, 10], "default": 1, "source": "s"}}}, "REF_BW"),
    ({"factors": {"x": {"target": "params.ISMC_FORM", "levels": [0, 1], "default": 3, "source": "s"}}}, "levels"),
    ({"factors": {"x": {"target": "vehicle.motor_tau_scale", "range": [0.5, 2], "default": 1, "source": "s"}}},
     "no motors"),
    ({"factors": {"x": {"target": "sensors.noise_scale", "range": [0.5, 2], "default": 1, "source": "s"}}},
     "no sensors"),
    ({"factors": {"x": {"target": "wind.relative", "range": [0, 1], "default": 0, "source": "s", "typo": 1}}},
     "unknown key"),
    ({"factors": {"x": {"target": "trajectory.nope", "range": [1, 2], "default": 1, "source": "s"}}},
     "trajectory has no 'nope'"),
    ({"factors": {"x": {"target": "wind.relative", "range": [0, 1], "default": 0, "source": "s",
                        "experiments": ["paper_rose"]}}}, "not among the space's"),
    ({"morris": {"trajectories": 0}}, "whole number"),
    # round 3: every value bounded by what its use can carry, refused at load (exit 2)
    ({"morris": {"trajectories": 10 ** 9}}, "from 1 to 1000"),
    ({"morris": {"levels": 10 ** 9}}, "from 1 to 64"),
    ({"sobol": {"n": 2 ** 40}}, "from 1 to 16384"),
    ({"sobol": {"n": 12}}, "a power of two"),
    ({"morris": {"trajectories": 1000}, "seeds": "1-1000"}, "more than 1,000,000"),
    ({"factors": {"x": {"target": "wind.airspeed", "range": [-1, 2], "default": 1, "source": "s"}}}, "(0, 100]"),
    ({"factors": {"x": {"target": "wind.drag_coeff", "range": [1, 1e308], "default": 1, "source": "s"}}}, "[0, 100]"),
    ({"factors": {"x": {"target": "wind.drag_coeff", "levels": [1, float("inf")], "default": 1, "source": "s"}}},
     "finite numbers"),
    ({"factors": {"x": {"target": "wind.drag_coeff", "levels": ["a", 1], "default": 1, "source": "s"}}},
     "finite numbers"),
    ({"factors": {"x": {"target": "initial.offset_scale", "range": [1, 1e30], "default": 1, "source": "s"}}},
     "initial.offset_scale takes values in [0, 10]"),
    ({"factors": {"x": {"target": "params.scale", "params": ["REF_BW"], "range": [0.5, 1e3], "default": 1,
                        "source": "s"}}}, "REF_BW"),
    ({"factors": {"x": {"target": "trajectory.radius", "range": [1, 1e5], "default": 5, "source": "s"}}},
     "leaves the mission area"),
    ({"seeds": "5-2"}, "empty seed range"),
    ({"experiments": []}, "experiments"),
])
def test_a_bad_space_is_refused_with_its_reason(tmp_path, edit, text):
    p = _space_file(tmp_path, **edit)
    with pytest.raises(ConfigError, match=re.escape(text)):
        sp.load(p)
    r = call("gcs", "sensitivity", p, "--out", str(tmp_path / "o"))       # tests/cli_inprocess.py
    assert r.returncode == 2 and text in r.stderr and "Traceback" not in r.stderr, r.stderr
    assert not (tmp_path / "o").exists()


def _rows(values):
    """rows[(controller, seed)] with every table metric = values[controller][i] on seed i + 1."""
    return {(c, i + 1): {m: v for m in sa.TABLE_METRICS} for c, vs in values.items() for i, v in enumerate(vs)}


def test_a_claims_margin_is_the_paired_log_ratio_with_its_interval():
    s = sp.load(PAPER)
    circle = s.experiments[0]
    seeds = [1, 2, 3, 4]
    # ISMC half of the best other on every seed: every "ISMC least" claim holds by ln 2
    po = sa.point_outputs(circle, _rows({"PD": [2, 4, 6, 8], "DSMC": [3, 5, 7, 9], "ISMC": [1, 2, 3, 4]}), seeds)
    t3 = po["claims"]["table3-IAE"]
    assert t3["margin"] == pytest.approx(math.log(2)) and t3["verdict"] == "holds" and t3["seeds_holding"] == 4
    t4 = po["claims"]["table4-IAE"]         # DSMC least altitude: reversed on every seed
    assert t4["margin"] == pytest.approx(np.mean([math.log(x / y) for x, y in ((1, 3), (2, 5), (3, 7), (4, 9))]))
    assert t4["verdict"] == "reversed" and t4["ci95"][1] < 0
    po2 = sa.point_outputs(circle, _rows({"PD": [1, 1, 1, 1], "DSMC": [2, 0.5, 2, 0.5], "ISMC": [9, 9, 9, 9]}), seeds)
    assert po2["claims"]["table4-IAE"]["verdict"] == "not significant"
    po3 = sa.point_outputs(circle, _rows({"PD": [1, 1, 1, 1], "DSMC": [1, 1, 1, 1], "ISMC": [math.inf, 2, 2, 2]}), seeds)
    assert po3["capped"] == len(sa.TABLE_METRICS) and math.isfinite(po3["indices"]["ISMC:energy"])
    assert po["indices"]["ISMC:energy"] == pytest.approx(np.mean(np.log([1, 2, 3, 4])))


def test_wilson_shares_and_the_distance_to_the_paper():
    assert sa.wilson(0, 10) == [0.0, pytest.approx(0.2775, abs=1e-4)]
    lo, hi = sa.wilson(5, 10)
    assert lo == pytest.approx(0.2366, abs=1e-4) and hi == pytest.approx(0.7634, abs=1e-4)
    pts = [{"claims": {"c": {"verdict": v}}} for v in ("holds", "holds", "reversed", "not significant")]
    sh = sa.shares(pts, ["c"])["c"]
    assert sh["holds"]["share"] == 0.5 and sh["reversed"]["share"] == 0.25 and sh["points"] == 4
    s = sp.load(PAPER)
    targets = sa.paper_targets(s.experiments)
    assert len(targets) == 4 * 3 * 3 + 6           # Tables 3, 4, 5 and the six energies
    outs = {e.name: {"indices": {}} for e in s.experiments}
    for e, c, m, v in targets:
        outs[e]["indices"][f"{c}:{m}"] = math.log(v) + 1.0      # every entry e times the paper's
    assert sa.distance(outs, targets) == pytest.approx(1.0)


def test_morris_and_sobol_find_the_factor_that_matters():
    from SALib.sample import morris as ms, sobol as ss
    fs = [sp.Factor(n, "wind.relative", 0.0, 1.0, 0.0) for n in ("a", "b", "c")]
    X = ms.sample(sa.problem(fs), N=6, num_levels=4, seed=1)
    Y = np.stack([3 * X[:, 0] + 0.2 * X[:, 1], X[:, 0] * X[:, 2]], axis=1)
    mo = sa.morris(fs, X, Y, ["claim:one", "claim:two"], 4, 1)
    assert mo["claim:one"]["a"]["mu_star"] == pytest.approx(3.0) and mo["claim:one"]["c"]["mu_star"] == 0.0
    assert mo["claim:one"]["b"]["mu_star"] == pytest.approx(0.2)
    assert sa.ranking(mo, ["claim:one", "claim:two"])[0] == "a"
    Xs = ss.sample(sa.problem(fs), 256, calc_second_order=False, scramble=True, seed=1)
    so = sa.sobol(fs, np.stack([Xs[:, 1], np.zeros(len(Xs))], axis=1), ["y", "flat"], 1)
    assert so["y"]["b"]["S1"] == pytest.approx(1.0, abs=0.1) and so["y"]["b"]["ST"] == pytest.approx(1.0, abs=0.1)
    assert abs(so["y"]["a"]["ST"]) < 0.05 and so["flat"]["a"]["ST"] == 0.0


WINDOW = (2.0, 4.0)      # the tiny space's 6 s runs meet the gusts only if their window is moved


def _analysis(tmp_path, out, wind_window=WINDOW, **kw):
    from gcs.runs.sensitivity import run_sensitivity
    lines = []
    s = sp.load(_space_file(tmp_path), wind_window=wind_window)
    r = run_sensitivity(s, str(out), log=lines.append, **kw)
    return r, lines


def test_an_analysis_that_cannot_see_a_factor_says_so_and_leaves_it_out(tmp_path):
    """The defect: `gcs sensitivity ... --duration 60` flew no gusts (the window is 160-200 s) and
    reported Morris mu* = 0.00 for every wind factor, with no warning."""
    s = sp.load(PAPER, duration=60)
    circle, rose = s.experiments
    gust = {"drag", "relative", "airspeed", "intensity", "gust_start"}
    assert gust <= set(s.unseen(circle)) and gust <= set(s.unseen(rose))
    assert not gust & {f.name for f in s.factors_for(circle)}
    assert "no gust can act in these 60 s runs" in s.unseen(circle)["drag"]
    assert "acts on DSMC only" in s.unseen(rose)["rho"] and "paper_rose only" in s.unseen(circle)["rose_size"]
    assert set(s.cannot_see(circle)) == gust and set(s.cannot_see(rose)) == gust      # blind, not merely not flown
    moved = sp.load(PAPER, duration=60, wind_window=(20, 40))
    assert gust <= {f.name for f in moved.factors_for(moved.experiments[0])}
    g = next(f for f in moved.factors if f.name == "gust_start")
    assert (g.lo, g.default, g.hi) == (15.0, 20.0, 25.0) and "moved with --wind-window by -140 s" in g.source
    assert moved.experiments[0].sitl.wind.window == (20.0, 40.0)
    cfg, _ = sr.configure(moved.experiments[0], moved.factors_for(moved.experiments[0]), sp.defaults(moved.factors))
    assert cfg.wind.window == (20.0, 40.0)              # our reading is the moved window, not 160 s
    part = sp.load(PAPER, duration=180)
    assert part.unseen(part.experiments[0]).keys().isdisjoint(gust)
    assert part.gust_note(part.experiments[0]) == "only 20 s of the gust window 160-200 s fall inside these 180 s runs"
    with pytest.raises(ConfigError, match="before 0 s"):
        sp.load(PAPER, wind_window=(2, 40))
    # flown: the tiny space without the moved window cannot see its gust factor, and says so
    out = tmp_path / "blind"
    r, lines = _analysis(tmp_path, out, wind_window=None, serial=True, methods=("morris",))
    e = r["experiments"]["paper_circle"]
    assert "drag" not in e["factors"] and "drag" in e["unseen"]
    assert any(x.startswith("gcs sensitivity: warning: paper_circle: cannot see drag") for x in lines), lines
    text = (out / "sensitivity.md").read_text()
    summary = text.split("## Summary")[1].split("## The space")[0]
    assert "**Cannot see**: drag: no gust can act in these 6 s runs" in summary
    assert "**Every seed flew the same run**" in summary         # nothing random acted: n = 1 in effect
    assert not table_problems(text)


def test_a_short_analysis_and_its_calibration_fly_end_to_end_and_resume(tmp_path):
    from gcs.runs.calibrate import run_calibrate
    from gcs.runs.inprocess import simulate
    out = tmp_path / "sens"
    r, lines = _analysis(tmp_path, out, serial=True)
    e = r["experiments"]["paper_circle"]
    assert set(e["factors"]) == {"drag", "offset", "rho", "form"}
    assert len(e["morris"]["points"]) == 2 * 5 and len(e["sobol"]["points"]) == 2 * (2 + 2)
    assert any("costs" in x and "min on 1 worker" in x for x in lines)
    for name in ("sensitivity.json", "sensitivity.md", "sensitivity_morris.png", "sensitivity_sobol.png"):
        assert (out / name).stat().st_size > 0, name
    text = (out / "sensitivity.md").read_text()
    assert not table_problems(text) and "table3-IAE" in text and "Where the range comes from" in text
    # the default point is our experiment: its margin from runs flown here directly
    s = sp.load(_space_file(tmp_path), wind_window=WINDOW)
    exp = s.experiments[0]
    direct = {}
    for c in exp.controllers:
        for sd in s.seeds:
            sc = simulate(exp.sitl, exp.params_for(c), exp.items(s.duration), s.duration, seed=sd, keep_truth=False)
            direct[(c, sd)] = {"attitude_IAE": sc["scores"]["attitude"]["IAE"]}
    want = np.mean([math.log(min(direct[("PD", sd)]["attitude_IAE"], direct[("DSMC", sd)]["attitude_IAE"])
                             / direct[("ISMC", sd)]["attitude_IAE"]) for sd in s.seeds])
    assert e["default"]["claims"]["table3-IAE"]["margin"] == pytest.approx(want, rel=1e-12)
    from gcs.runs.sensitivity import run_key
    rows = {json.loads(x)["id"]: json.loads(x) for x in open(out / "paper_circle" / "runs.jsonl")}
    for (c, sd), d in direct.items():       # bit for bit the run flown alone
        rid = run_key(exp, c, sd, s.duration, sp.effective(s.factors, sp.defaults(s.factors), c))
        assert rows[rid]["attitude_IAE"] == d["attitude_IAE"]
    # the runs a factor does not act on are shared: fewer runs than points x controllers x seeds
    n_rows = sum(1 for _ in open(out / "paper_circle" / "runs.jsonl"))
    assert n_rows < (1 + 10 + 8) * 3 * 2
    # resumed: nothing flies again, the same numbers
    r2, lines2 = _analysis(tmp_path, out, serial=True)
    assert all("0 to fly" in x for x in lines2 if "runs of" in x)
    assert r2["experiments"]["paper_circle"]["morris"]["indices"] == e["morris"]["indices"]
    c = run_calibrate(s, str(out), serial=True, log=lambda m: None, evaluations=3)
    assert c["distance"]["ours"] == pytest.approx(e["default"]["distance"])
    assert c["distance"]["calibrated"] <= c["distance"]["ours"] and len(c["evaluations"]) >= 2
    assert set(c["claims"]) == {f"paper_circle:{k}" for k in e["claims"]}
    cal = (out / "calibration.md").read_text()
    assert not table_problems(cal)
    # calibrated against the paper's 500 s tables with 6 s runs: said first, not silently fitted
    assert cal.split("## Summary")[1].lstrip().startswith("- **Warning**: these runs are 6 s, the paper's tables of 500 s")
    from gcs.runs.calibrate import duration_note
    assert duration_note(500.0) is None
    assert json.loads((out / "calibration.json").read_text())["reading"] == c["reading"]


@pytest.mark.process
def test_an_analysis_on_two_dask_workers_equals_it_flown_serially(tmp_path):
    a, _ = _analysis(tmp_path, tmp_path / "dask", workers=2, methods=("morris",))
    b, _ = _analysis(tmp_path, tmp_path / "serial", serial=True, methods=("morris",))
    ea, eb = a["experiments"]["paper_circle"], b["experiments"]["paper_circle"]
    assert ea["morris"]["points"] == eb["morris"]["points"] and ea["default"] == eb["default"]
    assert a["cost"]["workers"] == 2 and b["cost"]["workers"] == 1


def test_the_realistic_vehicles_space_tests_section_4_1s_claims_on_its_motors_and_sensors(tmp_path):
    s = sp.load(f"{ROOT}/configs/sensitivity/iris_sensors.yaml")
    e = s.experiments[0]
    assert s.claims_as == {e.name: "paper_circle"} and len(s.seeds) >= 8
    cfg, _ = sr.configure(e, s.factors, {"motor_tau": 2.0, "sensor_noise": 3.0})
    assert cfg.vehicle.tau_up == 2 * e.sitl.vehicle.tau_up and cfg.vehicle.tau_down == 2 * e.sitl.vehicle.tau_down
    for k in sr.NOISE_FIELDS:
        assert getattr(cfg.sensors, k) == pytest.approx(3 * getattr(e.sitl.sensors, k)), k
    assert cfg.sensors.gps_xy_bias_sigma == e.sitl.sensors.gps_xy_bias_sigma       # noise only, not biases
    from gcs.runs.sensitivity import Flights
    fl = Flights(s, e, str(tmp_path), serial=True, log=lambda m: None)
    assert {c["id"] for c in fl.claims} >= {"table3-IAE", "table4-IAE", "energy-4.1"}
    fl.close()
    bad = _space_file(tmp_path, experiments=[{"config": f"{ROOT}/configs/experiments/iris_sensors_circle.yaml",
                                              "claims": "paper_rose"}])
    with pytest.raises(ConfigError, match="tests the claims of 'paper_rose'"):
        Flights(sp.load(bad), sp.load(bad).experiments[0], str(tmp_path), serial=True)
