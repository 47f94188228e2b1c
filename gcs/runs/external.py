"""The experiment's runs with a counterpart that is not ours (gcs experiment --px4 / --jmavsim):
the options checked before anything flies, and a controller's run started in jMAVSim (our FC in
PX4's Java simulator: its vehicle, its sensors, no gusts, no truth log; gcs.link.jmavsim)."""
from __future__ import annotations

import math
import os

from gcs.errors import ConfigError, ExperimentError
from gcs.link.jmavsim import AIRFRAME, JmavsimPair, airframe
from gcs.link.launcher import LaunchError
from gcs.runs.flight import start_with_client

ARM_FOR = 90.0          # s of wall time to keep asking to arm: jMAVSim's GPS fixes ~8 s of its time in


def _executable(path) -> bool:
    return os.path.isfile(path) and os.access(path, os.X_OK)


SPEED_RANGE = (0.1, 100.0)      # real-time factors a partner simulator is paced at


def check_external(exp, px4, jmavsim, px4_speed=4.0, jmavsim_speed=4.0):
    """ConfigError unless the options fit the experiment (before anything starts)."""
    for flag, v in (("--px4-speed", px4_speed), ("--jmavsim-speed", jmavsim_speed)):
        if not (isinstance(v, (int, float)) and math.isfinite(v) and SPEED_RANGE[0] <= v <= SPEED_RANGE[1]):
            raise ConfigError(f"{flag} {v}: a real-time factor from {SPEED_RANGE[0]:g} to {SPEED_RANGE[1]:g}")
    if px4 and jmavsim:
        raise ConfigError("--px4 and --jmavsim: one at a time (PX4 flies in our simulator, the laws in jMAVSim)")
    if (px4 or jmavsim) and (exp.sitl.sensors is None or not exp.sitl.rotor_level):
        raise ConfigError(f"{exp.path}: --{'px4' if px4 else 'jmavsim'} needs a rotor-level vehicle with sensors "
                          "(motor outputs, and an estimator on PX4's sensor messages), e.g. "
                          "configs/experiments/iris_sensors_circle.yaml")
    for flag, cmd, what in (("--px4", px4, "PX4 SITL, airframe 10016"), ("--jmavsim", jmavsim, "jMAVSim")):
        if cmd and not _executable(cmd):
            raise ConfigError(f"{flag} {cmd}: not an executable file (the command that starts {what})")


def start_in_jmavsim(ctrl: str, out_dir: str, command: str, speed: float, log=print, signing_key=None):
    """A fresh jMAVSim and our FC with jMAVSim's airframe, the client on the GCS link: (pair,
    client), as gcs.runs.flight.start_run returns them."""
    try:
        pair = JmavsimPair(command, speed, fc_out=os.path.join(out_dir, f"{ctrl}.fc.log"),
                           sim_out=os.path.join(out_dir, f"{ctrl}.jmavsim.log"), log=log)
    except LaunchError as e:
        raise ExperimentError(str(e)) from None
    log(f"gcs: {ctrl}: in jMAVSim ({speed:g}x real time, TCP {pair.port}), airframe {AIRFRAME}")
    return start_with_client(pair, ctrl, out_dir, log, signing_key)


def jmavsim_params() -> dict:
    """The FC's parameters over the experiment's in jMAVSim: its airframe's."""
    try:
        return airframe()
    except LaunchError as e:
        raise ExperimentError(str(e)) from None
