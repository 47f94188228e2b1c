import math
import random

import pytest
from pymavlink.dialects.v20 import common as mavlink

from fc.common import frames, hil


def _rand_state(r):
    return [r.uniform(-10, 10), r.uniform(-10, 10), r.uniform(0, 10),
            r.uniform(-3, 3), r.uniform(-3, 3), r.uniform(-3, 3),
            r.uniform(-1.2, 1.2), r.uniform(-1.2, 1.2), r.uniform(-3, 3),
            r.uniform(-2, 2), r.uniform(-2, 2), r.uniform(-2, 2)]


def test_ned_mapping():
    st = frames.state_to_ned([1, 2, 3, 0.1, 0.2, 0.3, 0, 0, 0, 0, 0, 0])
    assert st["pos"] == (1, -2, -3)
    assert st["vel"] == (0.1, -0.2, -0.3)
    assert frames.euler_to_ned(0.1, 0.2, 0.3) == (0.1, -0.2, -0.3)


def test_rotation_consistency():
    # the z-up thrust direction (eq. 1) equals the NED body -z axis rotated by the NED attitude
    r = random.Random(1)
    for _ in range(50):
        phi, th, psi = r.uniform(-1, 1), r.uniform(-1, 1), r.uniform(-3, 3)
        zup = (math.sin(phi) * math.sin(psi) + math.cos(phi) * math.cos(psi) * math.sin(th),
               math.cos(phi) * math.sin(th) * math.sin(psi) - math.cos(psi) * math.sin(phi),
               math.cos(th) * math.cos(phi))
        q = frames.euler_to_quat(*frames.euler_to_ned(phi, th, psi))
        w, x, y, z = q
        # third column of the rotation matrix, negated (thrust along body -z FRD)
        col = (2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y))
        ned = tuple(-c for c in col)
        assert frames.pos_from_ned(*ned) == pytest.approx(zup, abs=1e-12)


def test_state_round_trip():
    r = random.Random(2)
    for _ in range(200):
        s = _rand_state(r)
        st = frames.state_to_ned(s)
        back = frames.state_from_ned(st["pos"], st["vel"], st["q"], st["rates"])
        assert back == pytest.approx(s, abs=1e-9)


def test_hil_messages_round_trip_float32():
    r = random.Random(3)
    mav, sink = hil.make_mav(1, 25)
    rx, _ = hil.make_mav(1, 1)
    for _ in range(50):
        s = _rand_state(r)
        buf = hil.encode_state(mav, sink, 123456, s)
        (m,) = rx.parse_buffer(buf)
        t, back = hil.decode_state(m)
        assert t == 123456
        assert back == pytest.approx(s, abs=2e-5, rel=2e-6)
        u = (r.uniform(0, 30), r.uniform(-5, 5), r.uniform(-5, 5), r.uniform(-5, 5))
        (m,) = rx.parse_buffer(hil.encode_controls(mav, sink, 99, u, True))
        t, ub, armed = hil.decode_controls(m)
        assert t == 99 and armed and ub == pytest.approx(u, rel=1e-6, abs=1e-6)


def test_hil_rejects_bad_messages():
    mav, sink = hil.make_mav(1, 25)
    s = [0.0] * 12
    s[0] = float("nan")
    (m,) = mav.parse_buffer(hil.encode_state(mav, sink, 1, s)) or [None]
    with pytest.raises(ValueError):
        hil.decode_state(m)
    msg = mav.odometry_encode(1, mavlink.MAV_FRAME_BODY_FRD, mavlink.MAV_FRAME_BODY_FRD, 0, 0, 0,
                              [1, 0, 0, 0], 0, 0, 0, 0, 0, 0, [0] * 21, [0] * 21)
    mav.send(msg)
    (m,) = mav.parse_buffer(sink.buf)
    with pytest.raises(ValueError, match="frames"):
        hil.decode_state(m)


def test_link_counts_garbage():
    from fc.common.link import UdpLink, parse_endpoint
    a = UdpLink("udpin:127.0.0.1:0", 1, 1)
    import socket
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.sendto(b"\xfd\x09garbage-not-mavlink", ("127.0.0.1", a.local_port))
    import time
    time.sleep(0.05)
    assert a.recv() == []
    with pytest.raises(ValueError):
        parse_endpoint("tcp:1.2.3.4")
    with pytest.raises(ValueError):
        parse_endpoint("udpout:127.0.0.1:notaport")


