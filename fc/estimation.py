"""The FC's estimation: what it flies on when the simulator sends sensors (HIL_SENSOR, HIL_GPS:
sitl with a `sensors:` section) instead of its true state (ODOMETRY). The FC notices which it
gets, per datagram; with sensors every sample goes through the estimator (fc/estimator.py) and
the laws, the telemetry and the mission logic see the estimate, never the truth.

Parameters (EST_*): the filter's gains and noises, the GPS's delay (PX4 knows it by EKF2_GPS_DELAY,
110 ms; HIL_GPS carries the time it is delivered, not the time of the fix), and whether GPS
height is fused (0, the default: the barometer alone is the height reference, PX4's
EKF2_HGT_REF = baro, since a receiver's height wanders by metres). GPS positions are taken
relative to the FC's origin (HOME_LAT, HOME_LON, HOME_ALT), which is the simulator's home.

`fc_sense` is one sample in one kernel (the node's fast path calls it inside its exchange); the
estimate becomes the paper-frame state of the laws by the same conversion as ODOMETRY's.
"""
from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from . import estimator as es
from .common import frames
from .common.geo import global_to_ned
from .common.jit import kernel
from .common.sensorcodec import BARO_BITS, HSQ_OUT, MAG_BITS
from .param_decl import INT32, REAL32, Param, f32

HEALTH = ("imu", "gps", "baro", "mag")


def est_config(cfg=None) -> np.ndarray:
    """EC from an EstimatorConfig (defaults if None)."""
    c = cfg or EstimatorConfig()
    EC = np.zeros(es.C_LEN)
    EC[es.C_KP], EC[es.C_KI], EC[es.C_KMAG] = c.k_p, c.k_i, c.k_mag
    EC[es.C_DEC] = math.radians(c.declination_deg)
    EC[es.C_ACC], EC[es.C_GPSP], EC[es.C_GPSV], EC[es.C_BARO] = c.acc_noise, c.gps_pos_noise, c.gps_vel_noise, c.baro_noise
    EC[es.C_HIST] = c.history
    EC[es.C_GPSZ] = 1.0 if c.gps_height else 0.0
    EC[es.C_GCAL] = 1.0 if c.gyro_cal else 0.0
    EC[es.C_TRUTH] = float(c.truth)
    return EC


# the estimator's constants and the parameters they come from (the FC's: config below)
FIELDS = {"k_p": "EST_ATT_KP", "k_i": "EST_BIAS_KI", "k_mag": "EST_MAG_K", "declination_deg": "EST_MAG_DEC",
          "acc_noise": "EST_ACC_NOISE", "gps_pos_noise": "EST_GPS_P_NOISE", "gps_vel_noise": "EST_GPS_V_NOISE",
          "baro_noise": "EST_BARO_NOISE", "gps_height": "EST_GPS_HGT", "gyro_cal": "EST_GYRO_CAL",
          "truth": "EST_TRUTH"}
CASTS = {"gps_height": bool, "gyro_cal": bool, "truth": int}


class EstimatorConfig:
    """The estimator's constants. Each one not given is its parameter's value in p (a mapping
    name -> value), else the parameter's default as the FC holds it (fc.param_table: a REAL32 in
    float32), so that an estimator made here is the one the FC flies. history: the GPS delay's,
    at least 0.5 s."""

    def __init__(self, p=None, **given):
        if p is None:
            p = {q.name: f32(q.default) if q.type == REAL32 else q.default for q in params()}
        for f, name in FIELDS.items():
            v = given.pop(f) if f in given else p[name]
            setattr(self, f, CASTS.get(f, float)(v))
        self.history = float(given.pop("history", max(0.5, 2.0 * p["EST_GPS_DELAY"] * 1e-3)))
        if given:
            raise TypeError(f"EstimatorConfig: unknown {', '.join(sorted(given))}")


