"""gcs campaign: many in-process runs on Dask, scored as they fly, resumable, with statistics."""
import json
import subprocess
import sys

import numpy as np
import pytest
from cli_inprocess import call

from e2e_helpers import ROOT, env
from markdown_check import table_problems


def _tiny(tmp_path, name="tiny.yaml", **over):
    import yaml
    c = {"experiment": f"{ROOT}/configs/experiments/paper_circle.yaml", "seeds": [3, 4],
         "controllers": ["PD", "ISMC"], "duration": 6.0, "wind_window": [1.0, 4.0]}
    c.update(over)
    p = tmp_path / name
    p.write_text(yaml.safe_dump(c))
    return str(p)


def _rows(d):
    keep = ("id", "point", "controller", "seed", "energy") + tuple(
        f"{g}_{k}" for g in ("attitude", "altitude", "translation") for k in ("IAE", "ISE", "ITAE", "ITSE"))
    return sorted(tuple(r[k] for k in keep) for r in d["runs"])


@pytest.mark.process
def test_a_campaign_on_two_dask_workers_equals_it_run_serially_and_resumes(tmp_path):
    import pandas as pd
    from gcs.runs.campaign import run_campaign
    cfg = _tiny(tmp_path)
    a = run_campaign(cfg, str(tmp_path / "dask"), workers=2, log=lambda s: None)
    b = run_campaign(cfg, str(tmp_path / "serial"), serial=True, log=lambda s: None)
    assert a["workers"] == 2 and "Dask" in a["backend"] and b["backend"].startswith("serial")
    assert len({r["worker"] for r in a["runs"]}) >= 1 and len(a["runs"]) == 4
    assert _rows(a) == _rows(b)                             # the same numbers, bit for bit
    df = pd.read_parquet(tmp_path / "dask" / "runs.parquet")
    assert len(df) == 4 and set(df.controller) == {"PD", "ISMC"}
    # resume: a run lost and a line cut short by a kill; only that run flies again
    jl = tmp_path / "serial" / "runs.jsonl"
    lines = jl.read_text().splitlines()
    jl.write_text("\n".join(lines[:3]) + "\n" + lines[3][:40])
    logs = []
    c = run_campaign(cfg, str(tmp_path / "serial"), serial=True, log=logs.append)
    assert c["flown"] == 1 and c["reused"] == 3 and _rows(c) == _rows(b)
    assert any("3 already in" in m for m in logs)
    d = run_campaign(cfg, str(tmp_path / "serial"), serial=True, log=lambda s: None)
    assert d["flown"] == 0 and _rows(d) == _rows(b)


def test_streamed_scores_equal_the_kept_truths(tmp_path):
    from gcs.config.experiment import load as load_config
    from gcs.runs.inprocess import score, simulate
    from gcs.config.trajectories import mission_items
    cfg = load_config(f"{ROOT}/configs/experiments/paper_circle.yaml")
    cfg = cfg.with_wind_window((1.0, 4.0))
    tr = cfg.trajectory
    items = mission_items(cfg.trajectory_obj, 6.0, tr["sample_dt"], tr["knots_xy"], tr.get("knots_z", 1))
    for ctrl in (0, 2, 3):
        kept = simulate(cfg.sitl, dict(cfg.params, CTRL_TYPE=ctrl), items, 6.0, seed=4)
        lean = simulate(cfg.sitl, dict(cfg.params, CTRL_TYPE=ctrl), items, 6.0, seed=4, keep_truth=False)
        assert lean["scores"] == kept["scores"] and "truth" not in lean
        ref = score(kept, 6.0)
        for g in ("attitude", "altitude", "translation"):
            for k in ("IAE", "ISE", "ITAE", "ITSE"):
                assert lean["scores"][g][k] == pytest.approx(ref[g][k], rel=1e-12)
        assert lean["scores"]["energy"] == kept["energy"]


@pytest.mark.process
def test_grid_points_and_run_names(tmp_path):
    from gcs.runs.campaign import run_campaign
    cfg = _tiny(tmp_path, controllers=["PD"], seeds=[5], grid={"params": {"REF_BW": [10, 20]},
                                                                "synth": {"alpha": 0.89, "eps": 0.05}})
    d = run_campaign(cfg, str(tmp_path / "g"), serial=True, log=lambda s: None)
    names = [p["name"] for p in d["points"]]
    assert names == ["REF_BW=10,alpha=0.89,eps=0.05", "REF_BW=20,alpha=0.89,eps=0.05"]
    assert d["points"][0]["overrides"]["Z_K1"] == pytest.approx(9.2658, abs=1e-3)
    assert len({r["id"] for r in d["runs"]}) == 2 and d["runs"][0]["energy"] != d["runs"][1]["energy"]
    text = (tmp_path / "g" / "campaign.md").read_text()
    assert "Grid point" in text and not table_problems(text), table_problems(text)
    for bad in ({"params": {"NOPE": [1]}}, {"params": {"REF_BW": [1e9]}}, {"synth": {"alpha": -1, "eps": 0.05}},
                {"sweep": 1}):
        p = subprocess.run([sys.executable, "-m", "gcs", "campaign", _tiny(tmp_path, "bad.yaml", grid=bad),
                            "--out", str(tmp_path / "x"), "--serial"], capture_output=True, text=True,
                           env=env(), timeout=120)
        assert p.returncode == 2 and "Traceback" not in p.stderr and "grid" in p.stderr, (bad, p.stderr)


