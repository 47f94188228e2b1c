"""End to end: real sitl + fc processes over MAVLink/UDP on free ports, short missions."""
import dataclasses
import json
import math
import os
import shutil
import subprocess
import sys
import time

import numpy as np
import pytest
from cli_inprocess import call

from e2e_helpers import env as _env, fly
from markdown_check import table_problems

pytestmark = pytest.mark.process   # starts real processes (tests/conftest.py)

DURATION = 25.0


@pytest.fixture(scope="module")
def circle_run(tmp_path_factory):
    d = tmp_path_factory.mktemp("circle")
    t = time.monotonic()
    out, res, stdout = fly(d, "paper_circle", ["PD", "DSMC", "ISMC"], DURATION, (12.0, 18.0))
    return out, res, stdout, time.monotonic() - t


def test_results_schema_and_finite(circle_run):
    out, res, stdout, _ = circle_run
    assert set(res["controllers"]) == {"PD", "DSMC", "ISMC"}
    for c, r in res["controllers"].items():
        for grp in ("attitude", "altitude", "translation"):
            assert set(r[grp]) == {"IAE", "ISE", "ITAE", "ITSE"}
            assert all(math.isfinite(v) and v >= 0 for v in r[grp].values())
        assert r["simulated_seconds"] == DURATION and r["wall_seconds"] > 0
        assert math.isfinite(r["energy"])
        assert r["exit_codes"] == {"sitl": 0, "fc": 0}
    report = (out / "report.md").read_text()
    assert not table_problems(report), table_problems(report)        # every table parses whole
    assert "torques within +-1000 N m" in report and "torques unlimited" not in report
    assert "| Controller | IAE (m s) | ISE (m^2 s) | ITAE (m s^2) | ITSE (m^2 s^2) |" in report
    assert "IAE (rad s)" in report and "kappa >= \\|\\|Y\\|\\|^2" in report
    for f in ("fig3_disturbances.png", "fig4_translation_errors.png", "fig5_attitude.png",
              "fig6_paths_3d.png", "control_inputs.png", "sliding_variables.png"):
        assert (out / f).stat().st_size > 10_000
    assert "wrote" in stdout and "results.json" in stdout


def test_certificates_before_flight_and_the_promise_after(circle_run):
    """Verified before upload (stdout, report, the tlog's ground-station STATUSTEXT), and each
    loop's promise checked against the run (report.md, results.json)."""
    out, res, stdout, _ = circle_run
    assert "PD, DSMC, ISMC: z, phi, theta, psi: k = (11.0762, 7.9104) certified" in stdout
    chk = res["gain_certificates"]["check"]
    assert chk["ok"] and chk["gains"][0]["margin_rel"] == pytest.approx(0.245, abs=0.002)
    rep = (out / "report.md").read_text()
    assert "## Gain certificates (Proposition 2) and their promise, checked in flight" in rep
    for c, r in res["controllers"].items():
        loops = r["promise"]["loops"]
        for loop in ("z", "phi", "theta", "psi", "x"):
            assert loops[loop]["held"] and loops[loop]["envelope_held"], (c, loop)
            assert loops[loop]["measured_after_T"] < loops[loop]["bound_after_T"]
        assert "held" not in loops["y"] and "0.4384" in loops["y"]["why_not"]
    from pymavlink import mavutil
    m = mavutil.mavlink_connection(str(out / "PD.tlog"))
    said = []
    while (x := m.recv_match(type="STATUSTEXT")) is not None:
        if x.get_srcSystem() == 255:
            said.append(x.text)
    assert said and said[0].startswith("Proposition 2 at alpha 0.89")


def test_each_controller_tracks_the_circle(circle_run):
    _, res, _, _ = circle_run
    floor = res["hover_energy_floor"]
    for c, r in res["controllers"].items():
        k = r["checks"]
        assert k["max_position_error_after_10s"] < 0.5, c                 # bounded, gusts included
        assert k["max_position_error_after_10s_outside_gusts"] < 0.05, c  # small without them
        assert k["max_abs_ez_calm"] < 0.03, c
        assert k["max_abs_ez_in_gust_window"] < 0.2, c
        if c in ("DSMC", "ISMC"):
            for sub, v in k["sliding"].items():
                assert v["reached_at"] is not None and v["reached_at"] < 2.0, (c, sub)
                assert v["share_within_after"] > 0.9, (c, sub)
    E = {c: r["energy"] for c, r in res["controllers"].items()}
    assert floor < E["DSMC"] < 1.2 * floor
    assert floor < E["PD"] < 1.3 * floor
    assert E["ISMC"] > max(E["PD"], E["DSMC"])


