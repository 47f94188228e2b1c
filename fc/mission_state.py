"""The mission, as one object (pure): its items and, if timed, its trajectory; its current item
and whether it has been started, is being flown, is complete; and its progress as reported
(the items reached so far). The commander flies it (fc/navigator/mission.py), the mission
microservice uploads it and says its progress (fc/services/missions.py)."""
from __future__ import annotations


class Mission:
    def __init__(self):
        self.items = []               # fc.mission_encoding.Item, as uploaded
        self.traj = None              # fc.trajectory.Trajectory of a timed mission, else None
        self.t_first = 0.0            # a timed mission's first waypoint time, s, and its interval
        self.dt = 0.0
        self.cur_seq = 0              # the current item (where MISSION resumes)
        self.started = False          # started since it was uploaded or its current item set
        self.finished = False         # ... and flown to its end
        self.running = False          # being flown now
        self.land_at_end = False      # a plain mission that ends in a landing
        self.t0_us = 0                # simulation time its clock started
        self.cur_wp = -1              # progress as reported: the item the vehicle is at
        self.done = False             # ... and its end said

    def changed(self, items, traj, t_first, dt):
        """A new mission (or none): nothing of the old one's progress is kept."""
        self.items = list(items)
        self.traj = traj
        self.t_first, self.dt = t_first, dt
        self.cur_seq, self.started, self.finished = 0, False, False
        self.cur_wp, self.done = -1, False

    def state(self) -> str:
        """none, not_started, active, paused or complete (MISSION_CURRENT.mission_state)."""
        if not self.items:
            return "none"
        if self.finished:
            return "complete"
        if self.running:
            return "active"
        return "paused" if self.started else "not_started"

    def resume_seq(self) -> int:
        return self.cur_seq if 0 <= self.cur_seq < len(self.items) else 0
