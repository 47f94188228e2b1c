import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink

from fc.mission_encoding import Item, MissionInvalid, trajectory_from_items
from fc.services.mission_protocol import MissionServer
from fc.trajectory import Trajectory
from gcs.config.trajectories import Circle, mission_items


@pytest.mark.parametrize("name,knots,samples", [("circle", 10, 50001), ("rose", 3, 25001)])
def test_reconstructed_within_1mm_and_1pct(name, knots, samples):
    """The mission's samples (0.1 mm quantised) rebuilt by the FC's splines: position within
    1 mm, velocity and acceleration within 1 % of their range, over the whole 500 s."""
    from gcs.config.trajectories import Rose
    c = Circle() if name == "circle" else Rose()
    traj, _, _ = trajectory_from_items(mission_items(c, 500.0, 0.1, knots, 1))
    t = np.linspace(0, 500, samples)
    pos, vel, acc, _ = c.eval(t)
    got = np.array([traj.eval_flat(ti)[:9] for ti in t])
    for k, ref in enumerate((pos, vel, acc)):
        for i in range(3):
            err = np.abs(got[:, 3 * k + i] - ref[i]).max()
            assert err < (1e-3 if k == 0 else 0.01 * np.abs(ref[i]).max()), (name, k, i, err)


def test_trajectory_holds_outside_its_span():
    tr = Trajectory([0, 1, 2, 3], [[0, 0, 0], [1, 0, 0], [2, 0, 0], [3, 0, 1]])
    p, v, a, *_ = tr.eval(-1)
    assert p == (0, 0, 0) and v == (0, 0, 0)
    p, v, a, *_ = tr.eval(10)
    assert p == pytest.approx((3, 0, 1)) and v == (0, 0, 0)


def _items(over=None):
    its = mission_items(Circle(), 1.0, 0.25, 1, 1)
    over = over or {}
    return [Item(**{**it.__dict__, **over.get(it.seq, {})}) for it in its]


@pytest.mark.parametrize("over,code", [
    ({0: {"command": 16}}, mavlink.MAV_MISSION_UNSUPPORTED),
    ({0: {"param1": 0.0}}, mavlink.MAV_MISSION_INVALID_PARAM1),
    ({0: {"param2": 1.5}}, mavlink.MAV_MISSION_INVALID_PARAM2),
    ({2: {"frame": 3}}, mavlink.MAV_MISSION_UNSUPPORTED_FRAME),
    ({2: {"command": 178}}, mavlink.MAV_MISSION_UNSUPPORTED),
    ({2: {"z": float("nan")}}, mavlink.MAV_MISSION_INVALID_PARAM7),
])
def test_invalid_missions(over, code):
    with pytest.raises(MissionInvalid) as e:
        trajectory_from_items(_items(over))
    assert e.value.code == code


class _Msg:
    def __init__(self, type_, src=(255, 190), **kw):
        self._t, self._src = type_, src
        self.__dict__.update(kw)

    def get_type(self):
        return self._t

    def get_srcSystem(self):
        return self._src[0]

    def get_srcComponent(self):
        return self._src[1]


def _server():
    mav = mavlink.MAVLink(None, 1, 1)
    got = []
    return MissionServer(mav, lambda *a: got.append(a)), got


def _upload(srv, items, now=0.0):
    out = srv.handle(_Msg("MISSION_COUNT", count=len(items), mission_type=0, target_system=1), now)
    while out and out[-1].get_type() == "MISSION_REQUEST_INT":
        it = items[out[-1].seq]
        m = _Msg("MISSION_ITEM_INT", mission_type=0, **{k: getattr(it, k) for k in it.__dataclass_fields__})
        out = srv.handle(m, now)
    return out


def test_upload_download_and_failed_upload_keeps_old_mission():
    srv, got = _server()
    good = _items()
    out = _upload(srv, good)
    assert out[-1].get_type() == "MISSION_ACK" and out[-1].type == mavlink.MAV_MISSION_ACCEPTED
    assert len(srv.items) == len(good) and got[-1][1] is not None
    bad = _items(over={0: {"param1": -1.0}})
    out = _upload(srv, bad)
    assert out[-1].type == mavlink.MAV_MISSION_INVALID_PARAM1
    assert srv.items == good                     # the old mission is kept
    r = srv.handle(_Msg("MISSION_REQUEST_LIST", mission_type=0), 0)
    assert r[0].count == len(good)
    r = srv.handle(_Msg("MISSION_REQUEST_INT", seq=2, mission_type=0), 0)
    assert r[0].get_type() == "MISSION_ITEM_INT" and r[0].x == good[2].x


