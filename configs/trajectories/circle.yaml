# Eq. (69): r_x = 5 cos(0.15 t), r_y = 5 sin(0.15 t), r_z = 4 / (1 + exp(-0.9 (t - 5))); yaw 0
kind: circle
radius: 5.0          # m
omega: 0.15          # rad/s
height: 4.0          # m
climb_rate: 0.9      # 1/s
climb_center: 5.0    # s
yaw: 0.0             # rad (not given by the paper; 0 is the natural reading)
# mission encoding (fc/mission.py): a waypoint every sample_dt; horizontal positions travel
# quantised to 0.1 mm, so x/y are fitted with a knot every knots_xy samples
sample_dt: 0.1       # s
knots_xy: 10
knots_z: 1
