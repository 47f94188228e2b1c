"""ASMC (eqs. 63-66), H-infinity (eqs. 67-68) and the four-leaf rose."""
import math

import numpy as np
import pytest

from fc.laws import asmc, hinf
from harness import SubsystemLaw
from fc.param_table import defaults

hinf_Y = hinf.Y68


def ASMCLaw(lam, ks, kap1, kap2, eps1):
    return SubsystemLaw(asmc, asmc.gains(lam, ks, kap1, kap2, eps1))
from gcs.config.trajectories import Rose


def test_asmc_gain_rises_outside_the_band_and_decays_inside():
    law = ASMCLaw(1.4, 7.9, 20.0, 1.0, 0.05)
    h = 1e-3
    # outside the band (|s| = 0.5 > eps1): nu' = kappa1 |s| / kappa2 = 10 per second
    law.nu = 1.0
    law.update(0.0, 0.5, 0.0, h)
    assert law.nu == pytest.approx(1.0 + h * 10.0)
    nus = [law.nu]
    for _ in range(100):
        law.update(0.0, 0.5, 0.0, h)
        nus.append(law.nu)
    assert all(b > a for a, b in zip(nus, nus[1:]))
    # inside (eps2 <= |s| = 0.02 < eps1): nu' = -kappa1 kappa2 / |s| = -1000 per second
    law.nu = 3.0
    law.update(0.0, 0.02, 0.0, h)
    assert law.nu == pytest.approx(3.0 - h * 1000.0)
    for _ in range(5000):
        law.update(0.0, 0.02, 0.0, h)
    assert law.nu == 0.0                       # decays, never below zero
    # below eps2 = eps1 / 10: frozen
    law.nu = 2.0
    law.update(0.0, 0.001, 0.0, h)
    assert law.nu == 2.0
    # at nu = 0 and |s| >= eps2 it restarts: kappa1 kappa2 / |s|
    law.nu = 0.0
    law.update(0.0, 0.5, 0.0, h)
    assert law.nu == pytest.approx(h * 20.0 / 0.5)


def test_asmc_control_law():
    law = ASMCLaw(2.0, 3.0, 0.0, 1.0, 0.05)
    law.nu = 0.7
    v, v1, s = law.update(0.1, -0.5, 0.0, 1e-3)
    assert s == pytest.approx(-0.5 + 2.0 * 0.1)
    assert v1 == pytest.approx(-3.0 * s)
    assert v == pytest.approx(-3.0 * s + 0.7)     # -nu sign(s), s < 0


def test_asmc_rejects_a_disturbance_larger_than_its_linear_part():
    law = ASMCLaw(1.4, 2.0, 50.0, 1.0, 0.02)
    e, ed, h = 0.5, 0.0, 1e-3
    tail = []
    for k in range(20000):
        v, _, s = law.update(e, ed, 0.0, h)
        edd = v + 3.0                 # constant matched disturbance
        e, ed = e + h * ed, ed + h * edd
        if k >= 10000:
            tail.append((e, s, law.nu))
    E, S, NU = (np.array(x) for x in zip(*tail))
    # without adaptation the linear part alone would leave e = 3 / (k_s lambda) = 1.07
    assert np.abs(E).max() < 0.1 and np.abs(S).max() < 0.2
    assert NU.mean() > 1.5            # the gain has grown to carry the disturbance


def test_hinf_Y_at_hand_computed_points():
    assert hinf_Y(0.0, 0.0, 0.0) == (0.0, 0.0, 0.0)
    # phi = pi/2 only: Y = (-sin(phi)(cos 0 + cos 0), -0, 0) = (-2, 0, 0)
    assert hinf_Y(math.pi / 2, 0, 0) == pytest.approx((-2.0, 0.0, 0.0), abs=1e-12)
    # theta = pi/2: (0 - 0, -1 (1 + 1) - 0, 0 - 0) = (0, -2, 0)
    assert hinf_Y(0, math.pi / 2, 0) == pytest.approx((0.0, -2.0, 0.0), abs=1e-12)
    # psi = pi/2, theta = pi/2: (1*1*1 - 0, -1 (1 + 0) - 0, 0 - 1 (1 + 0)) = (1, -1, -1)
    assert hinf_Y(0, math.pi / 2, math.pi / 2) == pytest.approx((1.0, -1.0, -1.0), abs=1e-12)
    p, t, s = 0.3, -0.2, 0.5
    Y = hinf_Y(p, t, s)
    assert Y[0] == pytest.approx(math.sin(s) * math.sin(t) * math.cos(p) - math.sin(p) * (math.cos(s) + math.cos(t)))
    assert Y[1] == pytest.approx(-math.sin(t) * (1 + math.cos(s) * math.cos(p)) - math.sin(s) * math.sin(p))
    assert Y[2] == pytest.approx(math.cos(s) * math.sin(t) * math.sin(p) - math.sin(s) * (math.cos(p) + math.cos(t)))


def hinf_torque(p, e, ed):
    """Eq. (67) per axis (phi, theta, psi), N m, for attitude errors e and error rates ed."""
    Y = hinf_Y(*e)
    return tuple(p[f"{pre}_HI_B"] * Y[i] - p[f"{pre}_HI_A"] * ed[i] for i, pre in enumerate(("PHI", "THE", "PSI")))


def test_hinf_torque_is_eq67_and_a_pd_near_zero():
    g = defaults(CTRL_TYPE=hinf.ID)
    e, ed = (0.3, -0.2, 0.5), (0.1, 0.2, -0.3)
    Y = hinf_Y(*e)
    tq = hinf_torque(g, e, ed)
    for i, pre in enumerate(("PHI", "THE", "PSI")):
        a, b = g[f"{pre}_HI_A"], g[f"{pre}_HI_B"]
        assert tq[i] == pytest.approx(b * Y[i] - a * ed[i])
        law = SubsystemLaw(hinf, hinf.pack(g, ("phi", "theta", "psi")[i], 1.0), attitude_errors=e)
        assert law.update(e[i], ed[i], 0.0, 1e-3)[0] == tq[i]      # the kernel is eq. (67) too
    small = hinf_torque(g, (1e-4, -2e-4, 3e-4), (0, 0, 0))
    assert small == pytest.approx(tuple(-2 * g[f"{pre}_HI_B"] * x for pre, x in
                                        zip(("PHI", "THE", "PSI"), (1e-4, -2e-4, 3e-4))), rel=1e-3)


def test_rose_derivatives_match_finite_differences():
    r = Rose()
    t = np.linspace(0, 60, 601)
    h = 1e-5
    p0, v0, a0, _ = r.eval(t)
    pp, vp, _, _ = r.eval(t + h)
    pm, vm, _, _ = r.eval(t - h)
    assert np.abs((pp - pm) / (2 * h) - v0).max() < 1e-6
    assert np.abs((vp - vm) / (2 * h) - a0).max() < 1e-6
    # polar form: r = a cos(2 w t) at angle w t
    rad = np.hypot(p0[0], p0[1])
    assert rad == pytest.approx(np.abs(5.0 * np.cos(0.6 * t)), abs=1e-12)
