"""The sensor models (sitl/sensors.py): readings at rest in PX4's frames and units, noise of the
stated density, biases that walk at the stated rate, the field and the pressure where they are."""
import math

import numpy as np
import pytest

from sitl.sensors import SensorConfig, Sensors, pressure_hpa

REST = (0.0, 0.0, 0.0) + (0.0,) * 9


def quiet(**keep):
    """A configuration with every noise and bias zero except those named."""
    zero = {f: 0.0 for f in ("gyro_noise_density", "gyro_random_walk", "gyro_turn_on_bias_sigma",
                             "accel_noise_density", "accel_random_walk", "accel_turn_on_bias_sigma",
                             "mag_noise_density", "mag_random_walk", "baro_noise", "gps_xy_bias_sigma",
                             "gps_z_bias_sigma", "gps_xy_sigma", "gps_z_sigma", "gps_vxy_sigma",
                             "gps_vz_sigma")}
    zero.update(keep)
    return SensorConfig.from_dict(zero)


def test_at_rest_and_level_the_imu_reads_minus_g_on_z_frd_and_no_rate():
    s = Sensors(quiet(), seed=1)
    acc, gyro = s.imu(REST, (0.0, 0.0, 0.0))
    assert np.allclose(acc, (0.0, 0.0, -9.81)) and np.allclose(gyro, 0.0)
    # pitched nose up by 0.1 rad (theta = -0.1 in the paper's z-up frame): gravity shows on x
    acc, _ = s.imu((0, 0, 0, 0, 0, 0, 0.0, -0.1, 0.0, 0, 0, 0), (0.0, 0.0, 0.0))
    assert acc[0] == pytest.approx(9.81 * math.sin(0.1)) and acc[2] == pytest.approx(-9.81 * math.cos(0.1))
    # a yaw rate in the paper's frame (z up) is the opposite one in FRD
    _, gyro = s.imu((0,) * 11 + (0.5,), (0.0, 0.0, 0.0))
    assert np.allclose(gyro, (0.0, 0.0, -0.5))


def test_noise_has_its_density_and_the_bias_its_random_walk():
    c = quiet(gyro_noise_density=0.00018665, accel_noise_density=0.00186)
    s = Sensors(c, seed=2)
    a = np.array([np.concatenate(s.imu(REST, (0, 0, 0))) for _ in range(20000)])
    assert a[:, 3:].std(0) == pytest.approx(np.full(3, 0.00018665 * math.sqrt(250)), rel=0.03)
    assert a[:, :3].std(0) == pytest.approx(np.full(3, 0.00186 * math.sqrt(250)), rel=0.03)
    # the bias alone: its spread after T seconds, over many vehicles, is the walk's sigma sqrt(T)
    # (tau = 1000 s >> T), stepped as Sensors.imu steps it, 3000 vehicles at once
    from sitl.sensors import _gauss_markov
    rng = np.random.default_rng(7)
    T, dt = 20.0, 1.0 / 250
    b = np.zeros(3000)
    for _ in range(int(T / dt)):
        b = _gauss_markov(b, 3.8785e-05, 1000.0, dt, rng.standard_normal(3000))
    assert b.std() == pytest.approx(3.8785e-05 * math.sqrt(T), rel=0.05)
    s = Sensors(quiet(gyro_random_walk=3.8785e-05), seed=8)
    before = s.gyro_bias.copy()
    s.imu(REST, (0, 0, 0))
    assert np.all(s.gyro_bias != before)                               # and the IMU walks it


def test_the_turn_on_bias_is_drawn_once_with_its_sigma():
    c = quiet(accel_turn_on_bias_sigma=0.196)
    b = np.array([Sensors(c, seed=k).accel_bias for k in range(2000)])
    assert b.std() == pytest.approx(0.196, rel=0.05)


