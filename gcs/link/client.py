"""Ground-station side of the GCS link: parameters, missions and commands over pymavlink.

Written against the MAVLink microservice specifications, not against our FC alone: parameter
ints are encoded as the autopilot's AUTOPILOT_VERSION capabilities say (bytewise by default,
C-cast when MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST is set), missions use MISSION_ITEM_INT.
"""
from __future__ import annotations

import collections
import os
import select
import socket
import struct
import time

from fastcrc import crc16

os.environ.setdefault("MAVLINK20", "1")
from pymavlink import mavutil  # noqa: E402

mavutil.set_dialect("common")
mavlink = mavutil.mavlink
import fc.protocol_version  # noqa: E402,F401  (registers PROTOCOL_VERSION with the parser)
from fc.common.files import open_output  # noqa: E402
from fc.common.link import UdpLink, parse_datagram  # noqa: E402
from fc.modes import split  # noqa: E402
from fc.signing import enable, load_key, refresh  # noqa: E402
from gcs.errors import GcsError  # noqa: E402,F401  (the link's failures, raised here)
from gcs.link import mission_transfer  # noqa: E402

_MAP = mavlink.mavlink_map
_mcrf4xx = crc16.mcrf4xx

REAL32 = mavlink.MAV_PARAM_TYPE_REAL32
INT32 = mavlink.MAV_PARAM_TYPE_INT32


def f32(x):
    return struct.unpack("<f", struct.pack("<f", x))[0]


class _UdpConn:
    """The client's UDP transport, in place of pymavlink's (whose udpin binds with SO_REUSEADDR,
    so that any local process could bind the same port and read the telemetry, and which
    answers whoever sent the last datagram): bound exclusively (fc.common.link.UdpLink), the
    autopilot's address given (`peer`) or learnt from the first datagram that carries a valid
    MAVLink 2 message and kept while it talks; everyone else is dropped and counted."""

    def __init__(self, url, sysid, compid, peer=None):
        self.link = UdpLink(url, sysid, compid, peer=peer)
        self.port = self.link.sock
        self.mav = mavlink.MAVLink(self, srcSystem=sysid, srcComponent=compid)
        self._probe = mavlink.MAVLink(None)
        self.mav.robust_parsing = self._probe.robust_parsing = True     # bad frames: BAD_DATA
        self._waiting = collections.deque()

    def write(self, buf):
        self.link.send_bytes(bytes(buf))

    def recv(self) -> bytes:
        if not self._waiting:
            link = self.link
            for i, d in enumerate(link.recv_raw()):
                if not link.from_peer(i):       # open to an autopilot: only a valid message counts
                    msgs, _ = parse_datagram(self._probe, d)
                    if not any(m.get_type() != "BAD_DATA" and m.get_msgbuf()[0] == 0xFD for m in msgs) \
                            or not link.accept(i):
                        continue
                self._waiting.append(d)
        return self._waiting.popleft() if self._waiting else b""

    def close(self):
        self.link.close()


