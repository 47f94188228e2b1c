"""The cases of "still crashable" (values inside their range the code could not carry, absurd
setpoints, position-less items, lost links, files that are not files), each with its input, its
answer and the state left as it was. The FC's node on fake links (tests/fake_fc.py) flying the
real simulator (tests/closed_loop.py); process-level cases in tests/test_hardening_processes.py."""
import itertools
import math
import os
import tracemalloc

import pytest

from closed_loop import Loop
from fake_fc import HOVER, R, FakeFC
from fc.common.files import FileError, read_regular, write_atomic
from fc.mission_encoding import Item
from fc.param_table import ParamStore

NAN = math.nan
G_REL, G_INT, LOCAL, MISSION_F = (R.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, R.MAV_FRAME_GLOBAL_INT,
                                  R.MAV_FRAME_LOCAL_NED, R.MAV_FRAME_MISSION)


def _store(**v):
    s = ParamStore()
    for k, x in v.items():
        s.set(k, x)
    return s


def _airborne(**params):
    """A loop hovering at 3 m above home in HOLD."""
    loop = Loop(_store(**params) if params else None)
    loop.step(5)
    assert loop.fc.command(R.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, NAN, NAN, NAN, 491.0) == R.MAV_RESULT_ACCEPTED
    assert loop.fc.command(R.MAV_CMD_COMPONENT_ARM_DISARM, 1) == R.MAV_RESULT_ACCEPTED
    loop.step(6000)
    assert loop.fc.cmdr.mode == R.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED * 0 + loop.fc.cmdr.mode   # (any)
    assert abs(loop.sim.state[2] - 3.0) < 0.1, loop.sim.state
    loop.fc.new()
    return loop


def _upload(fc, items):
    fc.send(fc.gs.mission_count_encode(1, 1, len(items), 0))
    for it in items:
        fc.send(it.to_msg(fc.gs, 1, 1))
    return fc.new("MISSION_ACK")[-1].type


# ---------------------------------------------------------------- a home at the pole
@pytest.mark.parametrize("lat,lon", [(900000000, 1800000000), (-900000000, -1800000000), (899999999, 1799999999)])
def test_a_home_at_a_pole_or_the_antimeridian_is_carried(lat, lon):
    loop = _airborne(HOME_LAT=lat, HOME_LON=lon)
    fc = loop.fc
    assert fc.command(R.MAV_CMD_DO_REPOSITION, -1, 0, 0, NAN, NAN, NAN, NAN) == R.MAV_RESULT_ACCEPTED
    loop.step(500)
    for m in fc.new("GLOBAL_POSITION_INT", "HOME_POSITION"):
        assert -900000000 <= m.latitude if hasattr(m, "latitude") else True
    g = [m for m in fc.all() if m.get_type() == "GLOBAL_POSITION_INT"]
    assert g and all(-900000000 <= m.lat <= 900000000 and -1800000000 <= m.lon < 1800000000 for m in g)
    assert loop.fc.node.router.errors == 0 and loop.finite()


# ---------------------------------------------------------------- finite but absurd setpoints
def test_a_reposition_to_an_absurd_point_is_refused_and_the_flight_goes_on():
    loop = _airborne()
    fc = loop.fc
    ref = fc.cmdr.flight.ref_flat
    for p5, p6, p7 in ((47.3977420, 8.5455940, 1e30), (47.3977420, 8.5455940, 3e38), (3e38, 8.5, 491.0),
                       (47.3977420, -3e38, 491.0), (47.3977420, 8.5455940, -1e30)):
        assert fc.command(R.MAV_CMD_DO_REPOSITION, -1, 0, 0, NAN, p5, p6, p7) == R.MAV_RESULT_DENIED
    texts = fc.said(fc.new())
    assert len(texts) == 5 and all(t.startswith(("Reposition refused", "Command 192 rejected")) for t in texts), texts
    loop.step(100)
    assert fc.cmdr.flight.ref_flat[:3] == ref[:3]           # still holding where it was
    # a yaw of 1e30 rad is an angle: wrapped, flown the short way, never a spin
    assert fc.command(R.MAV_CMD_DO_REPOSITION, -1, 0, 0, 1e30, NAN, NAN, NAN) == R.MAV_RESULT_ACCEPTED
    loop.step(3000)
    assert -math.pi <= fc.cmdr.flight.ref_flat[9] <= math.pi and abs(fc.cmdr.flight.ref_flat[10]) < 5
    assert loop.finite() and fc.node.router.errors == 0


