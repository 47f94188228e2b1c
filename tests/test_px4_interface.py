"""PX4's simulator interface between our own processes: sitl --px4 is the TCP server, fcu the
client (fcu --hil tcp:...), and a flight over it is the UDP flight, and the in-process one, bit
for bit (the stream carries the same frames; the FC groups a sample's frames as one datagram)."""
import os

import pytest

pytestmark = pytest.mark.process


@pytest.mark.parametrize("sitl", ["sitl_iris_sensors.yaml", "sitl.yaml"])
def test_a_flight_over_pxs_tcp_interface_is_the_in_process_flight_bit_for_bit(tmp_path, sitl):
    import yaml
    from e2e_helpers import ROOT, assert_same_truth
    from gcs.config.experiment import load
    from gcs.runs.flight import fly_one, start_run
    from gcs.runs.inprocess import simulate
    from sitl.truthlog import load as load_truth
    duration = 6.0
    with open(os.path.join(ROOT, "configs", sitl)) as f:
        cfg = yaml.safe_load(f)
    cfg["wind"]["window"] = [2.0, 4.0]
    (tmp_path / "sitl.yaml").write_text(yaml.safe_dump(cfg))
    raw = yaml.safe_load(open(os.path.join(ROOT, "configs", "experiments", "paper_circle.yaml")))
    base = os.path.join(ROOT, "configs", "experiments")
    raw["sitl"] = str(tmp_path / "sitl.yaml")
    raw["trajectory"] = os.path.normpath(os.path.join(base, raw["trajectory"]))
    raw["gains"]["file"] = os.path.normpath(os.path.join(base, raw["gains"]["file"]))
    (tmp_path / "exp.yaml").write_text(yaml.safe_dump(raw))
    exp = load(str(tmp_path / "exp.yaml"))
    from fc import airframe
    if exp.sitl.rotor_level:        # the FC's airframe, as gcs experiment sets it
        exp = exp.with_params(**airframe.vehicle_params(exp.sitl.vehicle.as_dict()))
    out = tmp_path / "out"
    out.mkdir()
    res = fly_one(exp, "DSMC", str(out), duration, 4, log=lambda s: None,
                  started=start_run(exp, "DSMC", str(out), 4, log=lambda s: None, transport="tcp"))
    assert res.flight["exit_codes"] == {"sitl": 0, "fc": 0}, res.flight
    sitl_log = (out / "DSMC.sitl.log").read_text()
    assert "TCP server" in sitl_log and "autopilot 1 heard" in sitl_log, sitl_log[-2000:]
    r = simulate(exp.sitl, exp.params_for("DSMC"), exp.items(duration), duration, seed=4)
    d = load_truth(str(out / "DSMC.truth.npy"))
    assert_same_truth(d[d["t_flight"] >= 0], r["truth"], duration * 1000, sitl)
