# A hover (configs/trajectories/hover.yaml: the circle's climb, then still) on the Iris with
# everything realistic: what the estimator and each controller do without a maneuver.
name: iris_sensors_hover
title: "A hover on a vehicle that could exist (the Iris: motors, sensors, the FC on its estimate)"
duration: 500.0                 # s of mission (paper: 500 s)
seed: 1                         # gust seed (the paper's realisation is unknown)
controllers: [PD, DSMC, ISMC]
sitl: ../sitl_iris_sensors.yaml   # the Iris with its sensors: the FC flies its estimate
trajectory: ../trajectories/hover.yaml
gains:
  file: ../gains/table2.yaml    # Table 2
  check: {alpha: 0.89, eps: 0.05}   # Proposition 2 must certify them, else the run stops
  # synth: {alpha: 0.89, eps: 0.05} # instead: synthesise k1, k2 with gcs synth's objective
params:                         # further FC parameters (see README)
  TLM_RATE: 50.0                # Hz of simulation time
  REF_BW: 20.0                  # rad/s, attitude command filter
  REF_ZETA: 1.0
  ISMC_FORM: 0                  # literal reading of eq. (56)
tables:                         # which of the paper's tables the report prints
  attitude: table3
  altitude: table4
  energy: circle
figures:                        # the paper's figure each of ours stands for (file name prefix)
  disturbances: Fig. 3
  translation_errors: Fig. 4
  attitude: Fig. 5
  paths_3d: Fig. 6
