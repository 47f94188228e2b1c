"""Bad input, forged links and lost processes: each case's input, the answer, and the state left
unchanged. Units first (links, store, services), then real processes on loopback."""
import json
import math
import os
import signal
import socket
import subprocess
import sys
import time

import numpy as np
import pytest

from e2e_helpers import ROOT, env
from fake_fc import HOVER, R, FakeFC
from fc.common import hil
from fc.common.link import MAX_PER_DATAGRAM, UdpLink
from fc.mission_encoding import Item
from fc.param_table import ParamError, ParamStore
from gcs.link.launcher import free_udp_port

GROUND = tuple(HOVER)


def _frames(mav, msgs):
    out = []
    for m in msgs:
        out.append(bytes(m.pack(mav)))
        mav.seq = (mav.seq + 1) % 256
    return out


def _pair():
    """A udpin link and a plain socket talking to it."""
    port = free_udp_port()
    link = UdpLink(f"udpin:127.0.0.1:{port}", 1, 1, relock=0.5)
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    return link, s, ("127.0.0.1", port)


def _drain(link, dt=0.2):
    end, out = time.monotonic() + dt, []
    while time.monotonic() < end:
        out += link.recv()
        time.sleep(0.01)
    return out


# ---------------------------------------------------------------- links
def test_each_datagram_is_parsed_on_its_own():
    link, s, addr = _pair()
    gs = R.MAVLink(None, srcSystem=255, srcComponent=190)
    hb = _frames(gs, [gs.heartbeat_encode(6, 8, 0, 0, 0)] * 3)
    s.sendto(hb[0][:9], addr)              # a truncated frame
    s.sendto(b"\xfd", addr)                # a lone start marker
    s.sendto(hb[1], addr)                  # then a good one: not swallowed
    s.sendto(hb[2], addr)
    got = _drain(link)
    assert [m.get_type() for m in got] == ["HEARTBEAT", "HEARTBEAT"]
    assert link.bad_packets >= 2


def test_the_ground_station_parses_each_datagram_on_its_own():
    from gcs.link.client import Client
    port = free_udp_port()
    c = Client(f"udpin:127.0.0.1:{port}")
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    ap = R.MAVLink(None, srcSystem=1, srcComponent=1)
    f = _frames(ap, [ap.heartbeat_encode(2, 12, 0, 0, 0), ap.system_time_encode(1, 2),
                     ap.system_time_encode(3, 4)])
    for d in (f[0][:7], b"\xfd", b"\xfe\x09", f[1], f[2]):
        s.sendto(d, ("127.0.0.1", port))
    got = [c.recv(["SYSTEM_TIME"], timeout=2) for _ in range(2)]
    c.close()
    assert [m.time_boot_ms for m in got if m is not None] == [2, 4]


def test_mavlink1_is_refused_and_counted():
    link, s, addr = _pair()
    from pymavlink.dialects.v10 import common as v1
    m1 = v1.MAVLink(None, srcSystem=255, srcComponent=190)
    s.sendto(bytes(m1.heartbeat_encode(6, 8, 0, 0, 0).pack(m1)), addr)
    assert _drain(link) == [] and link.mavlink1 == 1


def test_work_per_datagram_is_bounded():
    link, s, addr = _pair()
    gs = R.MAVLink(None, srcSystem=255, srcComponent=190)
    blob = b"".join(_frames(gs, [gs.param_request_list_encode(1, 1)] * 5000))
    s.sendto(blob[:65000], addr)                   # 5000 list requests in one datagram: one list
    assert [m.get_type() for m in _drain(link)] == ["PARAM_REQUEST_LIST"] and link.excess > 4000
    reads = b"".join(_frames(gs, [gs.param_request_read_encode(1, 1, b"", i) for i in range(100)]))
    s.sendto(reads, addr)                          # 100 different requests: MAX_PER_DATAGRAM of them
    assert len(_drain(link)) == MAX_PER_DATAGRAM


