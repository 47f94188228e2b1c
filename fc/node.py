"""The FC process: a MAVLink autopilot on the GCS link, the control loop on the HIL link.

One thread. Each HIL state (simulation clock) runs the controller and is answered at once; GCS
messages are served between steps; heartbeats go out at 1 Hz of wall time.

Flight modes (HEARTBEAT.custom_mode, with MAV_MODE_FLAG_CUSTOM_MODE_ENABLED in base_mode; the
numbers are ArduCopter's where the mode matches, so that MAVProxy names them):
  5   HOLD      on the ground: motors idle; in the air: hold the position where HOLD began
  3   AUTO      fly the uploaded mission; arming in AUTO starts it on the same step (as PX4's
                mission mode does); MAV_CMD_MISSION_START starts it when armed
  4   OFFBOARD  ("GUIDED") follow streamed SET_POSITION_TARGET_LOCAL_NED; entered only while
                setpoints arrive; after OFB_LOSS_T s without one, HOLD (PX4's offboard loss)
  100 TAKEOFF   climb to the takeoff altitude, then HOLD (entered by MAV_CMD_NAV_TAKEOFF)
  9   LAND      descend at LAND_SPEED, disarm on touch-down
  6   RTL       fly over the home position (where the vehicle was armed), then land

Telemetry (simulation-time stamps; default intervals below, each changeable with
MAV_CMD_SET_MESSAGE_INTERVAL, in simulation time):
  LOCAL_POSITION_NED, ATTITUDE                     TLM_RATE
  POSITION_TARGET_LOCAL_NED, ATTITUDE_TARGET
  (q: the outer loop's r_phi, r_theta of eqs. (19), (14) and the reference yaw; rates: the
  filtered reference's), DEBUG_FLOAT_ARRAY "CTRL"  TLM_RATE while a reference is flown
  GLOBAL_POSITION_INT                               10 Hz
  SYS_STATUS, SYSTEM_TIME, EXTENDED_SYS_STATE, MISSION_CURRENT   1 Hz
  HOME_POSITION                                     on arming and on request
  MISSION_ITEM_REACHED                              when a waypoint is passed
  HEARTBEAT (1 Hz wall), STATUSTEXT (events), TIMESYNC (answers)
"""
from __future__ import annotations

import math
import select
import signal
import time

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from . import geo, protocol_version
from .common import frames, hil, hilcodec
from .common.jit import kernel
from .control import NAMES, FlightController, Output, control_step, energy_step
from .common.link import UdpLink
from .mission import MissionServer, plan_plain
from .params import PARAMS, ParamError, ParamStore
from .setpoints import Hold, MinJerkPath, Offboard
from .trajectory import Trajectory, traj_eval

# custom_mode numbers follow ArduCopter's where a mode matches (MAVProxy names a GENERIC
# autopilot's modes with ArduCopter's table): LOITER 5 = HOLD, AUTO 3, GUIDED 4 = OFFBOARD,
# RTL 6, LAND 9; TAKEOFF (100) has no ArduCopter counterpart.
HOLD, AUTO, OFFBOARD, TAKEOFF, LAND, RTL = 5, 3, 4, 100, 9, 6
MODE_NAMES = {HOLD: "HOLD", AUTO: "AUTO", OFFBOARD: "OFFBOARD", TAKEOFF: "TAKEOFF", LAND: "LAND",
              RTL: "RTL"}
FORCE_DISARM = 21196
R = mavlink

from .telemetry import CTRL_ARRAY_ID, CTRL_FIELDS, Packer  # noqa: E402,F401 (re-exported)

ID = {name: getattr(R, f"MAVLINK_MSG_ID_{name}") for name in (
    "LOCAL_POSITION_NED", "ATTITUDE", "POSITION_TARGET_LOCAL_NED", "ATTITUDE_TARGET",
    "DEBUG_FLOAT_ARRAY", "GLOBAL_POSITION_INT", "SYS_STATUS", "SYSTEM_TIME", "EXTENDED_SYS_STATE",
    "MISSION_CURRENT", "HOME_POSITION", "GPS_GLOBAL_ORIGIN", "AUTOPILOT_VERSION", "HEARTBEAT")}
ID["PROTOCOL_VERSION"] = protocol_version.MSG_ID
REF_STREAMS = {ID["POSITION_TARGET_LOCAL_NED"], ID["ATTITUDE_TARGET"], ID["DEBUG_FLOAT_ARRAY"]}
# simulated sensors (the simulator's truth stands for all of them); battery: a full 4S pack
SENSORS = (R.MAV_SYS_STATUS_SENSOR_3D_GYRO | R.MAV_SYS_STATUS_SENSOR_3D_ACCEL
           | R.MAV_SYS_STATUS_SENSOR_3D_MAG | R.MAV_SYS_STATUS_SENSOR_GPS
           | R.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE | R.MAV_SYS_STATUS_GEOFENCE
           | R.MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL | R.MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION
           | R.MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL | R.MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL
           | R.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS)
CAPABILITIES = (R.MAV_PROTOCOL_CAPABILITY_MISSION_INT | R.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
                | R.MAV_PROTOCOL_CAPABILITY_MAVLINK2 | R.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
                | R.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED)


