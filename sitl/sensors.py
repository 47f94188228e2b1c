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

Pure: numpy only, one Generator per simulator, seeded; nothing here talks to a socket.
"""
from __future__ import annotations

import collections
import math
from dataclasses import dataclass, fields

import numpy as np

from fc.common.geo import ned_to_global

# HIL_SENSOR.fields_updated bits, as PX4's simulator interface reads them
ACC_BITS, GYRO_BITS, MAG_BITS = 0b111, 0b111 << 3, 0b111 << 6
BARO_BITS = (1 << 9) | (1 << 11) | (1 << 12)      # abs_pressure, pressure_alt, temperature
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


def _gauss_markov(b, sigma_b, tau, dt, n):
    phi = math.exp(-dt / tau)
    return phi * b + sigma_b * math.sqrt(tau / 2.0 * (1.0 - phi * phi)) * n


def rotation(phi, theta, psi) -> np.ndarray:
    """Body (FLU) to world (z up), Z-Y-X: the paper's R(eta)."""
    cf, sf, ct, st, cp, sp = (math.cos(phi), math.sin(phi), math.cos(theta), math.sin(theta),
                              math.cos(psi), math.sin(psi))
    return np.array([[cp * ct, cp * st * sf - sp * cf, cp * st * cf + sp * sf],
                     [sp * ct, sp * st * sf + cp * cf, sp * st * cf - cp * sf],
                     [-st, ct * sf, ct * cf]])


def flu_to_frd(v):
    return np.array([v[0], -v[1], -v[2]])


def pressure_hpa(alt_m: float) -> float:
    """ISA pressure at an altitude above mean sea level, hPa."""
    return P0_HPA * (1.0 - 2.25577e-5 * alt_m) ** 5.25588