class Client:
    def __init__(self, url: str, sysid: int = 255, compid: int = 190, tlog: str | None = None,
                 log=print, signing_key: str | None = None, peer: tuple | None = None):
        """url: udpin:HOST:PORT (listen, as QGroundControl does on 14550) or udpout:HOST:PORT, or
        any other pymavlink connection string (tcp:, a serial device); peer (udpin): the
        autopilot's address, the only one heard (gcs.launcher.Pair.gcs_peer)."""
        self.url = url
        if url.split(":", 1)[0] in ("udpin", "udpout", "udp"):
            self.conn = _UdpConn(url, sysid, compid, peer)
        else:
            self.conn = mavutil.mavlink_connection(url, source_system=sysid, source_component=compid,
                                                   dialect="common")
        if signing_key:         # a key file (fc/signing.py): sign what we send, accept only signed
            key = load_key(signing_key)
            enable(self.conn.mav, key, read_only=())
            self.conn.mav.signing.link_id = 1
            if isinstance(self.conn, _UdpConn):     # only a signed message finds the autopilot
                enable(self.conn._probe, key, read_only=())
        try:
            self.conn.port.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 22)
        except Exception:
            pass
        self.tlog = tlog
        self.tlog_file = None
        if tlog:
            self.tlog_file = open_output(tlog, "telemetry log")
        self.received = 0
        self.log = log
        self.target = (1, 1)
        self.c_cast = False
        self.param_types = {}
        self.texts = []
        self._chunks = {}
        self._queue = collections.deque()
        self.bad_packets = 0
        self._next_beat = 0.0

    # -------------------------------------------------------------- receiving
    def recv(self, types=None, timeout=1.0, cond=None, linger=0.0):
        """Next message of the given types (and condition) within timeout, else None.
        Every packet received is logged (tlog); messages of other types are dropped.
        linger > 0: when the socket is empty, sleep that long and then take everything that
        came meanwhile, instead of waking for each datagram (for following a fast flight:
        fewer wake-ups of this process, more CPU left to the simulator and the FC)."""
        end = time.monotonic() + timeout
        want = None if types is None else set(types) | {"STATUSTEXT"}
        q = self._queue
        while True:
            self.beat()
            while q:
                m = q.popleft()
                t = m.get_type()
                if t == "STATUSTEXT":
                    self._statustext(m)
                if (types is None or t in types) and (cond is None or cond(m)):
                    return m
            left = end - time.monotonic()
            if left <= 0:
                return None
            data = self.conn.recv()
            if not data:
                if linger > 0:
                    time.sleep(min(left, linger))
                else:
                    select.select([self.conn.port], [], [], min(left, 0.2))
                continue
            self._datagram(data, want)

    def beat(self):
        """A ground station's HEARTBEAT (MAV_TYPE_GCS) once a second of wall time, as QGroundControl
        and MAVProxy send it: an autopilot's data-link loss failsafe (NAV_DLL_ACT) counts on it."""
        now = time.monotonic()
        if now >= self._next_beat:
            self._next_beat = now + 1.0
            refresh(self.conn.mav)          # a signing timestamp that keeps up with the clock
            try:
                self.conn.mav.heartbeat_send(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0,
                                             mavlink.MAV_STATE_ACTIVE)
            except OSError:
                pass

    def _datagram(self, data: bytes, want):
        """Split a datagram into MAVLink 2 frames; log each good one, parse only the wanted
        ones (pymavlink's message objects cost ~30 us each, the telemetry stream is ~300 a
        simulated second). Anything that is not plain MAVLink 2 goes to pymavlink whole."""
        p, n = 0, len(data)
        stamp = struct.pack(">Q", int(time.time() * 1e6))
        while p < n:
            if data[p] != 0xFD or p + 12 > n:
                break
            ln = data[p + 1]
            end = p + 12 + ln + (13 if data[p + 2] & 0x01 else 0)
            if end > n:
                break
            msgid = data[p + 7] | data[p + 8] << 8 | data[p + 9] << 16
            cls = _MAP.get(msgid)
            if cls is None or _mcrf4xx(data[p + 1:p + 10 + ln] + bytes((cls.crc_extra,)), 0xFFFF) \
                    != (data[p + 10 + ln] | data[p + 11 + ln] << 8):
                self.bad_packets += 1
                p = end
                continue
            frame = data[p:end]
            p = end
            self.received += 1
            if self.tlog_file is not None:   # .tlog: big-endian microseconds, then the packet
                self.tlog_file.write(stamp + frame)
            if want is None or cls.msgname in want:
                self._queue.extend(m for m in self._parse(frame) if m.get_type() != "BAD_DATA")
        if p < n:
            for m in self._parse(data[p:]):
                if m.get_type() == "BAD_DATA":
                    self.bad_packets += 1
                    continue
                self.received += 1
                if self.tlog_file is not None:
                    self.tlog_file.write(stamp + m.get_msgbuf())
                if want is None or m.get_type() in want:
                    self._queue.append(m)

    def _parse(self, data: bytes):
        """pymavlink's parser on these bytes alone (fc.common.link.parse_datagram)."""
        out, truncated = parse_datagram(self.conn.mav, data)
        self.bad_packets += truncated
        return out

    def _statustext(self, m):
        """Collect STATUSTEXT, joining the chunks of a long one (id != 0, chunk_seq)."""
        text = m.text if isinstance(m.text, str) else m.text.decode("ascii", "replace")
        if not getattr(m, "id", 0):
            self.texts.append(text)
            return
        parts = self._chunks.setdefault(m.id, {})
        parts[m.chunk_seq] = text
        if len(text) < 50:
            self.texts.append("".join(parts[k] for k in sorted(parts)))
            del self._chunks[m.id]

    def wait_heartbeat(self, timeout=15.0, alive=None):
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if alive is not None:
                alive()
            m = self.recv(["HEARTBEAT"], timeout=0.5,
                          cond=lambda m: m.type != mavlink.MAV_TYPE_GCS)
            if m is not None:
                self.target = (m.get_srcSystem(), m.get_srcComponent())
                self._next_beat = 0.0       # say hello at once (the first may have gone before it listened)
                self.beat()
                return m
        raise GcsError(f"no heartbeat from an autopilot on {self.url} within {timeout:g} s")

    def capabilities(self, timeout=2.0):
        """AUTOPILOT_VERSION capabilities (0 if the autopilot does not answer)."""
        for _ in range(3):
            self.command(mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION,
                         check=False, timeout=0.5)
            m = self.recv(["AUTOPILOT_VERSION"], timeout=timeout / 3)
            if m is not None:
                self.c_cast = bool(m.capabilities & mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST)
                return m.capabilities
        return 0

    # -------------------------------------------------------------- commands
    def command(self, cmd, p1=0, p2=0, p3=0, p4=0, p5=0, p6=0, p7=0, timeout=1.0, retries=3,
                check=True):
        ts, tc = self.target
        for conf in range(retries):
            self.conn.mav.command_long_send(ts, tc, cmd, conf, p1, p2, p3, p4, p5, p6, p7)
            m = self.recv(["COMMAND_ACK"], timeout=timeout, cond=lambda m: m.command == cmd)
            if m is not None:
                if check and m.result != mavlink.MAV_RESULT_ACCEPTED:
                    name = mavlink.enums["MAV_RESULT"][m.result].name if m.result in mavlink.enums["MAV_RESULT"] else m.result
                    why = f" ({self.texts[-1]})" if self.texts else ""
                    raise GcsError(f"command {mavlink.enums['MAV_CMD'][cmd].name} refused: {name}{why}")
                return m
        if check:
            raise GcsError(f"command {mavlink.enums['MAV_CMD'][cmd].name}: no COMMAND_ACK after {retries} tries")
        return None

    def sim_time_ms(self, timeout=1.0):
        """The autopilot's time since boot (ms; the simulation clock's on ours): SYSTEM_TIME asked
        for with MAV_CMD_REQUEST_MESSAGE. None without an answer."""
        self.command(mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAVLINK_MSG_ID_SYSTEM_TIME, timeout=timeout)
        m = self.recv(["SYSTEM_TIME"], timeout=timeout)
        return None if m is None else m.time_boot_ms

    def set_mode(self, mode: int):
        """A flight mode of fc/modes.py (PX4's custom-mode layout): DO_SET_MODE (base, main, sub)."""
        main, sub = split(mode)
        return self.command(mavlink.MAV_CMD_DO_SET_MODE, mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
                            main, sub)

    def arm(self, arm=True, force=False):
        return self.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1 if arm else 0,
                            21196 if force else 0)

    # -------------------------------------------------------------- parameters
    def _encode(self, value, ptype):
        if ptype in (REAL32,):
            return float(value)
        if self.c_cast:
            return float(int(value))
        return struct.unpack("<f", struct.pack("<i", int(value)))[0]

    def _decode(self, m):
        if m.param_type == REAL32 or self.c_cast:
            return m.param_value if m.param_type == REAL32 else int(m.param_value)
        return struct.unpack("<i", struct.pack("<f", m.param_value))[0]

    def fetch_params(self, timeout=10.0) -> dict:
        """PARAM_REQUEST_LIST, then PARAM_REQUEST_READ by index for anything missed."""
        ts, tc = self.target
        self.conn.mav.param_request_list_send(ts, tc)
        got, count = {}, None
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            m = self.recv(["PARAM_VALUE"], timeout=0.5)
            if m is None:
                if count is not None:
                    missing = [i for i in range(count) if i not in got]
                    if not missing:
                        break
                    for i in missing[:20]:
                        self.conn.mav.param_request_read_send(ts, tc, b"", i)
                continue
            count = m.param_count
            self.param_types[m.param_id] = m.param_type
            got[m.param_index] = (m.param_id, self._decode(m))
            if len(got) == count:
                break
        if count is None or len(got) != count:
            raise GcsError(f"parameter list incomplete: {len(got)} of {count}")
        return {name: v for name, v in (got[i] for i in sorted(got))}

    def set_param(self, name: str, value, ptype=None, retries=3, timeout=1.0):
        """PARAM_SET and check the PARAM_VALUE read-back; returns the value in force."""
        ts, tc = self.target
        ptype = ptype or self.param_types.get(name, REAL32)
        want = f32(value) if ptype == REAL32 else int(value)
        for _ in range(retries):
            self.conn.mav.param_set_send(ts, tc, name.encode(), self._encode(value, ptype), ptype)
            m = self.recv(["PARAM_VALUE"], timeout=timeout, cond=lambda m: m.param_id == name)
            if m is None:
                continue
            got = self._decode(m)
            if got != want:
                why = f": {self.texts[-1]}" if self.texts else ""
                raise GcsError(f"parameter {name}: set {value}, read back {got}{why}")
            return got
        raise GcsError(f"parameter {name}: no PARAM_VALUE after {retries} tries")

    # -------------------------------------------------------------- missions
    def upload_mission(self, items, timeout=3.0, progress=None):
        return mission_transfer.upload(self, items, timeout=timeout, progress=progress)

    def download_mission(self, timeout=2.0):
        return mission_transfer.download(self, timeout=timeout)

    def note(self, text: str, severity: int = mavlink.MAV_SEVERITY_INFO):
        """Write text into the tlog as this ground station's own STATUSTEXT (system 255), in
        50-character chunks with an id, as the FC chunks its own: what the ground station
        decided (a certificate) sits in the log beside what the vehicle said. Not sent."""
        if self.tlog_file is None:
            return
        raw = text.encode("utf-8")[:50 * 255]
        chunks = [raw[i:i + 50] for i in range(0, len(raw), 50)] or [b""]
        if len(chunks) > 1 and len(chunks[-1]) == 50:
            chunks.append(b"")          # the chunk without a terminator is not the last
        self._note_id = getattr(self, "_note_id", 0) % 65535 + 1
        stamp = struct.pack(">Q", int(time.time() * 1e6))
        for i, c in enumerate(chunks):
            m = mavlink.MAVLink_statustext_message(severity, c, self._note_id if len(chunks) > 1 else 0, i)
            self.tlog_file.write(stamp + m.pack(self.conn.mav))

    def close(self):
        if self.tlog_file is not None:
            self.tlog_file.close()
            self.tlog_file = None
        self.conn.close()
