experiment: ../../../configs/experiments/paper_circle.yaml
seeds: 1-3
controllers: [PD, DSMC, ISMC]
duration: 8
wind_window: [1, 6]
grid:
  params: {REF_BW: [10, 20]}
  synth: {alpha: [0.89], eps: [0.05]}
mavlink_sample: 1
