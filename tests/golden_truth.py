"""In-process flights of every controller on both missions, digested: the oracle that a change
of structure keeps every truth log bit for bit.

    python tests/golden_truth.py record tests/data/golden_truth.npz

writes, per run, the SHA-256 of the truth log (every column of every 1 kHz row), of the
reference and of the energy, and every 100th truth row (to say where a difference starts).
tests/test_golden_truth.py flies the same runs and compares.
"""
import dataclasses
import hashlib
import os
import sys

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
RUNS = [(exp, knots, c) for exp, knots in (("paper_circle", 10), ("paper_rose", 3)) for c in range(5)]
DURATION, WINDOW, SEED, THIN = 6.0, (1.0, 4.0), 5, 100


def fly(exp, knots, ctrl):
    sys.path.insert(0, ROOT)
    from gcs.config.experiment import load as load_config
    from gcs.runs.inprocess import simulate
    from gcs.config.trajectories import mission_items
    cfg = load_config(os.path.join(ROOT, "configs", "experiments", f"{exp}.yaml"))
    sc = dataclasses.replace(cfg.sitl, wind=dataclasses.replace(cfg.sitl.wind, window=WINDOW))
    items = mission_items(cfg.trajectory_obj, DURATION, 0.1, knots, 1)
    r = simulate(sc, dict(cfg.params, CTRL_TYPE=ctrl), items, DURATION, seed=SEED)
    truth = np.ascontiguousarray(np.asarray(r["truth"]).view("<f8").reshape(len(r["truth"]), -1))
    # the reference's first six columns (x, y, z, phi_c, theta_c, r_psi) are what was recorded;
    # later columns (the sliding variables) were added afterwards
    return truth, np.ascontiguousarray(r["reference"][:, :6]), float(r["energy"])


def digest(truth, ref, energy):
    h = hashlib.sha256()
    for a in (truth, ref, np.array([energy])):
        h.update(a.tobytes())
    return h.hexdigest()


if __name__ == "__main__":
    out = {}
    for exp, knots, c in RUNS:
        truth, ref, energy = fly(exp, knots, c)
        key = f"{exp}_{c}"
        out[key + "_sha256"] = np.array(digest(truth, ref, energy))
        out[key + "_rows"] = truth[::THIN]
        print(key, out[key + "_sha256"], truth.shape, energy)
    np.savez_compressed(sys.argv[2], **out)
    print(f"wrote {sys.argv[2]}")
