"""The FC's telemetry layout, light enough for log readers to import (no scipy, no sockets).

DEBUG_FLOAT_ARRAY "CTRL" (array_id CTRL_ARRAY_ID) carries, at the telemetry rate, the fields
below in this order (the rest of its 58 floats are zero).
"""
CTRL_FIELDS = ("t_mission", "u_z", "tau_phi", "tau_theta", "tau_psi",
               "sigma_z", "sigma_phi", "sigma_theta", "sigma_psi",
               "r_phi", "r_theta", "r_psi", "e_x", "e_y", "e_z", "phi", "theta", "psi",
               "energy", "ctrl", "u_zz", "phi_cmd", "theta_cmd",
               "r_x", "r_y", "r_z", "p_x", "p_y", "p_z",
               "nu_z", "nu_phi", "nu_theta", "nu_psi")
CTRL_ARRAY_ID = 1
