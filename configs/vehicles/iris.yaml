# The 3DR Iris quadrotor as PX4's Gazebo (classic) simulation models it: the model file
# models/iris/iris.sdf.jinja of github.com/PX4/PX4-SITL_gazebo-classic (links, motor-model plugins,
# mavlink-interface channels). Every number below is that file's, converted where said.
vehicle:
  model: rotors
  name: iris
  source: "PX4-SITL_gazebo-classic, models/iris/iris.sdf.jinja"
  mass: 1.545              # kg: base_link 1.5 + imu 0.015 + gps 0.01 + 4 rotors x 0.005
  inertia: [0.029125, 0.029125, 0.055225]   # kg m^2, base_link's (the rotors' own, ~1 %, left out)
  g: 9.81
  # rotor_0..3 joints, x forward and y left of the centre (m), spin seen from above; in PX4's
  # quad X motor order: 1 front right CCW, 2 rear left CCW, 3 front left CW, 4 rear right CW
  rotors:
    - [0.13, -0.22, ccw]
    - [-0.13, 0.20, ccw]
    - [0.13, 0.22, cw]
    - [-0.13, -0.20, cw]
  motor_constant: 5.84e-6     # N / (rad/s)^2: thrust = motor_constant w^2
  moment_constant: 0.06       # m: drag torque = moment_constant x thrust
  time_constant_up: 0.0125    # s
  time_constant_down: 0.025   # s
  idle_speed: 100.0           # rad/s: zero_position_armed (a zero command, armed)
  max_speed: 1100.0           # rad/s: maxRotVelocity (= 100 + input_scaling 1000 x a full command)
  faults: []                  # e.g. [{rotor: 3, at: 170.0, efficiency: 0.5}]: rotor 3 at half
                              # its thrust from 170 s of flight on (0: it fails)
