"""PX4's local frame and ours (gcs/runs/px4.py, gcs/analysis/tlog.py frame=): the reference
handed to PX4 in its local NED frame comes back, read from its log, in the simulator's world
frame; a position paired with the last target sent at or before it."""
import numpy as np
import pytest

from fc.common.geo import ned_to_global
from gcs.analysis.tlog import _held
from gcs.config.trajectories import Circle
from gcs.runs.px4 import local_frame, setpoint
from sitl.sensors import HOME


def test_a_setpoint_in_px4s_frame_is_the_reference_in_the_world_frame():
    lat, lon, _ = ned_to_global(2.38, -2.76, 0.0, HOME)          # PX4's origin where it booted
    origin = local_frame(lat, lon, -0.86)                         # its height on the ground there
    assert origin == pytest.approx((2.38, -2.76, 0.86), abs=1e-6)
    traj = Circle()
    for t in (0.0, 7.3, 120.0):
        x, y, z, vx, vy, vz, ax, ay, az, yaw = setpoint(traj, t, origin)
        p, v, a, psi = traj.eval(np.array([t]))
        flip = np.array([1.0, -1.0, -1.0])
        # as gcs.analysis.tlog reads it back: NED + origin, then z up
        assert (np.array([x, y, z]) + origin) * flip == pytest.approx(p[:, 0], abs=1e-9)
        assert np.array([vx, vy, vz]) * flip == pytest.approx(v[:, 0])
        assert np.array([ax, ay, az]) * flip == pytest.approx(a[:, 0])
        assert yaw == pytest.approx(-psi[0])
    # on the ground at t = 0 PX4's estimate is its ground height: the setpoint is the climb's start above it
    assert setpoint(traj, 0.0, origin)[2] == pytest.approx(-traj.eval(np.array([0.0]))[0][2, 0] - 0.86)


def test_each_position_is_paired_with_the_last_target_before_it():
    pos = {10: (1.0,), 30: (3.0,), 50: (5.0,), 5: (0.5,)}
    tgt = {8: (80.0,), 30: (300.0,), 45: (450.0,)}
    t, a, b = _held(pos, tgt)
    assert list(t) == [10, 30, 50]                        # before the first target: left out
    assert a[:, 0].tolist() == [1.0, 3.0, 5.0] and b[:, 0].tolist() == [80.0, 300.0, 450.0]