def test_statistics():
    from scipy import stats as st
    from gcs.analysis import stats
    v = [1.0, 2.0, 3.0, 4.0]
    s = stats.summary(v)
    h = st.t.ppf(0.975, 3) * np.std(v, ddof=1) / 2
    assert s["ci95"] == pytest.approx([2.5 - h, 2.5 + h]) and s["median"] == 2.5
    a, b = np.arange(10.0), np.arange(10.0) + 1 + 0.01 * np.arange(10)
    d = stats.paired(a, b)
    assert d["rank_biserial"] == -1.0 and d["median_difference"] < 0 and d["p"] < 0.01
    assert stats.paired(a, a)["p"] == 1.0
    assert stats.holm([0.01, 0.04, 0.03]) == pytest.approx([0.03, 0.06, 0.06])
    with pytest.raises(ValueError):
        stats.paired([1, 2], [1])


def test_claims_of_the_paper():
    from gcs.analysis.claims import CLAIMS, for_experiment
    c41 = for_experiment("paper_circle", ["PD", "DSMC", "ISMC"])
    assert {c["best"] for c in c41} == {"ISMC", "DSMC", "PD"} and len(c41) == 10
    assert not for_experiment("paper_circle", ["PD", "ISMC"])[0]["among"] != ["PD", "ISMC"]
    assert len(for_experiment("paper_rose", ["ISMC", "ASMC", "HINF"])) == 10
    assert all(c["metric"] in __import__("gcs.runs.campaign", fromlist=["METRICS"]).METRICS for c in CLAIMS)


def test_campaign_bad_arguments(tmp_path):
    cfg = f"{ROOT}/configs/experiments/paper_circle.yaml"
    for args, code, text in ((["--seeds", "5-2"], 2, "empty seed range"),
                             (["--seeds", "x"], 2, "--seeds"),
                             (["--workers", "0"], 2, "--workers"),
                             (["--controllers", "FOO"], 2, "unknown controller")):
        p = call("gcs", "campaign", cfg, "--out", str(tmp_path), *args)      # tests/cli_inprocess.py
        assert p.returncode == code and text in p.stderr and "Traceback" not in p.stderr, p.stderr


