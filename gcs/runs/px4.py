"""PX4's own multicopter controller flies the experiment's reference in our simulator (gcs
experiment --px4 CMD): `sitl --px4` with the experiment's vehicle, sensors and gusts, PX4 SITL
(gcs.link.px4_sitl) its autopilot, this ground station on PX4's QGroundControl link.

PX4 flies the reference in offboard mode, as a companion computer hands PX4 a trajectory:
SET_POSITION_TARGET_LOCAL_NED with the reference's position, velocity and acceleration (and
yaw) at each of PX4's LOCAL_POSITION_NED samples (50 Hz of its clock), for the sample's time
one period ahead. So PX4 tracks the same time-parametrised reference as the five laws, with its
own cascade (position P + velocity PID + acceleration feed-forward, attitude P, rate PID) and its
own estimator (EKF2) on the same sensors. A waypoint mission would not: PX4's mission follower
flies its own speed and jerk-limited profile between waypoints, and a score against the time
reference would measure that schedule, not the tracking.

The sequence: PX4 started with its height on the barometer alone (EKF2_HGT_REF 0, EKF2_GPS_CTRL
5: no GPS altitude; set at boot, EKF2 reads them when it starts; ours flies the barometer's
height alone too, and the simulated GPS's wanders by metres); its heartbeat; its GPS delay and barometer noise set to what our
estimator assumes (EKF2_GPS_DELAY 110 ms, EKF2_BARO_NOISE 0.5 m); its parameters read back and written to PX4.params; its local origin read (GPS_GLOBAL_ORIGIN); the reference's first point
streamed, OFFBOARD selected, armed once PX4's pre-flight checks pass (mission time 0: the first
armed step of the truth log); the reference streamed until the mission time reaches the
duration; disarmed. The log is read in the simulator's frame (gcs.analysis.tlog, frame=) and
scored on the truth log like every flight on sensors."""
from __future__ import annotations

import math
import os
import time

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from fc.common.geo import global_to_ned
from gcs.analysis.results import RunResult
from gcs.analysis.tlog import analyze, load_tlog
from gcs.errors import ExperimentError
from gcs.link.client import REAL32, Client, GcsError
from gcs.link.launcher import LaunchError
from gcs.link.params_file import write
from gcs.link.px4_sitl import Px4InOurSim
from sitl.sensors import HOME
from sitl.truthlog import load as load_truth

NAME = "PX4"                # the run's name beside the laws
RATE_HZ = 50.0              # PX4's LOCAL_POSITION_NED, ATTITUDE(_TARGET), POSITION_TARGET_LOCAL_NED
LEAD = 1.0 / RATE_HZ        # s: each setpoint is the reference one sample ahead
BASE_MS = 1000.0            # the interface's clock starts at 1 s (fc.common.tcp_server BASE_US)
OFFBOARD = 6                # PX4_CUSTOM_MAIN_MODE_OFFBOARD
# the barometer as the height reference and GPS height not fused, as our estimator flies
# (EST_GPS_HGT 0): EKF2_GPS_CTRL 5 = latitude / longitude and 3D velocity (PX4's default 7 adds
# the GPS altitude, whose metres of wander would follow)
SET_PARAMS = {"EKF2_HGT_REF": 0, "EKF2_GPS_CTRL": 5}
# and, over MAVLink once it runs (PX4's SITL start-up sets the delay after the environment's
# values), what our estimator is told of the sensors: the receiver's latency (EST_GPS_DELAY 110 ms,
# PX4's own default; its SITL airframes set 10 ms, for Gazebo's receiver) and the barometer's
# error (EST_BARO_NOISE 0.5 m; PX4's default 3.5 m leaves its height to the accelerometer and GPS
# velocity, and it wandered by 1 m after the gusts)
LIVE_PARAMS = {"EKF2_GPS_DELAY": 110.0, "EKF2_BARO_NOISE": 0.5}
TYPE_MASK = 2048            # position, velocity, acceleration, yaw used; yaw rate ignored
READY_S = 180.0             # wall s for PX4 to boot, fix, pass its checks and arm


