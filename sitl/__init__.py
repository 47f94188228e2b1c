"""Simulated quadrotor: the paper's model (eqs. 1-3), RK4 at 1 kHz, Dryden gusts, HIL lockstep."""
