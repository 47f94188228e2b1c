"""The commander alone (pure: no sockets, no pymavlink): arming and mode decisions with their
reasons, and the flight's state machine stepped with made-up HIL states."""
import math

import pytest

from fc.commander import Commander
from fc.mavconst import ACCEPTED, DENIED, TEMPORARILY_REJECTED, WARNING
from fc.modes import AUTO, HOLD, LAND, OFFBOARD, RTL, TAKEOFF
from fc.param_table import ParamStore
from fc.setpoints import Hold, MinJerkPath
from gcs.config.trajectories import Circle, mission_items
from fc.mission_encoding import trajectory_from_items

GROUND = (2.0, 3.0, 0.0) + (0.0,) * 9
CUSTOM = 1


class Clock:
    t = 50.0

    def __call__(self):
        return self.t


@pytest.fixture()
def cm():
    ev = []
    c = Commander(ParamStore(), emit=ev.append, clock=Clock())
    c.events = ev
    return c


def texts(c):
    return [e[1] for e in c.events if e[0] == "text"]


def fly(c, n, state=GROUND, t0=None):
    f = c.flight
    t = f.t_us + 1000 if f.t_us is not None else 0
    for _ in range(n):
        c.on_state(t, state)
        c.after_state(t, state)
        f.last_hil_wall = c.clock()
        t += 1000


def test_arming_needs_the_simulator_and_says_why(cm):
    assert cm.arm(True) == TEMPORARILY_REJECTED
    assert texts(cm) == ["Arming denied: no simulator on the HIL link"]
    fly(cm, 1)
    assert cm.arm(True) == ACCEPTED and cm.armed
    assert ("home",) in cm.events and cm.home_local == (2.0, 3.0, 0.0)
    assert texts(cm)[-1] == "Armed (PD, HOLD)"
    cm.clock.t += 2.5                               # the simulator went away
    cm.arm(False)
    assert cm.arm(True) == TEMPORARILY_REJECTED


def test_auto_needs_a_mission_and_arming_in_auto_starts_it(cm):
    fly(cm, 1)
    assert cm.set_mode(AUTO) == DENIED and texts(cm)[-1] == "MISSION refused: no mission"
    assert cm.mission_start() == DENIED
    items = mission_items(Circle(), 3.0, 0.1, 10, 1)
    traj, t_first, dt = trajectory_from_items(items)
    cm.mission_changed(items, traj, t_first, dt)
    assert cm.request_mode(CUSTOM, 4, 4) == ACCEPTED and cm.mode == AUTO      # PX4's AUTO.MISSION
    assert cm.arm(True) == ACCEPTED and cm.pending == ("mission", 0)
    fly(cm, 1)
    assert cm.mission.running and cm.flight.source is traj and cm.pending is None
    assert ("mission_started", 0) in cm.events and texts(cm)[-1] == "Mission started (PD)"
    assert cm.fast_step() is not None               # plain steps of a timed mission: the fast path
    fly(cm, 5)
    assert [e for e in cm.events if e[0] == "timed"][-1][1] == pytest.approx(0.005)
    ok, why = cm.can_change_mission()
    assert not ok and why == "a mission is being flown"


def test_modes_refused_with_reasons_never_mapped(cm):
    fly(cm, 1)
    before = cm.mode
    assert cm.request_mode(0, 4, 3) == DENIED                  # not a custom mode
    assert "without MAV_MODE_FLAG_CUSTOM_MODE_ENABLED" in texts(cm)[-1]
    assert cm.request_mode(CUSTOM, 42, 0) == DENIED and texts(cm)[-1].endswith("not a mode of this vehicle")
    assert cm.request_mode(CUSTOM, 3, 0) == DENIED and "POSCTL needs manual control" in texts(cm)[-1]
    assert cm.request_mode(CUSTOM, 4, 0) == DENIED and "AUTO without a sub mode" in texts(cm)[-1]
    assert cm.request_mode(CUSTOM, 4, 8) == DENIED and "AUTO.FOLLOW_TARGET" in texts(cm)[-1]
    # ArduCopter's numbers in param2 are not read as ours: GUIDED (4) and RTL (6) asked that way
    assert cm.request_mode(CUSTOM, 4, 0) == DENIED and cm.request_mode(CUSTOM, 6, 0) == DENIED
    assert cm.mode == before
    assert cm.set_mode(OFFBOARD) == DENIED
    assert texts(cm)[-1] == "OFFBOARD refused: stream setpoints first"
    for m in (LAND, RTL):
        assert cm.set_mode(m) == DENIED and texts(cm)[-1].endswith("refused: not armed")
    assert all(e[2] == WARNING for e in cm.events if e[0] == "text")
    assert cm.mode == before


