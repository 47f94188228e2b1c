import numpy as np
import pytest
from scipy.signal import welch

from harness import Disturbance
from sitl.wind import DrydenGust, WindConfig, mil8785c_low_altitude


def _series(cfg, h, n, seed=3):
    g = DrydenGust(cfg, h, seed)
    return np.array([g.step() for _ in range(n)])


def test_sample_std_matches_sigma():
    cfg = WindConfig.from_dict({"L_u": 2.0, "L_v": 2.0, "L_w": 1.0, "window": None})
    y = _series(cfg, 0.01, 300_000)   # 3000 s, 1500 correlation times of u
    for i, s in enumerate((cfg.sigma_u, cfg.sigma_v, cfg.sigma_w)):
        assert abs(y[:, i].std() / s - 1) < 0.05


def test_std_independent_of_step():
    cfg = WindConfig.from_dict({"L_u": 2.0, "L_v": 2.0, "L_w": 1.0})
    y = _series(cfg, 0.1, 100_000)
    assert abs(y[:, 0].std() / cfg.sigma_u - 1) < 0.05
    assert abs(y[:, 2].std() / cfg.sigma_w - 1) < 0.05


def test_spectrum_corner_near_V_over_L():
    V, L, h = 1.0, 2.0, 0.01
    cfg = WindConfig.from_dict({"L_u": L, "airspeed": V})
    y = _series(cfg, h, 400_000)[:, 0]
    f, P = welch(y, fs=1 / h, nperseg=2 ** 15)
    w = 2 * np.pi * f
    wc = V / L
    low = P[(w > 0) & (w <= 0.3 * wc)].mean()       # first-order filter: flat to ~ 1/(1 + 0.09)
    at = P[(w > 0.9 * wc) & (w < 1.1 * wc)].mean()   # half power at the corner
    far = P[(w > 2.7 * wc) & (w < 3.3 * wc)].mean()  # 1 / (1 + 9)
    assert 0.35 < at / low < 0.65
    assert far / low < 0.2


def test_seeded_and_reproducible():
    cfg = WindConfig.from_dict({})
    a = _series(cfg, 0.001, 1000, seed=7)
    b = _series(cfg, 0.001, 1000, seed=7)
    c = _series(cfg, 0.001, 1000, seed=8)
    assert np.array_equal(a, b) and not np.array_equal(a, c)


def test_mil8785c_preset_matches_reading():
    p = mil8785c_low_altitude(4.0, 15 * 0.514444)
    assert p["L_u"] == pytest.approx(29.8, abs=0.1)
    assert p["L_w"] == pytest.approx(4.0, abs=0.01)
    assert p["sigma_u"] == pytest.approx(1.51, abs=0.01)
    assert p["sigma_w"] == pytest.approx(0.77, abs=0.01)


def test_window_and_force_model():
    cfg = WindConfig.from_dict({"window": [1.0, 2.0], "drag_coeff": [2.0, 2.0, 2.0]})
    d = Disturbance(cfg, 0.001, 1)
    f, g = d.step(0.5, (0, 0, 0))
    assert f == (0.0, 0.0, 0.0)
    f, g = d.step(1.5, (0, 0, 0))
    assert f == pytest.approx(tuple(2.0 * x for x in g))
    cfg = WindConfig.from_dict({"window": None, "relative": 1.0})
    f, g = Disturbance(cfg, 0.001, 1).step(0.0, (1.0, 0, 0))
    assert f[0] == pytest.approx(g[0] - 1.0)


@pytest.mark.parametrize("bad,msg", [({"preset": "x"}, "preset"), ({"L_u": 0}, "L_u"),
                                     ({"window": [3, 1]}, "window"), ({"sigma_w": -1}, "sigma_w"),
                                     ({"foo": 1}, "unknown"), ({"drag_coeff": [1, 2]}, "drag_coeff")])
def test_wind_config_errors(bad, msg):
    with pytest.raises(ValueError, match=msg):
        WindConfig.from_dict(bad)


def test_expm_and_lyapunov_equal_scipys():
    """The simulator discretises the shaping filters without scipy; the matrices are scipy's."""
    import scipy.linalg as sl
    from sitl import wind
    rng = np.random.default_rng(0)
    for _ in range(100):
        n = int(rng.integers(1, 5))
        M = rng.normal(size=(n, n)) * 10 ** rng.uniform(-4, 0)
        ref = sl.expm(M)
        assert np.max(np.abs(wind.expm(M) - ref)) <= 1e-13 * np.max(np.abs(ref))
    for kind, L in (("u", 200.0), ("v", 200.0), ("w", 50.0)):
        A, B, C, P = wind.shaping_filter(kind, 1.0, L, 10.0)
        ref = sl.solve_continuous_lyapunov(A, -B @ B.T)
        assert np.max(np.abs(P - ref)) <= 1e-14 * np.max(np.abs(ref))
        assert np.max(np.abs(A @ P + P @ A.T + B @ B.T)) <= 1e-13 * np.max(np.abs(P))


def test_a_constant_wind_by_configuration():
    """The wind model is chosen in the config; the constant one blows its mean in the window."""
    from sitl.config import from_dict
    from sitl.simulator import Simulator
    cfg = from_dict({"wind": {"model": "constant", "mean": [2.0, -1.0, 0.5], "window": [0.01, 0.02],
                              "drag_coeff": [1.5, 1.5, 1.5]}})
    assert cfg.wind.as_dict()["mean"] == [2.0, -1.0, 0.5] and cfg.wind.model == "constant"
    sim = Simulator(cfg, seed=1)
    rows = np.array([sim.apply((0.0, 0.0, 0.0, 0.0), True) for _ in range(30)])
    tf, gust, force = rows[:, 1], rows[:, 18:21], rows[:, 21:24]
    inside = (tf >= 0.01) & (tf < 0.02)
    assert inside.sum() == 10
    assert np.all(gust[inside] == (2.0, -1.0, 0.5)) and np.all(force[inside] == (3.0, -1.5, 0.75))
    assert np.all(force[~inside] == 0.0)
    with pytest.raises(ValueError, match="unknown wind key"):
        WindConfig.from_dict({"model": "constant", "L_u": 3.0})
    with pytest.raises(ValueError, match="wind.model"):
        WindConfig.from_dict({"model": "vonkarman"})
