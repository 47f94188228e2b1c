"""The HIL link as PX4 has it with its simulators (PX4's Simulator MAVLink API): the simulator is a
TCP server (port 4560 by default), the autopilot connects to it (`fcu --hil tcp:HOST:PORT`).

The byte stream is cut into MAVLink frames (MAVLink 1 or 2, checked by their CRC; a byte that
starts no valid frame is skipped and counted). The node takes datagrams, as the UDP link gives
them, so the frames are grouped as one: each HIL_SENSOR with the HIL_GPS and HIL_STATE_QUATERNION
that came since the last (fc/common/sensorcodec.py reads such a group as our own simulator's
datagram); every other frame on its own.

The simulator's clock may start anywhere (jMAVSim's at the Unix epoch in microseconds): the
session's clock starts at its first sample, so the FC's times (and time_boot_ms) run from 0; the
offset is taken from the time fields coming in and added back to HIL_ACTUATOR_CONTROLS going out
(each frame's CRC recomputed).

The autopilot speaks first: a HEARTBEAT on connecting and every second (PX4 sends it; jMAVSim
sends nothing before it and zeroes its motors on a HEARTBEAT that does not say armed), its
base_mode armed bit from `armed()`, which the node sets. A lost connection is said and retried
every RETRY s; the node's session logic sees a new simulator.
"""
from __future__ import annotations

import socket
import struct
import threading
import time

from pymavlink.dialects.v20 import common as mavlink

from .hil import make_mav
from .link import MAX_PER_READ, _yield, parse_datagram

RETRY = 0.5                 # s between connection attempts
HEARTBEAT_S = 1.0           # s between the autopilot's heartbeats on this link
GROUPED = (mavlink.MAVLINK_MSG_ID_HIL_GPS, mavlink.MAVLINK_MSG_ID_HIL_STATE_QUATERNION)
TIMED = (mavlink.MAVLINK_MSG_ID_HIL_SENSOR,) + GROUPED        # time_usec first in their payloads
ANSWER = mavlink.MAVLINK_MSG_ID_HIL_ACTUATOR_CONTROLS
MAX_BUFFER = 1 << 20        # bytes kept unparsed at most (a stream of garbage is dropped)
# frames the FC's kernels check themselves (sensorcodec, hilcodec): not CRC-checked twice
CHECKED = frozenset(TIMED + (mavlink.MAVLINK_MSG_ID_ODOMETRY,))


def parse_tcp(url: str):
    """'tcp:127.0.0.1:4560' -> ('127.0.0.1', 4560); ValueError otherwise."""
    parts = str(url).split(":")
    if len(parts) != 3 or parts[0] != "tcp" or not parts[2].isdigit() or not 0 < int(parts[2]) < 65536:
        raise ValueError(f"bad endpoint {url!r}: expected tcp:HOST:PORT (a simulator's TCP server)")
    return parts[1] or "127.0.0.1", int(parts[2])


def _frame_length(buf, i: int) -> int:
    """The length of the frame starting at buf[i] (0: not a start byte; -1: header incomplete)."""
    if buf[i] == mavlink.PROTOCOL_MARKER_V2:
        if i + 3 > len(buf):
            return -1
        return 12 + buf[i + 1] + (13 if buf[i + 2] & 0x01 else 0)
    if buf[i] == mavlink.PROTOCOL_MARKER_V1:
        if i + 2 > len(buf):
            return -1
        return 8 + buf[i + 1]
    return 0


def _crc_ok(frame: bytes) -> tuple:
    """(valid, message id) of one whole frame."""
    v2 = frame[0] == mavlink.PROTOCOL_MARKER_V2
    n = frame[1]
    msgid = (frame[7] | (frame[8] << 8) | (frame[9] << 16)) if v2 else frame[5]
    cls = mavlink.mavlink_map.get(msgid)
    if cls is None:
        return False, msgid
    hdr = 10 if v2 else 6
    crc = mavlink.x25crc(frame[1:hdr + n])
    crc.accumulate(struct.pack("B", cls.crc_extra))
    return crc.crc == struct.unpack("<H", frame[hdr + n:hdr + n + 2])[0], msgid


def split_frames(buf: bytearray, link, checked_downstream=frozenset()):
    """The whole frames at the start of buf, removed from it: [(message id, frame)], MAVLink 2
    only (MAVLink 1 frames counted in link.mavlink1 and dropped; a byte that starts no valid
    frame skipped and counted in link.bad_packets). A frame whose message id is in
    checked_downstream is not CRC-checked here: its parser checks it (the kernels' codecs)."""
    out = []
    i, end = 0, len(buf)
    if end > 10 and buf[0] == mavlink.PROTOCOL_MARKER_V2 and not buf[2] & 0x01 and buf[1] + 12 == end:
        msgid = buf[7] | (buf[8] << 8) | (buf[9] << 16)     # the common case: one whole frame
        if msgid in checked_downstream:
            frame = bytes(buf)
            buf.clear()
            return [(msgid, frame)]
    while i < end:
        n = _frame_length(buf, i)
        if n == 0:
            i += 1
            link.bad_packets += 1
            continue
        if n < 0 or i + n > end:
            break
        v2 = buf[i] == mavlink.PROTOCOL_MARKER_V2
        msgid = (buf[i + 7] | (buf[i + 8] << 8) | (buf[i + 9] << 16)) if v2 else buf[i + 5]
        frame = bytes(buf[i:i + n])
        if msgid not in checked_downstream or not v2:
            ok, msgid = _crc_ok(frame)
            if not ok:
                i += 1
                link.bad_packets += 1
                continue
        i += n
        if v2:
            out.append((msgid, frame))
        else:
            link.mavlink1 += 1
    del buf[:i]
    if len(buf) > MAX_BUFFER:
        link.bad_packets += 1
        buf.clear()
    return out


