"""A reading of a sensitivity space (gcs.config.space) as a run: the simulator config, the FC's
parameters and the mission of a run of an experiment at that reading (pure: nothing is written
into the experiment)."""
from __future__ import annotations

import dataclasses

from fc.mission_encoding import trajectory_from_items
from fc.param_table import BY_NAME, PARAMS
from fc.trajectory import traj_eval
from gcs.config.trajectories import mission_items

NOISE_FIELDS = ("gyro_noise_density", "accel_noise_density", "mag_noise_density", "baro_noise",
                "gps_xy_sigma", "gps_z_sigma", "gps_vxy_sigma", "gps_vz_sigma")


def configure(exp, factors, reading: dict):
    """(simulator config, FC parameters) of a run of exp at `reading` (factor name -> value)."""
    cfg, params = exp.sitl, dict(exp.params)
    wind, veh, sens = cfg.wind, cfg.vehicle, cfg.sensors
    traj = trajectory(exp, factors, reading)
    state = list(cfg.initial_state)
    w = {}
    for f in factors:
        v = float(reading.get(f.name, f.default))
        t = f.target
        if t == "wind.drag_coeff":
            w["drag_all"] = v
        elif t == "wind.drag_z":
            w["drag_z"] = v
        elif t == "wind.relative":
            w["relative"] = v
        elif t == "wind.airspeed":
            w["airspeed"] = v
        elif t == "wind.sigma_scale":
            w.update(sigma_u=wind.sigma_u * v, sigma_v=wind.sigma_v * v, sigma_w=wind.sigma_w * v)
        elif t == "wind.window_start":
            a, b = w.get("window", wind.window)
            w["window"] = (v, v + (b - a))
        elif t == "wind.window_length":
            a, _ = w.get("window", wind.window)
            w["window"] = (a, a + v)
        elif t.startswith("trajectory."):
            pass                        # trajectory() below
        elif t == "initial.offset_scale":
            r0 = start_of(exp, traj)
            for i in range(3):
                state[i] = r0[i] + v * (cfg.initial_state[i] - r0[i])
            state[2] = max(state[2], 0.0)
        elif t == "params.scale":
            for p in f.params:
                params[p] = float(exp.params.get(p, PARAMS[BY_NAME[p]].default)) * v
        elif t.startswith("params."):
            params[t[len("params."):]] = v
        elif t == "vehicle.motor_tau_scale":
            veh = dataclasses.replace(veh, tau_up=cfg.vehicle.tau_up * v, tau_down=cfg.vehicle.tau_down * v)
        elif t == "sensors.noise_scale":
            sens = dataclasses.replace(sens, **{k: getattr(cfg.sensors, k) * v for k in NOISE_FIELDS})
    if "drag_all" in w or "drag_z" in w:
        c = wind.drag_coeff
        a = w.pop("drag_all", None)
        c = (a, a, a) if a is not None else tuple(c)
        z = w.pop("drag_z", None)
        w["drag_coeff"] = (c[0], c[1], z if z is not None else c[2])
    if w:
        wind = dataclasses.replace(wind, **w)
    return dataclasses.replace(cfg, wind=wind, vehicle=veh, sensors=sens, initial_state=state), params


def trajectory(exp, factors, reading: dict):
    """The reference of a run at `reading` (the experiment's own with its trajectory factors)."""
    over = {f.target[len("trajectory."):]: float(reading.get(f.name, f.default))
            for f in factors if f.target.startswith("trajectory.")}
    return dataclasses.replace(exp.trajectory_obj, **over) if over else exp.trajectory_obj


def items_for(exp, factors, reading: dict, duration: float):
    """The timed mission a run at `reading` flies; None where it is the experiment's own."""
    traj = trajectory(exp, factors, reading)
    if traj is exp.trajectory_obj or traj == exp.trajectory_obj:
        return None
    return mission_items(traj, duration, exp.sample_dt, exp.knots_xy, exp.knots_z)


def start_of(exp, traj=None) -> tuple:
    """The reference's position at t = 0 (where the initial offset is measured from)."""
    items = (exp.items(min(exp.duration, 1.0)) if traj is None or traj is exp.trajectory_obj else
             mission_items(traj, min(exp.duration, 1.0), exp.sample_dt, exp.knots_xy, exp.knots_z))
    tr, _, _ = trajectory_from_items(items)
    r = traj_eval(tr.X, tr.C, tr.off, tr.Y, 0.0)
    return float(r[0]), float(r[1]), float(r[2])


# ------------------------------------------------------------------ reading the file
