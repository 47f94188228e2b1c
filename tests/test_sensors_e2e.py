"""Flights on sensors over MAVLink: the simulator sends PX4's sensor messages (sitl/sensed.py),
the FC flies its estimate (fc/estimation.py); the report scores the truth and states the
estimate's error. On the Iris (motors and sensors) and on the paper's vehicle (sensors alone)."""
import json

import numpy as np
import pytest

from e2e_helpers import fly
from markdown_check import table_problems

pytestmark = pytest.mark.process   # starts real processes (tests/conftest.py)

DURATION = 30.0


@pytest.fixture(scope="module")
def sensed_runs(tmp_path_factory):
    out = {}
    for sitl in ("sitl_iris_sensors.yaml", "sitl_sensors.yaml"):
        d = tmp_path_factory.mktemp(sitl.split(".")[0])
        out[sitl] = fly(d, "paper_circle", ["PD", "DSMC"], DURATION, (12.0, 20.0), sitl=sitl)
    return out


@pytest.mark.parametrize("sitl", ["sitl_iris_sensors.yaml", "sitl_sensors.yaml"])
def test_the_fc_flies_its_estimate_and_the_report_scores_the_truth(sensed_runs, sitl):
    from sitl.truthlog import load as load_truth
    out, res, stdout = sensed_runs[sitl]
    for c in ("PD", "DSMC"):
        r = res["controllers"][c]
        e = r["estimator"]
        # the estimate is as good as its GPS (a receiver's metres) and its attitude a degree or two
        assert e["horizontal_m"]["rms"] < 6.0 and e["vertical_m"]["rms"] < 0.5, e
        assert e["roll_pitch_rad"]["rms"] < 0.06 and e["yaw_rad"]["rms"] < 0.05, e
        # scored on the truth, which is not the telemetry (the estimate)
        assert r["translation"]["IAE"] != r["telemetry_indices"]["translation"]["IAE"]
        d = load_truth(str(out / f"{c}.truth.npy"))
        d = d[d["t_flight"] >= 0]
        assert np.all(np.isfinite(d["px"])) and d["pz"][d["t_flight"] > 12].min() > 2.0
        assert r["exit_codes"] == {"sitl": 0, "fc": 0}
    rep = (out / "report.md").read_text()
    assert not table_problems(rep), table_problems(rep)
    assert "### The FC's estimate against the truth" in rep and "scored on the truth log" in rep


def test_the_estimate_in_the_telemetry_is_the_fcs_not_the_truth(sensed_runs):
    """LOCAL_POSITION_NED is the estimate: it differs from the truth log by the GPS's error."""
    from gcs.analysis.tlog import load_tlog
    from sitl.truthlog import load as load_truth
    out, res, _ = sensed_runs["sitl_iris_sensors.yaml"]
    log = load_tlog(str(out / "PD.tlog"))
    d = load_truth(str(out / "PD.truth.npy"))
    d = d[d["t_flight"] >= 0]
    # (the telemetry may hold a sample at the mission's very end, after the truth log's last row)
    late = (log["pos_t"] > 15) & (log["pos_t"] <= d["t_flight"][-1])
    i = np.searchsorted(d["t_flight"], log["pos_t"][late] - 5e-7)
    p = log["pos"][late]
    de = np.hypot(p[:, 0] - d["px"][i], p[:, 1] - d["py"][i])
    assert de.mean() > 0.05                      # not the truth
    assert de.max() < 15.0                       # but near it
    assert json.loads((out / "results.json").read_text())["controllers"]["PD"]["estimator"]["samples"] > 500


@pytest.mark.parametrize("sitl", ["sitl_iris_sensors.yaml", "sitl_sensors.yaml"])
def test_a_flight_on_sensors_over_mavlink_is_the_in_process_flight_bit_for_bit(sensed_runs, sitl):
    """The simulator holds its clock at SETTLE_S s on the ground until the FC arms (sitl
    --hold-at), so the mission starts at the same sample as in process, whatever the wall clock
    did meanwhile: every column of the truth log equal, motors and rotor speeds included, and
    the estimate's error the same."""
    from gcs.config.experiment import load
    from gcs.runs.inprocess import simulate
    from e2e_helpers import assert_same_truth
    from gcs.runs.inprocess import SETTLE_S
    from sitl.truthlog import load as load_truth
    out, res, _ = sensed_runs[sitl]
    exp = load(str(out.parent / "exp.yaml"))
    for c in ("PD", "DSMC"):
        r = simulate(exp.sitl, exp.params_for(c), exp.items(DURATION), DURATION, seed=res["seed"])
        d = load_truth(str(out / f"{c}.truth.npy"))
        assert d["t"][d["t_flight"] >= 0][0] == pytest.approx(SETTLE_S, abs=1e-9)
        assert_same_truth(d[d["t_flight"] >= 0], r["truth"], DURATION * 1000, c)
        assert res["controllers"][c]["energy"] == pytest.approx(r["energy"], rel=1e-6)


def test_a_clock_held_longer_than_the_stall_timeout_is_not_a_stalled_simulator(tmp_path):
    """While the simulator holds its clock on the ground (sitl --hold-at) it resends the held
    sample; the FC counts that as a simulator that is there, so that a ground station may take
    longer than the FC's stall timeout (2 s of wall time) between the hold and arming."""
    import os
    import time
    from e2e_helpers import ROOT
    from fc.flight import SIM_SILENCE
    from gcs.link.client import Client
    from gcs.link.launcher import Pair
    pair = Pair(sitl_config=os.path.join(ROOT, "configs", "sitl_iris_sensors.yaml"), link_timeout=20,
                sitl_args=("--hold-at", 1.0))
    client = Client(f"udpin:127.0.0.1:{pair.gcs_port}", peer=pair.gcs_peer)
    try:
        pair.start()
        client.wait_heartbeat(timeout=120.0, alive=pair.alive)     # (kernels compiled first after a change)
        t_end = time.monotonic() + 120
        while (client.sim_time_ms() or 0) < 1000 and time.monotonic() < t_end:
            time.sleep(0.1)
        assert client.sim_time_ms() == 1000
        t_end = time.monotonic() + SIM_SILENCE + 1.5
        while time.monotonic() < t_end:
            client.recv(timeout=0.2)
        assert not any("stalled" in t for t in client.texts), client.texts
        assert client.arm(True).result == 0
    finally:
        pair.stop()
        client.close()
