"""The mission microservice: the protocol (fc.mission.MissionServer: upload, download, clear,
retries, error codes, the previous mission kept on failure), the current item
(MISSION_SET_CURRENT, MAV_CMD_DO_SET_MISSION_CURRENT, the MISSION_CURRENT stream) and the
progress of the mission being flown: MISSION_ITEM_REACHED and MISSION_CURRENT as its legs are
flown (plain missions) or as its clock passes the waypoints' times (timed trajectories)."""
from __future__ import annotations

import math

from ..commander import ACCEPTED, DENIED
from ..mission import MissionServer
from .base import R, Service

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
        self.server = MissionServer(self.mav, self._new_mission, c.can_change_mission, home=c.origin)
        self.traj = None
        self.t_first = self.dt = 0.0
        self.cur_wp = -1              # the current item
        self.done = False             # the mission being flown is complete

    @property
    def items(self):
        return self.server.items

    def _new_mission(self, items, traj, t_first, dt):
        self.traj, self.t_first, self.dt = traj, t_first, dt
        self.ctx.commander.mission_changed(items, traj, t_first, dt)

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
        if self.items:
            self.out.send(self.mav.mission_current_encode(max(self.cur_wp, 0)))

    # ---------------------------------------------------------------- the current item
    def set_current(self, seq: int):
        if not 0 <= seq < len(self.items):
            return DENIED
        self.cur_wp = seq
        self.ctx.commander.restart_mission(seq)
        self.out.send(self.mav.mission_current_encode(seq))
        return ACCEPTED

    def set_current_msg(self, m, now):
        self.set_current(m.seq)

    def set_current_cmd(self, cmd, p, m, now):
        return self.set_current(int(p[0]))

    # ---------------------------------------------------------------- progress (commander events)
    def started(self):
        self.cur_wp = -1
        self.done = False

    def _reached(self, seq):
        self.out.send(self.mav.mission_item_reached_encode(seq))

    def leg(self, seq):
        if seq != self.cur_wp:
            if self.cur_wp >= 0:
                self._reached(self.cur_wp)
            self.cur_wp = seq
            self.out.send(self.mav.mission_current_encode(seq))

    def landed(self):
        self._reached(max(self.cur_wp, 0))

    def path_done(self):
        if not self.done:
            self.done = True
            self._reached(max(self.cur_wp, 0))
            self.out.text("Mission complete: holding the last waypoint")

    def timed(self, tm):
        if self.dt <= 0:
            return
        n_items = len(self.server.items)
        wp = int(math.floor((tm - self.t_first) / self.dt + 1e-9)) + 1
        wp = max(1, min(wp, n_items - 1))
        if wp != self.cur_wp:
            for k in range(max(self.cur_wp, 1), wp):
                self._reached(k)
            self.cur_wp = wp
            self.out.send(self.mav.mission_current_encode(wp))
        if tm >= self.traj.duration and self.cur_wp == n_items - 1 and not self.done:
            self.done = True
            self._reached(n_items - 1)
            self.out.text("Mission complete: holding the last waypoint")
