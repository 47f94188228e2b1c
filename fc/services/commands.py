"""The command microservice: COMMAND_LONG and COMMAND_INT (x, y, z as params 5-7), always answered
with a COMMAND_ACK to the sender. NaN means "no value" for float params (spec); the integral
params 1-4 read it as 0. The flight commands go to the commander (arm / disarm, set mode,
mission start, takeoff, land, return to launch, reposition); every other command to the service
that declares it (COMMANDS); an unknown one is UNSUPPORTED, and one whose handler fails on its
values is DENIED with the reason in a STATUSTEXT. SET_MODE (the message QGroundControl sends)
is read as DO_SET_MODE is, and answered with a COMMAND_ACK for MAV_CMD_DO_SET_MODE as PX4 does.

Altitudes, as PX4 reads them: NAV_TAKEOFF and DO_REPOSITION in COMMAND_LONG carry an AMSL
altitude in param7; in COMMAND_INT the frame says (MAV_FRAME_GLOBAL(_INT): AMSL,
MAV_FRAME_GLOBAL_RELATIVE_ALT(_INT): above home); NaN keeps the default (MIS_TAKEOFF_ALT for a
takeoff, the current altitude for a reposition). Any other frame is refused. DO_REPOSITION's yaw
(param4) is in radians as PX4 reads it, its speed (param1, m/s) used when in (0, 20]."""
from __future__ import annotations

import math

from ..common import geo
from ..mavconst import ACCEPTED, DENIED, FORCE_DISARM, UNSUPPORTED
from ..modes import LAND, RTL
from ..common import frames
from ..modes import split
from .base import R, Service

AMSL_FRAMES = (R.MAV_FRAME_GLOBAL, R.MAV_FRAME_GLOBAL_INT)
REL_FRAMES = (R.MAV_FRAME_GLOBAL_RELATIVE_ALT, R.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT)


class Commands(Service):
    NAME = "commands"
    MESSAGES = {"COMMAND_LONG": "command", "COMMAND_INT": "command", "SET_MODE": "set_mode_msg"}
    COMMANDS = {R.MAV_CMD_COMPONENT_ARM_DISARM: "arm", R.MAV_CMD_DO_SET_MODE: "set_mode",
                R.MAV_CMD_MISSION_START: "mission_start", R.MAV_CMD_NAV_TAKEOFF: "takeoff",
                R.MAV_CMD_NAV_LAND: "land", R.MAV_CMD_NAV_RETURN_TO_LAUNCH: "rtl",
                R.MAV_CMD_DO_REPOSITION: "reposition", R.MAV_CMD_RUN_PREARM_CHECKS: "prearm"}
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

    def set_mode_msg(self, m, now):
        if m.target_system != self.mav.srcSystem:
            return
        main, sub = split(m.custom_mode)
        res = self.ctx.commander.request_mode(m.base_mode, main, sub)
        self.out.send(self.mav.command_ack_encode(R.MAV_CMD_DO_SET_MODE, res, 0, 0, m.get_srcSystem(),
                                                  m.get_srcComponent()))

    # ---------------------------------------------------------------- the commander's
    def arm(self, cmd, p, m, now):
        return self.ctx.commander.arm(p[0] == 1.0, int(round(p[1])) == FORCE_DISARM)

    def prearm(self, cmd, p, m, now):
        """MAV_CMD_RUN_PREARM_CHECKS: the gain check's verdict in a STATUSTEXT (and in SYS_STATUS's
        pre-arm bit, always); DENIED while armed, as the spec allows."""
        c = self.ctx.commander
        if c.armed:
            return DENIED
        g = c.gain_check
        self.out.text(g.text, R.MAV_SEVERITY_INFO if g.ok else R.MAV_SEVERITY_WARNING)
        return ACCEPTED

    def set_mode(self, cmd, p, m, now):
        return self.ctx.commander.request_mode(int(p[0]), int(p[1]), int(p[2]))

    def mission_start(self, cmd, p, m, now):
        last = m.param2 if math.isfinite(m.param2) else -1.0
        return self.ctx.commander.mission_start(p[0], last)

    def _altitude(self, m, z):
        """Metres above home of an altitude as the command gives it (None: not given)."""
        c = self.ctx.commander
        if not math.isfinite(z):
            return None
        home_amsl = c.params.get("HOME_ALT") + c.home_local[2]
        if m.get_type() == "COMMAND_INT":
            if m.frame in REL_FRAMES:
                return z
            if m.frame not in AMSL_FRAMES:
                raise ValueError(f"frame {m.frame}: use MAV_FRAME_GLOBAL(_INT) or _RELATIVE_ALT(_INT)")
        return z - home_amsl

    def takeoff(self, cmd, p, m, now):
        # disarmed, it selects TAKEOFF and arming takes off (PX4; QGroundControl's takeoff relies on it)
        return self.ctx.commander.takeoff(self._altitude(m, p[6]))

    def land(self, cmd, p, m, now):
        return self.ctx.commander.set_mode(LAND)

    def rtl(self, cmd, p, m, now):
        return self.ctx.commander.set_mode(RTL)

    def reposition(self, cmd, p, m, now):
        c = self.ctx.commander
        rel = self._altitude(m, p[6])
        if m.get_type() == "COMMAND_INT":
            lat, lon = (m.x * 1e-7, m.y * 1e-7) if (m.x or m.y) else (None, None)
        else:
            ok = math.isfinite(m.param5) and math.isfinite(m.param6)
            lat, lon = (m.param5, m.param6) if ok else (None, None)
        if lat is not None and not (-90 <= lat <= 90 and -180 <= lon <= 180):
            raise ValueError(f"latitude {lat}, longitude {lon} out of range")
        hx, hy, hz = c.home_local
        origin = c.origin()
        z = None if rel is None else hz + rel
        if lat is None:
            x = y = None
        else:
            n, e, _ = geo.global_to_ned(lat, lon, origin[2], origin)
            x, y, _ = frames.pos_from_ned(n, e, 0.0)
        yaw = -m.param4 if math.isfinite(m.param4) else None     # radians, as PX4 (and MAVSDK) read it
        speed = m.param1 if math.isfinite(m.param1) and 0 < m.param1 <= 20 else None
        return c.reposition((x, y, z), yaw, speed)
