"""The simulator's end of PX4's Simulator MAVLink API: a TCP server (`sitl --px4 [PORT]`, 4560 by
default) that one autopilot connects to (PX4 SITL, or `fcu --hil tcp:...`).

Nothing is sent before the autopilot's first HEARTBEAT (as jMAVSim and PX4's Gazebo bridge do);
then the simulator's frames go out as they are (our sensor datagram, [HIL_GPS]
HIL_STATE_QUATERNION HIL_SENSOR, is three frames on the stream), their times moved by BASE_US (the
simulation's t = 0 is 1 s on the interface: PX4 takes a zero timestamp for none), and what comes
back is cut into frames by their lengths and CRC (fc/common/tcp_link.py) and handed to the
lockstep one frame at a time, as datagrams; an answer is to the last sample sent (the stream is
ordered and loses nothing), and is stamped with its time. A second client is refused while one is
connected; one that goes away is said, and the server waits for the next, which is sent the
present sample (the simulation goes on with it: a restarted PX4 flies on); one that says nothing
(no HEARTBEAT) for SILENT_S is dropped, so that it cannot hold the port. MAV_CMD_SET_MESSAGE_INTERVAL from the autopilot is
recorded (`intervals`: message id -> us) and acknowledged (denied if its fields are not a message
id and an interval); for HIL_STATE_QUATERNION (PX4 asks it
every 5000 us) it is honoured on the simulation's clock: the ground truth goes with the samples
that fall due on a grid of that interval (with every sample at 0, the default; never at -1);
HIL_SENSOR and HIL_GPS keep their own rates (the lockstep's step is the sensor sample).
"""
from __future__ import annotations

import socket
import time

from pymavlink.dialects.v20 import common as mavlink

from .hil import make_mav
from .tcp_link import ANSWER, TIMED, StreamLink, _retimed, parse_tcp, split_frames

HEARTBEAT_S = 1.0
SILENT_S = 10.0             # a client that sends no HEARTBEAT within this is dropped (it would hold the port)
BASE_US = 1_000_000         # the interface's clock at the simulation's t = 0 (PX4 takes 0 as "no time")
CHECKED = frozenset((mavlink.MAVLINK_MSG_ID_HIL_ACTUATOR_CONTROLS,))    # its kernel checks it (hilcodec)
HSQ = mavlink.MAVLINK_MSG_ID_HIL_STATE_QUATERNION


