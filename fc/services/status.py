"""The vehicle's identity and health: HEARTBEAT (1 Hz of wall time; PX4's autopilot identity and
mode layout, fc/modes.py), AUTOPILOT_VERSION,
PROTOCOL_VERSION, SYS_STATUS, EXTENDED_SYS_STATE, HOME_POSITION, GPS_GLOBAL_ORIGIN, and
MAV_CMD_GET_HOME_POSITION; on sensors ESTIMATOR_STATUS and each sensor's health as the
estimator finds it (fc/estimation.py). While the simulator is away (no HIL state for 2 s) SYS_STATUS goes
out with each heartbeat, and reports the sensors unhealthy; armed, the heartbeat's state is
MAV_STATE_CRITICAL."""
from __future__ import annotations

import math
import time

from .. import protocol_version
from ..common import geo
from ..mavconst import ACCEPTED, TEMPORARILY_REJECTED
from ..common import frames
from .base import R, Service

# simulated sensors (the simulator's truth stands for all of them); battery: a full 4S pack
SENSORS = (R.MAV_SYS_STATUS_SENSOR_3D_GYRO | R.MAV_SYS_STATUS_SENSOR_3D_ACCEL
           | R.MAV_SYS_STATUS_SENSOR_3D_MAG | R.MAV_SYS_STATUS_SENSOR_GPS
           | R.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE | R.MAV_SYS_STATUS_GEOFENCE
           | R.MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL | R.MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION
           | R.MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL | R.MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL
           | R.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS)
SENSOR_BITS = {"imu": R.MAV_SYS_STATUS_SENSOR_3D_GYRO | R.MAV_SYS_STATUS_SENSOR_3D_ACCEL,
               "gps": R.MAV_SYS_STATUS_SENSOR_GPS, "baro": R.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE,
               "mag": R.MAV_SYS_STATUS_SENSOR_3D_MAG}
LANDED = {"on_ground": R.MAV_LANDED_STATE_ON_GROUND, "landing": R.MAV_LANDED_STATE_LANDING,
          "takeoff": R.MAV_LANDED_STATE_TAKEOFF, "in_air": R.MAV_LANDED_STATE_IN_AIR}
VERSION = (0 << 24) | (2 << 16) | (0 << 8) | 255          # flight software 0.2.0, release