@pytest.mark.process
def test_compiled_kernels_equal_the_same_code_interpreted(tmp_path):
    """QUAD_NO_JIT=1 runs the kernels as plain Python: a run with gusts gives the same truth
    log, bit for bit, compiled or not (PD, ISMC, ASMC, H-infinity)."""
    script = (
        "import sys, numpy as np, dataclasses\n"
        "from gcs.config.experiment import load as load_config\n"
        "from gcs.runs.inprocess import simulate\n"
        "from gcs.config.trajectories import mission_items\n"
        f"cfg = load_config('{ROOT}/configs/experiments/paper_rose.yaml')\n"
        "sc = dataclasses.replace(cfg.sitl, wind=dataclasses.replace(cfg.sitl.wind, window=(0.5, 2.0)))\n"
        "items = mission_items(cfg.trajectory_obj, 2.5, 0.1, 3, 1)\n"
        "out = {}\n"
        "for c in (0, 2, 3, 4):\n"
        "    r = simulate(sc, dict(cfg.params, CTRL_TYPE=c), items, 2.5, seed=7)\n"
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


@pytest.mark.process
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
    assert "Not tested: the gusts" in (tmp_path / "a" / "campaign.md").read_text() and not d["claims"]
    p = subprocess.run(base + ["--out", str(tmp_path / "b"), "--wind-window", "0.5", "2.5"],
                       capture_output=True, text=True, env=env(), timeout=300)
    assert p.returncode == 0 and "note:" not in p.stdout, p.stdout + p.stderr
    d = json.loads((tmp_path / "b" / "campaign.json").read_text())
    assert d["gusts"]["seconds_in_mission"] == 2.0 and d["runs"][0]["energy"] != d["runs"][1]["energy"]
    p = subprocess.run(base + ["--out", str(tmp_path / "c"), "--wind-window", "5", "2"],
                       capture_output=True, text=True, env=env(), timeout=300)
    assert p.returncode == 2 and "--wind-window" in p.stderr


@pytest.mark.process
def test_a_sample_re_flown_over_mavlink_agrees(tmp_path):
    """--mavlink N: N runs flown again through sitl + fc over MAVLink; the truth logs are the
    in-process ones bit for bit, the FC's energy the campaign's to float32 rounding."""
    from gcs.runs.campaign import run_campaign
    from gcs.runs.reflight import sample
    d = run_campaign(_tiny(tmp_path, controllers=["ISMC"], seeds=[2], duration=3.0, wind_window=[0.5, 2.0]),
                     str(tmp_path / "m"), serial=True, mavlink=1, log=lambda s: None)
    (c,) = d["mavlink_check"]
    assert c["truth_bit_identical"] and c["energy_equal_to_float32"] and c["truth_rows"] == 3001
    assert c["indices_worst_relative_difference"] < 1e-12
    text = (tmp_path / "m" / "campaign.md").read_text()
    assert "The same runs over MAVLink" in text and not table_problems(text), table_problems(text)
    jobs = [{"id": f"{i:02d}", "point": "base", "controller": c, "seed": i} for c in "AB" for i in range(3)]
    assert [j["controller"] for j in sample(jobs, 3)] == ["A", "B", "A"] and len(sample(jobs, 99)) == 6


def test_kept_truths_are_the_runs(tmp_path):
    from gcs.runs.campaign import run_campaign
    from gcs.config.experiment import load as load_config
    from gcs.runs.inprocess import simulate
    from gcs.config.trajectories import mission_items
    d = run_campaign(_tiny(tmp_path, controllers=["PD"], seeds=[6], duration=2.0), str(tmp_path / "k"),
                     serial=True, keep_truth=True, log=lambda s: None)
    (r,) = d["runs"]
    kept = np.load(tmp_path / "k" / r["truth"])
    cfg = load_config(f"{ROOT}/configs/experiments/paper_circle.yaml")
    cfg = cfg.with_wind_window((1.0, 4.0))
    tr = cfg.trajectory
    items = mission_items(cfg.trajectory_obj, 2.0, tr["sample_dt"], tr["knots_xy"], tr.get("knots_z", 1))
    alone = simulate(cfg.sitl, dict(cfg.params, CTRL_TYPE=0), items, 2.0, seed=6)
    assert np.array_equal(kept, alone["truth"]) and r["energy"] == alone["energy"]


@pytest.mark.process
def test_a_campaign_on_a_dask_scheduler_and_its_workers(tmp_path):
    """--scheduler: `dask scheduler` and two `dask worker` processes, as on a cluster of machines
    (here all on loopback): the same rows as the serial campaign."""
    import socket
    import time as _time
    from gcs.runs.campaign import run_campaign
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    addr = f"tcp://127.0.0.1:{port}"
    procs = [subprocess.Popen([sys.executable, "-m", "dask", "scheduler", "--host", "127.0.0.1", "--port",
                               str(port), "--no-dashboard"], env=env(), stdout=subprocess.DEVNULL,
                              stderr=subprocess.DEVNULL)]
    try:
        _time.sleep(2.0)
        for _ in range(2):
            procs.append(subprocess.Popen([sys.executable, "-m", "dask", "worker", addr, "--nthreads", "1",
                                           "--no-dashboard"], env=env(), stdout=subprocess.DEVNULL,
                                          stderr=subprocess.DEVNULL))
        from dask.distributed import Client
        with Client(addr, timeout="30s") as c:
            c.wait_for_workers(2, timeout=60)
        cfg = _tiny(tmp_path)
        a = run_campaign(cfg, str(tmp_path / "cluster"), scheduler=addr, log=lambda s: None)
        b = run_campaign(cfg, str(tmp_path / "serial"), serial=True, log=lambda s: None)
        assert a["workers"] == 2 and addr in a["backend"] and _rows(a) == _rows(b)
    finally:
        for p in procs[::-1]:
            p.terminate()
        for p in procs:
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()


def test_the_campaign_report_is_markdown_a_parser_reads_with_units(tmp_path):
    """campaign.md's tables (statistics, the paper's claims) parse into rows of their header's
    width, with a unit for every metric; the box plots have theirs on the y axis."""
    from gcs.runs.campaign import run_campaign
    d = run_campaign(f"{ROOT}/configs/experiments/paper_circle.yaml", str(tmp_path / "c"), seeds=[1, 2, 3],
                     controllers=["PD", "DSMC", "ISMC"], duration=4.0, wind_window=[0.5, 3.5], serial=True,
                     log=lambda s: None)
    assert d["claims"]
    text = (tmp_path / "c" / "campaign.md").read_text()
    assert not table_problems(text), table_problems(text)
    assert "| PD | attitude_ISE | rad^2 s |" in text and "| energy | N^2 s + (N m)^2 s |" in text
    assert "(altitude_ISE, m^2 s)" in text
