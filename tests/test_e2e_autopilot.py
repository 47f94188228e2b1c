"""fc as a standard autopilot: services, modes, plain missions, offboard, persistence."""
import math
import os
import subprocess
import sys
import time

import pytest

from e2e_helpers import env, start_pair as _start, stop_pair
from gcs.link.client import Client, GcsError, mavlink
from gcs.link.launcher import free_udp_port
from fc.mission_encoding import Item
from fc.modes import HOLD, MISSION, OFFBOARD

pytestmark = pytest.mark.process   # starts real processes (tests/conftest.py)

R = mavlink


def start_pair(storage):
    return _start(storage, sitl_args=("--no-wind",))


@pytest.fixture()
def pair(tmp_path):
    c, pair = start_pair(tmp_path / "params.json")
    yield c, pair.fc, pair.sitl, pair.gcs_port, tmp_path
    stop_pair(c, pair)


def wait_for(c, pred, types, timeout=60.0):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        m = c.recv(types, timeout=1.0)
        if m is not None and pred(m):
            return m
    raise AssertionError(f"timed out waiting for {types}")


def test_services(pair):
    c, *_ = pair
    c.command(R.MAV_CMD_REQUEST_MESSAGE, R.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
    av = c.recv(["AUTOPILOT_VERSION"], timeout=3)
    for bit in (R.MAV_PROTOCOL_CAPABILITY_MISSION_INT, R.MAV_PROTOCOL_CAPABILITY_COMMAND_INT,
                R.MAV_PROTOCOL_CAPABILITY_MAVLINK2, R.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE,
                R.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED):
        assert av.capabilities & bit
    assert not av.capabilities & R.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST
    c.command(R.MAV_CMD_REQUEST_PROTOCOL_VERSION)
    pv = c.recv(["PROTOCOL_VERSION"], timeout=3)
    assert (pv.version, pv.min_version, pv.max_version) == (200, 100, 200)
    for t in ("SYS_STATUS", "SYSTEM_TIME", "EXTENDED_SYS_STATE", "GLOBAL_POSITION_INT"):
        assert c.recv([t], timeout=5) is not None, t
    c.conn.mav.timesync_send(0, 123456789)
    ts = c.recv(["TIMESYNC"], timeout=3, cond=lambda m: m.ts1 == 123456789)
    assert ts.tc1 > 0
    c.command(R.MAV_CMD_REQUEST_MESSAGE, R.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN)
    o = c.recv(["GPS_GLOBAL_ORIGIN"], timeout=3)
    assert o.latitude == 473977420


def test_message_interval(pair):
    c, *_ = pair
    c.command(R.MAV_CMD_SET_MESSAGE_INTERVAL, R.MAVLINK_MSG_ID_ATTITUDE, 200_000)
    a = c.recv(["ATTITUDE"], timeout=3)
    b = c.recv(["ATTITUDE"], timeout=3, cond=lambda m: m.time_boot_ms > a.time_boot_ms)
    b = c.recv(["ATTITUDE"], timeout=3, cond=lambda m: m.time_boot_ms > b.time_boot_ms)
    c2 = c.recv(["ATTITUDE"], timeout=3, cond=lambda m: m.time_boot_ms > b.time_boot_ms)
    assert c2.time_boot_ms - b.time_boot_ms == 200      # simulation time
    c.command(R.MAV_CMD_SET_MESSAGE_INTERVAL, R.MAVLINK_MSG_ID_ATTITUDE, -1)
    c.recv(["ATTITUDE"], timeout=0.5)
    while c.recv(["ATTITUDE"], timeout=0.3) is not None:
        pass
    assert c.recv(["ATTITUDE"], timeout=1.0) is None
    m = c.command(R.MAV_CMD_SET_MESSAGE_INTERVAL, 9999, 1000, check=False)
    assert m.result == R.MAV_RESULT_UNSUPPORTED


def test_parameters_persist_across_a_restart(tmp_path):
    store = tmp_path / "p.json"
    c, pair = start_pair(store)
    try:
        assert c.set_param("Z_K1", 12.5) == 12.5
        assert c.set_param("CTRL_TYPE", 2) == 2
    finally:
        stop_pair(c, pair)
    c, pair = start_pair(store)
    try:
        p = c.fetch_params()
        assert p["Z_K1"] == 12.5 and p["CTRL_TYPE"] == 2
        c.command(R.MAV_CMD_PREFLIGHT_STORAGE, 2)          # reset to defaults
        p = c.fetch_params()
        assert p["CTRL_TYPE"] == 0 and abs(p["Z_K1"] - 11.0762) < 1e-5
    finally:
        stop_pair(c, pair)


def test_gcs_params_save_and_load(pair):
    c, fc, sitl, g, tmp = pair
    c.close()     # free the port for the gcs command
    f = tmp / "saved.params"
    p = subprocess.run([sys.executable, "-m", "gcs", "params", "save", str(f), "--connect",
                        f"udpin:127.0.0.1:{g}"], capture_output=True, text=True, env=env(), timeout=60)
    assert p.returncode == 0, p.stderr
    lines = [l.split("\t") for l in f.read_text().splitlines() if not l.startswith("#")]
    assert len(lines) > 60 and all(len(l) == 5 for l in lines)
    mp = tmp / "mavproxy.parm"
    mp.write_text("# MAVProxy style\nZ_K1 13.25\nCTRL_TYPE 1\nNOT_A_PARAM 3\n")
    p = subprocess.run([sys.executable, "-m", "gcs", "params", "load", str(mp), "--connect",
                        f"udpin:127.0.0.1:{g}"], capture_output=True, text=True, env=env(), timeout=60)
    assert p.returncode == 1 and "NOT_A_PARAM" in p.stderr and "2 of 3" in p.stdout
    p = subprocess.run([sys.executable, "-m", "gcs", "params", "load", str(f), "--connect",
                        f"udpin:127.0.0.1:{g}"], capture_output=True, text=True, env=env(), timeout=60)
    assert p.returncode == 0, p.stderr
    assert "changed" in p.stdout


def test_gcs_params_upload_verifies_the_gains_first(pair):
    """`gcs params upload GAINS.yaml`: certified gains go up; uncertified ones are refused with the
    reason and nothing changes, unless --force; then the FC itself refuses to arm."""
    c, fc, sitl, g, tmp = pair
    c.close()
    url = f"udpin:127.0.0.1:{g}"

    def gcs(*args):
        return subprocess.run([sys.executable, "-m", "gcs", "params", *args, "--connect", url],
                              capture_output=True, text=True, env=env(), timeout=60)

    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    p = gcs("upload", os.path.join(root, "configs", "gains", "table2.yaml"))
    assert p.returncode == 0, p.stderr
    assert "k = (11.0762, 7.9104) certified, margin t / eps = 0.245" in p.stdout
    bad = tmp / "slow.yaml"
    bad.write_text("k:\n  theta: [1.0, 0.1]\n")
    p = gcs("upload", str(bad))
    assert p.returncode == 1 and "nothing uploaded" in p.stderr and "theta" in p.stderr, p.stderr
    assert "decays at 0.05 /s" in p.stderr
    p = gcs("upload", str(bad), "--alpha", "0.02")     # certified at a slower decay rate
    assert p.returncode == 0, p.stderr
    p = gcs("load", str(tmp / "nothing.params"))
    assert p.returncode == 2
    mp = tmp / "slow.params"
    mp.write_text("THE_K1 1.0\nTHE_K2 0.1\nPHI_K1 0.5\n")
    p = gcs("load", str(mp))
    assert p.returncode == 1 and "nothing uploaded" in p.stderr and "phi" in p.stderr
    p = gcs("upload", str(bad), "--force")
    assert p.returncode == 0 and "--force" in p.stderr
    from gcs.link.client import Client
    c2 = Client(url)
    try:
        c2.wait_heartbeat(timeout=10)
        assert c2.fetch_params()["THE_K1"] == 1.0
        m = c2.command(R.MAV_CMD_COMPONENT_ARM_DISARM, 1, check=False)
        assert m.result == R.MAV_RESULT_DENIED
        said = " ".join(c2.texts)
        assert "Arming denied: Preflight Fail" in said and "theta" in said, said
    finally:
        c2.close()
    for args in (("upload", str(tmp / "none.yaml")), ("upload", str(bad), "--alpha", "-1")):
        p = gcs(*args)
        assert p.returncode == 2 and "Traceback" not in p.stderr


def _armed(m):
    return bool(m.base_mode & R.MAV_MODE_FLAG_SAFETY_ARMED)


def test_takeoff_hold_and_land(pair):
    c, *_ = pair
    c.arm(True)
    c.command(R.MAV_CMD_NAV_TAKEOFF, p7=float("nan"))
    wait_for(c, lambda m: m.custom_mode == HOLD and _armed(m), ["HEARTBEAT"], timeout=60)  # HOLD after
    # settles at MIS_TAKEOFF_ALT = 2.5 m and holds there
    wait_for(c, lambda m: abs(m.z + 2.5) < 0.03 and abs(m.vz) < 0.05, ["LOCAL_POSITION_NED"], timeout=30)
    c.command(R.MAV_CMD_NAV_LAND)
    wait_for(c, lambda m: not _armed(m), ["HEARTBEAT"], timeout=90)
    lp = c.recv(["LOCAL_POSITION_NED"], timeout=3)
    assert abs(lp.z) < 1e-3


def test_plain_waypoint_mission_in_global_frames(pair):
    """A mission as QGroundControl makes it: takeoff, two waypoints, land; relative altitudes."""
    c, *_ = pair
    lat0, lon0 = 473977420, 85455940
    F = R.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
    items = [Item(0, F, R.MAV_CMD_NAV_TAKEOFF, 1, 1, 0, 0, 0, float("nan"), 0, 0, 3.0),
             Item(1, F, R.MAV_CMD_NAV_WAYPOINT, 0, 1, 0, 0, 0, float("nan"), lat0 + 300, lon0, 3.0),
             Item(2, R.MAV_FRAME_MISSION, R.MAV_CMD_DO_CHANGE_SPEED, 0, 1, 1, 3.0, -1, 0, 0, 0, 0),
             Item(3, F, R.MAV_CMD_NAV_WAYPOINT, 0, 1, 1.0, 0, 0, float("nan"), lat0 + 300, lon0 + 400, 4.0),
             Item(4, F, R.MAV_CMD_NAV_LAND, 0, 1, 0, 0, 0, float("nan"), 0, 0, 0.0)]
    c.upload_mission(items)
    c.set_mode(MISSION)
    c.arm(True)
    reached = set()
    north_max = 0.0
    end = time.monotonic() + 120
    while time.monotonic() < end:
        m = c.recv(["MISSION_ITEM_REACHED", "HEARTBEAT", "LOCAL_POSITION_NED"], timeout=1)
        if m is None:
            continue
        if m.get_type() == "MISSION_ITEM_REACHED":
            reached.add(m.seq)
        elif m.get_type() == "LOCAL_POSITION_NED":
            north_max = max(north_max, m.x)
        elif not _armed(m) and reached:
            break
    assert {0, 1, 3, 4} <= reached
    assert north_max == pytest.approx(300e-7 * math.pi / 180 * 6378137, abs=0.1)   # 3.34 m
    lp = c.recv(["LOCAL_POSITION_NED"], timeout=3)
    assert lp.y == pytest.approx(400e-7 * math.pi / 180 * 6378137 * math.cos(math.radians(47.397742)), abs=0.1)


def test_bad_plain_missions_refused(pair):
    c, *_ = pair
    F = R.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
    with pytest.raises(GcsError, match="MAV_MISSION_UNSUPPORTED"):
        c.upload_mission([Item(0, F, R.MAV_CMD_NAV_VTOL_TAKEOFF, 1, 1, 0, 0, 0, 0, 0, 0, 3.0)])
    with pytest.raises(GcsError, match="MAV_MISSION_UNSUPPORTED_FRAME"):
        c.upload_mission([Item(0, R.MAV_FRAME_BODY_FRD, R.MAV_CMD_NAV_WAYPOINT, 1, 1, 0, 0, 0, 0, 0, 0, 3.0)])


def test_offboard_and_its_loss_failsafe(pair):
    c, *_ = pair
    ts, tc = c.target
    mask_pos = 0b110111111000       # position only (velocity, acceleration, yaw, yaw rate ignored)

    def sp(n, e, d):
        c.conn.mav.set_position_target_local_ned_send(0, ts, tc, R.MAV_FRAME_LOCAL_NED, mask_pos,
                                                      n, e, d, 0, 0, 0, 0, 0, 0, 0, 0)
    with pytest.raises(GcsError, match="DENIED"):
        c.set_mode(OFFBOARD)           # no setpoints yet
    for _ in range(5):
        sp(2.0, -3.0, -2.0)
        time.sleep(0.05)
    c.set_mode(OFFBOARD)
    c.arm(True)
    end = time.monotonic() + 60
    lp = None
    while time.monotonic() < end:
        sp(2.0, -3.0, -2.0)
        lp = c.recv(["LOCAL_POSITION_NED"], timeout=0.1)
        if lp is not None and abs(lp.z + 2.0) < 0.02 and lp.time_boot_ms > 8000:
            break
    assert lp is not None and abs(lp.z + 2.0) < 0.02
    # stop streaming: after OFB_LOSS_T of simulation time the FC falls back to HOLD
    hb = wait_for(c, lambda m: m.custom_mode == HOLD, ["HEARTBEAT"], timeout=30)
    assert _armed(hb)
    assert any("lost" in t for t in c.texts)


def test_command_int_and_set_current(pair):
    c, *_ = pair
    ts, tc = c.target
    c.conn.mav.command_int_send(ts, tc, 0, R.MAV_CMD_COMPONENT_ARM_DISARM, 0, 0, 1, 0, 0, 0, 0, 0, 0)
    ack = c.recv(["COMMAND_ACK"], timeout=3)
    assert ack.result == R.MAV_RESULT_ACCEPTED and ack.target_system == 255
    c.arm(False)
    F = R.MAV_FRAME_LOCAL_NED
    items = [Item(i, F, R.MAV_CMD_NAV_WAYPOINT, 0, 1, 0, 0, 0, 0, i * 10000, 0, -2.0) for i in range(3)]
    c.upload_mission(items)
    c.conn.mav.mission_set_current_send(ts, tc, 2)
    m = c.recv(["MISSION_CURRENT"], timeout=3, cond=lambda m: m.seq == 2)
    assert m is not None


def test_far_away_waypoints_refused(pair):
    c, *_ = pair
    F = R.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
    with pytest.raises(GcsError, match="MAV_MISSION_INVALID_PARAM5_X"):   # Canberra, seen from Zurich
        c.upload_mission([Item(0, F, R.MAV_CMD_NAV_WAYPOINT, 1, 1, 0, 0, 0, 0, -353632620, 1491652370, 10.0)])
    assert any("km from home" in t for t in c.texts)


def test_gcs_launch_runs_a_pair_and_stops_it(tmp_path):
    import signal
    g, h = free_udp_port(), free_udp_port()
    c = Client(f"udpin:127.0.0.1:{g}")
    p = subprocess.Popen([sys.executable, "-m", "gcs", "launch", "--gcs",              # real time by default
                          f"udpout:127.0.0.1:{g}", "--hil-port", str(h), "--storage",
                          str(tmp_path / "p.json")], env=env(), stdout=subprocess.PIPE,
                         stderr=subprocess.STDOUT, text=True)
    try:
        c.wait_heartbeat(timeout=20)
        a = c.recv(["LOCAL_POSITION_NED"], timeout=10, cond=lambda m: m.time_boot_ms >= 500)
        t_a = time.monotonic()
        b = c.recv(["LOCAL_POSITION_NED"], timeout=10, cond=lambda m: m.time_boot_ms >= a.time_boot_ms + 2000)
        wall = time.monotonic() - t_a
        assert a is not None and b is not None
        # 2 s of simulation took about 2 s of wall time: real time (behind it on a loaded machine,
        # and ahead of it while catching up after: 0.89 s seen on a busy one), not the
        # lockstep's 0.1 s (4.2 s seen in a loaded CI run)
        assert 0.5 < wall < 8.0, wall
    finally:
        p.send_signal(signal.SIGINT)
        out, _ = p.communicate(timeout=90)      # (bounded: stopping both may be slow on a loaded machine)
        c.close()
    assert p.returncode == 130          # interrupted, as every command
    assert "Ctrl-C stops both" in out and "gcs launch: stopped" in out
    assert "fcu: stopped" in out and "sitl: stopped" in out
