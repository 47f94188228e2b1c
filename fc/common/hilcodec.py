"""A lean MAVLink 2 codec for the two HIL messages of the 1 kHz lockstep.

pymavlink builds a message object per packet; on the HIL link that costs ~25 us a message. This
packs and parses ODOMETRY and HIL_ACTUATOR_CONTROLS (thrust and torques, or motor outputs) in compiled kernels (fc/common/jit.py) that write
and read the wire bytes directly: wire order, float32 fields, MAVLink 2 trailing-zero
truncation, CRC-16/MCRF4XX with the message's CRC extra. The frames are byte for byte
pymavlink's (tests/test_frames_hil.py). Anything else on the link is left to pymavlink.
`frame` (struct + fastcrc) frames any other message the same way.
"""
from __future__ import annotations

import struct

from fastcrc import crc16
from pymavlink.dialects.v20 import common as mavlink

import numpy as np

from . import frames
from .jit import kernel

_ODO = mavlink.MAVLink_odometry_message
_ACT = mavlink.MAVLink_hil_actuator_controls_message
_ODO_S = struct.Struct("<Qfff4fffffff21f21fBBBBb")
_ACT_S = struct.Struct("<QQ16fB")
assert _ODO_S.format == _ODO.unpacker.format and _ACT_S.format == _ACT.unpacker.format
_HDR = struct.Struct("<BBBBBBBHB")
_mcrf4xx = crc16.mcrf4xx


def frame(seq: int, sysid: int, compid: int, msgid: int, crc_extra: int, payload: bytes) -> bytes:
    """One unsigned MAVLink 2 frame around a full-length payload, as pymavlink builds it."""
    n = len(payload)
    while n > 1 and payload[n - 1] == 0:    # MAVLink 2 truncates trailing zeros (keeps 1)
        n -= 1
    payload = payload[:n]
    hdr = _HDR.pack(0xFD, n, 0, 0, seq, sysid, compid, msgid & 0xFFFF, msgid >> 16)
    crc = _mcrf4xx(hdr[1:] + payload + bytes((crc_extra,)), 0xFFFF)
    return hdr + payload + _CRC.pack(crc)


_CRC = struct.Struct("<H")


ODO_ID, ODO_CRC, ODO_SIZE = 331, _ODO.crc_extra, _ODO_S.size          # 233-byte payload
# a state the FC takes: |position| <= 1e6 m, |velocity| <= 1e4 m/s, |angle| <= 4 rad (they come
# from a quaternion), |rate| <= 1e4 rad/s, each component (paper frame; state order x, v, eta, eta')
STATE_LIMITS = (1e6, 1e4, 4.0, 1e4)
# the simulation time a state may carry: what the ground station's time_boot_ms (uint32 ms) can
# say, 49.7 days; a later one would freeze it (and, further, overflow the FC's own clock)
TIME_MAX_US = (1 << 32) * 1000 - 1
ACT_ID, ACT_CRC, ACT_SIZE = 93, _ACT.crc_extra, _ACT_S.size           # 81-byte payload


@kernel
def _crc(buf, a, b, extra):
    """CRC-16/MCRF4XX of buf[a:b] followed by the CRC extra byte (MAVLink's X.25)."""
    crc = 0xFFFF
    for i in range(a, b + 1):
        c = np.int64(buf[i]) if i < b else np.int64(extra)
        t = (c ^ (crc & 0xFF)) & 0xFF
        t = (t ^ (t << 4)) & 0xFF
        crc = ((crc >> 8) ^ (t << 8) ^ (t << 3) ^ (t >> 4)) & 0xFFFF
    return crc


@kernel
def finish_at(out, o, pay, size, seq, sysid, compid, msgid, extra):
    """Frame the payload pay[:size] into out from offset o; returns the frame's end."""
    n = size
    while n > 1 and pay[n - 1] == 0:        # MAVLink 2 truncates trailing zeros (keeps 1)
        n -= 1
    out[o] = 0xFD
    out[o + 1] = n
    out[o + 2] = 0
    out[o + 3] = 0
    out[o + 4] = seq & 0xFF
    out[o + 5] = sysid
    out[o + 6] = compid
    out[o + 7] = msgid & 0xFF
    out[o + 8] = (msgid >> 8) & 0xFF
    out[o + 9] = msgid >> 16
    for i in range(n):
        out[o + 10 + i] = pay[i]
    crc = _crc(out, o + 1, o + 10 + n, extra)
    out[o + 10 + n] = crc & 0xFF
    out[o + 11 + n] = crc >> 8
    return o + 12 + n


