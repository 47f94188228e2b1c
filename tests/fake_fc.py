"""The FC's commander and services without sockets: a Node on fake links and a fake wall clock,
messages in as a ground station would send them (packed, then parsed), messages out parsed."""
from pymavlink.dialects.v20 import common as mavlink

from fc.common.hil import make_mav
from fc.node import Node
from fc.param_table import ParamStore

R = mavlink


class FakeLink:
    def __init__(self, sysid=1, compid=1):
        self.mav, self.sink = make_mav(sysid, compid)
        self.sent = []

    def send_bytes(self, buf):
        self.sent.append(bytes(buf))
        return True


class Clock:
    def __init__(self, t=100.0):
        self.t = t

    def __call__(self):
        return self.t


HOVER = [2.0, 3.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]   # on the ground at the start


class FakeFC:
    """node: the Node; gcs: what it sent on the GCS link (datagrams); texts(), msgs(type)."""

    def __init__(self, params=None, storage=None):
        self.clock = Clock()
        self.gcs, self.hil = FakeLink(), FakeLink()
        self.node = Node(self.gcs, self.hil, params or ParamStore(), log=lambda s: None, storage=storage,
                         clock=self.clock)
        self.cmdr = self.node.commander
        self.gs = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
        self.t_us = 0
        self.read = 0

    def send(self, msg):
        """A message as a ground station sends it: packed by its own link, parsed by the FC's."""
        buf = msg.pack(self.gs)
        self.gs.seq = (self.gs.seq + 1) % 256
        rx = mavlink.MAVLink(None)
        m = rx.parse_buffer(buf)[0]
        self.node.router.handle(m, self.clock())

    def command(self, cmd, *p):
        p = list(p) + [0.0] * (7 - len(p))
        self.send(self.gs.command_long_encode(1, 1, cmd, 0, *p))
        return [m for m in self.all()[self.read:] if m.get_type() == "COMMAND_ACK"][-1].result

    def step(self, n=1, state=None):
        """n HIL steps of 1 ms on the slow path with state (default: at rest on the ground)."""
        s = tuple(state or HOVER)
        for _ in range(n):
            self.cmdr.on_state(self.t_us, s)
            self.node.after_state(self.t_us, s)
            self.cmdr.flight.last_hil_wall = self.clock()
            self.t_us += 1000

    def all(self):
        rx = mavlink.MAVLink(None)
        rx.robust_parsing = True
        out = []
        for d in self.gcs.sent:
            out += [m for m in (rx.parse_buffer(d) or []) if m.get_type() != "BAD_DATA"]
        return out

    def new(self, *types):
        """Messages sent since the last call to new() (of these types, if given)."""
        msgs = self.all()
        fresh, self.read = msgs[self.read:], len(msgs)
        return [m for m in fresh if not types or m.get_type() in types]

    def texts(self, msgs):
        return [m.text for m in msgs if m.get_type() == "STATUSTEXT"]

    def said(self, msgs):
        """The STATUSTEXTs, a long one's chunks (same id) joined into one text."""
        out, parts = [], {}
        for m in msgs:
            if m.get_type() != "STATUSTEXT":
                continue
            if not m.id:
                out.append(m.text)
                continue
            parts.setdefault(m.id, []).append(m.text)
            if len(m.text) < 50:
                out.append("".join(parts.pop(m.id)))
        return out
