"""The measure of a hardened autopilot, by lockstep's determinism: a flight with garbage, forged
and absurd MAVLink arriving on every port of `fc`, `sitl` and the ground station from before the
processes' first datagram (tests/attacker.py), with the simulator stopped (SIGSTOP) for longer
than the FC's silence rule meanwhile, completes, and its truth log, indices and energy equal, to
the last bit, the clean flight's."""
import pytest
import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
from numpy.lib.recfunctions import repack_fields

from attacker import Attacker, ports_of
from e2e_helpers import ROOT, env

pytestmark = pytest.mark.process   # starts real processes (tests/conftest.py)

EXP = os.path.join(ROOT, "configs", "experiments", "paper_circle.yaml")
WALL = {"wall_seconds", "flight_wall_seconds", "real_time_factor", "messages_received"}   # wall-clock ones
STALL = 3.0         # s of SIGSTOP: longer than the 2 s after which the FC once took a new simulator


def _pid_of_sitl(out):
    """The run's simulator process (its truth log lies in out)."""
    for d in os.listdir("/proc"):
        if d.isdigit():
            try:
                cmd = open(f"/proc/{d}/cmdline", "rb").read().split(b"\0")
            except OSError:
                continue
            if b"sitl" in cmd and any(str(out).encode() in c for c in cmd):
                return int(d)
    return None


def _read(path):
    try:
        return open(path).read()
    except OSError:
        return ""


def _fly(out, attack):
    p = subprocess.Popen([sys.executable, "-m", "gcs", "experiment", EXP, "--out", str(out), "--duration",
                          "20", "--controllers", "ISMC", "--wind-window", "5", "12"], env=env(),
                         stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    sent, early, stalled = 0, 0, False
    if attack:
        ports = ports_of(str(out), "ISMC")          # from the FC's first line, before any datagram
        with Attacker(ports, rate=20000.0) as a:
            sitl_log, fc_log = (os.path.join(out, f"ISMC.{n}.log") for n in ("sitl", "fc"))
            end = time.monotonic() + 120
            while "lockstep running" not in _read(sitl_log):
                assert time.monotonic() < end and p.poll() is None
                time.sleep(0.002)
            early = a.sent                          # sent before the simulator's first answer
            while "Armed (ISMC" not in _read(fc_log):
                assert time.monotonic() < end and p.poll() is None
                time.sleep(0.01)
            time.sleep(0.3)
            pid = _pid_of_sitl(out)
            if pid is not None and p.poll() is None:
                os.kill(pid, signal.SIGSTOP)        # the simulator stalls, armed, in the air
                time.sleep(STALL)
                os.kill(pid, signal.SIGCONT)
                stalled = True
            p.wait(timeout=300)
        sent = a.sent
    log, _ = p.communicate(timeout=300)
    assert p.returncode == 0, log[-3000:]
    res = json.load(open(os.path.join(out, "results.json")))["controllers"]["ISMC"]
    truth = np.load(os.path.join(out, "ISMC.truth.npy"))
    return res, truth, sent, early, stalled


def test_a_flight_under_attack_equals_the_clean_flight(tmp_path):
    clean, t_clean, *_ = _fly(tmp_path / "clean", False)
    hit, t_hit, sent, early, stalled = _fly(tmp_path / "attacked", True)
    assert sent > 2000 and early > 0 and stalled, (sent, early, stalled)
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
    assert "Simulator stalled: no HIL state for" in fc_log and "Simulator back after" in fc_log, fc_log[-3000:]
    assert "New simulator" not in fc_log and "clock restarted" not in fc_log
    print(f"attack: {sent} datagrams sent ({early} before the simulator's first answer);",
          fc_log.strip().splitlines()[-1], "|", sitl_log.strip().splitlines()[-1])