def test_udpin_keeps_its_peer_and_drops_others_until_it_falls_silent():
    link, s, addr = _pair()
    other = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    other.bind(("127.0.0.1", 0))
    gs = R.MAVLink(None, srcSystem=255, srcComponent=190)
    f = _frames(gs, [gs.heartbeat_encode(6, 8, 0, 0, 0)] * 4)
    other.sendto(b"x", addr)                       # one byte does not make a peer
    s.sendto(f[0], addr)
    assert len(_drain(link)) == 1 and link.peer == s.getsockname()
    other.sendto(f[1], addr)                       # someone else, while the peer talks
    s.sendto(f[2], addr)
    assert len(_drain(link, 0.1)) == 1 and link.foreign == 1 and link.peer == s.getsockname()
    time.sleep(0.6)                                 # the peer falls silent past relock
    other.sendto(f[3], addr)
    assert len(_drain(link)) == 1 and link.peer == other.getsockname()


def test_udpout_hears_only_its_peer():
    a = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    a.bind(("127.0.0.1", 0))
    link = UdpLink(f"udpout:127.0.0.1:{a.getsockname()[1]}", 1, 1)
    link.send_bytes(b"hello")
    _, back = a.recvfrom(100)
    intruder = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    intruder.sendto(b"forged", ("127.0.0.1", link.local_port))
    a.sendto(b"real", back)
    time.sleep(0.1)
    assert link.recv_raw() == [b"real"] and link.foreign == 1


# ---------------------------------------------------------------- parameter storage
@pytest.mark.parametrize("content", [bytes(range(256)) * 4, b"{\"Z_K1\": " + b"9" * 400 + b"}",
                                     b"[" * 100000 + b"]" * 100000, b"[1, 2]", b"", b"\xef\xbb\xbf{"])
def test_any_file_content_is_refused_with_a_reason_and_nothing_changes(tmp_path, content):
    p = tmp_path / "params.json"
    p.write_bytes(content)
    st = ParamStore()
    before = list(st.values)
    try:
        warns = st.load_file(str(p))
    except ParamError as e:
        assert "not a parameter file" in str(e) or "Z_K1" in str(e)
    else:
        assert warns and all("Z_K1" in w for w in warns)     # the 400-digit integer: refused value
    assert st.values == before


def test_a_file_loads_what_is_valid_and_reports_the_rest(tmp_path):
    p = tmp_path / "params.json"
    p.write_text(json.dumps({"Z_K1": 12.5, "PHI_K1": "x", "NOPE": 1, "CTRL_TYPE": True, "Z_K2": 1e400,
                             "THE_K1": [1]}))
    st = ParamStore()
    warns = st.load_file(str(p))
    assert st.get("Z_K1") == 12.5 and len(warns) == 5
    assert st.get("CTRL_TYPE") == 0