class Estimator:
    """Feed it `imu(t, acc, gyro)` at the IMU rate, `mag(t, field)`, `baro(t, height)` and
    `gps(t_fix, pos_ned, vel_ned)` as they come; read `attitude()` (quaternion, FRD->NED),
    `euler()`, `position`, `velocity`, `gyro_bias`, `health()`, `rejected_total`."""

    def __init__(self, cfg: EstimatorConfig | None = None):
        self.EC = est_config(cfg)
        self.EX = np.zeros(es.E_LEN)
        self.H = np.zeros((es.HIST, es.HW))
        es.est_reset(self.EX, self.H)

    @property
    def x(self):
        """Per NED axis (position, velocity), a view: writable."""
        return self.EX[es.E_X:es.E_X + 6].reshape(3, 2)

    @property
    def t(self):
        t = self.EX[es.E_T]
        return None if t != t else float(t)

    def imu(self, t, acc, gyro):
        es.est_imu(self.EC, self.EX, self.H, float(t), tuple(float(a) for a in acc), tuple(float(g) for g in gyro))

    def mag(self, t, field):
        es.est_mag(self.EC, self.EX, float(t), tuple(float(f) for f in field))

    def gps(self, t_fix, pos_ned, vel_ned, t_now=None, eph=0.0):
        return es.est_gps(self.EC, self.EX, self.H, float(t_fix), float(t_fix if t_now is None else t_now),
                       tuple(float(p) for p in pos_ned), tuple(float(v) for v in vel_ned), float(eph))

    def baro(self, t, height):
        return es.est_baro(self.EC, self.EX, self.H, float(t), float(height))

    def attitude(self):
        return self.EX[es.E_Q:es.E_Q + 4].copy()

    def euler(self):
        return es.quat_to_euler(self.EX[es.E_Q:es.E_Q + 4])

    @property
    def position(self):
        return self.x[:, 0].copy()

    @property
    def velocity(self):
        return self.x[:, 1].copy()

    @property
    def gyro_bias(self):
        return self.EX[es.E_B:es.E_B + 3].copy()

    @property
    def rejected_total(self):
        return {k: int(self.EX[es.E_REJT + i]) for i, k in enumerate(("gps", "baro", "mag"))}

    def health(self, t):
        """{sensor: healthy} at time t."""
        bits = es.est_health(self.EX, float(t))
        return {k: bool(bits & (1 << i)) for i, k in enumerate(es.SENSORS)}


def params() -> list:
    P = [Param("EST_GPS_DELAY", REAL32, 110.0, 0.0, 500.0, "ms",
               "how old a GPS fix is when it arrives (PX4's EKF2_GPS_DELAY): fused at its time"),
         Param("EST_GPS_HGT", INT32, 0, 0, 1, "",
               "1: fuse GPS height too; 0: the barometer alone is the height reference"),
         Param("EST_ATT_KP", REAL32, 0.2, 0.0, 100.0, "1/s",
               "attitude correction gain towards the accelerometer's down (PX4's ATT_W_ACC)"),
         Param("EST_BIAS_KI", REAL32, 0.05, 0.0, 10.0, "1/s^2", "gyro bias gain"),
         Param("EST_TRUTH", INT32, 0, 0, 2, "",
               "0: fly the estimate; 1: fly the simulator's HIL_STATE_QUATERNION (its ground truth: an "
               "ideal estimator); 2: the same with its alt as jMAVSim sends it (NED down from its start, mm)"),
         Param("EST_GYRO_CAL", INT32, 1, 0, 1, "",
               "1: disarmed and still, the gyro's offsets are learnt as its mean (PX4's SENS_IMU_AUTOCAL)"),
         Param("EST_MAG_K", REAL32, 0.5, 0.0, 100.0, "1/s", "heading correction gain"),
         Param("EST_MAG_DEC", REAL32, 3.0, -180.0, 180.0, "deg", "magnetic declination"),
         Param("EST_ACC_NOISE", REAL32, 0.35, 1e-3, 100.0, "m/s^2",
               "acceleration input noise of the position filter"),
         Param("EST_GPS_P_NOISE", REAL32, 0.5, 1e-3, 100.0, "m", "a fix's position error"),
         Param("EST_GPS_V_NOISE", REAL32, 0.3, 1e-3, 100.0, "m/s", "a fix's velocity error"),
         Param("EST_BARO_NOISE", REAL32, 0.5, 1e-3, 100.0, "m", "a barometric height's error")]
    return P


def config(p) -> np.ndarray:
    """The estimator's EC from the parameter values p."""
    return est_config(EstimatorConfig(p))


@kernel("UniTuple(float64, 12)(float64[:], float64[:], float64[:, :], float64[:], boolean, float64, "
        "UniTuple(float64, 3))")
