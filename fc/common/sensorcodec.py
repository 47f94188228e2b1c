"""PX4's simulator sensor messages on the HIL link, packed and parsed in kernels (as hilcodec
does ODOMETRY and HIL_ACTUATOR_CONTROLS): HIL_SENSOR (107), HIL_GPS (113), HIL_STATE_QUATERNION
(115), byte for byte pymavlink's frames (tests/test_sensor_link.py). Units as PX4's simulator
interface reads them:

    HIL_SENSOR   xacc.. m/s^2 and xgyro.. rad/s (body FRD), xmag.. gauss, abs_pressure and
                 diff_pressure hPa, pressure_alt m, temperature degC; fields_updated: bits 0-2
                 accelerometer, 3-5 gyroscope, 6-8 magnetometer, 9 abs_pressure, 10
                 diff_pressure, 11 pressure_alt, 12 temperature (what this sample carries anew)
    HIL_GPS      lat, lon degE7, alt mm AMSL, eph / epv cm, vel, vn, ve, vd cm/s, cog cdeg,
                 fix_type 3 (3D), satellites_visible, yaw 0 (not available)
    HIL_STATE_QUATERNION  ground truth: attitude quaternion (FRD -> NED), body rates rad/s,
                 lat, lon degE7, alt mm, vx, vy, vz cm/s, airspeeds cm/s, xacc.. mG

Integer fields are rounded and limited to what they can carry (never wrapped). One lockstep
datagram from the simulator carries [HIL_GPS] HIL_STATE_QUATERNION HIL_SENSOR, in that order;
`unpack_sensors` walks the frames of a datagram.
"""
from __future__ import annotations

import math

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from .hilcodec import TIME_MAX_US, _crc, _get_u64, _put_u64, finish_at
from .jit import kernel

SEN, GPS, HSQ = (mavlink.MAVLink_hil_sensor_message, mavlink.MAVLink_hil_gps_message,
                 mavlink.MAVLink_hil_state_quaternion_message)
# kernel-constants
SEN_ID, SEN_CRC, SEN_SIZE = 107, 108, 65
GPS_ID, GPS_CRC, GPS_SIZE = 113, 124, 39
HSQ_ID, HSQ_CRC, HSQ_SIZE = 115, 4, 64
assert (SEN.crc_extra, GPS.crc_extra, HSQ.crc_extra) == (SEN_CRC, GPS_CRC, HSQ_CRC)
assert (SEN.unpacker.size, GPS.unpacker.size, HSQ.unpacker.size) == (SEN_SIZE, GPS_SIZE, HSQ_SIZE)
MAX_DATAGRAM = 3 * 76         # the three frames at their full lengths
HSQ_OUT = 27                  # where unpack_sensors puts the HIL_STATE_QUATERNION
# HIL_SENSOR.fields_updated bits, as PX4's simulator interface reads them
ACC_BITS, GYRO_BITS, MAG_BITS = 0b111, 0b111 << 3, 0b111 << 6
BARO_BITS = (1 << 9) | (1 << 11) | (1 << 12)      # abs_pressure, pressure_alt, temperature
# what a sensor or a vehicle can read (beyond these a value is an error, not a reading): |acc|
# m/s^2 (100 g), |rate| rad/s, |mag| gauss, abs / diff pressure hPa, pressure altitude and
# altitudes m, temperature degC; lat / lon in degrees; a quaternion's norm
ACC_MAX, RATE_MAX, MAG_MAX = 1000.0, 100.0, 100.0
PRESS_MIN, PRESS_MAX, DIFF_MAX = 0.0, 2000.0, 2000.0
ALT_MIN, ALT_MAX, TEMP_MIN, TEMP_MAX = -1e4, 1e5, -100.0, 200.0
Q_NORM_MIN, Q_NORM_MAX = 0.5, 2.0


