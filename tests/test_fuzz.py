"""Fuzzing the FC's message handling (hypothesis): every message the FC serves, with every
field drawn over its whole type (NaN, infinities, huge and negative numbers, any bytes), and
raw bytes into the link's parser. No handler may fail on its input (the router counts one
that does: Router.errors), and the vehicle's state stays one it can fly."""
import math
import os
import struct

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from fake_fc import HOVER, R, FakeFC
from fc.common.link import UdpLink
from fc.modes import MODE_NAMES

INTS = {"uint8_t": (0, 255), "int8_t": (-128, 127), "uint16_t": (0, 65535), "int16_t": (-32768, 32767),
        "uint32_t": (0, 2 ** 32 - 1), "int32_t": (-2 ** 31, 2 ** 31 - 1), "uint64_t": (0, 2 ** 64 - 1),
        "int64_t": (-2 ** 63, 2 ** 63 - 1)}
F32 = st.one_of(st.floats(width=32, allow_nan=True, allow_infinity=True),
                st.sampled_from([0.0, 1.0, -1.0, 21196.0, 1e30, -1e30, 1e7, 4.0, 6.0, 3.0]))


def _ints(lo, hi):
    return st.one_of(st.integers(lo, hi), st.sampled_from([lo, hi, 0, 1]))


def field(ftype, alen, floats=F32, ints=_ints):
    """A strategy for one field of a MAVLink message (its C type, its array length): floats and
    ints(lo, hi) give the values (test_extremes.py draws finite extremes with them)."""
    if ftype == "char":
        return st.binary(max_size=alen or 1)
    one = floats if ftype in ("float", "double") else ints(*INTS[ftype])
    return st.lists(one, min_size=alen, max_size=alen) if alen else one


_R = FakeFC().node.router
SERVED = sorted(_R.messages)
COMMANDS = sorted(_R.commands)
CLASSES = {R.mavlink_map[i].msgname: R.mavlink_map[i] for i in R.mavlink_map}


@st.composite
def message(draw):
    name = draw(st.sampled_from(SERVED))
    cls = CLASSES[name]
    vals = [draw(field(t, n)) for t, n in zip(cls.fieldtypes, cls.array_lengths)]
    m = cls(*vals)
    if hasattr(m, "target_system") and draw(st.integers(0, 3)):
        m.target_system, m.target_component = 1, draw(st.sampled_from([0, 1]))   # mostly for us
    if name in ("COMMAND_LONG", "COMMAND_INT") and draw(st.integers(0, 3)):
        m.command = draw(st.sampled_from(COMMANDS))                   # mostly commands it knows
    if name in ("MISSION_ITEM", "MISSION_ITEM_INT", "MISSION_COUNT", "MISSION_REQUEST_INT") and \
            draw(st.booleans()):
        m.mission_type = 0
        if hasattr(m, "seq"):
            m.seq = draw(st.integers(0, 3))
    return m


@pytest.fixture(scope="module")
def fc():
    f = FakeFC()
    f.step(1)
    return f


@pytest.mark.slow
@settings(max_examples=int(os.environ.get("FUZZ_EXAMPLES", 1000)), deadline=None, suppress_health_check=list(HealthCheck))
@given(msgs=st.lists(message(), min_size=1, max_size=8), air=st.booleans())
def test_no_message_makes_a_handler_fail(fc, msgs, air):
    state = (2.0, 3.0, 2.0) + (0.0,) * 9 if air else tuple(HOVER)
    errors = fc.node.router.errors
    fc.gcs.sent.clear()                 # keep what is parsed per example small
    fc.read = 0
    for m in msgs:
        try:
            fc.send(m)
        except (struct.error, TypeError, OverflowError, ValueError):
            continue                    # not a packable message: nothing reaches the FC
        fc.step(2, state)
    texts = "".join(fc.texts(fc.new("STATUSTEXT")))
    assert fc.node.router.errors == errors, texts[max(0, texts.find(" rejected: ") - 40):][:300]
    c = fc.cmdr
    assert c.mode in MODE_NAMES and all(math.isfinite(v) for v in c.home_local)


@settings(max_examples=300, deadline=None)
@given(data=st.binary(max_size=600))
def test_any_bytes_parse_to_nothing_or_messages(data):
    link = UdpLink("udpout:127.0.0.1:9", 1, 1)
    try:
        out = link.parse(data)
        assert all(m.get_type() != "BAD_DATA" for m in out)
    finally:
        link.close()
