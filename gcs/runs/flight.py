"""One controller's flight through three processes: `sitl` + `fcu` on free ports, the ground
station on the GCS link; wait for the autopilot's heartbeat and the HIL link, upload the gains
with PARAM_SET (each read back), upload the trajectory with the mission protocol, select MISSION
and arm (the mission starts on the arming step; on sensors the simulator holds its clock at
SETTLE_S s on the ground until then), log every message to DIR/<controller>.tlog until
the mission time reaches the duration, disarm, stop both processes, score the log."""
from __future__ import annotations

import os
import struct
import time

from fc.modes import MISSION
from gcs.analysis.results import RunResult
from gcs.analysis.tlog import analyze, load_tlog
from gcs.errors import ExperimentError
from gcs.link.client import Client, GcsError
from gcs.link.launcher import LaunchError, Pair
from gcs.link.params_file import write_fc_params
from gcs.runs.inprocess import SETTLE_S


class Phases:
    """Wall time per phase of a run, for the breakdown printed at its end."""

    def __init__(self, t0=None):
        self.t0 = self.last = t0 if t0 is not None else time.monotonic()
        self.rows = []

    def done(self, name: str):
        now = time.monotonic()
        self.rows.append((name, now - self.last))
        self.last = now

    def total(self) -> float:
        return self.last - self.t0

    def line(self) -> str:
        return ", ".join(f"{n} {s:.1f} s" for n, s in self.rows)


def start_run(exp, ctrl: str, out_dir: str, seed: int, log=print, signing_key=None, transport="udp"):
    """The client listening on the GCS link, then sitl + fc started: (pair, client); transport
    "tcp": the HIL link as PX4's simulator interface (sitl --px4, fcu --hil tcp:)."""
    win = exp.wind_window_arg
    key = signing_key
    # on sensors the simulator holds its clock at SETTLE_S s until the FC arms: the estimator has
    # settled as long as in process, whatever the wall clock did meanwhile (bit for bit)
    hold = ("--hold-at", SETTLE_S) if getattr(exp.sitl, "sensors", None) is not None else ()
    pair = Pair(sitl_config=exp.sitl_path, seed=seed, truth=os.path.join(out_dir, f"{ctrl}.truth.npy"),
                link_timeout=20, sitl_args=(("--wind-window", *win) if win else ()) + hold,
                fc_out=os.path.join(out_dir, f"{ctrl}.fc.log"),
                sitl_out=os.path.join(out_dir, f"{ctrl}.sitl.log"), log=log, signing_key=key, transport=transport)
    return start_with_client(pair, ctrl, out_dir, log, key)


def start_with_client(pair, ctrl: str, out_dir: str, log=print, signing_key=None):
    """The client listening on pair's GCS link (logging to DIR/<ctrl>.tlog), then the pair
    started (a Pair, or another of its kind: gcs.link.jmavsim): (pair, client)."""
    client = Client(f"udpin:127.0.0.1:{pair.gcs_port}", tlog=os.path.join(out_dir, f"{ctrl}.tlog"), log=log,
                    signing_key=signing_key, peer=pair.gcs_peer)
    try:
        pair.start()
    except BaseException:
        client.close()
        pair.stop()
        raise
    return pair, client


ETA_AFTER = 3.0             # s of flight wall time before the run's end is estimated and said
RUN_OVERHEAD = 10.0         # s a run takes besides its flight (processes, parameters, the log)


def _span(s: float) -> str:
    return f"{s:.0f} s" if s < 90 else f"{s / 60:.0f} min"


def _wait_for_hold(client, ctrl: str, alive, timeout: float = 60.0):
    """Until the simulation clock stands at SETTLE_S s (the simulator holds it there until the FC
    arms), read from the autopilot's SYSTEM_TIME."""
    t_end = time.monotonic() + timeout
    while time.monotonic() < t_end:
        ms = client.sim_time_ms()
        if ms is not None and ms >= SETTLE_S * 1e3:
            return
        alive()
        time.sleep(0.05)
    raise ExperimentError(f"{ctrl}: the simulation did not reach {SETTLE_S:g} s on the ground in {timeout:g} s")


def arm_when_ready(client, arm_for: float, alive=lambda: None):
    """Arm; with arm_for > 0 ask again every 0.5 s while the autopilot refuses, for that long."""
    t_end = time.monotonic() + arm_for
    while True:
        try:
            client.arm(True)
            return
        except GcsError as e:
            if time.monotonic() >= t_end:
                raise
            if "refused" not in str(e):
                raise
            alive()
            time.sleep(0.5)