@kernel
def _put_int(pay, off, v, nbytes, lo, hi):
    """A rounded integer limited to [lo, hi], little-endian two's complement."""
    if v != v:
        v = 0.0
    x = int(round(min(max(v, lo), hi)))
    if x < 0:
        x += 1 << (8 * nbytes)
    for i in range(nbytes):
        pay[off + i] = (x >> (8 * i)) & 0xFF


@kernel
def _get_int(pay, off, nbytes, signed):
    x = 0
    for i in range(nbytes):
        x |= np.int64(pay[off + i]) << (8 * i)
    if signed and x >= (1 << (8 * nbytes - 1)):
        x -= 1 << (8 * nbytes)
    return x


@kernel(inline=True)
def _f32(pay, a, b):
    """pay[a:b] as float32 values, in place (a view: no copy; a and b multiples of 4)."""
    return pay[a:b].view(np.float32)


@kernel
def pack_sensor(out, o, pay, seq, sysid, compid, tu, acc, gyro, mag, baro, bits):
    """HIL_SENSOR into out from offset o: acc, gyro, mag (3 each), baro (abs pressure hPa,
    pressure altitude m, temperature degC), bits (fields_updated). Returns the frame's end."""
    _put_u64(pay, 0, tu)
    f = _f32(pay, 8, 60)
    for i in range(3):
        f[i] = acc[i]
        f[3 + i] = gyro[i]
        f[6 + i] = mag[i]
    f[9] = baro[0]
    f[10] = 0.0                           # diff_pressure: no airspeed sensor
    f[11] = baro[1]
    f[12] = baro[2]
    _put_int(pay, 60, float(bits), 4, 0.0, 4294967295.0)
    pay[64] = 0                           # id: the first sensor
    return finish_at(out, o, pay, SEN_SIZE, seq, sysid, compid, SEN_ID, SEN_CRC)


@kernel
def pack_gps(out, o, pay, seq, sysid, compid, tu, lat, lon, alt, vel, eph, epv):
    """HIL_GPS into out from offset o: a 3D fix (degrees, m AMSL, NED m/s, eph / epv m)."""
    _put_u64(pay, 0, tu)
    _put_int(pay, 8, lat * 1e7, 4, -900000000.0, 900000000.0)
    _put_int(pay, 12, lon * 1e7, 4, -1800000000.0, 1800000000.0)
    _put_int(pay, 16, alt * 1e3, 4, -2147483648.0, 2147483647.0)
    _put_int(pay, 20, eph * 100.0, 2, 0.0, 65535.0)
    _put_int(pay, 22, epv * 100.0, 2, 0.0, 65535.0)
    _put_int(pay, 24, math.hypot(vel[0], vel[1]) * 100.0, 2, 0.0, 65534.0)
    for i in range(3):
        _put_int(pay, 26 + 2 * i, vel[i] * 100.0, 2, -32768.0, 32767.0)
    cog = math.degrees(math.atan2(vel[1], vel[0]))
    _put_int(pay, 32, (cog + 360.0 if cog < 0.0 else cog) * 100.0, 2, 0.0, 35999.0)
    pay[34] = 3                           # fix_type: 3D
    pay[35] = 10                          # satellites_visible
    pay[36] = 0                           # id
    _put_int(pay, 37, 0.0, 2, 0.0, 0.0)   # yaw: not available
    return finish_at(out, o, pay, GPS_SIZE, seq, sysid, compid, GPS_ID, GPS_CRC)


