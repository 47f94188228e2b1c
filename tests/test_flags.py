"""A run's failure flags (gcs/analysis/flags.py) and their words (gcs/report/flagwords.py): each
flag fed its case and its sentence read; the health computed from a kept truth log equal to the
one streamed as the run flew; the ISMC on the Iris with sensors flagged (it ran away unflagged)."""
import numpy as np
import pytest

from gcs.analysis import flags as F
from gcs.report import flagwords as W
from sitl.truthlog import DTYPE


def _truth(n=2001, h=0.01, **cols):
    """A truth log of n rows at step h (the mission from 0), every column 0 unless given."""
    d = np.zeros(n, DTYPE)
    d["t_flight"] = np.arange(n) * h
    d["u_z"] = 15.0
    for k, v in cols.items():
        d[k] = v(d["t_flight"]) if callable(v) else v
    return d


def _health(d, cmd=None, **kw):
    return F.health(d, np.zeros((len(d), 3)) if cmd is None else cmd, **kw)


def _ids(fl):
    return [f["id"] for f in fl]


def test_a_clean_run_raises_no_flag_but_the_gusts_it_did_not_meet():
    d = _truth(delta_x=lambda t: np.where((t >= 5) & (t < 10), 0.5, 0.0))
    h = _health(d, limits=(0.0, 200.0, np.inf))
    assert h["gust_seconds"] == pytest.approx(5.0, abs=0.02) and h["saturated_share"] == 0.0
    assert F.flags(h) == []
    h0 = _health(_truth(), limits=(0.0, 200.0, np.inf))
    assert _ids(F.flags(h0)) == ["no_gusts"]
    assert W.sentence(F.flags(h0)[0]) == "no gust acted in the flown mission"
    assert W.status(F.flags(h0)) == "ok"          # said once for the experiment, not per run


def test_a_tumble_and_a_vehicle_on_the_ground_after_the_climb_are_lost():
    d = _truth(phi=lambda t: np.where(t > 12.0, 1.6, 0.0))
    fl = F.flags(_health(d))
    assert _ids(fl)[0] == "lost" and fl[0]["severity"] == F.FAILURE and fl[0]["at_s"] == pytest.approx(12.01)
    assert "lost the vehicle at t = 12.0 s (tilt up to 1.60 rad)" in W.sentence(fl[0])
    on_ground = _truth(landed=lambda t: (t > 15.0).astype(float))
    assert _health(on_ground)["lost_at_s"] == pytest.approx(15.01)
    climbing = _truth(landed=lambda t: (t < 3.0).astype(float))        # on the ground before lift-off: not lost
    assert _health(climbing)["lost_at_s"] is None


def test_attitude_and_yaw_runaways_after_the_climb():
    d = _truth(theta=lambda t: np.where(t > 14.0, 0.6, 0.0), psi=lambda t: np.where(t > 16.0, 7.3, 0.0))
    cmd = np.zeros((len(d), 3))
    fl = F.flags(_health(d, cmd))
    by = {f["id"]: f for f in fl}
    assert by["attitude_runaway"]["at_s"] == pytest.approx(14.01) and by["attitude_runaway"]["max_rad"] == pytest.approx(0.6)
    # the yaw error is wrapped as the indices score it: 7.3 rad is 7.3 - 2 pi = 1.02 rad off
    assert by["yaw_runaway"]["max_rad"] == pytest.approx(7.3 - 2 * np.pi) and by["yaw_runaway"]["psi_max_abs_rad"] == 7.3
    s = W.sentence(by["yaw_runaway"])
    assert "yaw runaway" in s and "t = 16.0 s" in s and "|psi| reached 7.30 rad" in s
    # the start's attitude step is not a runaway: only after the climb
    early = _truth(theta=lambda t: np.where(t < 2.0, 0.6, 0.0))
    assert F.flags(_health(early, limits=(0.0, 200.0, np.inf)), wind_enabled=True) == [
        f for f in F.flags(_health(early)) if f["id"] == "no_gusts"]
    # beyond the bound already when the climb ended: said so
    always = _truth(psi=0.9)
    f = next(f for f in F.flags(_health(always)) if f["id"] == "yaw_runaway")
    assert "already when the 10 s climb ended" in W.sentence(f)


def test_saturation_of_the_ideal_vehicle_and_of_motors():
    d = _truth(u_z=lambda t: np.where(np.arange(len(t)) % 2 == 0, 0.0, 31.0))       # half the steps at 0 N
    h = _health(d, limits=(0.0, 200.0, np.inf))
    assert h["saturated_share"] == pytest.approx(0.5, abs=1e-3)
    f = next(f for f in F.flags(h) if f["id"] == "saturated")
    assert f["severity"] == F.WARNING and "on 50% of the steps" in W.sentence(f)
    assert "its thrust or a torque" in W.sentence(f) and "a motor command at 0 or 1" in W.sentence(f, rotor_level=True)
    assert "saturated" not in _ids(F.flags(_health(d, limits=(0.0, 200.0, np.inf), saturated_share=0.05)))


