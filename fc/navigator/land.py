"""LAND: descend where the vehicle is at LAND_SPEED; disarm on touch-down (c.landing_done)."""
from __future__ import annotations

from ..modes import LAND
from ..setpoints import MinJerkPath
from .base import FlightMode


class Land(FlightMode):
    ID = LAND

    def activate(self, c, s, arg=None):
        path = MinJerkPath((s[0], s[1], s[2]), s[8]).add((s[0], s[1], -0.3), c.params.get("LAND_SPEED"))
        c.flight.start(s, path, reset_ctrl=c.flight.landed)
