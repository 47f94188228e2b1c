"""The HIL link over TCP (fc/common/tcp_link.py), against a local TCP server standing in for a
simulator of PX4's interface: the stream cut into frames whatever its chunks, garbage skipped and
counted, each HIL_SENSOR grouped with the sensor frames before it, the clock from the first
sample (and back on the answers), heartbeats first and with the armed bit, a reconnect."""
import socket
import struct
import time

import numpy as np
import pytest

from fc.common import hilcodec, sensorcodec
from fc.common.hil import make_mav
from fc.common.tcp_link import TcpSimLink, _retimed, parse_tcp

T0 = 1_766_000_000_000_000          # a simulator clock at the Unix epoch in microseconds (jMAVSim's)


class Server:
    def __init__(self):
        self.ls = socket.socket()
        self.ls.bind(("127.0.0.1", 0))
        self.ls.listen(1)
        self.port = self.ls.getsockname()[1]
        self.conn = None
        self.mav, self.sink = make_mav(1, 51)

    def accept(self):
        self.ls.settimeout(5)
        self.conn, _ = self.ls.accept()
        self.conn.settimeout(2)
        return self

    def frame(self, msg) -> bytes:
        self.mav.send(msg)
        return bytes(self.sink.buf)

    def sensor(self, t):
        return self.frame(self.mav.hil_sensor_encode(t, 0.1, 0.2, -9.8, 0.01, 0.02, 0.03, 0.2, 0.0, 0.4,
                                                     955.0, 0.0, 488.0, 20.0, 0x1BFF))

    def gps(self, t):
        return self.frame(self.mav.hil_gps_encode(t, 3, 473977420, 85455940, 488000, 30, 40, 0, 0, 0, 0, 0, 10))

    def messages(self, timeout=2.0):
        mav, _ = make_mav(9, 9)
        out, end = [], time.monotonic() + timeout
        self.conn.settimeout(0.1)
        while time.monotonic() < end:
            try:
                b = self.conn.recv(65536)
            except socket.timeout:
                if out:
                    break
                continue
            out += mav.parse_buffer(b) or []
        return out

    def close(self):
        for s in (self.conn, self.ls):
            if s is not None:
                s.close()


def _link(srv):
    lk = TcpSimLink(f"tcp:127.0.0.1:{srv.port}", 1, 1, log=lambda s: None)
    srv.accept()
    return lk


def _drain(lk, n, timeout=2.0):
    out, end = [], time.monotonic() + timeout
    while len(out) < n and time.monotonic() < end:
        out += lk.poll(0.01)
    return out


def test_the_stream_is_cut_into_samples_whatever_its_chunks_and_garbage_is_skipped():
    srv = Server()
    try:
        lk = _link(srv)
        hb = srv.frame(srv.mav.heartbeat_encode(0, 0, 0, 0, 0))
        stream = srv.gps(T0 + 4000) + srv.sensor(T0 + 4000) + b"\x00junk\xfd\x05" + hb + srv.sensor(T0 + 8000)
        for i in range(0, len(stream), 7):          # in 7-byte pieces
            srv.conn.sendall(stream[i:i + 7])
            time.sleep(0.002)
        got = _drain(lk, 3)
        assert len(got) == 3 and lk.bad_packets >= 5
        first = sensorcodec.parse_sensors(got[0])
        assert first is not None and first[2] and first[0] == 0      # GPS with it; the clock from 0
        assert [m.get_type() for m in lk.parse(got[1])] == ["HEARTBEAT"]
        assert sensorcodec.parse_sensors(got[2])[0] == 4000
        assert first[1][17] == pytest.approx(47.397742)
    finally:
        srv.close()


def test_the_answer_goes_back_on_the_simulators_clock_and_heartbeats_say_armed():
    srv = Server()
    try:
        armed = {"v": False}
        lk = _link(srv)
        lk.armed = lambda: armed["v"]
        first = srv.messages()
        assert first[0].get_type() == "HEARTBEAT" and not first[0].base_mode & 128   # the autopilot speaks first
        srv.conn.sendall(srv.sensor(T0))
        assert _drain(lk, 1)
        armed["v"] = True
        codec = hilcodec.Codec(1, 1)
        lk.send_bytes(codec.motors(0, np.array([0.5, 0.5, 0.5, 0.5]), True))
        lk._heartbeat(time.monotonic(), force=True)
        msgs = srv.messages()
        hac = [m for m in msgs if m.get_type() == "HIL_ACTUATOR_CONTROLS"]
        hbs = [m for m in msgs if m.get_type() == "HEARTBEAT"]
        assert hac and hac[0].time_usec == T0 and hac[0].controls[0] == pytest.approx(0.5)
        assert hbs and hbs[-1].base_mode & 128
    finally:
        srv.close()


