"""Real ground-station clients from PyPI against our fc, and our gcs against an autopilot that
is not ours (MAVSDK's server components)."""
import json
import os
import pty
import re
import select
import shutil
import signal
import subprocess
import sys
import time

import pytest

from e2e_helpers import ROOT
from gcs.link.client import Client
from gcs.link.launcher import Pair, free_udp_port

pytestmark = [pytest.mark.process, pytest.mark.realtime]   # starts real processes (tests/conftest.py)

HERE = os.path.join(ROOT, "tests", "clients")


@pytest.fixture()
def fc_pair():
    # the GCS link goes to a port the client under test will listen on
    pair = Pair(realtime=True, link_timeout=5, sitl_args=("--no-wind",)).start()
    yield pair.gcs_port
    pair.stop()


def test_mavsdk_python_4(fc_pair):
    p = subprocess.run([sys.executable, os.path.join(HERE, "mavsdk_gcs.py"), f"udpin://127.0.0.1:{fc_pair}"],
                       capture_output=True, text=True, timeout=700)
    lines = [l for l in p.stdout.splitlines() if l.startswith("{")]
    assert lines, p.stdout[-2000:] + p.stderr[-2000:]
    r = json.loads(lines[-1])
    assert "error" not in r, r
    assert r["connected"]
    from fc.param_table import INT32, PARAMS
    assert r["int_params"] == sum(p.type == INT32 for p in PARAMS) and r["float_params"] >= 60   # bytewise ints understood
    assert r["Z_K1"] == 12.0 and r["CTRL_TYPE"] == 1
    assert r["position_ned"] == pytest.approx([2.0, -3.0, 0.0], abs=1e-3)
    assert r["attitude_samples"] == 3 and r["landed_state"] == 1      # ON_GROUND
    assert r["mission_round_trip"]
    assert r["armed_after_arm"] is True and r["armed_after_disarm"] is False


def _mavproxy(master, commands, cwd, wait=8.0, each=3.0):
    """MAVProxy on a terminal: commands typed one by one, each given `each` seconds, or
    (command, regex, timeout): typed once the previous step's regex has appeared, and waited
    for until its own regex appears in what MAVProxy prints after it (AssertionError if not)."""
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
    def pump_until(pattern, dt):
        start = len(buf)
        end = time.monotonic() + dt
        while time.monotonic() < end:
            pump(0.2)
            if re.search(pattern, buf[start:].decode("utf-8", "replace")):
                return
        raise AssertionError(f"MAVProxy: no {pattern!r} within {dt} s:\n"
                             + buf[-3000:].decode("utf-8", "replace"))
    try:
        pump(wait)
        for c in commands:
            if isinstance(c, tuple):
                c, pattern, dt = c
                os.write(fd, (c + "\n").encode())
                pump_until(pattern, dt)
            else:
                os.write(fd, (c + "\n").encode())
                pump(each)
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


def _examples(flow, port):
    """MAVSDK's example flow against the autopilot on port (ours: the client listens), or on a
    URL: (its JSON, its steps by name, its log)."""
    url = port if isinstance(port, str) else f"udpin://127.0.0.1:{port}"
    p = subprocess.run([sys.executable, os.path.join(HERE, "mavsdk_examples.py"), url,
                        flow], capture_output=True, text=True, timeout=700)
    lines = [l for l in p.stdout.splitlines() if l.startswith("{")]
    assert lines, p.stdout[-2000:] + p.stderr[-2000:]
    r = json.loads(lines[-1])
    assert "error" not in r, (r, p.stderr[-3000:])
    assert r["autopilot_type"] == "PX4"
    return r, {s["step"]: s for s in r["steps"]}, p.stderr


def test_mavsdk_mission_example(fc_pair):
    """MAVSDK's mission example: upload, arm, start, pause at item 2, continue, follow the progress
    to finished, RTL to landed and disarmed."""
    r, steps, log = _examples("mission", fc_pair)
    assert "camera / gimbal" in log                     # the payload items: accepted, skipped, said
    assert r["progress"][-1] == [6, 6] and steps["finished"]["progress"] == 6
    assert [c for c, _ in r["progress"]] == sorted(c for c, _ in r["progress"])     # never backwards
    modes = r["flight_modes"]
    # the mode before the mission starts (HOLD) is seen too when the subscription is quick enough
    assert "MISSION" in modes, modes
    assert modes[modes.index("MISSION"):][:4] == ["MISSION", "HOLD", "MISSION", "RETURN_TO_LAUNCH"], modes
    assert steps["disarmed"]["landed_state"] == "ON_GROUND"
    assert 4.9 < r["max_rel_alt"] < 5.3                 # the mission's 5 m, climbed to first


