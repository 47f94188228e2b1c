"""The FC as a MAVLink autopilot on a live sitl + fc pair: refusals, bad input, lost links."""
import os
import socket
import time

import pytest

from fc.modes import MISSION
from gcs.link.client import GcsError, mavlink
from gcs.config.trajectories import Circle, mission_items

from e2e_helpers import start_pair, stop_pair

pytestmark = pytest.mark.process   # starts real processes (tests/conftest.py)


@pytest.fixture()
def pair():
    c, pair = start_pair(capture_sitl=True, link_timeout=3)
    yield c, pair.fc, pair.sitl, pair.hil_port, pair.gcs_port
    stop_pair(c, pair)


def test_heartbeat_says_quadrotor_and_state(pair):
    c, *_ = pair
    hb = c.recv(["HEARTBEAT"], timeout=3)
    assert hb.type == mavlink.MAV_TYPE_QUADROTOR
    assert not hb.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED
    assert hb.system_status == mavlink.MAV_STATE_STANDBY


def test_param_set_refused_is_answered_with_the_value_in_force(pair):
    c, *_ = pair
    with pytest.raises(GcsError, match="read back"):
        c.set_param("Z_K1", -5.0)
    assert c.fetch_params()["Z_K1"] == pytest.approx(11.0762, rel=1e-6)
    with pytest.raises(GcsError, match="read back"):
        c.set_param("CTRL_TYPE", 9)
    assert c.set_param("CTRL_TYPE", 2) == 2
    assert c.set_param("Z_K1", 12.5) == 12.5


def test_bad_mission_refused_and_old_mission_kept(pair):
    c, *_ = pair
    good = mission_items(Circle(), 3.0, 0.5, 1, 1)
    c.upload_mission(good)
    bad = list(good)
    from fc.mission_encoding import Item
    bad[0] = Item(**{**bad[0].__dict__, "param1": 0.0})
    with pytest.raises(GcsError, match="MAV_MISSION_INVALID_PARAM1"):
        c.upload_mission(bad)
    back = c.download_mission()
    assert [(i.x, i.y, i.z, i.command) for i in back] == [(i.x, i.y, i.z, i.command) for i in good]


def test_commands_refused_cleanly(pair):
    c, *_ = pair
    c.upload_mission([])          # clear
    with pytest.raises(GcsError, match="DENIED"):
        c.set_mode(MISSION)       # MISSION without a mission
    with pytest.raises(GcsError, match="DENIED"):
        c.command(mavlink.MAV_CMD_MISSION_START)
    m = c.command(mavlink.MAV_CMD_NAV_LOITER_UNLIM, check=False)
    assert m.result == mavlink.MAV_RESULT_UNSUPPORTED


def test_garbage_does_not_stop_the_fc(pair):
    c, fc, sitl, h, g = pair
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    for dest in (h,):
        for junk in (b"", b"\xfd", b"\xfd\xff" + os.urandom(300), os.urandom(1000)):
            s.sendto(junk, ("127.0.0.1", dest))
    time.sleep(0.5)
    assert fc.poll() is None and c.recv(["HEARTBEAT"], timeout=3) is not None
    assert c.recv(["LOCAL_POSITION_NED"], timeout=3) is not None


@pytest.mark.realtime
def test_sitl_stops_when_the_fc_is_lost(pair):
    c, fc, sitl, h, g = pair
    fc.kill()
    fc.wait()
    code = sitl.wait(15)
    out = sitl.stdout.read()
    assert code == 1 and "link lost" in out


def test_a_resent_state_is_answered_again_without_a_second_step(tmp_path):
    """The simulator resends a state when the answer is late or lost: the FC must answer it
    with the same controls and not step its controller (integrals, filters) twice."""
    from fc.common import hilcodec
    from gcs.link.launcher import Pair
    pair = Pair(fc_out="pipe")
    h = pair.hil_port
    gs = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    gs.bind(("127.0.0.1", pair.gcs_port))
    gs.settimeout(20)
    fc = pair.start_fc().fc
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", pair.sitl_port))         # the simulator's address, as the FC was told
    s.settimeout(15)
    codec = hilcodec.Codec(1, 200)
    state = [0.0] * 12
    try:
        gs.recv(2048)       # its first heartbeat: the HIL socket is open
        answers = []
        for tu in (0, 0, 0, 1000):
            s.sendto(codec.state(tu, state), ("127.0.0.1", h))
            answers.append(s.recv(2048))
        assert answers[0] == answers[1] == answers[2]       # the same datagram, same sequence
        assert hilcodec.parse_controls(answers[3])[0] == 1000 and answers[3] != answers[0]
    finally:
        fc.send_signal(2)
        out = fc.communicate(timeout=10)[0]
    assert "stopped after 2 control steps" in out, out