class Autopilot:
    def __init__(self, gcs: UdpLink, hil_link: UdpLink, params: ParamStore | None = None, log=print,
                 storage: str | None = None):
        self.gcs = gcs
        self.hil = hil_link
        self.mav = gcs.mav
        self.log = log
        self.params = params or ParamStore()
        self.storage = storage
        self.ctrl = FlightController(self.params.gains())
        self.missions = MissionServer(self.mav, self._on_mission, self._can_change_mission,
                                      home=self.origin)
        self.traj = None              # timed trajectory of the mission (None: plain or none)
        self.mode = HOLD
        self.armed = False
        self.source = None            # the active reference generator
        self.src_t0_us = 0            # simulation time (us) at which it started
        self.running = False          # a mission is being flown
        self.land_at_end = False
        self.pending = None           # action to start on the next HIL step
        self.t0_us = 0
        self.t_us = None              # last simulation time seen
        self.last_state = None
        self.landed = True
        self.home_local = (0.0, 0.0, 0.0)
        self.energy = 0.0
        self.cur_wp = -1
        self.dt_wp = 0.0
        self.t_first = 0.0
        self.last_hil_wall = None
        self.next_hb = 0.0
        self.h = 0.001
        self.out = None
        self.packer = Packer(self.mav, ("LOCAL_POSITION_NED", "ATTITUDE", "GLOBAL_POSITION_INT",
                                        "POSITION_TARGET_LOCAL_NED", "ATTITUDE_TARGET",
                                        "DEBUG_FLOAT_ARRAY"))
        self._batch = None
        self.u = (0.0, 0.0, 0.0, 0.0)
        self.done = False
        self.offboard = None
        self.last_sp_wall = None
        self.sp = None
        self.ref_flat = None
        self.reply = None
        self.takeoff_alt = None
        self.intervals = {}
        self.due = {}
        self.next_due = 0             # earliest due time of any stream (us)
        self._default_intervals()

    # ---------------------------------------------------------------- helpers
    def send(self, msg):
        if self._batch is not None:
            self.gcs.mav.send(msg)
            self._batch.append(self.gcs.sink.buf)
        else:
            self.gcs.send(msg)

    def emit(self, name: str, *args):
        """A streamed message through the lean packer (the same frame as mav.<name>_encode)."""
        buf = self.packer.frame(name, *args)
        if self._batch is not None:
            self._batch.append(buf)
        else:
            self.gcs.send_bytes(buf)

    def statustext(self, text: str, severity=R.MAV_SEVERITY_INFO):
        """STATUSTEXT, split into 50-character chunks with id / chunk_seq when longer."""
        self.log(f"fc: {text}")
        data = text.encode("ascii", "replace")
        if len(data) <= 50:
            self.send(self.mav.statustext_encode(severity, data))
            return
        self.text_id = (getattr(self, "text_id", 0) % 65535) + 1
        chunks = [data[i:i + 50] for i in range(0, len(data), 50)]
        for k, c in enumerate(chunks):
            self.send(self.mav.statustext_encode(severity, c, self.text_id, k))

    def _flush_texts(self):
        while self.missions.text:
            self.statustext(self.missions.text.pop(0))

    def origin(self):
        g = self.params.get
        return (g("HOME_LAT") * 1e-7, g("HOME_LON") * 1e-7, g("HOME_ALT"))

    def _can_change_mission(self):
        if self.running:
            return False, "a mission is being flown"
        return True, ""

    def _on_mission(self, items, traj, t_first, dt):
        self.traj = traj
        self.t_first, self.dt_wp = t_first, dt
        if not items and self.mode == AUTO and not self.armed:
            self.mode = HOLD

    @property
    def sim_t(self) -> float:
        return (self.t_us or 0) * 1e-6

    @property
    def ref(self):
        """The reference of the last step: (pos, vel, acc, yaw, yaw', yaw''), paper frame."""
        r = self.ref_flat
        return None if r is None else (r[0:3], r[3:6], r[6:9], r[9], r[10], r[11])

    def ref_time(self) -> float:
        """Seconds since the active reference started (integer microseconds first, so that the
        in-process runner, gcs/inprocess.py, reproduces it bit for bit)."""
        return ((self.t_us or 0) - self.src_t0_us) * 1e-6

    # ---------------------------------------------------------------- streams
    def _default_intervals(self):
        tl = int(1e6 / self.params.get("TLM_RATE"))
        for name in ("LOCAL_POSITION_NED", "ATTITUDE", "POSITION_TARGET_LOCAL_NED",
                     "ATTITUDE_TARGET", "DEBUG_FLOAT_ARRAY"):
            self.intervals[ID[name]] = tl
        self.intervals[ID["GLOBAL_POSITION_INT"]] = 100_000
        for name in ("SYS_STATUS", "SYSTEM_TIME", "EXTENDED_SYS_STATE", "MISSION_CURRENT"):
            self.intervals[ID[name]] = 1_000_000
        self.intervals[ID["HOME_POSITION"]] = 2_000_000

    def _default_interval(self, msgid):
        tl = int(1e6 / self.params.get("TLM_RATE"))
        if msgid in REF_STREAMS or msgid in (ID["LOCAL_POSITION_NED"], ID["ATTITUDE"]):
            return tl
        return {ID["GLOBAL_POSITION_INT"]: 100_000, ID["HOME_POSITION"]: 2_000_000}.get(msgid, 1_000_000)

    def heartbeat(self):
        base = R.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | R.MAV_MODE_FLAG_HIL_ENABLED | \
            R.MAV_MODE_FLAG_STABILIZE_ENABLED
        if self.armed:
            base |= R.MAV_MODE_FLAG_SAFETY_ARMED
        if self.mode in (AUTO, TAKEOFF, LAND, RTL):
            base |= R.MAV_MODE_FLAG_AUTO_ENABLED | R.MAV_MODE_FLAG_GUIDED_ENABLED
        elif self.mode in (HOLD, OFFBOARD):
            base |= R.MAV_MODE_FLAG_GUIDED_ENABLED
        status = R.MAV_STATE_ACTIVE if self.armed else R.MAV_STATE_STANDBY
        self.send(self.mav.heartbeat_encode(R.MAV_TYPE_QUADROTOR, R.MAV_AUTOPILOT_GENERIC,
                                            base, self.mode, status))

    def tick_wall(self, now: float):
        if now >= self.next_hb:
            self.heartbeat()
            self.next_hb = now + 1.0
            if self.t_us is None or (self.last_hil_wall is not None and now - self.last_hil_wall > 2.0):
                self.send_message(ID["SYS_STATUS"])   # still report while the simulator is away
        for m in self.missions.tick(now):
            self.send(m)
        self._flush_texts()

    def send_message(self, msgid) -> bool:
        """Send one message by id (streams and MAV_CMD_REQUEST_MESSAGE). False if unknown."""
        mav, s = self.mav, self.last_state
        ms = (self.t_us or 0) // 1000
        if msgid == ID["HEARTBEAT"]:
            self.heartbeat()
        elif msgid == ID["AUTOPILOT_VERSION"]:
            self.send(mav.autopilot_version_encode(CAPABILITIES, (0 << 24) | (2 << 16) | (0 << 8) | 255, 0, 0, 0,
                                                   b"\0" * 8, b"\0" * 8, b"\0" * 8, 0, 0, 1, b"\0" * 18))
        elif msgid == ID["PROTOCOL_VERSION"]:
            self.send(protocol_version.message())
        elif msgid == ID["SYS_STATUS"]:
            healthy = SENSORS if self._sim_alive() else 0
            if self._sim_alive():
                healthy |= R.MAV_SYS_STATUS_PREARM_CHECK
            self.send(mav.sys_status_encode(SENSORS | R.MAV_SYS_STATUS_PREARM_CHECK,
                                            SENSORS | R.MAV_SYS_STATUS_PREARM_CHECK, healthy,
                                            0, 16800, -1, 100, 0, 0, 0, 0, 0, 0))
        elif msgid == ID["SYSTEM_TIME"]:
            self.send(mav.system_time_encode(int(time.time() * 1e6), ms))
        elif msgid == ID["GPS_GLOBAL_ORIGIN"]:
            lat, lon, alt = self.origin()
            self.send(mav.gps_global_origin_encode(int(round(lat * 1e7)), int(round(lon * 1e7)),
                                                   int(alt * 1000), int(time.time() * 1e6)))
        elif msgid == ID["HOME_POSITION"]:
            n, e, d = frames.pos_to_ned(*self.home_local)
            lat, lon, alt = geo.ned_to_global(n, e, d, self.origin())
            self.send(mav.home_position_encode(int(round(lat * 1e7)), int(round(lon * 1e7)),
                                               int(alt * 1000), n, e, d, [1, 0, 0, 0], 0, 0, 0,
                                               int(time.time() * 1e6)))
        elif msgid == ID["EXTENDED_SYS_STATE"]:
            if self.landed:
                ls = R.MAV_LANDED_STATE_ON_GROUND
            elif self.mode in (LAND, RTL) and self.source is not None:
                ls = R.MAV_LANDED_STATE_LANDING
            elif self.mode == TAKEOFF:
                ls = R.MAV_LANDED_STATE_TAKEOFF
            else:
                ls = R.MAV_LANDED_STATE_IN_AIR
            self.send(mav.extended_sys_state_encode(R.MAV_VTOL_STATE_UNDEFINED, ls))
        elif msgid == ID["MISSION_CURRENT"]:
            if self.missions.items:
                self.send(mav.mission_current_encode(max(self.cur_wp, 0)))
        elif s is None:
            return msgid in self.intervals
        elif msgid == ID["LOCAL_POSITION_NED"]:
            n, e, d = frames.pos_to_ned(s[0], s[1], s[2])
            vn, ve, vd = frames.pos_to_ned(s[3], s[4], s[5])
            self.emit("LOCAL_POSITION_NED", ms, n, e, d, vn, ve, vd)
        elif msgid == ID["ATTITUDE"]:
            roll, pitch, yaw = frames.euler_to_ned(s[6], s[7], s[8])
            p, q, r = frames.euler_rates_to_body(roll, pitch, yaw, *frames.euler_to_ned(s[9], s[10], s[11]))
            self.emit("ATTITUDE", ms, roll, pitch, yaw, p, q, r)
        elif msgid == ID["GLOBAL_POSITION_INT"]:
            n, e, d = frames.pos_to_ned(s[0], s[1], s[2])
            vn, ve, vd = frames.pos_to_ned(s[3], s[4], s[5])
            lat, lon, alt = geo.ned_to_global(n, e, d, self.origin())
            hdg = int(round(math.degrees(-s[8]) * 100)) % 36000
            self.emit("GLOBAL_POSITION_INT",
                      ms, int(round(lat * 1e7)), int(round(lon * 1e7)), int(alt * 1000),
                      int((s[2] - self.home_local[2]) * 1000),
                      _i16(vn * 100), _i16(ve * 100), _i16(vd * 100), hdg)
        elif msgid in REF_STREAMS:
            self._reference_message(msgid, ms, s, self.out)
        else:
            return False
        return True

    def _reference_message(self, msgid, ms, s, out):
        if out is None or self.source is None:
            return
        tm = self.ref_time()
        if msgid == ID["POSITION_TARGET_LOCAL_NED"]:
            rp, rv, ra, rpsi, rpsid, _ = self.ref
            rn, rvn, ran = frames.pos_to_ned(*rp), frames.pos_to_ned(*rv), frames.pos_to_ned(*ra)
            self.emit("POSITION_TARGET_LOCAL_NED",
                      ms, R.MAV_FRAME_LOCAL_NED, 0, rn[0], rn[1], rn[2], rvn[0], rvn[1], rvn[2],
                      ran[0], ran[1], ran[2], -rpsi, -rpsid)
        elif msgid == ID["ATTITUDE_TARGET"]:
            cr, cp, cy = frames.euler_to_ned(out.cmd_att[0], out.cmd_att[1], out.ref_att[2])
            fr, fp, fy = frames.euler_to_ned(*out.ref_att)
            drr, drp, dry = frames.euler_to_ned(*out.ref_att_rate)
            bp, bq, br = frames.euler_rates_to_body(fr, fp, fy, drr, drp, dry)
            thr = out.u[0] / self.params.get("THR_MAX")
            self.emit("ATTITUDE_TARGET", ms, 0, frames.euler_to_quat(cr, cp, cy), bp, bq, br, thr)
        elif msgid == ID["DEBUG_FLOAT_ARRAY"]:
            u = out.u
            rp = self.ref[0]
            data = [tm, u[0], u[1], u[2], u[3], *out.sigma, *out.ref_att, *out.err, s[6], s[7], s[8],
                    self.energy, float(self.params.get("CTRL_TYPE")), out.u_zz, *out.cmd_att,
                    rp[0], rp[1], rp[2], s[0], s[1], s[2], *out.aux]
            data += [0.0] * (58 - len(data))
            self.emit("DEBUG_FLOAT_ARRAY", self.t_us, b"CTRL", CTRL_ARRAY_ID, data)

    def streams(self, t_us):
        """Send the streams that are due; on most 1 kHz steps none is, and one comparison says so."""
        if t_us < self.next_due:
            return
        due = self.due
        nxt = None
        self._batch = []            # what falls due on one step goes out in one datagram
        try:
            for msgid, iv in self.intervals.items():
                if iv <= 0:
                    continue
                if t_us >= due.get(msgid, 0):
                    due[msgid] = t_us + iv
                    self.send_message(msgid)
                d = due[msgid]
                nxt = d if nxt is None or d < nxt else nxt
        finally:
            batch, self._batch = self._batch, None
            if batch:
                self.gcs.send_bytes(b"".join(batch))
        self.next_due = nxt if nxt is not None else t_us + 1_000_000

    # ---------------------------------------------------------------- GCS link
    def handle_gcs(self, m, now: float):
        """Serve one GCS message; a message that makes a handler fail is reported, not fatal."""
        try:
            self._handle_gcs(m, now)
        except Exception as e:   # noqa: BLE001 - a bad message must never stop the autopilot
            self.statustext(f"{m.get_type()} rejected: {type(e).__name__}: {e}", R.MAV_SEVERITY_ERROR)

    def _handle_gcs(self, m, now: float):
        t = m.get_type()
        tgt_sys = getattr(m, "target_system", None)
        if tgt_sys not in (None, 0, self.mav.srcSystem):
            return
        if t == "MISSION_SET_CURRENT":
            self._set_current(m.seq)
        elif t.startswith("MISSION_"):
            replies = self.missions.handle(m, now)
            self._flush_texts()          # the reason goes out before the MISSION_ACK it explains
            for r in replies:
                self.send(r)
        elif t == "PARAM_REQUEST_LIST":
            for i in range(len(PARAMS)):
                self._send_param(i)
        elif t == "PARAM_REQUEST_READ":
            if m.param_index >= 0:
                if m.param_index < len(PARAMS):
                    self._send_param(m.param_index)
            else:
                try:
                    self._send_param(self.params.index(_name(m.param_id)))
                except ParamError:
                    pass   # unknown name: no answer, as the spec says
        elif t == "PARAM_SET":
            self._param_set(m)
        elif t in ("COMMAND_LONG", "COMMAND_INT"):
            self._command(m)
        elif t == "SET_POSITION_TARGET_LOCAL_NED":
            self._setpoint(m, now)
        elif t == "TIMESYNC":
            if m.tc1 == 0:
                self.send(self.mav.timesync_encode(int(self.sim_t * 1e9) or int(time.monotonic() * 1e9),
                                                   m.ts1))

    def _send_param(self, i: int):
        p = PARAMS[i]
        v = self.params.values[i]
        self.send(self.mav.param_value_encode(p.name.encode(), ParamStore.encode(p, v), p.type,
                                              len(PARAMS), i))

    def _apply_params(self):
        self.ctrl.set_gains(self.params.gains())
        tl = int(1e6 / self.params.get("TLM_RATE"))
        for name in ("LOCAL_POSITION_NED", "ATTITUDE", "POSITION_TARGET_LOCAL_NED",
                     "ATTITUDE_TARGET", "DEBUG_FLOAT_ARRAY"):
            if self.intervals.get(ID[name], 0) > 0:
                self.intervals[ID[name]] = tl

    def _param_set(self, m):
        name = _name(m.param_id)
        try:
            i = self.params.index(name)
        except ParamError:
            self.statustext(f"PARAM_SET: unknown parameter {name}", R.MAV_SEVERITY_WARNING)
            return
        p = PARAMS[i]
        try:
            value = ParamStore.decode(p, m.param_value, m.param_type)
            if p.name == "CTRL_TYPE" and self.armed and value != self.params.values[i]:
                raise ParamError("CTRL_TYPE cannot change while armed")
            old = self.params.values[i]
            self.params.set(name, value)
            try:
                self._apply_params()
            except ValueError as e:
                self.params.values[i] = old
                self._apply_params()
                raise ParamError(f"{name}: {e}") from None
            self._save_params()
        except ParamError as e:
            self.statustext(f"Refused: {e}", R.MAV_SEVERITY_WARNING)
        self._send_param(i)    # answered in every case, with the value now in force

    def _save_params(self) -> bool:
        if not self.storage:
            return False
        try:
            self.params.save_file(self.storage)
            return True
        except OSError as e:
            self.statustext(f"Parameters not saved: {e.strerror}", R.MAV_SEVERITY_ERROR)
            return False

    def _ack(self, m, cmd, result):
        self.send(self.mav.command_ack_encode(cmd, result, 0, 0, m.get_srcSystem(), m.get_srcComponent()))

    def _command(self, m):
        cmd = m.command
        if m.get_type() == "COMMAND_INT":
            p5, p6, p7 = m.x, m.y, m.z
        else:
            p5, p6, p7 = m.param5, m.param6, m.param7
        self.reply = None
        # NaN means "no value" for float params (spec); the integral params read it as 0
        p1, p2, p3, p4 = (v if math.isfinite(v) else 0.0 for v in (m.param1, m.param2, m.param3, m.param4))
        try:
            res = self._do_command(cmd, p1, p2, p3, p4, p5, p6, p7)
        except (ValueError, OverflowError, TypeError) as e:
            self.statustext(f"Command {cmd} rejected: {e}", R.MAV_SEVERITY_WARNING)
            res = R.MAV_RESULT_DENIED
        self._ack(m, cmd, res)
        if self.reply is not None:       # the requested message follows its COMMAND_ACK
            self.send_message(self.reply)
            self.reply = None

    def _do_command(self, cmd, p1, p2, p3, p4, p5, p6, p7):
        if cmd == R.MAV_CMD_COMPONENT_ARM_DISARM:
            return self._arm(p1 == 1.0, int(round(p2)) == FORCE_DISARM)
        if cmd == R.MAV_CMD_DO_SET_MODE:
            return self._set_mode(int(p1), int(p2))
        if cmd == R.MAV_CMD_MISSION_START:
            return self._mission_start(int(p1) if p1 > 0 else 0)
        if cmd == R.MAV_CMD_NAV_TAKEOFF:
            return self._takeoff(p7)
        if cmd == R.MAV_CMD_NAV_LAND:
            return self._set_mode(R.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, LAND)
        if cmd == R.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            return self._set_mode(R.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, RTL)
        if cmd == R.MAV_CMD_DO_SET_MISSION_CURRENT:
            return self._set_current(int(p1))
        if cmd in (R.MAV_CMD_REQUEST_MESSAGE, R.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES,
                   R.MAV_CMD_REQUEST_PROTOCOL_VERSION):
            msgid = int(p1) if cmd == R.MAV_CMD_REQUEST_MESSAGE else (
                ID["AUTOPILOT_VERSION"] if cmd == R.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES
                else ID["PROTOCOL_VERSION"])
            if msgid not in ID.values():
                return R.MAV_RESULT_UNSUPPORTED
            self.reply = msgid
            return R.MAV_RESULT_ACCEPTED
        if cmd == R.MAV_CMD_SET_MESSAGE_INTERVAL:
            msgid, iv = int(p1), p2
            if msgid not in self.intervals and msgid not in (ID["HOME_POSITION"], ID["GPS_GLOBAL_ORIGIN"]):
                return R.MAV_RESULT_UNSUPPORTED
            if iv == 0:
                self.intervals[msgid] = self._default_interval(msgid)
            elif iv < 0:
                self.intervals[msgid] = -1
            else:
                self.intervals[msgid] = max(int(iv), 1000)
            self.due[msgid] = 0
            self.next_due = 0
            return R.MAV_RESULT_ACCEPTED
        if cmd == R.MAV_CMD_GET_MESSAGE_INTERVAL:
            msgid = int(p1)
            iv = self.intervals.get(msgid, 0)
            self.send(self.mav.message_interval_encode(msgid, iv if iv > 0 else (-1 if iv < 0 else 0)))
            return R.MAV_RESULT_ACCEPTED
        if cmd == R.MAV_CMD_PREFLIGHT_STORAGE:
            return self._storage(int(p1))
        if cmd == R.MAV_CMD_GET_HOME_POSITION:
            self.reply = ID["HOME_POSITION"]
            return R.MAV_RESULT_ACCEPTED
        return R.MAV_RESULT_UNSUPPORTED

    def _storage(self, action):
        if self.armed:
            self.statustext("Storage refused while armed", R.MAV_SEVERITY_WARNING)
            return R.MAV_RESULT_TEMPORARILY_REJECTED
        if action == 1:
            if not self.storage:
                self.statustext("No parameter storage file (fc --storage)", R.MAV_SEVERITY_WARNING)
                return R.MAV_RESULT_DENIED
            return R.MAV_RESULT_ACCEPTED if self._save_params() else R.MAV_RESULT_FAILED
        if action == 0:
            if not self.storage:
                return R.MAV_RESULT_DENIED
            try:
                for w in self.params.load_file(self.storage):
                    self.statustext(w[-50:], R.MAV_SEVERITY_WARNING)
            except (OSError, ParamError) as e:
                self.statustext(f"Parameters not loaded: {e}", R.MAV_SEVERITY_ERROR)
                return R.MAV_RESULT_FAILED
            self._apply_params()
            return R.MAV_RESULT_ACCEPTED
        if action == 2:
            self.params = ParamStore()
            self._apply_params()
            self._save_params()
            self.statustext("Parameters reset to defaults")
            return R.MAV_RESULT_ACCEPTED
        return R.MAV_RESULT_UNSUPPORTED

    def _sim_alive(self):
        return self.t_us is not None and time.monotonic() - (self.last_hil_wall or -1e9) <= 2.0

    def _arm(self, arm: bool, force: bool):
        if arm:
            if self.armed:
                return R.MAV_RESULT_ACCEPTED
            if not self._sim_alive():
                self.statustext("Arming denied: no simulator on the HIL link", R.MAV_SEVERITY_WARNING)
                return R.MAV_RESULT_TEMPORARILY_REJECTED
            if self.mode == AUTO and not self.missions.items:
                self.statustext("Arming denied: AUTO mode without a mission", R.MAV_SEVERITY_WARNING)
                return R.MAV_RESULT_DENIED
            if self.mode == OFFBOARD and not self._setpoints_fresh():
                self.statustext("Arming denied: no offboard setpoints", R.MAV_SEVERITY_WARNING)
                return R.MAV_RESULT_DENIED
            self.armed = True
            if self.last_state is not None:
                self.home_local = (self.last_state[0], self.last_state[1], self.last_state[2])
            self.statustext(f"Armed ({NAMES.get(self.params.get('CTRL_TYPE'), '?')}, {MODE_NAMES[self.mode]})")
            self.send_message(ID["HOME_POSITION"])
            if self.mode == AUTO:
                self.pending = ("mission", 0)
            elif self.mode in (OFFBOARD, TAKEOFF, LAND, RTL):
                self.pending = ("mode", self.mode)
            return R.MAV_RESULT_ACCEPTED
        if not self.armed:
            return R.MAV_RESULT_ACCEPTED
        if not self.landed and not force:
            self.statustext("Disarm denied: in the air (use force)", R.MAV_SEVERITY_WARNING)
            return R.MAV_RESULT_DENIED
        self._disarm("Disarmed")
        return R.MAV_RESULT_ACCEPTED

    def _disarm(self, why):
        self.armed = False
        self.running = False
        self.pending = None
        self.source = None
        if self.mode != AUTO:
            self.mode = HOLD
        self.statustext(why)

    def _set_mode(self, base: int, custom: int):
        if not base & R.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            return R.MAV_RESULT_UNSUPPORTED
        if custom not in MODE_NAMES:
            return R.MAV_RESULT_DENIED
        if custom == AUTO and not self.missions.items:
            self.statustext("AUTO refused: no mission", R.MAV_SEVERITY_WARNING)
            return R.MAV_RESULT_DENIED
        if custom == OFFBOARD and not self._setpoints_fresh():
            self.statustext("OFFBOARD refused: stream setpoints first", R.MAV_SEVERITY_WARNING)
            return R.MAV_RESULT_DENIED
        if custom == TAKEOFF:
            return self._takeoff(float("nan"))
        if custom in (LAND, RTL) and not self.armed:
            self.statustext(f"{MODE_NAMES[custom]} refused: not armed", R.MAV_SEVERITY_WARNING)
            return R.MAV_RESULT_DENIED
        if custom == self.mode and (custom != AUTO or self.running or not self.armed):
            return R.MAV_RESULT_ACCEPTED
        self.mode = custom
        self.statustext(f"Mode {MODE_NAMES[custom]}")
        if self.armed:
            self.pending = ("mission", 0) if custom == AUTO else ("mode", custom)
        return R.MAV_RESULT_ACCEPTED

    def _mission_start(self, first=0):
        if not self.missions.items:
            self.statustext("Mission start denied: no mission", R.MAV_SEVERITY_WARNING)
            return R.MAV_RESULT_DENIED
        if not self.armed:
            self.statustext("Mission start denied: not armed", R.MAV_SEVERITY_WARNING)
            return R.MAV_RESULT_DENIED
        self.mode = AUTO
        self.pending = ("mission", first)
        return R.MAV_RESULT_ACCEPTED

    def _set_current(self, seq):
        n = len(self.missions.items)
        if not 0 <= seq < n:
            return R.MAV_RESULT_DENIED
        self.cur_wp = seq
        if self.running:
            self.pending = ("mission", seq)
        self.send(self.mav.mission_current_encode(seq))
        return R.MAV_RESULT_ACCEPTED

    def _takeoff(self, alt_amsl):
        if not self.armed:
            self.statustext("Takeoff denied: not armed", R.MAV_SEVERITY_WARNING)
            return R.MAV_RESULT_DENIED
        alt = alt_amsl - self.params.get("HOME_ALT") if math.isfinite(alt_amsl) else float("nan")
        self.takeoff_alt = alt if math.isfinite(alt) and alt > 0.2 else self.params.get("TKO_ALT")
        self.mode = TAKEOFF
        self.pending = ("mode", TAKEOFF)
        return R.MAV_RESULT_ACCEPTED

    # ---------------------------------------------------------------- offboard
    def _setpoints_fresh(self):
        return self.last_sp_wall is not None and time.monotonic() - self.last_sp_wall < 1.0

    def _setpoint(self, m, now):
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
        self.last_sp_wall = now
        self.sp = (pos, vel, acc, yaw, yaw_rate)
        if self.offboard is not None and self.mode == OFFBOARD:
            self.offboard.update(self.sim_t, pos, vel, acc, yaw, yaw_rate)

    # ---------------------------------------------------------------- HIL link
    def _start(self, s, source, reset_ctrl):
        self.source = source
        self.src_t0_us = self.t_us or 0
        # the telemetry of the flight samples the reference's own clock from its t = 0
        for msgid in (*REF_STREAMS, ID["LOCAL_POSITION_NED"], ID["ATTITUDE"]):
            self.due[msgid] = self.src_t0_us
        self.next_due = 0
        if reset_ctrl:
            self.ctrl.reset(s)
        else:
            self.ctrl.reanchor()

    def _begin(self, s):
        kind, arg = self.pending
        self.pending = None
        on_ground = self.landed
        here = (s[0], s[1], s[2])
        g = self.params.get
        if kind == "mission":
            self.running = True
            self.t0_us = self.t_us
            self.energy = 0.0
            self.cur_wp = -1
            self.done = False
            self.land_at_end = False
            if self.traj is not None:
                first = arg
                if first > 1:   # MISSION_SET_CURRENT / start from item: jump in time
                    self.t0_us -= int((self.t_first + (first - 1) * self.dt_wp) * 1e6)
                self._start(s, self.traj, reset_ctrl=on_ground)
                self.src_t0_us = self.t0_us
                self.statustext(f"Mission started ({NAMES[g('CTRL_TYPE')]})")
            else:
                path, land = plan_plain(self.missions.items, here, s[8], self.origin(),
                                        g("MIS_SPEED"), g("LAND_SPEED"), start_seq=arg)
                self.land_at_end = land
                self._start(s, path, reset_ctrl=on_ground)
                self.statustext(f"Mission started: {path.duration:.0f} s of legs")
            return
        self.running = False
        mode = arg
        if mode == HOLD:
            if on_ground:
                self.source = None      # idle on the ground
            else:
                self._start(s, Hold(here, s[8]), reset_ctrl=False)
        elif mode == TAKEOFF:
            alt = self.takeoff_alt or g("TKO_ALT")
            path = MinJerkPath(here, s[8]).add((s[0], s[1], self.home_local[2] + alt), g("MIS_SPEED"))
            self._start(s, path, reset_ctrl=on_ground)
            self.takeoff_alt = None
        elif mode == LAND:
            path = MinJerkPath(here, s[8]).add((s[0], s[1], -0.3), g("LAND_SPEED"))
            self._start(s, path, reset_ctrl=on_ground)
        elif mode == RTL:
            hx, hy, _ = self.home_local
            up = max(s[2], self.home_local[2] + 1.0)
            path = MinJerkPath(here, s[8]).add((s[0], s[1], up), g("MIS_SPEED")) \
                .add((hx, hy, up), g("MIS_SPEED")).add((hx, hy, -0.3), g("LAND_SPEED"))
            self._start(s, path, reset_ctrl=on_ground)
        elif mode == OFFBOARD:
            ob = Offboard(here, s[8])
            if self.sp:
                ob.update(self.sim_t, *self.sp)
            self.offboard = ob
            self._start(s, ob, reset_ctrl=on_ground)

    def _transitions(self, s):
        """Ends of legs, missions, takeoff and landing; the offboard loss failsafe."""
        src = self.source
        t = self.ref_time()
        if self.mode == OFFBOARD and src is self.offboard and src is not None:
            if src.last_t is not None and self.sim_t - src.last_t > self.params.get("OFB_LOSS_T"):
                self.statustext("Offboard setpoints lost: HOLD", R.MAV_SEVERITY_WARNING)
                self.mode = HOLD
                self._start(s, Hold((s[0], s[1], s[2]), s[8]), reset_ctrl=False)
            return
        dur = getattr(src, "duration", 0.0)
        if self.running and isinstance(src, MinJerkPath):
            leg = src.leg_at(t)
            if leg is not None and leg.seq != self.cur_wp and leg.seq >= 0:
                if self.cur_wp >= 0:
                    self.send(self.mav.mission_item_reached_encode(self.cur_wp))
                self.cur_wp = leg.seq
                self.send(self.mav.mission_current_encode(leg.seq))
        if t < dur:
            return
        if self.mode in (LAND, RTL) or (self.running and self.land_at_end):
            if self.landed:
                if self.running:
                    self.send(self.mav.mission_item_reached_encode(max(self.cur_wp, 0)))
                    self.running = False
                self._disarm("Landed: disarmed")
            return
        if self.mode == TAKEOFF:
            self.mode = HOLD
            self.statustext("Takeoff complete: HOLD")
            self._start(s, Hold(src.end, src.end_yaw), reset_ctrl=False)
        elif self.running and isinstance(src, MinJerkPath) and not self.done:
            self.done = True
            self.send(self.mav.mission_item_reached_encode(max(self.cur_wp, 0)))
            self.statustext("Mission complete: holding the last waypoint")

    def on_state(self, time_usec: int, s):
        """One control step at simulation time time_usec; returns (u, armed) to send back.
        The step's bookkeeping and telemetry follow in after_state(), once u is on its way."""
        self._clock(time_usec, s)
        if self.armed and self.pending is not None:
            self._begin(s)
        out = None
        u = (0.0, 0.0, 0.0, 0.0)
        if self.armed and self.source is not None:
            if self.source is self.offboard:
                self.offboard.step(self.h)
            src = self.source
            if type(src) is Trajectory:
                rf = src.eval_flat(self.ref_time())
            else:
                (rx, ry, rz), (rxd, ryd, rzd), (rxdd, rydd, rzdd), rpsi, rpsid, rpsidd = src.eval(self.ref_time())
                rf = (rx, ry, rz, rxd, ryd, rzd, rxdd, rydd, rzdd, rpsi, rpsid, rpsidd)
            out = self.ctrl.update_flat(s, rf, self.h)
            self._controlled(rf, out)
            u = out.u
        self.u, self.out = u, out
        return u, self.armed

    def _clock(self, time_usec: int, s):
        if self.t_us is not None and time_usec > self.t_us:
            self.h = (time_usec - self.t_us) * 1e-6
        self.t_us = time_usec
        self.last_state = s
        self.landed = s[2] <= 1e-3 and abs(s[5]) < 1e-3

    def _controlled(self, rf, out):
        self.ref_flat = rf
        self.energy = energy_step(self.energy, out.o[0:4], self.h)

    def fast_step(self):
        """The constants of fc_exchange when the next step is a plain step of a timed mission
        (armed, flying its trajectory, nothing pending), else None."""
        src = self.source
        if not (self.armed and self.pending is None and type(src) is Trajectory and self.ctrl.started):
            return None
        return (self.ctrl.G, self.ctrl.M, src.X, src.C, src.off, src.Y, self.src_t0_us)

    def on_fast_state(self, tu: int, s, rf, o):
        """The bookkeeping of on_state after fc_exchange has computed the step."""
        self._clock(tu, s)
        out = Output(o)
        self._controlled(rf, out)
        self.u, self.out = out.u, out

    def after_state(self, time_usec: int, s):
        """The rest of a control step, off the lockstep's critical path: mission progress and
        mode transitions (they act from the next step on), then the telemetry that is due."""
        if self.out is not None:
            self._transitions(s)
            if self.running and self.traj is not None and self.source is self.traj:
                self._timed_progress(self.ref_time())
        self.streams(time_usec)

    def _timed_progress(self, tm):
        if self.dt_wp <= 0:
            return
        n_items = len(self.missions.items)
        wp = int(math.floor((tm - self.t_first) / self.dt_wp + 1e-9)) + 1
        wp = max(1, min(wp, n_items - 1))
        if wp != self.cur_wp:
            for k in range(max(self.cur_wp, 1), wp):
                self.send(self.mav.mission_item_reached_encode(k))
            self.cur_wp = wp
            self.send(self.mav.mission_current_encode(wp))
        if tm >= self.traj.duration and self.cur_wp == n_items - 1 and not self.done:
            self.done = True
            self.send(self.mav.mission_item_reached_encode(n_items - 1))
            self.statustext("Mission complete: holding the last waypoint")