@kernel
def pack_state_quaternion(out, o, pay, seq, sysid, compid, tu, q, rates, lat, lon, alt, vel, acc):
    """HIL_STATE_QUATERNION (ground truth) into out from offset o: q (w, x, y, z) FRD -> NED,
    FRD rates rad/s, degrees, m AMSL, NED velocity m/s, specific force m/s^2 (body FRD)."""
    _put_u64(pay, 0, tu)
    f = _f32(pay, 8, 36)
    for i in range(4):
        f[i] = q[i]
    for i in range(3):
        f[4 + i] = rates[i]
    _put_int(pay, 36, lat * 1e7, 4, -900000000.0, 900000000.0)
    _put_int(pay, 40, lon * 1e7, 4, -1800000000.0, 1800000000.0)
    _put_int(pay, 44, alt * 1e3, 4, -2147483648.0, 2147483647.0)
    for i in range(3):
        _put_int(pay, 48 + 2 * i, vel[i] * 100.0, 2, -32768.0, 32767.0)
    sp = math.sqrt(vel[0] * vel[0] + vel[1] * vel[1] + vel[2] * vel[2]) * 100.0
    _put_int(pay, 54, sp, 2, 0.0, 65535.0)
    _put_int(pay, 56, sp, 2, 0.0, 65535.0)
    for i in range(3):
        _put_int(pay, 58 + 2 * i, acc[i] / 9.80665 * 1000.0, 2, -32768.0, 32767.0)
    return finish_at(out, o, pay, HSQ_SIZE, seq, sysid, compid, HSQ_ID, HSQ_CRC)


@kernel
def _frame(buf, o):
    """(msgid, payload length, end) of a valid unsigned MAVLink 2 frame of ours at buf[o:], or
    (-1, 0, 0)."""
    if o + 12 > len(buf) or buf[o] != 0xFD or (buf[o + 2] & 0x01) != 0:
        return -1, 0, 0
    n = np.int64(buf[o + 1])
    end = o + 12 + n
    if end > len(buf):
        return -1, 0, 0
    mid = np.int64(buf[o + 7]) | (np.int64(buf[o + 8]) << 8) | (np.int64(buf[o + 9]) << 16)
    if mid == SEN_ID:
        extra, size = SEN_CRC, SEN_SIZE
    elif mid == GPS_ID:
        extra, size = GPS_CRC, GPS_SIZE
    elif mid == HSQ_ID:
        extra, size = HSQ_CRC, HSQ_SIZE
    else:
        return -1, 0, 0
    if n > size or _crc(buf, o + 1, o + 10 + n, extra) != (np.int64(buf[end - 2]) | (np.int64(buf[end - 1]) << 8)):
        return -1, 0, 0
    return mid, n, end


@kernel
def _payload(buf, o, n, pay, size):
    for i in range(n):
        pay[i] = buf[o + 10 + i]
    for i in range(n, size):
        pay[i] = 0


@kernel
def unpack_sensors(buf, pay, out):
    """The sensor messages of one datagram: out[0:16] the HIL_SENSOR (time_usec, acc 3, gyro 3,
    mag 3, abs pressure, diff pressure, pressure altitude, temperature, fields_updated),
    out[16:27] the HIL_GPS (time_usec, lat deg, lon deg, alt m, eph m, epv m, vn, ve, vd m/s,
    fix_type, satellites) and out[27:41] the HIL_STATE_QUATERNION (1 if one came, q w x y z,
    rates FRD, lat deg, lon deg, alt m, vx vy vz m/s). Returns (code, gps): code 0 no HIL_SENSOR
    (not ours), 1 good, 3 a value non-finite or beyond what it can be (in_range); gps whether a
    fix came with it."""
    o = 0
    sensor = False
    gps = False
    out[HSQ_OUT] = 0.0
    while o < len(buf):
        mid, n, end = _frame(buf, o)
        if mid < 0:
            return 0, False
        if mid == SEN_ID:
            _payload(buf, o, n, pay, SEN_SIZE)
            out[0] = np.float64(_get_u64(pay, 0))
            f = _f32(pay, 8, 60)
            for i in range(13):
                out[1 + i] = np.float64(f[i])
            out[14] = np.float64(_get_int(pay, 60, 4, False))
            out[15] = 0.0
            sensor = True
        elif mid == GPS_ID:
            _payload(buf, o, n, pay, GPS_SIZE)
            out[16] = np.float64(_get_u64(pay, 0))
            out[17] = _get_int(pay, 8, 4, True) * 1e-7
            out[18] = _get_int(pay, 12, 4, True) * 1e-7
            out[19] = _get_int(pay, 16, 4, True) * 1e-3
            out[20] = _get_int(pay, 20, 2, False) * 0.01
            out[21] = _get_int(pay, 22, 2, False) * 0.01
            for i in range(3):
                out[22 + i] = _get_int(pay, 26 + 2 * i, 2, True) * 0.01
            out[25] = np.float64(pay[34])
            out[26] = np.float64(pay[35])
            gps = True
        elif mid == HSQ_ID:
            _payload(buf, o, n, pay, HSQ_SIZE)
            f = _f32(pay, 8, 36)
            for i in range(7):
                out[HSQ_OUT + 1 + i] = np.float64(f[i])
            out[HSQ_OUT + 8] = _get_int(pay, 36, 4, True) * 1e-7
            out[HSQ_OUT + 9] = _get_int(pay, 40, 4, True) * 1e-7
            out[HSQ_OUT + 10] = _get_int(pay, 44, 4, True) * 1e-3
            for i in range(3):
                out[HSQ_OUT + 11 + i] = _get_int(pay, 48 + 2 * i, 2, True) * 0.01
            out[HSQ_OUT] = 1.0
        o = end
    if not sensor:
        return 0, False
    for i in range(1, 14):
        if not np.isfinite(out[i]):
            return 3, gps
    if not in_range(out, gps):
        return 3, gps
    return 1, gps


