"""The FC's state estimate from its sensors (HIL_SENSOR, HIL_GPS): what the laws will fly on when
the vehicle has sensors instead of the simulator's true state. Pure (numpy); PX4's frames
(NED world, FRD body).

Attitude: a complementary filter on the rotation group (Mahony's explicit filter): the gyro
integrated, corrected towards the accelerometer's gravity direction (trusted only while the
measured specific force is within ACC_TRUST of g) and the magnetometer's heading (its component
in the horizontal plane only, so it never tilts the estimate), with a gyro bias estimated by the
correction's integral:
    q' = q (x) (w_m - b + k_p e) / 2,   b' = -k_i e,   e = sum of measured x predicted directions.

Position and velocity: per NED axis a constant-acceleration-input Kalman filter, driven by the
accelerometer rotated to NED (gravity removed), corrected by GPS position and velocity and by the
barometer's height (with its offset). The GPS fix describes the vehicle `latency` seconds ago:
the filter keeps its recent predictions and compares the fix with the prediction of the fix's
time (delay compensation: the correction found there is applied now, exact for this linear
filter's mean, as PX4's EKF2 fuses on a delayed horizon).

Innovation checks: a measurement whose innovation exceeds GATE standard deviations of its
innovation's covariance is rejected and counted; a sensor whose last REJECT_LIMIT measurements
were all rejected, or that has been silent for TIMEOUT, is unhealthy (`health()`).
"""
from __future__ import annotations

import collections
import math
from dataclasses import dataclass

import numpy as np

G = 9.81
ACC_TRUST = 0.15          # accelerometer used for attitude while | |f| - g | < 0.15 g
GATE = 5.0                # innovation gate, standard deviations (PX4's EKF2 default for GPS: 5)
REJECT_LIMIT = 10
TIMEOUT = {"gps": 1.0, "baro": 0.5, "mag": 0.5, "imu": 0.1}


def quat_mul(a, b):
    w1, x1, y1, z1 = a
    w2, x2, y2, z2 = b
    return np.array([w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2, w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                     w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2, w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2])


def quat_to_dcm(q):
    """Body FRD -> NED rotation matrix of the unit quaternion q (w, x, y, z)."""
    w, x, y, z = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


def quat_to_euler(q):
    """(roll, pitch, yaw) of q, Z-Y-X, rad."""
    w, x, y, z = q
    roll = math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2 * (w * y - z * x))))
    yaw = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return roll, pitch, yaw


def euler_to_quat(roll, pitch, yaw):
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return np.array([cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
                     cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy])


@dataclass(frozen=True)
class EstimatorConfig:
    k_p: float = 1.0              # 1/s, attitude correction gain
    k_i: float = 0.05             # 1/s^2, gyro bias gain
    k_mag: float = 0.5            # 1/s, heading correction gain
    declination_deg: float = 3.0  # the magnetic field's declination (its inclination is not needed)
    acc_noise: float = 0.35       # m/s^2, the acceleration input's noise (process noise)
    gps_pos_noise: float = 0.5    # m, one fix's position error (standard deviation)
    gps_vel_noise: float = 0.3    # m/s
    baro_noise: float = 0.5       # m
    history: float = 0.5          # s of predictions kept for delayed fixes