def test_gusts_act_in_their_window_only(circle_run):
    out, res, _, _ = circle_run
    from sitl.truthlog import load
    d = load(str(out / "PD.truth.npy"))
    tf = d["t_flight"]
    F = np.abs(np.stack([d["delta_x"], d["delta_y"], d["delta_z"]], 1)).sum(1)
    assert np.all(F[(tf >= 0) & (tf < 12.0)] == 0)
    assert np.all(F[(tf >= 12.0) & (tf < 18.0)] > 0)
    assert np.all(F[tf >= 18.0] == 0)
    assert len(d) >= DURATION * 1000


def test_tlog_readable_by_mavlogdump_and_analyze_agrees(circle_run):
    out, res, _, _ = circle_run
    tool = shutil.which("mavlogdump.py") or os.path.join(os.path.dirname(sys.executable), "mavlogdump.py")
    p = subprocess.run([sys.executable, tool, "--types", "LOCAL_POSITION_NED", str(out / "DSMC.tlog")],
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 0 and p.stdout.count("LOCAL_POSITION_NED") > DURATION * 40
    p = subprocess.run([sys.executable, "-m", "gcs", "analyze", str(out / "DSMC.tlog"), "--json",
                        "--duration", str(DURATION)], capture_output=True, text=True, env=_env(), timeout=120)
    assert p.returncode == 0, p.stderr
    a = json.loads(p.stdout)
    for grp in ("attitude", "altitude", "translation"):
        for k, v in a[grp].items():
            assert v == pytest.approx(res["controllers"]["DSMC"][grp][k], rel=1e-9)


def test_analyze_defaults_to_the_missions_own_end(circle_run):
    """A log says where its mission ends (CTRL t_end): without --duration, gcs analyze stops there,
    as report.md does, and leaves out the hold after the mission."""
    out, res, _, _ = circle_run
    p = subprocess.run([sys.executable, "-m", "gcs", "analyze", str(out / "ISMC.tlog"), "--json"],
                       capture_output=True, text=True, env=_env(), timeout=120)
    assert p.returncode == 0, p.stderr
    a = json.loads(p.stdout)
    assert a["duration"] == DURATION and a["duration_from"] == "the mission's end, from the log"
    for grp in ("attitude", "altitude", "translation"):
        assert a[grp] == pytest.approx(res["controllers"]["ISMC"][grp], rel=1e-12)


def test_params_file_written(circle_run):
    out, _, _, _ = circle_run
    lines = [l for l in (out / "ISMC.params").read_text().splitlines() if not l.startswith("#")]
    rows = {l.split("\t")[2]: l.split("\t") for l in lines}
    assert rows["CTRL_TYPE"][3] == "2" and rows["CTRL_TYPE"][4] == "6"
    assert float(rows["Z_K1"][3]) == pytest.approx(11.0762, rel=1e-6)


def test_analyze_rejects_non_logs(tmp_path):
    bad = tmp_path / "x.tlog"
    bad.write_bytes(b"\x00" * 100)
    p = subprocess.run([sys.executable, "-m", "gcs", "analyze", str(bad)], capture_output=True,
                       text=True, env=_env(), timeout=60)
    assert p.returncode == 2 and "Traceback" not in p.stderr
    p = subprocess.run([sys.executable, "-m", "gcs", "analyze", str(tmp_path / "missing.tlog")],
                       capture_output=True, text=True, env=_env(), timeout=60)
    assert p.returncode == 2 and "no such file" in p.stderr


@pytest.mark.parametrize("ctrl,cid", [("PD", 0), ("ISMC", 2)])
def test_in_process_run_equals_the_three_process_run(circle_run, ctrl, cid):
    """Same physics and control code with no transport: the truth log is reproduced exactly.
    (In flight the FC steps through its one-call fast path, fc.exchange.fc_exchange, and the sitl
    through sim_exchange; the in-process loop calls the kernels one by one, as the slow paths do.)"""
    from sitl.config import load
    from sitl.truthlog import load as load_truth
    from gcs.runs.inprocess import simulate
    from gcs.config.trajectories import Circle, mission_items
    out, res, _, _ = circle_run
    cfg = load(str(out.parent / "sitl.yaml"))
    params = dict(res["parameters"], CTRL_TYPE=cid)
    items = mission_items(Circle(), DURATION, 0.1, 10, 1)
    r = simulate(cfg, params, items, DURATION, seed=res["seed"])
    d = load_truth(str(out / f"{ctrl}.truth.npy"))
    d = d[d["t_flight"] >= 0]
    n = min(len(d), r["steps"])
    assert n >= DURATION * 1000
    cols = ["t_flight", "px", "py", "pz", "vx", "vy", "vz", "phi", "theta", "psi", "dphi", "dtheta",
            "dpsi", "u_z", "tau_phi", "tau_theta", "tau_psi", "delta_x", "delta_y", "delta_z"]
    for c in cols:
        assert np.array_equal(d[c][:n], r["truth"][c][:n]), c
    # the FC's energy integral, as logged (float32), equals the in-process one
    assert res["controllers"][ctrl]["energy"] == pytest.approx(r["energy"], rel=1e-6)


def test_lean_tlog_reader_equals_pymavlink(circle_run, tmp_path):
    """The struct reader behind `gcs analyze` gives pymavlink's values, also on a damaged log."""
    from gcs.link import tlogread
    from gcs.analysis.tlog import TLOG_TYPES
    from harness import read_tlog_pymavlink
    out_path = circle_run[0] / "ISMC.tlog"
    raw = out_path.read_bytes()
    cut = 0                                           # a record boundary near the middle
    while cut < len(raw) // 2:
        cut += 8 + 12 + raw[cut + 9]                  # timestamp, MAVLink 2 header + CRC, payload
    # whose timestamp holds no start byte (0xFD, 0xFE): after garbage, pymavlink's reader takes
    # such a byte for a packet start and loses the record it is in, ours keeps it (its CRC
    # checks), so there the two differ by that one record (found once in ~60 cuts)
    while any(b in (0xFD, 0xFE) for b in raw[cut:cut + 8]):
        cut += 8 + 12 + raw[cut + 9]
    damaged = tmp_path / "damaged.tlog"
    damaged.write_bytes(raw[:cut] + b"\x00" * 37 + b"\x55" * 11 + raw[cut:-7])
    for path in (out_path, damaged):
        fast = tlogread.read(str(path), TLOG_TYPES)
        ref = read_tlog_pymavlink(str(path))
        for name in TLOG_TYPES:
            assert len(fast[name]) > 100
            canon = lambda rows: repr([(t, sorted(d.items())) for t, d in rows])  # noqa: E731
            assert canon(fast[name]) == canon(ref[name]), name   # repr: NaN equals NaN


def test_experiment_moves_the_gust_window_into_a_short_mission(tmp_path):
    from sitl.truthlog import load
    exp = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "configs",
                       "experiments", "paper_circle.yaml")
    run = lambda out, *extra: subprocess.run(   # noqa: E731
        [sys.executable, "-m", "gcs", "experiment", exp, "--out", str(tmp_path / out), "--duration", "3",
         "--controllers", "PD", *extra], capture_output=True, text=True, env=_env(), timeout=600)
    p = run("plain")
    assert p.returncode == 0, p.stderr[-2000:]
    assert "no disturbance acts" in p.stdout and "no disturbance acts" in (tmp_path / "plain" / "report.md").read_text()
    p = run("moved", "--wind-window", "1", "2")
    assert p.returncode == 0, p.stderr[-2000:]
    assert "note:" not in p.stdout and "no disturbance acts" not in (tmp_path / "moved" / "report.md").read_text()
    d = load(str(tmp_path / "moved" / "PD.truth.npy"))
    tf, F = d["t_flight"], np.abs(np.stack([d["delta_x"], d["delta_y"], d["delta_z"]], 1)).sum(1)
    assert np.all(F[(tf >= 1.0) & (tf < 2.0)] > 0) and np.all(F[(tf >= 0) & (tf < 1.0)] == 0)