class Sensors:
    """The sensors of one vehicle: `imu(t, s, acc)` each IMU sample, `mag`, `baro`, `gps` when
    due (`due(name, t)`), with their biases and random walks kept between calls."""

    def __init__(self, cfg: SensorConfig, seed: int, home=(47.397742, 8.545594, 488.0), g=9.81):
        self.cfg = cfg
        self.g = g
        self.rng = np.random.default_rng(seed)
        self.home = home
        self.gyro_bias = self.rng.normal(0.0, cfg.gyro_turn_on_bias_sigma, 3)
        self.accel_bias = self.rng.normal(0.0, cfg.accel_turn_on_bias_sigma, 3)
        self.mag_bias = np.zeros(3)
        self.gps_err = np.zeros(3)
        self.baro_drift_pa = 0.0
        self._gps_queue = collections.deque()
        self._next = {"imu": 0.0, "mag": 0.0, "baro": 0.0, "gps": 0.0}
        dec, inc = math.radians(cfg.mag_declination_deg), math.radians(cfg.mag_inclination_deg)
        self.field_ned = cfg.mag_strength * np.array([math.cos(inc) * math.cos(dec),
                                                      math.cos(inc) * math.sin(dec), math.sin(inc)])

    def due(self, name: str, t: float) -> bool:
        """Whether the sensor's next sample falls at or before t (and, if so, schedules the next)."""
        rate = {"imu": self.cfg.imu_rate, "mag": self.cfg.mag_rate, "baro": self.cfg.baro_rate,
                "gps": self.cfg.gps_rate}[name]
        if t + 1e-9 < self._next[name]:
            return False
        self._next[name] += 1.0 / rate
        if self._next[name] <= t:                   # never more than one sample behind
            self._next[name] = t + 1.0 / rate
        return True

    def imu(self, s, acc_world):
        """(accelerometer m/s^2, gyroscope rad/s), body FRD, for state s (the paper's 12) and the
        world acceleration (z up) at that instant."""
        c = self.cfg
        dt = 1.0 / c.imu_rate
        phi, theta, psi, dphi, dth, dpsi = s[6], s[7], s[8], s[9], s[10], s[11]
        R = rotation(phi, theta, psi)
        f_flu = R.T @ (np.asarray(acc_world, float) - np.array([0.0, 0.0, -self.g]))
        rates = np.array([dphi - math.sin(theta) * dpsi,
                          math.cos(phi) * dth + math.sin(phi) * math.cos(theta) * dpsi,
                          -math.sin(phi) * dth + math.cos(phi) * math.cos(theta) * dpsi])
        n = self.rng.standard_normal(12)
        for i in range(3):
            self.accel_bias[i] = _gauss_markov(self.accel_bias[i], c.accel_random_walk,
                                               c.accel_bias_correlation_time, dt, n[i])
            self.gyro_bias[i] = _gauss_markov(self.gyro_bias[i], c.gyro_random_walk,
                                              c.gyro_bias_correlation_time, dt, n[3 + i])
        acc = flu_to_frd(f_flu) + self.accel_bias + c.accel_noise_density / math.sqrt(dt) * n[6:9]
        gyro = flu_to_frd(rates) + self.gyro_bias + c.gyro_noise_density / math.sqrt(dt) * n[9:12]
        return acc, gyro

    def mag(self, s):
        """The earth's field in body FRD, gauss."""
        c = self.cfg
        dt = 1.0 / c.mag_rate
        R = rotation(s[6], s[7], s[8])                       # body FLU -> world (x north, y west, z up)
        # NED -> the paper's world frame: (n, e, d) -> (n, -e, -d) (fc/common/frames.py)
        field_world = np.array([self.field_ned[0], -self.field_ned[1], -self.field_ned[2]])
        b_flu = R.T @ field_world
        n = self.rng.standard_normal(6)
        for i in range(3):
            self.mag_bias[i] = _gauss_markov(self.mag_bias[i], c.mag_random_walk,
                                             c.mag_bias_correlation_time, dt, n[i])
        return flu_to_frd(b_flu) + self.mag_bias + c.mag_noise_density / math.sqrt(dt) * n[3:6]

    def baro(self, t, z):
        """(absolute pressure hPa, pressure altitude m, temperature degC) at height z above home."""
        c = self.cfg
        alt = self.home[2] + z + c.baro_noise * self.rng.standard_normal()
        p = pressure_hpa(alt) + c.baro_drift * t / 100.0
        return p, alt, T0_C - 0.0065 * alt

    def gps(self, t, s):
        """A fix of the state s at time t (the paper's world frame: x north, y west, z up) is
        taken, and the fixes whose latency has passed by t are returned, oldest first, each
        (time taken, lat deg, lon deg, alt m AMSL, velocity NED m/s)."""
        self._gps_queue.append((t + self.cfg.gps_latency, (t,) + self._fix(s)))
        out = []
        while self._gps_queue and self._gps_queue[0][0] <= t + 1e-9:
            out.append(self._gps_queue.popleft()[1])
        return out

    def _fix(self, s):
        c = self.cfg
        dt = 1.0 / c.gps_rate
        n = self.rng.standard_normal(9)
        tau = c.gps_bias_correlation_time
        phi = math.exp(-dt / tau)
        for i, sig in enumerate((c.gps_xy_bias_sigma, c.gps_xy_bias_sigma, c.gps_z_bias_sigma)):
            self.gps_err[i] = phi * self.gps_err[i] + sig * math.sqrt(1.0 - phi * phi) * n[i]
        white = np.array((c.gps_xy_sigma, c.gps_xy_sigma, c.gps_z_sigma))
        ned = np.array([s[0], -s[1], -s[2]]) + self.gps_err + white * n[3:6]
        lat, lon, alt = ned_to_global(ned[0], ned[1], ned[2], self.home)
        vw = np.array((c.gps_vxy_sigma, c.gps_vxy_sigma, c.gps_vz_sigma))
        vel = np.array([s[3], -s[4], -s[5]]) + vw * n[6:9]
        return lat, lon, alt, vel
