"""The FC's state estimate from its sensors (HIL_SENSOR, HIL_GPS): what the laws fly on when the
vehicle has sensors instead of the simulator's true state. Kernels on flat arrays (so that the
FC's lockstep step and the in-process runner call the same compiled code); PX4's frames (NED
world, FRD body). fc/estimation.py's `Estimator` wraps them for Python callers and the tests.

Attitude: a complementary filter on the rotation group (Mahony's explicit filter): the gyro
integrated, corrected towards the accelerometer's gravity direction (trusted only while the
measured specific force is within ACC_TRUST of g) and the magnetometer's heading (its component
in the horizontal plane only, so it never tilts the estimate), with a gyro bias estimated by the
correction's integral:
    q' = q (x) (w_m - b + k_p e) / 2,   b' = -k_i e,   e = sum of measured x predicted directions.
On the ground, disarmed and still (the FC says so: E_REST), the gyro's offsets are learnt as its
mean instead (a low-pass of REST_TAU s), as PX4's gyro_calibration does at rest (SENS_IMU_AUTOCAL):
the integral above takes tens of seconds to find a turn-on bias, which a law with an integral
surface (the ISMC) turns into a divergence.

Position and velocity: per NED axis a constant-acceleration-input Kalman filter, driven by the
accelerometer rotated to NED (gravity removed), corrected by GPS position and velocity and by the
barometer's height (with its offset). A GPS fix describes the vehicle some time ago (its
latency): the filter keeps its recent predictions (HISTORY s, a ring) and compares the fix with
the prediction of the fix's time (delay compensation: the correction found there is applied now
and to the kept predictions, exact for this linear filter's mean, as PX4's EKF2 fuses on a
delayed horizon).

The accelerometer gives the attitude's "down" only once the vehicle's own acceleration is taken
out of it: a multirotor's accelerometer points along its thrust, so the direction it is compared
with is gravity less the acceleration that the GPS velocities show (low-passed), as GPS-aided
attitude filters do (ArduPilot's DCM).

Innovation checks: a measurement whose innovation exceeds GATE standard deviations of its
innovation's covariance is rejected and counted; GPS rejected for GPS_RESET_T s in a row resets
position and velocity to it (the estimate, not the receiver, is then what went astray: PX4's
EKF2 resets likewise after EKF2_NOAID_TOUT); a sensor whose last REJECT_LIMIT measurements
were all rejected, or that has been silent for its timeout, is unhealthy (`health`). The test
ratios (innovation^2 / (gate^2 S)) of the last fusion of each kind are kept for
ESTIMATOR_STATUS.
"""
from __future__ import annotations

import math

import numpy as np

from .common.frames import euler_to_quat, quat_to_euler
from .common.jit import kernel

G = 9.81
ACC_TRUST = 0.15          # accelerometer used for attitude while | |f| - g | < 0.15 g
GATE = 5.0                # innovation gate, standard deviations (PX4's EKF2 default for GPS: 5)
REJECT_LIMIT = 10
SENSORS = ("imu", "gps", "baro", "mag")
TIMEOUT = {"imu": 0.1, "gps": 1.0, "baro": 0.5, "mag": 0.5}
HIST = 1024               # predictions kept at most (the ring); HISTORY s of them are used
# kernel-constants
# the configuration EC: gains, declination (rad), noises, the history's length (s), whether GPS
# height is fused (else the barometer alone is the height reference, PX4's EKF2_HGT_REF baro)
C_KP, C_KI, C_KMAG, C_DEC, C_ACC, C_GPSP, C_GPSV, C_BARO, C_HIST, C_GPSZ, C_GCAL, C_TRUTH, C_LEN = range(13)
# the state EX: quaternion, gyro bias, per NED axis (position, velocity), per axis P (2 x 2),
# baro offset (NaN: none yet), last IMU time (NaN: none), aligned, pending magnetometer field and
# its flag, last times of imu/gps/baro/mag, consecutive and total rejections of gps/baro/mag,
# the last test ratios of gps position, gps velocity, baro, the ring's head and count
# the state EX (continued): the world acceleration from GPS velocities (NED, low-passed), the last
# fix's velocity and time, when the GPS's present run of rejections began (NaN: none)
E_Q, E_B, E_X, E_P, E_BOFF, E_T, E_AL, E_MAG, E_MAGSET, E_LAST, E_REJ, E_REJT, E_RATIO, E_HEAD, E_HN = (
    0, 4, 7, 13, 25, 26, 27, 28, 31, 32, 36, 39, 42, 45, 46)