def test_takeoff_climbs_then_holds(cm):
    fly(cm, 1)
    cm.arm(True)
    assert cm.takeoff(1.5) == ACCEPTED and cm.mode == TAKEOFF      # 1.5 m above home
    fly(cm, 1)
    path = cm.flight.source
    assert isinstance(path, MinJerkPath) and path.end[2] == pytest.approx(1.5)
    assert cm.landed_state() == "on_ground"
    up = (2.0, 3.0, 1.5) + (0.0,) * 9
    fly(cm, int(path.duration * 1000) + 2, up)
    assert cm.mode == HOLD and isinstance(cm.flight.source, Hold)
    assert "Takeoff complete: HOLD" in texts(cm)
    assert cm.arm(False) == DENIED and texts(cm)[-1] == "Disarm denied: in the air (use force)"
    assert cm.arm(False, force=True) == ACCEPTED and not cm.armed


def test_a_takeoff_altitude_out_of_range_is_refused_not_replaced(cm):
    fly(cm, 1)
    cm.arm(True)
    assert cm.takeoff(5.0 - 488.0) == DENIED         # 5 m AMSL: below home (488 m AMSL)
    assert texts(cm)[-1].startswith("Takeoff refused: 5.0 m AMSL is -483.0 m from home (488.0 m AMSL)")
    assert cm.takeoff(float("nan")) == DENIED and cm.takeoff(150.0) == DENIED
    assert cm.mode == HOLD and cm.pending is None
    assert cm.takeoff(None) == ACCEPTED and cm.takeoff_alt == pytest.approx(2.5)   # MIS_TAKEOFF_ALT


def test_takeoff_mode_chosen_on_the_ground_climbs_when_armed(cm):
    fly(cm, 1)
    assert cm.request_mode(CUSTOM, 4, 2) == ACCEPTED and cm.mode == TAKEOFF and not cm.armed
    cm.arm(True)
    fly(cm, 1)
    assert isinstance(cm.flight.source, MinJerkPath) and cm.flight.source.end[2] == pytest.approx(2.5)


def test_home_is_the_first_position_then_the_arming_point(cm):
    assert not cm.home_set
    fly(cm, 1)
    assert cm.home_set and cm.home_local == (2.0, 3.0, 0.0) and ("home",) in cm.events
    moved = (4.0, 3.0, 0.0) + (0.0,) * 9
    fly(cm, 1, moved)
    assert cm.home_local == (2.0, 3.0, 0.0)
    cm.arm(True)
    assert cm.home_local == (4.0, 3.0, 0.0)


def test_land_disarms_on_touchdown(cm):
    air = (2.0, 3.0, 1.0) + (0.0,) * 9
    fly(cm, 1, air)
    cm.arm(True)
    assert cm.set_mode(LAND) == ACCEPTED
    fly(cm, 1, air)
    assert cm.landed_state() == "landing"
    fly(cm, int(cm.flight.source.duration * 1000) + 2)      # on the ground at the end
    assert not cm.armed and texts(cm)[-1] == "Landed: disarmed" and cm.mode == HOLD


