"""OFFBOARD: follow the streamed SET_POSITION_TARGET_LOCAL_NED (fc.setpoints.Offboard); after
OFB_LOSS_T s of simulation time without one, HOLD (PX4's offboard loss)."""
from __future__ import annotations

from ..mavconst import WARNING
from ..modes import HOLD, OFFBOARD
from ..setpoints import Hold as HoldPoint
from ..setpoints import Offboard as Setpoints
from .base import FlightMode


class Offboard(FlightMode):
    ID = OFFBOARD

    def activate(self, c, s, arg=None):
        ob = Setpoints((s[0], s[1], s[2]), s[8])
        if c.sp:
            ob.update(c.flight.sim_t, *c.sp)
        c.offboard = ob
        c.flight.start(s, ob, reset_ctrl=c.flight.landed)

    def step(self, c, s) -> bool:
        f = c.flight
        src = f.source
        if src is not c.offboard or src is None:
            return False
        if src.last_t is not None and f.sim_t - src.last_t > c.params.get("OFB_LOSS_T"):
            c.text("Offboard setpoints lost: HOLD", WARNING)
            c.mode = HOLD
            f.start(s, HoldPoint((s[0], s[1], s[2]), s[8]), reset_ctrl=False)
        return True
