"""Each MAVLink microservice of the FC on its own, through the router, with fake messages and a fake
clock (tests/fake_fc.py): no sockets, no simulator process."""
import math
import struct

import pytest

from fake_fc import HOVER, R, FakeFC
from fc.modes import HOLD, TAKEOFF
from fc.mission_encoding import Item
from fc.param_table import PARAMS, ParamStore, f32
from gcs.config.trajectories import Circle, mission_items


GROUND = tuple(HOVER)          # the fake vehicle starts on the ground


# ---------------------------------------------------------------- router
def test_router_drops_what_is_for_another_system_and_survives_a_failing_handler(fc):
    fc.send(fc.gs.param_request_read_encode(7, 1, b"Z_K1", -1))         # for system 7
    assert fc.new() == []
    fc.node.router.messages["PARAM_REQUEST_READ"] = [lambda m, now: 1 / 0]
    fc.send(fc.gs.param_request_read_encode(1, 1, b"Z_K1", -1))
    assert "".join(fc.texts(fc.new())) == "PARAM_REQUEST_READ rejected: ZeroDivisionError: division by zero"


def test_each_message_id_and_command_has_one_owner():
    from fc.router import Router
    from fc.services import SERVICES
    from fc.services.base import Service

    class Twin(Service):
        COMMANDS = {R.MAV_CMD_NAV_LAND: "x"}
        x = None
    f = FakeFC()
    ctx = f.node.services[0].ctx
    with pytest.raises(ValueError, match="claimed by two"):
        Router([S(ctx) for S in SERVICES] + [Twin(ctx)], 1, f.node.out)


# ---------------------------------------------------------------- parameters
def test_params_list_read_and_set(fc):
    fc.send(fc.gs.param_request_list_encode(1, 1))
    vals = fc.new("PARAM_VALUE")
    assert [m.param_index for m in vals] == list(range(len(PARAMS)))
    assert all(m.param_count == len(PARAMS) for m in vals)
    fc.send(fc.gs.param_request_read_encode(1, 1, b"", 3))
    fc.send(fc.gs.param_request_read_encode(1, 1, b"NO_SUCH", -1))     # no answer, as the spec says
    assert [m.param_index for m in fc.new("PARAM_VALUE")] == [3]
    fc.send(fc.gs.param_set_encode(1, 1, b"Z_K1", 12.3, R.MAV_PARAM_TYPE_REAL32))
    m = fc.new("PARAM_VALUE")[-1]
    assert m.param_id == "Z_K1" and m.param_value == f32(12.3) and fc.node.params.get("Z_K1") == f32(12.3)


def test_a_refused_set_says_why_and_answers_with_the_value_in_force(fc):
    fc.send(fc.gs.param_set_encode(1, 1, b"Z_K1", -1.0, R.MAV_PARAM_TYPE_REAL32))
    out = fc.new()
    assert fc.texts(out) == ["Refused: Z_K1: -1 outside [0, 10000] 1/s^2"]
    assert out[-1].get_type() == "PARAM_VALUE" and out[-1].param_value == f32(11.0762)
    fc.send(fc.gs.param_set_encode(1, 1, b"NOPE", 1.0, R.MAV_PARAM_TYPE_REAL32))
    assert fc.texts(fc.new()) == ["PARAM_SET: unknown parameter NOPE"]