class Status(Service):
    NAME = "status"
    PROVIDES = {R.MAVLINK_MSG_ID_HEARTBEAT: "heartbeat", R.MAVLINK_MSG_ID_AUTOPILOT_VERSION: "autopilot_version",
                protocol_version.MSG_ID: "protocol_version", R.MAVLINK_MSG_ID_SYS_STATUS: "sys_status",
                R.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: "extended_sys_state",
                R.MAVLINK_MSG_ID_HOME_POSITION: "home_position",
                R.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN: "gps_global_origin",
                R.MAVLINK_MSG_ID_ESTIMATOR_STATUS: "estimator_status"}
    COMMANDS = {R.MAV_CMD_GET_HOME_POSITION: "get_home_position"}
    EVENTS = {"home": "home_position"}
    CAPABILITIES = R.MAV_PROTOCOL_CAPABILITY_MAVLINK2

    def __init__(self, ctx):
        super().__init__(ctx)
        self.next_hb = 0.0
        self.resets_said = 0

    def tick(self, now):
        if now >= self.next_hb:
            self.heartbeat()
            self.next_hb = now + 1.0
            r = self.ctx.commander.flight.est.resets
            if r > self.resets_said:        # said once a second at most
                self.resets_said = r
                self.out.text(f"Estimator reset: its estimate was no longer finite ({r} so far)",
                              R.MAV_SEVERITY_CRITICAL)
            f = self.ctx.commander.flight
            if f.t_us is None or not f.sim_alive():
                self.sys_status()       # still report while the simulator is away
        return self.next_hb

    def heartbeat(self):
        c = self.ctx.commander
        base = R.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | R.MAV_MODE_FLAG_HIL_ENABLED | \
            R.MAV_MODE_FLAG_STABILIZE_ENABLED
        if c.armed:
            base |= R.MAV_MODE_FLAG_SAFETY_ARMED
        base |= R.MAV_MODE_FLAG_AUTO_ENABLED | R.MAV_MODE_FLAG_GUIDED_ENABLED   # every mode here is (as PX4's)
        status = R.MAV_STATE_ACTIVE if c.armed else R.MAV_STATE_STANDBY
        if c.armed and c.flight.t_us is not None and not c.flight.sim_alive():
            status = R.MAV_STATE_CRITICAL      # armed without its sensors (the simulator stalled)
        # PX4's identity and custom-mode layout (fc/modes.py): the one every common client decodes
        self.out.send(self.mav.heartbeat_encode(R.MAV_TYPE_QUADROTOR, R.MAV_AUTOPILOT_PX4,
                                                base, c.mode, status))

    def autopilot_version(self):
        caps = self.ctx.router.capabilities
        self.out.send(self.mav.autopilot_version_encode(caps, VERSION, 0, 0, 0, b"\0" * 8, b"\0" * 8,
                                                        b"\0" * 8, 0, 0, 1, b"\0" * 18))

    def protocol_version(self):
        self.out.send(protocol_version.message())

    def sys_status(self):
        c = self.ctx.commander
        alive = c.flight.sim_alive()
        healthy = SENSORS if alive else 0
        est = c.flight.est
        if est.sensing:          # on sensors: each one as healthy as the estimator finds it
            for name, ok in est.health().items():
                if not ok:
                    healthy &= ~SENSOR_BITS[name]
        if alive and c.gain_check.ok and est.check() is None:
            healthy |= R.MAV_SYS_STATUS_PREARM_CHECK     # QGroundControl's "Ready To Fly"
        self.out.send(self.mav.sys_status_encode(SENSORS | R.MAV_SYS_STATUS_PREARM_CHECK,
                                                 SENSORS | R.MAV_SYS_STATUS_PREARM_CHECK, healthy,
                                                 0, 16800, -1, 100, 0, 0, 0, 0, 0, 0))

    def estimator_status(self):
        """ESTIMATOR_STATUS (on sensors only: on the true state there is no estimator): what is
        estimated well (flags), the last innovation test ratios, the filter's accuracies."""
        est = self.ctx.commander.flight.est
        if not est.sensing:
            return
        h = est.health()
        flags = 0
        if h["imu"]:
            flags |= R.ESTIMATOR_ATTITUDE
        if h["imu"] and h["gps"]:
            flags |= (R.ESTIMATOR_VELOCITY_HORIZ | R.ESTIMATOR_VELOCITY_VERT | R.ESTIMATOR_POS_HORIZ_REL
                      | R.ESTIMATOR_POS_HORIZ_ABS | R.ESTIMATOR_PRED_POS_HORIZ_REL | R.ESTIMATOR_PRED_POS_HORIZ_ABS)
        elif h["imu"]:
            flags |= R.ESTIMATOR_CONST_POS_MODE
        if h["baro"]:
            flags |= R.ESTIMATOR_POS_VERT_ABS
        if not h["gps"] and est.rejecting_gps():
            flags |= R.ESTIMATOR_GPS_GLITCH
        pv, vv = est.errors()
        rp, rv, rb = est.ratios()
        self.out.send(self.mav.estimator_status_encode(
            int(self.ctx.commander.flight.t_us or 0), flags, min(rv, 1e6), min(rp, 1e6), min(rb, 1e6), 0.0, 0.0,
            0.0, float(math.sqrt(max(pv[0] + pv[1], 0.0))), float(math.sqrt(max(pv[2], 0.0)))))

    def extended_sys_state(self):
        self.out.send(self.mav.extended_sys_state_encode(R.MAV_VTOL_STATE_UNDEFINED,
                                                         LANDED[self.ctx.commander.landed_state()]))

    def home_position(self):
        c = self.ctx.commander
        if not c.home_set:              # no position yet: no home (as PX4, until its first fix)
            return
        n, e, d = frames.pos_to_ned(*c.home_local)
        lat, lon, alt = geo.ned_to_global(n, e, d, c.origin())
        self.out.send(self.mav.home_position_encode(int(round(lat * 1e7)), int(round(lon * 1e7)),
                                                    int(alt * 1000), n, e, d, [1, 0, 0, 0], 0, 0, 0,
                                                    int(time.time() * 1e6)))

    def gps_global_origin(self):
        lat, lon, alt = self.ctx.commander.origin()
        self.out.send(self.mav.gps_global_origin_encode(int(round(lat * 1e7)), int(round(lon * 1e7)),
                                                        int(alt * 1000), int(time.time() * 1e6)))

    def get_home_position(self, cmd, p, m, now):
        if not self.ctx.commander.home_set:
            return TEMPORARILY_REJECTED
        return ACCEPTED, self.home_position     # HOME_POSITION follows the COMMAND_ACK

