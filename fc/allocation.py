"""Control allocation: the laws' (thrust, torques) to normalised motor commands, as PX4 does it.

The five laws stay as they are: each gives a thrust u_z (N) and three torques. On the paper's
vehicle those torques are generalised torques on the Euler angles, eta'' = tau / J (eq. 3). A
rotor-level vehicle needs body torques, so the FC asks for the Euler-angle acceleration the law
meant, eta''_d = q tau (q = 1/J of the paper's model: the normalised gains of Table 2 apply to
any inertia), and turns it into the body torque of the vehicle's own inertia J_b (Euler's
equations, exact):
    w = W(eta) eta',   tau_b = J_b (W eta''_d + W' eta') + w x J_b w.

Then the allocation: per-rotor thrusts f from the airframe's effectiveness B (4 x N: thrust,
tau_x, tau_y, tau_z per newton of each rotor, the geometry the vehicle declares; PX4's CA_ROTOR*)
by its pseudo-inverse P, with the saturation strategy of PX4's default ("normal") mode:
1. roll and pitch are allocated with the thrust; if a rotor then asks for more than it has, the
   thrust is lowered (never raised: no "air mode") until it fits, by the gain that centres the
   most saturated rotors (the two-pass gain k1 + k2 / 2 of PX4's sequential desaturation);
2. if the roll / pitch demand alone does not fit, it is scaled down until it does;
3. yaw is added and scaled down to fit in what is left;
4. what still lies outside [f_idle, f_max] is clipped.
So roll and pitch keep priority over yaw, and yaw over thrust. A thrust f becomes the motor's
command through the vehicle's motor model: w = sqrt(f / k_T), u = (w - w_idle) / (w_max - w_idle),
clipped to 0..1: PX4's actuator output, as HIL_ACTUATOR_CONTROLS carries it. Or, for a vehicle
whose motors are described by PX4's thrust model (MOT_MODEL 1: jMAVSim's, a thrust linear in the
command), f / f_max = c u^2 + (1 - c) u with c = THR_MDL_FAC, inverted, no idle thrust.
"""
from __future__ import annotations

import math

import numpy as np

from fc.common.jit import kernel

MAX_ROTORS = 8
# the allocation's array: n, k_T, w_idle, w_max, J_b (3x3), the laws' J (q = 1/J of each angle),
# then P (N x 4, row-major)
# kernel-constants
A_N, A_KT, A_WIDLE, A_WMAX, A_J, A_JQ, A_P = 0, 1, 2, 3, 4, 13, 16
A_TMF = A_P + 4 * MAX_ROTORS    # PX4's thrust model factor, or -1: the rotor-speed model
A_LEN = A_TMF + 1


def allocation_params(B, k_t: float, w_idle: float, w_max: float, inertia, jq=(1.0, 1.0, 1.0),
                      thrust_model: float = -1.0) -> np.ndarray:
    """The array the kernels read, from the effectiveness B (4 x N), the motor model, the body's
    inertia and the J of the laws' model of each angle (the FC's VEH_J_*); thrust_model >= 0:
    PX4's thrust model with that factor (full thrust k_t w_max^2) instead of the rotor speeds."""
    B = np.asarray(B, dtype=float)
    n = B.shape[1]
    if B.shape[0] != 4 or not 3 <= n <= MAX_ROTORS:
        raise ValueError(f"effectiveness must be 4 x N with 3 <= N <= {MAX_ROTORS}, got {B.shape}")
    A = np.zeros(A_LEN)
    A[A_N], A[A_KT], A[A_WIDLE], A[A_WMAX] = n, k_t, w_idle, w_max
    A[A_J:A_J + 9] = np.asarray(inertia, dtype=float).reshape(9)
    A[A_JQ:A_JQ + 3] = jq
    A[A_P:A_P + 4 * n] = np.linalg.pinv(B).reshape(-1)
    A[A_TMF] = thrust_model
    return A


@kernel("UniTuple(float64, 3)(UniTuple(float64, 6), UniTuple(float64, 3), float64[:])")
def body_torque(eta, acc, A):
    """The body torque that gives the Euler-angle accelerations acc at the attitude and Euler
    rates eta = (phi, theta, psi, phi', theta', psi'), with the inertia of A."""
    phi, theta = eta[0], eta[1]
    dphi, dth, dpsi = eta[3], eta[4], eta[5]
    cphi, sphi = math.cos(phi), math.sin(phi)
    cth, sth = math.cos(theta), math.sin(theta)
    p = dphi - sth * dpsi
    q = cphi * dth + sphi * cth * dpsi
    r = -sphi * dth + cphi * cth * dpsi
    # w' = W acc + W' eta'
    wp = acc[0] - sth * acc[2] - cth * dth * dpsi
    wq = (cphi * acc[1] + sphi * cth * acc[2] - sphi * dphi * dth
          + (cphi * cth * dphi - sphi * sth * dth) * dpsi)
    wr = (-sphi * acc[1] + cphi * cth * acc[2] - cphi * dphi * dth
          - (sphi * cth * dphi + cphi * sth * dth) * dpsi)
    j = A_J
    hx = A[j] * p + A[j + 1] * q + A[j + 2] * r
    hy = A[j + 3] * p + A[j + 4] * q + A[j + 5] * r
    hz = A[j + 6] * p + A[j + 7] * q + A[j + 8] * r
    tx = A[j] * wp + A[j + 1] * wq + A[j + 2] * wr + (q * hz - r * hy)
    ty = A[j + 3] * wp + A[j + 4] * wq + A[j + 5] * wr + (r * hx - p * hz)
    tz = A[j + 6] * wp + A[j + 7] * wq + A[j + 8] * wr + (p * hy - q * hx)
    return tx, ty, tz


