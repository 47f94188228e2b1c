"""The client flows that the suite flies against our FC (tests/clients/, tests/test_clients.py),
flown against PX4 itself: PX4 SITL (../shared/sims/px4-sitl) in our simulator (`sitl --px4`, the
Iris on its sensors), each flow on a fresh PX4 (it answers one partner per UDP link). What the
clients see differently is asserted here as PX4 does it, and listed in docs/PROTOCOL.md ("PX4,
the reference"). Skipped where the build is absent (a user's machine)."""
import json
import os
import subprocess
import sys

import pytest

from px4_helpers import needs_px4, px4_in_our_sim
from test_clients import HERE, _examples, _mavproxy

pytestmark = [pytest.mark.process, pytest.mark.realtime, needs_px4]


def test_mavsdk_mission_and_rtl_flown_by_px4(tmp_path):
    """MAVSDK's mission example (upload, arm, start, pause at item 2, continue, finished, RTL to
    landed and disarmed) flown by PX4 in our simulator."""
    with px4_in_our_sim(tmp_path) as sim:
        r, steps, _ = _examples("mission", sim.mavsdk_url)
    assert r["progress"][-1] == [6, 6] and steps["finished"]["progress"] == 6
    cur = [c for c, _ in r["progress"]]
    # PX4 resumes a paused mission at the item it was flying to, or at the one before it (both
    # seen: 2 -> 1, the leg flown again, and 2 -> 3); ours resumes where it was
    i = cur.index(2)
    assert cur[i + 1] in (1, 2, 3) and cur[i + 1:] == sorted(cur[i + 1:]), cur
    modes = r["flight_modes"]
    assert modes[modes.index("MISSION"):][:3] == ["MISSION", "HOLD", "MISSION"], modes
    assert "RETURN_TO_LAUNCH" in modes, modes
    assert steps["disarmed"]["landed_state"] == "ON_GROUND"
    assert r["max_rel_alt"] > 4.8          # the mission's 5 m (PX4's RTL climbs to its return altitude)


def test_mavsdk_gcs_flow_against_px4(tmp_path):
    """The ground-station flow (every parameter, one float and one int set and read back,
    telemetry, a raw mission round trip, arm and disarm): PX4's parameters, and its refusal of
    our FC's timed mission (a MAV_CMD_WAYPOINT_USER_1 timing item and local-frame waypoints)."""
    with px4_in_our_sim(tmp_path) as sim:
        p = subprocess.run([sys.executable, os.path.join(HERE, "mavsdk_gcs.py"), sim.mavsdk_url,
                            "MPC_XY_P=0.95", "COM_ARM_WO_GPS=1"], capture_output=True, text=True, timeout=700)
    lines = [line for line in p.stdout.splitlines() if line.startswith("{")]
    assert lines, p.stdout[-2000:] + p.stderr[-2000:]
    r = json.loads(lines[-1])
    assert "error" not in r, r
    assert r["connected"] and r["int_params"] > 200 and r["float_params"] > 400
    assert r["MPC_XY_P"] == pytest.approx(0.95) and r["COM_ARM_WO_GPS"] == 1
    assert r["attitude_samples"] == 3 and r["landed_state"] == 1      # ON_GROUND
    assert "UNSUPPORTED" in r["mission_error"]
    assert r["armed_after_arm"] is True and r["armed_after_disarm"] is False


def test_mavsdk_takeoff_and_land_against_px4(tmp_path):
    """MAVSDK's takeoff and land example: PX4's MIS_TAKEOFF_ALT set and read back, its RTL
    altitude (RTL_RETURN_ALT, 30 m by default; ours 1 m), takeoff, goto, hold, land."""
    with px4_in_our_sim(tmp_path) as sim:
        p = subprocess.run([sys.executable, os.path.join(HERE, "mavsdk_examples.py"), sim.mavsdk_url,
                            "takeoff_and_land"], capture_output=True, text=True, timeout=700)
    r = json.loads([line for line in p.stdout.splitlines() if line.startswith("{")][-1])
    steps = {s["step"]: s for s in r["steps"]}
    assert steps["altitudes"]["takeoff"] == 4.0 and steps["altitudes"]["rtl"] == 30.0
    # climbing to 4 m (the example's wait is on the wall clock, PX4's climb on the simulation's:
    # on a busy machine it may not be there yet; it never settles within the example's 4 cm here,
    # and under load PX4's height (its estimate) was read 5.2 and 6.5 m: it took off, and is not
    # flying away)
    assert 1.0 < steps["flying"]["rel_alt"] < 10.0, steps["flying"]
    # PX4 may report HOLD on the ground before the takeoff (its mode after boot): read from TAKEOFF
    modes = r["flight_modes"]
    assert "TAKEOFF" in modes and modes[modes.index("TAKEOFF"):][:2] == ["TAKEOFF", "HOLD"], modes
    if "error" in r:        # this PX4 with MAVSDK 4.1: goto_location (DO_REPOSITION) ends "UNKNOWN"
        assert "goto_location" in r["error"] and "Received unknown ack" in p.stderr, r["error"]
    else:
        assert steps["disarmed"]["in_air"] is False and "LAND" in r["flight_modes"]


