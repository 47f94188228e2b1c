"""What a sensitivity space may ask (gcs.config.space checks it at load, before anything flies):
each target's values, a design's sizes and the runs its designs ask in all, a trajectory factor's
reference inside the mission area."""
from __future__ import annotations

import dataclasses
import math

from fc.limits import why_not_position

# what each target's values can be (a run at any reading must be one the simulator and the FC
# can fly, with finite indices): low and high, inclusive; a (0, x] target's low must be > 0
BOUNDS = {"wind.drag_coeff": (0.0, 100.0), "wind.drag_z": (0.0, 100.0), "wind.relative": (0.0, 1.0),
          "wind.airspeed": (0.0, 100.0), "wind.sigma_scale": (0.0, 10.0), "wind.window_start": (0.0, 1e5),
          "wind.window_length": (0.0, 1e5), "initial.offset_scale": (0.0, 10.0), "params.scale": (0.0, 1e3),
          "vehicle.motor_tau_scale": (0.0, 100.0), "sensors.noise_scale": (0.0, 100.0)}
POSITIVE = {"wind.airspeed", "wind.window_length", "vehicle.motor_tau_scale"}
# what a design may ask (SALib's sample and the runs behind it, said before the first run)
DESIGN_MAX = {"morris": {"trajectories": 1000, "levels": 64, "seed": 2 ** 31},
              "sobol": {"n": 1 << 14, "factors": 64, "seed": 2 ** 31},
              "calibrate": {"evaluations": 10000, "factors": 64}}
RUNS_MAX = 1_000_000        # runs a space's designs may ask in all (500 s each: weeks of two cores)


def trajectory_problem(exp, f, duration: float):
    """Why a trajectory factor's range would fly outside what the FC takes (the mission area),
    or a reference that is not finite; None if it does not."""
    for v in (f.levels or (f.lo, f.hi)):
        try:
            traj = dataclasses.replace(exp.trajectory_obj, **{f.target[len("trajectory."):]: float(v)})
            for k in range(201):
                p = traj.eval(duration * k / 200)[0]
                if not all(math.isfinite(x) for x in p):
                    return f"at {v:g} {exp.name}'s reference is not finite"
                why = why_not_position(tuple(p))
                if why:
                    return f"at {v:g} {exp.name}'s reference leaves the mission area ({why})"
        except (TypeError, ValueError, ZeroDivisionError, OverflowError) as e:
            return f"at {v:g} {exp.name}'s trajectory cannot be made ({e})"
    return None


def design_runs(space) -> int:
    """The distinct runs a space's Morris and Sobol designs ask at the most (every point's every
    law and seed flown, no run shared), said and bounded before the first one flies."""
    n = 0
    for e in space.experiments:
        k = len(space.factors_for(e))
        pts = 1 + space.morris["trajectories"] * (k + 1) + space.sobol["n"] * (min(space.sobol["factors"], k) + 2)
        n += pts * len(e.controllers) * len(space.seeds)
    return n
