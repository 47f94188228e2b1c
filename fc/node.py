"""The FC process: a MAVLink autopilot on the GCS link, the control loop on the HIL link.

One thread. Each HIL state (simulation clock) runs the controller and is answered at once; GCS
messages are served between steps; heartbeats go out at 1 Hz of wall time.

Flight modes (HEARTBEAT.custom_mode, with MAV_MODE_FLAG_CUSTOM_MODE_ENABLED in base_mode):
  1 HOLD   on the ground: motors idle; in the air: hold the last reference
  2 AUTO   fly the uploaded mission; arming in AUTO starts it on the same step
             (as PX4's mission mode does); MAV_CMD_MISSION_START does too when armed

Telemetry (simulation-time stamps; at TLM_RATE Hz of simulation time):
  LOCAL_POSITION_NED, ATTITUDE                       always while the HIL link runs
  POSITION_TARGET_LOCAL_NED, ATTITUDE_TARGET (q: the outer loop's r_phi, r_theta of eqs. (19),
  (14) and the mission's yaw; rates: the filtered reference's),
  DEBUG_FLOAT_ARRAY "CTRL" (layout CTRL_FIELDS)      while a mission runs
  MISSION_CURRENT (on change), MISSION_ITEM_REACHED   while a mission runs
  HEARTBEAT (1 Hz wall), STATUSTEXT (events)
"""
from __future__ import annotations

import math
import select
import signal
import time

from pymavlink.dialects.v20 import common as mavlink

from . import frames, hil
from .control import FlightController, NAMES
from .link import UdpLink
from .mission import MissionServer
from .params import PARAMS, REAL32, ParamError, ParamStore

HOLD, AUTO = 1, 2
MODE_NAMES = {HOLD: "HOLD", AUTO: "AUTO"}
FORCE_DISARM = 21196

CTRL_FIELDS = ("t_mission", "u_z", "tau_phi", "tau_theta", "tau_psi",
               "sigma_z", "sigma_phi", "sigma_theta", "sigma_psi",
               "r_phi", "r_theta", "r_psi", "e_x", "e_y", "e_z", "phi", "theta", "psi",
               "energy", "ctrl", "u_zz", "phi_cmd", "theta_cmd",
               "r_x", "r_y", "r_z", "p_x", "p_y", "p_z",
               "nu_z", "nu_phi", "nu_theta", "nu_psi")
CTRL_ARRAY_ID = 1