@kernel
def _finish(out, pay, size, seq, sysid, compid, msgid, extra):
    """Frame the payload pay[:size] into out; returns the frame length."""
    return finish_at(out, 0, pay, size, seq, sysid, compid, msgid, extra)


@kernel
def _put_u64(pay, off, v):
    for i in range(8):
        pay[off + i] = (v >> (8 * i)) & 0xFF


@kernel
def _get_u64(pay, off):
    v = 0
    for i in range(8):
        v |= np.int64(pay[off + i]) << (8 * i)
    return v


@kernel("int64(uint8[:], uint8[:], float32[:], int64, int64, int64, int64, UniTuple(float64, 12))")
def pack_state(out, pay, f32, seq, sysid, compid, time_usec, s):
    """ODOMETRY frame of paper-frame state s into out; pay (ODO_SIZE + 3 bytes) is scratch and
    f32 = pay[8:232].view(float32). Returns the frame length."""
    o = frames.odometry_from_state(s)
    _put_u64(pay, 0, time_usec)
    for i in range(13):
        f32[i] = o[i]
    f32[13] = np.nan                  # covariances unknown: NaN in the first element
    for i in range(14, 34):
        f32[i] = 0.0
    f32[34] = np.nan
    for i in range(35, 55):
        f32[i] = 0.0
    pay[228] = 1                      # frame_id, child_frame_id: MAV_FRAME_LOCAL_NED
    pay[229] = 1
    pay[230] = 0                      # reset_counter
    pay[231] = 0                      # estimator_type: MAV_ESTIMATOR_TYPE_UNKNOWN
    pay[232] = 100                    # quality
    return _finish(out, pay, ODO_SIZE, seq, sysid, compid, ODO_ID, ODO_CRC)


@kernel("int64(uint8[:], uint8[:], float32[:], int64, int64, int64, int64, UniTuple(float64, 4), boolean)")
def pack_controls(out, pay, f32, seq, sysid, compid, time_usec, u, armed):
    """HIL_ACTUATOR_CONTROLS frame of paper-frame input u into out; f32 = pay[16:80].view."""
    tr, tp, ty = frames.torque_to_ned(u[1], u[2], u[3])
    _put_u64(pay, 0, time_usec)
    _put_u64(pay, 8, 1)               # flags: HIL_ACTUATOR_CONTROLS_FLAGS_LOCKSTEP
    f32[0] = u[0]
    f32[1] = tr
    f32[2] = tp
    f32[3] = ty
    for i in range(4, 16):
        f32[i] = 0.0
    pay[80] = 128 if armed else 0     # mode: MAV_MODE_FLAG_SAFETY_ARMED
    return _finish(out, pay, ACT_SIZE, seq, sysid, compid, ACT_ID, ACT_CRC)


@kernel("int64(uint8[:], uint8[:], float32[:], int64, int64, int64, int64, float64[:], boolean)")
def pack_motors(out, pay, f32, seq, sysid, compid, time_usec, cmd, armed):
    """HIL_ACTUATOR_CONTROLS frame of the motor outputs cmd (0..1, the airframe's motor order,
    as PX4 sends them) into out; the other controls 0. f32 = pay[16:80].view."""
    _put_u64(pay, 0, time_usec)
    _put_u64(pay, 8, 1)               # flags: HIL_ACTUATOR_CONTROLS_FLAGS_LOCKSTEP
    n = len(cmd)
    for i in range(16):
        f32[i] = cmd[i] if i < n else 0.0
    pay[80] = 128 if armed else 0     # mode: MAV_MODE_FLAG_SAFETY_ARMED
    return _finish(out, pay, ACT_SIZE, seq, sysid, compid, ACT_ID, ACT_CRC)


