"""RTL (PX4's Return): climb to RTL_RETURN_ALT above home if lower, fly over home, land, disarm."""
from __future__ import annotations

from ..modes import RTL
from ..setpoints import MinJerkPath
from .base import FlightMode


class Rtl(FlightMode):
    ID = RTL

    def activate(self, c, s, arg=None):
        g = c.params.get
        hx, hy, hz = c.home_local
        up = max(s[2], hz + g("RTL_RETURN_ALT"))
        path = MinJerkPath((s[0], s[1], s[2]), s[8]).add((s[0], s[1], up), g("MIS_SPEED")) \
            .add((hx, hy, up), g("MIS_SPEED")).add((hx, hy, -0.3), g("LAND_SPEED"))
        c.flight.start(s, path, reset_ctrl=c.flight.landed)