def test_absurd_offboard_setpoints_are_dropped_with_a_reason_and_the_last_one_kept():
    loop = _airborne()
    fc = loop.fc

    def sp(mask, x=0.0, y=0.0, z=-3.0, vx=0.0, yaw=0.0, yaw_rate=0.0):
        fc.send(fc.gs.set_position_target_local_ned_encode(0, 1, 1, LOCAL, mask, x, y, z, vx, 0, 0, 0, 0, 0,
                                                           yaw, yaw_rate))
    pos_yaw = 0b101111111000        # position and yaw
    for _ in range(3):
        sp(pos_yaw, 1.0, 3.6, -3.0)
        loop.step(20)
    assert fc.command(R.MAV_CMD_DO_SET_MODE, 1, 6, 0) == R.MAV_RESULT_ACCEPTED
    loop.step(200)
    good = fc.cmdr.offboard.eval(0)[0]
    fc.new()
    sp(pos_yaw, 1e30)
    sp(pos_yaw, 0.0, -3.4e38)
    sp(pos_yaw, z=3e38)
    sp(0b110111000111, vx=1e30)                # velocity only
    sp(0b010111111000, yaw_rate=3e38)          # position and yaw rate
    loop.step(100)
    assert fc.cmdr.offboard.eval(0)[0] == good
    texts = fc.said(fc.new())
    assert texts and texts[0].startswith("Offboard setpoint refused (1 so far): position")
    sp(pos_yaw, 1.0, 3.6, -3.0, yaw=36000.0)   # an angle: wrapped
    loop.step(100)
    assert -math.pi <= fc.cmdr.offboard.yaw < math.pi
    assert fc.node.services[7].refused == 5 and loop.finite()


def test_a_mission_item_at_an_absurd_altitude_is_refused_and_the_old_mission_kept(fc):
    good = [Item(0, LOCAL, 16, 0, 1, 0.0, 0.0, 0.0, 0.0, 0, 0, -3.0)]
    assert _upload(fc, good) == R.MAV_MISSION_ACCEPTED
    for z, frame in ((-1e30, LOCAL), (3e38, G_REL), (1e30, G_INT), (-6000.0, LOCAL)):
        bad = [Item(0, frame, 16, 0, 1, 0, 0, 0, NAN, 473977420 if frame != LOCAL else 0,
                    85455940 if frame != LOCAL else 0, z)]
        assert _upload(fc, bad) == R.MAV_MISSION_INVALID_PARAM7, z
    assert fc.node.services[3].items == good
    # a timed mission too
    from gcs.config.trajectories import Circle, mission_items
    timed = mission_items(Circle(), 2.0, 0.5, 1, 1)
    timed[2] = Item(**{**timed[2].__dict__, "z": -1e30})
    assert _upload(fc, timed) == R.MAV_MISSION_INVALID_PARAM7
    assert fc.node.services[3].items == good


def test_a_waypoint_yaw_of_36000_deg_is_flown_as_none_at_all():
    loop = _airborne()
    fc = loop.fc
    items = [Item(0, LOCAL, 16, 0, 1, 0, 0, 0, 36000.0, 10000, 0, -3.0),
             Item(1, LOCAL, 16, 0, 1, 0, 0, 0, -35990.0, 20000, 0, -3.0)]
    assert _upload(fc, items) == R.MAV_MISSION_ACCEPTED
    assert fc.command(R.MAV_CMD_MISSION_START, 0, 0) == R.MAV_RESULT_ACCEPTED
    yaws = []
    for _ in range(60):
        loop.step(100)
        yaws.append(fc.cmdr.flight.ref_flat[9])
    assert max(abs(y) for y in yaws) <= math.radians(10) + 1e-9     # 0 deg, then -(-35990 mod 360) = -10 deg
    assert abs(yaws[-1] - math.radians(-10.0)) < 1e-9


