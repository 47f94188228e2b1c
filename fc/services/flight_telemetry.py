"""The flight's telemetry, stamped with simulation time, in NED as the spec says (the frames are
converted in fc/common/frames.py), sent through the lean packer:
  LOCAL_POSITION_NED, ATTITUDE, GLOBAL_POSITION_INT (flat earth around HOME_LAT/LON/ALT)
  POSITION_TARGET_LOCAL_NED   the reference of the active source
  ATTITUDE_TARGET             q: the outer loop's r_phi, r_theta of eqs. (19), (14) and the
                              reference yaw; rates: the filtered reference's; thrust / THR_MAX
  DEBUG_FLOAT_ARRAY "CTRL"    the controller's internals (fc/telemetry.py, CTRL_FIELDS)
The reference messages go out only while a reference is flown; none before the first state."""
from __future__ import annotations

import math

from ..common import geo
from ..common import frames
from ..telemetry_format import CTRL_ARRAY_ID
from .base import R, Service


def _i16(v):
    return int(max(-32767, min(32767, round(v))))


class Telemetry(Service):
    NAME = "telemetry"
    FRAMES = ("LOCAL_POSITION_NED", "ATTITUDE", "GLOBAL_POSITION_INT", "POSITION_TARGET_LOCAL_NED",
              "ATTITUDE_TARGET", "DEBUG_FLOAT_ARRAY")
    PROVIDES = {R.MAVLINK_MSG_ID_LOCAL_POSITION_NED: "local_position_ned", R.MAVLINK_MSG_ID_ATTITUDE: "attitude",
                R.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: "global_position_int",
                R.MAVLINK_MSG_ID_POSITION_TARGET_LOCAL_NED: "position_target",
                R.MAVLINK_MSG_ID_ATTITUDE_TARGET: "attitude_target",
                R.MAVLINK_MSG_ID_DEBUG_FLOAT_ARRAY: "ctrl_array"}

    def _state(self):
        f = self.ctx.commander.flight
        return f.last_state, (f.t_us or 0) // 1000

    def local_position_ned(self):
        s, ms = self._state()
        if s is None:
            return
        n, e, d = frames.pos_to_ned(s[0], s[1], s[2])
        vn, ve, vd = frames.pos_to_ned(s[3], s[4], s[5])
        self.out.frame("LOCAL_POSITION_NED", ms, n, e, d, vn, ve, vd)

    def attitude(self):
        s, ms = self._state()
        if s is None:
            return
        roll, pitch, yaw = frames.euler_to_ned(s[6], s[7], s[8])
        p, q, r = frames.euler_rates_to_body(roll, pitch, yaw, *frames.euler_to_ned(s[9], s[10], s[11]))
        self.out.frame("ATTITUDE", ms, roll, pitch, yaw, p, q, r)

    def global_position_int(self):
        s, ms = self._state()
        if s is None:
            return
        c = self.ctx.commander
        n, e, d = frames.pos_to_ned(s[0], s[1], s[2])
        vn, ve, vd = frames.pos_to_ned(s[3], s[4], s[5])
        lat, lon, alt = geo.ned_to_global(n, e, d, c.origin())
        hdg = int(round(math.degrees(-s[8]) * 100)) % 36000
        self.out.frame("GLOBAL_POSITION_INT",
                       ms, int(round(lat * 1e7)), int(round(lon * 1e7)), int(alt * 1000),
                       int((s[2] - c.home_local[2]) * 1000),
                       _i16(vn * 100), _i16(ve * 100), _i16(vd * 100), hdg)

    def _flying(self):
        f = self.ctx.commander.flight
        s, ms = self._state()
        if s is None or f.out is None or f.source is None:
            return None
        return f, s, ms, f.out

    def position_target(self):
        f = self._flying()
        if f is None:
            return
        c, s, ms, out = f
        rp, rv, ra, rpsi, rpsid, _ = c.ref
        rn, rvn, ran = frames.pos_to_ned(*rp), frames.pos_to_ned(*rv), frames.pos_to_ned(*ra)
        self.out.frame("POSITION_TARGET_LOCAL_NED",
                       ms, R.MAV_FRAME_LOCAL_NED, 0, rn[0], rn[1], rn[2], rvn[0], rvn[1], rvn[2],
                       ran[0], ran[1], ran[2], -rpsi, -rpsid)

    def attitude_target(self):
        f = self._flying()
        if f is None:
            return
        c, s, ms, out = f
        cr, cp, cy = frames.euler_to_ned(out.cmd_att[0], out.cmd_att[1], out.ref_att[2])
        fr, fp, fy = frames.euler_to_ned(*out.ref_att)
        drr, drp, dry = frames.euler_to_ned(*out.ref_att_rate)
        bp, bq, br = frames.euler_rates_to_body(fr, fp, fy, drr, drp, dry)
        thr = out.u[0] / self.ctx.params.get("THR_MAX")
        self.out.frame("ATTITUDE_TARGET", ms, 0, frames.euler_to_quat(cr, cp, cy), bp, bq, br, thr)

    def ctrl_array(self):
        f = self._flying()
        if f is None:
            return
        c, s, ms, out = f
        u = out.u
        rp = c.ref[0]
        data = [c.ref_time(), u[0], u[1], u[2], u[3], *out.sigma, *out.ref_att, *out.err, s[6], s[7], s[8],
                c.energy, float(self.ctx.params.get("CTRL_TYPE")), out.u_zz, *out.cmd_att,
                rp[0], rp[1], rp[2], s[0], s[1], s[2], *out.aux, float(getattr(c.source, "t_end", c.source.duration))]
        data += [0.0] * (58 - len(data))
        self.out.frame("DEBUG_FLOAT_ARRAY", c.t_us, b"CTRL", CTRL_ARRAY_ID, data)
