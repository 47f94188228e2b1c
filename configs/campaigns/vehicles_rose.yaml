# Section 4.2's claims on the paper's ideal vehicle and on a vehicle that could exist: the
# same ISMC, ASMC and H-infinity on the four-leaf rose, 32 seeds, 500 s each, flown on both with and without sensors
# (two grid axes: four points);
# campaign.md's "How each verdict moves across the grid" gives each claim on each. The Iris is
# PX4's Gazebo model (configs/vehicles/iris.yaml): rotors with motor lag, flown through the FC's
# control allocation. `gcs campaign configs/campaigns/vehicles_rose.yaml --out results/vehicles_rose`.
experiment: ../experiments/paper_rose.yaml
seeds: 1-32
duration: 500
grid:
  vehicle: [paper, iris]         # the ideal vehicle, the Iris's motors
  sensors: [false, true]         # the true state, or sensors and the FC's estimator (in process:
                                 # 5 s on the ground for it to settle, then the mission)
