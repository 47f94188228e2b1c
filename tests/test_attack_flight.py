"""The measure of a hardened autopilot, by lockstep's determinism: a flight with garbage and
forged MAVLink arriving on every port of `fc` and `sitl` while it runs (tests/attacker.py)
completes, and its truth log, indices and energy equal, to the last bit, the clean flight's."""
import json
import os
import subprocess
import sys
import time

import numpy as np
from numpy.lib.recfunctions import repack_fields

from attacker import Attacker, ports_of
from e2e_helpers import ROOT, env

EXP = os.path.join(ROOT, "configs", "experiments", "paper_circle.yaml")
WALL = {"wall_seconds", "flight_wall_seconds", "real_time_factor", "messages_received"}   # wall-clock ones


def _fly(out, attack):
    p = subprocess.Popen([sys.executable, "-m", "gcs", "experiment", EXP, "--out", str(out), "--duration",
                          "20", "--controllers", "ISMC", "--wind-window", "5", "12"], env=env(),
                         stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    sent = 0
    if attack:
        ports = ports_of(str(out), "ISMC")
        end = time.monotonic() + 60     # the simulator's first state has bound the FC's HIL link
        while "lockstep running" not in open(os.path.join(out, "ISMC.sitl.log")).read():
            assert time.monotonic() < end and p.poll() is None
            time.sleep(0.01)
        with Attacker(ports, rate=20000.0) as a:
            p.wait(timeout=300)
        sent = a.sent
    log, _ = p.communicate(timeout=300)
    assert p.returncode == 0, log[-3000:]
    res = json.load(open(os.path.join(out, "results.json")))["controllers"]["ISMC"]
    truth = np.load(os.path.join(out, "ISMC.truth.npy"))
    return res, truth, sent


def test_a_flight_under_attack_equals_the_clean_flight(tmp_path):
    clean, t_clean, _ = _fly(tmp_path / "clean", False)
    hit, t_hit, sent = _fly(tmp_path / "attacked", True)
    assert sent > 2000, sent
    # the mission, from the arming step to its end (before it, the vehicle waits on the ground
    # for the ground station's commands, which come on the wall clock; after it, the disarm too)
    fields = [f for f in t_clean.dtype.names if f != "t"]
    flown = [t[np.argmax(t["armed"] > 0):][fields] for t in (t_clean, t_hit)]
    flown = [repack_fields(f[f["t_flight"] <= 20.0]) for f in flown]
    assert len(flown[0]) == 20001 and flown[0].tobytes() == flown[1].tobytes()   # every row, every bit
    assert {k: v for k, v in hit.items() if k not in WALL} == {k: v for k, v in clean.items() if k not in WALL}
    fc_log = open(tmp_path / "attacked" / "ISMC.fc.log").read()
    sitl_log = open(tmp_path / "attacked" / "ISMC.sitl.log").read()
    assert "datagrams from others than the FC dropped" in sitl_log, sitl_log[-2000:]
    assert "from others dropped" in fc_log, fc_log[-2000:]
    print(f"attack: {sent} datagrams sent;", fc_log.strip().splitlines()[-1], "|", sitl_log.strip().splitlines()[-1])
