"""A rotor-level vehicle: N rotors with motor dynamics on a rigid body with its full inertia.

The paper's vehicle (sitl/dynamics.py) takes a total thrust and three generalised torques and
applies them exactly, the next millisecond. This one takes what an autopilot really sends, one
normalised command per motor (0..1, PX4's actuator outputs), and has each rotor answer as a
motor does:

- command to speed (PX4's Gazebo models: w_ref = w_idle + u (w_max - w_idle) when armed, 0
  disarmed; the Iris: w_idle 100 rad/s, w_max 1100 rad/s);
- first-order lag with separate time constants spinning up and down (tau_up, tau_down), exact
  over a step with the command held: w(t) = w_ref + (w_k - w_ref) exp(-t / tau);
- thrust k_T w^2 along body z and drag torque k_Q w^2 against the spin (k_Q = PX4's moment
  constant times k_T), each scaled by the rotor's efficiency (1, or what a fault sets: 0 is a
  failed rotor) from the fault's time of flight on.

The forces are held over the step at their exact mean (the mean of w^2 over the step of the
lag, not its end value), like the gust force. Frames: the paper's, z up, with the body frame
x forward, y left, z up (FLU), Z-Y-X Euler angles; a rotor at (x, y) with thrust T gives the
torque (y T, -x T, 0); a rotor spinning counter-clockwise seen from above (spin +1) turns the
body clockwise: tau_z = -spin k_Q w^2.

The rigid body keeps the paper's 12 states (position, velocity, Euler angles, Euler rates) so the
truth log, the HIL messages and the laws see the same layout; its attitude obeys Euler's
equations with the full inertia J (products of inertia allowed):
    w_b = W(eta) eta',   J w_b' = tau - w_b x J w_b,   eta'' = W^-1 (w_b' - W' eta')
with W the Z-Y-X map from Euler rates to body rates.

Everything that runs each step is a kernel on a flat parameter array (R_* layout below), so the
simulator and the in-process runner share it; the description (sitl/rotor_vehicle.py:
RotorVehicle) is read from a preset in configs/vehicles/, checked before anything starts, and
makes that array.
"""
from __future__ import annotations

import math
from fc.common.jit import kernel

MAX_ROTORS = 8
# the parameter array: mass, g, J (row-major 3x3), J^-1, k_T, k_Q, tau_up, tau_down, w_idle,
# w_max, n; then per rotor x, y, spin, efficiency after its fault, fault time (inf: none)
# kernel-constants
R_MASS, R_G, R_J, R_JI, R_KT, R_KQ, R_TUP, R_TDN, R_WIDLE, R_WMAX, R_N, R_ROT = (
    0, 1, 2, 11, 20, 21, 22, 23, 24, 25, 26, 27)
ROT_X, ROT_Y, ROT_SPIN, ROT_EFF, ROT_TFAULT, ROT_LEN = 0, 1, 2, 3, 4, 5
# after the rotors, the lag's factors exp(-h / tau_up), exp(-h / tau_down) for the step h they
# were computed for (0: none yet), kept by rotor_forces
R_EH = R_ROT + ROT_LEN * MAX_ROTORS
R_EUP, R_EDN, R_LEN = R_EH + 1, R_EH + 2, R_EH + 3

# ---------------------------------------------------------------- the kernels
@kernel(inline=True)
def _lag(w, w_ref, tau, e, h):
    """motor_step with its time constant tau and e = exp(-h / tau) chosen."""
    dw = w - w_ref
    w1 = w_ref + dw * e
    # mean over [0, h] of (w_ref + dw exp(-t / tau))^2
    m2 = (w_ref * w_ref + 2.0 * w_ref * dw * tau * (1.0 - e) / h
          + dw * dw * tau * (1.0 - e * e) / (2.0 * h))
    return w1, m2


