# A hover: eq. (69)'s climb to 4 m, then still at (5, 0, 4) (the circle's start, omega 0), for
# measuring what a hovering vehicle's estimator and controllers do without a maneuver.
kind: circle
radius: 5.0          # m
omega: 0.0           # rad/s: no circle
height: 4.0          # m
climb_rate: 0.9      # 1/s
climb_center: 5.0    # s
yaw: 0.0             # rad
sample_dt: 0.1       # s
knots_xy: 10
knots_z: 1
