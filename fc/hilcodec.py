"""A lean MAVLink 2 codec for the two HIL messages of the 1 kHz lockstep.

pymavlink builds a message object per packet; on the HIL link that costs ~25 us a message. This
packs and parses ODOMETRY and HIL_ACTUATOR_CONTROLS directly with struct (wire order, MAVLink 2
trailing-zero truncation, CRC-16/MCRF4XX with the message's CRC extra, through fastcrc as
pymavlink itself uses), and produces byte-for-byte the frames pymavlink would
(tests/test_frames_hil.py). Anything else on the link is left to pymavlink.
"""
from __future__ import annotations

import struct

from fastcrc import crc16
from pymavlink.dialects.v20 import common as mavlink

from . import frames

_ODO = mavlink.MAVLink_odometry_message
_ACT = mavlink.MAVLink_hil_actuator_controls_message
_ODO_S = struct.Struct("<Qfff4fffffff21f21fBBBBb")
_ACT_S = struct.Struct("<QQ16fB")
assert _ODO_S.format == _ODO.unpacker.format and _ACT_S.format == _ACT.unpacker.format
_HDR = struct.Struct("<BBBBBBBHB")
_NAN = float("nan")
_COV = (_NAN,) + (0.0,) * 20
_mcrf4xx = crc16.mcrf4xx
LOCAL_NED = mavlink.MAV_FRAME_LOCAL_NED
ARMED = mavlink.MAV_MODE_FLAG_SAFETY_ARMED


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


class Codec:
    """One endpoint's sender ids and sequence counter."""
    __slots__ = ("sysid", "compid", "seq")

    def __init__(self, sysid: int, compid: int):
        self.sysid, self.compid, self.seq = sysid, compid, 0

    def _frame(self, msgid: int, crc_extra: int, payload: bytes) -> bytes:
        buf = frame(self.seq, self.sysid, self.compid, msgid, crc_extra, payload)
        self.seq = (self.seq + 1) & 0xFF
        return buf

    def state(self, time_usec: int, s) -> bytes:
        """Paper-frame state -> ODOMETRY frame (same as fc.hil.encode_state)."""
        payload = _ODO_S.pack(time_usec, *frames.odometry_from_state(tuple(s)), *_COV, *_COV,
                              LOCAL_NED, LOCAL_NED, 0, mavlink.MAV_ESTIMATOR_TYPE_UNKNOWN, 100)
        return self._frame(331, _ODO.crc_extra, payload)

    def controls(self, time_usec: int, u, armed: bool) -> bytes:
        """Paper-frame input -> HIL_ACTUATOR_CONTROLS frame (same as fc.hil.encode_controls)."""
        tr, tp, ty = frames.torque_to_ned(u[1], u[2], u[3])
        payload = _ACT_S.pack(time_usec, 1, u[0], tr, tp, ty, *(0.0,) * 12, ARMED if armed else 0)
        return self._frame(93, _ACT.crc_extra, payload)


def _finite(v) -> bool:
    """All finite: NaN and inf make the sum NaN or inf (as would values near 1e308, which no
    state or input of this vehicle has), and x - x is 0 only for finite x."""
    x = sum(v)
    return x - x == 0.0


def _payload(buf: bytes, msgid: int, size: int, crc_extra: int):
    """The zero-padded payload of a single-frame datagram with this msgid, or None."""
    if len(buf) < 12 or buf[0] != 0xFD or buf[2] & 0x01:     # not MAVLink 2, or signed
        return None
    n = buf[1]
    if len(buf) != 12 + n or (buf[7] | buf[8] << 8 | buf[9] << 16) != msgid or n > size:
        return None
    crc = _mcrf4xx(buf[1:10 + n] + bytes((crc_extra,)), 0xFFFF)
    if crc != (buf[10 + n] | buf[11 + n] << 8):
        return None
    p = buf[10:10 + n]
    return p + bytes(size - n) if n < size else p


def parse_state(buf: bytes):
    """ODOMETRY datagram -> (time_usec, paper-frame state), None if the datagram is something
    else (let pymavlink have it); ValueError for a valid frame with unusable content."""
    p = _payload(buf, 331, _ODO_S.size, _ODO.crc_extra)
    if p is None:
        return None
    v = _ODO_S.unpack(p)
    if v[56] != LOCAL_NED or v[57] != LOCAL_NED:
        raise ValueError(f"ODOMETRY frames {v[56]}/{v[57]}: expected LOCAL_NED/LOCAL_NED")
    s = frames.state_from_odometry(v[1:14])
    if not _finite(s):
        raise ValueError("ODOMETRY carries non-finite values")
    return v[0], s


def parse_controls(buf: bytes):
    """HIL_ACTUATOR_CONTROLS datagram -> (time_usec, paper-frame input, armed), or None."""
    p = _payload(buf, 93, _ACT_S.size, _ACT.crc_extra)
    if p is None:
        return None
    v = _ACT_S.unpack(p)
    tphi, ttheta, tpsi = frames.torque_from_ned(v[3], v[4], v[5])
    u = (v[2], tphi, ttheta, tpsi)
    if not _finite(u):
        raise ValueError("HIL_ACTUATOR_CONTROLS carries non-finite values")
    return v[0], u, bool(v[18] & ARMED)
