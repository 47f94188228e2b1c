"""A campaign's grid may name vehicles (gcs.config.campaign: grid.vehicle): each point's runs fly
its vehicle with its airframe parameters, and campaign.md says claim by claim how each verdict
moves from one vehicle to the other."""
import json
import os

import pytest
from cli_inprocess import call

from markdown_check import table_problems

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def test_a_vehicle_point_swaps_the_vehicle_and_its_airframe_parameters():
    from gcs.config.campaign import with_vehicle
    from gcs.config.experiment import load
    paper = load(os.path.join(ROOT, "configs", "experiments", "paper_circle.yaml"))
    iris = load(os.path.join(ROOT, "configs", "experiments", "iris_circle.yaml"))
    cfg, p = with_vehicle(paper.sitl, dict(paper.params), "iris")
    assert cfg.rotor_level and p["CA_ROTOR_COUNT"] == 4 and p["VEH_MASS"] == 1.545
    assert p == dict(iris.params)
    cfg, p = with_vehicle(iris.sitl, dict(iris.params), "paper")
    assert not cfg.rotor_level and p == dict(paper.params) and cfg.vehicle == paper.sitl.vehicle
    cfg, p = with_vehicle(paper.sitl, dict(paper.params), {"preset": "iris", "time_constant_up": 0.05})
    assert cfg.vehicle.tau_up == 0.05


@pytest.mark.parametrize("grid, says", [
    ({"vehicle": ["nope"]}, "grid.vehicle[1]: vehicle.preset: no vehicle 'nope'"),
    ({"vehicle": [{"preset": "iris", "mass": 9.0}]}, "not above the weight"),
    ({"vehicle": [3]}, "'paper', a preset's name or a vehicle mapping")])
def test_a_bad_vehicle_point_is_refused_before_anything_flies(tmp_path, grid, says):
    import yaml
    c = tmp_path / "c.yaml"
    c.write_text(yaml.safe_dump({"experiment": os.path.join(ROOT, "configs", "experiments", "paper_circle.yaml"),
                                 "seeds": "1-2", "grid": grid}))
    p = call("gcs", "campaign", str(c), "--out", str(tmp_path / "out"))
    assert p.returncode == 2 and says in p.stderr, p.stderr
    assert not (tmp_path / "out").exists()


def test_a_campaign_over_two_vehicles_says_how_each_verdict_moves(tmp_path):
    out = tmp_path / "v"
    p = call("gcs", "campaign", os.path.join(ROOT, "configs", "campaigns", "vehicles_circle.yaml"),
             "--seeds", "1-3", "--duration", "6", "--wind-window", "2", "5", "--serial", "--out", str(out),
             timeout=300)
    assert p.returncode == 0, p.stderr[-2000:]
    an = json.loads((out / "campaign.json").read_text())
    pts = ["vehicle=paper,sensors=off", "vehicle=paper,sensors=on", "vehicle=iris,sensors=off", "vehicle=iris,sensors=on"]
    assert list(an["summary"]) == pts and an["vehicles"] == ["paper", "iris"]
    assert "rotor_saturated_fraction" in an["summary"]["vehicle=iris,sensors=off"]["ISMC"]
    assert "rotor_saturated_fraction" not in an["summary"]["vehicle=paper,sensors=off"]["ISMC"]
    rows = {r["id"]: r for r in an["runs"]}
    assert len(rows) == 36          # each point's runs are its own (vehicle and sensors in the run's name)
    text = (out / "campaign.md").read_text()
    assert not table_problems(text), table_problems(text)
    sec = text[text.index("## How each verdict moves across the grid"):]
    assert "| Claim (metric) | " + " | ".join(pts) + " |" in sec
    assert sec.count("the DSMC uses the least energy (energy") == 1


def test_a_campaign_over_sensors_flies_the_estimator_in_process(tmp_path):
    """grid.sensors: the points on sensors fly the FC's estimator in process (gcs.runs.inprocess.run_loop),
    their rows carry the estimate's error."""
    import yaml
    c = tmp_path / "c.yaml"
    c.write_text(yaml.safe_dump({"experiment": os.path.join(ROOT, "configs", "experiments", "paper_circle.yaml"),
                                 "seeds": "1-2", "controllers": ["PD", "DSMC"], "duration": 15,
                                 "grid": {"sensors": [False, True]}}))
    out = tmp_path / "s"
    p = call("gcs", "campaign", str(c), "--serial", "--wind-window", "8", "12", "--out", str(out), timeout=300)
    assert p.returncode == 0, p.stderr[-2000:]
    an = json.loads((out / "campaign.json").read_text())
    on, off = an["summary"]["sensors=on"]["DSMC"], an["summary"]["sensors=off"]["DSMC"]
    assert "estimate_horizontal_rms_m" in on and "estimate_horizontal_rms_m" not in off
    assert 0.05 < on["estimate_horizontal_rms_m"]["mean"] < 6.0
    assert on["translation_IAE"]["mean"] != off["translation_IAE"]["mean"]


@pytest.mark.process
def test_a_run_on_sensors_re_flown_over_mavlink_is_the_campaigns_bit_for_bit(tmp_path):
    """--mavlink on a point with sensors: the simulator holds its clock until the FC arms, so the
    three-process flight is the in-process run bit for bit (the estimator in both)."""
    import yaml
    from gcs.runs.campaign import run_campaign
    c = tmp_path / "c.yaml"
    c.write_text(yaml.safe_dump({"experiment": os.path.join(ROOT, "configs", "experiments", "paper_circle.yaml"),
                                 "seeds": [3], "controllers": ["DSMC"], "duration": 6,
                                 "grid": {"vehicle": ["iris"], "sensors": [True]}}))
    d = run_campaign(str(c), str(tmp_path / "m"), serial=True, mavlink=1, wind_window=[2.0, 4.0], log=lambda s: None)
    (m,) = d["mavlink_check"]
    assert m["truth_bit_identical"] and m["truth_rows"] == 6001, m
