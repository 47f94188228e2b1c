"""The one place where the paper's z-up frame meets MAVLink's NED / FRD.

Paper frame: right-handed world x, y, z with z UP (take x north, y west), body forward-left-up,
Z-Y-X Euler angles (phi, theta, psi). MAVLink: world NED, body FRD, Z-Y-X Euler (roll, pitch, yaw).
The two are related by a rotation of pi about x, T = diag(1, -1, -1), applied to both the world
and the body frame, so R_ned = T R_zup T and:

    north = x, east = -y, down = -z
    roll = phi, pitch = -theta, yaw = -psi
    body rates FRD (p, q, r) = (p, -q, -r) of the FLU body rates
    generalized torques: (tau_roll, tau_pitch, tau_yaw) = (tau_phi, -tau_theta, -tau_psi)

All functions are pure and work on plain floats.
"""
from __future__ import annotations

import math


def pos_to_ned(x, y, z):
    return (x, -y, -z)


def pos_from_ned(n, e, d):
    return (n, -e, -d)


def euler_to_ned(phi, theta, psi):
    return (phi, -theta, -psi)


def euler_from_ned(roll, pitch, yaw):
    return (roll, -pitch, -yaw)


torque_to_ned = euler_to_ned
torque_from_ned = euler_from_ned


def euler_rates_to_body(roll, pitch, yaw, droll, dpitch, dyaw):
    """Z-Y-X Euler angles and their rates -> body angular rates (p, q, r), same frame family."""
    sr, cr = math.sin(roll), math.cos(roll)
    sp, cp = math.sin(pitch), math.cos(pitch)
    return (droll - dyaw * sp,
            dpitch * cr + dyaw * sr * cp,
            -dpitch * sr + dyaw * cr * cp)


def body_to_euler_rates(roll, pitch, yaw, p, q, r):
    """Inverse of euler_rates_to_body (pitch away from +-90 deg, Assumption 1)."""
    sr, cr = math.sin(roll), math.cos(roll)
    cp = math.cos(pitch)
    tp = math.tan(pitch)
    w = q * sr + r * cr
    return (p + w * tp, q * cr - r * sr, w / cp)


def euler_to_quat(roll, pitch, yaw):
    """Z-Y-X Euler angles -> unit quaternion (w, x, y, z), Hamilton convention as MAVLink."""
    cr, sr = math.cos(0.5 * roll), math.sin(0.5 * roll)
    cp, sp = math.cos(0.5 * pitch), math.sin(0.5 * pitch)
    cy, sy = math.cos(0.5 * yaw), math.sin(0.5 * yaw)
    return (cr * cp * cy + sr * sp * sy,
            sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy)


def quat_to_euler(q):
    """Unit quaternion (w, x, y, z) -> Z-Y-X Euler angles (roll, pitch, yaw)."""
    w, x, y, z = (float(v) for v in q)
    n = math.sqrt(w * w + x * x + y * y + z * z)
    if n == 0.0:
        raise ValueError("zero quaternion")
    w, x, y, z = w / n, x / n, y / n, z / n
    roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    sp = 2.0 * (w * y - z * x)
    pitch = math.asin(max(-1.0, min(1.0, sp)))
    yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return roll, pitch, yaw


def state_to_ned(s):
    """Paper state (12 floats) -> dict of NED quantities carried by the HIL state message."""
    n, e, d = pos_to_ned(s[0], s[1], s[2])
    vn, ve, vd = pos_to_ned(s[3], s[4], s[5])
    roll, pitch, yaw = euler_to_ned(s[6], s[7], s[8])
    droll, dpitch, dyaw = euler_to_ned(s[9], s[10], s[11])
    p, q, r = euler_rates_to_body(roll, pitch, yaw, droll, dpitch, dyaw)
    return {"pos": (n, e, d), "vel": (vn, ve, vd), "q": euler_to_quat(roll, pitch, yaw),
            "rates": (p, q, r)}


def state_from_ned(pos, vel, quat, rates):
    """Inverse of state_to_ned: NED position, NED velocity, attitude quaternion, FRD rates."""
    x, y, z = pos_from_ned(*pos)
    vx, vy, vz = pos_from_ned(*vel)
    roll, pitch, yaw = quat_to_euler(quat)
    droll, dpitch, dyaw = body_to_euler_rates(roll, pitch, yaw, *rates)
    phi, theta, psi = euler_from_ned(roll, pitch, yaw)
    dphi, dtheta, dpsi = euler_from_ned(droll, dpitch, dyaw)
    return [x, y, z, vx, vy, vz, phi, theta, psi, dphi, dtheta, dpsi]
