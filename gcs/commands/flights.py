"""`gcs experiment` and `gcs campaign`: the orchestrators of gcs.runs, their errors as exit statuses."""
from __future__ import annotations

import sys

from gcs.config.campaign import parse_seeds
from gcs.errors import ExperimentError
from gcs.runs.campaign import run_campaign
from gcs.runs.experiment import run_experiment


def guarded(name: str, fn, interrupted: str = "interrupted") -> int:
    """Run fn(); an ExperimentError is a clear message and its exit status (1 the work failed or
    was refused, 2 bad input: ConfigError), Ctrl-C exit 130."""
    try:
        fn()
    except ExperimentError as e:
        print(f"gcs {name}: {e}", file=sys.stderr)
        return e.code
    except KeyboardInterrupt:
        print(f"gcs {name}: {interrupted}", file=sys.stderr)
        return 130
    return 0


def _controllers(a):
    return [c.strip().upper() for c in a.controllers.split(",")] if a.controllers else None


def experiment(a) -> int:
    return guarded("experiment", lambda: run_experiment(
        a.config, a.out, duration=a.duration, controllers=_controllers(a), seed=a.seed,
        wind_window=a.wind_window, t0=a.t0, signing_key=a.signing_key, force=a.force,
        px4=a.px4, px4_speed=a.px4_speed, jmavsim=a.jmavsim, jmavsim_speed=a.jmavsim_speed,
        drop_truth=a.drop_truth),
        "interrupted; processes stopped")


def campaign(a) -> int:
    seeds = None
    if a.seeds is not None:
        try:
            seeds = parse_seeds(a.seeds)
        except ValueError as e:
            print(f"gcs campaign: --seeds {a.seeds!r}: {e}", file=sys.stderr)
            return 2
    if a.workers is not None and a.workers < 1:
        print("gcs campaign: --workers must be >= 1", file=sys.stderr)
        return 2
    if a.mavlink is not None and a.mavlink < 0:
        print("gcs campaign: --mavlink must be >= 0", file=sys.stderr)
        return 2
    return guarded("campaign", lambda: run_campaign(
        a.config, a.out, seeds, controllers=_controllers(a), duration=a.duration, workers=a.workers,
        wind_window=a.wind_window, scheduler=a.scheduler, serial=a.serial, mavlink=a.mavlink,
        keep_truth=a.keep_truth or None),
        "interrupted; the runs finished so far are in runs.jsonl (run again to resume)")
