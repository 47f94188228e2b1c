"""Missions: the trajectory encoding and its validation (pure).

Encoding of a timed trajectory as a standard mission (MISSION_ITEM_INT, mission_type MISSION):
  item 0     MAV_CMD_USER_1 (31010), frame MAV_FRAME_MISSION: "trajectory timing"
               param1  sample interval dt, s (> 0)
               param2  horizontal spline: one knot every N samples (>= 1; 1 = interpolate)
               param3  vertical / yaw spline: one knot every N samples (>= 1)
               param4  time of the first waypoint, s after mission start (>= 0)
  items 1..N MAV_CMD_NAV_WAYPOINT (16), frame MAV_FRAME_LOCAL_NED: x, y = north, east in
             metres * 1e4, z = down in metres, param4 = yaw in degrees (NED; NaN = 0);
             waypoint i is reached at t = param4(item 0) + (i - 1) * dt.
A mission without the timing item is a plain waypoint mission (as made in QGroundControl,
MAVProxy or MAVSDK), flown from wherever the vehicle is when the mission starts, in minimum-jerk
legs at the cruise speed MIS_SPEED (fc/setpoints.py), stopping at each waypoint; started on the
ground without a takeoff item, it first climbs straight up to the first waypoint's altitude (at
least MIS_TAKEOFF_ALT), as PX4 does:
  NAV_WAYPOINT (16)            fly to x, y, z; hold param1 s; param4 yaw (deg, NaN: keep)
  NAV_LOITER_TIME (19)         fly there, hold param1 s
  NAV_LOITER_UNLIM (17)        fly there and hold (the mission ends there)
  NAV_TAKEOFF (22)             climb to z straight above the current position
  NAV_LAND (21)                (fly over x, y if given, then) descend at LAND_SPEED and disarm
  NAV_RETURN_TO_LAUNCH (20)    climb to RTL_RETURN_ALT above home, fly over home, land, disarm
  NAV_DELAY (93)               hold where it is for param1 s (a time of day, param1 = -1: refused)
  DO_CHANGE_SPEED (178)        param2 = new cruise speed (m/s; -1: unchanged)
  payload items (camera, gimbal, servo, relay: PAYLOAD) are accepted with a warning at upload and
  skipped (this vehicle carries none); every other item is refused at upload
  (MAV_MISSION_UNSUPPORTED), so that a mission is never flown other than it says (DO_JUMP,
  DO_SET_HOME, CONDITION_* would change the path or the home).
Every item, DO items included, is reported reached (MISSION_ITEM_REACHED) as the mission passes
it, the last one when the mission ends (fc/services/missions.py).
Frames: MAV_FRAME_LOCAL_NED (x, y in m * 1e4), MAV_FRAME_GLOBAL(_INT) (AMSL altitude) and
MAV_FRAME_GLOBAL_RELATIVE_ALT(_INT) (altitude above home), converted around the home position
(parameters HOME_LAT, HOME_LON, HOME_ALT), MAV_FRAME_MISSION for items without a position.

The mission protocol that uploads them is fc/services/mission_protocol.py; the mission as
flown, fc/mission_state.py.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from pymavlink.dialects.v20 import common as mavlink

from .common import geo
from .common import frames
from .limits import ACCEL_MAX as MAX_ACCEL
from .limits import AREA_RADIUS as MAX_RANGE
from .limits import SPEED_MAX as MAX_SPEED
from .limits import why_not_position, wrap_pi
from .setpoints import MinJerkPath
from .trajectory import Trajectory

CMD_TRAJ_TIMING = mavlink.MAV_CMD_USER_1
MAX_ITEMS = 100000


@dataclass(frozen=True)
class Item:
    seq: int
    frame: int
    command: int
    current: int
    autocontinue: int
    param1: float
    param2: float
    param3: float
    param4: float
    x: int
    y: int
    z: float

    @classmethod
    def from_msg(cls, m) -> "Item":
        """MISSION_ITEM(_INT) -> Item; MissionInvalid for a float item whose x, y do not fit."""
        if m.get_type() == "MISSION_ITEM":   # deprecated float form: convert to the INT form
            local = m.frame in (mavlink.MAV_FRAME_LOCAL_NED, mavlink.MAV_FRAME_LOCAL_OFFSET_NED)
            sc = 1e4 if local else 1e7
            for v, code in ((m.x, mavlink.MAV_MISSION_INVALID_PARAM5_X),
                            (m.y, mavlink.MAV_MISSION_INVALID_PARAM6_Y)):
                if not (math.isfinite(v) and abs(v * sc) < 2 ** 31):
                    raise MissionInvalid(code, f"item {m.seq}: x / y {v} not a finite position in range")
            x, y = int(round(m.x * sc)), int(round(m.y * sc))
        else:
            x, y = m.x, m.y
        return cls(m.seq, m.frame, m.command, m.current, m.autocontinue,
                   m.param1, m.param2, m.param3, m.param4, x, y, m.z)

    def to_msg(self, mav, target_system, target_component):
        return mav.mission_item_int_encode(
            target_system, target_component, self.seq, self.frame, self.command, self.current,
            self.autocontinue, self.param1, self.param2, self.param3, self.param4,
            self.x, self.y, self.z, mavlink.MAV_MISSION_TYPE_MISSION)


class MissionInvalid(ValueError):
    def __init__(self, code: int, text: str):
        super().__init__(text)
        self.code = code


def trajectory_from_items(items) -> tuple[Trajectory, float, float]:
    """Validate a mission and build its trajectory. Returns (trajectory, t_first, dt)."""
    if not items:
        raise MissionInvalid(mavlink.MAV_MISSION_INVALID, "empty mission")
    it0 = items[0]
    if it0.command != CMD_TRAJ_TIMING:
        raise MissionInvalid(mavlink.MAV_MISSION_UNSUPPORTED,
                             "item 0 must be the trajectory timing item (MAV_CMD_USER_1)")
    dt, mxy, mz, tfirst = it0.param1, it0.param2, it0.param3, it0.param4
    if not (math.isfinite(dt) and 0.001 <= dt <= 3600):
        raise MissionInvalid(mavlink.MAV_MISSION_INVALID_PARAM1, f"timing: dt = {dt} s not in [0.001, 3600]")
    for v, code, nm in ((mxy, mavlink.MAV_MISSION_INVALID_PARAM2, "horizontal knot spacing"),
                        (mz, mavlink.MAV_MISSION_INVALID_PARAM3, "vertical knot spacing")):
        if not (math.isfinite(v) and v >= 1 and v == int(v)):
            raise MissionInvalid(code, f"timing: {nm} must be a whole number >= 1, got {v}")
    if not (math.isfinite(tfirst) and tfirst >= 0):
        raise MissionInvalid(mavlink.MAV_MISSION_INVALID_PARAM4, f"timing: start time {tfirst} must be >= 0")
    pts, yaws = [], []
    for it in items[1:]:
        if it.command != mavlink.MAV_CMD_NAV_WAYPOINT:
            raise MissionInvalid(mavlink.MAV_MISSION_UNSUPPORTED,
                                 f"item {it.seq}: command {it.command} not supported after the timing item")
        if it.frame != mavlink.MAV_FRAME_LOCAL_NED:
            raise MissionInvalid(mavlink.MAV_MISSION_UNSUPPORTED_FRAME,
                                 f"item {it.seq}: frame {it.frame}, expected MAV_FRAME_LOCAL_NED (1)")
        p = frames.pos_from_ned(it.x * 1e-4, it.y * 1e-4, it.z)
        why = why_not_position(p)
        if why is not None:
            raise MissionInvalid(mavlink.MAV_MISSION_INVALID_PARAM7 if p[0] is not None and
                                 math.hypot(p[0], p[1]) <= MAX_RANGE else mavlink.MAV_MISSION_INVALID_PARAM5_X,
                                 f"item {it.seq}: position {why}")
        pts.append(p)
        yaw = -math.radians(it.param4) if math.isfinite(it.param4) else 0.0
        # angles wrapped, then taken the short way from one waypoint to the next (36000 deg is 0)
        if not yaws:
            yaws.append(wrap_pi(yaw))
        else:
            yaws.append(yaw if abs(yaw - yaws[-1]) <= math.pi else yaws[-1] + wrap_pi(yaw - yaws[-1]))
    if len(pts) < 2:
        raise MissionInvalid(mavlink.MAV_MISSION_INVALID, "a trajectory needs at least 2 waypoints")
    t = [tfirst + i * dt for i in range(len(pts))]
    try:
        traj = Trajectory(t, pts, yaws, m_xy=int(mxy), m_z=int(mz))
    except ValueError as e:
        raise MissionInvalid(mavlink.MAV_MISSION_INVALID, str(e)) from None
    # feasibility: a quadrotor of this class does not fly faster or pull harder than this
    vmax = amax = 0.0
    for ti in t:
        _, v, a, *_ = traj.eval(ti)
        vmax = max(vmax, math.sqrt(sum(x * x for x in v)))
        amax = max(amax, math.sqrt(sum(x * x for x in a)))
    if not (vmax <= MAX_SPEED and amax <= MAX_ACCEL):     # (NaN is not feasible either)
        raise MissionInvalid(mavlink.MAV_MISSION_INVALID,
                             f"trajectory needs {vmax:.3g} m/s and {amax:.3g} m/s^2 "
                             f"(limits {MAX_SPEED:g} m/s, {MAX_ACCEL:g} m/s^2): check the units")
    return traj, tfirst, dt


GLOBAL_FRAMES = {mavlink.MAV_FRAME_GLOBAL: "amsl", mavlink.MAV_FRAME_GLOBAL_INT: "amsl",
                 mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT: "rel",
                 mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT: "rel"}
NAV_POSITIONAL = {mavlink.MAV_CMD_NAV_WAYPOINT, mavlink.MAV_CMD_NAV_LOITER_TIME,
                  mavlink.MAV_CMD_NAV_LOITER_UNLIM, mavlink.MAV_CMD_NAV_TAKEOFF,
                  mavlink.MAV_CMD_NAV_LAND}
NAV_OTHER = {mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH, mavlink.MAV_CMD_NAV_DELAY}
# items that act on a payload only: accepted and skipped (no camera, gimbal, servo or relay here)
PAYLOAD = {mavlink.MAV_CMD_DO_MOUNT_CONTROL, mavlink.MAV_CMD_DO_MOUNT_CONFIGURE,
           mavlink.MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW, mavlink.MAV_CMD_DO_GIMBAL_MANAGER_CONFIGURE,
           mavlink.MAV_CMD_IMAGE_START_CAPTURE, mavlink.MAV_CMD_IMAGE_STOP_CAPTURE,
           mavlink.MAV_CMD_VIDEO_START_CAPTURE, mavlink.MAV_CMD_VIDEO_STOP_CAPTURE,
           mavlink.MAV_CMD_DO_SET_CAM_TRIGG_DIST, mavlink.MAV_CMD_DO_DIGICAM_CONTROL,
           mavlink.MAV_CMD_DO_DIGICAM_CONFIGURE, mavlink.MAV_CMD_DO_SET_SERVO,
           mavlink.MAV_CMD_DO_SET_RELAY, mavlink.MAV_CMD_DO_REPEAT_SERVO,
           mavlink.MAV_CMD_DO_REPEAT_RELAY, mavlink.MAV_CMD_SET_CAMERA_ZOOM,
           mavlink.MAV_CMD_SET_CAMERA_FOCUS, mavlink.MAV_CMD_DO_TRIGGER_CONTROL,
           mavlink.MAV_CMD_SET_CAMERA_MODE, mavlink.MAV_CMD_DO_SET_ROI_NONE}


def item_position(it, home):
    """Paper-frame position of a positional item (None parts where the item leaves them open)."""
    f = it.frame
    if f in (mavlink.MAV_FRAME_LOCAL_NED, mavlink.MAV_FRAME_LOCAL_OFFSET_NED):
        return frames.pos_from_ned(it.x * 1e-4, it.y * 1e-4, it.z)
    if f in GLOBAL_FRAMES:
        has_ll = not (it.x == 0 and it.y == 0)
        alt = it.z + (home[2] if GLOBAL_FRAMES[f] == "rel" else 0.0)
        n, e, d = geo.global_to_ned(it.x * 1e-7, it.y * 1e-7, alt, home)
        x, y, z = frames.pos_from_ned(n, e, d)
        return (x if has_ll else None, y if has_ll else None, z)
    if f == mavlink.MAV_FRAME_MISSION:
        return (None, None, None)
    raise MissionInvalid(mavlink.MAV_MISSION_UNSUPPORTED_FRAME, f"item {it.seq}: frame {f} not supported")


def validate_plain(items, home=(0.0, 0.0, 0.0)):
    """Check a plain waypoint mission; returns the list of warnings (skipped items)."""
    warnings, skipped = [], []
    if not items:
        raise MissionInvalid(mavlink.MAV_MISSION_INVALID, "empty mission")
    for it in items:
        c = it.command
        if c in NAV_POSITIONAL or c in NAV_OTHER:
            if c in NAV_POSITIONAL:
                p = item_position(it, home)
                if not all(v is None or math.isfinite(v) for v in p):
                    raise MissionInvalid(mavlink.MAV_MISSION_INVALID_PARAM7, f"item {it.seq}: position not finite")
                if p[0] is not None and math.hypot(p[0], p[1]) > MAX_RANGE:
                    raise MissionInvalid(mavlink.MAV_MISSION_INVALID_PARAM5_X,
                                         f"item {it.seq}: {math.hypot(p[0], p[1]) / 1000:.0f} km from home "
                                         f"(limit {MAX_RANGE / 1000:g} km; set HOME_LAT / HOME_LON)")
                why = why_not_position((None, None, p[2]))
                if why is not None:
                    raise MissionInvalid(mavlink.MAV_MISSION_INVALID_PARAM7, f"item {it.seq}: {why}")
                if c in (mavlink.MAV_CMD_NAV_WAYPOINT, mavlink.MAV_CMD_NAV_LOITER_TIME) and \
                        (p[0] is None and it.frame != mavlink.MAV_FRAME_LOCAL_NED):
                    raise MissionInvalid(mavlink.MAV_MISSION_INVALID_PARAM5_X, f"item {it.seq}: waypoint without a position")
                if c == mavlink.MAV_CMD_NAV_TAKEOFF and p[2] is None:
                    raise MissionInvalid(mavlink.MAV_MISSION_UNSUPPORTED_FRAME,
                                         f"item {it.seq}: NAV_TAKEOFF needs an altitude (a global or "
                                         "local frame, not MAV_FRAME_MISSION)")
            if c in (mavlink.MAV_CMD_NAV_WAYPOINT, mavlink.MAV_CMD_NAV_LOITER_TIME) and \
                    not (math.isfinite(it.param1) and 0 <= it.param1 <= 86400):
                raise MissionInvalid(mavlink.MAV_MISSION_INVALID_PARAM1, f"item {it.seq}: hold time must be >= 0")
            if c == mavlink.MAV_CMD_NAV_DELAY and not (math.isfinite(it.param1) and 0 <= it.param1 <= 86400):
                raise MissionInvalid(mavlink.MAV_MISSION_INVALID_PARAM1,
                                     f"item {it.seq}: NAV_DELAY needs a delay in s (0 to 86400) in param1; "
                                     "a time of day is not supported")
        elif c == mavlink.MAV_CMD_DO_CHANGE_SPEED:
            if not (math.isfinite(it.param2) and (0 < it.param2 <= 20.0 or it.param2 == -1)):
                raise MissionInvalid(mavlink.MAV_MISSION_INVALID_PARAM2,
                                     f"item {it.seq}: speed {it.param2} m/s must be in (0, 20] or -1")
        elif c == CMD_TRAJ_TIMING:
            raise MissionInvalid(mavlink.MAV_MISSION_INVALID_SEQUENCE,
                                 f"item {it.seq}: the trajectory timing item must be item 0")
        elif c in PAYLOAD:
            skipped.append(it.seq)
        else:
            name = mavlink.enums["MAV_CMD"][c].name if c in mavlink.enums["MAV_CMD"] else str(c)
            raise MissionInvalid(mavlink.MAV_MISSION_UNSUPPORTED,
                                 f"item {it.seq}: {name} is not supported in a mission on this vehicle")
    if skipped:
        warnings.append(f"items {', '.join(map(str, skipped[:10]))}{' ...' if len(skipped) > 10 else ''}: "
                        "camera / gimbal / servo commands skipped (no payload on this vehicle)")
    return warnings


def plan_plain(items, start, yaw, home, speed, land_speed, start_seq=0, takeoff_alt=None,
               home_local=(0.0, 0.0, 0.0), rtl_alt=1.0):
    """Build the legs of a plain mission from the vehicle's position (paper frame); home is the
    origin (lat, lon, alt AMSL) the item frames refer to, home_local where RTL returns to.
    takeoff_alt (on the ground only): climb straight up first unless the mission takes off.
    Returns (path, ends_with_landing)."""
    path = MinJerkPath(start, yaw)
    cur = list(start)
    land = False
    if takeoff_alt is not None:
        first = next((it for it in items if it.seq >= start_seq and
                      (it.command in NAV_POSITIONAL or it.command in NAV_OTHER)), None)
        if first is not None and first.command in (mavlink.MAV_CMD_NAV_WAYPOINT,
                                                   mavlink.MAV_CMD_NAV_LOITER_TIME,
                                                   mavlink.MAV_CMD_NAV_LOITER_UNLIM):
            z1 = item_position(first, home)[2]          # None: an item without a position
            z = start[2] + takeoff_alt if z1 is None else max(z1, start[2] + takeoff_alt)
            path.add((cur[0], cur[1], z), speed, seq=first.seq)
            cur = list(path.end)
    for it in items:
        if it.seq < start_seq:
            continue
        c = it.command
        if c == mavlink.MAV_CMD_DO_CHANGE_SPEED and it.param2 > 0:
            speed = it.param2
            continue
        if c not in NAV_POSITIONAL and c not in NAV_OTHER:
            continue
        yaw_i = wrap_pi(-math.radians(it.param4)) if math.isfinite(it.param4) and c != mavlink.MAV_CMD_NAV_TAKEOFF else None
        if c == mavlink.MAV_CMD_NAV_DELAY:
            path.add(tuple(cur), speed, seq=it.seq, hold=it.param1)
            continue
        if c == mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            hx, hy, hz = home_local
            up = max(cur[2], hz + rtl_alt)
            path.add((cur[0], cur[1], up), speed, seq=it.seq)
            path.add((hx, hy, up), speed, seq=it.seq)
            path.add((hx, hy, -0.3), land_speed, seq=it.seq)
            land = True
            break
        p = item_position(it, home)
        if c == mavlink.MAV_CMD_NAV_TAKEOFF:
            tgt = (cur[0], cur[1], cur[2] if p[2] is None else p[2])
            path.add(tgt, speed, seq=it.seq)
        elif c == mavlink.MAV_CMD_NAV_LAND:
            if p[0] is not None:
                path.add((p[0], p[1], cur[2]), speed, yaw_i, seq=it.seq)
            path.add((path.end[0], path.end[1], -0.3), land_speed, seq=it.seq)
            land = True
            break
        else:
            tgt = (p[0] if p[0] is not None else cur[0], p[1] if p[1] is not None else cur[1],
                   p[2] if p[2] is not None else cur[2])       # no position (MAV_FRAME_MISSION): here
            hold = it.param1 if c in (mavlink.MAV_CMD_NAV_WAYPOINT, mavlink.MAV_CMD_NAV_LOITER_TIME) else 0.0
            path.add(tgt, speed, yaw_i, seq=it.seq, hold=hold)
            if c == mavlink.MAV_CMD_NAV_LOITER_UNLIM:
                break
        cur = list(path.end)
    return path, land
