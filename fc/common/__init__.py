"""What the simulator and the flight controller share, and nothing else: the simulator boundary.

    jit.py        the kernel compiler (numba) and its cache, for every 1 kHz kernel of the project
    frames.py     the one place where the paper's z-up frame meets MAVLink's NED / FRD
    hil.py        the HIL link's message contract (ODOMETRY <-> HIL_ACTUATOR_CONTROLS, lockstep)
    hilcodec.py   the compiled codec of those two messages (byte for byte pymavlink's frames)
    link.py       UDP endpoints named by pymavlink connection strings

`sitl` imports fc.common and nothing else of fc; nothing here imports the rest of fc (a test
checks both), as a simulator implements PX4's simulator API without knowing the autopilot.
"""
