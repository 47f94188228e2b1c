"""The HIL link's message contract (simulator <-> flight controller), modelled on PX4's simulator API.

Lockstep: the simulator sends the vehicle's ground-truth state for simulation time t_k; the FC
answers with actuator controls stamped with the same time_usec; the simulator integrates one step
with them and only then sends the state for t_{k+1}. The FC's clock is the simulation clock.

Simulator -> FC: ODOMETRY (MAVLink 2, id 331)
    time_usec        simulation time, us
    frame_id         MAV_FRAME_LOCAL_NED: x, y, z = north, east, down position, m
    child_frame_id   MAV_FRAME_LOCAL_NED: vx, vy, vz are NED velocities, m/s
    q                attitude quaternion (w, x, y, z), body FRD to NED
    rollspeed, pitchspeed, yawspeed   body FRD angular rates, rad/s
    covariances      NaN in the first element: unknown (ground truth)
    estimator_type   MAV_ESTIMATOR_TYPE_UNKNOWN (this is simulator truth)

FC -> simulator: HIL_ACTUATOR_CONTROLS (id 93)
    time_usec        the time_usec of the state it answers
  the paper's vehicle (the FC's CA_ROTOR_COUNT = 0):
    controls[0]      total thrust u_z, N (along body -z FRD, i.e. upward), >= 0 after saturation
    controls[1..3]   generalized torques (roll, pitch, yaw) in NED/FRD sign convention, N m:
                     (tau_phi, -tau_theta, -tau_psi) of the paper's eq. (2)
    controls[4..15]  0
  a rotor-level vehicle (CA_ROTOR_COUNT = N, fc/airframe.py), as PX4 sends motors:
    controls[0..N-1] motor outputs 0..1 in the airframe's motor order (PX4's); the rest 0
    (a value outside -1..1, the message's range, is refused: the FC flies another airframe)
  both:
    mode             MAV_MODE_FLAG bits; MAV_MODE_FLAG_SAFETY_ARMED set when armed
    flags            HIL_ACTUATOR_CONTROLS_FLAGS_LOCKSTEP (1)
"""
from __future__ import annotations

import math

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from . import frames
from .jit import kernel

NAN = float("nan")
_COV = [NAN] + [0.0] * 20
ARMED = mavlink.MAV_MODE_FLAG_SAFETY_ARMED
LOCKSTEP = 1


class _Sink:
    """File-like sink so that pymavlink's MAVLink.send() fills a buffer we then send ourselves."""
    __slots__ = ("buf",)

    def __init__(self):
        self.buf = b""

    def write(self, b):
        self.buf = b


def make_mav(sysid: int, compid: int):
    sink = _Sink()
    mav = mavlink.MAVLink(sink, srcSystem=sysid, srcComponent=compid)
    mav.robust_parsing = True
    return mav, sink


def encode_state(mav, sink, time_usec: int, s) -> bytes:
    """Paper-frame state (12 floats) at time_usec -> one ODOMETRY datagram."""
    st = frames.state_to_ned(s)
    n, e, d = st["pos"]
    vn, ve, vd = st["vel"]
    p, q, r = st["rates"]
    mav.send(mav.odometry_encode(
        time_usec, mavlink.MAV_FRAME_LOCAL_NED, mavlink.MAV_FRAME_LOCAL_NED,
        n, e, d, st["q"], vn, ve, vd, p, q, r, _COV, _COV, 0,
        mavlink.MAV_ESTIMATOR_TYPE_UNKNOWN, 100))
    return sink.buf


def decode_state(msg):
    """ODOMETRY -> (time_usec, paper-frame state list)."""
    if msg.frame_id != mavlink.MAV_FRAME_LOCAL_NED or msg.child_frame_id != mavlink.MAV_FRAME_LOCAL_NED:
        raise ValueError(f"ODOMETRY frames {msg.frame_id}/{msg.child_frame_id}: expected LOCAL_NED/LOCAL_NED")
    s = frames.state_from_ned((msg.x, msg.y, msg.z), (msg.vx, msg.vy, msg.vz), msg.q,
                              (msg.rollspeed, msg.pitchspeed, msg.yawspeed))
    from .hilcodec import STATE_LIMITS
    if not all(math.isfinite(v) and abs(v) <= STATE_LIMITS[i // 3] for i, v in enumerate(s)):
        raise ValueError("ODOMETRY carries non-finite or out-of-range values")
    return msg.time_usec, s


def encode_controls(mav, sink, time_usec: int, u, armed: bool) -> bytes:
    """Paper-frame input (u_z, tau_phi, tau_theta, tau_psi) -> one HIL_ACTUATOR_CONTROLS datagram."""
    tr, tp, ty = frames.torque_to_ned(u[1], u[2], u[3])
    controls = [u[0], tr, tp, ty] + [0.0] * 12
    mode = ARMED if armed else 0
    mav.send(mav.hil_actuator_controls_encode(time_usec, controls, mode, LOCKSTEP))
    return sink.buf


def decode_controls(msg):
    """HIL_ACTUATOR_CONTROLS -> (time_usec, paper-frame input tuple, armed)."""
    c = msg.controls
    tphi, ttheta, tpsi = frames.torque_from_ned(c[1], c[2], c[3])
    u = (c[0], tphi, ttheta, tpsi)
    if not all(math.isfinite(v) for v in u):
        raise ValueError("HIL_ACTUATOR_CONTROLS carries non-finite values")
    return msg.time_usec, u, bool(msg.mode & ARMED)


def encode_motors(mav, sink, time_usec: int, cmd, armed: bool) -> bytes:
    """Motor outputs 0..1 -> one HIL_ACTUATOR_CONTROLS datagram."""
    controls = [float(c) for c in cmd] + [0.0] * (16 - len(cmd))
    mav.send(mav.hil_actuator_controls_encode(time_usec, controls, ARMED if armed else 0, LOCKSTEP))
    return sink.buf


def decode_motors(msg, n: int):
    """HIL_ACTUATOR_CONTROLS -> (time_usec, the first n motor outputs, armed)."""
    c = [float(x) for x in msg.controls[:n]]
    if not all(-1.0 <= v <= 1.0 for v in c):
        from .hilcodec import MOTOR_RANGE
        raise ValueError(MOTOR_RANGE)
    return msg.time_usec, c, bool(msg.mode & ARMED)


_F32 = __import__("struct").Struct("<f")


def f32(x: float) -> float:
    return _F32.unpack(_F32.pack(x))[0]


@kernel
def _f32(x):
    return np.float64(np.float32(x))


@kernel("UniTuple(float64, 12)(UniTuple(float64, 12))")
def roundtrip_state(s):
    """What the FC decodes from the ODOMETRY the simulator sends for state s, without packing:
    the same frame conversions and the same float32 rounding of every field."""
    o = frames.odometry_from_state(s)
    return frames.state_from_odometry((_f32(o[0]), _f32(o[1]), _f32(o[2]), _f32(o[3]), _f32(o[4]),
                                       _f32(o[5]), _f32(o[6]), _f32(o[7]), _f32(o[8]), _f32(o[9]),
                                       _f32(o[10]), _f32(o[11]), _f32(o[12])))


@kernel("UniTuple(float64, 4)(UniTuple(float64, 4))")
def roundtrip_controls(u):
    """What the simulator decodes from HIL_ACTUATOR_CONTROLS carrying u (float32 controls)."""
    tr, tp, ty = frames.torque_to_ned(u[1], u[2], u[3])
    tphi, ttheta, tpsi = frames.torque_from_ned(_f32(tr), _f32(tp), _f32(ty))
    return (_f32(u[0]), tphi, ttheta, tpsi)
