"""The flight modes, in PX4's custom-mode layout (light enough for a ground station to import).

The FC identifies itself as a PX4 autopilot (HEARTBEAT.autopilot = MAV_AUTOPILOT_PX4) because
that is the one layout MAVSDK, QGroundControl and pymavlink / MAVProxy all decode the same way:
HEARTBEAT.custom_mode = main_mode << 16 | sub_mode << 24 (PX4's px4_custom_mode.h), and a mode
request is MAV_CMD_DO_SET_MODE (param1 base mode with MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
param2 main mode, param3 sub mode) or SET_MODE (base_mode, custom_mode in the same layout).

  mode      main.sub   PX4 / QGroundControl  MAVProxy   what it does (fc/commander.py)
  HOLD      4.3        Hold                  LOITER     hold the position (idle on the ground)
  MISSION   4.4        Mission               MISSION    fly the uploaded mission
  RTL       4.5        Return                RTL        climb, fly over home, land, disarm
  LAND      4.6        Land                  LAND       descend where it is, disarm
  TAKEOFF   4.2        Takeoff               TAKEOFF    climb to MIS_TAKEOFF_ALT, then HOLD
  OFFBOARD  6.0        Offboard              OFFBOARD   follow streamed setpoints

Every other (main, sub) pair is refused with its reason (`decode`); none is mapped to another.
"""
from __future__ import annotations

# PX4_CUSTOM_MAIN_MODE_* and PX4_CUSTOM_SUB_MODE_AUTO_*
MAIN = {1: "MANUAL", 2: "ALTCTL", 3: "POSCTL", 4: "AUTO", 5: "ACRO", 6: "OFFBOARD", 7: "STABILIZED",
        8: "RATTITUDE", 9: "SIMPLE", 10: "TERMINATION"}
AUTO_SUB = {1: "READY", 2: "TAKEOFF", 3: "LOITER", 4: "MISSION", 5: "RTL", 6: "LAND", 7: "RTGS",
            8: "FOLLOW_TARGET", 9: "PRECLAND", 10: "VTOL_TAKEOFF"}


def px4_mode(main: int, sub: int = 0) -> int:
    return (main << 16) | (sub << 24)


def split(custom_mode: int) -> tuple[int, int]:
    return (custom_mode >> 16) & 0xFF, (custom_mode >> 24) & 0xFF


HOLD, AUTO, RTL, LAND, TAKEOFF = (px4_mode(4, s) for s in (3, 4, 5, 6, 2))
OFFBOARD = px4_mode(6)
MISSION = AUTO
MODE_NAMES = {HOLD: "HOLD", AUTO: "MISSION", OFFBOARD: "OFFBOARD", TAKEOFF: "TAKEOFF", LAND: "LAND",
              RTL: "RTL"}
NO_STICKS = {1, 2, 3, 5, 7, 8, 9}     # modes flown with a pilot's sticks: there is no RC input here


def name(main: int, sub: int) -> str:
    """PX4's name of a (main, sub) pair, for messages ("AUTO.LOITER", "POSCTL", "main 42")."""
    if main == 4:
        return f"AUTO.{AUTO_SUB.get(sub, sub)}"
    if main in MAIN:
        return MAIN[main] if sub == 0 else f"{MAIN[main]}.{sub}"
    return f"main mode {main}" + (f" sub mode {sub}" if sub else "")


def decode(base_mode: int, main: int, sub: int):
    """A mode request: (mode, "") if the FC flies it, else (None, the reason)."""
    if not base_mode & 1:       # MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        return None, (f"base mode {base_mode} without MAV_MODE_FLAG_CUSTOM_MODE_ENABLED: "
                      "ask for a PX4 custom mode (main, sub)")
    mode = px4_mode(main, sub)
    if mode in MODE_NAMES:
        return mode, ""
    if main in NO_STICKS:
        return None, f"{name(main, sub)} needs manual control input (sticks): none on this vehicle"
    if main == 4 and sub == 0:
        return None, "AUTO without a sub mode: ask for AUTO.MISSION (4, 4) or AUTO.LOITER (4, 3)"
    return None, f"{name(main, sub)} is not a mode of this vehicle"