@kernel("UniTuple(float64, 2)(float64, float64, float64, float64, float64)")
def motor_step(w, w_ref, tau_up, tau_down, h):
    """One step of a motor's first-order lag with w_ref held: (speed at the step's end, mean of
    speed squared over the step), both exact."""
    tau = tau_up if w_ref > w else tau_down
    return _lag(w, w_ref, tau, math.exp(-h / tau), h)


@kernel("float64(float64[:], float64, boolean)")
def speed_reference(R, u, armed):
    """A normalised command (0..1, clipped) to the speed a motor is driven to, rad/s."""
    if not armed:
        return 0.0
    if not u > 0.0:         # NaN included
        u = 0.0
    elif u > 1.0:
        u = 1.0
    return R[R_WIDLE] + u * (R[R_WMAX] - R[R_WIDLE])


@kernel("UniTuple(float64, 4)(float64[:], float64[:], float64[:], boolean, float64, float64)")
def rotor_forces(R, W, cmd, armed, tf, h):
    """Every motor one step of h (speeds W advanced in place); returns the mean (thrust, tau_x,
    tau_y, tau_z) over the step, faults applied from their time of flight tf on (tf < 0: the
    flight has not started)."""
    n = int(R[R_N])
    kt, kq, tu, td = R[R_KT], R[R_KQ], R[R_TUP], R[R_TDN]
    if R[R_EH] != h:        # the lag's factors, once per step length (motor_step's, bit for bit)
        R[R_EH], R[R_EUP], R[R_EDN] = h, math.exp(-h / tu), math.exp(-h / td)
    eu, ed = R[R_EUP], R[R_EDN]
    T = 0.0
    tx = 0.0
    ty = 0.0
    tz = 0.0
    for i in range(n):
        b = R_ROT + ROT_LEN * i
        wr = speed_reference(R, cmd[i], armed)
        up = wr > W[i]
        w1, m2 = _lag(W[i], wr, tu if up else td, eu if up else ed, h)
        W[i] = w1
        eff = R[b + ROT_EFF] if tf >= R[b + ROT_TFAULT] else 1.0
        f = eff * kt * m2
        T += f
        tx += R[b + ROT_Y] * f
        ty -= R[b + ROT_X] * f
        tz -= R[b + ROT_SPIN] * eff * kq * m2
    return T, tx, ty, tz


S12 = "UniTuple(float64, 12)"


@kernel(S12 + "(float64[:], " + S12 + ", UniTuple(float64, 4), UniTuple(float64, 3))")
def body_derivative(R, s, f, d):
    """The rigid body's right-hand side: f = (thrust, tau_x, tau_y, tau_z) in the body frame,
    d the disturbance force (world frame); the attitude by Euler's equations with the full J."""
    phi, theta, psi = s[6], s[7], s[8]
    dphi, dth, dpsi = s[9], s[10], s[11]
    cphi, sphi = math.cos(phi), math.sin(phi)
    cth, sth = math.cos(theta), math.sin(theta)
    cpsi, spsi = math.cos(psi), math.sin(psi)
    m = R[R_MASS]
    a = f[0] / m
    # body rates from Euler rates (Z-Y-X): w = W(eta) eta'
    p = dphi - sth * dpsi
    q = cphi * dth + sphi * cth * dpsi
    r = -sphi * dth + cphi * cth * dpsi
    j, ji = R_J, R_JI
    hx = R[j] * p + R[j + 1] * q + R[j + 2] * r
    hy = R[j + 3] * p + R[j + 4] * q + R[j + 5] * r
    hz = R[j + 6] * p + R[j + 7] * q + R[j + 8] * r
    # tau - w x (J w)
    mx = f[1] - (q * hz - r * hy)
    my = f[2] - (r * hx - p * hz)
    mz = f[3] - (p * hy - q * hx)
    wp = R[ji] * mx + R[ji + 1] * my + R[ji + 2] * mz
    wq = R[ji + 3] * mx + R[ji + 4] * my + R[ji + 5] * mz
    wr = R[ji + 6] * mx + R[ji + 7] * my + R[ji + 8] * mz
    # eta'' = W^-1 (w' - W' eta')
    c1 = wp + cth * dth * dpsi
    c2 = wq + sphi * dphi * dth - (cphi * cth * dphi - sphi * sth * dth) * dpsi
    c3 = wr + cphi * dphi * dth + (sphi * cth * dphi + cphi * sth * dth) * dpsi
    tth = sth / cth
    return (
        s[3], s[4], s[5],
        a * (sphi * spsi + cphi * cpsi * sth) + d[0] / m,
        a * (cphi * sth * spsi - cpsi * sphi) + d[1] / m,
        a * cth * cphi - R[R_G] + d[2] / m,
        dphi, dth, dpsi,
        c1 + sphi * tth * c2 + cphi * tth * c3,
        cphi * c2 - sphi * c3,
        (sphi * c2 + cphi * c3) / cth,
    )


