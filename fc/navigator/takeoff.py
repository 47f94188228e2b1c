"""TAKEOFF: climb straight up to the takeoff altitude above home (MIS_TAKEOFF_ALT, or the
command's), then HOLD."""
from __future__ import annotations

import math

from ..mavconst import ACCEPTED, DENIED, INFO, WARNING
from ..modes import HOLD, TAKEOFF
from ..setpoints import Hold as HoldPoint
from ..setpoints import MinJerkPath
from .base import FlightMode


class Takeoff(FlightMode):
    ID = TAKEOFF

    def activate(self, c, s, arg=None):
        g = c.params.get
        alt = c.takeoff_alt or g("MIS_TAKEOFF_ALT")
        path = MinJerkPath((s[0], s[1], s[2]), s[8]).add((s[0], s[1], c.home_local[2] + alt), g("MIS_SPEED"))
        c.flight.start(s, path, reset_ctrl=c.flight.landed)
        c.takeoff_alt = None

    def done(self, c, s, src):
        c.mode = HOLD
        c.text("Takeoff complete: HOLD", INFO)
        c.flight.start(s, HoldPoint(src.end, src.end_yaw), reset_ctrl=False)

    def request(self, c, rel_alt):
        """The request to take off to rel_alt m above home (None: MIS_TAKEOFF_ALT): refused out of
        0.2 to 100 m or in the air; selected while disarmed (arming takes off, as PX4)."""
        lo, hi = 0.2, 100.0
        g = c.params.get
        if rel_alt is None:
            rel_alt = g("MIS_TAKEOFF_ALT")
        if not (math.isfinite(rel_alt) and lo <= rel_alt <= hi):
            amsl = g("HOME_ALT") + c.home_local[2]
            c.text(f"Takeoff refused: {rel_alt + amsl:.1f} m AMSL is {rel_alt:+.1f} m from home "
                      f"({amsl:.1f} m AMSL), not {lo:g} to {hi:g} m above it (NAV_TAKEOFF param7 is "
                      "AMSL; NaN for MIS_TAKEOFF_ALT)", WARNING)
            return DENIED
        if c.armed and not c.flight.landed:
            c.text("Takeoff refused: already in the air", WARNING)
            return DENIED
        c.takeoff_alt = rel_alt
        if c.mode != TAKEOFF:
            c.text("Mode TAKEOFF", INFO)
        c.mode = TAKEOFF
        c.mission.running = False
        if c.armed:
            c.pending = ("mode", TAKEOFF)
        return ACCEPTED
