"""The process-level cases of "still crashable": a home at the pole stored and restarted, the HIL
session (a stalled simulator, a forged first sender, a new simulator only while disarmed), the
ground station's exclusive socket, signing across a restart and a clock far ahead, files that
are not files at start, and the data-link loss failsafe, each through real processes."""
import json
import math
import os
import signal
import socket
import subprocess
import sys
import time

import pytest

from e2e_helpers import env, start_pair, stop_pair
from fake_fc import R
from fc import signing
from fc.common import hil
from fc.modes import HOLD, MODE_NAMES
from gcs.link.client import Client
from gcs.link.launcher import free_udp_port
from test_signing import captured_set

pytestmark = pytest.mark.process   # starts real processes (tests/conftest.py)

HOVER = [2.0, 3.0, 0.0] + [0.0] * 9


def _fcu(*args, storage=None):
    g, h = free_udp_port(), free_udp_port()
    cmd = [sys.executable, "-m", "fc", "--hil", f"udpin:127.0.0.1:{h}", "--gcs", f"udpout:127.0.0.1:{g}",
           *(["--storage", str(storage)] if storage else ["--no-storage"]), *args]
    return g, h, subprocess.Popen(cmd, env=env(), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def _stop(p):
    if p.poll() is None:
        p.send_signal(signal.SIGTERM)
    return p.communicate(timeout=15)[0]


class Sim:
    """A stand-in simulator on its own socket: states with the times it is told, answers read."""

    def __init__(self, h, port=0):
        self.s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.s.bind(("127.0.0.1", port))
        self.s.settimeout(0.3)
        self.h = h
        self.mav, self.sink = hil.make_mav(1, 200)

    def state(self, tu, s=HOVER):
        self.s.sendto(bytes(hil.encode_state(self.mav, self.sink, tu, s)), ("127.0.0.1", self.h))

    def answer(self):
        try:
            d = self.s.recvfrom(512)[0]
        except socket.timeout:
            return None
        m = hil.make_mav(1, 1)[0].parse_buffer(d)
        return m[0].time_usec if m else None

    def step(self, tu):
        self.state(tu)
        return self.answer()


def _texts(c, timeout):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        c.recv(["STATUSTEXT"], timeout=0.2)
    return c.texts


# ---------------------------------------------------------------- the home at the pole, stored
def test_a_home_at_the_pole_stored_survives_restarts_with_the_simulator(tmp_path):
    store = tmp_path / "fc.json"
    store.write_text(json.dumps({"HOME_LAT": 900000000, "HOME_LON": -1800000000, "HOME_ALT": 9000}))
    for _ in range(2):                          # it used to die at each start, the value persisted
        c, pair = start_pair(storage=str(store))
        try:
            gp = [c.recv(["GLOBAL_POSITION_INT"], timeout=5) for _ in range(5)]
            assert all(m is not None and -900000000 <= m.lat <= 900000000 and -1800000000 <= m.lon < 1800000000
                       for m in gp), gp
            assert pair.exited() is None
        finally:
            stop_pair(c, pair)


# ---------------------------------------------------------------- the HIL session
@pytest.mark.realtime
def test_a_stalled_simulator_keeps_its_session_while_armed_and_a_new_one_comes_only_disarmed():
    g, h, fc = _fcu()
    c = Client(f"udpin:127.0.0.1:{g}")
    sim, thief = Sim(h), Sim(h)
    try:
        c.wait_heartbeat(timeout=30)
        tu = 0
        while sim.step(tu) is None:             # until the FC is up
            pass
        for _ in range(50):
            tu += 1000
            assert sim.step(tu) == tu
        c.arm(True)                             # HOLD on the ground: idle, armed
        tu += 1000
        assert sim.step(tu) == tu
        time.sleep(2.6)                         # the simulator stalls beyond the silence rule
        for t_forged in (10 ** 12, tu + 1000, 0):
            thief.state(t_forged)               # a state from anyone else: never taken while armed
            assert thief.answer() is None
        tu += 1000
        assert sim.step(tu) == tu               # the real one comes back and flies on
        texts = _texts(c, 1.5)
        assert any(t.startswith("Simulator stalled: no HIL state for") and "armed" in t for t in texts), texts
        assert any(t.startswith("Simulator back after") for t in texts), texts
        c.arm(False)
        tu += 1000
        assert sim.step(tu) == tu
        time.sleep(2.6)                         # disarmed and silent: another simulator may start
        assert thief.step(0) == 0
        texts = _texts(c, 1.0)
        assert any(t.startswith("New simulator on the HIL link") for t in texts), texts
    finally:
        c.close()
        out = _stop(fc)
    assert "from others dropped" in out


def test_with_hil_peer_only_that_simulator_drives_the_fc_even_before_it_speaks():
    real_port = free_udp_port()
    g, h, fc = _fcu("--hil-peer", f"127.0.0.1:{real_port}")
    thief = Sim(h)
    try:
        end = time.monotonic() + 30
        while "HIL link" not in (fc.stdout.readline() or "") and time.monotonic() < end:
            pass
        for tu in (0, 1000, 10 ** 12):          # first to speak, and still not the simulator
            thief.state(tu)
            assert thief.answer() is None
        sim = Sim(h, real_port)
        assert sim.step(0) == 0 and sim.step(1000) == 1000
    finally:
        out = _stop(fc)
    assert "from others dropped" in out


@pytest.mark.realtime
def test_a_restarted_simulator_clock_starts_a_session_only_while_disarmed():
    g, h, fc = _fcu()
    c = Client(f"udpin:127.0.0.1:{g}")
    sim = Sim(h)
    try:
        c.wait_heartbeat(timeout=30)
        tu = 0
        while sim.step(tu) is None:
            pass
        for k in range(1, 20):
            assert sim.step(k * 1000) == k * 1000
        c.arm(True)
        time.sleep(2.3)
        assert sim.step(0) is None              # armed: a clock that jumps back is refused
        assert sim.step(20 * 1000) == 20 * 1000  # the session's own clock goes on
        c.arm(False)
        time.sleep(2.3)
        assert sim.step(0) == 0                 # disarmed, after silence: a new session
        assert any(t.startswith("Simulator clock restarted") for t in _texts(c, 1.0))
    finally:
        c.close()
        _stop(fc)


# ---------------------------------------------------------------- the GCS link
def test_the_ground_station_and_the_fc_bind_their_ports_exclusively():
    port = free_udp_port()
    c = Client(f"udpin:127.0.0.1:{port}")
    spy = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    spy.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    with pytest.raises(OSError):
        spy.bind(("127.0.0.1", port))           # no second reader of the telemetry
    c.close()
    spy.close()
    g = free_udp_port()
    p = subprocess.Popen([sys.executable, "-m", "fc", "--gcs", f"udpin:127.0.0.1:{g}", "--hil",
                          f"udpin:127.0.0.1:{free_udp_port()}", "--no-storage"], env=env(),
                         stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        assert "autopilot sysid" in p.stdout.readline()
        spy = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        spy.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        with pytest.raises(OSError):
            spy.bind(("127.0.0.1", g))
        spy.close()
    finally:
        _stop(p)


def test_a_ground_station_told_its_autopilot_hears_no_one_else():
    c, pair = start_pair()
    try:
        forger = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        fake = R.MAVLink(None, srcSystem=1, srcComponent=1)
        for _ in range(20):
            forger.sendto(fake.statustext_encode(2, b"forged by a local process").pack(fake),
                          ("127.0.0.1", pair.gcs_port))
        time.sleep(0.3)
        _texts(c, 0.5)
        assert not any("forged" in t for t in c.texts)
        assert c.conn.link.foreign >= 20
    finally:
        stop_pair(c, pair)


# ---------------------------------------------------------------- signing
def test_signing_timestamps_survive_a_restart_and_a_clock_far_ahead_locks_no_one_out(tmp_path):
    key = tmp_path / "key"
    key.write_text("staple42\n")
    store = tmp_path / "fc.json"
    g, h, fc = _fcu("--signing-key", str(key), storage=store)
    c = Client(f"udpin:127.0.0.1:{g}", signing_key=str(key))
    try:
        c.wait_heartbeat(timeout=30)
        c.fetch_params(timeout=15)
        sent = captured_set(c, "Z_K1", 12.0)
    finally:
        c.close()
        _stop(fc)
    assert os.path.exists(f"{store}.signing")
    g2 = free_udp_port()
    fc = subprocess.Popen([sys.executable, "-m", "fc", "--hil", f"udpin:127.0.0.1:{free_udp_port()}", "--gcs",
                           f"udpout:127.0.0.1:{g2}", "--storage", str(store), "--signing-key", str(key)],
                          env=env(), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    c = Client(f"udpin:127.0.0.1:{g2}", signing_key=str(key))
    try:
        c.wait_heartbeat(timeout=30)
        c.fetch_params(timeout=15)
        assert c.set_param("Z_K1", 14.0) == 14.0
        c.conn.write(sent[0])                   # the PARAM_SET 12 captured before the restart
        assert c.recv(["PARAM_VALUE"], timeout=1.5) is None
        # a key holder whose clock is a day ahead: refused, and nobody is locked out by it
        ahead = R.MAVLink(None, srcSystem=250, srcComponent=1)
        signing.enable(ahead, signing.passphrase_key("staple42"), read_only=())
        ahead.signing.timestamp = signing.now_timestamp() + 100_000 * 86400
        ahead.signing.link_id = 7
        c.conn.write(ahead.param_set_encode(1, 1, b"Z_K1", 3.0, 9).pack(ahead))
        assert c.recv(["PARAM_VALUE"], timeout=1.5) is None
        assert c.fetch_params(timeout=15)["Z_K1"] == 14.0
        assert c.set_param("Z_K1", 15.0) == 15.0        # the key holder goes on
    finally:
        c.close()
        out = _stop(fc)
    assert "timestamps kept in" in out


# ---------------------------------------------------------------- files that are not files
def test_a_fifo_at_the_storage_or_key_path_never_hangs_the_fc(tmp_path):
    fifo = tmp_path / "fc.json"
    os.mkfifo(fifo)
    g, h, fc = _fcu(storage=fifo)
    try:
        seen = ""
        end = time.monotonic() + 30
        while "autopilot sysid" not in seen and time.monotonic() < end:
            line = fc.stdout.readline()
            assert line or fc.poll() is None
            seen += line
        assert os.path.exists(f"{fifo}.bad")
    finally:
        seen += _stop(fc)
    assert "a FIFO" in seen, seen
    key = tmp_path / "key"
    os.mkfifo(key)
    p = subprocess.run([sys.executable, "-m", "fc", "--no-storage", "--signing-key", str(key)], env=env(),
                       capture_output=True, text=True, timeout=30)
    assert p.returncode == 2 and "a FIFO" in p.stderr


# ---------------------------------------------------------------- the data-link loss failsafe
@pytest.mark.realtime
def test_the_data_link_loss_failsafe_lands_a_vehicle_whose_ground_station_went_quiet():
    c, pair = start_pair(sitl_args=("--realtime", "--speed", "4", "--no-wind"))
    try:
        c.set_param("NAV_DLL_ACT", 3)
        c.set_param("COM_DL_LOSS_T", 5.0)
        c.command(R.MAV_CMD_NAV_TAKEOFF, math.nan, 0, 0, math.nan, math.nan, math.nan, 491.0)
        c.arm(True)
        end = time.monotonic() + 30
        while time.monotonic() < end:
            m = c.recv(["HEARTBEAT"], timeout=1, cond=lambda m: m.type != R.MAV_TYPE_GCS)
            if m is not None and MODE_NAMES.get(m.custom_mode) == "HOLD":
                break
        assert MODE_NAMES.get(m.custom_mode) == "HOLD" and m.base_mode & R.MAV_MODE_FLAG_SAFETY_ARMED
        c.beat = lambda: None                   # the ground station stops its heartbeats
        texts = _texts(c, 8.0)
        assert any(t.startswith("Data link lost for") and t.endswith("LAND (failsafe)") for t in texts), texts
        end = time.monotonic() + 40
        while time.monotonic() < end:
            m = c.recv(["HEARTBEAT"], timeout=1, cond=lambda m: m.type != R.MAV_TYPE_GCS)
            if m is not None and not m.base_mode & R.MAV_MODE_FLAG_SAFETY_ARMED:
                break
        assert not m.base_mode & R.MAV_MODE_FLAG_SAFETY_ARMED          # landed and disarmed
        assert MODE_NAMES.get(m.custom_mode) == MODE_NAMES[HOLD]
    finally:
        stop_pair(c, pair)