def test_a_lost_simulator_is_said_and_reconnected():
    srv = Server()
    logs = []
    try:
        lk = TcpSimLink(f"tcp:127.0.0.1:{srv.port}", 1, 1, log=logs.append)
        srv.accept()
        srv.conn.close()
        _drain(lk, 1, timeout=1.5)      # the link tries again every RETRY s
        assert any("reconnecting" in s for s in logs) and sum("connected to" in s for s in logs) == 2, logs
        srv.accept()
        srv.conn.sendall(srv.sensor(T0 + 123))
        got = _drain(lk, 1, timeout=3.0)
        assert got and sensorcodec.parse_sensors(got[0])[0] == 0      # a new session: its clock afresh
    finally:
        srv.close()


def test_retiming_keeps_a_valid_frame_and_bad_endpoints_are_refused():
    srv = Server()
    f = srv.sensor(T0 + 5)
    g = _retimed(f, -T0)
    mav, _ = make_mav(9, 9)
    (m,) = mav.parse_buffer(g)
    assert m.get_type() == "HIL_SENSOR" and m.time_usec == 5 and m.xacc == pytest.approx(0.1)
    assert struct.unpack_from("<Q", g, 10)[0] == 5
    srv.close()
    for bad in ("tcp:127.0.0.1", "udp:1.2.3.4:5", "tcp:host:0", "tcp:h:99999"):
        with pytest.raises(ValueError):
            parse_tcp(bad)


def test_heartbeats_go_on_while_the_loop_is_held_up():
    """jMAVSim resets its lockstep after 3 s without a heartbeat: the watchdog thread sends them
    also while nothing calls the link (a first call compiling, a busy machine)."""
    srv = Server()
    try:
        lk = _link(srv)
        time.sleep(4.5)                 # no poll at all: one at connecting, then about every 1.25 s
        hbs = [m for m in srv.messages(timeout=0.5) if m.get_type() == "HEARTBEAT"]
        assert len(hbs) >= 3, len(hbs)  # (a busy machine delays the thread: 2 seen in 2.6 s once)
        lk.close()
    finally:
        srv.close()


@pytest.mark.parametrize("interval,want", [(0, 10), (5000, 8), (8000, 5), (-1, 0)])
def test_the_server_sends_the_ground_truth_at_the_interval_the_autopilot_asks(interval, want):
    """sitl --px4 honours SET_MESSAGE_INTERVAL for HIL_STATE_QUATERNION on the simulation's clock
    (PX4 asks every 5000 us): with samples every 4 ms, 0 = with every sample, 5000 us = 200 Hz on
    average, 8000 us = every other sample, -1 = never; the sensor samples all go out."""
    from fc.common.tcp_server import BASE_US, TcpServerLink
    from pymavlink.dialects.v20 import common as mavlink
    probe = socket.socket()
    probe.bind(("127.0.0.1", 0))
    port = probe.getsockname()[1]
    probe.close()
    srv = TcpServerLink(port, 1, 51, log=lambda s: None)
    ap = socket.create_connection(("127.0.0.1", srv.local_port), timeout=2)
    mav, sink = make_mav(7, 1)
    try:
        for msg in (mav.heartbeat_encode(2, 12, 0, 0, 0),
                    mav.command_long_encode(1, 51, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 0,
                                            mavlink.MAVLINK_MSG_ID_HIL_STATE_QUATERNION, interval, 0, 0, 0, 0, 0)):
            mav.send(msg)
            ap.sendall(bytes(sink.buf))
        end = time.monotonic() + 3
        while srv.intervals.get(115) != interval and time.monotonic() < end:
            srv.recv_raw()
            time.sleep(0.01)
        assert srv.intervals[115] == interval
        for k in range(10):
            t = 4000 * k
            hsq = srv.mav.hil_state_quaternion_encode(t, (1, 0, 0, 0), 0, 0, 0, 473977420, 85455940, 488000,
                                                      0, 0, 0, 0, 0, 0, 0, 0)
            sen = srv.mav.hil_sensor_encode(t, 0, 0, -9.8, 0, 0, 0, 0.2, 0, 0.4, 955, 0, 488, 20, 0x1BFF)
            srv.send_bytes(hsq.pack(srv.mav) + sen.pack(srv.mav))
        rx, _ = make_mav(9, 9)
        got, end = [], time.monotonic() + 2
        ap.settimeout(0.2)
        while time.monotonic() < end:
            try:
                got += rx.parse_buffer(ap.recv(65536)) or []
            except socket.timeout:
                break
        kinds = [m.get_type() for m in got]
        assert kinds.count("HIL_SENSOR") == 10 and kinds.count("HIL_STATE_QUATERNION") == want, kinds
        times = [m.time_usec - BASE_US for m in got if m.get_type() == "HIL_STATE_QUATERNION"]
        if interval == 8000:
            assert times == [0, 8000, 16000, 24000, 32000]
    finally:
        ap.close()
        srv.close()
