"""Shared by the end-to-end tests: fly an experiment config through real processes."""
import json
import os
import subprocess
import sys

import yaml

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def env():
    from gcs.link.launcher import env
    return env()


def fly(tmp, experiment, controllers, duration, window, seed=4, sitl="sitl.yaml", params=None):
    """Run `gcs experiment` on configs/experiments/<experiment>.yaml with the gust window moved
    inside the short mission (and the simulator of configs/<sitl>, the FC parameters params
    added); returns (out_dir, results, stdout)."""
    with open(os.path.join(ROOT, "configs", sitl)) as f:
        sitl = yaml.safe_load(f)
    sitl["wind"]["window"] = list(window)
    with open(tmp / "sitl.yaml", "w") as f:
        yaml.safe_dump(sitl, f)
    src = os.path.join(ROOT, "configs", "experiments", f"{experiment}.yaml")
    with open(src) as f:
        exp = yaml.safe_load(f)
    base = os.path.dirname(src)
    exp["sitl"] = str(tmp / "sitl.yaml")
    exp["params"] = {**(exp.get("params") or {}), **(params or {})}
    exp["trajectory"] = os.path.normpath(os.path.join(base, exp["trajectory"]))
    files = exp["gains"]["file"]
    files = [files] if isinstance(files, str) else files
    exp["gains"]["file"] = [os.path.normpath(os.path.join(base, f)) for f in files]
    with open(tmp / "exp.yaml", "w") as f:
        yaml.safe_dump(exp, f)
    out = tmp / "out"
    p = subprocess.run([sys.executable, "-m", "gcs", "experiment", str(tmp / "exp.yaml"), "--out",
                        str(out), "--duration", str(duration), "--controllers", ",".join(controllers),
                        "--seed", str(seed)], capture_output=True, text=True, env=env(), timeout=900,
                       cwd=str(tmp))
    assert p.returncode == 0, p.stdout[-3000:] + p.stderr[-3000:]
    with open(out / "results.json") as f:
        res = json.load(f)
    from gcs.analysis.results import SCHEMA_VERSION
    assert res["schema_version"] == SCHEMA_VERSION, res.get("schema_version")
    return out, res, p.stdout


def start_pair(storage=None, sitl_args=(), capture_sitl=False, link_timeout=5):
    """A live sitl + fc pair on free ports with a gcs Client on the GCS link, parameters fetched.
    Returns (client, pair): pair.fc, pair.sitl are the processes, pair.gcs_port, pair.hil_port."""
    from gcs.link.client import Client
    from gcs.link.launcher import Pair
    pair = Pair(storage=storage, link_timeout=link_timeout, sitl_args=sitl_args, fc_out="pipe",
                sitl_out="pipe" if capture_sitl else "devnull")
    c = Client(f"udpin:127.0.0.1:{pair.gcs_port}", peer=pair.gcs_peer)
    pair.start()
    try:
        c.wait_heartbeat(timeout=20)
        assert c.recv(["LOCAL_POSITION_NED"], timeout=10) is not None
        c.capabilities()
        c.fetch_params()
    except BaseException:
        stop_pair(c, pair)
        raise
    return c, pair


def stop_pair(c, pair):
    pair.stop()
    c.close()


class Background:
    """A daemon thread running self.run() until self.stop is set: `with X(...) as x:`."""

    def __init__(self):
        import threading
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self.run, daemon=True)

    def run(self):
        raise NotImplementedError

    def __enter__(self):
        self.thread.start()
        return self

    def __exit__(self, *exc):
        self.stop.set()
        self.thread.join(5)


def assert_same_truth(d, r_truth, min_rows: int, what=""):
    """A three-process truth log d (rows from the mission's start) equals an in-process run's,
    column for column, bit for bit (the simulator's own clock t aside: it runs from its start)."""
    import numpy as np
    n = min(len(d), len(r_truth))
    assert n >= min_rows, (what, n)
    assert d.dtype.names == r_truth.dtype.names, (what, d.dtype.names, r_truth.dtype.names)
    for c in d.dtype.names:
        if c != "t":
            assert np.array_equal(d[c][:n], r_truth[c][:n]), (what, c)
    return n
