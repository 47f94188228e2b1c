"""Telemetry streams: which message goes out how often (in simulation time), the one table of
defaults, MAV_CMD_SET_MESSAGE_INTERVAL / GET_MESSAGE_INTERVAL, and MAV_CMD_REQUEST_MESSAGE
(with its older forms REQUEST_AUTOPILOT_CAPABILITIES and REQUEST_PROTOCOL_VERSION). The
messages themselves are built by the services that PROVIDE them; whatever falls due on one step
goes out in one datagram, and on most 1 kHz steps one comparison says nothing is due."""
from __future__ import annotations

from .. import protocol_version
from ..mavconst import ACCEPTED, UNSUPPORTED
from .base import R, Service

TLM = "TLM_RATE"        # an interval of 1 / TLM_RATE
DEFAULTS = (            # (message, default interval in us or TLM, streamed from the start)
    ("LOCAL_POSITION_NED", TLM, True), ("ATTITUDE", TLM, True), ("POSITION_TARGET_LOCAL_NED", TLM, True),
    ("ATTITUDE_TARGET", TLM, True), ("DEBUG_FLOAT_ARRAY", TLM, True), ("GLOBAL_POSITION_INT", 100_000, True),
    ("SYS_STATUS", 1_000_000, True), ("SYSTEM_TIME", 1_000_000, True), ("EXTENDED_SYS_STATE", 1_000_000, True),
    ("MISSION_CURRENT", 1_000_000, True), ("HOME_POSITION", 2_000_000, True),
    ("GPS_GLOBAL_ORIGIN", 1_000_000, False), ("ESTIMATOR_STATUS", 1_000_000, True))
ID = {name: getattr(R, f"MAVLINK_MSG_ID_{name}") for name, _, _ in DEFAULTS}
# streams that sample the reference's own clock from its t = 0 (each new reference realigns them)
ALIGNED = tuple(ID[n] for n in ("POSITION_TARGET_LOCAL_NED", "ATTITUDE_TARGET", "DEBUG_FLOAT_ARRAY",
                                "LOCAL_POSITION_NED", "ATTITUDE"))


class Streams(Service):
    NAME = "streams"
    COMMANDS = {R.MAV_CMD_SET_MESSAGE_INTERVAL: "set_interval", R.MAV_CMD_GET_MESSAGE_INTERVAL: "get_interval",
                R.MAV_CMD_REQUEST_MESSAGE: "request", R.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES: "request",
                R.MAV_CMD_REQUEST_PROTOCOL_VERSION: "request"}
    EVENTS = {"reference": "align"}

    def __init__(self, ctx):
        super().__init__(ctx)
        self.intervals = {}           # message id -> interval (us), -1 off
        self.due = {}                 # message id -> next due time (us)
        self.next_due = 0             # earliest due time of any stream (us)
        for name, _, on in DEFAULTS:
            if on:
                self.intervals[ID[name]] = self.default(ID[name])

    def default(self, msgid) -> int:
        iv = next(iv for name, iv, _ in DEFAULTS if ID[name] == msgid)
        return int(1e6 / self.ctx.params.get("TLM_RATE")) if iv == TLM else iv

    def on_params(self, store):
        """TLM_RATE: the streams at the telemetry rate follow it (unless switched off)."""
        for name, iv, _ in DEFAULTS:
            if iv == TLM and self.intervals.get(ID[name], 0) > 0:
                self.intervals[ID[name]] = self.default(ID[name])

    def align(self, t0_us):
        for msgid in ALIGNED:
            self.due[msgid] = t0_us
        self.next_due = 0

    def step(self, t_us):
        """Send the streams that are due at simulation time t_us."""
        if t_us < self.next_due:
            return
        due, send = self.due, self.ctx.router.send_message
        nxt = None
        self.out.begin_batch()      # what falls due on one step goes out in one datagram
        try:
            for msgid, iv in self.intervals.items():
                if iv <= 0:
                    continue
                if t_us >= due.get(msgid, 0):
                    due[msgid] = t_us + iv
                    send(msgid)
                d = due[msgid]
                nxt = d if nxt is None or d < nxt else nxt
        finally:
            self.out.end_batch()
        self.next_due = nxt if nxt is not None else t_us + 1_000_000

    # ---------------------------------------------------------------- commands
    def set_interval(self, cmd, p, m, now):
        msgid, iv = int(p[0]), p[1]
        if msgid not in ID.values():
            return UNSUPPORTED
        if iv == 0:
            self.intervals[msgid] = self.default(msgid)
        elif iv < 0:
            self.intervals[msgid] = -1
        else:
            self.intervals[msgid] = max(int(iv), 1000)
        self.due[msgid] = 0
        self.next_due = 0
        return ACCEPTED

    def get_interval(self, cmd, p, m, now):
        msgid = int(p[0])
        if msgid not in ID.values():
            return UNSUPPORTED
        iv = self.intervals.get(msgid, 0)
        self.out.send(self.mav.message_interval_encode(msgid, iv if iv > 0 else (-1 if iv < 0 else 0)))
        return ACCEPTED

    def request(self, cmd, p, m, now):
        msgid = int(p[0]) if cmd == R.MAV_CMD_REQUEST_MESSAGE else (
            R.MAVLINK_MSG_ID_AUTOPILOT_VERSION if cmd == R.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES
            else protocol_version.MSG_ID)
        router = self.ctx.router
        if msgid not in router.providers:
            return UNSUPPORTED
        return ACCEPTED, lambda: router.send_message(msgid)     # the message follows its ACK