def test_mavsdk_offboard_against_px4(tmp_path):
    """MAVSDK's offboard position NED example: OFFBOARD, the setpoints, stop (HOLD), land."""
    with px4_in_our_sim(tmp_path) as sim:
        r, steps, _ = _examples("offboard", sim.mavsdk_url)
    assert steps["offboard"]["active"] is True and steps["stopped"]["active"] is False
    pos = steps["positions"]
    for name, want in {"up": [0, 0, -5], "north": [5, 0, -5], "east": [5, 10, -5]}.items():
        assert pos[name][:3] == pytest.approx(want, abs=0.5), (name, pos[name])
    modes = r["flight_modes"]         # from OFFBOARD (PX4 may say HOLD on the ground first)
    assert "OFFBOARD" in modes and modes[modes.index("OFFBOARD"):][:3] == ["OFFBOARD", "HOLD", "LAND"], modes


def test_mavproxy_against_px4(tmp_path):
    """MAVProxy on PX4's ground-station link: the parameter list, a parameter set and shown, a
    QGC WPL mission loaded and listed."""
    (tmp_path / "plain.txt").write_text(
        "QGC WPL 110\n"
        "0\t1\t0\t16\t0\t0\t0\t0\t47.3977420\t8.5455940\t488.000000\t1\n"
        "1\t0\t3\t22\t0\t0\t0\t0\t47.3977800\t8.5455940\t3.000000\t1\n"
        "2\t0\t3\t16\t0\t0\t0\t0\t47.3977800\t8.5456500\t3.000000\t1\n"
        "3\t0\t3\t21\t0\t0\t0\t0\t47.3977800\t8.5456500\t0\t1\n")
    with px4_in_our_sim(tmp_path) as sim:
        # MAVProxy fetches the list on connecting (from PX4 over MAVLink FTP)
        out = _mavproxy(sim.gcs_url, [("param show MPC_XY_P", r"MPC_XY_P", 30),
                                      ("param set MPC_XY_P 0.9", r"MPC_XY_P", 10),
                                      "param show MPC_XY_P", ("wp load plain.txt", r"ACCEPTED|accepted", 30),
                                      "wp list"], str(tmp_path), wait=15.0)
    assert "Received 8" in out or "Received 9" in out, out[-3000:]      # PX4's ~870 parameters
    assert f"online system {sim.sysid}" in out or f"Detected vehicle {sim.sysid}:1" in out, out[-3000:]
    assert "MPC_XY_P" in out and "0.9" in out, out[-3000:]
    assert "ACCEPTED" in out or "accepted" in out, out[-3000:]


def test_mavproxy_flight_against_px4(tmp_path):
    """The flight typed into MAVProxy (tests/test_clients.py::test_mavproxy_flight) with PX4:
    arm, a takeoff, a waypoint file, MISSION by DO_SET_MODE, RTL to landed and disarmed."""
    (tmp_path / "square.txt").write_text(
        "QGC WPL 110\n"
        "0\t1\t3\t16\t0\t0\t0\t0\t47.3977800\t8.5455940\t3.000000\t1\n"
        "1\t0\t3\t16\t0\t0\t0\t0\t47.3977800\t8.5456500\t3.000000\t1\n"
        "2\t0\t3\t16\t0\t0\t0\t0\t47.3978200\t8.5456500\t4.000000\t1\n")
    with px4_in_our_sim(tmp_path) as sim:
        out = _mavproxy(sim.gcs_url, [
            ("param set MIS_TAKEOFF_ALT 3", r"MIS_TAKEOFF_ALT", 30),
            # PX4's RTL climbs to RTL_RETURN_ALT (30 m by default) before it returns: 8 m keeps the
            # flight short in simulated time, which a busy machine stretches on the wall clock
            ("param set RTL_RETURN_ALT 8", r"RTL_RETURN_ALT", 30),
            ("param set RTL_DESCEND_ALT 5", r"RTL_DESCEND_ALT", 30),
            ("arm throttle", r"ARMED", 20),
            ("takeoff 491", r"Takeoff detected|TAKEOFF", 30),
            ("wp load square.txt", r"ACCEPTED|accepted", 20),
            ("long DO_SET_MODE 1 4 4", r"MISSION>|Mission finished|mission", 60),
            ("long NAV_RETURN_TO_LAUNCH", r"Disarmed by landing|DISARMED", 360),
        ], str(tmp_path), wait=15.0)
    assert "ARMED" in out and ("RTL>" in out or "RTL" in out), out[-3000:]