def test_sliding_variables_that_leave_their_band_and_those_that_diverge():
    d = _truth()
    sig = np.full((len(d), 4), np.nan)
    sig[:, 1] = np.where((d["t_flight"] > 12) & (d["t_flight"] < 13), 0.5, 1e-4)       # out and back
    sig[:, 3] = np.where(d["t_flight"] > 15, 2.0, 1e-4)                                 # out for good
    h = _health(d, sigma=sig)
    assert set(h["sliding"]) == {"phi", "psi"}
    fl = F.flags(h, bands={"phi": 1e-3, "psi": 1e-3})
    by = {f["subsystem"]: f for f in fl if f["id"].startswith("sliding")}
    assert by["psi"]["id"] == "sliding_diverged" and by["psi"]["severity"] == F.FAILURE
    assert by["phi"]["id"] == "sliding_left_band" and by["phi"]["severity"] == F.WARNING
    assert "diverged" in W.sentence(by["psi"]) and "2000 times its band" in W.sentence(by["psi"])
    assert "came back" in W.sentence(by["phi"])
    assert not [f for f in F.flags(h, bands={"phi": 1.0, "psi": 1.0}) if f["id"].startswith("sliding")]


def test_an_estimate_off_the_truth():
    h = _health(_truth(), estimate={"horizontal_rms_m": 7.0, "vertical_rms_m": 0.1, "roll_pitch_rms_rad": 0.2,
                                    "yaw_rms_rad": 0.01})
    f = next(f for f in F.flags(h) if f["id"] == "estimate_off")
    assert set(f["errors"]) == {"horizontal_rms_m", "roll_pitch_rms_rad"}
    s = W.sentence(f)
    assert "horizontal RMS 7 m (bound 5)" in s and "roll / pitch RMS 0.2 rad (bound 0.1)" in s


def test_the_words_of_a_failed_run_and_of_counts():
    fl = F.flags({"lost_at_s": None, "roll_pitch_runaway_at_s": None, "yaw_runaway_at_s": 62.0,
                  "yaw_error_max_rad": 3.1, "psi_max_abs_rad": 7.3, "max_tilt_rad": 0.4, "saturated_share": 0.96,
                  "gust_seconds": 30.0, "sliding": {}})
    assert W.status(fl) == "**failed: yaw runaway**; warning: actuators saturated"
    assert W.label("ISMC", fl) == "ISMC (failed)" and W.label("PD", []) == "PD"
    lines = W.run_lines({"PD": [], "ISMC": fl})
    assert lines[0] == "- PD: flew the mission, no flag."
    assert lines[1].startswith("- **ISMC: failed**: yaw runaway") and "not tracking" in lines[1]
    c = W.counts([{"flags": "lost,saturated"}, {"flags": "saturated"}, {"flags": ""}])
    assert c == {"lost": 1, "saturated": 2}
    assert W.count_words(3, c) == "lost the vehicle 1 of 3, actuators saturated 2 of 3"
    assert W.count_words(3, {}) == "none"


@pytest.mark.parametrize("config,ctrl", [("paper_circle", "ISMC"), ("iris_sensors_circle", "ISMC"),
                                         ("iris_circle", "DSMC")])
def test_the_health_streamed_as_a_run_flies_is_the_one_of_its_truth_log(config, ctrl):
    """The two ways of making a run's health agree exactly: streamed in the compiled loop (what a
    campaign keeps) and computed from the kept truth log and reference rows (what gcs experiment
    does from its logs)."""
    from gcs.config.experiment import load
    from gcs.runs.inprocess import simulate
    from e2e_helpers import ROOT
    import os
    exp = load(os.path.join(ROOT, "configs", "experiments", f"{config}.yaml")).with_wind_window((5.0, 9.0))
    r = simulate(exp.sitl, exp.params_for(ctrl), exp.items(14.0), 14.0, seed=3, keep_truth=True)
    v = exp.sitl.vehicle
    lim = None if exp.sitl.rotor_level else (v.thrust_min, v.thrust_max, v.torque_max)
    sat = r["rotors"]["saturated_fraction"] if "rotors" in r else None
    h = F.health(r["truth"], r["reference"][:, 3:6], r["reference"][:, 6:10], lim, sat, r.get("estimator"))
    assert h == r["health"]
    assert h["gust_seconds"] == pytest.approx(4.0, abs=2e-3) and h["rows"] == len(r["truth"])


@pytest.mark.slow
def test_the_ismc_on_the_iris_with_sensors_is_flagged():
    """The defect: on the Iris with sensors the ISMC's yaw ran away (|psi| to 7.3 rad, attitude IAE
    26 times the PD's, a motor saturated on 96 % of the steps) and nothing said so. Its run now
    raises a yaw runaway and a diverged sliding variable; the PD's raises nothing."""
    import os
    from fc.param_table import defaults
    from gcs.config.experiment import load
    from gcs.runs.inprocess import simulate
    from e2e_helpers import ROOT
    exp = load(os.path.join(ROOT, "configs", "experiments", "iris_sensors_circle.yaml")).with_wind_window((60.0, 90.0))
    out = {}
    for c in ("PD", "ISMC"):
        r = simulate(exp.sitl, exp.params_for(c), exp.items(120.0), 120.0, seed=1, keep_truth=False)
        out[c] = F.flags(r["health"], F.sliding_bands(defaults(**exp.full_params(c)), c, exp.sitl.step))
    assert [f for f in out["PD"] if f["severity"] == F.FAILURE] == []
    ids = _ids(out["ISMC"])
    assert "yaw_runaway" in ids and "sliding_diverged" in ids and "saturated" in ids and F.failed(out["ISMC"])
