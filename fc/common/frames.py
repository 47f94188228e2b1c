"""The one place where the paper's z-up frame meets MAVLink's NED / FRD.

Paper frame: right-handed world x, y, z with z UP (take x north, y west), body forward-left-up,
Z-Y-X Euler angles (phi, theta, psi). MAVLink: world NED, body FRD, Z-Y-X Euler (roll, pitch, yaw).
The two are related by a rotation of pi about x, T = diag(1, -1, -1), applied to both the world
and the body frame, so R_ned = T R_zup T and:

    north = x, east = -y, down = -z
    roll = phi, pitch = -theta, yaw = -psi
    body rates FRD (p, q, r) = (p, -q, -r) of the FLU body rates
    generalized torques: (tau_roll, tau_pitch, tau_yaw) = (tau_phi, -tau_theta, -tau_psi)

All functions are pure and work on plain floats; they are compiled kernels (fc/common/jit.py), so the
HIL codec, the FC and the in-process runner share them.
"""
from __future__ import annotations

import math

from .jit import kernel


@kernel
def pos_to_ned(x, y, z):
    return (x, -y, -z)


@kernel
def pos_from_ned(n, e, d):
    return (n, -e, -d)


@kernel
def euler_to_ned(phi, theta, psi):
    return (phi, -theta, -psi)


@kernel
def euler_from_ned(roll, pitch, yaw):
    return (roll, -pitch, -yaw)


torque_to_ned = euler_to_ned
torque_from_ned = euler_from_ned


@kernel
def euler_rates_to_body(roll, pitch, yaw, droll, dpitch, dyaw):
    """Z-Y-X Euler angles and their rates -> body angular rates (p, q, r), same frame family."""
    sr, cr = math.sin(roll), math.cos(roll)
    sp, cp = math.sin(pitch), math.cos(pitch)
    return (droll - dyaw * sp,
            dpitch * cr + dyaw * sr * cp,
            -dpitch * sr + dyaw * cr * cp)


@kernel
def body_to_euler_rates(roll, pitch, yaw, p, q, r):
    """Inverse of euler_rates_to_body (pitch away from +-90 deg, Assumption 1)."""
    sr, cr = math.sin(roll), math.cos(roll)
    cp = math.cos(pitch)
    tp = math.tan(pitch)
    w = q * sr + r * cr
    return (p + w * tp, q * cr - r * sr, w / cp)


@kernel
def euler_to_quat(roll, pitch, yaw):
    """Z-Y-X Euler angles -> unit quaternion (w, x, y, z), Hamilton convention as MAVLink."""
    cr, sr = math.cos(0.5 * roll), math.sin(0.5 * roll)
    cp, sp = math.cos(0.5 * pitch), math.sin(0.5 * pitch)
    cy, sy = math.cos(0.5 * yaw), math.sin(0.5 * yaw)
    return (cr * cp * cy + sr * sp * sy,
            sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy)


@kernel
def quat_to_euler(q):
    """Unit quaternion (w, x, y, z) -> Z-Y-X Euler angles (roll, pitch, yaw)."""
    w, x, y, z = q[0] * 1.0, q[1] * 1.0, q[2] * 1.0, q[3] * 1.0
    n = math.sqrt(w * w + x * x + y * y + z * z)
    if n == 0.0:
        raise ValueError("zero quaternion")
    w, x, y, z = w / n, x / n, y / n, z / n
    roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    sp = 2.0 * (w * y - z * x)
    pitch = math.asin(max(-1.0, min(1.0, sp)))
    yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return roll, pitch, yaw


ODO = "UniTuple(float64, 13)"


@kernel(ODO + "(UniTuple(float64, 12))")
def odometry_from_state(s):
    """Paper state (12 floats) -> the 13 NED values of ODOMETRY in its wire order:
    x, y, z (NED position), q (w, x, y, z), vx, vy, vz (NED velocity), FRD body rates p, q, r."""
    n, e, d = pos_to_ned(s[0], s[1], s[2])
    vn, ve, vd = pos_to_ned(s[3], s[4], s[5])
    roll, pitch, yaw = euler_to_ned(s[6], s[7], s[8])
    droll, dpitch, dyaw = euler_to_ned(s[9], s[10], s[11])
    p, q, r = euler_rates_to_body(roll, pitch, yaw, droll, dpitch, dyaw)
    qw, qx, qy, qz = euler_to_quat(roll, pitch, yaw)
    return (n, e, d, qw, qx, qy, qz, vn, ve, vd, p, q, r)


@kernel("UniTuple(float64, 12)(" + ODO + ")")
def state_from_odometry(o):
    """Inverse of odometry_from_state."""
    x, y, z = pos_from_ned(o[0], o[1], o[2])
    vx, vy, vz = pos_from_ned(o[7], o[8], o[9])
    roll, pitch, yaw = quat_to_euler((o[3], o[4], o[5], o[6]))
    droll, dpitch, dyaw = body_to_euler_rates(roll, pitch, yaw, o[10], o[11], o[12])
    phi, theta, psi = euler_from_ned(roll, pitch, yaw)
    dphi, dtheta, dpsi = euler_from_ned(droll, dpitch, dyaw)
    return (x, y, z, vx, vy, vz, phi, theta, psi, dphi, dtheta, dpsi)


def state_to_ned(s):
    """Paper state (12 floats) -> dict of NED quantities carried by the HIL state message."""
    o = odometry_from_state(tuple(s))
    return {"pos": o[0:3], "vel": o[7:10], "q": o[3:7], "rates": o[10:13]}


def state_from_ned(pos, vel, quat, rates):
    """Inverse of state_to_ned: NED position, NED velocity, attitude quaternion, FRD rates."""
    return state_from_odometry((*pos, *quat, *vel, *rates))