def _retimed(frame: bytes, delta: int) -> bytes:
    """A MAVLink 2 frame whose payload starts with a uint64 time_usec, that time moved by delta
    us, its CRC recomputed (a truncated payload is padded to the 8 bytes first)."""
    n = frame[1]
    payload = bytearray(frame[10:10 + n])
    if n < 8:
        payload += bytes(8 - n)
    t = struct.unpack_from("<Q", payload, 0)[0]
    struct.pack_into("<Q", payload, 0, max(0, min(t + delta, (1 << 64) - 1)))
    head = bytearray(frame[:10])
    head[1] = len(payload)
    head[2] &= ~0x01 & 0xFF           # re-framed unsigned: the signature no longer holds
    msgid = frame[7] | (frame[8] << 8) | (frame[9] << 16)
    crc = mavlink.x25crc(bytes(head[1:]) + bytes(payload))
    crc.accumulate(struct.pack("B", mavlink.mavlink_map[msgid].crc_extra))
    return bytes(head) + bytes(payload) + struct.pack("<H", crc.crc)


class StreamLink:
    """What both ends of a TCP HIL link share: the UdpLink interface the loops use around each
    one's recv_raw and send_bytes (sockets and streams their own)."""

    def send(self, msg) -> bool:
        """Pack a pymavlink message with this end's ids and sequence, and send it."""
        self.mav.send(msg)
        return self.send_bytes(self.sink.buf)

    def poll(self, spin: float):
        data = self.recv_raw()
        if data or spin <= 0:
            return data
        end = time.perf_counter() + spin
        while True:
            _yield()                # as the UDP link: another lockstep process may need the core
            data = self.recv_raw()
            if data or time.perf_counter() >= end:
                return data

    def _sendall(self, buf: bytes) -> bool:
        lock = getattr(self, "_send_lock", None)
        try:
            if lock is None:
                self.sock.sendall(buf)
            else:
                with lock:              # a heartbeat from the watchdog thread never splits a frame
                    self.sock.sendall(buf)
            return True
        except (BlockingIOError, InterruptedError):
            return False
        except OSError as e:
            self._drop(f"lost ({e.strerror or e})")
            return False

    def _read(self) -> bool:
        """What the socket holds now, into self._buf; False if the connection was lost (said and
        dropped by the end's _drop)."""
        for _ in range(MAX_PER_READ):
            try:
                chunk = self.sock.recv(1 << 16)
            except (BlockingIOError, InterruptedError):
                break
            except OSError as e:
                self._drop(f"lost ({e.strerror or e})")
                return False
            if not chunk:
                self._drop("closed the connection")
                return False
            self._buf += chunk
            if len(chunk) < 1 << 16:
                break               # the socket is drained: no second call to learn it
        return True

    def from_peer(self, i: int) -> bool:      # one peer, always
        return True

    def accept(self, i: int) -> bool:
        return True

    def parse(self, data: bytes):
        try:
            msgs, _ = parse_datagram(self.mav, data)
        except Exception:
            self.bad_packets += 1
            return []
        return [m for m in msgs if m.get_type() != "BAD_DATA"]