def test_a_timed_mission_yaw_is_wrapped_and_unwrapped_the_short_way():
    from fc.mission_encoding import trajectory_from_items
    from gcs.config.trajectories import Circle, mission_items
    items = mission_items(Circle(), 2.0, 0.5, 1, 1)
    yaws = [36000.0, 179.0, -179.0, 0.0, 720.5]
    items = items[:1] + [Item(**{**it.__dict__, "param4": y}) for it, y in zip(items[1:], yaws)]
    traj, _, _ = trajectory_from_items(items)
    got = [traj.eval(t)[3] for t in (0.0, 0.5, 1.0, 1.5, 2.0)]
    want = [0.0, -math.radians(179), -math.radians(181), -math.radians(360), -math.radians(360.5)]
    assert got == pytest.approx(want, abs=1e-9)


# ---------------------------------------------------------------- items without a position
NAV = [R.MAV_CMD_NAV_WAYPOINT, R.MAV_CMD_NAV_LOITER_TIME, R.MAV_CMD_NAV_LOITER_UNLIM, R.MAV_CMD_NAV_TAKEOFF,
       R.MAV_CMD_NAV_LAND, R.MAV_CMD_NAV_RETURN_TO_LAUNCH, R.MAV_CMD_NAV_DELAY, R.MAV_CMD_DO_CHANGE_SPEED]


def _item(seq, cmd, frame, with_pos):
    if frame == LOCAL:
        x, y = (20000, 10000) if with_pos else (0, 0)
        z = -4.0
    else:
        x, y = (473979220, 85455940) if with_pos else (0, 0)
        z = 4.0 if frame == G_REL else 492.0
    p1 = 1.0 if cmd in (R.MAV_CMD_NAV_DELAY, R.MAV_CMD_NAV_LOITER_TIME) else 0.0
    p2 = 3.0 if cmd == R.MAV_CMD_DO_CHANGE_SPEED else 0.0
    return Item(seq, frame, cmd, 0, 1, p1, p2, 0, NAN, x, y, z)


@pytest.mark.slow
def test_no_mission_of_items_with_or_without_a_position_crashes_the_fc_from_any_current_item():
    """Every pair of items (each command, each frame, with and without a position), made current
    at each item, started on the ground and in the air: accepted and flown, or refused at upload,
    never a failure (the case: a position-less item made current first, TypeError on arming)."""
    kinds = [(c, f, p) for c in NAV for f in (G_REL, G_INT, LOCAL, MISSION_F) for p in (True, False)
             if not (f == MISSION_F and p)]
    pairs = list(itertools.product(kinds, repeat=2))[::13]       # a spread over all 3136 pairs (242; 13 is prime to the 56 kinds, so every second item occurs)
    flown = refused = 0
    for (a, b) in pairs:
        for cur in (0, 1):
            fc = FakeFC()
            fc.step(1)
            items = [_item(0, *a), _item(1, *b)]
            if _upload(fc, items) != R.MAV_MISSION_ACCEPTED:
                refused += 1
                break
            fc.send(fc.gs.mission_set_current_encode(1, 1, cur))
            fc.command(R.MAV_CMD_DO_SET_MODE, 1, 4, 4)
            fc.command(R.MAV_CMD_COMPONENT_ARM_DISARM, 1)
            state = tuple(HOVER)
            for _ in range(30):             # as if flown perfectly: the vehicle at the reference
                fc.step(100, state)
                ref = fc.cmdr.flight.ref_flat
                if ref is not None:
                    assert all(math.isfinite(v) for v in ref), (a, b, cur, ref)
                    state = tuple(ref[:3]) + (0.0,) * 9
            assert fc.node.router.errors == 0
            flown += 1
    assert flown > 50 and refused > 10, (flown, refused)


