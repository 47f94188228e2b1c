"""No value inside its declared range can crash the autopilot or make the simulated state
non-finite (tests/closed_loop.py: the FC's node flying the real simulator): every parameter at
each end of its range, random sets of them at their ends, and every served message with finite
but extreme values (the edges of float32 and of every integer width) while the vehicle flies.
After each: no handler failed, the simulator took every answer, the state is finite."""
import math
import os

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from closed_loop import Loop
from fake_fc import R
from fc.param_table import PARAMS, ParamError, ParamStore
from test_fuzz import CLASSES, COMMANDS, SERVED, field

NAN = math.nan
EXTREME = [3.4e38, -3.4e38, 3e38, 1e38, -1e38, 1e30, -1e30, 1e20, 1e10, -1e10, 1e6, -1e6, 9.9e5,
           36000.0, 21196.0, 488.0, 491.0, 6.0, 4.0, 3.0, 2.0, 1.0, 0.5, 0.0, -0.0, -1.0, 1e-30, 1e-45]
FINITE = st.one_of(st.sampled_from(EXTREME), st.floats(width=32, allow_nan=False, allow_infinity=False))


def _fly(loop, steps=3000):
    """Take off to 3 m (arming in TAKEOFF), then fly on; what the loop saw."""
    fc = loop.fc
    loop.step(5)
    fc.command(R.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, NAN, NAN, NAN, 491.0)
    fc.command(R.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    loop.step(steps)


def _check(loop):
    assert loop.fc.node.router.errors == 0, "".join(loop.fc.texts(loop.fc.all()))[-600:]
    assert loop.unusable == 0                       # every answer finite, for the step it answered
    assert loop.finite(), loop.sim.state


def _store(**values):
    s = ParamStore()
    for k, v in values.items():
        s.set(k, v)
    from fc.control import FlightController
    FlightController(s.gains())         # raises ValueError if the values make no controller
    return s


@pytest.mark.slow
@pytest.mark.parametrize("end", ["min", "max"])
def test_every_parameter_at_each_end_of_its_range_flies(end):
    refused = []
    for p in PARAMS:
        try:
            store = _store(**{p.name: getattr(p, end)})
        except (ParamError, ValueError) as e:          # refused with a reason: the FC keeps its own
            refused.append(f"{p.name}: {e}")
            continue
        loop = Loop(store)
        _fly(loop, 2500)
        _check(loop)
    assert len(refused) < len(PARAMS) // 4, refused


@settings(max_examples=int(os.environ.get("EXTREME_EXAMPLES", 40)), deadline=None,
          suppress_health_check=list(HealthCheck))
@given(data=st.data())
def test_random_sets_of_parameters_at_their_ends_fly(data):
    chosen = data.draw(st.lists(st.sampled_from(PARAMS), min_size=2, max_size=12, unique_by=lambda p: p.name))
    values = {p.name: data.draw(st.sampled_from([p.min, p.max, p.default])) for p in chosen}
    try:
        store = _store(**values)
    except (ParamError, ValueError):
        return
    loop = Loop(store)
    _fly(loop, 1500)
    _check(loop)


def _edges(lo, hi):
    """An integer field's edges, and values the FC reads (a home at the pole's latitude)."""
    edges = [v for v in (lo, hi, lo + 1, hi - 1, 0, 1, 2 ** 31 - 1, 473977420, 899999999) if lo <= v <= hi]
    return st.sampled_from(edges) | st.integers(lo, hi)


@st.composite
def extreme_message(draw):
    name = draw(st.sampled_from(SERVED))
    cls = CLASSES[name]
    m = cls(*[draw(field(t, n, FINITE, _edges)) for t, n in zip(cls.fieldtypes, cls.array_lengths)])
    if hasattr(m, "target_system"):
        m.target_system, m.target_component = 1, draw(st.sampled_from([0, 1]))
    if name in ("COMMAND_LONG", "COMMAND_INT"):
        m.command = draw(st.sampled_from(COMMANDS))
    if name == "PARAM_SET":
        p = draw(st.sampled_from(PARAMS))
        m.param_id, m.param_type = p.name.encode(), p.type
    if name == "SET_POSITION_TARGET_LOCAL_NED":
        m.coordinate_frame, m.type_mask = R.MAV_FRAME_LOCAL_NED, draw(st.sampled_from([0, 0xDF8, 0xFC7, 0x9F8]))
    if name in ("MISSION_ITEM", "MISSION_ITEM_INT", "MISSION_COUNT", "MISSION_REQUEST_INT"):
        m.mission_type = 0
        if hasattr(m, "seq"):
            m.seq = 0
        if hasattr(m, "count"):
            m.count = draw(st.integers(1, 3))
    return m


@pytest.fixture(scope="module")
def flying():
    loop = Loop()
    _fly(loop, 2000)
    return loop


@settings(max_examples=int(os.environ.get("FUZZ_EXAMPLES", 400)), deadline=None,
          suppress_health_check=list(HealthCheck))
@given(msgs=st.lists(extreme_message(), min_size=1, max_size=6))
def test_extreme_finite_values_in_every_served_message_keep_the_fc_flying(flying, msgs):
    loop = flying
    fc = loop.fc
    fc.gcs.sent.clear()
    fc.read = 0
    for m in msgs:
        try:
            fc.send(m)
        except (TypeError, OverflowError, ValueError, __import__("struct").error):
            continue                    # not a packable message: nothing reaches the FC
        loop.step(40)
    _check(loop)
    c = fc.cmdr
    ref = c.flight.ref_flat
    assert ref is None or all(math.isfinite(v) for v in ref), ref
    assert all(math.isfinite(v) for v in c.home_local)
    if not c.armed and loop.sim.landed:             # keep the vehicle flying for the next example
        fc.command(R.MAV_CMD_DO_SET_MODE, 1, 4, 3)
        fc.command(R.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, NAN, NAN, NAN, NAN)
        fc.command(R.MAV_CMD_COMPONENT_ARM_DISARM, 1)
        loop.step(200)
