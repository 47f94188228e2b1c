"""A lean .tlog reader: only the messages asked for, decoded with struct.

A .tlog is a sequence of records: an 8-byte big-endian timestamp (us since the epoch), then one
MAVLink packet as it came off the wire (MAVLink 2 frames start with 0xFD, MAVLink 1 with 0xFE).
pymavlink's reader builds a message object for every packet (~30 us each); a 500 s flight log
holds ~150 k packets. This reader frames every packet, checks the CRC (with the message's CRC
extra) of the ones it was asked for, and unpacks only those: the same values as pymavlink gives
(tests/test_params_analysis.py compares the two on a flight log).

A record that does not frame (a truncated tail, garbage in the middle) is skipped by searching
for the next packet start, as pymavlink's robust parsing does.
"""
from __future__ import annotations

import struct

from fastcrc import crc16

from fc.common.files import open_regular
from pymavlink.dialects.v20 import common as mavlink

_mcrf4xx = crc16.mcrf4xx


class _Spec:
    """Wire layout of one message: struct, CRC extra, and how fields map onto unpacked values."""
    __slots__ = ("name", "st", "size", "crc_extra", "fields", "flat")

    def __init__(self, cls):
        self.name = cls.msgname
        self.st = struct.Struct(cls.unpacker.format)
        self.size = self.st.size
        self.crc_extra = cls.crc_extra
        fields, i = [], 0
        for fname, n, ftype in zip(cls.ordered_fieldnames, cls.array_lengths,
                                   [cls.fieldtypes[cls.fieldnames.index(f)] for f in cls.ordered_fieldnames]):
            if n and ftype != "char":
                fields.append((fname, i, i + n))
                i += n
            else:
                fields.append((fname, i, None))
                i += 1
        self.fields = fields
        plain = all(j is None for _, _, j in fields) and "s" not in cls.unpacker.format
        self.flat = tuple(f for f, _, _ in fields) if plain else None

    def decode(self, payload: bytes) -> dict:
        v = self.st.unpack(payload)
        if self.flat is not None:
            return dict(zip(self.flat, v))
        out = {}
        for fname, i, j in self.fields:
            if j is None:
                x = v[i]
                if isinstance(x, bytes):
                    x = x.split(b"\0", 1)[0].decode("ascii", "replace")
                out[fname] = x
            else:
                out[fname] = list(v[i:j])
        return out


def _spec(name: str) -> tuple[int, _Spec]:
    for msgid, cls in mavlink.mavlink_map.items():
        if cls.msgname == name:
            return msgid, _Spec(cls)
    raise ValueError(f"unknown MAVLink message {name}")


CHUNK = 1 << 20         # bytes read at a time: memory stays bounded whatever the file's size
_MAX_PACKET = 8 + 12 + 255 + 13


DAMAGE = "_damage"       # read()'s key of what it passed over: {"bytes": n, "bad_crc": k}


def read(path: str, names) -> dict:
    """{name: [(tlog timestamp us, {field: value}), ...]} for the messages named, file order,
    and under DAMAGE what was passed over to find the next packet (bytes that frame no packet,
    packets of the messages asked for whose CRC is wrong): a damaged log is said, not taken
    whole. The file is streamed (CHUNK bytes at a time); only a regular file is read (a FIFO or
    a device raises fc.common.files.FileError, an OSError). Raises OSError if it cannot be read."""
    specs = dict(_spec(n) for n in names)
    out = {s.name: [] for s in specs.values()}
    skipped = bad_crc = 0
    unpack_ts = struct.Struct(">Q").unpack_from
    with open_regular(path, "telemetry log") as f:
        buf = b""
        p = 0
        eof = False
        while True:
            n = len(buf)
            if not eof and n - p < CHUNK // 2 + _MAX_PACKET:       # keep a packet and its successor's start ahead
                chunk = f.read(CHUNK)
                buf = buf[p:] + chunk
                p, n = 0, len(buf)
                eof = not chunk
            if p + 8 + 8 > n:
                if eof:
                    break
                continue
            magic = buf[p + 8]
            if magic == 0xFD:
                plen = buf[p + 9]
                incompat = buf[p + 10]
                end = p + 8 + 12 + plen + (13 if incompat & 0x01 else 0)
                msgid = buf[p + 15] | buf[p + 16] << 8 | buf[p + 17] << 16
                hdr = 10
            elif magic == 0xFE:
                plen = buf[p + 9]
                end = p + 8 + 8 + plen
                msgid = buf[p + 13]
                hdr = 6
            else:
                # not a packet start: skip to the next byte that could be one (as p += 1 would)
                q = [x for x in (buf.find(b"\xfd", p + 9), buf.find(b"\xfe", p + 9)) if x >= 0]
                p1 = min(q) - 8 if q else max(p + 1, n - 8)
                skipped += p1 - p
                p = p1
                continue
            if end > n:
                p += 1
                skipped += 1
                continue
            spec = specs.get(msgid)
            if spec is not None:
                a = p + 8
                crc = _mcrf4xx(buf[a + 1:a + hdr + plen] + bytes((spec.crc_extra,)), 0xFFFF)
                c0 = a + hdr + plen
                if crc != (buf[c0] | buf[c0 + 1] << 8):
                    p += 1
                    skipped += 1
                    bad_crc += 1
                    continue
                payload = buf[a + hdr:a + hdr + plen]
                if plen < spec.size:
                    payload += bytes(spec.size - plen)
                elif plen > spec.size:
                    payload = payload[:spec.size]
                out[spec.name].append((unpack_ts(buf, p)[0], spec.decode(payload)))
            elif end + 8 < n and buf[end + 8] not in (0xFD, 0xFE):
                # an unchecked packet that is not followed by another: a false start, resync
                p += 1
                skipped += 1
                continue
            p = end
    out[DAMAGE] = {"bytes": skipped, "bad_crc": bad_crc}
    return out
