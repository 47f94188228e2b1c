"""HOLD (PX4's Hold): on the ground the motors idle; in the air the vehicle brakes from the
reference it was flying to rest and holds there (fc.setpoints.hold_from: the end of a timed
mission does not step the attitude command), or flies to the point of a MAV_CMD_DO_REPOSITION
(arg ("goto", (target, yaw, speed))) and holds there."""
from __future__ import annotations

import math

from ..limits import why_not_position, wrap_pi
from ..mavconst import ACCEPTED, DENIED, INFO, WARNING
from ..modes import HOLD
from ..setpoints import Hold as HoldPoint
from ..setpoints import MinJerkPath, hold_from
from .base import FlightMode


class Hold(FlightMode):
    ID = HOLD

    def activate(self, c, s, arg=None):
        f = c.flight
        if arg is not None:                      # a reposition: fly there, then hold
            tgt, yaw, speed = arg
            path = MinJerkPath((s[0], s[1], s[2]), s[8]).add(tgt, speed or c.params.get("MIS_SPEED"), yaw)
            f.start(s, path, reset_ctrl=False)
        elif f.landed:
            f.source = None                      # idle on the ground
        else:       # braked from the reference flown until now: no step in the attitude command
            f.start(s, hold_from(f.ref_flat if f.source is not None else None, s), reset_ctrl=False)

    def done(self, c, s, src):
        if isinstance(src, MinJerkPath):         # the reposition flown: hold its end
            c.flight.start(s, HoldPoint(src.end, src.end_yaw), reset_ctrl=False)

    def reposition(self, c, pos, yaw, speed=None):
        """MAV_CMD_DO_REPOSITION: fly to pos (paper frame; None parts: keep) and hold there;
        refused when not flying, outside the mission area or below 0.2 m above home."""
        if not c.armed or c.flight.landed:
            c.text("Reposition refused: not flying (take off first)", WARNING)
            return DENIED
        s = c.flight.last_state
        tgt = tuple(s[i] if pos[i] is None else pos[i] for i in range(3))
        why = why_not_position(tgt)
        if why is None and not 0.2 <= tgt[2] - c.home_local[2] <= 500:
            why = f"{tgt[2] - c.home_local[2]:.4g} m above home, not 0.2 to 500 m"
        if why is not None:
            c.text(f"Reposition refused: the point is {why}", WARNING)
            return DENIED
        if yaw is not None:
            if not math.isfinite(yaw):
                yaw = None
            else:
                yaw = wrap_pi(yaw)
        if c.mode != HOLD:
            c.text("Mode HOLD", INFO)
        c.mode = HOLD
        c.mission.running = False
        c.pending = ("goto", (tgt, yaw, speed))
        return ACCEPTED