def test_int_params_travel_bytewise_and_ctrl_type_is_locked_in_flight(fc):
    wire = struct.unpack("<f", struct.pack("<i", 2))[0]
    fc.send(fc.gs.param_set_encode(1, 1, b"CTRL_TYPE", wire, R.MAV_PARAM_TYPE_INT32))
    m = fc.new("PARAM_VALUE")[-1]
    assert struct.unpack("<i", struct.pack("<f", m.param_value))[0] == 2
    assert fc.cmdr.flight.ctrl.G[0] == 2                                # the controller follows
    fc.command(R.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    fc.send(fc.gs.param_set_encode(1, 1, b"CTRL_TYPE", 1.0, R.MAV_PARAM_TYPE_INT32))
    assert "Refused: CTRL_TYPE cannot change while armed" in fc.texts(fc.new())


def test_gains_a_law_cannot_take_are_refused_and_the_old_ones_kept(fc):
    fc.send(fc.gs.param_set_encode(1, 1, b"Z_AS_KAP2", 1e-6, R.MAV_PARAM_TYPE_REAL32))
    wire = struct.unpack("<f", struct.pack("<i", 2))[0]
    fc.send(fc.gs.param_set_encode(1, 1, b"CTRL_TYPE", wire, R.MAV_PARAM_TYPE_INT32))
    fc.send(fc.gs.param_set_encode(1, 1, b"Z_G2", 0.0, R.MAV_PARAM_TYPE_REAL32))
    fc.send(fc.gs.param_set_encode(1, 1, b"Z_G1", 0.0, R.MAV_PARAM_TYPE_REAL32))
    out = fc.new()
    assert fc.texts(out)[-1] == "Refused: Z_G1: ISMC: G must not be zero"
    assert out[-1].param_value == f32(0.1) and fc.node.params.get("Z_G1") == f32(0.1)


def test_storage_save_load_reset(tmp_path):
    path = tmp_path / "p.json"
    fc = FakeFC(storage=str(path))
    fc.step(1)
    fc.send(fc.gs.param_set_encode(1, 1, b"Z_K2", 9.5, R.MAV_PARAM_TYPE_REAL32))
    assert '"Z_K2": 9.5' in path.read_text().replace("\n", "")     # saved on every change
    assert fc.command(R.MAV_CMD_PREFLIGHT_STORAGE, 2) == R.MAV_RESULT_ACCEPTED    # defaults
    assert fc.node.params.get("Z_K2") == f32(7.9104)
    store = ParamStore()
    store.set("Z_K2", 5.0)
    store.save_file(str(path))
    assert fc.command(R.MAV_CMD_PREFLIGHT_STORAGE, 0) == R.MAV_RESULT_ACCEPTED    # load
    assert fc.node.params.get("Z_K2") == 5.0
    fc.command(R.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    assert fc.command(R.MAV_CMD_PREFLIGHT_STORAGE, 1) == R.MAV_RESULT_TEMPORARILY_REJECTED
    assert FakeFC().command(R.MAV_CMD_PREFLIGHT_STORAGE, 1) == R.MAV_RESULT_DENIED  # no file


# ---------------------------------------------------------------- commands
def test_commands_are_acked_to_their_sender_unknown_ones_unsupported(fc):
    assert fc.command(R.MAV_CMD_NAV_LOITER_UNLIM) == R.MAV_RESULT_UNSUPPORTED
    ack = fc.all()[-1]
    assert (ack.target_system, ack.target_component) == (255, 190)
    fc.send(fc.gs.command_long_encode(1, 1, R.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, float("nan"), 0, 0, 0, 0, 0))
    assert fc.new("COMMAND_ACK")[-1].result == R.MAV_RESULT_ACCEPTED and fc.cmdr.armed   # NaN reads 0
    def bad(cmd, p, m, now):
        raise ValueError("no such value")
    fc.node.router.commands[R.MAV_CMD_DO_SET_MODE] = bad
    fc.new()
    assert fc.command(R.MAV_CMD_DO_SET_MODE, 1, 5) == R.MAV_RESULT_DENIED
    assert fc.texts(fc.new()) == ["Command 176 rejected: no such value"]


def test_command_int_carries_params_5_to_7_in_x_y_z(fc):
    fc.command(R.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    fc.send(fc.gs.command_int_encode(1, 1, 0, R.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 0, 0, 491.0))
    assert fc.new("COMMAND_ACK")[-1].result == R.MAV_RESULT_ACCEPTED
    assert fc.cmdr.takeoff_alt == pytest.approx(3.0)


def test_a_requested_message_follows_its_ack(fc):
    fc.command(R.MAV_CMD_REQUEST_MESSAGE, R.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
    out = fc.new()
    assert [m.get_type() for m in out][-2:] == ["COMMAND_ACK", "AUTOPILOT_VERSION"]
    caps = out[-1].capabilities
    for bit in (R.MAV_PROTOCOL_CAPABILITY_MISSION_INT, R.MAV_PROTOCOL_CAPABILITY_COMMAND_INT,
                R.MAV_PROTOCOL_CAPABILITY_MAVLINK2, R.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE,
                R.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED):
        assert caps & bit                          # each service brings its own bit
    assert fc.command(R.MAV_CMD_REQUEST_MESSAGE, 9999) == R.MAV_RESULT_UNSUPPORTED
    fc.command(R.MAV_CMD_GET_HOME_POSITION)
    assert [m.get_type() for m in fc.new()][-2:] == ["COMMAND_ACK", "HOME_POSITION"]


# ---------------------------------------------------------------- streams
def test_default_intervals_and_the_telemetry_rate(fc):
    s = fc.node.streams
    iv = {R.mavlink_map[k].msgname: v for k, v in s.intervals.items()}
    assert iv["LOCAL_POSITION_NED"] == iv["DEBUG_FLOAT_ARRAY"] == 20_000          # TLM_RATE 50 Hz
    assert iv["GLOBAL_POSITION_INT"] == 100_000 and iv["HOME_POSITION"] == 2_000_000
    assert "GPS_GLOBAL_ORIGIN" not in iv
    fc.send(fc.gs.param_set_encode(1, 1, b"TLM_RATE", 10.0, R.MAV_PARAM_TYPE_REAL32))
    assert s.intervals[R.MAVLINK_MSG_ID_ATTITUDE] == 100_000


def test_set_and_get_message_interval(fc):
    A = R.MAVLINK_MSG_ID_ATTITUDE
    assert fc.command(R.MAV_CMD_SET_MESSAGE_INTERVAL, A, 250_000) == R.MAV_RESULT_ACCEPTED
    fc.command(R.MAV_CMD_GET_MESSAGE_INTERVAL, A)
    assert fc.new("MESSAGE_INTERVAL")[-1].interval_us == 250_000
    fc.command(R.MAV_CMD_SET_MESSAGE_INTERVAL, A, -1)
    fc.command(R.MAV_CMD_GET_MESSAGE_INTERVAL, A)
    assert fc.new("MESSAGE_INTERVAL")[-1].interval_us == -1
    fc.step(1000)
    assert fc.new("ATTITUDE") == []                # off
    fc.command(R.MAV_CMD_SET_MESSAGE_INTERVAL, A, 0)                    # back to its default
    fc.step(1000)
    assert len(fc.new("ATTITUDE")) == 50
    assert fc.command(R.MAV_CMD_SET_MESSAGE_INTERVAL, 9999, 1000) == R.MAV_RESULT_UNSUPPORTED


def test_what_falls_due_on_one_step_goes_out_in_one_datagram(fc):
    n = len(fc.gcs.sent)
    fc.step(1000)
    grams = fc.gcs.sent[n:]
    assert len(grams) == 50                        # one datagram per 20 ms sample
    assert any(g.count(b"\xfd") > 2 for g in grams)   # several messages in one


# ---------------------------------------------------------------- missions
def _upload(fc, items):
    fc.send(fc.gs.mission_count_encode(1, 1, len(items), 0))
    for it in items:
        req = fc.new("MISSION_REQUEST_INT", "MISSION_ACK")[-1]
        assert req.get_type() == "MISSION_REQUEST_INT" and req.seq == it.seq
        fc.send(it.to_msg(fc.gs, 1, 1))
    return fc.new("MISSION_ACK")[-1].type


def test_mission_upload_download_and_current(fc):
    items = mission_items(Circle(), 2.0, 0.5, 1, 1)
    assert _upload(fc, items) == R.MAV_MISSION_ACCEPTED
    assert fc.cmdr.mission.items and fc.cmdr.mission.traj is not None                  # the commander knows it
    assert "Mission accepted: 5 timed waypoints, 2.0 s" in fc.texts(fc.all())
    fc.send(fc.gs.mission_request_list_encode(1, 1, 0))
    assert fc.new("MISSION_COUNT")[-1].count == len(items)
    fc.send(fc.gs.mission_set_current_encode(1, 1, 3))
    assert fc.new("MISSION_CURRENT")[-1].seq == 3
    assert fc.command(R.MAV_CMD_DO_SET_MISSION_CURRENT, 99) == R.MAV_RESULT_DENIED


def test_a_bad_mission_keeps_the_old_one_and_says_why_first(fc):
    good = mission_items(Circle(), 2.0, 0.5, 1, 1)
    _upload(fc, good)
    bad = [Item(**{**good[0].__dict__, "param1": 0.0})] + good[1:]
    assert _upload(fc, bad) == R.MAV_MISSION_INVALID_PARAM1
    out = fc.all()
    assert out[-2].get_type() == "STATUSTEXT" and "previous mission kept" in out[-2].text
    assert fc.node.services[3].items == good


def test_timed_mission_progress(fc):
    items = mission_items(Circle(), 1.0, 0.25, 1, 1)           # 5 waypoints every 0.25 s
    _upload(fc, items)
    fc.step(1, HOVER)
    fc.node.services[3].mission_current()
    cur = fc.new("MISSION_CURRENT")[-1]
    assert (cur.seq, cur.total, cur.mission_state, cur.mission_mode) == \
        (0, 6, R.MISSION_STATE_NOT_STARTED, 2)
    assert fc.command(R.MAV_CMD_DO_SET_MODE, 1, 4, 4) == R.MAV_RESULT_ACCEPTED   # PX4 AUTO.MISSION
    fc.command(R.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    fc.new()
    fc.step(1100, HOVER)
    out = fc.new("MISSION_ITEM_REACHED", "MISSION_CURRENT", "STATUSTEXT")
    reached = [m.seq for m in out if m.get_type() == "MISSION_ITEM_REACHED"]
    assert reached == [0, 1, 2, 3, 4, 5]           # the timing item too, and the last
    assert "Mission complete: holding the last waypoint" in fc.texts(out)
    cur = [m for m in out if m.get_type() == "MISSION_CURRENT"][-1]
    assert (cur.seq, cur.total, cur.mission_state, cur.mission_mode) == \
        (5, 6, R.MISSION_STATE_COMPLETE, 1)


def test_plain_mission_reports_every_item_do_items_and_the_last(fc):
    F = R.MAV_FRAME_LOCAL_NED
    # as MAVSDK's Mission plugin makes them: each waypoint followed by DO_CHANGE_SPEED
    items = [Item(0, F, 16, 0, 1, 0, 0, 0, math.nan, 0, 0, -1.0),
             Item(1, 2, 178, 0, 1, 1, 3.0, -1, 0, 0, 0, 0.0),
             Item(2, F, 16, 0, 1, 0, 0, 0, math.nan, 10000, 0, -1.0),
             Item(3, 2, 178, 0, 1, 1, 3.0, -1, 0, 0, 0, 0.0)]
    assert _upload(fc, items) == R.MAV_MISSION_ACCEPTED
    fc.step(1, GROUND)
    assert fc.command(R.MAV_CMD_COMPONENT_ARM_DISARM, 1) == R.MAV_RESULT_ACCEPTED
    assert fc.command(R.MAV_CMD_MISSION_START, 0, 0) == R.MAV_RESULT_ACCEPTED
    fc.new()
    state = GROUND
    for _ in range(100):                # the vehicle at the reference, as if flown perfectly
        fc.step(100, state)
        state = tuple(fc.node.commander.flight.ref[0]) + (0.0,) * 9
        if fc.node.commander.mission.finished:
            break
    out = fc.new("MISSION_ITEM_REACHED", "MISSION_CURRENT")
    assert [m.seq for m in out if m.get_type() == "MISSION_ITEM_REACHED"] == [0, 1, 2, 3]
    last = [m for m in out if m.get_type() == "MISSION_CURRENT"][-1]
    assert last.mission_state == R.MISSION_STATE_COMPLETE and last.total == 4


def test_mode_requests_in_px4s_layout_and_set_mode_message(fc):
    fc.step(1, GROUND)
    assert fc.command(R.MAV_CMD_DO_SET_MODE, 1, 4, 2) == R.MAV_RESULT_ACCEPTED       # AUTO.TAKEOFF
    assert fc.node.commander.mode == TAKEOFF
    fc.send(fc.gs.set_mode_encode(1, 1, HOLD))      # SET_MODE, as QGroundControl sends it
    ack = fc.new("COMMAND_ACK")[-1]
    assert ack.command == R.MAV_CMD_DO_SET_MODE and ack.result == R.MAV_RESULT_ACCEPTED
    assert fc.node.commander.mode == HOLD
    assert fc.command(R.MAV_CMD_DO_SET_MODE, 1, 6, 0) == R.MAV_RESULT_DENIED        # no setpoints
    assert fc.node.commander.mode == HOLD
    assert fc.command(R.MAV_CMD_DO_SET_MODE, 1, 2, 0) == R.MAV_RESULT_DENIED        # ALTCTL
    assert "ALTCTL needs manual control input" in "".join(fc.texts(fc.new("STATUSTEXT")))


def test_takeoff_altitudes_as_the_clients_send_them(fc):
    fc.step(1, GROUND)
    assert fc.command(R.MAV_CMD_COMPONENT_ARM_DISARM, 1) == R.MAV_RESULT_ACCEPTED
    c = fc.node.commander
    nan = math.nan
    # COMMAND_LONG param7 is AMSL (PX4, QGroundControl); NaN: MIS_TAKEOFF_ALT (MAVSDK)
    assert fc.command(R.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, nan, nan, nan, 5.0) == R.MAV_RESULT_DENIED
    assert "Takeoff refused: 5.0 m AMSL" in "".join(fc.texts(fc.new("STATUSTEXT")))
    assert c.mode == HOLD
    assert fc.command(R.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, nan, nan, nan, 488.0 + 4.0) == R.MAV_RESULT_ACCEPTED
    assert c.takeoff_alt == pytest.approx(4.0)
    assert fc.command(R.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, nan, nan, nan, nan) == R.MAV_RESULT_ACCEPTED
    assert c.takeoff_alt == pytest.approx(2.5)
    # COMMAND_INT: its frame says
    fc.send(fc.gs.command_int_encode(1, 1, R.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, R.MAV_CMD_NAV_TAKEOFF,
                                     0, 0, 0, 0, 0, nan, 0, 0, 3.0))
    assert fc.new("COMMAND_ACK")[-1].result == R.MAV_RESULT_ACCEPTED and c.takeoff_alt == pytest.approx(3.0)
    fc.send(fc.gs.command_int_encode(1, 1, R.MAV_FRAME_LOCAL_NED, R.MAV_CMD_NAV_TAKEOFF,
                                     0, 0, 0, 0, 0, nan, 0, 0, 3.0))
    assert fc.new("COMMAND_ACK")[-1].result == R.MAV_RESULT_DENIED


def test_upload_retries_on_the_wall_clock_then_gives_up(fc):
    fc.send(fc.gs.mission_count_encode(1, 1, 3, 0))
    fc.new()
    for k in range(6):
        fc.clock.t += 1.6
        fc.node.router.tick(fc.clock())
    out = fc.new()
    assert [m.get_type() for m in out].count("MISSION_REQUEST_INT") == 5
    assert out[-2].get_type() == "MISSION_ACK" and out[-2].type == R.MAV_MISSION_OPERATION_CANCELLED
    assert fc.texts(out) == ["Simulator stalled: no HIL state for 3.2 s",     # (no steps meanwhile)
                             "Mission upload timed out; previous mission kept"]


# ---------------------------------------------------------------- status, time, offboard
def test_heartbeat_says_mode_and_arming(fc):
    fc.node.services[0].heartbeat()
    hb = fc.new("HEARTBEAT")[-1]
    assert hb.custom_mode == HOLD == (4 << 16 | 3 << 24) and hb.autopilot == R.MAV_AUTOPILOT_PX4
    assert not hb.base_mode & R.MAV_MODE_FLAG_SAFETY_ARMED
    assert hb.system_status == R.MAV_STATE_STANDBY and hb.type == R.MAV_TYPE_QUADROTOR
    fc.command(R.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    fc.node.services[0].heartbeat()
    hb = fc.new("HEARTBEAT")[-1]
    assert hb.base_mode & R.MAV_MODE_FLAG_SAFETY_ARMED and hb.system_status == R.MAV_STATE_ACTIVE


def test_sys_status_while_the_simulator_is_away(fc):
    fc.clock.t += 3.0
    fc.node.router.tick(fc.clock())
    out = fc.new()
    assert [m.get_type() for m in out] == ["HEARTBEAT", "SYS_STATUS", "STATUSTEXT"]
    assert out[1].onboard_control_sensors_health == 0
    assert out[2].text == "Simulator stalled: no HIL state for 3.0 s" and out[2].severity == R.MAV_SEVERITY_CRITICAL
    fc.step(1)
    fc.node.router.tick(fc.clock())
    assert fc.texts(fc.new()) == ["Simulator back after 3.0 s without a state"]


def test_timesync_answers_with_simulation_time(fc):
    fc.step(499)
    fc.send(fc.gs.timesync_encode(0, 77))
    ts = fc.new("TIMESYNC")[-1]
    assert ts.ts1 == 77 and ts.tc1 == 499_000_000


def test_offboard_setpoints_reach_the_commander_in_the_paper_frame(fc):
    fc.send(fc.gs.set_position_target_local_ned_encode(0, 1, 1, R.MAV_FRAME_LOCAL_NED, 0x9F8,
                                                       1.0, 2.0, -3.0, 0, 0, 0, 0, 0, 0, 0.5, 0))
    pos, vel, acc, yaw, yaw_rate = fc.cmdr.sp
    assert pos == (1.0, -2.0, 3.0) and vel is None and yaw == -0.5 and yaw_rate is None
    fc.cmdr.sp = None
    fc.send(fc.gs.set_position_target_local_ned_encode(0, 1, 1, R.MAV_FRAME_LOCAL_NED, 0b110111111000,
                                                       float("nan"), 2.0, -3.0, 0, 0, 0, 0, 0, 0, 0.5, 0))
    assert fc.cmdr.sp is None                       # NaN: dropped
    fc.send(fc.gs.set_position_target_local_ned_encode(0, 1, 1, R.MAV_FRAME_BODY_NED, 0b110111111000,
                                                       1.0, 2.0, -3.0, 0, 0, 0, 0, 0, 0, 0.5, 0))
    assert fc.cmdr.sp is None                       # only MAV_FRAME_LOCAL_NED


def test_reposition_as_qgc_and_mavsdk_send_it(fc):
    nan = math.nan
    c = fc.node.commander
    fc.step(1, GROUND)
    fc.command(R.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    assert fc.command(R.MAV_CMD_DO_REPOSITION, -1, 1, 0, nan, nan, nan, nan) == R.MAV_RESULT_DENIED
    assert "not flying" in "".join(fc.texts(fc.new("STATUSTEXT")))          # on the ground
    air = (2.0, 3.0, 2.0) + (0.0,) * 9
    fc.step(1, air)
    # QGroundControl's pause: everything NaN, change mode: hold here
    assert fc.command(R.MAV_CMD_DO_REPOSITION, -1, 1, 0, nan, nan, nan, nan) == R.MAV_RESULT_ACCEPTED
    fc.step(2, air)
    assert c.mode == HOLD and c.flight.ref[0] == pytest.approx((2.0, 3.0, 2.0))
    # MAVSDK's goto_location: COMMAND_INT, MAV_FRAME_GLOBAL_INT, AMSL, yaw in radians
    from fc.common import geo
    lat = int(round(geo.ned_to_global(5.0, 0.0, 0.0, c.origin())[0] * 1e7))      # 5 m north of the origin
    fc.send(fc.gs.command_int_encode(1, 1, R.MAV_FRAME_GLOBAL_INT, R.MAV_CMD_DO_REPOSITION, 0, 0,
                                     -1, 1, 0, math.pi / 2, lat, 85455940, 488.0 + 3.0))
    assert fc.new("COMMAND_ACK")[-1].result == R.MAV_RESULT_ACCEPTED
    fc.step(2, air)
    end, yaw = c.flight.source.end, c.flight.source.end_yaw
    assert end == pytest.approx((5.0, 0.0, 3.0), abs=0.01) and yaw == pytest.approx(-math.pi / 2)
    # out of range
    fc.send(fc.gs.command_int_encode(1, 1, R.MAV_FRAME_GLOBAL_INT, R.MAV_CMD_DO_REPOSITION, 0, 0,
                                     -1, 1, 0, nan, lat, 85455940, 100.0))
    assert fc.new("COMMAND_ACK")[-1].result == R.MAV_RESULT_DENIED