def fly_one(exp, ctrl: str, out_dir: str, duration: float, seed: int, log=print,
            items=None, phases=None, started=None, runs_after: int = 0, notes=(), signing_key=None,
            params_over=None, arm_for: float = 0.0) -> RunResult:
    """One controller's run of exp through three processes (its parameters set and read back,
    the mission uploaded, armed, logged to its end). runs_after: how many runs follow it (for the
    estimate of the experiment's end, said early); notes: the ground station's lines written
    into the log (the certificates); params_over: parameters over the experiment's (another
    simulator's airframe); arm_for: s to keep asking while arming is refused (a simulator whose
    GPS takes a while to fix)."""
    if items is None:
        items = exp.items(duration)
    tlog = os.path.join(out_dir, f"{ctrl}.tlog")
    truth = os.path.join(out_dir, f"{ctrl}.truth.npy")
    pair, client = started if started is not None else start_run(exp, ctrl, out_dir, seed, log, signing_key)
    phases = phases or Phases()
    wall0 = time.monotonic()
    try:

        def alive():
            try:
                pair.alive()
            except LaunchError as e:
                raise ExperimentError(str(e)) from None

        client.wait_heartbeat(timeout=20.0, alive=alive)
        if client.recv(["LOCAL_POSITION_NED"], timeout=15.0) is None:
            alive()
            raise ExperimentError("the FC sends no telemetry: the HIL link to sitl is not running")
        phases.done(f"{ctrl}: processes up")
        client.capabilities()
        params = client.fetch_params()
        values = {**exp.params_for(ctrl), **(params_over or {})}
        for name, v in values.items():
            if name not in params:
                raise ExperimentError(f"the autopilot has no parameter {name}")
            client.set_param(name, v)
        final = client.fetch_params()
        for name, v in values.items():
            if client.param_types.get(name) == 9:
                v = struct.unpack("<f", struct.pack("<f", v))[0]
            if final[name] != v:
                raise ExperimentError(f"parameter {name} reads back {final[name]}, expected {v}")
        write_fc_params(os.path.join(out_dir, f"{ctrl}.params"), final)
        for line in notes:                  # the ground station's verdict, in the log
            client.note(line.strip())
        log(f"gcs: {ctrl}: {len(values)} parameters set and read back; uploading "
            f"{len(items)} mission items")
        phases.done("parameters")
        t_up = time.monotonic()
        client.upload_mission(items)
        log(f"gcs: {ctrl}: mission accepted in {time.monotonic() - t_up:.1f} s; MISSION mode, arming")
        client.set_mode(MISSION)
        if getattr(exp.sitl, "sensors", None) is not None and not arm_for:
            _wait_for_hold(client, ctrl, alive)
        arm_when_ready(client, arm_for, alive)
        phases.done("mission upload")
        t_fly = time.monotonic()
        last_t, next_report = -1.0, 0.1 * duration
        eta_said = False
        while True:
            m = client.recv(["DEBUG_FLOAT_ARRAY"], timeout=10.0, cond=lambda m: m.name == "CTRL",
                            linger=0.02)
            if m is None:
                alive()
                raise ExperimentError(f"{ctrl}: telemetry stopped at mission time {last_t:.2f} s")
            last_t = m.data[0]
            w = time.monotonic() - t_fly
            rtf = last_t / max(w, 1e-9)
            if not eta_said and w >= ETA_AFTER and last_t > 0 and last_t < 0.5 * duration:
                eta_said = True         # how long it will take, early (a busy machine is slower)
                left = (duration - last_t) / rtf
                log(f"gcs: {ctrl}: flying at {rtf:.1f}x real time: this run ends in about {_span(left)}"
                    + (f", the experiment in about {_span(left + runs_after * (duration / rtf + RUN_OVERHEAD))}"
                       if runs_after else ""))
            if last_t >= next_report - 1e-6:
                log(f"gcs: {ctrl}: t = {last_t:6.1f} / {duration:g} s  ({rtf:.2f}x real time, "
                    f"about {_span(max(0.0, duration - last_t) / max(rtf, 1e-9))} left)")
                next_report += 0.1 * duration
            if last_t >= duration - 1e-6:
                break
        fly_wall = time.monotonic() - t_fly
        phases.done("flight")
        try:
            client.arm(False, force=True)
        except GcsError as e:
            log(f"gcs: {ctrl}: disarm: {e}")
    finally:
        codes = pair.stop()
        client.close()
    phases.done("stop")
    wall = time.monotonic() - wall0
    scores = analyze(load_tlog(tlog), duration)
    phases.done("log analysis")
    flight = {"wall_seconds": wall, "flight_wall_seconds": fly_wall, "simulated_seconds": duration,
              "real_time_factor": duration / fly_wall, "exit_codes": codes, "tlog": os.path.basename(tlog),
              "truth": os.path.basename(truth), "messages_received": client.received}
    log(f"gcs: {ctrl}: done in {wall:.1f} s wall ({flight['real_time_factor']:.2f}x real time in flight); "
        f"log {tlog}")
    return RunResult(scores, flight)
