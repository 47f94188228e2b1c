"""The rotor-level vehicle over MAVLink: three processes fly the Iris with motor outputs on the
HIL link (fc/airframe.py, sitl/simulator.py: sim_exchange on a rotor-level vehicle), and the in-process runner
reproduces the flight bit for bit, motors and rotor speeds included."""
import os

import numpy as np
import pytest

from e2e_helpers import ROOT, fly
from markdown_check import table_problems

pytestmark = pytest.mark.process   # starts real processes (tests/conftest.py)

DURATION = 6.0


@pytest.fixture(scope="module")
def iris_run(tmp_path_factory):
    d = tmp_path_factory.mktemp("iris")
    return fly(d, "paper_circle", ["PD", "ISMC"], DURATION, (2.0, 5.0), sitl="sitl_iris.yaml")


def test_the_iris_over_mavlink_is_the_in_process_flight_bit_for_bit(iris_run):
    from gcs.analysis.rotors import motor_summary
    from gcs.config.experiment import load
    from gcs.runs.inprocess import simulate
    from sitl.truthlog import load as load_truth
    out, res, _ = iris_run
    exp = load(str(out.parent / "exp.yaml"))
    assert exp.sitl.rotor_level and res["parameters"]["CA_ROTOR_COUNT"] == 4
    for ctrl in ("PD", "ISMC"):
        r = simulate(exp.sitl, exp.params_for(ctrl), exp.items(DURATION), DURATION, seed=res["seed"])
        d = load_truth(str(out / f"{ctrl}.truth.npy"))
        d = d[d["t_flight"] >= 0]
        n = min(len(d), r["steps"])
        assert n >= DURATION * 1000
        assert d.dtype.names == r["truth"].dtype.names and "cmd_4" in d.dtype.names and "w_4" in d.dtype.names
        for c in d.dtype.names:
            if c != "t":            # the simulator's clock runs from its start, before arming
                assert np.array_equal(d[c][:n], r["truth"][c][:n]), (ctrl, c)
        m = res["controllers"][ctrl]["truth_log"]["motors"]
        assert m == motor_summary(d[d["t_flight"] <= DURATION + 1e-9], 0.001)
        # the in-process kernel's streamed figures are the truth log's
        assert m["saturated_fraction"] == pytest.approx(r["rotors"]["saturated_fraction"], abs=2e-4)
        assert m["command_variation_per_s"] == pytest.approx(r["rotors"]["command_variation_per_s"], rel=1e-6)
        assert res["controllers"][ctrl]["energy"] == pytest.approx(r["energy"], rel=1e-6)
    ismc, pd = (res["controllers"][c]["truth_log"]["motors"] for c in ("ISMC", "PD"))
    assert ismc["command_variation_per_s"] > 100 * pd["command_variation_per_s"]


def test_the_iris_report_says_how_the_motors_were_driven(iris_run):
    out, res, stdout = iris_run
    rep = (out / "report.md").read_text()
    assert not table_problems(rep), table_problems(rep)
    assert "on the rotor-level vehicle iris (4 rotors" in rep and "### Motors" in rep
    assert "| Vehicle | rotor-level: iris, 4 rotors, 1.545 kg" in rep and "| Control allocation |" in rep
    for f in ("motor_commands.png", "rotor_speeds.png"):
        assert (out / f).stat().st_size > 10_000 and f in stdout
    assert res["vehicle"]["name"] == "iris" and res["vehicle"]["rotors"] == 4
    params = (out / "ISMC.params").read_text()
    assert "CA_ROTOR0_PY" in params and "MOT_W_MAX" in params


def test_a_paper_fc_on_the_iris_is_refused_by_the_simulator(tmp_path):
    """The FC flying the paper's vehicle (CA_ROTOR_COUNT 0: thrust in newtons) against the Iris's
    simulator: its answers are refused with the reason, never flown as motor outputs."""
    import time
    from e2e_helpers import start_pair, stop_pair
    from fc.modes import MISSION
    from gcs.config.experiment import load
    client, pair = start_pair(sitl_args=("--config", os.path.join(ROOT, "configs", "sitl_iris.yaml")),
                              capture_sitl=True)
    try:
        client.upload_mission(load(os.path.join(ROOT, "configs", "experiments", "paper_circle.yaml")).items(3.0))
        client.set_mode(MISSION)
        client.arm(True)
        time.sleep(1.5)
    finally:
        stop_pair(client, pair)
    text = pair.sitl.stdout.read()
    assert "rejected controls" in text and "motor outputs non-finite or outside -1..1" in text, text[-2000:]
    assert "CA_ROTOR_COUNT" in text
