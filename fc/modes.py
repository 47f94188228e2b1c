"""The flight modes' numbers (HEARTBEAT.custom_mode), light enough for a ground station to import.

The numbers are ArduCopter's where a mode matches (MAVProxy names a GENERIC autopilot's modes
with ArduCopter's table): LOITER 5 = HOLD, AUTO 3, GUIDED 4 = OFFBOARD, RTL 6, LAND 9; TAKEOFF
(100) has no ArduCopter counterpart. What each mode does: fc/commander.py.
"""
HOLD, AUTO, OFFBOARD, TAKEOFF, LAND, RTL = 5, 3, 4, 100, 9, 6
MODE_NAMES = {HOLD: "HOLD", AUTO: "AUTO", OFFBOARD: "OFFBOARD", TAKEOFF: "TAKEOFF", LAND: "LAND",
              RTL: "RTL"}
