"""The FC's estimator (fc/estimator.py) on the simulator's sensor models (sitl/sensors.py):
attitude and gyro bias converge at rest and track a turn, delayed GPS fixes are compensated,
outliers are rejected by the innovation gate, silent sensors become unhealthy."""
import math

import numpy as np
import pytest

from fc.estimation import Estimator
from sitl.sensors import SensorConfig, Sensors


def fly(state_at, T, sensors=None, est=None, glitch=None, stamp_now=False):
    """Feed the estimator the sensors of the true states state_at(t) (paper frame, 12 states,
    unaccelerated) for T s; returns (estimator, errors: [(t, roll, pitch, yaw, position NED)])."""
    sn = sensors or Sensors(SensorConfig(), seed=11)
    est = est or Estimator()
    out = []
    for k in range(int(T * 1000)):
        t = k * 0.001
        s = state_at(t)
        if sn.due("imu", t):
            acc, gyro = sn.imu(s, (0.0, 0.0, 0.0))
            est.imu(t, acc, gyro)
        if sn.due("mag", t):
            est.mag(t, sn.mag(s))
        if sn.due("baro", t):
            _, alt, _ = sn.baro(t, s[2])
            est.baro(t, alt)
        if sn.due("gps", t):
            for (tf, lat, lon, alt, vel) in sn.gps(t, s):
                from fc.common.geo import global_to_ned
                ned = np.array(global_to_ned(lat, lon, alt, sn.home))
                if glitch and glitch[0] <= t < glitch[1]:
                    ned = ned + np.array([50.0, 0.0, 0.0])
                est.gps(t if stamp_now else tf, ned, vel, t_now=t)
        if k % 100 == 0 and est.t is not None:
            r, p, y = est.euler()
            true = (s[6], -s[7], -s[8])            # roll, pitch, yaw of the paper's angles
            pos = est.position - np.array([s[0], -s[1], -s[2]])
            dyaw = (y - true[2] + math.pi) % (2 * math.pi) - math.pi
            out.append((t, r - true[0], p - true[1], dyaw, pos))
    return est, out


def still(yaw_paper):
    return lambda t: (0.0, 0.0, 0.0) + (0.0,) * 3 + (0.0, 0.0, yaw_paper) + (0.0,) * 3


def test_at_rest_attitude_and_gyro_bias_converge():
    sn = Sensors(SensorConfig(), seed=11)
    est, err = fly(still(-math.radians(30)), 60.0, sensors=sn)
    late = [e for e in err if e[0] > 40]
    assert max(abs(e[1]) for e in late) < 0.01 and max(abs(e[2]) for e in late) < 0.01
    assert max(abs(e[3]) for e in late) < 0.02
    assert np.allclose(est.gyro_bias, sn.gyro_bias, atol=0.002), (est.gyro_bias, sn.gyro_bias)
    bias = np.linalg.norm(sn.gps_err[:2])
    assert max(np.linalg.norm(e[4][:2]) for e in late) < bias + 1.0     # the GPS's own error, no more


def test_a_steady_turn_is_tracked():
    rate = 0.5                                                    # rad/s, paper frame (z up)
    est, err = fly(lambda t: (0.0,) * 8 + (rate * t, 0.0, 0.0, rate), 40.0)
    late = [e for e in err if e[0] > 20]
    assert max(abs(e[3]) for e in late) < 0.05 and max(abs(e[1]) for e in late) < 0.02


def test_delayed_fixes_are_compensated():
    """Flying north at 5 m/s with fixes 0.11 s old (perfect sensors otherwise): fused at their
    time, the position has no lag; fused as if they were new, it falls behind."""
    v = 5.0
    traj = lambda t: (v * t, 0.0, 10.0, v, 0.0, 0.0) + (0.0,) * 6          # noqa: E731
    zero = {k: 0.0 for k in ("gyro_noise_density", "gyro_random_walk", "gyro_turn_on_bias_sigma",
                             "accel_noise_density", "accel_random_walk", "accel_turn_on_bias_sigma",
                             "mag_noise_density", "mag_random_walk", "baro_noise", "gps_xy_bias_sigma",
                             "gps_z_bias_sigma", "gps_xy_sigma", "gps_z_sigma", "gps_vxy_sigma",
                             "gps_vz_sigma")}
    lags = {}
    for stamp_now in (False, True):
        est = Estimator()
        est.x[0] = (0.0, v)
        est, err = fly(traj, 20.0, sensors=Sensors(SensorConfig.from_dict(zero), seed=12), est=est,
                       stamp_now=stamp_now)
        lags[stamp_now] = np.mean([e[4][0] for e in err if e[0] > 10])
    assert abs(lags[False]) < 0.01 and lags[True] < -0.2, lags


