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
`safe_check_signature` checks the signature first. It also refuses a timestamp more than
FUTURE_MAX (60 s) ahead of the FC's clock, so that one frame of a key holder with a wrong clock
cannot lock every new stream out; and, for a stream it has not seen since it started, one
stamped before `floor`, the time it started: never below the clock, whatever the state file says
or fails to say.

The state survives restarts, as the spec asks: with a state file (`fcu --storage FILE` keeps it
in FILE.signing, a regular file like every other), every stream's last timestamp is written
before the message that advanced it is served, and the FC's own is written with it; at the next
start a frame captured before is as old as it was (refused), and the FC's timestamps go on from
where they were. Every timestamp is bounded to the spec's 48 bits; a state file that is missing,
unreadable, not a state or out of bounds is no state, and one that cannot be written is said
(log and STATUSTEXT, once): the floor is the start's clock either way, so a frame captured
before a restart is refused even when the state is lost. A new stream must be stamped after the
FC started (clients that stamp from their clock: gcs, MAVProxy).
"""
from __future__ import annotations

import hashlib
import json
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
FUTURE_MAX = 6_000_000          # 60 s in the signing clock's 10 us units
STAMP_MAX = 1 << 48             # the spec's timestamp: 48 bits
NEW_STREAM_AGE = 6_000_000      # a new stream may be at most 60 s behind the FC's clock (spec)


class SigningError(ValueError):
    pass


def load_key(path: str) -> bytes:
    """The 32-byte secret from a key file (64 hex digits, or a passphrase)."""
    from .common.files import FileError, read_regular
    try:
        raw = read_regular(path, 4096, "signing key")
    except FileError as e:
        raise SigningError(str(e)) from None
    except OSError as e:
        raise SigningError(f"signing key {path}: {e.strerror}") from None
    try:
        text = raw.decode("utf-8").strip()
    except UnicodeDecodeError:
        raise SigningError(f"signing key {path}: not text (64 hex digits or a passphrase)") from None
    if not text:
        raise SigningError(f"signing key {path}: empty")
    if any(ord(ch) < 32 or ord(ch) == 127 for ch in text):
        raise SigningError(f"signing key {path}: control characters in it (64 hex digits or a passphrase)")
    if len(text) == 64:
        try:
            key = bytes.fromhex(text)
        except ValueError:
            key = None
        if key is not None:
            if not any(key):
                raise SigningError(f"signing key {path}: all zeros, which MAVLink reads as signing off")
            return key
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
    s = self.signing
    if timestamp > now_timestamp() + FUTURE_MAX or timestamp >= STAMP_MAX:
        return False                                   # from a clock far ahead: never recorded
    key = (msgbuf[-13], srcSystem, srcComponent)
    last = s.stream_timestamps.get(key)
    if last is not None and timestamp <= last:
        return False                                   # a replay, or out of order
    if last is None and (timestamp + NEW_STREAM_AGE < s.timestamp or timestamp <= getattr(s, "floor", 0)):
        return False                                   # a new stream more than a minute old, or
    s.stream_timestamps[key] = timestamp               # from before the FC's start
    s.timestamp = max(s.timestamp, timestamp)
    state = getattr(s, "state", None)
    if state is not None:
        state.save(s)                                  # before the message is served
    return True


class SigningState:
    """The signing state kept across restarts in a JSON file: the FC's own timestamp and each
    stream's last, {"timestamp": T, "streams": [[link_id, system, component, T], ...]}, written
    atomically (fc.common.files.write_atomic). A file that cannot be read is no state, one that
    cannot be written is an error: both kept in `error` for the FC to say (fc/services/signing_setup.py)."""

    MAX_STREAMS = 4096

    def __init__(self, path: str):
        self.path = path
        self.error = None
        self.loaded = False         # a state was read (else the FC starts from the clock alone)
        self.missing = False        # no file at all (a first start, or removed)

    def load(self):
        """(own timestamp, {stream: timestamp}) saved, or (0, {}) if none or unreadable."""
        from .common.files import FileError, read_regular
        try:
            raw = read_regular(self.path, 1 << 20, "signing state")
        except FileNotFoundError:
            self.missing = True
            self.error = f"{self.path}: no signing state there (a first start, or it was removed)"
            return 0, {}
        except (OSError, FileError) as e:
            self.error = str(e)
            return 0, {}
        try:
            d = json.loads(raw.decode("utf-8"))
            streams = {}
            for a, b, c, t in d["streams"][:self.MAX_STREAMS]:
                key = (int(a), int(b), int(c))
                if not (0 <= key[0] < 256 and 0 <= key[1] < 256 and 0 <= key[2] < 256 and 0 <= int(t) < STAMP_MAX):
                    raise ValueError("a stream out of the spec's bounds")
                streams[key] = int(t)
            own = int(d["timestamp"])
            if not 0 <= own < STAMP_MAX:
                raise ValueError("a timestamp beyond 48 bits")
        except (ValueError, TypeError, KeyError, UnicodeDecodeError, RecursionError, OverflowError) as e:
            self.error = f"{self.path}: not a signing state ({type(e).__name__}: {str(e)[:60]})"
            return 0, {}
        self.loaded = True
        return own, streams

    def save(self, s):
        from .common.files import write_atomic
        streams = sorted(s.stream_timestamps.items())[-self.MAX_STREAMS:]
        body = json.dumps({"timestamp": s.timestamp, "streams": [[*k, t] for k, t in streams]})
        try:
            write_atomic(self.path, body.encode(), fsync=False)
            self.error, self.missing = None, False
        except OSError as e:
            self.error = f"{self.path}: cannot be written ({e.strerror})"


def enable(mav, key: bytes, read_only=READ_ONLY, state: SigningState | None = None):
    """Sign what mav sends, and refuse what it parses unless signed (or read-only). With a state
    (SigningState), the timestamps of before a restart are taken up and kept from now on."""
    if len(key) != 32:
        raise SigningError("a signing key has 32 bytes")
    s = mav.signing
    s.secret_key = bytes(key)
    s.sign_outgoing = True
    s.link_id = 0
    now = now_timestamp()
    own, streams = state.load() if state is not None else (0, {})
    s.timestamp = min(max(now, own + 1), STAMP_MAX - 1)
    s.stream_timestamps = dict(streams)
    s.floor = now               # nothing stamped before the start, state or not: never below the clock
    s.state = state
    s.allow_unsigned_callback = (lambda m, msgid: msgid in read_only) if read_only else None
    mav.check_signature = types.MethodType(safe_check_signature, mav)


def refresh(mav):
    """The signing timestamp brought up to the clock (MAVProxy does it every 10 s): a sender's
    timestamp otherwise advances one unit a message and falls behind the clock."""
    s = mav.signing
    if s.secret_key is not None:
        s.timestamp = max(s.timestamp, now_timestamp())


def refused(mav) -> int:
    """Messages refused by signing so far (unsigned where a signature is needed, bad, replayed)."""
    s = mav.signing
    return s.reject_count