def test_figures_draw_what_really_happened(circle_run):
    """The ISMC's yaw torque alternates +-7 N m every millisecond with a mean near 0: the control
    inputs figure must show that (its 50 Hz telemetry showed a constant), from the truth log, only
    over the mission; the sliding variables come from a replay identical to the flight."""
    from gcs.analysis.results import ExperimentResult
    from gcs.config.experiment import load as load_config
    from gcs.report import figures
    from gcs.runs.experiment import figure_data
    out, res, _, _ = circle_run
    exp = load_config(str(out.parent / "exp.yaml")).with_controllers(list(res["controllers"]))
    exp = dataclasses.replace(exp, seed=res["seed"])
    summary = ExperimentResult.from_dict(res)
    P = {}
    figures.make_all(exp, summary, str(out), figure_data(exp, summary, str(out)), plotted=P)
    ev = P["control_inputs"]["ISMC"]["tau_psi"]["envelope"]
    assert np.abs(ev["mean"][len(ev["mean"]) // 4:]).max() < 1.5
    assert ev["min"].min() < -6.5 and ev["max"].max() > 6.5
    zoom = P["control_inputs"]["ISMC"]["tau_psi"]["zoom"]
    assert len(zoom) == 40 and (np.abs(np.diff(zoom)) > 10).sum() > 10          # full rate: it switches
    assert ev["t"].max() <= DURATION and ev["every_s"] <= 0.05
    for c in ("DSMC", "ISMC"):
        s = P["sliding_variables"][c]
        assert s["source"].startswith("1 kHz"), s["source"]
        assert s["z"]["band"] > 0 and s["z"]["ylim"] < 20 * s["z"]["band"]      # the band's scale
    # every axes of every figure shows its data at their own scale: the lines (after the first
    # second, whose start transient may be off the scale, and said) lie inside the limits, the
    # limits are not a spike's or float noise's (at most 20 x the data's spread, unless that is
    # below the axis' least span), and every axes has a y label
    for name, axes in P["axes"].items():
        for k, a in enumerate(axes):
            y0, y1 = a["ylim"]
            ys = [y[(x >= 1.0) & np.isfinite(y)] for x, y in a["lines"] if len(y) > 1]
            ys = [y for y in ys if len(y)]
            if not ys:
                continue
            allv = np.concatenate(ys)
            inside = ((allv >= y0 - 1e-12) & (allv <= y1 + 1e-12)).mean()
            spread = np.percentile(allv, 99.5) - np.percentile(allv, 0.5)
            assert inside >= 0.995, (name, k, a["ylabel"], inside, (y0, y1))
            assert (y1 - y0) <= max(20 * spread, 0.03), (name, k, a["ylabel"], (y0, y1), spread)
            assert (y1 - y0) >= 1e-3 or spread > 1e-6, (name, k, a["ylabel"], (y0, y1))   # noise: a flat line
            assert a["ylabel"], (name, k)
    ci = P["control_inputs"]["_ylim"]
    assert ci["tau_theta"][1] - ci["tau_theta"][0] < 20           # +-3.5 N m shown, not the 245 N m start


def test_experiment_refuses_uncertified_gains_unless_forced(tmp_path):
    """Gains that Proposition 2 does not certify at the config's alpha, eps: refused before any
    flight, with the reason; --force flies them, and the FC is told to warn only."""
    import yaml
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    src = os.path.join(root, "configs", "experiments", "paper_circle.yaml")
    with open(src) as f:
        exp = yaml.safe_load(f)
    base = os.path.dirname(src)
    for k in ("sitl", "trajectory"):
        exp[k] = os.path.normpath(os.path.join(base, exp[k]))
    exp["gains"]["file"] = os.path.normpath(os.path.join(base, exp["gains"]["file"]))
    exp["params"]["PHI_K2"] = 0.5            # slowest pole 0.5 / 2 ... decays at 0.25 /s < 0.445
    cfg = tmp_path / "slow.yaml"
    cfg.write_text(yaml.safe_dump(exp))
    args = [sys.executable, "-m", "gcs", "experiment", str(cfg), "--duration", "3", "--controllers", "PD"]
    p = call("gcs", *args[3:], "--out", str(tmp_path / "refused"))   # refused before any process starts
    assert p.returncode == 1 and "not certified" in p.stderr and "phi" in p.stderr, p.stderr
    assert "Traceback" not in p.stderr and not (tmp_path / "refused" / "PD.tlog").exists()
    p = subprocess.run(args + ["--out", str(tmp_path / "forced"), "--force"], capture_output=True,
                       text=True, env=_env(), timeout=300)
    assert p.returncode == 0, p.stderr[-2000:]
    assert "--force" in p.stdout
    params = (tmp_path / "forced" / "PD.params").read_text()
    assert any(line.split("\t")[2:4] == ["LMI_ARM_CHK", "0"] for line in params.splitlines()), params
    assert "--force: flying gains that are not certified" in (tmp_path / "forced" / "report.md").read_text()


def test_the_end_of_a_timed_mission_does_not_kick_the_attitude(circle_run):
    """The defect: when a timed mission ended, the reference stepped to its last point at rest and
    the PD's roll torque jumped to about 176 N m in one step (the attitude command stepped; its
    filter's r'' fed forward). The FC now brakes from the trajectory's own motion to that point:
    after the end the torques stay of the flight's order."""
    from sitl.truthlog import load as load_truth
    out, res, _, _ = circle_run
    for c in res["controllers"]:
        d = load_truth(str(out / f"{c}.truth.npy"))
        tf = d["t_flight"]
        late, after = (tf > 5.0) & (tf <= DURATION), tf > DURATION
        if not after.any():
            continue
        tq = np.abs(np.stack([d["tau_phi"], d["tau_theta"]], 1))
        assert tq[after].max() < max(10.0, 3 * tq[late].max()), (c, tq[after].max(), tq[late].max())
