"""The same campaign runs over MAVLink: a sample re-flown through three processes (sitl + fc, as
`gcs experiment`), compared with the in-process runs (`gcs campaign --mavlink N`)."""
from __future__ import annotations

import dataclasses
import os
from types import MappingProxyType

import numpy as np
import yaml

from fc.common.files import configs_dir, write_atomic
from gcs.analysis.indices import GROUPS, INDEX_NAMES
from gcs.config.campaign import with_sensors, with_vehicle
from gcs.runs.flight import fly_one
from gcs.runs.inprocess import score, simulate
from sitl.config import load_yaml_mapping
from sitl.truthlog import load as load_truth


def sample(jobs, n: int) -> list:
    """n jobs spread over the controllers and points, the same ones every time (by run name)."""
    by = {}
    for j in sorted(jobs, key=lambda j: j["id"]):
        by.setdefault((j["point"], j["controller"]), []).append(j)
    out, groups = [], list(by.values())
    i = 0
    while len(out) < min(n, len(jobs)):
        g = groups[i % len(groups)]
        k = i // len(groups)
        if k < len(g):
            out.append(g[k])
        i += 1
    return out


def point_experiment(exp, overrides: dict, d: str):
    """The experiment of a grid point: its parameter overrides, its vehicle and its sensors (a
    simulator config written into d with the point's `vehicle:` and `sensors:`, the airframe
    parameters replaced)."""
    ov = dict(overrides)
    spec = ov.pop("vehicle", None)
    has_sensors = "sensors" in ov
    sensors = ov.pop("sensors", None)
    if spec is None and not has_sensors:
        return exp.with_params(**ov)
    cfg, params = exp.sitl, dict(exp.params)
    raw = load_yaml_mapping(exp.sitl_path, "file", ValueError)
    if spec is not None:
        cfg, params = with_vehicle(cfg, params, spec)
        raw["vehicle"] = (load_yaml_mapping(os.path.join(configs_dir(), "sitl.yaml"), "file", ValueError)["vehicle"]
                          if spec == "paper" else {"preset": spec} if isinstance(spec, str) else spec)
    if has_sensors:
        cfg = with_sensors(cfg, sensors)
        raw.pop("sensors", None)
        if sensors:
            raw["sensors"] = {} if sensors is True else sensors
    path = os.path.join(d, "sitl.yaml")
    write_atomic(path, yaml.safe_dump(raw, sort_keys=False).encode())
    return dataclasses.replace(exp, sitl=cfg, sitl_path=path, params=MappingProxyType({**params, **ov}))


def reflown(exp, s, jobs, rows, n, out_dir, log=print) -> list:
    """Fly a sample of the campaign's runs through three processes (sitl + fc over MAVLink, as
    `gcs experiment`) and compare: the 1 kHz truth log with the in-process run's (bit for bit), the
    indices scored from it with the campaign's, and the FC's energy (float32 over MAVLink)."""
    out = []
    items = exp.items(s.duration)
    for job in sample(jobs, n):
        d = os.path.join(out_dir, "mavlink", job["id"])
        os.makedirs(d, exist_ok=True)
        c = point_experiment(exp, job["overrides"], d)
        log(f"gcs campaign: re-flying {job['controller']} seed {job['seed']} [{job['point']}] over MAVLink "
            f"(three processes) into {d}")
        r3 = fly_one(c, job["controller"], d, s.duration, job["seed"], log=lambda m: None, items=items)
        r3 = r3.to_dict()
        truth = load_truth(os.path.join(d, f"{job['controller']}.truth.npy"))
        truth = truth[(truth["t_flight"] >= 0) & (truth["t_flight"] <= s.duration + 1e-9)]
        ip = simulate(c.sitl, c.params_for(job["controller"]), items, s.duration, seed=job["seed"])
        m = min(len(truth), len(ip["truth"]))
        cols = ("px", "py", "pz", "vx", "vy", "vz", "phi", "theta", "psi", "u_z", "tau_phi", "tau_theta",
                "tau_psi", "delta_x", "delta_y", "delta_z")
        cols += tuple(f for f in ip["truth"].dtype.names if f.startswith(("cmd_", "w_")))   # rotor-level
        same = m > 1 and all(np.array_equal(truth[k][:m], ip["truth"][k][:m]) for k in cols)
        sc = score({"truth": truth[:m], "reference": ip["reference"][:m], "energy": ip["energy"]}, s.duration)
        row = rows[job["id"]]
        worst = max(abs(sc[g][k] - row[f"{g}_{k}"]) / max(abs(row[f"{g}_{k}"]), 1e-300)
                    for g in GROUPS for k in INDEX_NAMES)
        e32 = float(np.float32(row["energy"]))
        tl = {f"{g}_ISE": r3.get(g, {}).get("ISE") for g in GROUPS}
        out.append({"id": job["id"], "controller": job["controller"], "seed": job["seed"], "point": job["point"],
                    "truth_rows": int(m), "truth_bit_identical": bool(same),
                    "indices_worst_relative_difference": worst, "energy_mavlink": r3.get("energy"),
                    "energy_campaign": row["energy"],
                    "energy_equal_to_float32": bool(r3.get("energy") == e32),
                    "tlog_ISE_50Hz": tl, "campaign_ISE_1kHz": {f"{g}_ISE": row[f"{g}_ISE"] for g in GROUPS},
                    "wall_seconds": r3.get("wall_seconds")})
        log(f"gcs campaign:   truth {'bit-identical' if same else 'DIFFERENT'} over {m} rows; indices within "
            f"{worst:.1e} (relative); energy {r3.get('energy')} over MAVLink (float32) against "
            f"{row['energy']:.10g} ({'equal' if r3.get('energy') == e32 else 'NOT equal'} to float32 rounding)")
    return out