def local_frame(origin_lat, origin_lon, ground_d):
    """PX4's local origin in the simulator's NED frame: (n, e, d) of GPS_GLOBAL_ORIGIN from the
    simulator's home horizontally; vertically the height PX4 estimated on the ground (its local
    z there, its height reference the barometer)."""
    n, e, _ = global_to_ned(origin_lat, origin_lon, HOME[2], HOME)
    return (n, e, -ground_d)


def setpoint(traj, t, origin):
    """The reference at mission time t in PX4's local NED frame: (x, y, z, vx, vy, vz, ax, ay, az,
    yaw). The world frame is x north, y west, z up."""
    p, v, a, yaw = traj.eval(np.array([t]))
    on, oe, od = origin
    return (p[0, 0] - on, -p[1, 0] - oe, -p[2, 0] - od, v[0, 0], -v[1, 0], -v[2, 0],
            a[0, 0], -a[1, 0], -a[2, 0], -yaw[0])


class _Flight:
    """The ground station's side of one PX4 flight: a loop on PX4's messages that streams the
    setpoints and steps through origin -> offboard -> armed -> flying -> done."""

    def __init__(self, client, traj, duration, log, alive, sysid):
        self.c, self.traj, self.T, self.log, self.alive = client, traj, duration, log, alive
        self.sysid = sysid
        self.origin = self.ground = None
        self.tb = None              # PX4's clock, ms (the last LOCAL_POSITION_NED)
        self.t_arm = None
        self.state = "origin"
        self.next_cmd = 0.0
        self.refusals = []

    def send_sp(self):
        t = 0.0 if self.t_arm is None else (self.tb - self.t_arm) / 1e3 + LEAD
        x, y, z, vx, vy, vz, ax, ay, az, yaw = setpoint(self.traj, min(max(t, 0.0), self.T), self.origin)
        self.c.conn.mav.set_position_target_local_ned_send(int(self.tb), self.sysid, 1, mavlink.MAV_FRAME_LOCAL_NED,
                                                           TYPE_MASK, x, y, z, vx, vy, vz, ax, ay, az, yaw, 0.0)

    def command(self, cmd, *p):
        p = list(p) + [0.0] * (7 - len(p))
        self.c.conn.mav.command_long_send(self.sysid, 1, cmd, 0, *p)

    def step_state(self, now):
        if now < self.next_cmd:
            return
        self.next_cmd = now + 0.5
        if self.state == "origin":
            self.command(mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN)
        elif self.state == "offboard":
            self.command(mavlink.MAV_CMD_DO_SET_MODE, mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, OFFBOARD, 0)
        elif self.state == "arm":
            self.next_cmd = now + 1.0
            self.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)

    def on_ack(self, m):
        ok = m.result == mavlink.MAV_RESULT_ACCEPTED
        if self.state == "offboard" and m.command == mavlink.MAV_CMD_DO_SET_MODE and ok:
            self.state = "arm"
            self.next_cmd = 0.0
        elif self.state == "arm" and m.command == mavlink.MAV_CMD_COMPONENT_ARM_DISARM:
            if ok:
                self.t_arm, self.state = self.tb, "flying"
                self.log(f"gcs: {NAME}: armed at {self.tb / 1e3 - BASE_MS / 1e3:.2f} s of simulation "
                         "(OFFBOARD); flying the reference")
            elif self.c.texts and (not self.refusals or self.refusals[-1] != self.c.texts[-1]):
                self.refusals.append(self.c.texts[-1])

    def run(self, progress):
        want = ["LOCAL_POSITION_NED", "COMMAND_ACK", "GPS_GLOBAL_ORIGIN"]
        t_end = time.monotonic() + READY_S
        ground = []
        while self.state != "done":
            now = time.monotonic()
            if self.state != "flying" and now > t_end:
                why = f"; PX4 said: {' / '.join(self.refusals[-3:])}" if self.refusals else ""
                raise ExperimentError(f"{NAME}: not armed in OFFBOARD within {READY_S:g} s (state {self.state}){why}")
            self.step_state(now)
            m = self.c.recv(want, timeout=2.0)
            if m is None:
                self.alive()
                if self.state == "flying":
                    raise ExperimentError(f"{NAME}: telemetry stopped at mission time "
                                          f"{(self.tb - self.t_arm) / 1e3:.2f} s")
                continue
            k = m.get_type()
            if k == "GPS_GLOBAL_ORIGIN" and self.state == "origin" and ground:
                self.ground = float(np.median(ground[-25:]))
                self.origin = local_frame(m.latitude * 1e-7, m.longitude * 1e-7, self.ground)
                self.state = "offboard"
                self.log(f"gcs: {NAME}: local origin {self.origin[0]:+.2f} m N, {self.origin[1]:+.2f} m E of "
                         f"home; streaming the reference, OFFBOARD, arming once PX4's checks pass")
            elif k == "COMMAND_ACK":
                self.on_ack(m)
            elif k == "LOCAL_POSITION_NED":
                self.tb = m.time_boot_ms
                if self.origin is None:
                    ground.append(m.z)
                    continue
                self.send_sp()
                if self.t_arm is not None:
                    tm = (self.tb - self.t_arm) / 1e3
                    progress(tm)
                    if tm >= self.T:
                        self.state = "done"


