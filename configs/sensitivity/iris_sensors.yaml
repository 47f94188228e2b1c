# Section 4.1's claims on a vehicle that could exist: the Iris with its motors, its sensors and the
# FC flying its estimate (configs/experiments/iris_sensors_circle.yaml), over the realistic
# vehicle's own open constants (its motors' time constant, its sensors' noise) beside the
# scenario's. Morris screening (Sobol too if asked; a run here costs about twice the paper
# vehicle's: the estimator at 250 Hz):
#   gcs sensitivity configs/sensitivity/iris_sensors.yaml --out results/sensitivity_iris --morris-only
name: iris_sensors
experiments:
  - {config: ../experiments/iris_sensors_circle.yaml, claims: paper_circle}
seeds: 1-8
duration: 500
morris: {trajectories: 3, levels: 4, seed: 1}
sobol: {n: 8, factors: 3, seed: 1}
calibrate: {evaluations: 16, factors: 2}
factors:
  motor_tau:
    target: vehicle.motor_tau_scale
    range: [0.5, 4.0]
    log: true
    default: 1.0
    source: "the Iris's 12.5 ms up / 25 ms down (PX4's Gazebo model); a 10-inch propeller on a hobby motor and ESC spins up in 20-50 ms"
  sensor_noise:
    target: sensors.noise_scale
    range: [0.5, 3.0]
    log: true
    default: 1.0
    source: "the Gazebo Iris's gyro, accelerometer, magnetometer, barometer and GPS white noise; consumer MEMS parts and receivers spread over a factor 2-3"
  drag:
    target: wind.drag_coeff
    range: [0.25, 4.0]
    log: true
    default: 1.0
    source: "as configs/sensitivity/paper.yaml"
  airspeed:
    target: wind.airspeed
    range: [0.5, 5.0]
    log: true
    default: 1.0
    source: "as configs/sensitivity/paper.yaml"
  intensity:
    target: wind.sigma_scale
    range: [0.5, 2.0]
    log: true
    default: 1.0
    source: "as configs/sensitivity/paper.yaml"
  offset:
    target: initial.offset_scale
    range: [0.5, 1.5]
    default: 1.0
    source: "as configs/sensitivity/paper.yaml"
  ref_bw:
    target: params.REF_BW
    range: [5.0, 50.0]
    log: true
    default: 20.0
    source: "as configs/sensitivity/paper.yaml"
  rho:
    target: params.scale
    params: [Z_RHO, PHI_RHO, THE_RHO, PSI_RHO]
    controllers: [DSMC]
    range: [0.5, 2.0]
    log: true
    default: 1.0
    source: "as configs/sensitivity/paper.yaml"
  ismc_r:
    target: params.scale
    params: [Z_R, PHI_R, THE_R, PSI_R]
    controllers: [ISMC]
    range: [0.02, 2.0]
    log: true
    default: 1.0
    source: "as configs/sensitivity/paper.yaml"
  ismc_form:
    target: params.ISMC_FORM
    levels: [0, 1]
    controllers: [ISMC]
    default: 0
    source: "as configs/sensitivity/paper.yaml"
