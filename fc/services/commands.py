"""The command microservice: COMMAND_LONG and COMMAND_INT (x, y, z as params 5-7), always answered
with a COMMAND_ACK to the sender. NaN means "no value" for float params (spec); the integral
params 1-4 read it as 0. The flight commands go to the commander (arm / disarm, set mode,
mission start, takeoff, land, return to launch); every other command to the service that
declares it (COMMANDS); an unknown one is UNSUPPORTED, and one whose handler fails on its
values is DENIED with the reason in a STATUSTEXT."""
from __future__ import annotations

import math

from ..commander import CUSTOM_MODE_ENABLED, DENIED, FORCE_DISARM, LAND, RTL, UNSUPPORTED
from .base import R, Service


class Commands(Service):
    NAME = "commands"
    MESSAGES = {"COMMAND_LONG": "command", "COMMAND_INT": "command"}
    COMMANDS = {R.MAV_CMD_COMPONENT_ARM_DISARM: "arm", R.MAV_CMD_DO_SET_MODE: "set_mode",
                R.MAV_CMD_MISSION_START: "mission_start", R.MAV_CMD_NAV_TAKEOFF: "takeoff",
                R.MAV_CMD_NAV_LAND: "land", R.MAV_CMD_NAV_RETURN_TO_LAUNCH: "rtl"}
    CAPABILITIES = R.MAV_PROTOCOL_CAPABILITY_COMMAND_INT

    def command(self, m, now):
        cmd = m.command
        if m.get_type() == "COMMAND_INT":
            p5, p6, p7 = m.x, m.y, m.z
        else:
            p5, p6, p7 = m.param5, m.param6, m.param7
        p = tuple(v if math.isfinite(v) else 0.0 for v in (m.param1, m.param2, m.param3, m.param4)) + (p5, p6, p7)
        handler = self.ctx.router.commands.get(cmd)
        then = None
        try:
            res = UNSUPPORTED if handler is None else handler(cmd, p, m, now)
            if isinstance(res, tuple):
                res, then = res
        except (ValueError, OverflowError, TypeError) as e:
            self.out.text(f"Command {cmd} rejected: {e}", R.MAV_SEVERITY_WARNING)
            res, then = DENIED, None
        self.out.send(self.mav.command_ack_encode(cmd, res, 0, 0, m.get_srcSystem(), m.get_srcComponent()))
        if then is not None:
            then()

    # ---------------------------------------------------------------- the commander's
    def arm(self, cmd, p, m, now):
        return self.ctx.commander.arm(p[0] == 1.0, int(round(p[1])) == FORCE_DISARM)

    def set_mode(self, cmd, p, m, now):
        return self.ctx.commander.set_mode(int(p[0]), int(p[1]))

    def mission_start(self, cmd, p, m, now):
        return self.ctx.commander.mission_start(int(p[0]) if p[0] > 0 else 0)

    def takeoff(self, cmd, p, m, now):
        return self.ctx.commander.takeoff(p[6])

    def land(self, cmd, p, m, now):
        return self.ctx.commander.set_mode(CUSTOM_MODE_ENABLED, LAND)

    def rtl(self, cmd, p, m, now):
        return self.ctx.commander.set_mode(CUSTOM_MODE_ENABLED, RTL)
