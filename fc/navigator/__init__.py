"""The flight modes as objects, as PX4's navigator modes: each starts its reference when it is
entered (`activate`), watches the flight on every step (`step`) and says what happens when its
reference is flown to its end (`done`). The commander (fc/commander.py) keeps arming, home and
the mode requests, and hands each step to the mode in force.

    HOLD      fc/navigator/hold.py       idle on the ground, hold in the air, or fly to a point
    TAKEOFF   fc/navigator/takeoff.py    climb, then HOLD
    LAND      fc/navigator/land.py       descend, disarm on touch-down
    RTL       fc/navigator/rtl.py        climb, fly home, land
    OFFBOARD  fc/navigator/offboard.py   streamed setpoints; lost: HOLD
    MISSION   fc/navigator/mission.py    the mission from its current item
"""
from __future__ import annotations

from ..modes import AUTO, HOLD, LAND, OFFBOARD, RTL, TAKEOFF
from .hold import Hold
from .land import Land
from .mission import MissionMode
from .offboard import Offboard
from .rtl import Rtl
from .takeoff import Takeoff


def modes() -> dict:
    """One object per mode, by its PX4 id (fc/modes.py)."""
    return {HOLD: Hold(), TAKEOFF: Takeoff(), LAND: Land(), RTL: Rtl(), OFFBOARD: Offboard(),
            AUTO: MissionMode()}
