"""Time: TIMESYNC answered with the simulation clock (the wall clock before the first HIL state),
and SYSTEM_TIME (wall clock for time_unix_usec, simulation time for time_boot_ms)."""
from __future__ import annotations

import time

from .base import R, Service


class Time(Service):
    NAME = "time"
    MESSAGES = {"TIMESYNC": "timesync"}
    PROVIDES = {R.MAVLINK_MSG_ID_SYSTEM_TIME: "system_time"}

    def timesync(self, m, now):
        if m.tc1 == 0:
            f = self.ctx.commander.flight
            self.out.send(self.mav.timesync_encode(int(f.sim_t * 1e9) or int(self.ctx.clock() * 1e9), m.ts1))

    def system_time(self):
        ms = (self.ctx.commander.flight.t_us or 0) // 1000
        self.out.send(self.mav.system_time_encode(int(time.time() * 1e6), ms))