def test_lean_codec_matches_pymavlink_byte_for_byte():
    from fc.common import hilcodec
    r = random.Random(5)
    mav, sink = hil.make_mav(1, 25)
    rx, _ = hil.make_mav(1, 1)
    codec = hilcodec.Codec(1, 25)
    for k in range(300):
        s = _rand_state(r)
        tu = r.randrange(0, 2 ** 40)
        a = hil.encode_state(mav, sink, tu, s)
        b = codec.state(tu, s)
        assert a == b
        assert hilcodec.parse_state(b) == hil.decode_state(rx.parse_buffer(a)[0])
        u = (r.uniform(0, 30), r.uniform(-5, 5), r.uniform(-5, 5), r.uniform(-5, 5))
        armed = bool(k % 2)
        a = hil.encode_controls(mav, sink, tu, u, armed)
        b = codec.controls(tu, u, armed)
        assert a == b
        assert hilcodec.parse_controls(b) == hil.decode_controls(rx.parse_buffer(a)[0])
    zero = codec.controls(0, (0.0, 0.0, 0.0, 0.0), False)     # everything truncated but 1 byte
    assert zero == hil.encode_controls(mav, sink, 0, (0.0, 0.0, 0.0, 0.0), False)
    assert hilcodec.parse_controls(zero)[1] == (0.0, 0.0, 0.0, 0.0)
    assert hilcodec.parse_state(b"\xfe\x09garbage") is None
    bad = bytearray(codec.state(1, [0.0] * 12))
    bad[-1] ^= 0xFF                                            # CRC broken
    assert hilcodec.parse_state(bytes(bad)) is None


def test_telemetry_packer_matches_pymavlink_byte_for_byte():
    """The FC's lean packer for its streams gives pymavlink's frames and shares its sequence."""
    from fc.telemetry_format import Packer
    mav, sink = hil.make_mav(1, 1)
    names = ["LOCAL_POSITION_NED", "ATTITUDE", "POSITION_TARGET_LOCAL_NED", "ATTITUDE_TARGET",
             "DEBUG_FLOAT_ARRAY", "GLOBAL_POSITION_INT"]
    pk = Packer(mav, names)
    r = random.Random(1)
    for k in range(300):
        f = [r.uniform(-10, 10) for _ in range(60)]
        if k % 7 == 0:
            f = [0.0] * 60                      # trailing-zero truncation
        cases = [("LOCAL_POSITION_NED", (k, *f[:6])), ("ATTITUDE", (k, *f[:6])),
                 ("POSITION_TARGET_LOCAL_NED", (k, 1, 0, *f[:11])),
                 ("ATTITUDE_TARGET", (k, 0, f[:4], *f[4:8])),
                 ("DEBUG_FLOAT_ARRAY", (k * 1000, b"CTRL", 1, f[:58])),
                 ("GLOBAL_POSITION_INT", (k, 473977420, -85455940, 500000, 1234, -5, 7, 100, 35999))]
        for name, args in cases:
            seq = mav.seq
            a = pk.frame(name, *args)
            assert mav.seq == (seq + 1) % 256
            mav.seq = seq
            mav.send(getattr(mav, name.lower() + "_encode")(*args))
            assert a == sink.buf, name


def test_codec_kernels_survive_malformed_datagrams():
    """Truncated, corrupted and random datagrams: None or ValueError, never a crash (the
    compiled codec does no bounds checks of its own, so every length is checked first)."""
    from fc.common import hilcodec
    from sitl.config import load
    from sitl.simulator import Simulator
    r = random.Random(9)
    codec = hilcodec.Codec(1, 25)
    good = [codec.state(123456, [0.1] * 12), codec.controls(0, (15.0, 0.1, 0.2, 0.3), True)]
    sim = Simulator(load(None), seed=1)
    for k in range(4000):
        base = bytearray(good[k % 2])
        kind = k % 4
        if kind == 0:
            d = bytes(base[:r.randrange(len(base))])                    # truncated
        elif kind == 1:
            for _ in range(r.randrange(1, 4)):
                base[r.randrange(len(base))] = r.randrange(256)         # corrupted bytes
            d = bytes(base)
        elif kind == 2:
            base[1] = r.randrange(256)                                   # wrong length byte
            d = bytes(base)
        else:
            d = bytes(r.randrange(256) for _ in range(r.randrange(300)))  # noise
        for parse in (hilcodec.parse_state, hilcodec.parse_controls):
            try:
                parse(d)
            except ValueError:
                pass
        code, frame = sim.exchange(d, codec)
        assert code in (0, 1, 3, 4)