def test_offboard_follows_setpoints_and_holds_when_they_stop(cm):
    air = (2.0, 3.0, 1.0) + (0.0,) * 9
    fly(cm, 1, air)
    cm.setpoint(((3.0, 3.0, 1.0), None, None, 0.2, None), cm.clock())
    assert cm.setpoints_fresh()
    cm.arm(True)
    assert cm.set_mode(OFFBOARD) == ACCEPTED
    fly(cm, 2, air)
    ref = cm.flight.ref
    assert ref[0] == (3.0, 3.0, 1.0) and ref[3] == 0.2
    fly(cm, 1100, air)                              # OFB_LOSS_T = 1 s of simulation time
    assert cm.mode == HOLD and texts(cm)[-1] == "Offboard setpoints lost: HOLD"
    cm.clock.t += 1.5
    assert not cm.setpoints_fresh()


def test_gains_the_controller_cannot_take_are_refused(cm):
    p = cm.params
    p.set("CTRL_TYPE", 2)
    p.set("Z_G1", 0.0)
    p.set("Z_G2", 0.0)
    with pytest.raises(ValueError, match="G must not be zero"):
        cm.flight.on_params(p)


def test_plain_mission_reports_its_legs_and_lands(cm):
    from fc.mission_encoding import Item
    F = 1   # MAV_FRAME_LOCAL_NED
    items = [Item(0, F, 22, 0, 1, 0, 0, 0, math.nan, 20000, -30000, -1.0),      # takeoff to 1 m
             Item(1, F, 21, 0, 1, 0, 0, 0, math.nan, 0, 0, 0.0)]               # land
    cm.mission_changed(items, None, 0.0, 0.0)
    fly(cm, 1)
    cm.set_mode(AUTO)
    cm.arm(True)
    fly(cm, 1)
    assert cm.mission.land_at_end and ("mission_started", 0) in cm.events and cm.mission.state() == "active"
    fly(cm, int(cm.flight.source.duration * 1000) + 2)
    assert [e for e in cm.events if e[0] == "leg"] == [("leg", 1)]
    assert ("mission_landed",) in cm.events and not cm.armed and not cm.mission.running
    assert cm.mission.state() == "complete"


def test_leaving_mission_pauses_and_coming_back_resumes_at_the_current_item(cm):
    from fc.mission_encoding import Item
    F = 1
    air = (2.0, 3.0, 1.0) + (0.0,) * 9
    items = [Item(0, F, 16, 0, 1, 0, 0, 0, math.nan, 20000, 30000, -1.0),
             Item(1, F, 16, 0, 1, 0, 0, 0, math.nan, 20000, 60000, -1.0),
             Item(2, F, 16, 0, 1, 0, 0, 0, math.nan, 20000, 90000, -1.0)]
    cm.mission_changed(items, None, 0.0, 0.0)
    fly(cm, 1, air)
    cm.arm(True)
    assert cm.set_mode(AUTO) == ACCEPTED
    fly(cm, 1, air)
    cm.mission.cur_seq = 1                                  # as the legs would have it
    assert cm.request_mode(CUSTOM, 4, 3) == ACCEPTED and cm.mode == HOLD    # MAVSDK's pause
    fly(cm, 1, air)
    assert not cm.mission.running and cm.mission.state() == "paused"
    assert cm.request_mode(CUSTOM, 4, 4) == ACCEPTED and cm.pending == ("mission", 1)
    fly(cm, 1, air)
    assert cm.mission.running and ("mission_started", 1) in cm.events


def test_mission_start_checks_its_items(cm):
    from fc.mission_encoding import Item
    items = [Item(0, 1, 16, 0, 1, 0, 0, 0, math.nan, 20000, 30000, -1.0)]
    cm.mission_changed(items, None, 0.0, 0.0)
    fly(cm, 1)
    cm.arm(True)
    for first in (1e30, -1.0, 1.0, 0.5, math.inf):
        assert cm.mission_start(first) == DENIED and "first item" in texts(cm)[-1]
    assert cm.mission_start(0.0, 5.0) == DENIED and "last item" in texts(cm)[-1]
    assert cm.mission_start(0.0, 0.0) == ACCEPTED and cm.pending == ("mission", 0)