def load_log(exp, out_dir: str, flight: dict) -> dict:
    """A PX4 run's log in the simulator's frame on the mission clock, its reference the
    experiment's (what the ground station streamed; PX4's POSITION_TARGET_LOCAL_NED is NaN until
    its position controller runs, on the ground after arming)."""
    log = dict(load_tlog(os.path.join(out_dir, flight["tlog"]), flight["frame"]))
    p, _, _, _ = exp.trajectory_obj.eval(log["pos_t"])
    log["ref"] = p.T.copy()
    return log


def fly_px4(exp, out_dir: str, duration: float, seed: int, command: str, speed: float = 4.0,
            log=print, phases=None) -> RunResult:
    """PX4 SITL flies exp's reference in our simulator: the run's RunResult (scores on truth)."""
    tlog = os.path.join(out_dir, f"{NAME}.tlog")
    truth = os.path.join(out_dir, f"{NAME}.truth.npy")
    win = exp.wind_window_arg
    try:
        sim = Px4InOurSim(command, exp.sitl_path, workdir=os.path.join(out_dir, f"{NAME}.work"), seed=seed,
                          truth=truth, speed=speed, sitl_args=("--wind-window", *win) if win else (),
                          sitl_out=os.path.join(out_dir, f"{NAME}.sitl.log"),
                          px4_out=os.path.join(out_dir, f"{NAME}.px4.log"), log=log, params=SET_PARAMS)
    except LaunchError as e:
        raise ExperimentError(str(e)) from None
    os.makedirs(sim.workdir, exist_ok=True)
    client = Client(sim.gcs_url, tlog=tlog, log=log)
    log(f"gcs: {NAME}: PX4 SITL (instance {sim.instance}) in sitl --px4 {sim.sim_port}, "
        f"{speed:g}x real time; its output in {sim.outs['px4']}")
    wall0 = time.monotonic()

    def alive():
        try:
            sim.alive()
        except LaunchError as e:
            raise ExperimentError(f"{NAME}: {e}") from None
    sim.start()
    try:
        try:
            hb = client.wait_heartbeat(timeout=60.0, alive=alive)
            if hb.autopilot != mavlink.MAV_AUTOPILOT_PX4:
                raise ExperimentError(f"{NAME}: the autopilot on {sim.gcs_url} is not PX4 (autopilot {hb.autopilot})")
            client.capabilities()
            for name, v in LIVE_PARAMS.items():
                client.set_param(name, v, ptype=REAL32)
            for msg in (mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED, mavlink.MAVLINK_MSG_ID_ATTITUDE,
                        mavlink.MAVLINK_MSG_ID_ATTITUDE_TARGET, mavlink.MAVLINK_MSG_ID_POSITION_TARGET_LOCAL_NED):
                client.command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, msg, 1e6 / RATE_HZ, check=False)
            params = client.fetch_params(timeout=60.0)
            write(os.path.join(out_dir, f"{NAME}.params"), params, client.param_types, "qgc", hb.get_srcSystem(), 1)
            for name, v in SET_PARAMS.items():
                if params.get(name) != v:
                    raise ExperimentError(f"{NAME}: parameter {name} reads {params.get(name)}, set {v} at boot")
            log(f"gcs: {NAME}: {len(params)} parameters read ({NAME}.params); "
                + ", ".join(f"{k} = {v:g}" for k, v in {**SET_PARAMS, **LIVE_PARAMS}.items()))
            if phases:
                phases.done(f"{NAME}: boot and parameters")
            t_fly = time.monotonic()
            said = {"next": 0.0}

            def progress(tm):
                if tm >= said["next"] - 1e-6:
                    if "t0" not in said:        # the mission's start: the rate from here
                        said["t0"], said["m0"] = time.monotonic(), tm
                    w = time.monotonic() - said["t0"]
                    rtf = (tm - said["m0"]) / w if w > 0 else 0.0
                    left = f", about {(duration - tm) / rtf:.0f} s left" if rtf > 0 else ""
                    log(f"gcs: {NAME}: t = {tm:6.1f} / {duration:g} s  ({rtf:.2f}x real time{left})")
                    said["next"] += 0.1 * duration
            f = _Flight(client, exp.trajectory_obj, duration, log, alive, hb.get_srcSystem())
            f.run(progress)
            fly_wall = time.monotonic() - said.get("t0", t_fly)      # from the mission's start
            if phases:
                phases.done("flight")
            client.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 21196, check=False)
        except GcsError as e:
            raise ExperimentError(f"{NAME}: {e}") from None
    finally:
        codes = sim.stop()
        client.close()
    d = load_truth(truth, mmap=True)
    armed = np.flatnonzero(d["armed"] > 0)
    if not len(armed):
        raise ExperimentError(f"{NAME}: the truth log shows no armed step")
    t0_ms = float(d["t"][armed[0]]) * 1e3 + BASE_MS       # mission time 0 on PX4's clock
    frame = {"t0_ms": t0_ms, "origin_ned": list(f.origin), "ground_estimate_m": f.ground,
             "offboard_arm_ms_error": float(f.t_arm - t0_ms)}
    wall = time.monotonic() - wall0
    flight = {"wall_seconds": wall, "flight_wall_seconds": fly_wall, "simulated_seconds": duration,
              "real_time_factor": duration / fly_wall, "exit_codes": codes, "tlog": os.path.basename(tlog),
              "truth": os.path.basename(truth), "messages_received": client.received, "autopilot": "PX4 SITL",
              "frame": frame, "params": f"{NAME}.params", "set_params": {**SET_PARAMS, **LIVE_PARAMS}, "speed": speed,
              "refusals_before_arming": f.refusals}
    scores = analyze(load_log(exp, out_dir, flight), duration)
    log(f"gcs: {NAME}: done in {wall:.1f} s wall ({flight['real_time_factor']:.2f}x real time in flight); "
        f"log {tlog}")
    if math.isfinite(frame["offboard_arm_ms_error"]) and abs(frame["offboard_arm_ms_error"]) > 100:
        log(f"gcs: {NAME}: note: the reference's clock started {frame['offboard_arm_ms_error']:.0f} ms "
            "after PX4's arming step")
    return RunResult(scores, flight)
