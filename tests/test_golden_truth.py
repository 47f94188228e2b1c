"""Every controller's truth log equals, bit for bit, the one recorded before the autopilot and the
controllers were restructured (tests/data/golden_truth.npz, written by tests/golden_truth.py)."""
import os

import numpy as np
import pytest

import golden_truth as gt

DATA = np.load(os.path.join(os.path.dirname(__file__), "data", "golden_truth.npz"))


@pytest.mark.parametrize("exp,knots,ctrl", gt.RUNS)
def test_truth_log_equals_the_recorded_one(exp, knots, ctrl):
    truth, ref, energy = gt.fly(exp, knots, ctrl)
    key = f"{exp}_{ctrl}"
    rows = DATA[key + "_rows"]
    thin = truth[::gt.THIN]
    if not np.array_equal(thin, rows):              # say where it starts to differ
        i, j = np.argwhere(thin != rows)[0]
        pytest.fail(f"{key}: row {i * gt.THIN}, column {j}: {thin[i, j]!r} != {rows[i, j]!r}")
    assert gt.digest(truth, ref, energy) == str(DATA[key + "_sha256"]), key
