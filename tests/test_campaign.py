"""gcs campaign: many in-process runs on threads, scored like the telemetry analysis."""
import json
import subprocess
import sys

import numpy as np
import pytest

from e2e_helpers import ROOT, env


def test_campaign_runs_scores_and_summarises(tmp_path):
    from gcs.campaign import run_campaign
    from gcs.experiment import load_config
    from gcs.inprocess import score, simulate
    from gcs.trajectories import mission_items
    cfg_path = f"{ROOT}/configs/experiments/paper_circle.yaml"
    out = run_campaign(cfg_path, str(tmp_path), [3, 4], controllers=["PD", "ISMC"], duration=6.0,
                       workers=2, log=lambda s: None)
    d = json.loads((tmp_path / "campaign.json").read_text())
    assert (tmp_path / "campaign.md").read_text().count("|") > 10
    assert [(r["name"], r["seed"]) for r in d["runs"]] == [("PD", 3), ("PD", 4), ("ISMC", 3), ("ISMC", 4)]
    # a run in the pool is the same as the same run alone
    cfg = load_config(cfg_path)
    tr = cfg["trajectory"]
    items = mission_items(cfg["trajectory_obj"], 6.0, tr["sample_dt"], tr["knots_xy"], tr.get("knots_z", 1))
    alone = simulate(cfg["sitl"], dict(cfg["params"], CTRL_TYPE=2), items, 6.0, seed=4)
    r = d["runs"][3]
    assert r["energy"] == alone["energy"]
    assert r["attitude"] == score(alone, 6.0)["attitude"]
    s = d["summary"]["ISMC"]
    assert s["runs"] == 2
    assert s["energy"]["mean"] == pytest.approx(np.mean([x["energy"] for x in d["runs"][2:]]))
    assert out["simulated_seconds"] == pytest.approx(4 * 6.001)


def test_campaign_bad_arguments(tmp_path):
    cfg = f"{ROOT}/configs/experiments/paper_circle.yaml"
    for args, code, text in ((["--seeds", "5-2"], 2, "empty seed range"),
                             (["--seeds", "x"], 2, "--seeds"),
                             (["--workers", "0"], 2, "--workers"),
                             (["--controllers", "FOO"], 2, "unknown controller")):
        p = subprocess.run([sys.executable, "-m", "gcs", "campaign", cfg, "--out", str(tmp_path), *args],
                           capture_output=True, text=True, env=env(), timeout=120)
        assert p.returncode == code and text in p.stderr and "Traceback" not in p.stderr, p.stderr


def test_compiled_kernels_equal_the_same_code_interpreted(tmp_path):
    """QUAD_NO_JIT=1 runs the kernels as plain Python: a run with gusts gives the same truth
    log, bit for bit, compiled or not (PD, ISMC, ASMC, H-infinity)."""
    script = (
        "import sys, numpy as np, dataclasses\n"
        "from gcs.experiment import load_config\n"
        "from gcs.inprocess import simulate\n"
        "from gcs.trajectories import mission_items\n"
        f"cfg = load_config('{ROOT}/configs/experiments/paper_rose.yaml')\n"
        "sc = dataclasses.replace(cfg['sitl'], wind=dataclasses.replace(cfg['sitl'].wind, window=(0.5, 2.0)))\n"
        "items = mission_items(cfg['trajectory_obj'], 2.5, 0.1, 3, 1)\n"
        "out = {}\n"
        "for c in (0, 2, 3, 4):\n"
        "    r = simulate(sc, dict(cfg['params'], CTRL_TYPE=c), items, 2.5, seed=7)\n"
        "    out[str(c)] = np.asarray(r['truth']).view('<f8').reshape(len(r['truth']), -1)\n"
        "    out['e' + str(c)] = np.array([r['energy']])\n"
        "np.savez(sys.argv[1], **out)\n")
    runs = {}
    for mode in ("0", "1"):
        path = tmp_path / f"jit{mode}.npz"
        p = subprocess.run([sys.executable, "-c", script, str(path)], capture_output=True, text=True,
                           env=dict(env(), QUAD_NO_JIT=mode), timeout=600)
        assert p.returncode == 0, p.stderr[-3000:]
        runs[mode] = np.load(path)
    for k in runs["0"].files:
        assert np.array_equal(runs["0"][k], runs["1"][k]), k
    assert np.abs(runs["0"]["2"][:, 21:24]).max() > 0       # the gusts acted


def test_a_campaign_shorter_than_the_gust_window_says_so_and_the_window_can_move(tmp_path):
    cfg = f"{ROOT}/configs/experiments/paper_circle.yaml"
    base = [sys.executable, "-m", "gcs", "campaign", cfg, "--controllers", "PD", "--seeds", "1-2",
            "--duration", "3"]
    p = subprocess.run(base + ["--out", str(tmp_path / "a")], capture_output=True, text=True, env=env(), timeout=300)
    assert p.returncode == 0, p.stderr
    assert "lies beyond this 3 s mission: no disturbance acts" in p.stdout
    d = json.loads((tmp_path / "a" / "campaign.json").read_text())
    assert d["gusts"]["seconds_in_mission"] == 0 and "lies beyond" in (tmp_path / "a" / "campaign.md").read_text()
    assert d["runs"][0]["energy"] == d["runs"][1]["energy"]                  # every seed the same
    p = subprocess.run(base + ["--out", str(tmp_path / "b"), "--wind-window", "0.5", "2.5"],
                       capture_output=True, text=True, env=env(), timeout=300)
    assert p.returncode == 0 and "note:" not in p.stdout, p.stdout + p.stderr
    d = json.loads((tmp_path / "b" / "campaign.json").read_text())
    assert d["gusts"]["seconds_in_mission"] == 2.0 and d["runs"][0]["energy"] != d["runs"][1]["energy"]
    p = subprocess.run(base + ["--out", str(tmp_path / "c"), "--wind-window", "5", "2"],
                       capture_output=True, text=True, env=env(), timeout=300)
    assert p.returncode == 2 and "--wind-window" in p.stderr