class TcpServerLink(StreamLink):
    """One autopilot's TCP connection; the interface of fc.common.link.UdpLink that sitl's
    lockstep uses (poll, recv_raw, send_bytes, parse, sock / fileno, counters)."""

    kind = "tcp-server"
    reliable = True             # a stream: nothing to resend
    free_run_after = 0.5        # s without a first answer, then the simulation runs free until it

    def __init__(self, port: int, sysid: int, compid: int, host: str = "127.0.0.1", log=print):
        self.url = f"tcp:{host}:{port}"
        parse_tcp(self.url)
        self.log = log
        self.ls = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        # (TCP: lets the port be bound again over its last connection's TIME_WAIT; never two
        # listeners at once on Linux, unlike UDP, whose links bind exclusively)
        self.ls.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            self.ls.bind((host, port))
        except OSError as e:
            self.ls.close()
            why = "is in use by another process" if e.errno == 98 else f"cannot be bound: {e.strerror}"
            raise OSError(e.errno, f"TCP port {port} {why}") from None
        self.ls.listen(1)
        self.ls.setblocking(False)
        self.mav, self.sink = make_mav(sysid, compid)
        self.sock = None
        self.heard = False          # the autopilot's first HEARTBEAT came: the simulator may speak
        self.autopilot = None       # its system id
        self.intervals = {}
        self.bad_packets = self.foreign = self.mavlink1 = self.excess = 0
        self._buf = bytearray()
        self._next_hb = 0.0
        self._next_accept = 0.0
        self._last_sample = None    # the simulation time (us) of the last sample sent
        self._hsq_due = None        # the next HIL_STATE_QUATERNION's time on its interval's grid
        self._since = 0.0           # when the present client connected
        self.session = 0            # counts the autopilots heard: a new one is sent the present sample
        self.log(f"sitl: PX4 simulator interface: TCP server on {host}:{port}, waiting for the autopilot")

    @property
    def local_port(self) -> int:
        return self.ls.getsockname()[1]

    @property
    def connected(self) -> bool:
        return self.sock is not None and self.heard

    def fileno(self):
        return (self.sock or self.ls).fileno()

    def _accept(self):
        try:
            s, addr = self.ls.accept()
        except (BlockingIOError, InterruptedError):
            return
        if self.sock is not None:           # one autopilot at a time
            self.foreign += 1
            s.close()
            return
        s.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        s.setblocking(False)
        self.sock, self.heard = s, False
        self._buf.clear()
        self._since = time.monotonic()
        self.log(f"sitl: autopilot connected from {addr[0]}:{addr[1]}")

    def _drop(self, why: str):
        self.log(f"sitl: autopilot {why}; waiting for the next")
        try:
            self.sock.close()
        except OSError:
            pass
        self.sock, self.heard = None, False

    def send_bytes(self, buf: bytes) -> bool:
        if not self.connected:
            return False
        buf = self._on_interface_clock(buf)
        return self._sendall(buf)

    def _on_interface_clock(self, buf: bytes) -> bytes:
        """The timed frames of a datagram moved by BASE_US; the last one's time kept."""
        out, i = [], 0
        while i + 12 <= len(buf) and buf[i] == mavlink.PROTOCOL_MARKER_V2:
            n = 12 + buf[i + 1] + (13 if buf[i + 2] & 0x01 else 0)
            frame = buf[i:i + n]
            msgid = frame[7] | (frame[8] << 8) | (frame[9] << 16)
            i += n
            if msgid in TIMED or msgid == mavlink.MAVLINK_MSG_ID_ODOMETRY:
                t = int.from_bytes(frame[10:18].ljust(8, b"\0"), "little")
                if msgid == HSQ and not self._hsq_wanted(t):
                    continue
                self._last_sample = t
                frame = _retimed(frame, BASE_US)
            out.append(frame)
        return b"".join(out) + buf[i:]

    def _hsq_wanted(self, t: int) -> bool:
        """Whether the ground truth of time t goes out, at the interval the autopilot asked."""
        iv = self.intervals.get(HSQ, 0)
        if iv == 0:
            return True
        if iv < 0:
            return False
        if self._hsq_due is None or t < self._hsq_due - iv:     # the first, or the clock went back
            self._hsq_due = t
        if t < self._hsq_due:
            return False
        self._hsq_due += iv * (1 + (t - self._hsq_due) // iv)
        return True

    def recv_raw(self):
        """The autopilot's frames waiting now, one per datagram."""
        if self.sock is None or time.monotonic() >= self._next_accept:
            self._next_accept = time.monotonic() + 0.5      # (a second client: refused within 0.5 s)
            self._accept()
        if self.sock is None:
            return []
        if not self.heard and time.monotonic() - self._since > SILENT_S:
            self._drop(f"said nothing (no HEARTBEAT) for {SILENT_S:g} s: dropped")
            return []
        if not self._read():
            return []
        out = []
        for msgid, frame in split_frames(self._buf, self, CHECKED):
            if msgid == mavlink.MAVLINK_MSG_ID_HEARTBEAT:
                if not self.heard:
                    self.heard, self.autopilot = True, frame[5]
                    self.session += 1
                    self.log(f"sitl: autopilot {frame[5]} heard; the simulation "
                             + ("starts" if self.session == 1 else "goes on with it"))
            elif msgid == mavlink.MAVLINK_MSG_ID_COMMAND_LONG:
                self._command(frame)
            elif msgid == ANSWER and self._last_sample is not None:
                # on an ordered stream an answer is to the last sample: stamped with its time (PX4
                # stamps its own clock, which its lockstep set from that sample's, moved by BASE_US)
                t = int.from_bytes(frame[10:18].ljust(8, b"\0"), "little")
                out.append(_retimed(frame, self._last_sample - t))
            else:
                out.append(frame)
        now = time.monotonic()
        if self.connected and now >= self._next_hb:
            self._next_hb = now + HEARTBEAT_S
            self.send(self.mav.heartbeat_encode(mavlink.MAV_TYPE_GENERIC, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0))
        return out

    def _command(self, frame: bytes):
        for m in self.parse(frame):
            if m.get_type() == "COMMAND_LONG" and m.command == mavlink.MAV_CMD_SET_MESSAGE_INTERVAL:
                msg, iv = m.param1, m.param2
                ok = (all(x == x and abs(x) < 1e12 for x in (msg, iv)) and msg == int(msg) and 0 <= msg < 1 << 24
                      and -1 <= iv < 1 << 31)
                if ok:      # a message id (24 bits) and an interval in us (-1 none, 0 the default)
                    self.intervals[int(msg)] = int(round(iv))
                    if int(msg) == HSQ:
                        self._hsq_due = None
                self.send(self.mav.command_ack_encode(
                    m.command, mavlink.MAV_RESULT_ACCEPTED if ok else mavlink.MAV_RESULT_DENIED, 0, 0,
                    m.get_srcSystem(), m.get_srcComponent()))

    def close(self):
        for s in (self.sock, self.ls):
            try:
                if s is not None:
                    s.close()
            except OSError:
                pass