E_AW, E_GV, E_GT, E_GRT, E_RESETS = 47, 50, 53, 54, 55      # E_RESETS: non-finite estimates reset
E_REST = 56               # 1: the vehicle is disarmed (the FC sets it before each sample)
E_LEN = 57
REST_TAU = 1.0            # s, the low-pass of the gyro's offsets at rest
REST_RATE = 0.1           # rad/s: still, when every measured rate less its offset is below
ACC_TAU = 1.0             # s, the low-pass of the GPS-derived acceleration
GPS_RESET_T = 5.0         # s of GPS rejected in a row, then position and velocity reset to it
                          # (PX4's EKF2_NOAID_TOUT: the estimate, not the receiver, has gone astray)
K_GPS, K_BARO, K_MAG = 0, 1, 2          # rejection counters' order
HW = 7                                   # a ring row: t, then position and velocity of each axis


@kernel
def quat_mul(a, b):
    w1, x1, y1, z1 = a
    w2, x2, y2, z2 = b
    return (w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2, w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
            w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2, w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2)


@kernel
def rotate(q, v):
    """R(q) v: body FRD -> NED for the unit quaternion q (w, x, y, z)."""
    w, x, y, z = q
    return ((1 - 2 * (y * y + z * z)) * v[0] + 2 * (x * y - w * z) * v[1] + 2 * (x * z + w * y) * v[2],
            2 * (x * y + w * z) * v[0] + (1 - 2 * (x * x + z * z)) * v[1] + 2 * (y * z - w * x) * v[2],
            2 * (x * z - w * y) * v[0] + 2 * (y * z + w * x) * v[1] + (1 - 2 * (x * x + y * y)) * v[2])


@kernel
def rotate_t(q, v):
    """R(q)^T v: NED -> body."""
    w, x, y, z = q
    return ((1 - 2 * (y * y + z * z)) * v[0] + 2 * (x * y + w * z) * v[1] + 2 * (x * z - w * y) * v[2],
            2 * (x * y - w * z) * v[0] + (1 - 2 * (x * x + z * z)) * v[1] + 2 * (y * z + w * x) * v[2],
            2 * (x * z + w * y) * v[0] + 2 * (y * z - w * x) * v[1] + (1 - 2 * (x * x + y * y)) * v[2])


@kernel
def cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


@kernel
def _set_q(EX, q):
    n = math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    for i in range(4):
        EX[E_Q + i] = q[i] / n


@kernel
def _q(EX):
    return (EX[E_Q], EX[E_Q + 1], EX[E_Q + 2], EX[E_Q + 3])


@kernel
def est_reset(EX, H):
    """The estimator before its first sample: level, at the origin, wide uncertainty."""
    for i in range(E_LEN):
        EX[i] = 0.0
    EX[E_Q] = 1.0
    for i in range(3):
        EX[E_P + 4 * i] = 100.0
        EX[E_P + 4 * i + 3] = 10.0
        EX[E_LAST + i] = -math.inf
    EX[E_LAST + 3] = -math.inf
    EX[E_BOFF] = math.nan
    EX[E_T] = math.nan
    EX[E_GT] = math.nan
    EX[E_GRT] = math.nan
    for i in range(len(H)):
        H[i, 0] = -math.inf


@kernel
def _heading_error(EC, q, f):
    """The yaw part of the correction (body frame): measured and predicted north, horizontal only."""
    b = rotate(q, f)
    hn = math.hypot(b[0], b[1])
    if hn < 1e-6:
        return 0.0, 0.0, 0.0
    ez = (b[0] / hn) * math.sin(EC[C_DEC]) - (b[1] / hn) * math.cos(EC[C_DEC])
    return rotate_t(q, (0.0, 0.0, ez))


