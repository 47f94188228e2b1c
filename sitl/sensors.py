"""The sensors an autopilot really has, from the simulator's true state: IMU (accelerometer and
gyroscope), magnetometer, barometer and GPS, with noise, bias and rates of their own, in the
units and frames of PX4's simulator messages (HIL_SENSOR, HIL_GPS; body FRD, NED).

Models (those of PX4's Gazebo plugins, whose Iris numbers are the defaults, named in SensorConfig):
- white noise of a density sigma (unit / sqrt(Hz)) sampled at dt: standard deviation sigma / sqrt(dt);
- a bias that is a first-order Gauss-Markov process of correlation time tau driven by a random
  walk of density sigma_b: b <- exp(-dt / tau) b + sigma_b sqrt(tau / 2 (1 - exp(-2 dt / tau))) n,
  plus a turn-on bias drawn once (accelerometer, gyroscope);
- the accelerometer measures the specific force R^T (a - g) in the body frame (at rest and
  level: z = -g in FRD), the gyroscope the body rates, the magnetometer the earth's field (a
  constant vector, given by its strength, declination and inclination) in the body frame, the
  barometer the ISA pressure at the altitude above the home's, the GPS the position with a
  Gauss-Markov bias and white noise, and the velocity with white noise, at its own rate and
  latency.

Kernels on flat arrays (SP constants, SX state, GQ the fixes in flight; the unit draws passed
in), so that the simulator's step and the in-process runner share them; `Sensors` wraps them
for Python callers. Nothing here talks to a socket.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from fc.common.geo import ned_to_global
from fc.common.jit import kernel
from fc.common.sensorcodec import ACC_BITS, BARO_BITS, GYRO_BITS, MAG_BITS  # noqa: F401 (fields_updated bits)
P0_HPA, T0_C = 1013.25, 15.0                         # ISA sea level


@dataclass(frozen=True)
class SensorConfig:
    """Defaults: the Iris of PX4-SITL_gazebo-classic (models/iris/iris.sdf.jinja: its IMU,
    magnetometer, barometer and GPS plugins); the magnetic field roughly that of PX4's default
    home (Zurich) by the world magnetic model."""
    imu_rate: float = 250.0                # Hz (PX4's Gazebo bridge sends HIL_SENSOR at the IMU rate)
    gyro_noise_density: float = 0.00018665     # rad/s / sqrt(Hz)
    gyro_random_walk: float = 3.8785e-05       # rad/s^2 / sqrt(Hz)
    gyro_bias_correlation_time: float = 1000.0  # s
    gyro_turn_on_bias_sigma: float = 0.0087    # rad/s
    accel_noise_density: float = 0.00186       # m/s^2 / sqrt(Hz)
    accel_random_walk: float = 0.006           # m/s^3 / sqrt(Hz)
    accel_bias_correlation_time: float = 300.0  # s
    accel_turn_on_bias_sigma: float = 0.196    # m/s^2
    mag_rate: float = 100.0                    # Hz
    mag_noise_density: float = 0.0004          # gauss / sqrt(Hz)
    mag_random_walk: float = 6.4e-06           # gauss / s / sqrt(Hz)
    mag_bias_correlation_time: float = 600.0   # s
    mag_strength: float = 0.48                 # gauss
    mag_declination_deg: float = 3.0
    mag_inclination_deg: float = 63.0
    baro_rate: float = 50.0                    # Hz
    baro_noise: float = 0.1                    # m of altitude, white (the plugin's default)
    baro_drift: float = 0.0                    # Pa/s (baroDriftPaPerSec)
    gps_rate: float = 5.0                      # Hz
    gps_latency: float = 0.11                  # s
    # GPS errors, per fix (not the Gazebo plugin's numbers: it scales them by its step, which
    # leaves centimetres): a slowly wandering bias of a single-frequency receiver's size
    # (u-blox M8: 2.5 m CEP horizontal), white noise, and velocity noise
    gps_xy_bias_sigma: float = 1.5             # m, stationary standard deviation of the bias
    gps_z_bias_sigma: float = 3.0
    gps_bias_correlation_time: float = 60.0    # s
    gps_xy_sigma: float = 0.3                  # m, white, per fix
    gps_z_sigma: float = 0.6
    gps_vxy_sigma: float = 0.1                 # m/s, per fix
    gps_vz_sigma: float = 0.15

    @classmethod
    def from_dict(cls, d: dict | None, where: str = "sensors") -> "SensorConfig":
        d = dict(d or {})
        names = [f.name for f in fields(cls)]
        unknown = sorted(set(d) - set(names))
        if unknown:
            raise ValueError(f"{where}: unknown key(s) {unknown}")
        out = {}
        for k, v in d.items():
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ValueError(f"{where}.{k}: {v!r} is not a finite number")
            v = float(v)
            if k.endswith(("_rate", "_time")) and not v > 0:
                raise ValueError(f"{where}.{k}: must be > 0, got {v:g}")
            if not k.startswith("mag_declination") and v < 0:
                raise ValueError(f"{where}.{k}: must be >= 0 (a noise, a time, a rate), got {v:g}")
            out[k] = v
        return cls(**out)


# kernel-constants
# the sensors' constants SP: sample intervals (imu, mag, baro, gps), the gyroscope's, the
# accelerometer's and the magnetometer's noise density, random walk and correlation time, the
# earth's field (NED, gauss), baro noise and drift, GPS latency, bias sigmas (x, y, z), bias time,
# white sigmas (x, y, z), velocity sigmas (x, y, z), home (lat, lon, alt), g
S_DT, S_GYRO, S_ACC, S_MAG, S_FIELD, S_BARO, S_BDRIFT, S_LAT, S_GB, S_GTAU, S_GW, S_GV, S_HOME, S_G = (
    0, 4, 7, 10, 13, 16, 17, 18, 19, 22, 23, 26, 29, 32)
S_LEN = 33
# the sensors' state SX: accelerometer, gyroscope and magnetometer biases, the GPS error, the
# next sample times (imu, mag, baro, gps), the pending fixes' ring head and count
X_AB, X_GB, X_MB, X_GE, X_NEXT, X_QH, X_QN = 0, 3, 6, 9, 12, 16, 17
X_LEN = 18
QN = 16                     # fixes in flight at most (the latency over the fix interval, with room)
QW = 8                      # a pending fix: time due, time taken, lat, lon, alt, v north, east, down
HOME = (47.397742, 8.545594, 488.0)   # deg, deg, m AMSL: where the simulated vehicle stands (its world origin)
N_DRAWS = 28                # unit draws an IMU sample may use: imu 12, mag 6, baro 1, gps 9
IMU, MAG, BARO, GPS = 0, 1, 2, 3


@kernel
def _gauss_markov(b, sigma_b, tau, dt, n):
    phi = math.exp(-dt / tau)
    return phi * b + sigma_b * math.sqrt(tau / 2.0 * (1.0 - phi * phi)) * n


@kernel
def sens_due(SP, SX, which, t):
    """Whether the sensor's next sample falls at or before t (and, if so, its next is scheduled;
    never more than one sample behind)."""
    if t + 1e-9 < SX[X_NEXT + which]:
        return False
    dt = SP[S_DT + which]
    SX[X_NEXT + which] += dt
    if SX[X_NEXT + which] <= t:
        SX[X_NEXT + which] = t + dt
    return True


@kernel
def _to_frd_body(s, v):
    """A world vector (paper frame, z up) in the body frame, FRD."""
    cf, sf, ct, st, cp, sp = (math.cos(s[6]), math.sin(s[6]), math.cos(s[7]), math.sin(s[7]),
                              math.cos(s[8]), math.sin(s[8]))
    # R^T v with R the paper's body (FLU) -> world, Z-Y-X
    bx = cp * ct * v[0] + sp * ct * v[1] - st * v[2]
    by = (cp * st * sf - sp * cf) * v[0] + (sp * st * sf + cp * cf) * v[1] + ct * sf * v[2]
    bz = (cp * st * cf + sp * sf) * v[0] + (sp * st * cf - cp * sf) * v[1] + ct * cf * v[2]
    return bx, -by, -bz


@kernel
def sens_imu(SP, SX, n, s, acc_world):
    """(accelerometer m/s^2, gyroscope rad/s), body FRD, for state s (the paper's 12) and the
    world acceleration (z up) at that instant; n: 12 unit draws."""
    dt = SP[S_DT + IMU]
    f = _to_frd_body(s, (acc_world[0], acc_world[1], acc_world[2] + SP[S_G]))
    phi, theta = s[6], s[7]
    dphi, dth, dpsi = s[9], s[10], s[11]
    rates = (dphi - math.sin(theta) * dpsi,
             -(math.cos(phi) * dth + math.sin(phi) * math.cos(theta) * dpsi),
             -(-math.sin(phi) * dth + math.cos(phi) * math.cos(theta) * dpsi))
    wa = SP[S_ACC] / math.sqrt(dt)
    wg = SP[S_GYRO] / math.sqrt(dt)
    for i in range(3):
        SX[X_AB + i] = _gauss_markov(SX[X_AB + i], SP[S_ACC + 1], SP[S_ACC + 2], dt, n[i])
        SX[X_GB + i] = _gauss_markov(SX[X_GB + i], SP[S_GYRO + 1], SP[S_GYRO + 2], dt, n[3 + i])
    acc = (f[0] + SX[X_AB] + wa * n[6], f[1] + SX[X_AB + 1] + wa * n[7], f[2] + SX[X_AB + 2] + wa * n[8])
    gyro = (rates[0] + SX[X_GB] + wg * n[9], rates[1] + SX[X_GB + 1] + wg * n[10],
            rates[2] + SX[X_GB + 2] + wg * n[11])
    return acc, gyro


@kernel
def sens_mag(SP, SX, n, s):
    """The earth's field in body FRD, gauss; n: 6 unit draws."""
    dt = SP[S_DT + MAG]
    # NED -> the paper's world frame: (n, e, d) -> (n, -e, -d) (fc/common/frames.py)
    b = _to_frd_body(s, (SP[S_FIELD], -SP[S_FIELD + 1], -SP[S_FIELD + 2]))
    w = SP[S_MAG] / math.sqrt(dt)
    for i in range(3):
        SX[X_MB + i] = _gauss_markov(SX[X_MB + i], SP[S_MAG + 1], SP[S_MAG + 2], dt, n[i])
    return b[0] + SX[X_MB] + w * n[3], b[1] + SX[X_MB + 1] + w * n[4], b[2] + SX[X_MB + 2] + w * n[5]


@kernel
def pressure_hpa(alt_m):
    """ISA pressure at an altitude above mean sea level, hPa."""
    return P0_HPA * (1.0 - 2.25577e-5 * alt_m) ** 5.25588


@kernel
def sens_baro(SP, n0, t, z):
    """(absolute pressure hPa, pressure altitude m, temperature degC) at height z above home."""
    alt = SP[S_HOME + 2] + z + SP[S_BARO] * n0
    return pressure_hpa(alt) + SP[S_BDRIFT] * t / 100.0, alt, T0_C - 0.0065 * alt


@kernel
def sens_gps_take(SP, SX, GQ, n, t, s):
    """A fix of state s taken at t (the paper's world frame), queued for t + latency; n: 9 draws."""
    dt = SP[S_DT + GPS]
    phi = math.exp(-dt / SP[S_GTAU])
    c = math.sqrt(1.0 - phi * phi)
    for i in range(3):
        SX[X_GE + i] = phi * SX[X_GE + i] + SP[S_GB + i] * c * n[i]
    ne = s[0] + SX[X_GE] + SP[S_GW] * n[3]
    ee = -s[1] + SX[X_GE + 1] + SP[S_GW + 1] * n[4]
    de = -s[2] + SX[X_GE + 2] + SP[S_GW + 2] * n[5]
    lat, lon, alt = ned_to_global(ne, ee, de, (SP[S_HOME], SP[S_HOME + 1], SP[S_HOME + 2]))
    k = int(SX[X_QN])
    if k >= len(GQ):            # more fixes in flight than the ring holds: the oldest is lost
        SX[X_QH] = (int(SX[X_QH]) + 1) % len(GQ)
        k -= 1
    r = (int(SX[X_QH]) + k) % len(GQ)
    GQ[r, 0], GQ[r, 1], GQ[r, 2], GQ[r, 3], GQ[r, 4] = t + SP[S_LAT], t, lat, lon, alt
    GQ[r, 5] = s[3] + SP[S_GV] * n[6]
    GQ[r, 6] = -s[4] + SP[S_GV + 1] * n[7]
    GQ[r, 7] = -s[5] + SP[S_GV + 2] * n[8]
    SX[X_QN] = k + 1


@kernel
def sens_gps_pop(SX, GQ, t):
    """The ring row of the oldest fix due by t, taken off the queue; -1 if none is due."""
    if SX[X_QN] < 1 or GQ[int(SX[X_QH]), 0] > t + 1e-9:
        return -1
    r = int(SX[X_QH])
    SX[X_QH] = (r + 1) % len(GQ)
    SX[X_QN] -= 1
    return r


def sensor_arrays(cfg: SensorConfig, seed_rng, home=HOME, g=9.81):
    """(SP, SX, GQ) for cfg: the constants, the state with its turn-on biases drawn from
    seed_rng (a numpy Generator), the pending fixes' ring."""
    c = cfg
    SP = np.zeros(S_LEN)
    SP[S_DT:S_DT + 4] = (1.0 / c.imu_rate, 1.0 / c.mag_rate, 1.0 / c.baro_rate, 1.0 / c.gps_rate)
    SP[S_GYRO:S_GYRO + 3] = (c.gyro_noise_density, c.gyro_random_walk, c.gyro_bias_correlation_time)
    SP[S_ACC:S_ACC + 3] = (c.accel_noise_density, c.accel_random_walk, c.accel_bias_correlation_time)
    SP[S_MAG:S_MAG + 3] = (c.mag_noise_density, c.mag_random_walk, c.mag_bias_correlation_time)
    dec, inc = math.radians(c.mag_declination_deg), math.radians(c.mag_inclination_deg)
    SP[S_FIELD:S_FIELD + 3] = c.mag_strength * np.array([math.cos(inc) * math.cos(dec),
                                                         math.cos(inc) * math.sin(dec), math.sin(inc)])
    SP[S_BARO], SP[S_BDRIFT], SP[S_LAT] = c.baro_noise, c.baro_drift, c.gps_latency
    SP[S_GB:S_GB + 3] = (c.gps_xy_bias_sigma, c.gps_xy_bias_sigma, c.gps_z_bias_sigma)
    SP[S_GTAU] = c.gps_bias_correlation_time
    SP[S_GW:S_GW + 3] = (c.gps_xy_sigma, c.gps_xy_sigma, c.gps_z_sigma)
    SP[S_GV:S_GV + 3] = (c.gps_vxy_sigma, c.gps_vxy_sigma, c.gps_vz_sigma)
    SP[S_HOME:S_HOME + 3] = home
    SP[S_G] = g
    SX = np.zeros(X_LEN)
    SX[X_GB:X_GB + 3] = seed_rng.normal(0.0, c.gyro_turn_on_bias_sigma, 3)
    SX[X_AB:X_AB + 3] = seed_rng.normal(0.0, c.accel_turn_on_bias_sigma, 3)
    return SP, SX, np.zeros((QN, QW))


class Sensors:
    """The sensors of one vehicle for Python callers (the kernels above, draws from its own
    Generator): `imu(s, acc)` each IMU sample, `mag`, `baro`, `gps` when due (`due(name, t)`)."""

    def __init__(self, cfg: SensorConfig, seed: int, home=HOME, g=9.81):
        self.cfg = cfg
        self.home = home
        self.rng = np.random.default_rng(seed)
        self.SP, self.SX, self.GQ = sensor_arrays(cfg, self.rng, home, g)

    @property
    def gyro_bias(self):
        return self.SX[X_GB:X_GB + 3].copy()

    @property
    def accel_bias(self):
        return self.SX[X_AB:X_AB + 3].copy()

    @property
    def gps_err(self):
        return self.SX[X_GE:X_GE + 3].copy()

    def due(self, name: str, t: float) -> bool:
        return sens_due(self.SP, self.SX, ("imu", "mag", "baro", "gps").index(name), float(t))

    def imu(self, s, acc_world):
        acc, gyro = sens_imu(self.SP, self.SX, self.rng.standard_normal(12), tuple(float(x) for x in s),
                             tuple(float(a) for a in acc_world))
        return np.array(acc), np.array(gyro)

    def mag(self, s):
        return np.array(sens_mag(self.SP, self.SX, self.rng.standard_normal(6), tuple(float(x) for x in s)))

    def baro(self, t, z):
        return sens_baro(self.SP, float(self.rng.standard_normal()), float(t), float(z))

    def gps(self, t, s):
        """A fix of the state s at time t is taken, and the fixes whose latency has passed by t
        are returned, oldest first, each (time taken, lat deg, lon deg, alt m AMSL, velocity NED)."""
        sens_gps_take(self.SP, self.SX, self.GQ, self.rng.standard_normal(9), float(t), tuple(float(x) for x in s))
        out = []
        while True:
            r = sens_gps_pop(self.SX, self.GQ, float(t))
            if r < 0:
                return out
            g = self.GQ[r]
            out.append((float(g[1]), float(g[2]), float(g[3]), float(g[4]), g[5:8].copy()))
