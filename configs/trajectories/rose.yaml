# Section 4.2's four-leaf rose (not parameterised by the paper): polar r = a cos(2 w t),
# x = r cos(w t), y = r sin(w t); altitude climbs as in eq. (69) and then stays at `height`.
# Chosen "high manoeuvrability and high speed": four leaves every 2 pi / w = 21 s, speeds up to
# 2 a w = 3 m/s (four times the circle's), accelerations up to 5 a w^2 = 2.25 m/s^2.
kind: rose
a: 5.0               # m
omega: 0.3           # rad/s
height: 4.0          # m
climb_rate: 0.9      # 1/s
climb_center: 5.0    # s
yaw: 0.0             # rad
# mission encoding: faster than the circle, so a denser horizontal knot spacing (0.3 s)
sample_dt: 0.1       # s
knots_xy: 3
knots_z: 1