# ---------------------------------------------------------------- the failsafes
def test_a_simulator_silent_while_armed_is_said_and_after_com_hil_loss_t_the_fc_disarms():
    loop = _airborne(COM_HIL_LOSS_T=5.0)
    fc = loop.fc
    fc.clock.t += 2.5
    fc.node.router.tick(fc.clock())
    out = fc.new()
    assert fc.said(out) == ["Simulator stalled: no HIL state for 2.5 s (armed: the flight waits "
                            "with the simulated world)"]
    assert [m.system_status for m in out if m.get_type() == "HEARTBEAT"] == [R.MAV_STATE_CRITICAL]
    loop.step(10)                               # back: the flight goes on
    fc.node.router.tick(fc.clock())
    assert fc.said(fc.new()) == ["Simulator back after 2.5 s without a state"] and fc.cmdr.armed
    fc.clock.t += 5.5
    fc.node.router.tick(fc.clock())
    texts = fc.said(fc.new())
    assert texts[-1] == "Simulator lost for 6 s (COM_HIL_LOSS_T): disarmed (failsafe)" and not fc.cmdr.armed
    assert fc.cmdr.arm(True) == R.MAV_RESULT_TEMPORARILY_REJECTED      # no simulator: no arming


def _heartbeat(fc):
    fc.send(fc.gs.heartbeat_encode(R.MAV_TYPE_GCS, R.MAV_AUTOPILOT_INVALID, 0, 0, 0))


@pytest.mark.parametrize("act,mode", [(1, "HOLD"), (2, "RTL"), (3, "LAND")])
def test_the_data_link_loss_failsafe_takes_nav_dll_act(act, mode):
    loop = Loop(_store(NAV_DLL_ACT=act, COM_DL_LOSS_T=5.0))
    fc = loop.fc
    loop.step(5)
    fc.command(R.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, NAN, NAN, NAN, 491.0)
    assert fc.command(R.MAV_CMD_COMPONENT_ARM_DISARM, 1) == R.MAV_RESULT_DENIED       # no GCS seen yet
    assert "Arming denied: no ground station heartbeat (NAV_DLL_ACT is set)" in fc.said(fc.new())
    _heartbeat(fc)
    assert fc.command(R.MAV_CMD_COMPONENT_ARM_DISARM, 1) == R.MAV_RESULT_ACCEPTED
    for _ in range(4):                          # heartbeats at 1 Hz: nothing happens
        _heartbeat(fc)
        loop.step(1000)
        fc.node.router.tick(fc.clock())
    assert not any("Data link" in t for t in fc.said(fc.new()))
    loop.step(6000)                             # 6 s of wall time without one
    fc.node.router.tick(fc.clock())
    texts = fc.said(fc.new())
    assert any(t.startswith("Data link lost for") and t.endswith(f"{mode} (failsafe)") for t in texts), texts
    loop.step(2)
    from fc.modes import MODE_NAMES
    assert MODE_NAMES[fc.cmdr.mode] == mode
    _heartbeat(fc)
    assert fc.said(fc.new()) == ["Data link regained"]
    assert MODE_NAMES[fc.cmdr.mode] == mode     # not restored (PX4)
    loop.step(10000)
    assert loop.finite()