def test_a_gps_glitch_is_rejected_and_a_lasting_one_makes_the_gps_unhealthy():
    """Fixes 50 m off for 4 s: every one rejected (the estimate coasts on the IMU, metres at most,
    never the jump), the GPS unhealthy after ten in a row; good fixes again: taken, healthy."""
    sn = Sensors(SensorConfig(), seed=11)
    est, err = fly(still(0.0), 34.0, sensors=sn, glitch=(30.0, 34.0))
    assert est.rejected_total["gps"] >= 15 and est.health(34.0)["gps"] is False
    assert max(abs(e[4][0]) for e in err if e[0] > 30) < 10.0
    est, err = fly(still(0.0), 50.0, sensors=Sensors(SensorConfig(), seed=11), glitch=(30.0, 34.0))
    assert est.health(50.0)["gps"] is True
    assert max(abs(e[4][0]) for e in err if e[0] > 45) < 3.0


def test_gps_rejected_for_five_seconds_resets_the_estimate_to_it():
    """A lasting 50 m jump (the receiver is right, the estimate wrong, as far as the filter can
    tell): after GPS_RESET_T s of rejections position and velocity are reset to the fixes."""
    from fc.estimator import GPS_RESET_T
    est, err = fly(still(0.0), 45.0, sensors=Sensors(SensorConfig(), seed=11), glitch=(30.0, 45.0))
    jumped = [e for e in err if e[0] > 30.0 + GPS_RESET_T + 1.0]
    assert jumped and all(abs(e[4][0] - 50.0) < 3.0 for e in jumped)
    assert est.health(45.0)["gps"] is True


def test_an_accelerating_multirotor_keeps_its_attitude():
    """A multirotor's accelerometer points along its thrust: flying a circle (0.75 m/s, tilted
    towards its centre) the estimate must not drift to level; with the GPS-derived acceleration
    taken out, roll and pitch keep an RMS error below 0.03 rad (max 0.05): what is left is the
    accelerometer's turn-on bias over g (0.196 m/s^2: 0.02 rad), which this filter does not
    estimate (PX4's EKF2 does)."""
    from fc.common.frames import euler_to_quat  # noqa: F401 (frames the test state is built in)
    r, w, g = 5.0, 0.15, 9.81
    a = r * w * w                                    # centripetal, towards the centre

    def state(t):
        x, y = r * math.cos(w * t), r * math.sin(w * t)
        vx, vy = -r * w * math.sin(w * t), r * w * math.cos(w * t)
        ax, ay = -a * math.cos(w * t), -a * math.sin(w * t)
        # tilt so that the thrust gives (ax, ay, g): z up, yaw 0, paper angles
        theta = math.atan2(ax, g)
        phi = math.atan2(-ay * math.cos(theta), g)
        return (x, y, 4.0, vx, vy, 0.0, phi, theta, 0.0, 0.0, 0.0, 0.0), (ax, ay, 0.0)

    sn = Sensors(SensorConfig(), seed=5)
    est = Estimator()
    errs = []
    from fc.common.geo import global_to_ned
    for k in range(60_000):
        t = k * 0.001
        s, acc = state(t)
        if sn.due("imu", t):
            est.imu(t, *sn.imu(s, acc))
        if sn.due("mag", t):
            est.mag(t, sn.mag(s))
        if sn.due("baro", t):
            est.baro(t, sn.baro(t, s[2])[1])
        if sn.due("gps", t):
            for (tf, lat, lon, alt, vel) in sn.gps(t, s):
                est.gps(tf, np.array(global_to_ned(lat, lon, alt, sn.home)), vel, t_now=t)
        if t > 30.0 and k % 100 == 0:
            ro, pi, _ = est.euler()
            errs += [ro - s[6], pi + s[7]]
    errs = np.abs(errs)
    assert np.sqrt(np.mean(errs ** 2)) < 0.03 and errs.max() < 0.05, (np.sqrt(np.mean(errs ** 2)), errs.max())


