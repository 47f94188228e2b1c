"""`gcs bench --vehicles`: what each part of a vehicle that could exist costs, measured beside the
paper's ideal vehicle in the same run: lockstep flights of the circle (ISMC) through real sitl +
fc processes on the ideal vehicle, the Iris (motors), the ideal vehicle with sensors (the FC on
its estimator) and the Iris with sensors, taken in turn `repeat` times (a drift of the machine's
speed hits them alike; the best of each), and in-process runs of the same four (with sensors:
gcs/runs/inprocess.py on sensors, its 5 s on the ground included). Each figure also as a ratio to
the ideal vehicle's."""
from __future__ import annotations

import os

from fc.airframe import vehicle_params
from fc.common.files import configs_dir
from gcs.config.trajectories import mission_items
from gcs.runs.inprocess import simulate
from sitl.config import load

VEHICLES = (("ideal", "sitl.yaml"), ("motors", "sitl_iris.yaml"), ("sensors", "sitl_sensors.yaml"),
            ("motors_and_sensors", "sitl_iris_sensors.yaml"))
TARGETS = {"lockstep_rtf_motors_and_sensors": 15, "inprocess_rtf_motors_and_sensors": 500}


def _params(base: dict, cfg) -> dict:
    return {**base, **(vehicle_params(cfg.vehicle.as_dict()) if cfg.rotor_level else {}), "CTRL_TYPE": 2}


def run(duration: float, inproc_duration: float, out_dir: str, lockstep, exp, repeat: int = 2, log=print) -> dict:
    """lockstep(duration, out_dir, tag, sitl_path, params): the bench's lockstep flight."""
    cfgs = {name: (os.path.join(configs_dir(), f), load(os.path.join(configs_dir(), f))) for name, f in VEHICLES}
    best = {}
    for k in range(repeat):
        for name, (path, cfg) in cfgs.items():
            log(f"gcs bench: lockstep, {name} ({os.path.basename(path)}), {duration:g} s, round {k + 1} of {repeat} ...")
            r, _ = lockstep(duration, out_dir, tag=f"{name}{k}", sitl_path=path, params=_params(exp.params, cfg))
            if name not in best or r["step_us"] < best[name]["step_us"]:
                best[name] = r
    out = {"lockstep": {n: {"real_time_factor": r["real_time_factor"], "wall_us_per_simulated_ms": r["step_us"],
                            "over_ideal": r["step_us"] / best["ideal"]["step_us"]} for n, r in best.items()}}
    inp = {}
    items = mission_items(exp.trajectory_obj, inproc_duration, 0.1, 10, 1)
    for name in cfgs:
        cfg = cfgs[name][1]
        p = _params(exp.params, cfg)
        simulate(cfg, p, items, 0.01, keep_truth=False)          # compiled and loaded first
        rs = [simulate(cfg, p, items, inproc_duration, keep_truth=False) for _ in range(repeat)]
        w = min(r["wall_seconds"] for r in rs)
        sim_s = rs[0]["simulated_seconds"]          # (with sensors: their settling included)
        inp[name] = {"real_time_factor": sim_s / w, "wall_us_per_simulated_ms": w / sim_s * 1e3}
    for r in inp.values():
        r["over_ideal"] = r["wall_us_per_simulated_ms"] / inp["ideal"]["wall_us_per_simulated_ms"]
    out["inprocess"] = inp
    out["targets"] = TARGETS
    out["meets"] = {"lockstep_rtf_motors_and_sensors":
                    out["lockstep"]["motors_and_sensors"]["real_time_factor"] >= 15,
                    "inprocess_rtf_motors_and_sensors": inp["motors_and_sensors"]["real_time_factor"] >= 500}
    return out
