# Section 4.2's experiment (ISMC, ASMC, H-infinity on the four-leaf rose, Dryden gusts) on the Iris
# with everything realistic: rotors with motor dynamics, sensors with noise, the FC on its estimator.
name: iris_sensors_rose
title: "Section 4.2 on a vehicle that could exist (the Iris: motors, sensors, the FC on its estimate)"
duration: 500.0
seed: 1
controllers: [ISMC, ASMC, HINF]
sitl: ../sitl_iris_sensors.yaml   # the Iris with its sensors: the FC flies its estimate
trajectory: ../trajectories/rose.yaml
gains:
  file: [../gains/table2.yaml, ../gains/robust.yaml]
  check: {alpha: 0.89, eps: 0.05}
params:
  TLM_RATE: 50.0
  REF_BW: 20.0
  REF_ZETA: 1.0
  ISMC_FORM: 0
tables:
  translation: table5
  energy: rose
figures:
  paths_3d: Fig. 7
  attitude: Fig. 8
