"""An external autopilot in our simulator: PX4 SITL (a build of PX4 for its `px4_sitl_default`
target, airframe 10016 `none_iris`, started by a command the user gives) connected to `sitl --px4`.

PX4 instance i uses TCP 4560 + i for its simulator, listens for a ground station on UDP 18570 + i
(its QGroundControl link) and for an offboard API (MAVSDK) on UDP 14580 + i (it sends that link to
14540 + i, or to 14549 for every instance above 9: so a client here connects to it, udpout). An instance is
chosen whose ports are free now and that no other caller on this machine claimed (the claims of
gcs.link.launcher), so that several runs can fly at once. PX4 runs in its own process group and is
stopped with SIGTERM to it; the simulator with SIGINT, as the launcher stops it."""
from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import tempfile
import time

from fc.common.files import open_output
from gcs.link.launcher import LaunchError, _claim, _prune_claims, _tail, die_with_parent, die_with_parent_killed, env

FIRST_INSTANCE = 11         # 0..10 left to a user's own PX4 instances


def _free(kind, port) -> bool:
    s = socket.socket(socket.AF_INET, kind)
    try:
        s.bind(("127.0.0.1", port))
        return True
    except OSError:
        return False
    finally:
        s.close()


def claim_instance() -> int:
    """A PX4 instance number whose ports are free on loopback and claimed for this process."""
    _prune_claims()
    for i in range(FIRST_INSTANCE, 200):
        if _free(socket.SOCK_STREAM, 4560 + i) and all(_free(socket.SOCK_DGRAM, p) for p in
                                                       (18570 + i, 14580 + i, 14280 + i, 13030 + i)) and _claim(4560 + i):
            return i
    raise LaunchError("no PX4 instance with free ports (simulator 4560 + i, ground station 18570 + i)")


class Px4InOurSim:
    """`sitl --px4 4560+i` with a config, and PX4 SITL started by `command` (a program or script:
    PX4's own `px4` launcher for airframe 10016, taking a working folder as its argument) as
    instance i. speed: PX4_SIM_SPEED_FACTOR, and the simulator paced at that real-time factor
    (None: neither paced, as fast as PX4 answers). params: PX4 parameters set at its boot, before its
    modules start (PX4's rcS sets each PX4_PARAM_<NAME> of its environment). simulator_cmd: another
    simulator of PX4's interface instead of ours (a command list; "{port}" in it is replaced by
    the simulator's port), e.g. jMAVSim's, for a comparison. gcs_url: the ground station's link (udpout to
    PX4's QGC port); mavsdk_url: MAVSDK's to PX4's offboard API port."""

    def __init__(self, command, sitl_config, workdir=None, seed=None, truth=None, speed=None,
                 sitl_args=(), sitl_out=None, px4_out=None, link_timeout=30.0, log=print, params=None,
                 simulator_cmd=None):
        if not (os.path.isfile(command) and os.access(command, os.X_OK)):
            raise LaunchError(f"PX4 SITL: {command} is not an executable file (the command that starts "
                              "PX4 SITL for airframe 10016, e.g. a PX4 build's launcher)")
        self.command, self.log = os.path.abspath(command), log
        self.instance = i = claim_instance()
        self.sim_port, self.gcs_port, self.api_port = 4560 + i, 18570 + i, 14580 + i
        self.gcs_url = f"udpout:127.0.0.1:{self.gcs_port}"
        self.mavsdk_url = f"udpout://127.0.0.1:{self.api_port}"
        self.workdir = os.path.abspath(workdir or tempfile.mkdtemp(prefix="px4-sitl-"))
        self.sysid = 1 + i          # PX4 SITL's MAV_SYS_ID: 1 + instance
        self.sitl_cmd = [sys.executable, "-m", "sitl", "--px4", str(self.sim_port), "--config", str(sitl_config),
                         "--link-timeout", str(link_timeout)]
        for flag, v in (("--seed", seed), ("--truth", truth)):
            if v is not None:
                self.sitl_cmd += [flag, str(v)]
        if speed:
            self.sitl_cmd += ["--realtime", "--speed", str(speed)]
        self.sitl_cmd += [str(a) for a in sitl_args]
        if simulator_cmd is not None:
            self.sitl_cmd = [str(a).replace("{port}", str(self.sim_port)) for a in simulator_cmd]
        self.px4_env = dict(os.environ, PX4_INSTANCE=str(i))
        if speed:
            self.px4_env["PX4_SIM_SPEED_FACTOR"] = str(speed)
        for name, v in (params or {}).items():
            self.px4_env[f"PX4_PARAM_{name}"] = str(v)
        self.outs = {"sitl": sitl_out, "px4": px4_out}
        self.files, self.sitl, self.px4 = {}, None, None

    def _out(self, name):
        path = self.outs[name]
        if path is None:
            return {"stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL}
        self.files[name] = open_output(path, f"{name} log", "w")
        return {"stdout": self.files[name], "stderr": subprocess.STDOUT}

    def start(self):
        self.sitl = subprocess.Popen(self.sitl_cmd, env=env(), preexec_fn=die_with_parent, **self._out("sitl"))
        # its own process group (stop() signals all of it), and SIGKILL from the kernel when this
        # process dies, however it dies (a kill -9 of gcs experiment must not leave PX4 flying; its
        # SIGTERM shutdown waits for simulated time, which stops with its simulator)
        self.px4 = subprocess.Popen([self.command, self.workdir], env=self.px4_env, start_new_session=True,
                                    preexec_fn=die_with_parent_killed,
                                    cwd=self.workdir if os.path.isdir(self.workdir) else None, **self._out("px4"))
        return self

    def wait_running(self, timeout: float = 120.0):
        """Until PX4 answers the simulator in lockstep (the simulator's log says so; its modules
        and MAVLink links have started by then). Needs sitl_out."""
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            self.alive()
            try:
                with open(self.outs["sitl"]) as f:
                    if "lockstep running" in f.read():
                        return self
            except (OSError, TypeError):
                pass
            time.sleep(0.2)
        raise LaunchError(f"PX4 did not answer the simulator within {timeout:g} s")

    def alive(self):
        """Raise LaunchError, with the end of its output, if a process has ended."""
        for name, p in (("sitl", self.sitl), ("PX4", self.px4)):
            if p is not None and p.poll() is not None:
                f = self.files.get(name.lower())
                if f is not None:
                    f.flush()
                raise LaunchError(f"{name} exited with code {p.returncode}:\n"
                                  + (_tail(self.outs[name.lower()]) if f else ""))

    def stop(self, timeout: float = 15.0) -> dict:
        """SIGTERM to PX4's process group, SIGINT to the simulator; wait; kill what does not stop."""
        if self.px4 is not None and self.px4.poll() is None:
            try:
                os.killpg(self.px4.pid, signal.SIGTERM)
            except ProcessLookupError:
                pass
        if self.sitl is not None and self.sitl.poll() is None:
            self.sitl.send_signal(signal.SIGINT)
        codes = {}
        for name, p in (("px4", self.px4), ("sitl", self.sitl)):
            if p is None:
                continue
            try:
                codes[name] = p.wait(timeout)
            except subprocess.TimeoutExpired:
                self.log(f"gcs: {name} did not stop within {timeout:g} s; killing it")
                try:
                    os.killpg(p.pid, signal.SIGKILL) if name == "px4" else p.kill()
                except ProcessLookupError:
                    pass
                codes[name] = p.wait()
        for f in self.files.values():
            f.close()
        return codes

    def __enter__(self):
        return self.start()

    def __exit__(self, *exc):
        self.stop()