class Estimator:
    """Feed it `imu(t, acc, gyro)` at the IMU rate, `mag(t, field)`, `baro(t, height)` and
    `gps(t_fix, pos_ned, vel_ned)` as they come; read `attitude()` (quaternion, FRD->NED),
    `euler()`, `position`, `velocity`, `gyro_bias`, `health()`, `innovations`."""

    def __init__(self, cfg: EstimatorConfig | None = None):
        self.cfg = cfg or EstimatorConfig()
        self.q = np.array([1.0, 0.0, 0.0, 0.0])
        self.bias = np.zeros(3)
        self.x = np.zeros((3, 2))                   # per NED axis: position, velocity
        self.P = np.tile(np.diag([100.0, 10.0]), (3, 1, 1))
        self.baro_offset = None                     # the barometer's height at the first fix
        self.hist = collections.deque()             # (t, x copy)
        self.t = None
        self.aligned = False
        self.last = {k: -math.inf for k in TIMEOUT}
        self.rejected = {k: 0 for k in ("gps", "baro", "mag")}
        self.rejected_total = {k: 0 for k in ("gps", "baro", "mag")}
        self.innovations = {}
        self._mag_pending = None

    # ---------------------------------------------------------------- attitude and prediction
    def imu(self, t, acc, gyro):
        acc, gyro = np.asarray(acc, float), np.asarray(gyro, float)
        if self.t is None:
            self.t = t
            self._align(acc)
            self.last["imu"] = t
            return
        dt = t - self.t
        self.t = t
        self.last["imu"] = t
        if not dt > 0:
            return
        e = np.zeros(3)
        R = quat_to_dcm(self.q)
        na = np.linalg.norm(acc)
        if abs(na - G) < ACC_TRUST * G:
            down_meas = -acc / na                       # gravity's direction, body frame
            down_est = R.T @ np.array([0.0, 0.0, 1.0])
            e += np.cross(down_meas, down_est) * self.cfg.k_p
        if self._mag_pending is not None:
            e += self._heading_error(R, self._mag_pending) * self.cfg.k_mag
            self._mag_pending = None
        self.bias -= self.cfg.k_i * e * dt
        w = gyro - self.bias + e
        ang = np.linalg.norm(w) * dt
        if ang > 0:
            axis = w / np.linalg.norm(w)
            dq = np.concatenate([[math.cos(ang / 2)], axis * math.sin(ang / 2)])
            self.q = quat_mul(self.q, dq)
            self.q /= np.linalg.norm(self.q)
        # position / velocity prediction with the acceleration in NED
        a_ned = quat_to_dcm(self.q) @ acc + np.array([0.0, 0.0, G])
        F = np.array([[1.0, dt], [0.0, 1.0]])
        Q = self.cfg.acc_noise ** 2 * np.array([[dt ** 4 / 4, dt ** 3 / 2], [dt ** 3 / 2, dt ** 2]])
        for i in range(3):
            self.x[i] = F @ self.x[i] + np.array([0.5 * dt * dt, dt]) * a_ned[i]
            self.P[i] = F @ self.P[i] @ F.T + Q
        self.hist.append((t, self.x.copy()))
        while self.hist and self.hist[0][0] < t - self.cfg.history:
            self.hist.popleft()

    def _align(self, acc):
        """Roll and pitch from the first accelerometer sample (at rest), yaw 0 until the compass."""
        f = -acc / np.linalg.norm(acc)               # down in body axes
        roll = math.atan2(f[1], f[2])
        pitch = math.atan2(-f[0], math.hypot(f[1], f[2]))
        self.q = euler_to_quat(roll, pitch, 0.0)

    def _heading_error(self, R, field):
        """The yaw part of the correction: measured and predicted north, horizontal only."""
        b_ned = R @ field
        h = np.array([b_ned[0], b_ned[1], 0.0])
        if np.linalg.norm(h) < 1e-6:
            return np.zeros(3)
        dec = math.radians(self.cfg.declination_deg)
        meas = h / np.linalg.norm(h)
        ref = np.array([math.cos(dec), math.sin(dec), 0.0])
        err_ned = np.cross(meas, ref)                # about the vertical only
        return R.T @ np.array([0.0, 0.0, err_ned[2]])

    def mag(self, t, field):
        field = np.asarray(field, float)
        self.last["mag"] = t
        if not self.aligned:                         # the first heading: taken at once
            R = quat_to_dcm(self.q)
            b_ned = R @ field
            yaw_err = math.atan2(b_ned[1], b_ned[0]) - math.radians(self.cfg.declination_deg)
            roll, pitch, yaw = quat_to_euler(self.q)
            self.q = euler_to_quat(roll, pitch, yaw - yaw_err)
            self.aligned = True
            return
        self._mag_pending = field

    # ---------------------------------------------------------------- corrections
    def _update(self, kind, i, z, H, r2, x=None, P=None):
        """One scalar Kalman update of axis i with a gate; returns whether it was taken."""
        x = self.x[i] if x is None else x
        P = self.P[i] if P is None else P
        y = z - H @ x
        S = H @ P @ H + r2
        self.innovations.setdefault(kind, {})[i] = (float(y), float(math.sqrt(S)))
        if y * y > GATE * GATE * S:
            return None
        K = P @ H / S
        return K * y, np.outer(K, H) @ P

    def _fuse(self, kind, rows, t_meas):
        """Fuse [(axis, z, H, r2)] measured at t_meas; the correction found against the prediction
        of that time is applied to the present estimate."""
        past = self.x
        for tt, xx in reversed(self.hist):
            if tt <= t_meas + 1e-9:
                past = xx
                break
        taken = True
        for i, z, H, r2 in rows:
            u = self._update(kind, i, z, np.asarray(H, float), r2, x=past[i])
            if u is None:
                taken = False
                continue
            dx, dP = u
            self.x[i] = self.x[i] + dx
            self.P[i] = self.P[i] - dP
            for _, xx in self.hist:              # the kept predictions move with it
                xx[i] += dx
        self.rejected[kind] = 0 if taken else self.rejected[kind] + 1
        self.rejected_total[kind] += 0 if taken else 1
        return taken

    def gps(self, t_fix, pos_ned, vel_ned, t_now=None):
        self.last["gps"] = t_fix if t_now is None else t_now
        c = self.cfg
        rows = []
        for i in range(3):
            rows.append((i, pos_ned[i], (1.0, 0.0), c.gps_pos_noise ** 2))
            rows.append((i, vel_ned[i], (0.0, 1.0), c.gps_vel_noise ** 2))
        return self._fuse("gps", rows, t_fix)

    def baro(self, t, height):
        self.last["baro"] = t
        if self.baro_offset is None:
            self.baro_offset = height + self.x[2, 0]      # height = -down + offset
            return True
        return self._fuse("baro", [(2, -(height - self.baro_offset), (1.0, 0.0), self.cfg.baro_noise ** 2)], t)

    # ---------------------------------------------------------------- outputs
    def attitude(self):
        return self.q.copy()

    def euler(self):
        return quat_to_euler(self.q)

    @property
    def position(self):
        return self.x[:, 0].copy()

    @property
    def velocity(self):
        return self.x[:, 1].copy()

    @property
    def gyro_bias(self):
        return self.bias.copy()

    def health(self, t):
        """{sensor: healthy} at time t: heard within its timeout and not rejecting everything."""
        out = {}
        for k, to in TIMEOUT.items():
            ok = t - self.last[k] <= to
            if k in self.rejected:
                ok = ok and self.rejected[k] < REJECT_LIMIT
            out[k] = ok
        return out