@kernel
def est_imu(EC, EX, H, t, acc, gyro):
    """One IMU sample (specific force m/s^2 and rates rad/s, body FRD) at time t: the attitude
    corrected and integrated, position and velocity predicted, the prediction kept."""
    if EX[E_T] != EX[E_T]:              # the first sample: roll and pitch from gravity, yaw 0
        na = math.sqrt(acc[0] * acc[0] + acc[1] * acc[1] + acc[2] * acc[2])
        if not na > 0.0:
            return
        f = (-acc[0] / na, -acc[1] / na, -acc[2] / na)
        _set_q(EX, euler_to_quat(math.atan2(f[1], f[2]), math.atan2(-f[0], math.hypot(f[1], f[2])), 0.0))
        EX[E_T] = t
        EX[E_LAST] = t
        return
    dt = t - EX[E_T]
    EX[E_T] = t
    EX[E_LAST] = t
    if not dt > 0.0:
        return
    q = _q(EX)
    e0, e1, e2 = 0.0, 0.0, 0.0
    na = math.sqrt(acc[0] * acc[0] + acc[1] * acc[1] + acc[2] * acc[2])
    # the specific force expected in the world: gravity less the vehicle's own acceleration
    # (from GPS velocities: a multirotor's accelerometer points along its thrust, not gravity)
    gw = (-EX[E_AW], -EX[E_AW + 1], G - EX[E_AW + 2])
    ng = math.sqrt(gw[0] * gw[0] + gw[1] * gw[1] + gw[2] * gw[2])
    if na > 0.0 and abs(na - ng) < ACC_TRUST * G:
        dm = (-acc[0] / na, -acc[1] / na, -acc[2] / na)          # the measured "down", body
        de = rotate_t(q, (gw[0] / ng, gw[1] / ng, gw[2] / ng))
        c = cross(dm, de)
        e0, e1, e2 = c[0] * EC[C_KP], c[1] * EC[C_KP], c[2] * EC[C_KP]
    if EX[E_MAGSET] != 0.0:
        h = _heading_error(EC, q, (EX[E_MAG], EX[E_MAG + 1], EX[E_MAG + 2]))
        e0, e1, e2 = e0 + h[0] * EC[C_KMAG], e1 + h[1] * EC[C_KMAG], e2 + h[2] * EC[C_KMAG]
        EX[E_MAGSET] = 0.0
    if (EX[E_REST] != 0.0 and EC[C_GCAL] != 0.0 and abs(gyro[0] - EX[E_B]) < REST_RATE
            and abs(gyro[1] - EX[E_B + 1]) < REST_RATE and abs(gyro[2] - EX[E_B + 2]) < REST_RATE):
        k = min(dt / REST_TAU, 1.0)     # disarmed and still: the offsets are the gyro's mean
        for i in range(3):
            EX[E_B + i] += (gyro[i] - EX[E_B + i]) * k
    else:
        EX[E_B] -= EC[C_KI] * e0 * dt
        EX[E_B + 1] -= EC[C_KI] * e1 * dt
        EX[E_B + 2] -= EC[C_KI] * e2 * dt
    w = (gyro[0] - EX[E_B] + e0, gyro[1] - EX[E_B + 1] + e1, gyro[2] - EX[E_B + 2] + e2)
    nw = math.sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2])
    ang = nw * dt
    if ang > 0.0:
        s = math.sin(ang / 2) / nw
        q = quat_mul(q, (math.cos(ang / 2), w[0] * s, w[1] * s, w[2] * s))
        _set_q(EX, q)
        q = _q(EX)
    a = rotate(q, acc)
    qa = EC[C_ACC] * EC[C_ACC]
    q11, q12, q22 = qa * dt ** 4 / 4, qa * dt ** 3 / 2, qa * dt * dt
    head = (int(EX[E_HEAD]) + 1) % len(H)
    H[head, 0] = t
    for i in range(3):
        ai = a[i] + (G if i == 2 else 0.0)
        x, v = EX[E_X + 2 * i], EX[E_X + 2 * i + 1]
        EX[E_X + 2 * i] = x + dt * v + 0.5 * dt * dt * ai
        EX[E_X + 2 * i + 1] = v + dt * ai
        b = E_P + 4 * i
        p11, p12, p21, p22 = EX[b], EX[b + 1], EX[b + 2], EX[b + 3]
        # F P F^T + Q with F = [[1, dt], [0, 1]]
        n11 = p11 + dt * (p21 + p12) + dt * dt * p22 + q11
        n12 = p12 + dt * p22 + q12
        n21 = p21 + dt * p22 + q12
        n22 = p22 + q22
        EX[b], EX[b + 1], EX[b + 2], EX[b + 3] = n11, n12, n21, n22
        H[head, 1 + 2 * i] = EX[E_X + 2 * i]
        H[head, 2 + 2 * i] = EX[E_X + 2 * i + 1]
    EX[E_HEAD] = head
    EX[E_HN] = min(EX[E_HN] + 1.0, float(len(H)))


