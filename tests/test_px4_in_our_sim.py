"""PX4 itself (../shared/sims/px4-sitl, a build no one here wrote) flies in our simulator:
`sitl --px4` is the TCP server PX4 SITL connects to (airframe 10016), with the Iris and its
sensors; a ground station arms PX4 and asks a takeoff, and the simulator's truth log shows the
Iris climb on PX4's motor outputs. Skipped where the build is absent (a user's machine); PX4 and
the simulator are stopped by their process ids (PX4 with its process group)."""
import os
import subprocess
import sys
import time

import numpy as np
import pytest

from e2e_helpers import ROOT, env
from px4_helpers import PX4, arm, needs_px4, px4_in_our_sim

pytestmark = [pytest.mark.process, needs_px4]


def test_px4_takes_off_in_our_simulator(tmp_path):
    from pymavlink import mavutil
    from sitl.truthlog import load as load_truth
    with px4_in_our_sim(tmp_path, speed=None, wind=True) as sim:
        m = mavutil.mavlink_connection(sim.gcs_url, source_system=255)
        try:
            t_end = time.monotonic() + 60
            hb = None
            while hb is None and time.monotonic() < t_end:
                m.mav.heartbeat_send(6, 8, 0, 0, 0)
                hb = m.recv_match(type="HEARTBEAT", blocking=True, timeout=1)
            assert hb is not None and hb.autopilot == mavutil.mavlink.MAV_AUTOPILOT_PX4, "no PX4 heartbeat"
            assert arm(m, sim.sysid) == 0, "PX4 did not arm within 90 s"
            nan = float("nan")
            m.mav.command_long_send(sim.sysid, 1, mavutil.mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, nan, nan, nan, nan)
            t_fly = time.monotonic() + 20
            while time.monotonic() < t_fly:
                m.mav.heartbeat_send(6, 8, 0, 0, 0)
                m.recv_match(blocking=True, timeout=0.5)
        finally:
            m.close()
    log = (tmp_path / "sitl.log").read_text()
    assert "autopilot connected" in log and "lockstep running" in log, log[-2000:]
    d = load_truth(str(tmp_path / "truth.npy"))
    flying = d[d["armed"] > 0]
    assert len(flying) > 5000, len(flying)
    # the Iris left the ground on PX4's motor outputs and holds PX4's takeoff altitude (2.5 m, on
    # its estimate, whose height is the barometer's)
    airborne = flying[flying["pz"] > 0.3]
    assert len(airborne) > 1000, len(airborne)      # a second of it at least, on PX4's commands
    assert np.all(np.isfinite(flying["pz"])) and 0.5 < np.median(airborne["cmd_1"]) < 0.9
    # settled near it: PX4 holds 2.5 m on its own estimate, whose height (the barometer's alone)
    # has been seen a metre off the truth here (1.55 m in a loaded run), so the truth is asked
    # to be a hover, not the exact height
    settled = flying[flying["t_flight"] > flying["t_flight"][0] + 12]
    assert 1.2 < np.median(settled["pz"]) < 3.8, np.median(settled["pz"])


def test_gcs_experiment_flies_px4s_row_beside_the_laws(tmp_path):
    """`gcs experiment --px4`: PX4's own controller flies the experiment's reference (offboard,
    position, velocity and acceleration), on the same vehicle, sensors and gusts, scored on the
    truth log beside our PD; its row in report.md's tables, its log read in the simulator's frame."""
    import json
    out = tmp_path / "out"
    p = subprocess.run([sys.executable, "-m", "gcs", "experiment",
                        os.path.join(ROOT, "configs", "experiments", "iris_sensors_circle.yaml"), "--out", str(out),
                        "--duration", "40", "--controllers", "PD", "--wind-window", "20", "30", "--px4", PX4],
                       capture_output=True, text=True, env=env(), timeout=900)
    assert p.returncode == 0, p.stdout[-3000:] + p.stderr[-3000:]
    r = json.loads((out / "results.json").read_text())
    px, pd = r["controllers"]["PX4"], r["controllers"]["PD"]
    from gcs.runs.px4 import SET_PARAMS
    from gcs.runs.px4 import LIVE_PARAMS
    assert px["autopilot"] == "PX4 SITL" and px["set_params"] == {**SET_PARAMS, **LIVE_PARAMS}
    assert abs(px["frame"]["offboard_arm_ms_error"]) <= 100      # the reference's clock on PX4's arming
    for g in ("translation", "altitude", "attitude"):
        assert np.isfinite(px[g]["IAE"]), (g, px[g])
    assert px["translation"]["IAE"] < 40 * 2.5         # within 2.5 m on average (GPS: metres)
    assert px["altitude"]["IAE"] < 40 * 0.5
    assert px["estimator"]["vertical_m"]["rms"] < 0.3     # EKF2 on the barometer's height
    assert px["truth_log"]["energy_applied"] > 0.9 * px["truth_log"]["hover_floor"]
    assert np.isfinite(pd["translation"]["IAE"])
    md = (out / "report.md").read_text()
    assert md.count("| PX4 |") >= 4, md[:3000]                  # attitude, altitude, translation, energy
    assert (out / "PX4.params").read_text().count("\n") > 500    # PX4's parameters, QGC's format
    d = load_truth_rows(out / "PX4.truth.npy")
    late = d[(d["t_flight"] > 15) & (d["t_flight"] <= 40)]
    assert abs(np.mean(late["pz"]) - 4.0) < 0.5, np.mean(late["pz"])


def load_truth_rows(path):
    from sitl.truthlog import load
    return load(str(path))
