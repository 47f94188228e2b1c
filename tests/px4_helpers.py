"""PX4 SITL (../shared/sims/px4-sitl, a build no one here wrote) in our simulator, for the tests
that fly it: where it is, a started pair (gcs.link.px4_sitl) whose pre-flight checks have passed."""
import contextlib
import os
import time

import pytest

from e2e_helpers import ROOT

PX4 = os.path.join(ROOT, "..", "shared", "sims", "px4-sitl", "run")
needs_px4 = pytest.mark.skipif(not os.path.exists(PX4), reason="PX4 SITL is not here (../shared/sims/px4-sitl)")
PREARM_OK = 0x10000000          # SYS_STATUS health: MAV_SYS_STATUS_PREARM_CHECK


def wait_armable(sim, timeout=120.0):
    """The parameters gcs experiment --px4 sets once PX4 runs (gcs.runs.px4.LIVE_PARAMS: the GPS
    delay and barometer noise our estimator assumes), then until PX4's SYS_STATUS says its
    pre-arm checks pass (our simulated GPS's white noise trips its stationary drift checks for a
    while after boot); on PX4's payload link (14280 + i): PX4 answers one partner per UDP link,
    the first it hears, and the ground station's and the API's links are the clients' under test."""
    from pymavlink import mavutil
    from gcs.runs.px4 import LIVE_PARAMS
    m = mavutil.mavlink_connection(f"udpout:127.0.0.1:{14280 + sim.instance}", source_system=254)
    try:
        end = time.monotonic() + timeout
        for name, v in LIVE_PARAMS.items():
            while True:
                m.mav.param_set_send(sim.sysid, 1, name.encode(), v, mavutil.mavlink.MAV_PARAM_TYPE_REAL32)
                r = m.recv_match(type="PARAM_VALUE", blocking=True, timeout=1.0)
                if r is not None and r.param_id == name and abs(r.param_value - v) < 1e-6:
                    break
                sim.alive()
                assert time.monotonic() < end, f"PX4 did not take {name} = {v}"
        while time.monotonic() < end:
            sim.alive()
            m.mav.heartbeat_send(6, 8, 0, 0, 0)
            s = m.recv_match(type="SYS_STATUS", blocking=True, timeout=1.0)
            if s is not None and s.onboard_control_sensors_health & PREARM_OK:
                return
        raise AssertionError(f"PX4's pre-arm checks did not pass within {timeout:g} s")
    finally:
        m.close()


def arm(m, sysid, within=90.0):
    """MAV_CMD_COMPONENT_ARM_DISARM to PX4 over the pymavlink connection m, retried while PX4
    says "temporarily rejected" or does not answer (its pre-arm health can flap for a while after
    first passing, on our simulated receiver's noise), within a bound; the last ACK's result."""
    from pymavlink import mavutil
    end = time.monotonic() + within
    while True:
        m.mav.command_long_send(sysid, 1, mavutil.mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
        ack = m.recv_match(type="COMMAND_ACK", blocking=True, timeout=5, condition="COMMAND_ACK.command == 400")
        if ack is not None and ack.result == 0:
            return 0
        if time.monotonic() > end:
            return None if ack is None else ack.result
        m.mav.heartbeat_send(6, 8, 0, 0, 0)
        time.sleep(1.0)


@contextlib.contextmanager
def px4_in_our_sim(tmp_path, speed=2.0, sitl="sitl_iris_sensors.yaml", wind=False):
    """PX4 flying the Iris with its sensors in `sitl --px4`, paced at `speed` (None: as fast as
    PX4 answers), EKF2's height on the barometer alone (gcs.runs.px4.SET_PARAMS, as gcs
    experiment --px4 flies it); yields the running pair once armable;
    tmp_path gets truth.npy, sitl.log, px4.log."""
    from gcs.link.px4_sitl import Px4InOurSim
    from gcs.runs.px4 import SET_PARAMS
    sim = Px4InOurSim(PX4, os.path.join(ROOT, "configs", sitl), workdir=str(tmp_path / "px4"), seed=1, speed=speed,
                      truth=str(tmp_path / "truth.npy"),
                      sitl_args=() if wind else ("--no-wind",), sitl_out=str(tmp_path / "sitl.log"),
                      px4_out=str(tmp_path / "px4.log"), params=SET_PARAMS)
    os.makedirs(sim.workdir, exist_ok=True)
    sim.start()
    try:
        sim.wait_running()
        wait_armable(sim)
        yield sim
    finally:
        sim.stop()