def _fc_on_storage(path, use):
    """An fc process started on the storage file path; use(client) while it runs; its output."""
    from gcs.link.client import Client
    g, h = free_udp_port(), free_udp_port()
    fc = subprocess.Popen([sys.executable, "-m", "fc", "--hil", f"udpin:127.0.0.1:{h}", "--gcs",
                           f"udpout:127.0.0.1:{g}", "--storage", str(path)], env=env(),
                          stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        c = Client(f"udpin:127.0.0.1:{g}")
        try:
            c.wait_heartbeat(timeout=20)
            use(c)
        finally:
            c.close()
    finally:
        fc.send_signal(signal.SIGTERM)
        out, _ = fc.communicate(timeout=10)
    return out


@pytest.mark.process
def test_fc_starts_on_a_garbage_storage_file_keeps_it_and_saves_again(tmp_path):
    p = tmp_path / "fc.json"
    p.write_bytes(b"\x00\xff" * 100)

    def use(c):
        c.fetch_params(timeout=15)
        assert c.set_param("Z_K1", 12.25) == 12.25
        time.sleep(0.3)
    out = _fc_on_storage(p, use)
    assert "not a parameter file (not UTF-8 text)" in out and "kept as" in out
    assert (tmp_path / "fc.json.bad").read_bytes() == b"\x00\xff" * 100
    assert json.loads(p.read_text())["Z_K1"] == 12.25


# ---------------------------------------------------------------- services (fixture fc: conftest.py)
def test_param_set_of_the_wrong_type_is_refused(fc):
    wire = np.frombuffer(np.int32(7).tobytes(), np.float32)[0]
    fc.send(fc.gs.param_set_encode(1, 1, b"Z_K1", wire, R.MAV_PARAM_TYPE_INT32))
    out = fc.new()
    assert "Z_K1 is REAL32; PARAM_SET says INT32" in "".join(fc.texts(out))
    pv = [m for m in out if m.get_type() == "PARAM_VALUE"][-1]
    assert pv.param_value == pytest.approx(11.0762, abs=1e-4)            # unchanged, answered


def test_commands_for_another_component_are_not_obeyed(fc):
    fc.send(fc.gs.command_long_encode(1, 99, R.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0))
    assert not fc.cmdr.armed and fc.new("COMMAND_ACK") == [] and fc.node.router.not_for_us == 1
    fc.send(fc.gs.command_long_encode(1, 0, R.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0))
    assert fc.cmdr.armed                           # broadcast (0) is for us


def _upload(fc, items, float_items=False):
    fc.send(fc.gs.mission_count_encode(1, 1, len(items), 0))
    for it in items:
        if float_items:
            fc.send(fc.gs.mission_item_encode(1, 1, it.seq, it.frame, it.command, it.current,
                                              it.autocontinue, it.param1, it.param2, it.param3,
                                              it.param4, it.x, it.y, it.z, 0))
        else:
            fc.send(it.to_msg(fc.gs, 1, 1))
    return fc.new("MISSION_ACK")


def test_a_float_mission_item_with_nan_is_answered_and_the_old_mission_kept(fc):
    good = [Item(0, R.MAV_FRAME_LOCAL_NED, 16, 0, 1, 0, 0, 0, 0, 10000, 0, -2.0)]
    assert _upload(fc, good)[-1].type == R.MAV_MISSION_ACCEPTED
    bad = [Item(0, R.MAV_FRAME_GLOBAL_RELATIVE_ALT, 16, 0, 1, 0, 0, 0, 0, math.nan, 8.5, 3.0)]
    acks = _upload(fc, bad, float_items=True)
    assert acks and acks[-1].type == R.MAV_MISSION_INVALID_PARAM5_X
    assert fc.node.services[3].items == good


def test_mission_frame_items_without_a_position(fc):
    M = R.MAV_FRAME_MISSION
    acks = _upload(fc, [Item(0, M, R.MAV_CMD_NAV_TAKEOFF, 0, 1, 0, 0, 0, math.nan, 0, 0, 5.0)])
    assert acks[-1].type == R.MAV_MISSION_UNSUPPORTED_FRAME       # a takeoff needs an altitude
    items = [Item(0, R.MAV_FRAME_LOCAL_NED, 16, 0, 1, 0, 0, 0, math.nan, 0, 0, -2.0),
             Item(1, M, R.MAV_CMD_NAV_LOITER_UNLIM, 0, 1, 0, 0, 0, math.nan, 0, 0, 0.0)]
    assert _upload(fc, items)[-1].type == R.MAV_MISSION_ACCEPTED
    assert fc.command(R.MAV_CMD_COMPONENT_ARM_DISARM, 1) == R.MAV_RESULT_ACCEPTED
    assert fc.command(R.MAV_CMD_MISSION_START, 0, 0) == R.MAV_RESULT_ACCEPTED
    fc.step(5000)                                   # flown, no exception: it holds where it is
    assert fc.cmdr.armed and fc.cmdr.mission.running


def test_mission_start_far_beyond_the_mission_is_refused_in_flight(fc):
    items = [Item(0, R.MAV_FRAME_LOCAL_NED, 16, 0, 1, 0, 0, 0, math.nan, 0, 0, -2.0)]
    _upload(fc, items)
    fc.command(R.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    for first in (1e30, 1e6, -5, 0.5):            # (NaN reads as 0, as in every integral param)
        assert fc.command(R.MAV_CMD_MISSION_START, first, 0) == R.MAV_RESULT_DENIED
    fc.step(10)
    assert fc.cmdr.armed and not fc.cmdr.mission.running


# ---------------------------------------------------------------- the simulator's actuators, truth log
def test_actuators_are_limited():
    from harness import clamp_input
    from sitl.dynamics import Vehicle
    v = Vehicle.from_dict({"thrust_max": 100.0, "torque_max": 50.0})
    assert clamp_input(v, (1e30, -1e32, 1e31, 3.0)) == (100.0, -50.0, 50.0, 3.0)
    assert clamp_input(Vehicle.from_dict({"thrust_max": None, "torque_max": None}), (1e30, -1e32, 0, 0)) == \
        (1e30, -1e32, 0, 0)   # null: no limits


def test_the_truth_log_is_bounded(tmp_path):
    from sitl.truthlog import DTYPE, TruthLog, load
    said = []
    t = TruthLog(str(tmp_path / "t.npy"), block=10, max_bytes=25 * DTYPE.itemsize, log=said.append)
    for k in range(100):
        t.add([float(k)] * len(DTYPE))
    t.close()
    assert len(load(str(tmp_path / "t.npy"))) == 25 and len(said) == 1


# ---------------------------------------------------------------- real processes on loopback
def _state_frames(n, t0=0):
    mav, sink = hil.make_mav(1, 200)
    out = []
    for k in range(n):
        out.append(bytes(hil.encode_state(mav, sink, t0 + 1000 * k, HOVER)))
    return out


@pytest.mark.process
def test_fc_answers_only_its_simulator_and_only_a_clock_that_follows():
    g, h = free_udp_port(), free_udp_port()
    gsock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    gsock.bind(("127.0.0.1", g))
    fc = subprocess.Popen([sys.executable, "-m", "fc", "--hil", f"udpin:127.0.0.1:{h}", "--gcs",
                           f"udpout:127.0.0.1:{g}", "--no-storage"], env=env(),
                          stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    sim = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sim.bind(("127.0.0.1", 0))
    sim.settimeout(0.5)
    thief = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    thief.bind(("127.0.0.1", 0))
    thief.settimeout(0.3)
    try:
        st = _state_frames(5)
        got = None
        for _ in range(60):                        # until the fc is up
            sim.sendto(st[0], ("127.0.0.1", h))
            try:
                got = sim.recvfrom(300)[0]
                break
            except socket.timeout:
                pass
        assert got is not None
        thief.sendto(b"\x00", ("127.0.0.1", h))   # one byte does not steal the link
        thief.sendto(st[1], ("127.0.0.1", h))     # nor a state from elsewhere
        with pytest.raises(socket.timeout):
            thief.recvfrom(300)
        forged = _state_frames(1, t0=10 ** 12)[0]  # a time jump of 1e6 s from the peer's address
        sim.sendto(forged, ("127.0.0.1", h))
        with pytest.raises(socket.timeout):
            sim.recvfrom(300)
        sim.sendto(st[1], ("127.0.0.1", h))       # the next real state is answered, stamped 1 ms
        ans = hil.make_mav(1, 1)[0].parse_buffer(sim.recvfrom(300)[0])[0]
        assert ans.get_type() == "HIL_ACTUATOR_CONTROLS" and ans.time_usec == 1000
        # disarmed, a leap of 0.5 s forward is taken and said (jMAVSim runs free until its first
        # answer, and in lockstep it waits for the answer to the state it sent)
        sim.sendto(_state_frames(1, t0=501_000)[0], ("127.0.0.1", h))
        ans = hil.make_mav(1, 1)[0].parse_buffer(sim.recvfrom(300)[0])[0]
        assert ans.get_type() == "HIL_ACTUATOR_CONTROLS" and ans.time_usec == 501_000
    finally:
        fc.send_signal(signal.SIGTERM)
        out, _ = fc.communicate(timeout=10)
    gcs_text = b""
    gsock.settimeout(0.1)
    try:
        while True:
            gcs_text += gsock.recvfrom(65535)[0]
    except socket.timeout:
        pass
    assert b"does not follow" in gcs_text and b"leapt 0.500 s forward" in gcs_text, out


@pytest.mark.process
def test_sitl_steps_only_on_the_answer_to_its_state():
    port = free_udp_port()
    fcs = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    fcs.bind(("127.0.0.1", port))
    fcs.settimeout(60)                 # the first state (kernels may compile first)
    sitl = subprocess.Popen([sys.executable, "-m", "sitl", "--fc", f"udpout:127.0.0.1:{port}", "--no-wind",
                             "--link-timeout", "3"], env=env(), stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)
    mav, sink = hil.make_mav(1, 1)
    intruder = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        d, addr = fcs.recvfrom(400)
        tu, _ = hil.decode_state([m for m in hil.make_mav(1, 1)[0].parse_buffer(d)][0])
        assert tu == 0
        nan = bytes(hil.encode_controls(mav, sink, 0, (math.nan, 0, 0, 0), True))
        stale = bytes(hil.encode_controls(mav, sink, 5000, (20.0, 0, 0, 0), True))
        good = bytes(hil.encode_controls(mav, sink, 0, (0.0, 0, 0, 0), True))
        for _ in range(50):
            fcs.sendto(nan, addr)
            fcs.sendto(stale, addr)
            intruder.sendto(good, addr)            # the right answer from the wrong address
        fcs.settimeout(0.3)
        times = set()
        end = time.monotonic() + 1.0
        try:
            while time.monotonic() < end:          # only resends of the state at t = 0 (every 0.25 s)
                d, _ = fcs.recvfrom(400)
                times.add(hil.decode_state(hil.make_mav(1, 1)[0].parse_buffer(d)[0])[0])
        except socket.timeout:
            pass
        assert times <= {0}
        fcs.sendto(good, addr)                     # the answer: one step
        fcs.settimeout(2)
        d, _ = fcs.recvfrom(400)
        assert hil.decode_state(hil.make_mav(1, 1)[0].parse_buffer(d)[0])[0] == 1000
    finally:
        sitl.send_signal(signal.SIGTERM)
        out, _ = sitl.communicate(timeout=10)
    assert "rejected controls" in out and "non-finite" in out and "datagrams from others" in out, out


@pytest.mark.process
def test_children_die_with_their_parent():
    code = ("import sys, time; sys.path.insert(0, %r)\n"
            "from gcs.link.launcher import Pair\n"
            "p = Pair(sitl_args=('--no-wind',), link_timeout=60).start()\n"
            "print(p.fc.pid, p.sitl.pid, flush=True)\n"
            "time.sleep(60)\n") % ROOT
    parent = subprocess.Popen([sys.executable, "-c", code], env=env(), stdout=subprocess.PIPE, text=True)
    pids = [int(x) for x in parent.stdout.readline().split()]
    time.sleep(1.0)
    parent.kill()                                  # kill -9: no chance to clean up
    parent.wait()
    end = time.monotonic() + 10
    alive = pids
    while alive and time.monotonic() < end:
        alive = [p for p in pids if os.path.exists(f"/proc/{p}") and
                 "zombie" not in open(f"/proc/{p}/status").read().lower()]
        time.sleep(0.2)
    assert not alive, f"still running: {alive}"


def test_a_storage_load_is_all_or_nothing(tmp_path):
    p = tmp_path / "fc.json"
    f = FakeFC(storage=str(p))
    f.step(1)
    p.write_text(json.dumps({"CTRL_TYPE": 2, "Z_K1": 12.0, "Z_G1": 0.0, "Z_G2": 0.0}))   # no ISMC surface
    before = list(f.node.params.values)
    assert f.command(R.MAV_CMD_PREFLIGHT_STORAGE, 0) == R.MAV_RESULT_FAILED
    assert f.node.params.values == before and "Parameters not loaded" in "".join(f.texts(f.new()))
    p.write_text(json.dumps({"Z_K1": 12.0, "NOPE": 3}))                      # valid, with one unknown
    assert f.command(R.MAV_CMD_PREFLIGHT_STORAGE, 0) == R.MAV_RESULT_ACCEPTED
    assert f.node.params.get("Z_K1") == 12.0
    # half a file a parameter refuses: nothing of it applied, FAILED (it used to apply the rest, ACKed)
    p.write_text(json.dumps({"Z_K1": 13.0, "Z_K2": -5.0}))
    before = list(f.node.params.values)
    assert f.command(R.MAV_CMD_PREFLIGHT_STORAGE, 0) == R.MAV_RESULT_FAILED
    assert f.node.params.values == before and f.node.params.get("Z_K1") == 12.0
    assert "nothing loaded" in "".join(f.texts(f.new()))


def test_a_port_handed_out_is_claimed_for_other_processes_until_the_claim_is_old(monkeypatch, tmp_path):
    from gcs.link import launcher
    monkeypatch.setattr(launcher, "PORT_DIR", str(tmp_path))
    assert launcher._claim(40001) and not launcher._claim(40001)       # another process's now
    old = time.time() - launcher.PORT_HOLD - 1
    os.utime(tmp_path / "40001", (old, old))
    assert launcher._claim(40001)                                       # an old claim is void
    os.utime(tmp_path / "40001", (old, old))
    (tmp_path / "40002").write_text("1")
    launcher._prune_claims()
    assert sorted(os.listdir(tmp_path)) == ["40002"]
    monkeypatch.setattr(launcher, "_GIVEN", set())
    ports = {launcher.free_udp_port() for _ in range(20)}
    assert len(ports) == 20 and set(os.listdir(tmp_path)) >= {str(p) for p in ports}


@pytest.mark.process
def test_links_reachable_from_other_hosts_are_warned_about():
    g = free_udp_port()
    p = subprocess.Popen([sys.executable, "-m", "fc", "--hil", f"udpin:0.0.0.0:{free_udp_port()}", "--gcs",
                          f"udpout:127.0.0.1:{g}", "--no-storage"], env=env(), stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True)
    end = time.monotonic() + 30
    lines = []
    while time.monotonic() < end and not any("WARNING" in x for x in lines):
        line = p.stderr.readline()
        if not line:                 # the fc has ended: what it said is the answer
            break
        lines.append(line)
    p.send_signal(signal.SIGTERM)
    out, err = p.communicate(timeout=10)
    said = "".join(lines) + err
    assert "WARNING: the HIL link listens on 0.0.0.0" in said, (p.returncode, said[-2000:])


@pytest.mark.process
def test_fc_starts_on_a_storage_file_whose_values_make_no_controller(tmp_path):
    p = tmp_path / "fc.json"
    p.write_text(json.dumps({"CTRL_TYPE": 2, "Z_G1": 0.0, "Z_G2": 0.0}))     # ISMC without a surface

    def use(c):
        assert c.fetch_params(timeout=15)["CTRL_TYPE"] == 0          # the defaults
    out = _fc_on_storage(p, use)
    assert "its values make no controller" in out and (tmp_path / "fc.json.bad").exists()


def test_states_out_of_range_are_not_used():
    from fc.common import hilcodec
    mav, sink = hil.make_mav(1, 200)
    for bad in ([2e6] + [0.0] * 11, [0.0] * 3 + [5e4] + [0.0] * 8, [0.0] * 9 + [0, 0, 2e4]):
        d = bytes(hil.encode_state(mav, sink, 1000, bad))
        with pytest.raises(ValueError, match="out-of-range"):
            hilcodec.parse_state(d)
        m = hil.make_mav(1, 1)[0].parse_buffer(d)[0]
        with pytest.raises(ValueError, match="out-of-range"):
            hil.decode_state(m)
    assert hilcodec.parse_state(bytes(hil.encode_state(mav, sink, 1000, HOVER)))[0] == 1000
