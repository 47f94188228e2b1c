"""The simulator with sensors (a `sensors:` section in its config): PX4's simulator interface on
the HIL link. Each exchange the FC's answer (thrust and torques, or motor outputs) is held for
the IMU's interval, `substeps` simulator steps (one truth row each), then the sensors sample the
new state and one datagram carries [HIL_GPS] HIL_STATE_QUATERNION HIL_SENSOR
(fc/common/sensorcodec.py) stamped with its time, which the FC answers. So the FC runs at the
IMU's rate on the simulation clock (250 Hz by default, as PX4's Gazebo Iris sends it; 1000 Hz
at most, one step).

- the accelerometer measures the mean acceleration over the interval (the IMU's delta velocity
  over its sample period) less gravity, the gyroscope the body rates at the sample;
- magnetometer, barometer and GPS when their next sample is due (sitl/sensors.py: their rates),
  the GPS fix delivered `gps_latency` s after it was taken (HIL_GPS.time_usec is the time it is
  delivered: the FC knows the delay as PX4 does, by a parameter);
- HIL_STATE_QUATERNION is the ground truth at the sample (what PX4 logs as such); the truth log
  keeps every step.
The sensors draw from their own generator (the seed's stream 1), so the gusts of a seed are the
same with or without sensors.
"""
from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from fc.common import frames, sensorcodec as sc
from fc.common.geo import ned_to_global
from fc.common.jit import kernel

from . import sensors as sn

ACC_BITS, GYRO_BITS, MAG_BITS, BARO_BITS = sn.ACC_BITS, sn.GYRO_BITS, sn.MAG_BITS, sn.BARO_BITS


@kernel("UniTuple(int64, 2)(UniTuple(float64, 12), int64, float64[:], float64[:], float64[:, :], float64[:, :], "
        "int64[:], UniTuple(float64, 3), uint8[:], uint8[:], int64, int64, int64)")
def sense_and_pack(s, tu, SP, SX, GQ, SN, SI, acc_world, out, pay, seq, sysid, compid):
    """The sensors of state s at time tu (us) and the datagram that carries them into out;
    SN[SI[0]] the sample's unit draws. Returns (datagram length, frames packed)."""
    t = tu * 1e-6
    n = SN[SI[0]]
    SI[0] += 1
    acc, gyro = sn.sens_imu(SP, SX, n[0:12], s, acc_world)
    bits = ACC_BITS | GYRO_BITS
    mag = (0.0, 0.0, 0.0)
    if sn.sens_due(SP, SX, sn.MAG, t):
        mag = sn.sens_mag(SP, SX, n[12:18], s)
        bits |= MAG_BITS
    baro = (0.0, 0.0, 0.0)
    if sn.sens_due(SP, SX, sn.BARO, t):
        baro = sn.sens_baro(SP, n[18], t, s[2])
        bits |= BARO_BITS
    if sn.sens_due(SP, SX, sn.GPS, t):
        sn.sens_gps_take(SP, SX, GQ, n[19:28], t, s)
    o = 0
    nf = 0
    r = sn.sens_gps_pop(SX, GQ, t)
    if r >= 0:
        eph = math.sqrt(SP[sn.S_GB] ** 2 + SP[sn.S_GW] ** 2)
        epv = math.sqrt(SP[sn.S_GB + 2] ** 2 + SP[sn.S_GW + 2] ** 2)
        o = sc.pack_gps(out, o, pay, seq, sysid, compid, tu, GQ[r, 2], GQ[r, 3], GQ[r, 4],
                        (GQ[r, 5], GQ[r, 6], GQ[r, 7]), eph, epv)
        nf += 1
    od = frames.odometry_from_state(s)
    lat, lon, alt = ned_to_global(od[0], od[1], od[2], (SP[sn.S_HOME], SP[sn.S_HOME + 1], SP[sn.S_HOME + 2]))
    f = sn._to_frd_body(s, (acc_world[0], acc_world[1], acc_world[2] + SP[sn.S_G]))
    o = sc.pack_state_quaternion(out, o, pay, seq + nf, sysid, compid, tu, (od[3], od[4], od[5], od[6]),
                                 (od[10], od[11], od[12]), lat, lon, alt, (od[7], od[8], od[9]), f)
    nf += 1
    o = sc.pack_sensor(out, o, pay, seq + nf, sysid, compid, tu, acc, gyro, mag, baro, bits)
    return o, nf + 1


class SensorArrays(NamedTuple):
    """The sensors' arrays the kernels take (sitl/sensors.py: SP constants, SX state, GQ the GPS
    queue, SN the unit draws, SI the next draw) and the datagram's payload scratch."""
    SP: np.ndarray
    SX: np.ndarray
    GQ: np.ndarray
    SN: np.ndarray
    SI: np.ndarray
    pay: np.ndarray


class Sensed:
    """The sensor side of a Simulator (sitl/simulator.py makes one when its config has sensors)."""

    def __init__(self, cfg, seed: int, g: float, block: int):
        self.sub = cfg.substeps
        self.rng = np.random.default_rng([seed, 1])
        self.SP, self.SX, self.GQ = sn.sensor_arrays(cfg.sensors, self.rng, g=g)
        self.block = block
        self.SN = np.zeros((block, sn.N_DRAWS))
        self.SI = np.array([block], dtype=np.int64)
        self.out = np.zeros(sc.MAX_DATAGRAM, np.uint8)
        self.pay = np.zeros(80, np.uint8)

    @property
    def arrays(self) -> SensorArrays:
        return SensorArrays(self.SP, self.SX, self.GQ, self.SN, self.SI, self.pay)

    def refill(self, need: int = 1):
        """Draws for the next `need` samples: the rest of the block moves to its start and new
        draws follow (the same sequence, one row a sample)."""
        j = int(self.SI[0])
        if j + need > self.block:
            r = self.block - j
            if r > 0:
                self.SN[:r] = self.SN[j:]
            self.SN[r:] = self.rng.standard_normal((self.block - r, sn.N_DRAWS))
            self.SI[0] = 0