def fc_sense(EC, EX, H, v, gps, delay, home):
    """One sensor datagram (v: fc.common.sensorcodec.unpack_sensors's values) into the estimator;
    returns the estimate as the laws' paper-frame state (12)."""
    t = v[0] * 1e-6
    es.est_imu(EC, EX, H, t, (v[1], v[2], v[3]), (v[4], v[5], v[6]))
    bits = int(v[14])
    if (bits & MAG_BITS) == MAG_BITS:
        es.est_mag(EC, EX, t, (v[7], v[8], v[9]))
    if (bits & BARO_BITS) == BARO_BITS:
        es.est_baro(EC, EX, H, t, v[12])
    if gps and v[25] >= 3.0:
        n, e, d = global_to_ned(v[17], v[18], v[19], home)
        es.est_gps(EC, EX, H, v[16] * 1e-6 - delay, t, (n, e, d), (v[22], v[23], v[24]), v[20])
    if not es.est_finite(EX):        # overflowed: start afresh (the reset counted, said by the status)
        n_resets = EX[es.E_RESETS]
        es.est_reset(EX, H)
        EX[es.E_RESETS] = n_resets + 1.0
        es.est_imu(EC, EX, H, t, (v[1], v[2], v[3]), (v[4], v[5], v[6]))
    if EC[es.C_TRUTH] != 0.0 and v[HSQ_OUT] != 0.0:   # the simulator's ground truth flown (EST_TRUTH)
        h = HSQ_OUT
        n, e, d = global_to_ned(v[h + 8], v[h + 9], v[h + 10] if EC[es.C_TRUTH] == 1.0 else home[2], home)
        if EC[es.C_TRUTH] == 2.0:
            d = v[h + 10]           # jMAVSim's alt: NED down from its start, m (not AMSL)
        return frames.state_from_odometry((n, e, d, v[h + 1], v[h + 2], v[h + 3], v[h + 4], v[h + 11], v[h + 12],
                                           v[h + 13], v[h + 5], v[h + 6], v[h + 7]))
    x = es.E_X
    return frames.state_from_odometry((EX[x], EX[x + 2], EX[x + 4], EX[es.E_Q], EX[es.E_Q + 1], EX[es.E_Q + 2],
                                       EX[es.E_Q + 3], EX[x + 1], EX[x + 3], EX[x + 5], v[4] - EX[es.E_B],
                                       v[5] - EX[es.E_B + 1], v[6] - EX[es.E_B + 2]))


class EstArrays(NamedTuple):
    """The estimator's arrays and constants fc_sense takes, bundled for the compiled loops."""
    EC: np.ndarray
    EX: np.ndarray
    H: np.ndarray
    delay: float
    home: tuple


class Estimation:
    """The FC's estimator and what it knows around it: sensing (whether the simulator sends
    sensors), the GPS delay, the origin; on_params follows the parameters."""

    def __init__(self, store):
        self.EX = np.zeros(es.E_LEN)
        self.H = np.zeros((es.HIST, es.HW))
        es.est_reset(self.EX, self.H)
        self.sensing = False
        self.t = 0.0
        self.on_params(store)

    def on_params(self, store):
        p = store.gains()
        self.EC = config(p)
        self.delay = p["EST_GPS_DELAY"] * 1e-3
        self.home = (p["HOME_LAT"] * 1e-7, p["HOME_LON"] * 1e-7, float(p["HOME_ALT"]))

    @property
    def arrays(self) -> EstArrays:
        return EstArrays(self.EC, self.EX, self.H, self.delay, self.home)

    def reset(self):
        """A new simulator session: the estimate starts afresh (its count of resets kept)."""
        n = self.EX[es.E_RESETS]
        es.est_reset(self.EX, self.H)
        self.EX[es.E_RESETS] = n

    def sense(self, v, gps: bool, rest: bool = False):
        """One sensor datagram's values: the estimate (paper-frame state); rest: the vehicle is
        disarmed (the gyro's offsets may be learnt)."""
        self.sensing = True
        self.EX[es.E_REST] = 1.0 if rest else 0.0
        self.t = v[0] * 1e-6
        return fc_sense(self.EC, self.EX, self.H, v, gps, self.delay, self.home)

    def health(self) -> dict:
        bits = es.est_health(self.EX, self.t)
        return {k: bool(bits & (1 << i)) for i, k in enumerate(HEALTH)}

    def check(self):
        """The pre-arm check: with sensors, every sensor healthy and a GPS fix taken."""
        if not self.sensing:
            return None
        if self.EX[es.E_LAST + 1] == -np.inf:
            return "estimator: no GPS fix yet"
        bad = [k for k, ok in self.health().items() if not ok]
        return f"estimator: {', '.join(bad)} unhealthy" if bad else None

    @property
    def resets(self) -> int:
        """How many times a non-finite estimate made the estimator start afresh."""
        return int(self.EX[es.E_RESETS])

    def rejecting_gps(self) -> bool:
        """Whether the GPS's last fixes were rejected (a glitch, or the estimate astray)."""
        return self.EX[es.E_REJ + es.K_GPS] > 0

    def errors(self):
        """(position variance NED, velocity variance NED) of the filter, for ESTIMATOR_STATUS."""
        P = self.EX[es.E_P:es.E_P + 12].reshape(3, 4)
        return P[:, 0].copy(), P[:, 3].copy()

    def ratios(self):
        """The innovation test ratios of the last GPS position, velocity and baro fusions."""
        return tuple(float(x) for x in self.EX[es.E_RATIO:es.E_RATIO + 3])


