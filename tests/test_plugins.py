"""Plug-ins: a controller added from outside the source tree is flown in-process; it is known to
the parameter table, the controller choice and the campaign runner from its registration alone."""
import json
import os
import subprocess
import sys

import pytest

from e2e_helpers import ROOT, env

SCRIPT = r"""
import dataclasses, json, sys
import numpy as np
from fc import laws
from fc.param_table import BY_NAME, PARAMS
from gcs.config.experiment import load as load_config
from gcs.runs.inprocess import simulate
from gcs.config.trajectories import mission_items
cfg = load_config(sys.argv[1])
sc = dataclasses.replace(cfg.sitl, wind=dataclasses.replace(cfg.sitl.wind, window=(1.0, 3.0)))
items = mission_items(cfg.trajectory_obj, 4.0, 0.1, 10, 1)
runs = {c: simulate(sc, dict(cfg.params, CTRL_TYPE=c), items, 4.0, seed=2) for c in (0, 5)}
tweaked = simulate(sc, dict(cfg.params, CTRL_TYPE=5, Z_TOY_KP=6.0), items, 4.0, seed=2)
t = {c: np.asarray(r["truth"]).view("<f8") for c, r in runs.items()}
print(json.dumps({"names": laws.NAMES, "ctrl_type": [p.max for p in PARAMS if p.name == "CTRL_TYPE"][0],
                  "toy_params": [p.name for p in PARAMS if "TOY" in p.name],
                  "same_as_pd": bool(np.array_equal(t[0], t[5])), "energy": [runs[0]["energy"], runs[5]["energy"]],
                  "tweaked_differs": bool(not np.array_equal(np.asarray(tweaked["truth"]).view("<f8"), t[5])),
                  "final_z": runs[5]["final_state"][2]}))
"""


def _plugin_env(**plugins):
    """The environment of a process that finds tests/plugins and loads the plug-ins named (by
    default the toy law): QUAD_LAWS=toy_law, QUAD_INDICES=toy_index."""
    e = env()
    e["PYTHONPATH"] = os.path.join(ROOT, "tests", "plugins") + os.pathsep + e["PYTHONPATH"]
    e.update(plugins or {"QUAD_LAWS": "toy_law"})
    return e


@pytest.mark.process
def test_a_controller_from_the_test_tree_flies_in_process():
    p = subprocess.run([sys.executable, "-c", SCRIPT, f"{ROOT}/configs/experiments/paper_circle.yaml"],
                       capture_output=True, text=True, env=_plugin_env(), timeout=900)
    assert p.returncode == 0, p.stderr[-3000:]
    r = json.loads(p.stdout.strip().splitlines()[-1])
    assert r["names"]["5"] == "TOY" and r["ctrl_type"] == 5
    assert r["toy_params"] == [f"{s}_TOY_{k}" for s in ("Z", "PHI", "THE", "PSI") for k in ("KP", "KD")]
    assert r["same_as_pd"] and r["energy"][0] == r["energy"][1]   # with Table 2's gains it is the PD
    assert r["tweaked_differs"]                                   # and its own parameters act
    assert r["final_z"] > 0.3                                     # it climbs with the mission


@pytest.mark.process
def test_a_campaign_knows_the_plugin_by_name(tmp_path):
    p = subprocess.run([sys.executable, "-m", "gcs", "campaign", f"{ROOT}/configs/experiments/paper_circle.yaml",
                        "--controllers", "TOY,PD", "--seeds", "1", "--duration", "2", "--out", str(tmp_path)],
                       capture_output=True, text=True, env=_plugin_env(), timeout=900)
    assert p.returncode == 0, p.stderr[-3000:]
    runs = json.loads((tmp_path / "campaign.json").read_text())["runs"]
    assert [r["controller"] for r in runs] == ["TOY", "PD"] and runs[0]["energy"] == runs[1]["energy"]