def _i16(v):
    return int(max(-32767, min(32767, round(v))))


def _name(pid) -> str:
    if isinstance(pid, bytes):
        pid = pid.decode("ascii", "replace")
    return pid.split("\0")[0]


@kernel("Tuple((int64, int64, UniTuple(float64, 12), UniTuple(float64, 12), UniTuple(float64, 24), "
        "float64, int64))(" + hilcodec.RO + ", uint8[:], float32[:], float64[:], float64[:], float64[:], "
        "float64[:, :], int64[:], float64[:], int64, int64, float64, uint8[:], uint8[:], float32[:], "
        "int64, int64, int64)")
def fc_exchange(buf, rx_pay, rx_f32, G, M, TX, TC, off, TY, src_t0_us, last_tu, h_prev, out, tx_pay,
                tx_f32, seq, sysid, compid):
    """One plain step of a timed mission in one call: the simulator's ODOMETRY in buf parsed,
    the reference at the mission time, control_step, and the HIL_ACTUATOR_CONTROLS packed into
    out. Returns (kind, time_usec, state, reference, outputs, h, frame length): kind 1 stepped,
    5 the state already answered (time_usec == last_tu), else unpack_state's code (0 not an
    ODOMETRY frame, 2 / 3 unusable: the Python path reports those)."""
    code, tu, s = hilcodec.unpack_state(buf, rx_pay, rx_f32)
    z12 = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    z24 = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
           0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    if code != 1:
        return code, tu, s, z12, z24, h_prev, 0
    if tu == last_tu:
        return 5, tu, s, z12, z24, h_prev, 0
    h = (tu - last_tu) * 1e-6 if (last_tu >= 0 and tu > last_tu) else h_prev
    ref = traj_eval(TX, TC, off, TY, (tu - src_t0_us) * 1e-6)
    o = control_step(G, M, s, ref, h)
    n = hilcodec.pack_controls(out, tx_pay, tx_f32, seq, sysid, compid, tu, (o[0], o[1], o[2], o[3]), True)
    return 1, tu, s, ref, o, h, n


