"""The paper's laws flying the rotor-level vehicle through the FC's allocation, in one Python loop
(no transport, no wind, the state exact): the law's (u_z, tau) -> Euler-angle accelerations
tau / J of the FC's model -> body torques of the vehicle's inertia -> allocation -> normalised
commands -> the motors and the rigid body (sitl/rotors.py). What the simulator and the FC will
do step by step once the rotor-level vehicle is wired into them; here, the oracle for that."""
import math

import numpy as np
import yaml

from fc import allocation as al
from fc.control import FlightController, control_reset, control_step
from fc.mission_encoding import trajectory_from_items
from fc.param_table import ParamStore
from fc.trajectory import traj_eval
from gcs.config.experiment import load
from sitl import rotors as ro
from sitl.rotor_vehicle import RotorVehicle


def fly(root, experiment, controller, duration, vehicle="iris", h=0.001):
    """Returns a dict: position errors (per step), share of steps with a clipped rotor, the
    commands' total variation per second, the final state, finite or not."""
    exp = load(f"{root}/configs/experiments/{experiment}.yaml")
    with open(f"{root}/configs/vehicles/{vehicle}.yaml") as f:
        v = RotorVehicle.from_dict(yaml.safe_load(f)["vehicle"])
    params = dict(exp.full_params(controller), VEH_MASS=v.mass, VEH_GRAV=v.g)
    store = ParamStore()
    for k, x in params.items():
        store.set(k, x)
    ctrl = FlightController(store.gains())
    traj, _, _ = trajectory_from_items(exp.items(duration))
    R = v.params()
    A = al.allocation_params(v.effectiveness(), v.k_t, v.w_idle, v.w_max, v.inertia_matrix())
    J = (store.get("VEH_J_PHI"), store.get("VEH_J_THE"), store.get("VEH_J_PSI"))
    s = tuple(float(x) for x in exp.sitl.initial_state)
    W = np.full(v.n, v.w_idle)
    f, work, cmd = np.zeros(v.n), np.zeros(v.n), np.zeros(v.n)
    landed = True
    control_reset(ctrl.G, ctrl.M, s[6], s[7])
    n = int(round(duration / h))
    err = np.zeros(n)
    saturated = 0
    tv = 0.0
    prev = None
    for k in range(n):
        t = k * h
        ref = traj_eval(traj.X, traj.C, traj.off, traj.Y, t)
        o = control_step(ctrl.G, ctrl.M, s, ref, h)
        tau = al.body_torque(s[6:12], (o[1] / J[0], o[2] / J[1], o[3] / J[2]), A)
        saturated += al.allocate(A, (o[0],) + tau, f, work, cmd) != 0
        if prev is not None:
            tv += float(np.abs(cmd - prev).sum())
        prev = cmd.copy()
        s, landed, _ = ro.rotor_airframe_step(R, W, s, landed, cmd, True, t, (0.0, 0.0, 0.0), h)
        if not all(math.isfinite(x) for x in s):
            return {"finite": False, "t": t}
        err[k] = math.dist(s[:3], ref[:3])
    return {"finite": True, "err": err, "saturated": saturated / n, "tv_per_s": tv / duration,
            "final": s, "speeds": W.copy()}