def test_upload_timeout_retries_then_cancels():
    srv, _ = _server()
    srv.handle(_Msg("MISSION_COUNT", count=3, mission_type=0), 0.0)
    reqs = []
    t = 0.0
    for _ in range(10):
        t += 1.6
        reqs += srv.tick(t)
    assert [m.get_type() for m in reqs[:5]] == ["MISSION_REQUEST_INT"] * 5
    assert reqs[5].get_type() == "MISSION_ACK"
    assert reqs[5].type == mavlink.MAV_MISSION_OPERATION_CANCELLED
    assert srv.up is None


def test_fence_and_rally_refused():
    srv, _ = _server()
    r = srv.handle(_Msg("MISSION_COUNT", count=3, mission_type=mavlink.MAV_MISSION_TYPE_FENCE), 0)
    assert r[0].type == mavlink.MAV_MISSION_UNSUPPORTED
    r = srv.handle(_Msg("MISSION_REQUEST_LIST", mission_type=mavlink.MAV_MISSION_TYPE_RALLY), 0)
    assert r[0].count == 0


def test_upload_refused_while_flying():
    mav = mavlink.MAVLink(None, 1, 1)
    srv = MissionServer(mav, lambda *a: None, lambda: (False, "flying"))
    r = srv.handle(_Msg("MISSION_COUNT", count=3, mission_type=0), 0)
    assert r[0].type == mavlink.MAV_MISSION_DENIED


def test_infeasible_trajectory_refused():
    # 0.5 m written as 500 m (a local-frame file scaled by 1e7 instead of 1e4): refused
    its = mission_items(Circle(), 2.0, 0.5, 1, 1)
    bad = [its[0]] + [Item(**{**it.__dict__, "x": it.x * 1000}) for it in its[1:]]
    with pytest.raises(MissionInvalid, match="check the units"):
        trajectory_from_items(bad)


@pytest.mark.parametrize("n,natural", [(2, True), (3, True), (4, False), (7, False), (7, True), (2000, False)])
def test_interpolating_spline_equals_scipys(n, natural):
    """The FC fits without scipy (it stays out of the FC's memory); the splines are scipy's."""
    from scipy.interpolate import CubicSpline
    from fc.trajectory import interpolating_spline
    rng = np.random.default_rng(n)
    t = np.cumsum(rng.uniform(0.05, 0.15, n))
    y = np.sin(t) + rng.normal(0, 1e-3, n)
    x, pieces = interpolating_spline(t, y, natural=natural)
    ref = CubicSpline(t, y, bc_type="natural" if natural else "not-a-knot")
    assert np.array_equal(x, ref.x)
    assert np.allclose(pieces, ref.c.T, rtol=1e-10, atol=1e-10 * np.abs(ref.c).max())


@pytest.mark.parametrize("n,m", [(5000, 10), (5000, 3), (40, 10), (17, 4)])
def test_lsq_spline_equals_scipys(n, m):
    from scipy.interpolate import PPoly, make_lsq_spline
    from fc.trajectory import lsq_spline
    rng = np.random.default_rng(m)
    t = np.arange(n) * 0.1
    y = 5 * np.cos(0.3 * t) + np.round(rng.normal(0, 1e-4, n), 4)
    knots = np.append(t[::m][:-1], t[-1]) if (n - 1) % m else t[::m]
    x, pieces = lsq_spline(t, y, knots)
    pp = PPoly.from_spline(make_lsq_spline(t, y, np.r_[[knots[0]] * 3, knots, [knots[-1]] * 3], k=3))
    keep = np.nonzero(np.diff(pp.x) > 0)[0]
    ref = pp.c[:, keep].T
    assert np.array_equal(x, np.append(pp.x[keep], pp.x[-1]))
    for col in range(4):       # a s^3, b s^2, c s, d: each within 1e-9 of its own scale
        assert np.allclose(pieces[:, col], ref[:, col], rtol=0, atol=1e-9 * np.abs(ref[:, col]).max())


def test_piece_hint_gives_the_binary_searchs_piece():
    """traj_eval remembers the last piece per axis; any hint gives the same values."""
    import random
    from gcs.config.trajectories import Rose
    a, _, _ = trajectory_from_items(mission_items(Rose(), 30.0, 0.1, 3, 1))
    b, _, _ = trajectory_from_items(mission_items(Rose(), 30.0, 0.1, 3, 1))
    rnd = random.Random(2)
    ts = [k * 0.001 for k in range(-50, 30100, 7)] + [rnd.uniform(-2, 33) for _ in range(3000)]
    ts += list(a.X[::5])                  # exactly on breakpoints
    for t in ts:
        b.off[5:] = rnd.randrange(-1, 400)  # a wrong hint
        assert a.eval_flat(t) == b.eval_flat(t), t