@kernel(inline=True)
def _within(v, lo, hi):
    return lo <= v <= hi        # False for NaN


@kernel
def in_range(out, gps):
    """Whether unpack_sensors's values lie within what they can be (the module's limits): the
    time within TIME_MAX_US, HIL_SENSOR's readings, HIL_GPS's position and the ground truth's
    quaternion, rates and position when they came."""
    if not _within(out[0], 0.0, float(TIME_MAX_US)):
        return False
    for i in range(3):
        if not (_within(out[1 + i], -ACC_MAX, ACC_MAX) and _within(out[4 + i], -RATE_MAX, RATE_MAX)
                and _within(out[7 + i], -MAG_MAX, MAG_MAX)):
            return False
    if not (_within(out[10], PRESS_MIN, PRESS_MAX) and _within(out[11], -DIFF_MAX, DIFF_MAX)
            and _within(out[12], ALT_MIN, ALT_MAX) and _within(out[13], TEMP_MIN, TEMP_MAX)):
        return False
    if gps and not (_within(out[17], -90.0, 90.0) and _within(out[18], -180.0, 180.0)
                    and _within(out[19], ALT_MIN, ALT_MAX)):
        return False
    if out[HSQ_OUT] != 0.0:
        q2 = 0.0
        for i in range(4):
            q = out[HSQ_OUT + 1 + i]
            if not _within(q, -Q_NORM_MAX, Q_NORM_MAX):
                return False
            q2 += q * q
        if not _within(q2, Q_NORM_MIN * Q_NORM_MIN, Q_NORM_MAX * Q_NORM_MAX):
            return False
        for i in range(3):
            if not _within(out[HSQ_OUT + 5 + i], -RATE_MAX, RATE_MAX):
                return False
        if not (_within(out[HSQ_OUT + 8], -90.0, 90.0) and _within(out[HSQ_OUT + 9], -180.0, 180.0)
                and _within(out[HSQ_OUT + 10], ALT_MIN, ALT_MAX)):
            return False
    return True


SENSOR_OUT = 41


def parse_sensors(buf: bytes):
    """A datagram's sensor messages -> (time_usec, the values of unpack_sensors, gps) or None
    (not a sensor datagram); ValueError for non-finite values."""
    out = np.zeros(SENSOR_OUT)
    code, gps = unpack_sensors(np.frombuffer(buf, np.uint8), _RX, out)
    if code == 0:
        return None
    if code == 3:
        raise ValueError("HIL_SENSOR, HIL_GPS or HIL_STATE_QUATERNION carries a non-finite or out-of-range value")
    return int(out[0]), out, gps


_RX = np.zeros(80, np.uint8)
RX = _RX                        # (a kernel's parse scratch: fc/exchange.py)
