"""The cost of a sensitivity analysis here: runs per second on 1 and on 2 Dask workers, A/B/A/B.

usage: python scripts/bench_sensitivity.py [SPACE.yaml] [--points N] [--rounds R]

Each round flies the same N Morris points of the space's first experiment (every controller, the
space's seeds) into a fresh folder, once on a local Dask cluster of 1 worker and once of 2, in
turn; the figure is runs over the wall time from the first submission to the last row (what a
design costs inside `gcs sensitivity`, whose cluster starts once); the cluster's start is said
beside it. Prints a table, the machine's load and one JSON line;
writes only into a temporary folder, removed after."""
import argparse
import json
import os
import shutil
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

from SALib.sample import morris as ms  # noqa: E402

from gcs.analysis import sensitivity as sa  # noqa: E402
from gcs.config.space import load, value  # noqa: E402
from gcs.runs.campaign import close_cluster, open_cluster  # noqa: E402
from gcs.runs.sensitivity import Flights  # noqa: E402


def once(space, readings, workers) -> dict:
    d = tempfile.mkdtemp(prefix="bench_sensitivity_")
    t0 = time.monotonic()
    session = open_cluster(workers)
    t_start = time.monotonic() - t0
    try:
        fl = Flights(space, space.experiments[0], d, workers=workers, log=lambda m: None, session=session)
        fl.store.rows["seed-cost"] = {"id": "seed-cost", "wall_seconds": 1.0}      # no serial first run
        t0 = time.monotonic()
        fl.outputs(readings, "bench")
        wall = time.monotonic() - t0
        n = len(fl.store.rows) - 1
        fl.close()
        return {"workers": workers, "runs": n, "wall_s": wall, "runs_per_s": n / wall,
                "cluster_start_s": t_start}
    finally:
        close_cluster(session)
        shutil.rmtree(d, ignore_errors=True)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("space", nargs="?", default=os.path.join(ROOT, "configs/sensitivity/paper.yaml"))
    ap.add_argument("--points", type=int, default=2)
    ap.add_argument("--rounds", type=int, default=2)
    a = ap.parse_args()
    space = load(a.space)
    factors = space.factors_for(space.experiments[0])
    X = ms.sample(sa.problem(factors), N=1, num_levels=4, seed=7)[:a.points]
    readings = [{f.name: value(f, x) for f, x in zip(factors, u)} for u in X]
    out = []
    for r in range(a.rounds):
        for w in (1, 2):
            x = once(space, readings, w)
            x["round"] = r + 1
            out.append(x)
            print(f"round {r + 1}, {w} worker(s): {x['runs']} runs in {x['wall_s']:.1f} s, "
                  f"{x['runs_per_s']:.2f} runs/s (load {os.getloadavg()[0]:.2f})", flush=True)
    one = [x["runs_per_s"] for x in out if x["workers"] == 1]
    two = [x["runs_per_s"] for x in out if x["workers"] == 2]
    summary = {"experiment": space.experiments[0].name, "duration_s": space.duration, "rounds": out,
               "runs_per_s_1": sum(one) / len(one), "runs_per_s_2": sum(two) / len(two),
               "scaling": (sum(two) / len(two)) / (sum(one) / len(one)), "cpus": os.cpu_count()}
    print(json.dumps(summary))


if __name__ == "__main__":
    main()
