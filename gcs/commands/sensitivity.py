"""`gcs sensitivity` and `gcs calibrate`: the space's analyses, their errors as exit statuses."""
from __future__ import annotations

from gcs.commands.flights import guarded
from gcs.config.space import load
from gcs.errors import ConfigError
from gcs.runs.calibrate import run_calibrate
from gcs.runs.sensitivity import run_sensitivity


def _space(a):
    if a.workers is not None and a.workers < 1:
        raise ConfigError("--workers must be >= 1")
    return load(a.space, seeds=a.seeds, duration=a.duration, wind_window=a.wind_window)


def sensitivity(a) -> int:
    methods = ("morris",) if a.morris_only else ("morris", "sobol")
    return guarded("sensitivity", lambda: run_sensitivity(
        _space(a), a.out, a.workers, a.scheduler, a.serial, methods=methods),
        "interrupted; the runs finished so far are in DIR/<experiment>/runs.jsonl (run again to resume)")


def calibrate(a) -> int:
    return guarded("calibrate", lambda: run_calibrate(
        _space(a), a.out, a.workers, a.scheduler, a.serial, evaluations=a.evaluations,
        factors=a.factors),
        "interrupted; the runs finished so far are in DIR/<experiment>/runs.jsonl (run again to resume)")