@kernel
def _axpy(s, a, k):
    return (s[0] + a * k[0], s[1] + a * k[1], s[2] + a * k[2], s[3] + a * k[3], s[4] + a * k[4],
            s[5] + a * k[5], s[6] + a * k[6], s[7] + a * k[7], s[8] + a * k[8], s[9] + a * k[9],
            s[10] + a * k[10], s[11] + a * k[11])


@kernel(S12 + "(float64[:], " + S12 + ", UniTuple(float64, 4), UniTuple(float64, 3), float64)")
def body_rk4(R, s, f, d, h):
    """One classical Runge-Kutta step of the rigid body with f and d held."""
    k1 = body_derivative(R, s, f, d)
    h2 = 0.5 * h
    k2 = body_derivative(R, _axpy(s, h2, k1), f, d)
    k3 = body_derivative(R, _axpy(s, h2, k2), f, d)
    k4 = body_derivative(R, _axpy(s, h, k3), f, d)
    h6 = h / 6.0
    return _axpy(s, h6, (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0], k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1],
                         k1[2] + 2.0 * k2[2] + 2.0 * k3[2] + k4[2], k1[3] + 2.0 * k2[3] + 2.0 * k3[3] + k4[3],
                         k1[4] + 2.0 * k2[4] + 2.0 * k3[4] + k4[4], k1[5] + 2.0 * k2[5] + 2.0 * k3[5] + k4[5],
                         k1[6] + 2.0 * k2[6] + 2.0 * k3[6] + k4[6], k1[7] + 2.0 * k2[7] + 2.0 * k3[7] + k4[7],
                         k1[8] + 2.0 * k2[8] + 2.0 * k3[8] + k4[8], k1[9] + 2.0 * k2[9] + 2.0 * k3[9] + k4[9],
                         k1[10] + 2.0 * k2[10] + 2.0 * k3[10] + k4[10],
                         k1[11] + 2.0 * k2[11] + 2.0 * k3[11] + k4[11]))


@kernel("Tuple((" + S12 + ", boolean, UniTuple(float64, 4)))(float64[:], float64[:], " + S12
        + ", boolean, float64[:], boolean, float64, UniTuple(float64, 3), float64)")
def rotor_airframe_step(R, W, s, landed, cmd, armed, tf, d, h):
    """One step of the rotor-level vehicle with the ground contact of sitl/dynamics.py's Airframe
    (resting while landed until the vertical force exceeds the weight; a touch-down stops it):
    (state, landed, the mean (thrust, tau_x, tau_y, tau_z) the rotors produced)."""
    f = rotor_forces(R, W, cmd, armed, tf, h)
    if landed:
        lift = f[0] * math.cos(s[6]) * math.cos(s[7]) + d[2]
        if lift <= R[R_MASS] * R[R_G]:
            return s, True, f
    s = body_rk4(R, s, f, d, h)
    if s[2] < 0.0 and s[5] < 0.0:
        return (s[0], s[1], 0.0, 0.0, 0.0, 0.0, s[6], s[7], s[8], 0.0, 0.0, 0.0), True, f
    return s, False, f