class TcpSimLink(StreamLink):
    """The FC's end of a simulator's TCP server; the interface of fc.common.link.UdpLink that
    the node uses."""

    kind = "tcp"

    def __init__(self, url: str, sysid: int, compid: int, log=print, clock=time.monotonic):
        self.url = url
        host, self.port = parse_tcp(url)
        try:
            self.host = socket.gethostbyname(host)
        except OSError:
            raise ValueError(f"bad endpoint {url!r}: unknown host {host!r}") from None
        self.peer = (self.host, self.port)
        self.log, self.clock = log, clock
        self.mav, self.sink = make_mav(sysid, compid)
        self.armed = lambda: False
        self.relock, self.fixed = 2.0, True
        self.bad_packets = self.foreign = self.mavlink1 = self.excess = 0
        self.sock = None
        self._idle = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)     # never readable
        self._connected = False
        self._next_try = 0.0
        self._next_hb = 0.0
        self._hb_mav, self._hb_sink = make_mav(sysid, compid)
        self._hb_lock = threading.Lock()
        self._send_lock = threading.Lock()
        self._closed = False
        threading.Thread(target=self._watchdog, name="hil-heartbeat", daemon=True).start()
        self._buf = bytearray()
        self._pending = []          # HIL_GPS / HIL_STATE_QUATERNION frames waiting for their HIL_SENSOR
        self._t0 = None             # the simulator's time of its first sample (us)
        self._said_down = False
        self._had_session = self._said_armed = False
        self._connect()

    # ---------------------------------------------------------------- connection
    @property
    def local_port(self) -> int:
        return self.sock.getsockname()[1] if self._connected else 0

    def fileno(self):
        return self.sock.fileno() if self._connected else self._idle.fileno()

    def _connect(self):
        now = self.clock()
        if now < self._next_try:
            return
        if self._had_session and self.armed():     # the session is its simulator: armed, no other
            if not self._said_armed:
                self._said_armed = True
                self.log(f"fcu: armed: the simulator's connection at {self.url} is gone and no other is taken "
                         "until the vehicle is disarmed (COM_HIL_LOSS_T)")
            return
        self._said_armed = False
        self._next_try = now + RETRY
        s = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        s.settimeout(0.2)
        try:
            s.connect(self.peer)
        except OSError as e:
            s.close()
            if not self._said_down:
                self._said_down = True
                self.log(f"fcu: no simulator at {self.url} yet ({e.strerror or e}); trying every {RETRY:g} s")
            return
        s.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        s.setblocking(False)
        self.sock, self._connected, self._said_down, self._had_session = s, True, False, True
        self._buf.clear()
        self._pending.clear()
        self._t0 = None
        self.log(f"fcu: connected to the simulator at {self.url}")
        self._heartbeat(now, force=True)
        # its ground truth with every sample it steps (PX4 asks every 5 ms: EST_TRUTH flies it)
        self.send(self.mav.command_long_encode(0, 0, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 0,
                                               mavlink.MAVLINK_MSG_ID_HIL_STATE_QUATERNION, 1000, 0, 0, 0, 0, 0))

    def _drop(self, why: str):
        self.log(f"fcu: simulator at {self.url} {why}; reconnecting")
        try:
            self.sock.close()
        except OSError:
            pass
        self._connected = False
        self._next_try = self.clock() + RETRY

    def _heartbeat(self, now: float, force: bool = False):
        """The autopilot's HEARTBEAT when one is due (its own encoder and sequence: the watchdog
        thread sends it too, while the loop is held up)."""
        with self._hb_lock:
            if now < self._next_hb and not force:
                return
            self._next_hb = now + HEARTBEAT_S
            base = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | mavlink.MAV_MODE_FLAG_HIL_ENABLED
            armed = self.armed()
            if armed:
                base |= mavlink.MAV_MODE_FLAG_SAFETY_ARMED
            self._hb_mav.send(self._hb_mav.heartbeat_encode(
                mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_PX4, base, 0,
                mavlink.MAV_STATE_ACTIVE if armed else mavlink.MAV_STATE_STANDBY))
            self._sendall(bytes(self._hb_sink.buf))

    def _watchdog(self):
        """A heartbeat every second also while the loop is held up (a first call compiling, a
        busy machine): jMAVSim resets its lockstep after 3 s without one."""
        while not self._closed:
            time.sleep(0.25)
            now = self.clock()
            if self._connected and now >= self._next_hb + 0.25:
                try:
                    self._heartbeat(now)
                except Exception:       # noqa: BLE001 - a watchdog must not die (the loop beats too)
                    pass

    # ---------------------------------------------------------------- sending
    def send_bytes(self, buf: bytes) -> bool:
        if not self._connected:
            return False
        if self._t0 and len(buf) > 10 and buf[0] == mavlink.PROTOCOL_MARKER_V2 and \
                (buf[7] | (buf[8] << 8) | (buf[9] << 16)) == ANSWER:
            buf = _retimed(buf, self._t0)        # back on the simulator's clock
        return self._sendall(buf)

    # ---------------------------------------------------------------- receiving
    def recv_raw(self):
        """The frames waiting now, as datagrams: each HIL_SENSOR with the sensor frames before it."""
        if not self._connected:
            self._connect()
            if not self._connected:
                return []
        now = self.clock()
        if now >= self._next_hb:
            self._heartbeat(now)
        if not self._read():
            return []
        return self._frames()

    def _frames(self):
        out = []
        for msgid, frame in split_frames(self._buf, self, CHECKED):
            if msgid in TIMED:
                if self._t0 is None:        # the session's clock starts at the first timed frame
                    self._t0 = struct.unpack_from("<Q", frame[10:10 + frame[1]] + bytes(8), 0)[0]
                if self._t0:
                    frame = _retimed(frame, -self._t0)
            if msgid in GROUPED:
                self._pending.append(frame)
                del self._pending[:-4]
            elif msgid == mavlink.MAVLINK_MSG_ID_HIL_SENSOR:
                out.append(b"".join(self._pending) + frame if self._pending else frame)
                self._pending.clear()
            else:
                out.append(frame)
        return out

    def close(self):
        self._closed = True
        for s in (self.sock, self._idle):
            try:
                if s is not None:
                    s.close()
            except OSError:
                pass


__all__ = ["StreamLink", "TcpSimLink", "parse_tcp", "split_frames"]
