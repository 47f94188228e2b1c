"""Offboard setpoints: SET_POSITION_TARGET_LOCAL_NED in MAV_FRAME_LOCAL_NED (position, velocity,
acceleration, yaw, yaw rate, as its type_mask says; NaN anywhere and it is dropped), handed to
the commander, which flies them in OFFBOARD mode (fc.setpoints.Offboard) and falls back to HOLD
after OFB_LOSS_T s of simulation time without one."""
from __future__ import annotations

import math

from ..common import frames
from .base import R, Service


class OffboardSetpoints(Service):
    NAME = "offboard"
    MESSAGES = {"SET_POSITION_TARGET_LOCAL_NED": "setpoint"}
    CAPABILITIES = R.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED

    def setpoint(self, m, now):
        if m.coordinate_frame != R.MAV_FRAME_LOCAL_NED:
            return
        tm = m.type_mask
        pos = None if tm & 0x7 else frames.pos_from_ned(m.x, m.y, m.z)
        vel = None if tm & 0x38 else frames.pos_from_ned(m.vx, m.vy, m.vz)
        acc = None if tm & 0x1C0 else frames.pos_from_ned(m.afx, m.afy, m.afz)
        yaw = None if tm & 0x400 else -m.yaw
        yaw_rate = None if tm & 0x800 else -m.yaw_rate
        nums = [x for v in (pos, vel, acc) if v is not None for x in v]
        nums += [v for v in (yaw, yaw_rate) if v is not None]
        if not all(math.isfinite(x) for x in nums):
            return
        self.ctx.commander.setpoint((pos, vel, acc, yaw, yaw_rate), now)
