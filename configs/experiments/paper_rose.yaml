# Section 4.2: ISMC against the ASMC and H-infinity comparators on the four-leaf rose.
name: paper_rose
title: "Section 4.2: comparison with robust controllers (four-leaf rose)"
duration: 500.0
seed: 1
controllers: [ISMC, ASMC, HINF]
sitl: ../sitl.yaml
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
