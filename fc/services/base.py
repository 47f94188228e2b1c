"""What a microservice is made of: the context it is given, the outbox it sends through, and the
declarations the router reads.

A service is a class with
    MESSAGES   {MAVLink message type: method name}  the method is called as m(msg, now)
    COMMANDS   {MAV_CMD value: method name}          called as m(cmd, p, msg, now), p the params
               1-7 (1-4 with NaN read as 0); returns a MAV_RESULT, or (result, then) where
               then() runs after the COMMAND_ACK went out
    PROVIDES   {message id: method name}             builds and sends that message (streams and
               MAV_CMD_REQUEST_MESSAGE use it); returns False if it cannot now
    EVENTS     {event name: method name}             the commander's events (fc/commander.py)
    CAPABILITIES                                     MAV_PROTOCOL_CAPABILITY bits it brings
    FRAMES                                           messages it sends through the lean packer
and optionally tick(now) (wall clock, between steps) returning the wall time of its next tick,
and on_params(store) (the parameters changed; ValueError refuses the change).
It is built with a Context and talks to the others only through it: the commander, the
parameters, the outbox and the router.
"""
from __future__ import annotations

import math
import struct
import time
from dataclasses import dataclass, field

from pymavlink.dialects.v20 import common as mavlink

from ..limits import saturate_field
from ..param_table import printable

R = mavlink


class Outbox:
    """Everything the FC sends on the GCS link goes through here, in order. Inside batch(), what
    is sent goes out as one datagram at its end (the streams that fall due on one step)."""

    def __init__(self, mav, sink, send_bytes, packer=None, log=print):
        self.mav = mav                  # pymavlink's MAVLink object: ids, sequence, encoders
        self.sink = sink                # where mav.send() leaves the frame
        self.send_bytes = send_bytes
        self.packer = packer
        self.log = log
        self._batch = None
        self._text_id = 0
        self.saturated = 0          # messages with a value limited to its field's type

    def send(self, msg):
        """A pymavlink message, packed with the link's ids and sequence. A value that its field
        cannot carry (a float beyond float32, an integer beyond its width) is limited as a C
        cast would limit it (fc.limits.saturate_field) and counted: nothing the FC says can
        stop it."""
        try:
            self.mav.send(msg)
        except (struct.error, OverflowError, TypeError, ValueError):
            self.saturated += 1
            for name, ftype in zip(msg.fieldnames, msg.fieldtypes):
                setattr(msg, name, saturate_field(ftype, getattr(msg, name)))
            self.mav.send(msg)
        self._out(self.sink.buf)

    def frame(self, name: str, *args):
        """A streamed message through the lean packer (the same frame as mav.<name>_encode);
        pymavlink's, signed, when the link signs (fc/signing.py)."""
        if self.mav.signing.sign_outgoing:
            self.send(getattr(self.mav, f"{name.lower()}_encode")(*args))
            return
        self._out(self.packer.frame(name, *args))

    def _out(self, buf):
        if self._batch is not None:
            self._batch.append(buf)
        else:
            self.send_bytes(buf)

    def begin_batch(self):
        self._batch = []

    def end_batch(self):
        batch, self._batch = self._batch, None
        if batch:
            self.send_bytes(b"".join(batch))

    def text(self, text: str, severity=R.MAV_SEVERITY_INFO):
        """STATUSTEXT, split into 50-character chunks with id / chunk_seq when longer. What is not
        printable ASCII (a parameter name with ESC or CR / LF in it, say) is escaped, in the
        STATUSTEXT and in the FC's log alike."""
        text = printable(text)
        self.log(f"fcu: {text}")
        data = text.encode("ascii")
        if len(data) <= 50:
            self.send(self.mav.statustext_encode(severity, data))
            return
        self._text_id = (self._text_id % 65535) + 1
        chunks = [data[i:i + 50] for i in range(0, len(data), 50)]
        if len(chunks[-1]) == 50:
            chunks.append(b"")          # the last chunk is the one shorter than 50 (spec): an empty one
        for k, c in enumerate(chunks):
            self.send(self.mav.statustext_encode(severity, c, self._text_id, k))


@dataclass
class Context:
    """What a service is given: the parameters (fc.param_table.ParamStore), the commander, the outbox,
    the router (set once every service is built), the wall clock and the log."""
    params: object
    commander: object
    out: Outbox
    clock: object = time.monotonic
    log: object = print
    storage: str | None = None
    router: object = None
    services: dict = field(default_factory=dict)


class Service:
    NAME = ""                     # how the others find it in Context.services
    FRAMES: tuple = ()            # messages it streams through the lean packer (Outbox.frame)
    MESSAGES: dict = {}
    COMMANDS: dict = {}
    PROVIDES: dict = {}
    EVENTS: dict = {}
    CAPABILITIES = 0

    def __init__(self, ctx: Context):
        self.ctx = ctx
        self.out = ctx.out
        self.mav = ctx.out.mav

    def tick(self, now: float) -> float:
        return math.inf


def param_name(pid) -> str:
    """A PARAM_* message's param_id as text (NUL padded, bytes or str)."""
    if isinstance(pid, bytes):
        pid = pid.decode("ascii", "replace")
    return pid.split("\0")[0]