def test_mavsdk_takeoff_and_land_example(fc_pair):
    """Takeoff and land with MAVSDK's Action plugin: the takeoff altitude set and read back (PX4's
    MIS_TAKEOFF_ALT), the RTL altitude read, takeoff, goto (DO_REPOSITION), hold, land."""
    r, steps, _ = _examples("takeoff_and_land", fc_pair)
    assert steps["altitudes"]["takeoff"] == 4.0 and steps["altitudes"]["rtl"] == 1.0
    assert steps["flying"]["rel_alt"] == pytest.approx(4.0, abs=0.05)
    assert steps["at_goto"]["ned"] == pytest.approx([5.0, -3.0, -4.0], abs=0.05)   # 3 m north of (2, -3)
    assert steps["disarmed"]["in_air"] is False
    assert r["flight_modes"][:2] == ["TAKEOFF", "HOLD"] and "LAND" in r["flight_modes"]


def test_mavsdk_offboard_position_ned_example(fc_pair):
    """MAVSDK's offboard position NED example: start, four setpoints (with yaw), stop (HOLD), land."""
    r, steps, _ = _examples("offboard", fc_pair)
    assert steps["offboard"]["active"] is True and steps["stopped"]["active"] is False
    pos = steps["positions"]
    for name, want in {"up": [0, 0, -5, 0], "north": [5, 0, -5, 90], "east": [5, 10, -5, 90],
                       "low": [0, 10, -1, 180]}.items():
        assert pos[name][:3] == pytest.approx(want[:3], abs=0.05), (name, pos[name])
        assert abs((pos[name][3] - want[3] + 180) % 360 - 180) < 1.0, (name, pos[name])   # yaw, deg
    assert r["flight_modes"][:3] == ["OFFBOARD", "HOLD", "LAND"], r["flight_modes"]


def test_mavproxy_flight(fc_pair, tmp_path):
    """A flight typed into MAVProxy (its PX4 mode names on the prompt): arm, a takeoff height as
    PX4 reads it (AMSL; a relative one is refused with the reason), a mission, RTL to landed and
    disarmed. Modes are asked with `long DO_SET_MODE 1 main sub`: MAVProxy 1.8.75's `mode NAME`
    cannot set a PX4 mode (it hands pymavlink's (base, main, sub) tuple on as one number)."""
    (tmp_path / "square.txt").write_text(
        "QGC WPL 110\n"
        "0\t1\t3\t16\t0\t0\t0\t0\t47.3977800\t8.5455940\t3.000000\t1\n"
        "1\t0\t3\t16\t0\t0\t0\t0\t47.3977800\t8.5456500\t3.000000\t1\n"
        "2\t0\t3\t16\t0\t0\t0\t0\t47.3978200\t8.5456500\t4.000000\t1\n")
    out = _mavproxy(f"udpin:127.0.0.1:{fc_pair}", [
        ("param fetch", r"Received \d+ parameters", 30),
        ("param set MIS_TAKEOFF_ALT 3", r"MIS_TAKEOFF_ALT", 10),
        ("arm throttle", r"ARMED", 10),
        ("takeoff 3", r"NAV_TAKEOFF: DENIED", 10),
        ("takeoff 491", r"Takeoff complete: HOLD[\s\S]*LOITER>", 30),
        ("wp load square.txt", r"MISSION_ACK: TYPE_MISSION: ACCEPTED", 15),
        ("long DO_SET_MODE 1 4 4", r"Mission complete: holding the last waypoint", 60),
        ("long NAV_RETURN_TO_LAUNCH", r"RTL>[\s\S]*Landed: disarmed[\s\S]*DISARMED", 90),
    ], str(tmp_path), wait=10.0)
    assert "Takeoff refused: 3.0 m AMSL is -485.0 m from home (488.0 m AMSL)" in out
    assert "MISSION>" in out and "waypoint 2" in out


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
        from fc.mission_encoding import Item
        from gcs.link.client import mavlink as R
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
