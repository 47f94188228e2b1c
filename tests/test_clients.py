"""Real ground-station clients from PyPI against our fc, and our gcs against an autopilot that
is not ours (MAVSDK's server components)."""
import json
import os
import pty
import select
import shutil
import signal
import subprocess
import sys
import time

import pytest

from e2e_helpers import ROOT
from gcs.client import Client
from gcs.launcher import Pair, free_udp_port

HERE = os.path.join(ROOT, "tests", "clients")


@pytest.fixture()
def fc_pair():
    # the GCS link goes to a port the client under test will listen on
    pair = Pair(realtime=True, link_timeout=5, sitl_args=("--no-wind",)).start()
    yield pair.gcs_port
    pair.stop()


def test_mavsdk_python_4(fc_pair):
    p = subprocess.run([sys.executable, os.path.join(HERE, "mavsdk_gcs.py"), f"udpin://127.0.0.1:{fc_pair}"],
                       capture_output=True, text=True, timeout=300)
    lines = [l for l in p.stdout.splitlines() if l.startswith("{")]
    assert lines, p.stdout[-2000:] + p.stderr[-2000:]
    r = json.loads(lines[-1])
    assert "error" not in r, r
    assert r["connected"]
    assert r["int_params"] == 4 and r["float_params"] >= 60        # bytewise ints understood
    assert r["Z_K1"] == 12.0 and r["CTRL_TYPE"] == 1
    assert r["position_ned"] == pytest.approx([2.0, -3.0, 0.0], abs=1e-3)
    assert r["attitude_samples"] == 3 and r["landed_state"] == 1      # ON_GROUND
    assert r["mission_round_trip"]
    assert r["armed_after_arm"] is True and r["armed_after_disarm"] is False


def _mavproxy(master, commands, cwd, wait=8.0, each=3.0):
    exe = shutil.which("mavproxy.py") or os.path.join(os.path.dirname(sys.executable), "mavproxy.py")
    pid, fd = pty.fork()
    if pid == 0:
        os.chdir(cwd)
        os.environ["TERM"] = "dumb"
        os.execv(sys.executable, [sys.executable, exe, f"--master={master}", "--no-state",
                                  "--source-system=255"])
    buf = b""

    def pump(dt):
        nonlocal buf
        end = time.monotonic() + dt
        while time.monotonic() < end:
            r, _, _ = select.select([fd], [], [], 0.1)
            if fd in r:
                try:
                    d = os.read(fd, 65536)
                except OSError:
                    return
                if not d:
                    return
                buf += d
    try:
        pump(wait)
        for c in commands:
            os.write(fd, (c + "\n").encode())
            pump(each)
        os.write(fd, b"exit\n")
        pump(2.0)
    finally:
        try:
            os.kill(pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        os.waitpid(pid, 0)
    return buf.decode("utf-8", "replace")


def test_mavproxy(fc_pair, tmp_path):
    # a waypoint file as MAVProxy / QGC write it (QGC WPL 110), near the fc's home position
    (tmp_path / "plain.txt").write_text(
        "QGC WPL 110\n"
        "0\t1\t3\t22\t0\t0\t0\t0\t0\t0\t3.000000\t1\n"
        "1\t0\t3\t16\t0\t0\t0\t0\t47.3977800\t8.5455940\t3.000000\t1\n"
        "2\t0\t3\t16\t0\t0\t0\t0\t47.3977800\t8.5456500\t3.000000\t1\n"
        "3\t0\t3\t21\t0\t0\t0\t0\t0\t0\t0\t1\n")
    out = _mavproxy(f"udpin:127.0.0.1:{fc_pair}", ["param show Z_K1", "param set Z_K1 13",
                                                   "param show Z_K1", "wp load plain.txt", "wp list"],
                    str(tmp_path), wait=15.0)
    assert "Detected vehicle 1:1" in out or "online system 1" in out, out[-3000:]
    assert "Received" in out and "parameters" in out, out[-3000:]
    assert "Z_K1" in out and "13.0" in out, out[-3000:]
    assert "Mission accepted" in out or "ACCEPTED" in out, out[-3000:]
    assert "LOITER" in out          # HOLD shows under ArduCopter's name for mode 5


def test_gcs_against_mavsdk_server_components():
    port = free_udp_port()
    c = Client(f"udpin:127.0.0.1:{port}")
    ap = subprocess.Popen([sys.executable, os.path.join(HERE, "mavsdk_autopilot.py"),
                           f"udpout://127.0.0.1:{port}", "40"], stdout=subprocess.PIPE, text=True)
    try:
        c.wait_heartbeat(timeout=20)
        c.capabilities()
        params = c.fetch_params(timeout=15)
        assert params["TEST_F"] == 1.5 and params["TEST_I"] == 3
        assert c.set_param("TEST_F", 2.5) == 2.5
        assert c.set_param("TEST_I", 7) == 7
        from fc.mission import Item
        from gcs.client import mavlink as R
        F = R.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
        items = [Item(0, F, R.MAV_CMD_NAV_TAKEOFF, 1, 1, 0, 0, 0, 0, 0, 0, 5.0),
                 Item(1, F, R.MAV_CMD_NAV_WAYPOINT, 0, 1, 0, 0, 0, 0, 473977420, 85455940, 5.0),
                 Item(2, F, R.MAV_CMD_NAV_LAND, 0, 1, 0, 0, 0, 0, 0, 0, 0.0)]
        c.upload_mission(items)
    finally:
        time.sleep(1.0)
        ap.send_signal(signal.SIGTERM)
        try:
            out, _ = ap.communicate(timeout=10)
        except subprocess.TimeoutExpired:
            ap.kill()
            out, _ = ap.communicate()
        c.close()
    events = [json.loads(l) for l in out.splitlines() if l.startswith("{")]
    assert {"event": "param", "name": "TEST_F", "value": 2.5} in events, events
    assert {"event": "param", "name": "TEST_I", "value": 7} in events, events
    m = [e for e in events if e["event"] == "mission"]
    assert m and m[-1]["count"] == 3 and m[-1]["commands"] == [22, 16, 21], events
