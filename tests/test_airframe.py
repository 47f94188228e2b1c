"""The FC's airframe (fc/airframe.py): parameters written for a vehicle describe it, the mixer
follows them, the pre-arm check refuses what cannot fly, and motor outputs travel in
HIL_ACTUATOR_CONTROLS byte for byte as pymavlink packs them."""
import os

import numpy as np
import pytest
import yaml

from fc import airframe, allocation
from fc.common import hil, hilcodec
from fc.param_table import ParamStore
from sitl.rotor_vehicle import RotorVehicle

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _iris():
    with open(os.path.join(ROOT, "configs", "vehicles", "iris.yaml")) as f:
        return RotorVehicle.from_dict(yaml.safe_load(f)["vehicle"])


def _store(**over):
    s = ParamStore()
    for k, v in {**airframe.vehicle_params(_iris().as_dict()), **over}.items():
        s.set(k, v)
    return s


def test_the_parameters_written_for_a_vehicle_describe_it():
    """PX4's conventions (FRD, KM > 0 counter-clockwise) there and back: the effectiveness and
    the inertia the FC builds are the vehicle's own, to float32."""
    v = _iris()
    p = airframe.vehicle_params(v.as_dict())
    assert p["CA_ROTOR_COUNT"] == 4 and p["CA_ROTOR0_PY"] == 0.22 and p["CA_ROTOR0_KM"] > 0 > p["CA_ROTOR2_KM"]
    B, J = airframe.geometry(_store().gains())
    assert np.allclose(B, v.effectiveness(), rtol=1e-6, atol=1e-7)
    assert np.allclose(J, v.inertia_matrix(), rtol=1e-6)
    # products of inertia change sign between FLU and FRD where one axis flips
    d = dict(v.as_dict(), inertia=[0.03, 0.001, 0.002, 0.001, 0.03, 0.003, 0.002, 0.003, 0.05])
    q = airframe.vehicle_params(d)
    assert (q["VEH_IXY"], q["VEH_IXZ"], q["VEH_IYZ"]) == (-0.001, -0.002, 0.003)
    assert airframe.vehicle_params({"model": "paper"}) == {}


def test_the_mixer_hovers_the_iris_on_equal_commands():
    v = _iris()
    m = airframe.Mixer(_store())
    s = (0.0,) * 12
    cmd = m.motors(s, (v.mass * v.g, 0.0, 0.0, 0.0), True)
    assert cmd == pytest.approx([v.hover_command()] * 4, abs=1e-6)
    assert list(m.motors(s, (v.mass * v.g, 0.0, 0.0, 0.0), False)) == [0.0] * 4     # disarmed: stopped
    # a roll torque: the left rotors (2, 3) speed up against the right ones (1, 4)
    c = m.motors(s, (v.mass * v.g, 0.5, 0.0, 0.0), True)
    assert c[1] > c[0] and c[2] > c[3]


@pytest.mark.parametrize("over, says", [
    ({"CA_ROTOR_COUNT": 2}, "at least 3 rotors"),
    ({"CA_ROTOR1_PX": 0.13, "CA_ROTOR1_PY": 0.22, "CA_ROTOR3_PX": 0.13, "CA_ROTOR3_PY": -0.22}, "independently"),
    ({"MOT_W_MAX": 90.0}, "not above MOT_W_IDLE"),
    ({"MOT_KT": 1e-7}, "not above the weight"),
    ({"VEH_IXY": 0.5}, "not positive definite")])
def test_the_pre_arm_check_refuses_an_airframe_that_cannot_fly(over, says):
    m = airframe.Mixer(_store(**over))
    assert says in m.check() and m.check().startswith("airframe: ")
    assert list(m.motors((0.0,) * 12, (15.0, 0.0, 0.0, 0.0), True)) == [0.0] * m.n
    assert airframe.Mixer(_store()).check() is None and airframe.Mixer(ParamStore()).check() is None


def test_the_airframe_does_not_change_while_armed():
    armed = {"v": False}
    s = _store()
    m = airframe.Mixer(s)
    m.watch(lambda: armed["v"])
    armed["v"] = True
    s.set("VEH_J_PHI", 2.0)              # a gain of the laws' model: taken in flight
    m.on_params(s)
    assert m.A[allocation.A_JQ] == 2.0
    s.set("CA_ROTOR0_PX", 0.2)
    with pytest.raises(ValueError, match="cannot change while armed"):
        m.on_params(s)
    armed["v"] = False
    m.on_params(s)
    assert m.values is not None and m.check() is None


def test_motor_outputs_travel_as_pymavlink_packs_them():
    mav, sink = hil.make_mav(1, 1)
    codec = hilcodec.Codec(1, 1)
    cmd = np.array([0.1, 0.7051234, 1.0, 0.0])
    a = codec.motors(123456, cmd, True)
    mav.seq = 0
    b = hil.encode_motors(mav, sink, 123456, cmd, True)
    assert a == b
    tu, got, armed = hilcodec.parse_motors(a, 4)
    assert tu == 123456 and armed and list(got) == [float(np.float32(x)) for x in cmd]
    m = mav.parse_buffer(a)[0]
    assert hil.decode_motors(m, 4)[1] == list(got)
    # thrust in newtons is not a motor output: refused, by the fast path and by pymavlink's
    paper = hilcodec.Codec(1, 1).controls(1000, (15.2, 0.1, 0.0, 0.0), True)
    with pytest.raises(ValueError, match="CA_ROTOR_COUNT"):
        hilcodec.parse_motors(paper, 4)
    with pytest.raises(ValueError, match="outside -1..1"):
        hil.decode_motors(mav.parse_buffer(paper)[0], 4)
    assert hilcodec.parse_motors(b"\xfd\x00junk", 4) is None