def test_a_silent_sensor_is_unhealthy():
    est, _ = fly(still(0.0), 5.0)
    h = est.health(5.0)
    assert all(h.values()), h
    assert est.health(5.0 + 0.6)["baro"] is False and est.health(5.0 + 0.6)["gps"] is True


def test_a_non_finite_estimate_starts_the_estimator_afresh():
    """Finite but absurd samples (the float32 edge) take the filter beyond any state the HIL link
    carries (or overflow it); the estimator then starts afresh, the reset counted (the status
    service says it), and the laws never get a non-finite or absurd estimate."""
    from fc.estimation import Estimation
    from fc.param_table import ParamStore
    est = Estimation(ParamStore())
    v = np.zeros(27)
    v[0] = 1000.0
    v[3] = -9.81
    v[14] = 0x3F
    assert all(math.isfinite(x) for x in est.sense(v, False)) and est.resets == 0
    for k in range(1, 40):
        v[0] = 1000.0 + 4000.0 * k
        v[1:7] = (3.4e38, -3.4e38, 3.4e38, 3.4e38, 3.4e38, -3.4e38)
        s = est.sense(v, False)
        assert all(math.isfinite(x) for x in s) and max(abs(x) for x in s[:3]) <= 1e6, s
    assert est.resets >= 1


def test_disarmed_and_still_the_gyros_offsets_are_its_mean_within_seconds():
    """EST_GYRO_CAL (PX4's gyro calibration at rest): with the FC disarmed (E_REST) the turn-on
    bias is found in 5 s to its noise's mean (1e-4 rad/s), where the filter's integral alone
    is still far from it; armed, or with the switch off, the integral alone acts."""
    from fc import estimator as es
    from fc.estimation import EstimatorConfig
    found = {}
    for name, cal, rest in (("at rest", True, 1.0), ("armed", True, 0.0), ("switched off", False, 1.0)):
        sn = Sensors(SensorConfig(), seed=11)
        est = Estimator(EstimatorConfig(gyro_cal=cal))
        est.EX[es.E_REST] = rest
        fly(still(0.3), 5.0, sensors=sn, est=est)
        found[name] = np.abs(est.gyro_bias - sn.gyro_bias).max()
    assert np.linalg.norm(sn.gyro_bias) > 0.005               # a bias worth finding
    assert found["at rest"] < 2e-4, found
    assert found["armed"] > 10 * found["at rest"] and found["switched off"] > 10 * found["at rest"], found


def test_a_vehicle_moved_while_disarmed_is_not_taken_for_a_gyro_offset():
    """Turned at 0.5 rad/s on the ground, disarmed: not still, so nothing is learnt as offset."""
    from fc import estimator as es
    from fc.estimation import EstimatorConfig
    sn = Sensors(SensorConfig(), seed=11)
    est = Estimator(EstimatorConfig(gyro_cal=True))
    est.EX[es.E_REST] = 1.0
    fly(lambda t: (0.0,) * 6 + (0.0, 0.0, 0.5 * t) + (0.0, 0.0, 0.5), 5.0, sensors=sn, est=est)
    assert abs(est.gyro_bias[2]) < 0.05


def test_the_default_estimator_is_the_one_the_fc_flies():
    """EstimatorConfig's defaults are the parameters' (EST_GPS_HGT 0, EST_GYRO_CAL 1, ...), as the
    FC holds them: a unit test of Estimator() tests the estimator the FC configures."""
    from fc.estimation import EstimatorConfig, config, est_config
    from fc.param_table import ParamStore
    store = ParamStore()
    assert np.array_equal(est_config(EstimatorConfig()), config(store.gains()))
    c = EstimatorConfig()
    assert c.gps_height is False and c.gyro_cal is True and c.truth == 0
    store.set("EST_GPS_HGT", 1)
    assert EstimatorConfig(store.gains()).gps_height is True
    assert EstimatorConfig(gyro_cal=False).gyro_cal is False
    with pytest.raises(TypeError, match="unknown"):
        EstimatorConfig(gps_hight=True)
