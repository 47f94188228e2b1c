import math

import pytest

from harness import derivative, hover_thrust, rk4_step
from sitl.dynamics import Airframe, Vehicle

VEH = Vehicle()


def test_hover_is_an_equilibrium():
    s = [1.0, 2.0, 4.0, 0, 0, 0, 0, 0, 0, 0, 0, 0]
    d = derivative(VEH, s, (hover_thrust(VEH), 0, 0, 0), (0, 0, 0))
    assert all(abs(x) < 1e-12 for x in d)


def test_tilted_hover_thrust_holds_altitude():
    s = [0, 0, 4.0, 0, 0, 0, 0.2, -0.1, 0.3, 0, 0, 0]
    d = derivative(VEH, s, (hover_thrust(VEH, 0.2, -0.1), 0, 0, 0), (0, 0, 0))
    assert abs(d[5]) < 1e-12


def test_thrust_direction_matches_eq1():
    # positive pitch with psi = 0 accelerates +x; positive roll accelerates -y (eq. 1)
    s = [0, 0, 4.0, 0, 0, 0, 0, 0.1, 0, 0, 0, 0]
    assert derivative(VEH, s, (20, 0, 0, 0), (0, 0, 0))[3] > 0
    s = [0, 0, 4.0, 0, 0, 0, 0.1, 0, 0, 0, 0, 0]
    assert derivative(VEH, s, (20, 0, 0, 0), (0, 0, 0))[4] < 0


def test_rk4_is_fourth_order():
    s0 = [0, 0, 4.0, 0.5, -0.3, 0.1, 0.1, -0.2, 0.3, 0.5, -0.4, 0.2]
    u = (17.0, 0.3, -0.2, 0.1)

    def run(h, T=1.0):
        s = list(s0)
        for _ in range(int(round(T / h))):
            s = rk4_step(VEH, s, u, (0.2, -0.1, 0.3), h)
        return s
    ref = run(1e-4)
    e1 = max(abs(a - b) for a, b in zip(run(0.02), ref))
    e2 = max(abs(a - b) for a, b in zip(run(0.01), ref))
    assert 12 < e1 / e2 < 20   # 2^4 = 16


def test_ground_contact_and_liftoff():
    a = Airframe(VEH, [2, 3, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0])
    for _ in range(100):
        a.step((0.5 * VEH.mass * VEH.g, 0, 0, 0), (0, 0, 0), 0.001)
    assert a.landed and a.s[2] == 0.0
    a.step((1.2 * VEH.mass * VEH.g, 0, 0, 0), (0, 0, 0), 0.001)
    assert not a.landed and a.s[2] > 0
    for _ in range(2000):
        a.step((0.0, 0, 0, 0), (0, 0, 0), 0.001)
    assert a.landed and a.s[2] == 0.0 and a.s[5] == 0.0


def test_thrust_cannot_pull():
    a = Airframe(VEH, [0, 0, 5, 0, 0, 0, 0, 0, 0, 0, 0, 0], landed=False)
    uc = a.step((-50.0, 0, 0, 0), (0, 0, 0), 0.001)
    assert uc[0] == 0.0
    assert a.s[5] == pytest.approx(-VEH.g * 0.001, rel=1e-9)


def test_vehicle_config_errors():
    with pytest.raises(ValueError, match="mass"):
        Vehicle.from_dict({"mass": 0})
    with pytest.raises(ValueError, match="unknown"):
        Vehicle.from_dict({"mas": 1})
    assert Vehicle.from_dict({"thrust_max": None}).thrust_max == math.inf
