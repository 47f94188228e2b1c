"""Predicted against measured (gcs/promise.py): the bound of (35)-(36) and the envelope of (47)
for the disturbance a run saw, against the error it reached."""
import math

import numpy as np
import pytest

from gcs.analysis import promise


def _fly(k1, k2, zeta, h=1e-3, T=30.0, x0=(0.5, -0.2)):
    """x' = (A - B K) x + (0, zeta(t)), RK4 with zeta held over each step (as the simulator)."""
    n = int(T / h) + 1
    t = np.arange(n) * h
    e, ed = np.empty(n), np.empty(n)
    x = np.array(x0, float)
    for i in range(n):
        e[i], ed[i] = x
        z = zeta(t[i])
        f = lambda x: np.array([x[1], -k1 * x[0] - k2 * x[1] + z])    # noqa: E731
        a = f(x)
        b = f(x + 0.5 * h * a)
        c = f(x + 0.5 * h * b)
        d = f(x + h * c)
        x = x + h / 6 * (a + 2 * b + 2 * c + d)
    edd = np.empty(n)
    edd[:-1] = np.diff(ed) / h
    edd[-1] = edd[-2]
    return t, e, ed, edd


def test_the_promise_holds_for_the_measured_disturbance_and_says_how_loose_it_is():
    t, e, ed, edd = _fly(11.0762, 7.9104, lambda s: 0.8 * math.sin(3 * s) + 0.3 * np.sign(math.sin(17 * s)))
    r = promise.check(t, e, ed, edd, 11.0762, 7.9104, 0.89, 0.05, t0=1.0, gust=1e-4)
    assert r["certified"] and r["held"] and r["envelope_held"]
    assert r["delta"] == pytest.approx(1.1 ** 2, rel=0.02)           # max zeta^2, measured
    assert r["measured_after_T"] < r["bound_after_T"]
    # the bound follows (35) for this delta at the certificate's lambda_min(P)
    assert r["bound"] == pytest.approx(math.sqrt(0.05 * r["delta"] / (r["min_eig_P"] * 0.89)))
    # a delta far too small (the gust alone, say) gives a bound that the run breaks
    assert r["gust"]["held"] is False


def test_reach_time_and_the_envelope_from_a_large_start():
    t, e, ed, edd = _fly(11.0762, 7.9104, lambda s: 0.05, x0=(3.0, 0.0))
    r = promise.check(t, e, ed, edd, 11.0762, 7.9104, 0.89, 0.05, t0=0.0)
    assert r["reach_time"] > 1.0 and r["held"] and r["envelope_worst_ratio"] <= 1.0


def test_no_promise_without_a_certificate_or_a_window():
    t, e, ed, edd = _fly(2.0, 5.0, lambda s: 0.1, T=2.0)
    r = promise.check(t, e, ed, edd, 2.0, 5.0, 0.89, 0.05)
    assert not r["certified"] and "held" not in r and "alpha / 2" in r["why_not"]
    r = promise.check(t, e, ed, edd, 11.0762, 7.9104, 0.89, 0.05, t0=10.0)
    assert "held" not in r and "shorter" in r["why_not"]


def test_gust_delta():
    from sitl.truthlog import DTYPE
    d = np.zeros(4, DTYPE)
    d["delta_x"], d["delta_z"] = [0, 1.6, 0, 0], [0, 1.6, -3.2, 0]
    assert promise.gust_delta(d, 1.6) == pytest.approx(4.0)
