"""Offboard setpoints: SET_POSITION_TARGET_LOCAL_NED in MAV_FRAME_LOCAL_NED (position, velocity,
acceleration, yaw, yaw rate, as its type_mask says), handed to the commander, which flies them in
OFFBOARD mode (fc.setpoints.Offboard) and falls back to HOLD after OFB_LOSS_T s of simulation
time without one. A setpoint is dropped, the last one kept, if any value it gives is NaN or
beyond what the FC flies (fc.limits: a position outside the mission area, a speed or an
acceleration above 30, a yaw rate above 200 deg/s); the first such and then one a second are
said in a STATUSTEXT. Yaw is wrapped, never refused."""
from __future__ import annotations

import math

from ..common import frames
from ..limits import ACCEL_MAX, SPEED_MAX, YAW_RATE_MAX, why_not_position, why_not_vector, wrap_pi
from .base import R, Service


class OffboardSetpoints(Service):
    NAME = "offboard"
    MESSAGES = {"SET_POSITION_TARGET_LOCAL_NED": "setpoint"}
    CAPABILITIES = R.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED

    def __init__(self, ctx):
        super().__init__(ctx)
        self.refused = 0
        self._said = -math.inf

    def setpoint(self, m, now):
        if m.coordinate_frame != R.MAV_FRAME_LOCAL_NED:
            return
        tm = m.type_mask
        pos = None if tm & 0x7 else frames.pos_from_ned(m.x, m.y, m.z)
        vel = None if tm & 0x38 else frames.pos_from_ned(m.vx, m.vy, m.vz)
        acc = None if tm & 0x1C0 else frames.pos_from_ned(m.afx, m.afy, m.afz)
        yaw = None if tm & 0x400 else -m.yaw
        yaw_rate = None if tm & 0x800 else -m.yaw_rate
        why = None
        if yaw is not None and not math.isfinite(yaw) or yaw_rate is not None and not math.isfinite(yaw_rate):
            why = "yaw not finite"
        elif yaw_rate is not None and abs(yaw_rate) > YAW_RATE_MAX:
            why = f"yaw rate {math.degrees(abs(yaw_rate)):.3g} deg/s (limit {math.degrees(YAW_RATE_MAX):g})"
        why = why or (None if pos is None or why_not_position(pos) is None else "position " + why_not_position(pos)) \
            or why_not_vector(vel, SPEED_MAX, "speed", "m/s") or why_not_vector(acc, ACCEL_MAX, "acceleration", "m/s^2")
        if why is not None:
            self.refused += 1
            if now - self._said >= 1.0:
                self._said = now
                self.out.text(f"Offboard setpoint refused ({self.refused} so far): {why}", R.MAV_SEVERITY_WARNING)
            return
        self.ctx.commander.setpoint((pos, vel, acc, None if yaw is None else wrap_pi(yaw), yaw_rate), now)
