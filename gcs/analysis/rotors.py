"""How hard a rotor-level vehicle's motors were driven, from its truth log's motor columns
(sitl/truthlog.py: cmd_i as applied, 0..1, and the rotor speeds w_i).

- time at saturation: the share of steps with at least one motor command at 0 or 1 (the
  allocation asked for more than a motor has, or for less than idle);
- chattering: the total variation of the motor commands per second, sum_i sum_k |c_i,k+1 - c_i,k|
  over the flight's length (PX4 users watch the same thing in their actuator outputs);
- per rotor: its share of steps at 0 and at 1, its longest stretch at a limit, its speeds.
The in-process runner streams the first two in its kernel with the same definitions
(gcs.runs.inprocess.run_loop), so a campaign's rows and an experiment's agree.
"""
from __future__ import annotations

import numpy as np

from sitl.truthlog import rotor_count


def _longest(mask) -> int:
    """The longest run of True in mask, in steps."""
    if not mask.any():
        return 0
    m = np.concatenate(([0], mask.astype(np.int8), [0]))
    d = np.diff(m)
    return int((np.nonzero(d == -1)[0] - np.nonzero(d == 1)[0]).max())


def motor_summary(d, h: float) -> dict | None:
    """The motors' figures over the rows d (a mission's rows of a truth log); None for the
    paper's vehicle (no motor columns)."""
    n = rotor_count(d)
    if n == 0 or len(d) == 0:
        return None
    C = np.stack([d[f"cmd_{i}"] for i in range(1, n + 1)], axis=1)
    W = np.stack([d[f"w_{i}"] for i in range(1, n + 1)], axis=1)
    lo, hi = C <= 0.0, C >= 1.0
    per = []
    for i in range(n):
        per.append({"rotor": i + 1, "share_at_0": float(lo[:, i].mean()), "share_at_1": float(hi[:, i].mean()),
                    "longest_at_a_limit_s": _longest(lo[:, i] | hi[:, i]) * h,
                    "speed_min": float(W[:, i].min()), "speed_max": float(W[:, i].max()),
                    "speed_mean": float(W[:, i].mean())})
    return {"rotors": n, "saturated_fraction": float(np.any(lo | hi, axis=1).mean()),
            "command_variation_per_s": float(np.abs(np.diff(C, axis=0)).sum() / (len(C) * h)),
            "per_rotor": per}
