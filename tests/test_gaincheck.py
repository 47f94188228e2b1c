"""The FC's pre-arm gain check (fc/gaincheck.py): exact, solver-free, said to the ground station,
and enforced at arming."""
import struct
import timeit

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as R

from fc import gaincheck
from fc.param_table import defaults


def _int(v):
    return struct.unpack("<f", struct.pack("<i", v))[0]


def test_the_paper_gains_pass_and_every_controller_is_checked():
    for ctrl in range(5):
        r = gaincheck.check(defaults(CTRL_TYPE=ctrl))
        assert r["ok"] and not r["failed"] and r["text"].startswith("Gains certified")
        assert r["loops"]["z"]["decay"] == pytest.approx(1.8177, abs=1e-3)
    y = gaincheck.check(defaults())["loops"]["y"]
    assert y["ok"] and not y["certified"] and y["decay"] == pytest.approx(0.4384, abs=1e-4)


def test_linear_parts_of_the_asmc_and_hinf():
    g = gaincheck.nominal_gains(defaults(CTRL_TYPE=3, THE_AS_LAM=2.0, THE_AS_KS=3.0))
    assert g["theta"] == pytest.approx((6.0, 3.0))
    g = gaincheck.nominal_gains(defaults(CTRL_TYPE=4, PHI_HI_A=2.4, PHI_HI_B=1.2, VEH_J_PHI=1.2))
    assert g["phi"] == pytest.approx((2.0, 2.0)) and g["z"] == pytest.approx((11.0762, 7.9104), abs=1e-4)


def test_the_decay_is_the_slowest_pole():
    rng = np.random.default_rng(0)
    for _ in range(200):
        k1, k2 = rng.uniform(-5, 50), rng.uniform(-5, 30)
        poles = np.roots([1.0, k2, k1])
        assert gaincheck.decay(k1, k2) == pytest.approx(-poles.real.max(), abs=1e-6)


@pytest.mark.parametrize("over, failed", [
    ({"THE_K1": 1.0, "THE_K2": 0.1}, ["theta"]),         # too slow for alpha / 2
    ({"Z_K2": 0.0}, ["z"]),                               # undamped
    ({"LMI_ALPHA": 4.0}, ["z", "phi", "theta", "psi"]),   # Table 2 certified only below 3.64
    ({"X_K2": 0.0}, ["x"]),                               # the outer loop must be stable
    ({"CTRL_TYPE": 3, "PSI_AS_KS": 0.5}, ["psi"]),        # the ASMC's own gains
])
def test_failing_gains(over, failed):
    r = gaincheck.check(defaults(**over))
    assert not r["ok"] and r["failed"] == failed and r["text"].startswith("Preflight Fail")
    for f in failed:
        assert f in r["text"]


def test_the_check_agrees_with_the_lmi():
    """Away from the boundary; near it the ground station's certificate also asks for a margin
    (gcs/design/lmi.py: t / eps >= 0.001), which the FC's exact feasibility test does not."""
    from gcs.design.lmi import verify
    for k1, k2, a in ((11.0762, 7.9104, 3.2), (11.0762, 7.9104, 3.8), (3.0, 1.0, 0.5), (3.0, 1.0, 1.1)):
        p = defaults(Z_K1=k1, Z_K2=k2, LMI_ALPHA=a)
        assert gaincheck.check(p)["loops"]["z"]["ok"] == verify(k1, k2, a, 0.05)["certified"]


def test_it_takes_microseconds():
    p = defaults()
    n = 500
    us = timeit.timeit(lambda: gaincheck.check(p), number=n) / n * 1e6
    print(f"gain check: {us:.1f} us")       # a figure, not an assertion on speed
    assert gaincheck.check(p)["ok"]




def test_fc_warns_refuses_to_arm_and_says_so(fc):
    fc.send(fc.gs.param_set_encode(1, 1, b"THE_K1", 1.0, R.MAV_PARAM_TYPE_REAL32))
    texts = fc.texts(fc.new())
    assert any(t.startswith("Preflight Fail") for t in texts), texts
    assert fc.command(R.MAV_CMD_COMPONENT_ARM_DISARM, 1) == R.MAV_RESULT_DENIED
    assert any("Arming denied" in t for t in fc.texts(fc.new()))
    assert not fc.cmdr.armed
    # asked on demand (MAV_CMD_RUN_PREARM_CHECKS) it says the verdict again
    assert fc.command(R.MAV_CMD_RUN_PREARM_CHECKS) == R.MAV_RESULT_ACCEPTED
    assert any(t.startswith("Preflight Fail") for t in fc.texts(fc.new()))
    # SYS_STATUS: the pre-arm bit present and enabled, not healthy
    fc.command(R.MAV_CMD_REQUEST_MESSAGE, R.MAVLINK_MSG_ID_SYS_STATUS)
    st = [m for m in fc.new() if m.get_type() == "SYS_STATUS"][-1]
    bit = R.MAV_SYS_STATUS_PREARM_CHECK
    assert st.onboard_control_sensors_present & bit and not st.onboard_control_sensors_health & bit
    # good gains again: said once, arming allowed, the bit healthy
    fc.send(fc.gs.param_set_encode(1, 1, b"THE_K1", 11.0762, R.MAV_PARAM_TYPE_REAL32))
    assert any(t.startswith("Gains certified") for t in fc.texts(fc.new()))
    fc.command(R.MAV_CMD_REQUEST_MESSAGE, R.MAVLINK_MSG_ID_SYS_STATUS)
    st = [m for m in fc.new() if m.get_type() == "SYS_STATUS"][-1]
    assert st.onboard_control_sensors_health & bit
    assert fc.command(R.MAV_CMD_COMPONENT_ARM_DISARM, 1) == R.MAV_RESULT_ACCEPTED


def test_warn_only_and_force(fc):
    fc.send(fc.gs.param_set_encode(1, 1, b"Z_K2", 0.0, R.MAV_PARAM_TYPE_REAL32))
    assert fc.command(R.MAV_CMD_COMPONENT_ARM_DISARM, 1, 21196) == R.MAV_RESULT_ACCEPTED   # force
    assert any("Arming forced" in t for t in fc.texts(fc.new()))
    fc.command(R.MAV_CMD_COMPONENT_ARM_DISARM, 0, 21196)
    fc.send(fc.gs.param_set_encode(1, 1, b"LMI_ARM_CHK", _int(0), R.MAV_PARAM_TYPE_INT32))
    fc.new()
    assert fc.command(R.MAV_CMD_COMPONENT_ARM_DISARM, 1) == R.MAV_RESULT_ACCEPTED        # warn only
    assert fc.command(R.MAV_CMD_RUN_PREARM_CHECKS) == R.MAV_RESULT_DENIED                  # armed


def test_a_stored_failing_set_is_said_at_start():
    from fake_fc import FakeFC
    from fc.param_table import ParamStore
    p = ParamStore()
    p.set("PHI_K1", 0.5)
    f = FakeFC(params=p)
    f.step(1)
    said = "".join(f.texts(f.new()))            # one STATUSTEXT in 50-character chunks
    assert said.startswith("Preflight Fail") and "phi k=(0.5,7.91) decays 0.0637/s" in said