@kernel("float64(float64[:], float64[:], int64, float64, float64)")
def desaturation_gain(f, df, n, lo, hi):
    """The gain k for which f + k df brings the most saturated output back to [lo, hi]
    (0 if none is outside; outputs that df does not move are left out)."""
    k_min = 0.0
    k_max = 0.0
    for i in range(n):
        if abs(df[i]) < 1e-12:
            continue
        k = 0.0
        if f[i] < lo:
            k = (lo - f[i]) / df[i]
        elif f[i] > hi:
            k = (hi - f[i]) / df[i]
        else:
            continue
        if k < k_min:
            k_min = k
        if k > k_max:
            k_max = k
    return k_min + k_max


@kernel("float64(float64[:], float64[:], int64, float64, float64, float64, float64)")
def minimise_saturation(f, df, n, lo, hi, k_lo, k_hi):
    """Move f along df by the gain (limited to [k_lo, k_hi]) that centres the saturation between
    the most saturated outputs (PX4's two passes: k1, then k2 on the result, k1 + k2 / 2); f is
    changed in place; returns the gain."""
    k1 = desaturation_gain(f, df, n, lo, hi)
    if k1 < k_lo:
        k1 = k_lo
    elif k1 > k_hi:
        k1 = k_hi
    for i in range(n):
        f[i] += k1 * df[i]
    k2 = 0.5 * desaturation_gain(f, df, n, lo, hi)
    if k1 + k2 < k_lo:
        k2 = k_lo - k1
    elif k1 + k2 > k_hi:
        k2 = k_hi - k1
    for i in range(n):
        f[i] += k2 * df[i]
    return k1 + k2


@kernel("int64(float64[:], UniTuple(float64, 4), float64[:], float64[:], float64[:])")
def allocate(A, v, f, work, out):
    """Rotor thrusts f (N) for v = (thrust, tau_x, tau_y, tau_z), then the normalised commands in
    out; work holds N scratch values. Returns a bit per rotor that was clipped (saturated) at
    its limit after the desaturation, 0 if every rotor is within its range."""
    n = int(A[A_N])
    kt = A[A_KT]
    tmf = A[A_TMF]
    lo = kt * A[A_WIDLE] * A[A_WIDLE] if tmf < 0.0 else 0.0
    hi = kt * A[A_WMAX] * A[A_WMAX]
    P = A_P
    # 1. roll, pitch and thrust; the thrust may be lowered (down to none), never raised
    for i in range(n):
        b = P + 4 * i
        f[i] = A[b] * v[0] + A[b + 1] * v[1] + A[b + 2] * v[2]
        work[i] = A[b] * v[0]
    thrust = v[0] if v[0] > 0.0 else 0.0
    minimise_saturation(f, work, n, lo, hi, -1.0 if thrust > 0.0 else 0.0, 0.0)
    # 2. roll / pitch scaled down if they alone do not fit
    for i in range(n):
        b = P + 4 * i
        work[i] = A[b + 1] * v[1] + A[b + 2] * v[2]
    minimise_saturation(f, work, n, lo, hi, -1.0, 0.0)
    # 3. yaw added, scaled down to fit in what is left
    for i in range(n):
        b = P + 4 * i
        work[i] = A[b + 3] * v[3]
        f[i] += work[i]
    minimise_saturation(f, work, n, lo, hi, -1.0, 0.0)
    # 4. clip, and the motor model: thrust -> speed -> command
    clipped = 0
    span = A[A_WMAX] - A[A_WIDLE]
    for i in range(n):
        x = f[i]
        if not x >= lo:           # NaN included
            if x < lo - 1e-9 * hi:
                clipped |= 1 << i
            x = lo
        elif x > hi:
            if x > hi * (1.0 + 1e-9):
                clipped |= 1 << i
            x = hi
        f[i] = x
        if tmf < 0.0:
            u = (math.sqrt(x / kt) - A[A_WIDLE]) / span
        elif tmf == 0.0:
            u = x / hi
        else:
            u = (math.sqrt((1.0 - tmf) ** 2 + 4.0 * tmf * x / hi) - (1.0 - tmf)) / (2.0 * tmf)
        out[i] = 0.0 if u < 0.0 else (1.0 if u > 1.0 else u)
    return clipped


@kernel("int64(float64[:], UniTuple(float64, 6), UniTuple(float64, 4), float64[:], float64[:])")
def mix(A, eta, u, scratch, out):
    """A law's u = (u_z, tau_phi, tau_theta, tau_psi) at the attitude and Euler rates eta to the
    normalised motor commands in out: the Euler-angle accelerations the law meant (tau / J of
    its model), the body torques that give them, the allocation (scratch: 3 x MAX_ROTORS
    values). Returns allocate's clipped bits."""
    tau = body_torque(eta, (u[1] / A[A_JQ], u[2] / A[A_JQ + 1], u[3] / A[A_JQ + 2]), A)
    return allocate(A, (u[0], tau[0], tau[1], tau[2]), scratch[:MAX_ROTORS],
                    scratch[MAX_ROTORS:2 * MAX_ROTORS], out)
