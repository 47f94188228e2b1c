# The paper's ideal vehicle (configs/sitl.yaml: thrust and torques applied exactly) with the
# sensors an autopilot really has: the FC flies on its estimator (fc/estimation.py), so a user
# sees what noisy sensors alone do to each controller (configs/sitl_iris.yaml: motors alone;
# configs/sitl_iris_sensors.yaml: both).
step: 0.001            # s, RK4 step h (paper: 1 ms)
seed: 1                # gust realisation (the paper's seed is unknown)
vehicle:               # Table 1
  mass: 1.6            # kg
  j_phi: 1.2           # kg m^2
  j_theta: 1.2
  j_psi: 1.2
  g: 9.8               # m/s^2
  thrust_min: 0.0      # N; not in the paper: rotors cannot pull
  thrust_max: 200.0    # N (null: no limit; the paper sets none), and
  torque_max: 1000.0   # N m on each axis (null: no limit): bounds the paper's flights never
                       # reach (36 N and 245 N m at most, the PD's first steps from 3.6 m off the
                       # path), so that forged or broken controls (1e30 N m) cannot reach the model
  coriolis: none       # C(eta, eta') of eq. (2): not given by the paper; C = 0
initial:               # Section 4.1
  position: [2.0, 3.0, 0.0]   # m, z up
  euler: [0.0, 0.0, 0.0]      # rad (phi, theta, psi)
wind:
  preset: paper        # paper: L_u = L_v = 200 m, L_w = 50 m, sigma_u = sigma_v = 1.06, sigma_w = 0.7
                       # mil8785c: derived from `altitude` and `w20` (MIL-F-8785C, low altitude)
  altitude: 4.0        # m (paper: 4 m)
  w20: 7.71666         # m/s (15 kt), used by mil8785c only
  airspeed: 1.0        # m/s, V of the Dryden filters (not given; the circle flies at 0.75 m/s)
  drag_coeff: [1.0, 1.0, 1.0]  # N per m/s: Delta = c * (gust - relative * v); not given
  relative: 0.0        # 0: gust force only, zero outside the window as in the paper's Fig. 3
  window: [160.0, 200.0]       # s of flight time (since arming); the text places it at 160-200 s

sensors:               # PX4's Gazebo Iris's sensor plugins (sitl/sensors.py: SensorConfig, every
  imu_rate: 250.0      # key may be set here); the FC runs at the IMU's rate (250 Hz: 4 steps a sample)
  gps_rate: 5.0        # Hz
  gps_latency: 0.11    # s (the FC's EST_GPS_DELAY, 110 ms, is PX4's EKF2_GPS_DELAY default)
