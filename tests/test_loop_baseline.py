"""The closed loop on every vehicle (the paper's, the Iris, each on sensors, a 250 Hz control
clock) and every law equals, digest for digest, the runs recorded before its structure changed
(tests/data/loop_baseline.json, written by tests/loop_baseline.py)."""
import json
import os

import pytest

import loop_baseline as lb

with open(os.path.join(os.path.dirname(__file__), "data", "loop_baseline.json")) as f:
    WANT = json.load(f)


@pytest.mark.slow
@pytest.mark.parametrize("run", lb.RUNS, ids=lb.key)
def test_loop_equals_the_recorded_one(run):
    got = lb.digest(lb.fly(run, WANT["duration"]))
    want = WANT[lb.key(run)]
    assert got["final_state"] == want["final_state"] and got["energy"] == want["energy"], lb.key(run)
    assert got == want, lb.key(run)
