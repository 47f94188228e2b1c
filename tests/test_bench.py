"""`gcs bench` runs and prints one JSON object with the figures (no timed assertions)."""
import pytest
import json
import subprocess
import sys

from e2e_helpers import env

pytestmark = pytest.mark.process   # starts real processes (tests/conftest.py)


def test_bench_prints_its_figures(tmp_path):
    p = subprocess.run([sys.executable, "-m", "gcs", "bench", "--duration", "4", "--short", "2", "--inprocess-duration", "2",
                        "--campaign-runs", "2",
                        "--out", str(tmp_path)], capture_output=True, text=True, env=env(), timeout=600)
    assert p.returncode == 0, p.stderr[-3000:]
    r = json.loads(p.stdout)
    for k in ("udp_round_trip_us", "udp_round_trip_polling_us", "lockstep_floor_us", "synth_cli_s",
              "analyze_cli_s", "synth_map_20x20_s", "prearm_gain_check_us"):
        assert r[k] > 0
    assert r["campaign"]["simulated_seconds"] > 0 and len(r["two_pairs"]["real_time_factor"]) == 2
    assert not r["two_pairs"]["errors"]
    assert r["lockstep"]["real_time_factor"] > 0 and r["inprocess"]["real_time_factor"] > 0
    assert set(r["meets"]) == set(r["targets"])


def test_bench_vehicles_prints_the_cost_of_each_part(tmp_path):
    """`gcs bench --vehicles`: lockstep flights and in-process runs on the ideal vehicle, the
    motors, the sensors and both, each beside the ideal vehicle's (no timed assertions)."""
    p = subprocess.run([sys.executable, "-m", "gcs", "bench", "--vehicles", "--short", "2", "--inprocess-duration", "2",
                        "--out", str(tmp_path)], capture_output=True, text=True, env=env(), timeout=600)
    assert p.returncode == 0, p.stderr[-3000:]
    r = json.loads(p.stdout)
    assert set(r["lockstep"]) == {"ideal", "motors", "sensors", "motors_and_sensors"}
    assert all(v["real_time_factor"] > 0 for v in r["lockstep"].values()) and r["lockstep"]["ideal"]["over_ideal"] == 1.0
    assert set(r["inprocess"]) == set(r["lockstep"]) and set(r["meets"]) == set(r["targets"])