@kernel
def est_mag(EC, EX, t, field):
    """A magnetometer sample (body FRD, any unit): the first gives the heading at once, the
    others correct it at the next IMU sample."""
    EX[E_LAST + 3] = t
    if EX[E_AL] == 0.0:
        q = _q(EX)
        b = rotate(q, field)
        yaw_err = math.atan2(b[1], b[0]) - EC[C_DEC]
        r, p, y = quat_to_euler(q)
        _set_q(EX, euler_to_quat(r, p, y - yaw_err))
        EX[E_AL] = 1.0
        return
    EX[E_MAG], EX[E_MAG + 1], EX[E_MAG + 2] = field[0], field[1], field[2]
    EX[E_MAGSET] = 1.0


@kernel
def _past(EC, EX, H, t_meas):
    """The ring row of the latest kept prediction at or before t_meas (-1: the present; kept
    predictions older than the history's length are not used)."""
    n = int(EX[E_HN])
    head = int(EX[E_HEAD])
    oldest = EX[E_T] - EC[C_HIST]
    for j in range(n):
        r = (head - j) % len(H)
        tt = H[r, 0]
        if tt < oldest:
            return -1
        if tt <= t_meas + 1e-9:
            return r
    return -1


@kernel
def _fuse(EC, EX, H, kind, axis, z, hv, r2, row, ratio_slot):
    """One scalar Kalman update of axis with H = (1, 0) (hv 0, position) or (0, 1) (hv 1,
    velocity), measured at the prediction of ring row `row` (-1: now); gated. The correction is
    applied now and to every kept prediction. Returns whether it was taken."""
    xi = E_X + 2 * axis + hv
    zp = EX[xi] if row < 0 else H[row, 1 + 2 * axis + hv]
    b = E_P + 4 * axis
    p11, p12, p21, p22 = EX[b], EX[b + 1], EX[b + 2], EX[b + 3]
    y = z - zp
    S = (p11 if hv == 0 else p22) + r2
    EX[E_RATIO + ratio_slot] = max(EX[E_RATIO + ratio_slot], y * y / (GATE * GATE * S))
    if y * y > GATE * GATE * S:
        return False
    if hv == 0:
        k0, k1 = p11 / S, p21 / S
        # P - K H P, H P = first row of P
        EX[b], EX[b + 1], EX[b + 2], EX[b + 3] = p11 - k0 * p11, p12 - k0 * p12, p21 - k1 * p11, p22 - k1 * p12
    else:
        k0, k1 = p12 / S, p22 / S
        EX[b], EX[b + 1], EX[b + 2], EX[b + 3] = p11 - k0 * p21, p12 - k0 * p22, p21 - k1 * p21, p22 - k1 * p22
    d0, d1 = k0 * y, k1 * y
    EX[E_X + 2 * axis] += d0
    EX[E_X + 2 * axis + 1] += d1
    n = int(EX[E_HN])
    head = int(EX[E_HEAD])
    for j in range(n):
        r = (head - j) % len(H)
        H[r, 1 + 2 * axis] += d0
        H[r, 2 + 2 * axis] += d1
    return True


@kernel
def _counted(EX, k, taken):
    if taken:
        EX[E_REJ + k] = 0.0
    else:
        EX[E_REJ + k] += 1.0
        EX[E_REJT + k] += 1.0


