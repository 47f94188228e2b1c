import math
import random

import pytest

from fc.control import FlightController
from fc.laws import asmc, dsmc, hinf, ismc, pd
from fc.laws.base import sign
from harness import SubsystemLaw
from fc.param_table import defaults

PD, DSMC, ISMC, ASMC, HINF = (L.ID for L in (pd, dsmc, ismc, asmc, hinf))


def PDLaw(k1, k2, use_ff):
    return SubsystemLaw(pd, (k1, k2, 1.0 if use_ff else 0.0))


def DSMCLaw(k1, k2, rho):
    return SubsystemLaw(dsmc, (k1, k2, rho))


def ISMCLaw(k1, k2, G, R, q, form):
    return SubsystemLaw(ismc, (k1, k2, G[0], G[1], ismc.amplitude(G, R, q, form)))


def _double_integrator(law, q, zeta, T=5.0, h=1e-3, e0=1.0, ed0=0.0):
    """e'' = q u + zeta(t); law gives v = q u. Returns times, e, sliding vars."""
    e, ed = e0, ed0
    ts, es, ss = [], [], []
    law.reset(e, ed)
    for k in range(int(T / h)):
        t = k * h
        v, _, s = law.update(e, ed, 0.0, h)
        edd = v + zeta(t)
        e, ed = e + h * ed + 0.5 * h * h * edd, ed + h * edd
        ts.append(t)
        es.append(e)
        ss.append(s)
    return ts, es, ss


def test_dsmc_sliding_variable_reaches_zero_in_finite_time():
    k1, k2, rho = 11.0762, 7.9104, 30.0
    zeta = lambda t: 1.5 * math.sin(2 * t)    # k2 * |zeta| = 11.9 < rho
    law = DSMCLaw(k1, k2, rho)
    ts, es, ss = _double_integrator(law, 1.0, zeta, e0=0.5)
    # sigma(0) = k1 e0 = 5.54; |sigma'| >= rho - k2 max|zeta| = 18.1 -> reached before 0.31 s
    band = 2 * rho * 1e-3
    first = next(t for t, s in zip(ts, ss) if abs(s) <= band)
    assert first < 5.54 / (rho - k2 * 1.5) + 0.01
    assert all(abs(s) <= band for t, s in zip(ts, ss) if t > first)


def test_dsmc_on_surface_is_the_pd():
    # on sigma = 0, w = -(k1 e + k2 e'): the error decays like the PD design
    law = DSMCLaw(11.0762, 7.9104, 30.0)
    ts, es, _ = _double_integrator(law, 1.0, lambda t: 0.0, T=8.0)
    assert abs(es[-1]) < 1e-3


def test_ismc_rejects_matched_disturbance():
    q = 1 / 1.2
    law = ISMCLaw(11.0762, 7.9104, (0.1, 0.1), 2.0, q, 0)
    # literal amplitude: q^3 G2 R / (G G^T) = 5 q^3 R
    assert law.amp == pytest.approx(5 * q ** 3 * 2.0)
    zeta = lambda t: 2.0 * math.sin(3 * t)   # |zeta| < amp = 5.79
    ts, es, ss = _double_integrator(law, q, zeta, T=6.0)
    assert max(abs(s) for s in ss) < 3 * 0.1 * law.amp * 1e-3 * 2
    # nominal dynamics recovered: compare with the undisturbed PD
    ts2, es2, _ = _double_integrator(PDLaw(11.0762, 7.9104, False), q, lambda t: 0.0, T=6.0)
    assert max(abs(a - b) for a, b in zip(es, es2)) < 2e-3


def test_ismc_textbook_amplitude():
    law = ISMCLaw(1, 1, (0.1, 0.1), 2.0, 1.0, 1)
    assert law.amp == pytest.approx(2.0 / (0.02 * 0.1))


def test_sign():
    assert (sign(2.0), sign(-1e-30), sign(0.0)) == (1.0, -1.0, 0.0)


@pytest.mark.parametrize("ctrl", [PD, DSMC, ISMC, ASMC, HINF])
def test_hover_hold(ctrl):
    fc = FlightController(defaults(CTRL_TYPE=ctrl))
    s = [1, 2, 4, 0, 0, 0, 0, 0, 0, 0, 0, 0]
    out = fc.update(s, ((1, 2, 4), (0, 0, 0), (0, 0, 0), 0.0, 0.0, 0.0), 1e-3)
    assert out.u[0] == pytest.approx(1.6 * 9.8)
    assert out.u[1:] == pytest.approx((0, 0, 0), abs=1e-12)


def test_outer_loop_inversion_is_exact():
    """The commanded angles, reached, produce the desired accelerations of eqs. (11), (16)."""
    r = random.Random(4)
    g = defaults(CTRL_TYPE=PD, REF_BW=1e6)
    for _ in range(30):
        psi = r.uniform(-3, 3)
        fc = FlightController(g)
        s = [r.uniform(-1, 1), r.uniform(-1, 1), 4, 0, 0, 0, 0, 0, psi, 0, 0, 0]
        fc.reset(s)
        out = fc.update(s, ((0, 0, 4), (0, 0, 0), (0, 0, 0), psi, 0, 0), 1e-3)
        ph, th = out.cmd_att
        ax = -g["X_K1"] * s[0]
        ay = -g["Y_K1"] * s[1]
        G = g["VEH_GRAV"]  # u_zz = 0 at zero altitude error
        px = (math.tan(th) * math.cos(psi) + math.tan(ph) * math.sin(psi) / math.cos(th)) * G
        py = (math.tan(th) * math.sin(psi) - math.tan(ph) * math.cos(psi) / math.cos(th)) * G
        assert (px, py) == pytest.approx((ax, ay), abs=1e-9)


@pytest.mark.parametrize("ctrl", [PD, DSMC, ISMC, ASMC, HINF])
def test_yaw_error_is_taken_the_short_way_round(ctrl):
    """psi arrives from a quaternion, in (-pi, pi]: at the seam the yaw torque must be the one a
    small error gives, not a turn of 2 pi the other way (an offboard setpoint of 180 deg)."""
    def torque(psi, rpsi):
        fc = FlightController(defaults(CTRL_TYPE=ctrl))
        s = [1, 2, 4, 0, 0, 0, 0, 0, psi, 0, 0, 0]
        fc.reset(s)
        for _ in range(5):
            out = fc.update(s, ((1, 2, 4), (0, 0, 0), (0, 0, 0), rpsi, 0.0, 0.0), 1e-3)
        return out.u[3]
    near = torque(0.0, 0.02)                         # 0.02 rad to turn
    assert near != 0.0
    assert torque(math.pi - 0.01, -math.pi + 0.01) == pytest.approx(near, rel=1e-6)
    assert torque(0.3, 0.3 + 6 * math.pi) == pytest.approx(0.0, abs=1e-6)     # unwrapped reference
