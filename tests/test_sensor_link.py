"""The sensor messages of PX4's simulator interface (fc/common/sensorcodec.py): HIL_SENSOR,
HIL_GPS and HIL_STATE_QUATERNION packed byte for byte as pymavlink packs them, integer fields
rounded and limited (never wrapped), parsed back from one datagram."""
import math

import numpy as np
import pytest

from fc.common import hil, sensorcodec as sc


def _frames(*parts):
    out = np.zeros(sc.MAX_DATAGRAM, np.uint8)
    pay = np.zeros(80, np.uint8)
    o = 0
    for seq, f in enumerate(parts):
        o = f(out, o, pay, seq)
    return out[:o].tobytes()


ACC, GYRO, MAG, BARO = (0.1, -0.2, -9.81), (0.01, 0.02, -0.03), (0.21, 0.01, 0.43), (955.1, 488.3, 11.8)


def test_the_three_messages_are_pymavlinks():
    mav, sink = hil.make_mav(1, 25)
    buf = _frames(lambda out, o, pay, seq: sc.pack_gps(out, o, pay, seq, 1, 25, 123000, 47.3977421, 8.5455941,
                                                        488.25, (1.234, -0.5, 0.02), 0.8, 1.2),
                  lambda out, o, pay, seq: sc.pack_state_quaternion(out, o, pay, seq, 1, 25, 124000, (1.0, 0.0, 0.0, 0.0),
                                                                    GYRO, 47.4, 8.5, 490.0, (1.0, 2.0, -0.5), ACC),
                  lambda out, o, pay, seq: sc.pack_sensor(out, o, pay, seq, 1, 25, 125000, ACC, GYRO, MAG, BARO, 0x1FFF))
    ref = b""
    mav.seq = 0
    vel = (1.234, -0.5, 0.02)
    cog = round(math.degrees(math.atan2(vel[1], vel[0])) % 360 * 100)
    mav.send(mav.hil_gps_encode(123000, 3, 473977421, 85455941, 488250, 80, 120, round(math.hypot(1.234, 0.5) * 100),
                                123, -50, 2, cog, 10, 0, 0))
    ref += sink.buf
    mav.send(mav.hil_state_quaternion_encode(124000, [1.0, 0.0, 0.0, 0.0], *GYRO, 474000000, 85000000, 490000,
                                             100, 200, -50, 229, 229, 10, -20, -1000))
    ref += sink.buf
    mav.send(mav.hil_sensor_encode(125000, *ACC, *GYRO, *MAG, BARO[0], 0.0, BARO[1], BARO[2], 0x1FFF, 0))
    ref += sink.buf
    assert buf == ref
    tu, v, gps = sc.parse_sensors(buf)
    assert tu == 125000 and gps and v[14] == 0x1FFF
    assert list(v[1:4]) == [float(np.float32(a)) for a in ACC] and v[11] == 0.0
    assert v[17] == pytest.approx(47.3977421, abs=1e-7) and v[19] == 488.25 and v[22] == 1.23


def test_integers_are_limited_not_wrapped():
    buf = _frames(lambda out, o, pay, seq: sc.pack_gps(out, o, pay, seq, 1, 25, 1, 91.0, 200.0, 1e9,
                                                        (1e6, -1e6, 1e6), 1e9, -5.0),
                  lambda out, o, pay, seq: sc.pack_sensor(out, o, pay, seq, 1, 25, 2, ACC, GYRO, MAG, BARO, 7))
    mav, _ = hil.make_mav(1, 25)
    g = [m for m in mav.parse_buffer(buf) if m.get_type() == "HIL_GPS"][0]
    assert (g.lat, g.lon, g.alt, g.eph, g.epv) == (900000000, 1800000000, 2147483647, 65535, 0)
    assert (g.vn, g.ve, g.vd, g.vel) == (32767, -32768, 32767, 65534)


def test_a_datagram_without_a_sensor_frame_is_not_ours_and_nan_is_refused():
    assert sc.parse_sensors(b"\xfd\x01junk") is None
    only_gps = _frames(lambda out, o, pay, seq: sc.pack_gps(out, o, pay, seq, 1, 25, 1, 47.0, 8.0, 400.0,
                                                             (0.0, 0.0, 0.0), 1.0, 1.0))
    assert sc.parse_sensors(only_gps) is None
    bad = _frames(lambda out, o, pay, seq: sc.pack_sensor(out, o, pay, seq, 1, 25, 2, (math.nan, 0.0, 0.0),
                                                          GYRO, MAG, BARO, 7))
    with pytest.raises(ValueError, match="non-finite"):
        sc.parse_sensors(bad)
    ok = _frames(lambda out, o, pay, seq: sc.pack_sensor(out, o, pay, seq, 1, 25, 2, ACC, GYRO, MAG, BARO, 7))
    assert sc.parse_sensors(ok + b"\x00")  is None          # trailing garbage: not a clean datagram