@kernel
def est_gps(EC, EX, H, t_fix, t_now, pos, vel, eph):
    """A GPS fix of the vehicle at t_fix (NED position m, NED velocity m/s), received at t_now,
    with the receiver's horizontal accuracy eph (m; 0: unknown): fused against the prediction of
    its time, its position's error taken as the larger of EST_GPS_P_NOISE and eph (as PX4's EKF2
    does). Returns whether all of it was taken."""
    EX[E_LAST + 1] = t_now
    if EX[E_GT] == EX[E_GT] and t_fix > EX[E_GT]:      # the acceleration between fixes, low-passed
        dt = t_fix - EX[E_GT]
        k = dt / (ACC_TAU + dt)
        for i in range(3):
            EX[E_AW + i] += k * ((vel[i] - EX[E_GV + i]) / dt - EX[E_AW + i])
    EX[E_GT] = t_fix
    for i in range(3):
        EX[E_GV + i] = vel[i]
    row = _past(EC, EX, H, t_fix)
    EX[E_RATIO] = 0.0
    EX[E_RATIO + 1] = 0.0
    taken = True
    horizontal = True
    rp = max(EC[C_GPSP], eph) ** 2
    rv = EC[C_GPSV] * EC[C_GPSV]
    for i in range(3):
        if (i < 2 or EC[C_GPSZ] != 0.0) and not _fuse(EC, EX, H, 0, i, pos[i], 0, rp, row, 0):
            taken = False
            horizontal = horizontal and i == 2
        if not _fuse(EC, EX, H, 0, i, vel[i], 1, rv, row, 1):
            taken = False
            horizontal = horizontal and i == 2
    _counted(EX, K_GPS, taken)
    if horizontal:
        EX[E_GRT] = math.nan
    elif EX[E_GRT] != EX[E_GRT]:
        EX[E_GRT] = t_now
    elif t_now - EX[E_GRT] >= GPS_RESET_T:        # rejected for long: the estimate is what is wrong
        for i in range(2):                        # (horizontally: the height has the barometer)
            EX[E_X + 2 * i] = pos[i]
            EX[E_X + 2 * i + 1] = vel[i]
            b = E_P + 4 * i
            EX[b], EX[b + 1], EX[b + 2], EX[b + 3] = EC[C_GPSP] ** 2, 0.0, 0.0, EC[C_GPSV] ** 2
        EX[E_HN] = 0.0                            # the kept predictions describe the old estimate
        EX[E_GRT] = math.nan
        EX[E_REJ + K_GPS] = 0.0
    return taken


@kernel
def est_baro(EC, EX, H, t, height):
    """A barometric height (m, up) at t: its offset from the first, then fused as -down."""
    EX[E_LAST + 2] = t
    if EX[E_BOFF] != EX[E_BOFF]:
        EX[E_BOFF] = height + EX[E_X + 4]           # height = -down + offset
        return True
    EX[E_RATIO + 2] = 0.0
    taken = _fuse(EC, EX, H, 1, 2, -(height - EX[E_BOFF]), 0, EC[C_BARO] * EC[C_BARO], -1, 2)
    _counted(EX, K_BARO, taken)
    return taken


@kernel
def est_finite(EX):
    """Whether the estimate and its covariances are finite and the estimate within what a state
    of the HIL link may be (|position| <= 1e6 m, |velocity| <= 1e4 m/s: ODOMETRY's limits);
    if not (finite but absurd inputs can take it there), the caller starts it afresh."""
    for i in range(E_Q, E_P + 12):
        if not np.isfinite(EX[i]):
            return False
    for i in range(3):
        if abs(EX[E_X + 2 * i]) > 1e6 or abs(EX[E_X + 2 * i + 1]) > 1e4:
            return False
    return True


@kernel
def est_health(EX, t):
    """Bits of the healthy sensors at t (1 imu, 2 gps, 4 baro, 8 mag): heard within their
    timeouts (0.1, 1, 0.5, 0.5 s) and not rejecting their last REJECT_LIMIT measurements."""
    bits = 0
    if t - EX[E_LAST] <= 0.1:
        bits |= 1
    if t - EX[E_LAST + 1] <= 1.0 and EX[E_REJ + K_GPS] < REJECT_LIMIT:
        bits |= 2
    if t - EX[E_LAST + 2] <= 0.5 and EX[E_REJ + K_BARO] < REJECT_LIMIT:
        bits |= 4
    if t - EX[E_LAST + 3] <= 0.5:
        bits |= 8
    return bits