class Autopilot:
    def __init__(self, gcs: UdpLink, hil_link: UdpLink, params: ParamStore | None = None, log=print):
        self.gcs = gcs
        self.hil = hil_link
        self.mav = gcs.mav
        self.log = log
        self.params = params or ParamStore()
        self.ctrl = FlightController(self.params.gains())
        self.missions = MissionServer(self.mav, self._on_mission, self._can_change_mission)
        self.traj = None
        self.mode = HOLD
        self.armed = False
        self.running = False          # a mission is being flown
        self.pending_start = False
        self.t0_us = 0
        self.t_us = None              # last simulation time seen
        self.last_state = None
        self.landed = True
        self.energy = 0.0
        self.next_tlm_us = 0
        self.tlm_dt_us = int(1e6 / self.params.get("TLM_RATE"))
        self.cur_wp = -1
        self.dt_wp = 0.0
        self.t_first = 0.0
        self.last_hil_wall = None
        self.boot_wall = time.monotonic()
        self.next_hb = 0.0
        self.h = 0.001
        self.out = None
        self.u = (0.0, 0.0, 0.0, 0.0)
        self.done = False

    # ---------------------------------------------------------------- helpers
    def send(self, msg):
        self.gcs.send(msg)

    def statustext(self, text: str, severity=mavlink.MAV_SEVERITY_INFO):
        self.log(f"fc: {text}")
        self.send(self.mav.statustext_encode(severity, text[:50].encode()))

    def _flush_texts(self):
        while self.missions.text:
            self.statustext(self.missions.text.pop(0))

    def _can_change_mission(self):
        if self.running:
            return False, "a mission is being flown"
        return True, ""

    def _on_mission(self, items, traj, t_first, dt):
        self.traj = traj
        self.t_first, self.dt_wp = t_first, dt
        if traj is None and self.mode == AUTO and not self.armed:
            self.mode = HOLD

    # ---------------------------------------------------------------- heartbeat
    def heartbeat(self):
        base = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | mavlink.MAV_MODE_FLAG_HIL_ENABLED
        if self.armed:
            base |= mavlink.MAV_MODE_FLAG_SAFETY_ARMED
        if self.mode == AUTO:
            base |= mavlink.MAV_MODE_FLAG_AUTO_ENABLED | mavlink.MAV_MODE_FLAG_GUIDED_ENABLED | \
                mavlink.MAV_MODE_FLAG_STABILIZE_ENABLED
        else:
            base |= mavlink.MAV_MODE_FLAG_STABILIZE_ENABLED
        status = mavlink.MAV_STATE_ACTIVE if self.armed else mavlink.MAV_STATE_STANDBY
        self.send(self.mav.heartbeat_encode(mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_GENERIC,
                                            base, self.mode, status))

    def tick_wall(self, now: float):
        if now >= self.next_hb:
            self.heartbeat()
            self.next_hb = now + 1.0
        for m in self.missions.tick(now):
            self.send(m)
        self._flush_texts()

    # ---------------------------------------------------------------- GCS link
    def handle_gcs(self, m, now: float):
        t = m.get_type()
        tgt_sys = getattr(m, "target_system", None)
        if tgt_sys not in (None, 0, self.mav.srcSystem):
            return
        if t.startswith("MISSION_"):
            for r in self.missions.handle(m, now):
                self.send(r)
            self._flush_texts()
        elif t == "PARAM_REQUEST_LIST":
            for i in range(len(PARAMS)):
                self._send_param(i)
        elif t == "PARAM_REQUEST_READ":
            if m.param_index >= 0:
                if m.param_index < len(PARAMS):
                    self._send_param(m.param_index)
            else:
                name = _name(m.param_id)
                try:
                    self._send_param(self.params.index(name))
                except ParamError:
                    pass   # unknown name: no answer, as the spec says
        elif t == "PARAM_SET":
            self._param_set(m)
        elif t in ("COMMAND_LONG", "COMMAND_INT"):
            self._command(m)

    def _send_param(self, i: int):
        p = PARAMS[i]
        v = self.params.values[i]
        self.send(self.mav.param_value_encode(p.name.encode(), ParamStore.encode(p, v), p.type,
                                              len(PARAMS), i))

    def _param_set(self, m):
        name = _name(m.param_id)
        try:
            i = self.params.index(name)
        except ParamError:
            self.statustext(f"PARAM_SET: unknown parameter {name}", mavlink.MAV_SEVERITY_WARNING)
            return
        p = PARAMS[i]
        try:
            value = ParamStore.decode(p, m.param_value, m.param_type)
            if p.name == "CTRL_TYPE" and self.armed and value != self.params.values[i]:
                raise ParamError("CTRL_TYPE cannot change while armed")
            old = self.params.values[i]
            self.params.set(name, value)
            try:
                gains = self.params.gains()
                self.ctrl.set_gains(gains)
            except ValueError as e:
                self.params.values[i] = old
                raise ParamError(f"{name}: {e}") from None
            self.tlm_dt_us = int(1e6 / self.params.get("TLM_RATE"))
        except ParamError as e:
            self.statustext(f"Refused: {e}", mavlink.MAV_SEVERITY_WARNING)
        self._send_param(i)    # answered in every case, with the value now in force

    def _ack(self, m, cmd, result):
        self.send(self.mav.command_ack_encode(cmd, result, 0, 0, m.get_srcSystem(), m.get_srcComponent()))

    def _command(self, m):
        cmd = m.command
        R = mavlink
        if cmd == R.MAV_CMD_COMPONENT_ARM_DISARM:
            self._ack(m, cmd, self._arm(m.param1 == 1.0, int(round(m.param2)) == FORCE_DISARM))
        elif cmd == R.MAV_CMD_DO_SET_MODE:
            self._ack(m, cmd, self._set_mode(int(m.param1), int(m.param2)))
        elif cmd == R.MAV_CMD_MISSION_START:
            self._ack(m, cmd, self._mission_start())
        elif cmd in (R.MAV_CMD_REQUEST_MESSAGE, R.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES,
                     R.MAV_CMD_REQUEST_PROTOCOL_VERSION):
            msgid = int(m.param1) if cmd == R.MAV_CMD_REQUEST_MESSAGE else (
                R.MAVLINK_MSG_ID_AUTOPILOT_VERSION if cmd == R.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES
                else R.MAVLINK_MSG_ID_PROTOCOL_VERSION)
            if msgid == R.MAVLINK_MSG_ID_AUTOPILOT_VERSION:
                self._ack(m, cmd, R.MAV_RESULT_ACCEPTED)
                self._autopilot_version()
            elif msgid == R.MAVLINK_MSG_ID_PROTOCOL_VERSION:
                self._ack(m, cmd, R.MAV_RESULT_ACCEPTED)
                self.send(self.mav.protocol_version_encode(200, 100, 200, b"\0" * 8, b"\0" * 8))
            elif msgid == R.MAVLINK_MSG_ID_HEARTBEAT:
                self._ack(m, cmd, R.MAV_RESULT_ACCEPTED)
                self.heartbeat()
            else:
                self._ack(m, cmd, R.MAV_RESULT_UNSUPPORTED)
        else:
            self._ack(m, cmd, R.MAV_RESULT_UNSUPPORTED)

    def _autopilot_version(self):
        cap = (mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_INT | mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2
               | mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE)
        self.send(self.mav.autopilot_version_encode(cap, 1 << 24, 0, 0, 0, b"\0" * 8, b"\0" * 8,
                                                    b"\0" * 8, 0, 0, 1, b"\0" * 18))

    def _arm(self, arm: bool, force: bool):
        R = mavlink
        if arm:
            if self.armed:
                return R.MAV_RESULT_ACCEPTED
            if self.t_us is None or time.monotonic() - (self.last_hil_wall or -1e9) > 2.0:
                self.statustext("Arming denied: no simulator on the HIL link", R.MAV_SEVERITY_WARNING)
                return R.MAV_RESULT_TEMPORARILY_REJECTED
            if self.mode == AUTO and self.traj is None:
                self.statustext("Arming denied: AUTO mode without a mission", R.MAV_SEVERITY_WARNING)
                return R.MAV_RESULT_DENIED
            self.armed = True
            self.statustext(f"Armed ({NAMES.get(self.params.get('CTRL_TYPE'), '?')}, {MODE_NAMES[self.mode]})")
            if self.mode == AUTO:
                self.pending_start = True
            return R.MAV_RESULT_ACCEPTED
        if not self.armed:
            return R.MAV_RESULT_ACCEPTED
        if not self.landed and not force:
            self.statustext("Disarm denied: in the air (use force)", R.MAV_SEVERITY_WARNING)
            return R.MAV_RESULT_DENIED
        self.armed = False
        self.running = self.pending_start = False
        self.statustext("Disarmed")
        return R.MAV_RESULT_ACCEPTED

    def _set_mode(self, base: int, custom: int):
        R = mavlink
        if not base & R.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED or custom not in MODE_NAMES:
            return R.MAV_RESULT_DENIED if custom not in MODE_NAMES else R.MAV_RESULT_UNSUPPORTED
        if custom == AUTO and self.traj is None:
            self.statustext("AUTO refused: no mission", R.MAV_SEVERITY_WARNING)
            return R.MAV_RESULT_DENIED
        if custom == self.mode:
            return R.MAV_RESULT_ACCEPTED
        self.mode = custom
        if custom == HOLD:
            self.running = self.pending_start = False
        elif self.armed:
            self.pending_start = True
        self.statustext(f"Mode {MODE_NAMES[custom]}")
        return R.MAV_RESULT_ACCEPTED

    def _mission_start(self):
        R = mavlink
        if self.traj is None:
            self.statustext("Mission start denied: no mission", R.MAV_SEVERITY_WARNING)
            return R.MAV_RESULT_DENIED
        if not self.armed:
            self.statustext("Mission start denied: not armed", R.MAV_SEVERITY_WARNING)
            return R.MAV_RESULT_DENIED
        self.mode = AUTO
        self.pending_start = True
        return R.MAV_RESULT_ACCEPTED

    # ---------------------------------------------------------------- HIL link
    def on_state(self, time_usec: int, s):
        """One control step at simulation time time_usec; returns (u, armed) to send back."""
        if self.t_us is not None and time_usec > self.t_us:
            self.h = (time_usec - self.t_us) * 1e-6
        self.t_us = time_usec
        self.last_state = s
        self.landed = s[2] <= 1e-3 and abs(s[5]) < 1e-3
        if self.pending_start:
            self.pending_start = False
            self.running = True
            self.t0_us = time_usec
            self.energy = 0.0
            self.cur_wp = -1
            self.done = False
            self.ctrl.reset(s)
            self.next_tlm_us = time_usec
            self.statustext(f"Mission started ({NAMES[self.params.get('CTRL_TYPE')]})")
        out = None
        if self.armed and (self.running or not self.landed):
            tm = (time_usec - self.t0_us) * 1e-6 if self.running else 0.0
            ref = self.traj.eval(tm) if self.traj is not None else None
            if ref is None:
                ref = ((s[0], s[1], s[2]), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), s[8], 0.0, 0.0)
            out = self.ctrl.update(s, ref, self.h)
            u = out.u
            self.energy += (u[0] * u[0] + u[1] * u[1] + u[2] * u[2] + u[3] * u[3]) * self.h
        else:
            u = (0.0, 0.0, 0.0, 0.0)
        self.u, self.out = u, out
        if time_usec >= self.next_tlm_us:
            self.next_tlm_us = time_usec + self.tlm_dt_us
            self.telemetry(time_usec, s, out)
        return u, self.armed

    def telemetry(self, time_usec, s, out):
        mav = self.mav
        ms = time_usec // 1000
        n, e, d = frames.pos_to_ned(s[0], s[1], s[2])
        vn, ve, vd = frames.pos_to_ned(s[3], s[4], s[5])
        self.send(mav.local_position_ned_encode(ms, n, e, d, vn, ve, vd))
        roll, pitch, yaw = frames.euler_to_ned(s[6], s[7], s[8])
        p, q, r = frames.euler_rates_to_body(roll, pitch, yaw, *frames.euler_to_ned(s[9], s[10], s[11]))
        self.send(mav.attitude_encode(ms, roll, pitch, yaw, p, q, r))
        if not (self.running and out is not None):
            return
        tm = (time_usec - self.t0_us) * 1e-6
        rp, rv, ra, rpsi, rpsid, _ = self.traj.eval(tm)
        rn = frames.pos_to_ned(*rp)
        rvn = frames.pos_to_ned(*rv)
        ran = frames.pos_to_ned(*ra)
        self.send(mav.position_target_local_ned_encode(
            ms, mavlink.MAV_FRAME_LOCAL_NED, 0, rn[0], rn[1], rn[2], rvn[0], rvn[1], rvn[2],
            ran[0], ran[1], ran[2], -rpsi, -rpsid))
        # the attitude reference of the paper, r_phi and r_theta of eqs. (19), (14) and the
        # mission's yaw; the body rates are those of the filtered reference (its r')
        cr, cp, cy = frames.euler_to_ned(out.cmd_att[0], out.cmd_att[1], out.ref_att[2])
        fr, fp, fy = frames.euler_to_ned(*out.ref_att)
        drr, drp, dry = frames.euler_to_ned(*out.ref_att_rate)
        bp, bq, br = frames.euler_rates_to_body(fr, fp, fy, drr, drp, dry)
        thr = out.u[0] / self.params.get("THR_MAX")
        self.send(mav.attitude_target_encode(ms, 0, frames.euler_to_quat(cr, cp, cy), bp, bq, br, thr))
        u = out.u
        data = [tm, u[0], u[1], u[2], u[3], *out.sigma, *out.ref_att, *out.err, s[6], s[7], s[8],
                self.energy, float(self.params.get("CTRL_TYPE")), out.u_zz, *out.cmd_att,
                rp[0], rp[1], rp[2], s[0], s[1], s[2], *out.nu]
        data += [0.0] * (58 - len(data))
        self.send(mav.debug_float_array_encode(time_usec, b"CTRL", CTRL_ARRAY_ID, data))
        if self.traj is not None and self.dt_wp > 0:
            wp = int(math.floor((tm - self.t_first) / self.dt_wp)) + 1
            n_items = len(self.missions.items)
            wp = max(1, min(wp, n_items - 1))
            if wp != self.cur_wp:
                for k in range(max(self.cur_wp, 1), wp):
                    self.send(mav.mission_item_reached_encode(k))
                self.cur_wp = wp
                self.send(mav.mission_current_encode(wp))
            if tm >= self.traj.duration and self.cur_wp == n_items - 1 and not self.done:
                self.done = True
                self.send(mav.mission_item_reached_encode(n_items - 1))
                self.statustext("Mission complete: holding the last waypoint")


