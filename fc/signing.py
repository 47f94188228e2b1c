"""MAVLink 2 message signing on the GCS link (the spec's "Message Signing"; pymavlink's
implementation, with its timestamp check made safe).

The key: a file holding either 64 hexadecimal digits (the 32-byte secret itself) or a passphrase,
which becomes SHA-256(passphrase) as MAVProxy's `signing setup|key PASSPHRASE` and pymavlink's
tools make it. It is never printed or logged.

With a key, every message the FC sends is signed, and a message that would change anything
(parameters, missions, commands, modes, setpoints) is served only if its signature is good and
its timestamp newer than the last one of its stream (link id, system, component): unsigned,
wrongly signed and replayed ones are refused and counted. Reads stay open, as the spec allows:
heartbeats, parameter and mission downloads, TIMESYNC (READ_ONLY below).

pymavlink's check_signature records a stream's timestamp before it checks the signature, so one
forged frame with a far-future timestamp would make every genuine message after it "old":
`safe_check_signature` checks the signature first.
"""
from __future__ import annotations

import hashlib
import time
import types

from pymavlink.dialects.v20 import common as mavlink

R = mavlink
READ_ONLY = frozenset((R.MAVLINK_MSG_ID_HEARTBEAT, R.MAVLINK_MSG_ID_PARAM_REQUEST_LIST,
                       R.MAVLINK_MSG_ID_PARAM_REQUEST_READ, R.MAVLINK_MSG_ID_MISSION_REQUEST_LIST,
                       R.MAVLINK_MSG_ID_MISSION_REQUEST_INT, R.MAVLINK_MSG_ID_MISSION_REQUEST,
                       R.MAVLINK_MSG_ID_MISSION_ACK, R.MAVLINK_MSG_ID_TIMESYNC,
                       R.MAVLINK_MSG_ID_SYSTEM_TIME, R.MAVLINK_MSG_ID_RADIO_STATUS))
EPOCH_2015 = 1420070400


class SigningError(ValueError):
    pass


def load_key(path: str) -> bytes:
    """The 32-byte secret from a key file (64 hex digits, or a passphrase)."""
    try:
        with open(path, "rb") as f:
            raw = f.read(4097)
    except OSError as e:
        raise SigningError(f"signing key {path}: {e.strerror}") from None
    if len(raw) > 4096:
        raise SigningError(f"signing key {path}: not a key file (over 4 kB)")
    try:
        text = raw.decode("utf-8").strip()
    except UnicodeDecodeError:
        raise SigningError(f"signing key {path}: not text (64 hex digits or a passphrase)") from None
    if not text:
        raise SigningError(f"signing key {path}: empty")
    if len(text) == 64:
        try:
            return bytes.fromhex(text)
        except ValueError:
            pass
    return passphrase_key(text)


def passphrase_key(passphrase: str) -> bytes:
    return hashlib.sha256(passphrase.encode("utf-8")).digest()


def now_timestamp() -> int:
    """The signing clock: 10 us units since 2015-01-01 (spec)."""
    return int(max(time.time() - EPOCH_2015, 0) * 100_000)


def safe_check_signature(self, msgbuf, srcSystem, srcComponent) -> bool:
    """pymavlink's MAVLink.check_signature, the signature checked before the timestamp is kept."""
    h = hashlib.new("sha256")
    h.update(self.signing.secret_key)
    h.update(msgbuf[:-6])
    if h.digest()[:6] != bytes(msgbuf[-6:]):
        return False
    tlow, thigh = self.mav_sign_unpacker.unpack(msgbuf[-12:-6])
    timestamp = tlow + (thigh << 32)
    key = (msgbuf[-13], srcSystem, srcComponent)
    last = self.signing.stream_timestamps.get(key)
    if last is not None and timestamp <= last:
        return False                                   # a replay, or out of order
    if last is None and timestamp + 6_000_000 < self.signing.timestamp:
        return False                                   # a new stream more than a minute old
    self.signing.stream_timestamps[key] = timestamp
    self.signing.timestamp = max(self.signing.timestamp, timestamp)
    return True


def enable(mav, key: bytes, read_only=READ_ONLY):
    """Sign what mav sends, and refuse what it parses unless signed (or read-only)."""
    if len(key) != 32:
        raise SigningError("a signing key has 32 bytes")
    s = mav.signing
    s.secret_key = bytes(key)
    s.sign_outgoing = True
    s.link_id = 0
    s.timestamp = now_timestamp()
    s.allow_unsigned_callback = (lambda m, msgid: msgid in read_only) if read_only else None
    mav.check_signature = types.MethodType(safe_check_signature, mav)


def refused(mav) -> int:
    """Messages refused by signing so far (unsigned where a signature is needed, bad, replayed)."""
    s = mav.signing
    return s.reject_count
