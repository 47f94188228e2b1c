"""The mission microservice: the protocol (fc/services/mission_protocol.py: upload, download, clear,
retries, error codes, the previous mission kept on failure), the current item
(MISSION_SET_CURRENT, MAV_CMD_DO_SET_MISSION_CURRENT, the MISSION_CURRENT stream) and the
progress of the mission being flown: MISSION_ITEM_REACHED and MISSION_CURRENT as its legs are
flown (plain missions) or as its clock passes the waypoints' times (timed trajectories).

As MAVSDK and QGroundControl read it: MISSION_CURRENT carries the current item, the number of
items (`total`), the mission state (no mission, not started, active, paused, complete) and
whether the vehicle is in mission mode; every item is reported reached once, DO items included
(when the mission moves past them), the last one when the mission ends."""
from __future__ import annotations

import math

from ..mavconst import ACCEPTED, DENIED
from ..modes import AUTO
from .base import R, Service
from .mission_protocol import MissionServer

STATES = {"none": R.MISSION_STATE_NO_MISSION, "not_started": R.MISSION_STATE_NOT_STARTED,
          "active": R.MISSION_STATE_ACTIVE, "paused": R.MISSION_STATE_PAUSED,
          "complete": R.MISSION_STATE_COMPLETE}
PROTOCOL = ("MISSION_COUNT", "MISSION_ITEM_INT", "MISSION_ITEM", "MISSION_REQUEST_LIST",
            "MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_CLEAR_ALL", "MISSION_ACK")


class Missions(Service):
    NAME = "missions"
    MESSAGES = {**{t: "handle" for t in PROTOCOL}, "MISSION_SET_CURRENT": "set_current_msg"}
    COMMANDS = {R.MAV_CMD_DO_SET_MISSION_CURRENT: "set_current_cmd"}
    PROVIDES = {R.MAVLINK_MSG_ID_MISSION_CURRENT: "mission_current"}
    EVENTS = {"mission_started": "started", "leg": "leg", "path_done": "path_done",
              "mission_landed": "landed", "timed": "timed"}
    CAPABILITIES = R.MAV_PROTOCOL_CAPABILITY_MISSION_INT

    def __init__(self, ctx):
        super().__init__(ctx)
        c = ctx.commander
        self.mission = c.mission      # the one mission (fc/mission_state.py): its progress is kept there
        self.server = MissionServer(self.mav, c.mission_changed, c.can_change_mission, home=c.origin)

    @property
    def items(self):
        return self.server.items

    def _texts(self):
        while self.server.text:
            self.out.text(self.server.text.pop(0))

    def handle(self, m, now):
        replies = self.server.handle(m, now)
        self._texts()                   # the reason goes out before the MISSION_ACK it explains
        for r in replies:
            self.out.send(r)

    def tick(self, now):
        for m in self.server.tick(now):
            self.out.send(m)
        self._texts()
        return now if self.server.up is not None else math.inf

    def mission_current(self):
        c, m = self.ctx.commander, self.mission
        n = len(self.items)
        seq = min(max(m.cur_wp if m.cur_wp >= 0 else m.cur_seq, 0), max(n - 1, 0))
        state = STATES[m.state()]
        self.out.send(self.mav.mission_current_encode(seq, n, state, 1 if c.mode == AUTO else 2))

    # ---------------------------------------------------------------- the current item
    def set_current(self, seq):
        if not (0 <= seq < len(self.items) and seq == int(seq)):
            self.out.text(f"Current item {seq:g} refused: the mission has items 0..{len(self.items) - 1}",
                          R.MAV_SEVERITY_WARNING)
            return DENIED
        seq = int(seq)
        self.mission.cur_wp = seq
        self.mission.done = False
        self.ctx.commander.set_current(seq)
        self.mission_current()
        return ACCEPTED

    def set_current_msg(self, m, now):
        self.set_current(m.seq)

    def set_current_cmd(self, cmd, p, m, now):
        return self.set_current(p[0])

    # ---------------------------------------------------------------- progress (commander events)
    def started(self, first=0):
        self.mission.cur_wp = first
        self.mission.done = False
        self.mission_current()

    def _reached(self, seq):
        self.out.send(self.mav.mission_item_reached_encode(seq))

    def _advance(self, seq):
        """The mission moved on to item seq: the items before it (from the current one) were reached."""
        m = self.mission
        for k in range(max(m.cur_wp, 0), seq):
            self._reached(k)
        m.cur_wp = seq
        self.mission_current()

    def leg(self, seq):
        if seq > self.mission.cur_wp:
            self._advance(seq)

    def _end(self, text=None):
        m = self.mission
        if m.done:
            return
        m.done = True
        n = len(self.items)
        for k in range(max(m.cur_wp, 0), n):
            self._reached(k)
        m.cur_wp = n - 1
        self.mission_current()
        if text:
            self.out.text(text)

    def landed(self):
        self._end("Mission complete: landed")

    def path_done(self):
        self._end("Mission complete: holding the last waypoint")

    def timed(self, tm):
        m = self.mission
        if m.dt <= 0:
            return
        n_items = len(self.server.items)
        wp = int(math.floor((tm - m.t_first) / m.dt + 1e-9)) + 1
        wp = max(1, min(wp, n_items - 1))
        if wp > m.cur_wp:
            self._advance(wp)
        if tm >= m.traj.duration and m.cur_wp == n_items - 1:
            self._end("Mission complete: holding the last waypoint")