def _name(pid) -> str:
    if isinstance(pid, bytes):
        pid = pid.decode("ascii", "replace")
    return pid.split("\0")[0]


def serve(ap: Autopilot, log=print) -> int:
    """Main loop: HIL states answered at once, GCS served between steps, until SIGINT/SIGTERM."""
    stop = {"flag": False}

    def _stop(signum, frame):
        stop["flag"] = True

    old = {s: signal.signal(s, _stop) for s in (signal.SIGINT, signal.SIGTERM)}
    hil_link, gcs = ap.hil, ap.gcs
    mav_h, sink_h = hil_link.mav, hil_link.sink
    socks = [hil_link.sock, gcs.sock]
    steps = 0
    bad = 0
    try:
        ap.tick_wall(time.monotonic())
        while not stop["flag"]:
            r, _, _ = select.select(socks, [], [], 0.05)
            now = time.monotonic()
            if hil_link.sock in r:
                for m in hil_link.recv():
                    if m.get_type() != "ODOMETRY":
                        continue
                    try:
                        tu, s = hil.decode_state(m)
                    except ValueError as e:
                        bad += 1
                        if bad <= 5:
                            ap.statustext(f"HIL state rejected: {e}", mavlink.MAV_SEVERITY_ERROR)
                        continue
                    u, armed = ap.on_state(tu, s)
                    hil_link.send_bytes(hil.encode_controls(mav_h, sink_h, tu, u, armed))
                    ap.last_hil_wall = now
                    steps += 1
            if gcs.sock in r:
                for m in gcs.recv():
                    ap.handle_gcs(m, now)
            if now >= ap.next_hb or ap.missions.up is not None:
                ap.tick_wall(now)
    finally:
        for s, h in old.items():
            signal.signal(s, h)
    log(f"fc: stopped after {steps} control steps"
        + (f" (t = {ap.t_us / 1e6:.3f} s)" if ap.t_us is not None else ""))
    return 0
