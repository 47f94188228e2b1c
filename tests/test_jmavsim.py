"""Our FC in jMAVSim, PX4's own simulator (../shared/sims/jmavsim, a build no one here wrote): fcu
connects to its TCP server as PX4 does (--hil tcp:...), flies its estimator on jMAVSim's sensors
in lockstep with the airframe of configs/airframes/jmavsim.params, and a ground station flies a
mission from takeoff to landing. Skipped where the simulator or Java is absent (a user's
machine); each jMAVSim is fresh (its world is not reset on a new connection) and stopped by its
process id."""
import os
import shutil
import socket
import subprocess
import sys
import time

import pytest

from e2e_helpers import ROOT, env

JMAVSIM = os.path.join(ROOT, "..", "shared", "sims", "jmavsim", "run")
pytestmark = [pytest.mark.process,
              pytest.mark.skipif(not os.path.exists(JMAVSIM), reason="jMAVSim is not here (../shared/sims/jmavsim)"),
              pytest.mark.skipif(shutil.which("java") is None, reason="jMAVSim needs Java (no java on PATH)")]
SPEED = 4           # jMAVSim's lockstep runs this many times faster than real time


def _free(kind=socket.SOCK_STREAM):
    s = socket.socket(socket.AF_INET, kind)
    s.bind(("127.0.0.1", 0))
    p = s.getsockname()[1]
    s.close()
    return p


def _jmavsim(port, log):
    p = subprocess.Popen([JMAVSIM, str(port), "250", "-f", str(SPEED)], stdout=log, stderr=subprocess.STDOUT)
    t_end = time.monotonic() + 30
    while time.monotonic() < t_end:         # up when its TCP server accepts (then closed: it waits for the next)
        try:
            socket.create_connection(("127.0.0.1", port), timeout=0.5).close()
            return p
        except OSError:
            if p.poll() is not None:
                break
            time.sleep(0.3)
    p.kill()
    raise AssertionError("jMAVSim did not start: " + open(log.name).read()[-1500:])


def _stop(p):
    if p.poll() is None:
        p.terminate()
        try:
            p.wait(10)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()


def _mission():
    from fc.mission_encoding import Item
    from pymavlink.dialects.v20 import common as R
    F = R.MAV_FRAME_LOCAL_NED

    def it(seq, cmd, x=0.0, y=0.0, z=0.0, frame=F):
        return Item(seq, frame, cmd, 0, 1, 0.0, 0.0, 0.0, float("nan"), int(round(x * 1e4)), int(round(y * 1e4)), z)
    return [it(0, R.MAV_CMD_NAV_TAKEOFF, 0.0, 0.0, -3.0),
            it(1, R.MAV_CMD_NAV_WAYPOINT, 4.0, 0.0, -3.0),
            it(2, R.MAV_CMD_NAV_WAYPOINT, 4.0, 4.0, -3.0),
            it(3, R.MAV_CMD_NAV_LAND, 4.0, 4.0, 0.0)]


@pytest.mark.parametrize("truth", [0, 2], ids=["on-its-estimator", "on-hil-state-quaternion"])
def test_our_fc_flies_a_mission_in_jmavsim(tmp_path, truth):
    """truth 0: the FC on its estimator (jMAVSim's HIL_SENSOR, HIL_GPS); 2: on jMAVSim's
    HIL_STATE_QUATERNION as its state (EST_TRUTH 2: jMAVSim's alt is NED down from its start),
    which the FC asks for on connecting (SET_MESSAGE_INTERVAL 115, as PX4 does)."""
    from fc.modes import MISSION
    from gcs.link.client import Client, GcsError
    from gcs.link.params_file import read
    jp, gp = _free(), _free(socket.SOCK_DGRAM)
    with open(tmp_path / "jmavsim.log", "w") as jlog, open(tmp_path / "fc.log", "w") as flog:
        jm = _jmavsim(jp, jlog)
        args = [sys.executable, "-m", "fc", "--hil", f"tcp:127.0.0.1:{jp}", "--gcs", f"udpout:127.0.0.1:{gp}",
                "--no-storage"]
        for k, v in read(os.path.join(ROOT, "configs", "airframes", "jmavsim.params")).items():
            args += ["--param", f"{k}={v}"]
        args += ["--param", f"EST_TRUTH={truth}"]
        fc = subprocess.Popen(args, stdout=flog, stderr=subprocess.STDOUT, env=env())
        c = Client(f"udpin:127.0.0.1:{gp}")
        try:
            c.wait_heartbeat(timeout=30)
            c.upload_mission(_mission())
            c.set_mode(MISSION)
            t_end = time.monotonic() + 120
            while True:             # jMAVSim's GPS fix comes about 8 s (of its time) in; a JVM on a
                try:                # busy machine connects late (no simulator on the HIL link yet)
                    c.arm(True)
                    break
                except GcsError as e:
                    assert time.monotonic() < t_end and ("GPS" in str(e) or "no simulator" in str(e)), e
                    time.sleep(0.5)
            reached, top, landed = set(), 0.0, False
            t_end = time.monotonic() + 120
            while time.monotonic() < t_end and not landed:
                m = c.recv(["MISSION_ITEM_REACHED", "LOCAL_POSITION_NED", "HEARTBEAT"], timeout=5)
                assert m is not None, "the FC went silent"
                if m.get_type() == "MISSION_ITEM_REACHED":
                    reached.add(m.seq)
                elif m.get_type() == "LOCAL_POSITION_NED":
                    top = max(top, -m.z)
                elif m.get_srcSystem() == 1 and reached and not m.base_mode & 128:
                    landed = True           # disarmed after the landing
        finally:
            c.close()
            _stop(fc)
            _stop(jm)
    log = (tmp_path / "fc.log").read_text()
    assert {0, 1, 2, 3} <= reached, (reached, log[-3000:])
    assert 2.5 < top < 4.0, top
    assert landed, log[-3000:]
    assert "connected to the simulator" in log and "HIL state rejected" not in log, log[-3000:]


def test_gcs_experiment_flies_the_laws_in_jmavsim(tmp_path):
    """`gcs experiment --jmavsim`: the same config, logs and report, the laws flown in jMAVSim
    (each run a fresh jMAVSim, our FC with its airframe, armed once its GPS fixes), scored on the
    telemetry (no truth log there); the report says where it flew."""
    import json
    out = tmp_path / "out"
    p = subprocess.run([sys.executable, "-m", "gcs", "experiment",
                        os.path.join(ROOT, "configs", "experiments", "iris_sensors_circle.yaml"), "--out", str(out),
                        "--duration", "30", "--controllers", "PD,DSMC", "--jmavsim", JMAVSIM],
                       capture_output=True, text=True, env=env(), timeout=900)
    assert p.returncode == 0, p.stdout[-3000:] + p.stderr[-3000:]
    r = json.loads((out / "results.json").read_text())
    for c in ("PD", "DSMC"):
        x = r["controllers"][c]
        assert x["simulator"]["name"] == "jMAVSim" and "truth_log" not in x
        assert x["mission_time"] >= 29.9
        # the circle of radius 5 m at 4 m, flown: the FC's own telemetry within 1 m on average
        assert x["translation"]["IAE"] < 30.0 and x["altitude"]["IAE"] < 15.0, x["translation"]
        params = (out / f"{c}.params").read_text()
        assert "\tVEH_MASS\t0.8" in params and "\tCA_ROTOR0_PX\t0.116673" in params   # jMAVSim's airframe
    md = (out / "report.md").read_text()
    assert "**Flown in jMAVSim** (PD, DSMC" in md and "| PD |" in md
