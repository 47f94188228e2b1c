"""The closed loop's oracle across vehicles: in-process flights of every law on both missions on
the paper's vehicle, the Iris, the paper's vehicle on sensors and the Iris on sensors, and on a
250 Hz control clock, digested (SHA-256 of every truth column, the reference, the energy, the
streamed scores and health), recorded before a change of the loop's structure and compared after.

    python tests/loop_baseline.py record tests/data/loop_baseline.json [SECONDS]
    python tests/loop_baseline.py check FILE           (the runs of FILE flown again, compared)

tests/test_loop_baseline.py flies the runs of tests/data/loop_baseline.json (40 s each) and
compares each digest; a file of 200 s runs recorded before a change is checked with `check`.
"""
import dataclasses
import hashlib
import json
import os
import sys

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
VEHICLES = {"paper": "sitl.yaml", "iris": "sitl_iris.yaml", "sensors": "sitl_sensors.yaml",
            "iris_sensors": "sitl_iris_sensors.yaml"}
MISSIONS = {"circle": ("paper_circle", 10), "rose": ("paper_rose", 3)}
DURATION, WINDOW, SEED = 40.0, (12.0, 30.0), 3
# (vehicle, mission, law, FC_CTRL_RATE or None for the default)
RUNS = ([(v, m, c, None) for v in VEHICLES for m in MISSIONS for c in range(5)]
        + [(v, "circle", c, 250.0) for v in ("paper", "iris_sensors") for c in range(5)])


def key(run):
    v, m, c, rate = run
    return f"{v}_{m}_{c}" + (f"_{int(rate)}hz" if rate else "")


def fly(run, duration=DURATION):
    sys.path.insert(0, ROOT)
    from gcs.config.experiment import load as load_config
    from gcs.config.trajectories import mission_items
    from gcs.runs.inprocess import simulate
    from sitl.config import load as load_sitl
    v, m, c, rate = run
    exp, knots = MISSIONS[m]
    cfg = load_config(os.path.join(ROOT, "configs", "experiments", f"{exp}.yaml"))
    rose = load_config(os.path.join(ROOT, "configs", "experiments", "paper_rose.yaml"))
    sc = load_sitl(os.path.join(ROOT, "configs", VEHICLES[v]))
    sc = dataclasses.replace(sc, wind=dataclasses.replace(sc.wind, window=WINDOW))
    params = dict(cfg.params, **rose.params, CTRL_TYPE=c)      # every law's gains
    if rate:
        params["FC_CTRL_RATE"] = rate
    items = mission_items(cfg.trajectory_obj, duration, 0.1, knots, 1)
    return simulate(sc, params, items, duration, seed=SEED)


def digest(r):
    truth = np.ascontiguousarray(np.asarray(r["truth"]).view("<f8").reshape(len(r["truth"]), -1))
    h = hashlib.sha256()
    for a in (truth, np.ascontiguousarray(r["reference"]), np.array([r["energy"]])):
        h.update(a.tobytes())
    h.update(json.dumps([r["scores"], r["health"], r.get("rotors", {}).get("saturated_fraction"),
                         r.get("estimator")], sort_keys=True, default=repr).encode())
    return {"sha256": h.hexdigest(), "rows": int(truth.shape[0]), "columns": int(truth.shape[1]),
            "energy": repr(float(r["energy"])), "final_state": [repr(float(x)) for x in r["final_state"]]}


if __name__ == "__main__":
    if sys.argv[1] == "record":
        seconds = float(sys.argv[3]) if len(sys.argv) > 3 else DURATION
        out = {"duration": seconds}
        for run in RUNS:
            out[key(run)] = d = digest(fly(run, seconds))
            print(key(run), d["sha256"][:16], d["rows"], d["energy"], flush=True)
        with open(sys.argv[2], "w") as f:
            json.dump(out, f, indent=1, sort_keys=True)
        print(f"wrote {sys.argv[2]} ({len(RUNS)} runs of {seconds:g} s)")
    else:
        with open(sys.argv[2]) as f:
            want = json.load(f)
        bad = [key(run) for run in RUNS if digest(fly(run, want["duration"])) != want[key(run)]]
        print(f"{len(RUNS) - len(bad)} of {len(RUNS)} runs of {want['duration']:g} s equal to {sys.argv[2]}"
              + (": differ: " + ", ".join(bad) if bad else ""))
        sys.exit(1 if bad else 0)