def serve(ap: Autopilot, log=print, spin: float = 0.0003) -> int:
    """Main loop: HIL states answered at once, GCS served between steps, until SIGINT/SIGTERM."""
    stop = {"flag": False}

    def _stop(signum, frame):
        stop["flag"] = True

    old = {s: signal.signal(s, _stop) for s in (signal.SIGINT, signal.SIGTERM)}
    hil_link, gcs = ap.hil, ap.gcs
    codec = hilcodec.Codec(hil_link.mav.srcSystem, hil_link.mav.srcComponent)
    socks = [hil_link.sock, gcs.sock]
    steps = 0
    bad = 0
    gcs_busy = 0    # steps left of reading the GCS socket on every step
    last_tu, last_answer = None, b""
    try:
        ap.tick_wall(time.monotonic())
        while not stop["flag"]:
            # poll the HIL socket for a short while after each answer (the next state follows
            # within ~100 us in lockstep) before sleeping in select
            data = hil_link.poll(spin)
            if data:
                r = [hil_link.sock]
                # the GCS socket is read every step while a ground station is talking to us
                # (mission upload: one item per round trip), every 32 steps otherwise
                if gcs_busy or steps % 32 == 0:
                    r.append(gcs.sock)
                if gcs_busy:
                    gcs_busy -= 1
            else:
                r, _, _ = select.select(socks, [], [], 0.05)
                if hil_link.sock in r:
                    data = hil_link.recv_raw()
            now = time.monotonic()
            for d in data:
                fast = ap.fast_step()
                if fast is not None:    # a plain step of a timed mission: one kernel call
                    kind, tu, s, rf, o, _, n = fc_exchange(
                        np.frombuffer(d, np.uint8), *hilcodec._RX_STATE, *fast,
                        -1 if last_tu is None else last_tu, ap.h, codec._out, codec._cp, codec._cf,
                        codec.seq, codec.sysid, codec.compid)
                    if kind == 1:
                        codec.seq = (codec.seq + 1) & 0xFF
                        last_tu, last_answer = tu, codec._out[:n].tobytes()
                        hil_link.send_bytes(last_answer)
                        ap.on_fast_state(tu, s, rf, o)
                        ap.after_state(tu, s)
                        ap.last_hil_wall = now
                        steps += 1
                        continue
                    if kind == 5:       # a resent state: answer again, do not step twice
                        hil_link.send_bytes(last_answer)
                        continue        # anything else: the Python path below says what it is
                try:
                    st = hilcodec.parse_state(d)
                    if st is None:          # not our fast path: let pymavlink look at it
                        st = next((hil.decode_state(m) for m in hil_link.parse(d)
                                   if m.get_type() == "ODOMETRY"), None)
                except ValueError as e:
                    bad += 1
                    if bad <= 5:
                        ap.statustext(f"HIL state rejected: {e}", R.MAV_SEVERITY_ERROR)
                    continue
                if st is None:
                    continue
                tu, s = st
                if tu == last_tu:       # the simulator resent a state: our answer was lost or
                    hil_link.send_bytes(last_answer)    # late; answer again, do not step twice
                    continue
                u, armed = ap.on_state(tu, s)
                last_tu, last_answer = tu, codec.controls(tu, u, armed)
                hil_link.send_bytes(last_answer)
                ap.after_state(tu, s)
                ap.last_hil_wall = now
                steps += 1
            if gcs.sock in r:
                for m in gcs.recv():
                    ap.handle_gcs(m, now)
                    gcs_busy = 2000
            if now >= ap.next_hb or ap.missions.up is not None:
                ap.tick_wall(now)
    finally:
        for s, h in old.items():
            signal.signal(s, h)
    log(f"fc: stopped after {steps} control steps"
        + (f" (t = {ap.t_us / 1e6:.3f} s)" if ap.t_us is not None else ""))
    return 0
