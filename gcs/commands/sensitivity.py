"""`gcs sensitivity` and `gcs calibrate`: the space's analyses, their errors as exit statuses."""
from __future__ import annotations

import sys

from gcs.commands.flights import guarded
from gcs.config.space import load


def _space(a, name):
    if a.workers is not None and a.workers < 1:
        print(f"gcs {name}: --workers must be >= 1", file=sys.stderr)
        return None
    return load(a.space, seeds=a.seeds, duration=a.duration)


def sensitivity(a) -> int:
    from gcs.runs.sensitivity import run_sensitivity
    methods = ("morris",) if a.morris_only else ("morris", "sobol")
    return guarded("sensitivity", lambda: run_sensitivity(
        _space(a, "sensitivity"), a.out, a.workers, a.scheduler, a.serial, methods=methods),
        "interrupted; the runs finished so far are in DIR/<experiment>/runs.jsonl (run again to resume)")


def calibrate(a) -> int:
    from gcs.runs.calibrate import run_calibrate
    return guarded("calibrate", lambda: run_calibrate(
        _space(a, "calibrate"), a.out, a.workers, a.scheduler, a.serial, evaluations=a.evaluations,
        factors=a.factors),
        "interrupted; the runs finished so far are in DIR/<experiment>/runs.jsonl (run again to resume)")