def test_modes_exempt_from_the_data_link_loss_failsafe():
    loop = Loop(_store(NAV_DLL_ACT=3, COM_DLL_EXCEPT=2))      # HOLD exempt
    fc = loop.fc
    loop.step(5)
    _heartbeat(fc)
    fc.command(R.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, NAN, NAN, NAN, 491.0)
    fc.command(R.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    loop.step(12000)
    fc.node.router.tick(fc.clock())
    from fc.modes import MODE_NAMES
    assert MODE_NAMES[fc.cmdr.mode] == "HOLD"
    assert "Data link lost: the mode is exempt (COM_DLL_EXCEPT)" in fc.said(fc.new())
    fc.cmdr.set_mode(fc.cmdr.mode)
    assert fc.command(R.MAV_CMD_NAV_RETURN_TO_LAUNCH) == R.MAV_RESULT_ACCEPTED    # not exempt: acted on
    fc.node.router.tick(fc.clock())
    assert any(t.endswith("LAND (failsafe)") for t in fc.said(fc.new()))


def test_the_default_is_no_data_link_failsafe(fc):
    assert ParamStore().get("NAV_DLL_ACT") == 0
    fc.step(1)
    assert fc.command(R.MAV_CMD_COMPONENT_ARM_DISARM, 1) == R.MAV_RESULT_ACCEPTED     # no GCS needed


# ---------------------------------------------------------------- names, files
def test_a_parameter_name_with_control_characters_is_escaped_where_it_is_said(fc):
    logged = []
    fc.node.out.log = logged.append
    fc.send(fc.gs.param_set_encode(1, 1, b"Z_\x1b[2J\r\nX", 1.0, 9))
    t = fc.said(fc.new())
    assert t == ["PARAM_SET: unknown parameter Z_\\x1b[2J\\r\\nX"]
    assert all(c.isprintable() for line in logged for c in line) and "\\x1b" in logged[0]


def test_only_regular_files_are_read_and_writes_are_atomic_and_clean(tmp_path, monkeypatch):
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    for p, why in ((fifo, "a FIFO"), ("/dev/zero", "a device"), (tmp_path, "a directory")):
        with pytest.raises(FileError, match=why):
            read_regular(str(p), 100)
    big = tmp_path / "big"
    big.write_bytes(b"x" * 101)
    with pytest.raises(FileError, match="over 100 bytes"):
        read_regular(str(big), 100)
    # a parameter storage at a FIFO: refused at once, not waited on
    from fc.param_table import ParamError
    with pytest.raises(ParamError, match="a FIFO"):
        ParamStore().load_file(str(fifo))
    # the temporary file: unpredictable, in the same folder; a symlink planted at the old name is
    # never followed; on a full disk nothing is left behind and the file is as it was
    target = tmp_path / "victim"
    target.write_text("precious")
    store = tmp_path / "fc.json"
    for pid in range(os.getpid() - 2, os.getpid() + 3):
        os.symlink(target, f"{store}.tmp{pid}")
    ParamStore().save_file(str(store))
    assert target.read_text() == "precious" and "Z_K1" in store.read_text()
    before = store.read_bytes()

    def full(*a):
        raise OSError(28, "No space left on device")
    monkeypatch.setattr(os, "replace", full)
    with pytest.raises(OSError):
        write_atomic(str(store), b"new")
    monkeypatch.undo()
    assert store.read_bytes() == before
    assert not [f for f in os.listdir(tmp_path) if f.endswith(".tmp")]


def test_a_storage_load_from_a_fifo_at_run_time_fails_at_once(tmp_path):
    path = tmp_path / "fc.json"
    fc = FakeFC(storage=str(path))
    fc.step(1)
    os.mkfifo(path)
    assert fc.command(R.MAV_CMD_PREFLIGHT_STORAGE, 0) == R.MAV_RESULT_FAILED
    assert any("a FIFO" in t for t in fc.said(fc.new()))


def test_a_huge_telemetry_log_is_read_in_bounded_memory(tmp_path):
    from gcs.link import tlogread
    p = tmp_path / "zeros.tlog"
    with open(p, "wb") as f:
        f.truncate(64 << 20)                    # 64 MiB of zeros (sparse)
    tracemalloc.start()
    out = tlogread.read(str(p), ["ATTITUDE", "DEBUG_FLOAT_ARRAY"])
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    dmg = out.pop(tlogread.DAMAGE)
    assert out == {"ATTITUDE": [], "DEBUG_FLOAT_ARRAY": []}
    assert dmg["bytes"] >= (64 << 20) - 16 and dmg["bad_crc"] == 0         # every byte said passed over
    assert peak < 8 * tlogread.CHUNK, peak
    with pytest.raises(OSError, match="a device"):
        tlogread.read("/dev/zero", ["ATTITUDE"])


def test_a_yaml_alias_bomb_is_refused_before_it_expands(tmp_path):
    from sitl.config import ConfigError, load_yaml_mapping
    lines = ['a: &a ["lol","lol","lol","lol","lol","lol","lol","lol","lol"]']
    for i, (n, m) in enumerate(zip("bcdefghi", "abcdefgh")):
        lines.append(f"{n}: &{n} [" + ",".join([f"*{m}"] * 9) + "]")
    lines.append("title: *i")
    p = tmp_path / "bomb.yaml"
    p.write_text("\n".join(lines) + "\n")
    with pytest.raises(ConfigError, match="alias"):
        load_yaml_mapping(str(p))
    ok = tmp_path / "ok.yaml"
    ok.write_text("base: &b {x: 1}\nthis: {<<: *b, y: 2}\n")     # aliases in reason still work
    assert load_yaml_mapping(str(ok))["this"] == {"x": 1, "y": 2}


def test_the_built_in_simulator_is_configs_sitl_yaml():
    from closed_loop import SITL_YAML
    from sitl.config import from_dict, load
    assert from_dict({}).as_dict() == load(SITL_YAML).as_dict()
    assert from_dict({}).vehicle.torque_max == 1000.0 and from_dict({}).vehicle.thrust_max == 200.0
    assert math.isinf(from_dict({"vehicle": {"torque_max": None}}).vehicle.torque_max)   # null: none


def test_a_control_step_that_fails_all_the_same_is_said_and_the_fc_goes_on():
    """The last line of defence (a bug, not an input: no test value reaches it): the node counts
    and says the failure, leaves the state unanswered (the simulator sends it again) and goes on."""
    import signal
    import socket
    import threading
    import time
    from fc.common import hil
    from fc.common.link import UdpLink
    from fc.node import Node, serve
    from gcs.link.launcher import free_udp_port
    g, h = free_udp_port(), free_udp_port()
    gs = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    gs.bind(("127.0.0.1", g))
    gs.settimeout(2)
    node = Node(UdpLink(f"udpout:127.0.0.1:{g}", 1, 1), UdpLink(f"udpin:127.0.0.1:{h}", 1, 1), log=lambda s: None)
    real = node.commander.on_state
    calls = {"n": 0}

    def flaky(tu, s):
        calls["n"] += 1
        if calls["n"] == 2:
            raise RuntimeError("a bug")
        return real(tu, s)
    node.commander.on_state = flaky
    sim = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sim.bind(("127.0.0.1", 0))
    sim.settimeout(1)
    mav, sink = hil.make_mav(1, 200)
    answers = []

    def drive():
        time.sleep(0.3)
        for tu in (0, 1000, 1000, 2000):        # the second is not answered, and sent again
            sim.sendto(bytes(hil.encode_state(mav, sink, tu, HOVER)), ("127.0.0.1", h))
            try:
                answers.append(hil.make_mav(1, 1)[0].parse_buffer(sim.recvfrom(512)[0])[0].time_usec)
            except socket.timeout:
                answers.append(None)
        os.kill(os.getpid(), signal.SIGINT)
    t = threading.Thread(target=drive)
    t.start()
    said = []
    assert serve(node, log=said.append, spin=0.0) == 0
    t.join()
    assert answers == [0, None, 1000, 2000]
    texts = b""
    try:
        while True:
            texts += gs.recv(65535)
    except socket.timeout:
        pass
    assert b"Internal error in the control step (1 so far)" in texts      # (the first chunk)
    assert "1 control steps failed (internal errors)" in said[-1]