@kernel
def _payload_k(buf, pay, msgid, size, extra):
    """Copy the zero-padded payload of a single-frame MAVLink 2 datagram with this msgid into
    pay; False if the datagram is something else (or signed, or its CRC fails)."""
    if len(buf) < 12 or buf[0] != 0xFD or (buf[2] & 0x01) != 0:
        return False
    n = np.int64(buf[1])
    if len(buf) != 12 + n or n > size:
        return False
    if (np.int64(buf[7]) | (np.int64(buf[8]) << 8) | (np.int64(buf[9]) << 16)) != msgid:
        return False
    crc = _crc(buf, 1, 10 + n, extra)
    if crc != (np.int64(buf[10 + n]) | (np.int64(buf[11 + n]) << 8)):
        return False
    for i in range(n):
        pay[i] = buf[10 + i]
    for i in range(n, size):
        pay[i] = 0
    return True


RO = "Array(uint8, 1, 'C', readonly=True)"       # a datagram, as np.frombuffer gives it


@kernel("Tuple((int64, int64, UniTuple(float64, 12)))(" + RO + ", uint8[:], float32[:])")
def unpack_state(buf, pay, f32):
    """ODOMETRY datagram -> (code, time_usec, paper-frame state): code 0 not an ODOMETRY frame,
    1 good, 2 frames other than LOCAL_NED / LOCAL_NED, 3 non-finite or out-of-range values
    (STATE_LIMITS, a time beyond TIME_MAX_US)."""
    z = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    if not _payload_k(buf, pay, ODO_ID, ODO_SIZE, ODO_CRC):
        return 0, 0, z
    if pay[228] != 1 or pay[229] != 1:
        return 2, 0, z
    o = (np.float64(f32[0]), np.float64(f32[1]), np.float64(f32[2]), np.float64(f32[3]),
         np.float64(f32[4]), np.float64(f32[5]), np.float64(f32[6]), np.float64(f32[7]),
         np.float64(f32[8]), np.float64(f32[9]), np.float64(f32[10]), np.float64(f32[11]),
         np.float64(f32[12]))
    for i in range(13):
        if not np.isfinite(o[i]):
            return 3, 0, z
    if o[3] == 0.0 and o[4] == 0.0 and o[5] == 0.0 and o[6] == 0.0:
        return 3, 0, z
    s = frames.state_from_odometry(o)
    for i in range(12):
        if not np.isfinite(s[i]) or abs(s[i]) > STATE_LIMITS[i // 3]:
            return 3, 0, z
    tu = _get_u64(pay, 0)
    if tu < 0 or tu > TIME_MAX_US:      # (a uint64 beyond int64 reads negative)
        return 3, 0, z
    return 1, tu, s


@kernel("Tuple((int64, int64, UniTuple(float64, 4), boolean))(" + RO + ", uint8[:], float32[:])")
def unpack_controls(buf, pay, f32):
    """HIL_ACTUATOR_CONTROLS datagram -> (code, time_usec, paper-frame input, armed): code 0
    not such a frame, 1 good, 3 non-finite values."""
    z = (0.0, 0.0, 0.0, 0.0)
    if not _payload_k(buf, pay, ACT_ID, ACT_SIZE, ACT_CRC):
        return 0, 0, z, False
    tphi, ttheta, tpsi = frames.torque_from_ned(np.float64(f32[1]), np.float64(f32[2]),
                                                np.float64(f32[3]))
    u = (np.float64(f32[0]), tphi, ttheta, tpsi)
    for i in range(4):
        if not np.isfinite(u[i]):
            return 3, 0, z, False
    return 1, _get_u64(pay, 0), u, (pay[80] & 128) != 0


@kernel("Tuple((int64, int64, boolean))(" + RO + ", uint8[:], float32[:], float64[:])")
def unpack_motors(buf, pay, f32, cmd):
    """HIL_ACTUATOR_CONTROLS datagram -> (code, time_usec, armed), the first len(cmd) controls
    (motor outputs) in cmd: code 0 not such a frame, 1 good, 3 a motor output non-finite or
    outside -1..1 (the message's range: thrust in newtons is not a motor output)."""
    if not _payload_k(buf, pay, ACT_ID, ACT_SIZE, ACT_CRC):
        return 0, 0, False
    for i in range(len(cmd)):
        c = np.float64(f32[i])
        if not (c >= -1.0 and c <= 1.0):
            return 3, 0, False
        cmd[i] = c
    return 1, _get_u64(pay, 0), (pay[80] & 128) != 0


def _scratch(size: int, off: int, nf: int):
    pay = np.zeros(size + 3, np.uint8)
    return pay, pay[off:off + 4 * nf].view(np.float32)


class Codec:
    """One endpoint's sender ids and sequence counter, and its buffers."""
    __slots__ = ("sysid", "compid", "seq", "_out", "_sp", "_sf", "_cp", "_cf")

    def __init__(self, sysid: int, compid: int):
        self.sysid, self.compid, self.seq = sysid, compid, 0
        self._out = np.zeros(12 + ODO_SIZE, np.uint8)
        self._sp, self._sf = _scratch(ODO_SIZE, 8, 55)
        self._cp, self._cf = _scratch(ACT_SIZE, 16, 16)

    @property
    def tx_buffers(self):
        """The answer's frame and the HIL_ACTUATOR_CONTROLS scratch, for a kernel that packs it."""
        return self._out, self._cp, self._cf

    def state(self, time_usec: int, s) -> bytes:
        """Paper-frame state -> ODOMETRY frame (same as fc.common.hil.encode_state)."""
        n = pack_state(self._out, self._sp, self._sf, self.seq, self.sysid, self.compid,
                       time_usec, tuple(s))
        self.seq = (self.seq + 1) & 0xFF
        return self._out[:n].tobytes()

    def controls(self, time_usec: int, u, armed: bool) -> bytes:
        """Paper-frame input -> HIL_ACTUATOR_CONTROLS frame (same as fc.common.hil.encode_controls)."""
        n = pack_controls(self._out, self._cp, self._cf, self.seq, self.sysid, self.compid,
                          time_usec, tuple(u), armed)
        self.seq = (self.seq + 1) & 0xFF
        return self._out[:n].tobytes()

    def motors(self, time_usec: int, cmd, armed: bool) -> bytes:
        """Motor outputs 0..1 -> HIL_ACTUATOR_CONTROLS frame (same as fc.common.hil.encode_motors)."""
        n = pack_motors(self._out, self._cp, self._cf, self.seq, self.sysid, self.compid,
                        time_usec, np.asarray(cmd, dtype=np.float64), armed)
        self.seq = (self.seq + 1) & 0xFF
        return self._out[:n].tobytes()


_RX_STATE = _scratch(ODO_SIZE, 8, 55)
_RX_CONTROLS = _scratch(ACT_SIZE, 16, 16)
RX_STATE = _RX_STATE            # (a kernel's parse scratch: fc/exchange.py)


def parse_state(buf: bytes):
    """ODOMETRY datagram -> (time_usec, paper-frame state), None if the datagram is something
    else (let pymavlink have it); ValueError for a valid frame with unusable content."""
    code, tu, s = unpack_state(np.frombuffer(buf, np.uint8), *_RX_STATE)
    if code == 1:
        return tu, s
    if code == 0:
        return None
    if code == 2:
        p = _RX_STATE[0]
        raise ValueError(f"ODOMETRY frames {p[228]}/{p[229]}: expected LOCAL_NED/LOCAL_NED")
    raise ValueError("ODOMETRY carries non-finite or out-of-range values")


def parse_controls(buf: bytes):
    """HIL_ACTUATOR_CONTROLS datagram -> (time_usec, paper-frame input, armed), or None."""
    code, tu, u, armed = unpack_controls(np.frombuffer(buf, np.uint8), *_RX_CONTROLS)
    if code == 1:
        return tu, u, armed
    if code == 0:
        return None
    raise ValueError("HIL_ACTUATOR_CONTROLS carries non-finite values")


def parse_motors(buf: bytes, n: int):
    """HIL_ACTUATOR_CONTROLS datagram -> (time_usec, the first n motor outputs, armed), or None."""
    cmd = np.zeros(n)
    code, tu, armed = unpack_motors(np.frombuffer(buf, np.uint8), *_RX_CONTROLS, cmd)
    if code == 1:
        return tu, cmd, armed
    if code == 0:
        return None
    raise ValueError(MOTOR_RANGE)


MOTOR_RANGE = ("HIL_ACTUATOR_CONTROLS motor outputs non-finite or outside -1..1 (does the FC fly "
               "this airframe? its CA_ROTOR_COUNT and CA_ROTOR* parameters)")