INDEX_SCRIPT = r"""
import json, sys
import numpy as np
from gcs.analysis.indices import INDEX_NAMES, METRICS, SUMMARY
from gcs.config.experiment import load as load_config
from gcs.runs.inprocess import score, simulate
cfg = load_config(sys.argv[1]).with_wind_window((1.0, 3.0))
items = cfg.items(4.0)
params = dict(cfg.params, CTRL_TYPE=2)
kept = simulate(cfg.sitl, params, items, 4.0, seed=3)
lean = simulate(cfg.sitl, params, items, 4.0, seed=3, keep_truth=False)
ref = score(kept, 4.0)
d = kept["truth"]
t = d["t_flight"]
e = np.stack([d["px"] - kept["reference"][:, 0], d["py"] - kept["reference"][:, 1],
              d["pz"] - kept["reference"][:, 2]], axis=1)
y = t ** 2 * np.sqrt(np.sum(e * e, axis=1))
by_hand = float(np.sum(0.5 * (y[1:] + y[:-1]) * np.diff(t)))
print(json.dumps({"names": INDEX_NAMES, "metrics": METRICS, "summary": SUMMARY,
                  "streamed": lean["scores"]["translation"]["ITTAE"], "sampled": ref["translation"]["ITTAE"],
                  "by_hand": by_hand, "itae": ref["translation"]["ITAE"]}))
"""


@pytest.mark.process
def test_an_index_from_the_test_tree_is_streamed_and_is_its_integral():
    p = subprocess.run([sys.executable, "-c", INDEX_SCRIPT, f"{ROOT}/configs/experiments/paper_circle.yaml"],
                       capture_output=True, text=True, env=_plugin_env(QUAD_INDICES="toy_index"), timeout=900)
    assert p.returncode == 0, p.stderr[-3000:]
    r = json.loads(p.stdout.strip().splitlines()[-1])
    assert r["names"] == ["IAE", "ISE", "ITAE", "ITSE", "ITTAE"]
    assert "translation_ITTAE" in r["metrics"] and r["summary"][:9] == [
        f"{g}_{k}" for k in ("ISE", "IAE", "ITTAE") for g in ("attitude", "altitude", "translation")]
    assert r["streamed"] == pytest.approx(r["sampled"], rel=1e-12)      # the compiled scorer
    assert r["sampled"] == pytest.approx(r["by_hand"], rel=1e-12)       # is the integral of t^2 |e|
    assert 0 < r["by_hand"] < 4.0 * r["itae"]                             # t <= 4 s weighs it


@pytest.mark.process
def test_an_index_from_the_test_tree_reaches_every_output(tmp_path):
    """The campaign's JSON and Markdown, an experiment's results.json and report, and `gcs
    analyze` show the toy index, from its declaration alone."""
    e = _plugin_env(QUAD_INDICES="toy_index")
    p = subprocess.run([sys.executable, "-m", "gcs", "campaign", f"{ROOT}/configs/experiments/paper_circle.yaml",
                        "--controllers", "PD", "--seeds", "1,2", "--duration", "2", "--out", str(tmp_path / "c")],
                       capture_output=True, text=True, env=e, timeout=900)
    assert p.returncode == 0, p.stderr[-3000:]
    camp = json.loads((tmp_path / "c" / "campaign.json").read_text())
    assert all(r["attitude_ITTAE"] >= 0 for r in camp["runs"])
    assert "translation_ITTAE" in camp["summary"]["base"]["PD"]
    md = (tmp_path / "c" / "campaign.md").read_text()
    assert "attitude ITTAE" in md or "attitude_ITTAE" in md, md[:3000]
    p = subprocess.run([sys.executable, "-m", "gcs", "experiment", f"{ROOT}/configs/experiments/paper_circle.yaml",
                        "--controllers", "PD", "--duration", "3", "--out", str(tmp_path / "x")],
                       capture_output=True, text=True, env=e, timeout=900)
    assert p.returncode == 0, p.stderr[-3000:]
    res = json.loads((tmp_path / "x" / "results.json").read_text())
    assert res["controllers"]["PD"]["translation"]["ITTAE"] > 0
    rep = (tmp_path / "x" / "report.md").read_text()
    assert "ITTAE (m s^3)" in rep and "ITTAE (rad s^3)" in rep
    p = subprocess.run([sys.executable, "-m", "gcs", "analyze", str(tmp_path / "x" / "PD.tlog")],
                       capture_output=True, text=True, env=e, timeout=300)
    assert p.returncode == 0, p.stderr[-3000:]
    assert "ITTAE" in p.stdout and "m s^3" in p.stdout