def test_the_field_points_north_and_down_and_turns_with_the_vehicle():
    s = Sensors(quiet(), seed=3)
    m = s.mag(REST)
    dec, inc = math.radians(3.0), math.radians(63.0)
    assert np.allclose(m, 0.48 * np.array([math.cos(inc) * math.cos(dec), math.cos(inc) * math.sin(dec),
                                            math.sin(inc)]))
    # yawed 90 degrees to the east (psi = -pi/2 in the paper's frame): north is on the body's left
    m = s.mag((0,) * 8 + (-math.pi / 2, 0, 0, 0))
    assert m[1] == pytest.approx(-0.48 * math.cos(inc) * math.cos(dec), abs=1e-9)
    # the compass heading (level): atan2(-m_y, m_x) + declination is the true heading, east
    assert math.degrees(math.atan2(-m[1], m[0])) + 3.0 == pytest.approx(90.0, abs=1e-6)


def test_pressure_and_gps_at_home_and_above():
    s = Sensors(quiet(), seed=4)
    p, alt, _ = s.baro(0.0, 0.0)
    assert alt == 488.0 and p == pytest.approx(pressure_hpa(488.0))
    assert pressure_hpa(0.0) == 1013.25 and pressure_hpa(1000.0) == pytest.approx(898.75, abs=0.05)
    assert s.gps(0.0, (10.0, -20.0, 5.0, 1.0, 2.0, 3.0) + (0.0,) * 6) == []     # 0.11 s of latency
    assert s.gps(0.1, REST) == []
    [(t, lat, lon, alt, vel)] = s.gps(0.2, REST)                                  # the fix of t = 0
    assert t == 0.0 and lat > 47.397742 and lon > 8.545594 and alt == pytest.approx(493.0)      # north, east, up
    assert np.allclose(vel, (1.0, -2.0, -3.0))


def test_rates_are_kept_on_the_simulation_clock():
    s = Sensors(SensorConfig(), seed=5)
    ticks = {n: sum(s.due(n, k * 0.001) for k in range(10000)) for n in ("imu", "mag", "baro", "gps")}
    assert ticks == {"imu": 2500, "mag": 1000, "baro": 500, "gps": 50}


@pytest.mark.parametrize("change, says", [
    ({"gyro_noise_density": -1.0}, "must be >= 0"), ({"imu_rate": 0}, "must be > 0"),
    ({"gps_latency": float("nan")}, "not a finite number"), ({"lidar": 1}, "unknown key")])
def test_a_sensor_configuration_that_makes_no_sense_is_refused(change, says):
    with pytest.raises(ValueError) as e:
        SensorConfig.from_dict(change)
    assert says in str(e.value)


@pytest.mark.parametrize("sensors, says", [
    ({"gyro_noise_density": -1.0}, "sensors.gyro_noise_density: must be >= 0"),
    ({"imu_rate": 300.0}, "sensors.imu_rate 300 Hz: its interval must be a whole number of simulator steps"),
    ({"gps_rate": 500.0}, "sensors.gps_rate 500 Hz: above imu_rate"),
    ({"bogus": 1}, "unknown key(s) ['bogus']"), ("on", "sensors: a mapping (or null)")])
def test_a_sitl_config_with_senseless_sensors_is_refused(sensors, says):
    from sitl.config import ConfigError, from_dict
    with pytest.raises(ConfigError) as e:
        from_dict({"sensors": sensors})
    assert says in str(e.value), str(e.value)
    assert from_dict({"sensors": {"enabled": False}}).sensors is None
    assert from_dict({"sensors": {}}).substeps == 4


def test_sitl_refuses_a_bad_sensor_config_with_exit_2(tmp_path):
    from cli_inprocess import call
    bad = tmp_path / "s.yaml"
    bad.write_text("sensors:\n  baro_noise: -0.5\n")
    p = call("sitl", "--config", str(bad))
    assert p.returncode == 2 and "sensors.baro_noise: must be >= 0" in p.stderr, p.stderr
