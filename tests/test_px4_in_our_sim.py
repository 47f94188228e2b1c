"""PX4 itself (../shared/sims/px4-sitl, a build no one here wrote) flies in our simulator:
`sitl --px4` is the TCP server PX4 SITL connects to (airframe 10016), with the Iris and its
sensors; a ground station arms PX4 and asks a takeoff, and the simulator's truth log shows the
Iris climb on PX4's motor outputs. Skipped where the build is absent (a user's machine); PX4 and
the simulator are stopped by their process ids (PX4 with its process group)."""
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from e2e_helpers import ROOT, env

PX4 = os.path.join(ROOT, "..", "shared", "sims", "px4-sitl", "run")
pytestmark = [pytest.mark.process,
              pytest.mark.skipif(not os.path.exists(PX4), reason="PX4 SITL is not here (../shared/sims/px4-sitl)")]


def _instance():
    """A PX4 instance whose ports (simulator 4560 + i, ground station 18570 + i) are free."""
    import socket
    for i in range(11, 60):
        try:
            for kind, port in ((socket.SOCK_STREAM, 4560 + i), (socket.SOCK_DGRAM, 18570 + i)):
                s = socket.socket(socket.AF_INET, kind)
                s.bind(("127.0.0.1", port))
                s.close()
            return i
        except OSError:
            continue
    pytest.skip("no free PX4 instance ports")


def test_px4_takes_off_in_our_simulator(tmp_path):
    from pymavlink import mavutil
    from sitl.truthlog import load as load_truth
    i = _instance()
    truth = tmp_path / "truth.npy"
    with open(tmp_path / "sitl.log", "w") as slog, open(tmp_path / "px4.log", "w") as plog:
        sim = subprocess.Popen([sys.executable, "-m", "sitl", "--px4", str(4560 + i), "--config",
                                os.path.join(ROOT, "configs", "sitl_iris_sensors.yaml"), "--truth", str(truth),
                                "--link-timeout", "30"], stdout=slog, stderr=subprocess.STDOUT, env=env())
        px4 = subprocess.Popen([PX4, str(tmp_path / "px4")], stdout=plog, stderr=subprocess.STDOUT,
                               env=dict(os.environ, PX4_INSTANCE=str(i)), start_new_session=True)
        m = mavutil.mavlink_connection(f"udpout:127.0.0.1:{18570 + i}", source_system=255)
        took_off = False
        try:
            t_end = time.monotonic() + 90
            hb = None
            while hb is None and time.monotonic() < t_end:
                m.mav.heartbeat_send(6, 8, 0, 0, 0)
                hb = m.recv_match(type="HEARTBEAT", blocking=True, timeout=1)
            assert hb is not None and hb.autopilot == mavutil.mavlink.MAV_AUTOPILOT_PX4, "no PX4 heartbeat"
            sysid = hb.get_srcSystem()
            while not took_off and time.monotonic() < t_end:      # PX4 arms once its estimator is ready
                m.mav.heartbeat_send(6, 8, 0, 0, 0)
                m.mav.command_long_send(sysid, 1, mavutil.mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
                ack = m.recv_match(type="COMMAND_ACK", blocking=True, timeout=2,
                                   condition="COMMAND_ACK.command == 400")
                if ack is not None and ack.result == 0:
                    nan = float("nan")
                    m.mav.command_long_send(sysid, 1, mavutil.mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, nan, nan, nan, nan)
                    took_off = True
                else:
                    time.sleep(1)
            assert took_off, "PX4 never armed: " + open(plog.name).read()[-2000:]
            t_fly = time.monotonic() + 20
            while time.monotonic() < t_fly:
                m.mav.heartbeat_send(6, 8, 0, 0, 0)
                m.recv_match(blocking=True, timeout=0.5)
        finally:
            m.close()
            try:
                os.killpg(px4.pid, signal.SIGTERM)
            except ProcessLookupError:
                pass
            sim.terminate()
            for p in (px4, sim):
                try:
                    p.wait(15)
                except subprocess.TimeoutExpired:
                    p.kill()
    log = (tmp_path / "sitl.log").read_text()
    assert "autopilot connected" in log and "lockstep running" in log, log[-2000:]
    d = load_truth(str(truth))
    flying = d[d["armed"] > 0]
    assert len(flying) > 5000, len(flying)
    # the Iris left the ground on PX4's motor outputs (PX4's takeoff altitude is 2.5 m on its
    # estimate, whose height follows our GPS's wandering one: 0.3-2 m true seen)
    assert flying["pz"].max() > 0.5, flying["pz"].max()
    airborne = flying[flying["pz"] > 0.3]
    assert len(airborne) > 1000, len(airborne)      # a second of it at least, on PX4's commands
    assert np.all(np.isfinite(flying["pz"])) and 0.5 < np.median(airborne["cmd_1"]) < 0.9
