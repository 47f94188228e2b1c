"""One process, no transport: the same physics and control code as sitl + fc, stepped directly.

Each step does what the lockstep HIL exchange does, minus the sockets and pymavlink: the state
goes through the ODOMETRY conversions and float32 rounding (fc.hil.roundtrip_state), the FC's
controller runs on it at the mission time the FC would compute, and the input goes back through
the HIL_ACTUATOR_CONTROLS rounding (fc.hil.roundtrip_controls). The simulator is armed on the
first step, which is when the mission starts in `gcs experiment` (AUTO, then arm). So a run here
reproduces the three-process run's truth log bit for bit (tests/test_inprocess.py).
"""
from __future__ import annotations

import time

import numpy as np

from fc import hil
from fc.control import FlightController
from fc.mission import trajectory_from_items
from fc.params import ParamStore
from sitl.node import Simulator
from sitl.truthlog import DTYPE, FIELDS


def simulate(sitl_cfg, params: dict, items, duration: float, seed: int | None = None,
             keep_truth: bool = True) -> dict:
    """Fly the timed-trajectory mission `items` for `duration` s; returns truth rows and energy."""
    store = ParamStore()
    for k, v in params.items():
        store.set(k, v)
    ctrl = FlightController(store.gains())
    traj, _, _ = trajectory_from_items(items)
    sim = Simulator(sitl_cfg, seed=seed)
    n = int(round(duration / sitl_cfg.step)) + 1
    h_us = sim.h_us
    rows = np.zeros((n, len(FIELDS))) if keep_truth else None
    energy = 0.0
    h = h_us * 1e-6
    t0 = time.perf_counter()
    for k in range(n):
        tu = sim.time_usec
        s = hil.roundtrip_state(sim.state)
        if k == 0:
            ctrl.reset(s)
        out = ctrl.update(s, traj.eval(tu * 1e-6), h)
        u = out.u
        energy += (u[0] * u[0] + u[1] * u[1] + u[2] * u[2] + u[3] * u[3]) * h
        row = sim.apply(hil.roundtrip_controls(u), True)
        if keep_truth:
            rows[k] = row
    wall = time.perf_counter() - t0
    res = {"steps": n, "wall_seconds": wall, "simulated_seconds": n * h,
           "real_time_factor": n * h / wall, "energy": energy, "final_state": list(sim.state)}
    if keep_truth:
        res["truth"] = rows.view(DTYPE).ravel() if rows.flags.c_contiguous else rows
    return res
