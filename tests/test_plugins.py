"""Plug-ins: a controller added from outside the source tree is flown in-process; it is known to
the parameter table, the controller choice and the campaign runner from its registration alone."""
import json
import os
import subprocess
import sys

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


def _plugin_env():
    e = env()
    e["PYTHONPATH"] = os.path.join(ROOT, "tests", "plugins") + os.pathsep + e["PYTHONPATH"]
    e["QUAD_LAWS"] = "toy_law"
    return e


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


def test_a_campaign_knows_the_plugin_by_name(tmp_path):
    p = subprocess.run([sys.executable, "-m", "gcs", "campaign", f"{ROOT}/configs/experiments/paper_circle.yaml",
                        "--controllers", "TOY,PD", "--seeds", "1", "--duration", "2", "--out", str(tmp_path)],
                       capture_output=True, text=True, env=_plugin_env(), timeout=900)
    assert p.returncode == 0, p.stderr[-3000:]
    runs = json.loads((tmp_path / "campaign.json").read_text())["runs"]
    assert [r["controller"] for r in runs] == ["TOY", "PD"] and runs[0]["energy"] == runs[1]["energy"]
