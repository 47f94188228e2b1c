"""What a flight mode is (fc/navigator): a reference started when it is entered, per-step checks,
and what follows when its reference is flown to its end."""
from __future__ import annotations


class FlightMode:
    ID = -1

    def activate(self, c, s, arg=None):
        """Entered at state s (paper frame): start the mode's reference (c: the commander)."""

    def step(self, c, s) -> bool:
        """Every step, before its end is looked at; True: the step is dealt with."""
        return False

    def done(self, c, s, src):
        """Its reference src was flown to its end (not a landing: c.landing_done is that)."""
