"""The figures show what a reader must see, drawn from in-process flights (no process): no series
hidden under another (Fig. 5: the PD under the ISMC), no flat panel where the data move (the
yaw), no two identical panels (Fig. 3: the force was the gust, drawn twice), no clipped title or
label, a failed run's excursion said rather than flattening the others."""
import copy
import json
import os

import numpy as np
import pytest

from e2e_helpers import ROOT

T = 20.0


@pytest.fixture(scope="module")
def flown():
    from gcs.config.experiment import load
    from gcs.runs.inprocess import simulate
    exp = load(os.path.join(ROOT, "configs", "experiments", "paper_circle.yaml")).with_wind_window((8.0, 14.0))
    logs, truths = {}, {}
    for c in exp.controllers:
        r = simulate(exp.sitl, exp.params_for(c), exp.items(T), T, seed=1, keep_truth=True)
        d, ref = r["truth"], r["reference"]
        k = slice(None, None, 20)                # the telemetry's 50 Hz
        logs[c] = {"pos_t": d["t_flight"][k], "pos": np.stack([d["px"], d["py"], d["pz"]], 1)[k], "ref": ref[k, :3],
                   "att_t": d["t_flight"][k], "att": np.stack([d["phi"], d["theta"], d["psi"]], 1)[k],
                   "att_ref": ref[k, 3:6]}
        truths[c] = d
    with open(os.path.join(ROOT, "tests", "data", "reports", "circle_results.json"), encoding="utf-8") as f:
        stored = json.load(f)
    return exp, stored, logs, truths


def _draw(tmp_path, exp, stored, logs, truths):
    from gcs.analysis.results import ExperimentResult
    from gcs.report import figures
    P = {}
    figures.make_all(exp, ExperimentResult.from_dict(stored), str(tmp_path), figures.FigureData(logs, truths), P)
    return P


def test_every_figure_shows_its_texts_whole_and_no_series_hides_another(flown, tmp_path):
    exp, stored, logs, truths = flown
    P = _draw(tmp_path, exp, stored, logs, truths)
    assert P["clipped"] and all(v == [] for v in P["clipped"].values()), P["clipped"]
    w = list(P["attitude_widths"].values())
    assert list(P["attitude_widths"]) == ["PD", "DSMC", "ISMC"] and all(a > b for a, b in zip(w, w[1:]))
    # the yaw moves by 0.3 mrad (the ISMC's start): drawn at its scale, not as a flat line in 20 mrad
    psi = P["axes"]["fig5_attitude.png"][4]
    assert psi["ylim"][1] - psi["ylim"][0] < 1e-3


def test_a_force_that_is_the_gust_scaled_is_one_panel_with_both_scales(flown, tmp_path):
    exp, stored, logs, truths = flown
    assert _draw(tmp_path, exp, stored, logs, truths)["disturbances_panels"] == 1
    other = copy.deepcopy(stored)
    other["wind"]["relative"] = 0.5              # an air-relative term: force and gust differ, two panels
    assert _draw(tmp_path, exp, other, logs, truths)["disturbances_panels"] == 2


def test_a_failed_run_does_not_flatten_the_others_and_its_excursion_is_said(flown, tmp_path):
    exp, stored, logs, truths = flown
    d = copy.deepcopy(stored)
    d["controllers"]["ISMC"]["flags"] = [{"id": "yaw_runaway", "severity": "failure", "at_s": 12.0, "max_rad": 3.1,
                                          "psi_max_abs_rad": 3.1, "bound_rad": 0.5}]
    bad = dict(logs)
    bad["ISMC"] = dict(logs["ISMC"], att=logs["ISMC"]["att"].copy())
    bad["ISMC"]["att"][:, 2] = np.where(logs["ISMC"]["att_t"] > 12, 3.1, 0.0)
    P = _draw(tmp_path, exp, d, bad, truths)
    psi = P["axes"]["fig5_attitude.png"][4]
    assert psi["ylim"][1] < 0.1                                # the PD's and DSMC's yaw at their scale
    off = P["attitude_off_scale"][(2, 0)]
    assert set(off) == {"ISMC"} and off["ISMC"][1] == pytest.approx(3.1)
    # not failed: the same excursion sets the scale (nothing is hidden for a run that flew)
    P2 = _draw(tmp_path, exp, stored, bad, truths)
    assert P2["axes"]["fig5_attitude.png"][4]["ylim"][1] > 3.0 and P2["attitude_off_scale"][(2, 0)] == {}


def test_each_figure_file_says_what_it_shows_and_its_paper_figure():
    from gcs.report.figures import what_it_shows
    labels = {"paths_3d": "Fig. 7", "attitude": "Fig. 8"}
    assert what_it_shows("fig8_attitude.png", labels).endswith("(the paper's Fig. 8)")
    assert "no counterpart in the paper's figures" in what_it_shows("translation_errors.png", labels)
    assert what_it_shows("asmc_gains.png", labels) == "ASMC's adaptive gains (eq. 66)"
