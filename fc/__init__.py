"""Flight controller: the paper's controllers behind a MAVLink autopilot, driven by the HIL clock."""
