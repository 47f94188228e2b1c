"""Our FC in a simulator that is not ours: jMAVSim (PX4's Java simulator, started by a command
the user gives: `CMD PORT RATE_HZ -f SPEED`, its TCP server on PORT) and `fcu --hil tcp:` its
autopilot, with the FC's airframe for jMAVSim's quadrotor (configs/airframes/jmavsim.params).

The interface of gcs.link.launcher.Pair that a run uses (start, alive, stop, gcs_port, gcs_peer):
`gcs experiment --jmavsim CMD` flies each controller in a fresh jMAVSim (its world is not reset
on a new connection). jMAVSim writes no truth log: the run is scored on the FC's telemetry."""
from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time

from fc.common.files import configs_dir, open_output
from gcs.link.launcher import LaunchError, _tail, die_with_parent, env, free_udp_port
from gcs.link.params_file import read

AIRFRAME = os.path.join(configs_dir(), "airframes", "jmavsim.params")
RATE_HZ = 250               # its IMU's rate: the FC's, as on our Iris with sensors


def free_tcp_port() -> int:
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    p = s.getsockname()[1]
    s.close()
    return p


def airframe(path: str = AIRFRAME) -> dict:
    """The FC's parameters for jMAVSim's quadrotor (a QGC parameter file)."""
    try:
        return read(path)
    except (OSError, ValueError) as e:
        raise LaunchError(f"{path}: {e}") from None


class JmavsimPair:
    """jMAVSim on a free TCP port at `speed` x real time (lockstep), and fcu its autopilot with
    the airframe's parameters and `params` on its command line; the GCS link as Pair's."""

    def __init__(self, command, speed=4.0, params=None, fc_out=None, sim_out=None, log=print):
        if not (os.path.isfile(command) and os.access(command, os.X_OK)):
            raise LaunchError(f"jMAVSim: {command} is not an executable file (the command that starts "
                              "jMAVSim: CMD PORT RATE -f SPEED)")
        self.port = free_tcp_port()
        self.gcs_port = free_udp_port()
        self.gcs_peer = ("127.0.0.1", free_udp_port())
        self.sim_cmd = [os.path.abspath(command), str(self.port), str(RATE_HZ), "-f", f"{speed:g}"]
        self.fc_cmd = [sys.executable, "-m", "fc", "--hil", f"tcp:127.0.0.1:{self.port}", "--gcs",
                       f"udpout:127.0.0.1:{self.gcs_port}", "--gcs-from-port", str(self.gcs_peer[1]), "--no-storage"]
        for k, v in {**airframe(), **(params or {})}.items():
            self.fc_cmd += ["--param", f"{k}={v}"]
        self.outs = {"fc": fc_out, "jmavsim": sim_out}
        self.files, self.paths = {}, {}
        self.fc = self.sim = None
        self.log = log

    def _out(self, name):
        path = self.outs[name]
        if path is None:
            return {"stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL}
        self.files[name] = open_output(path, f"{name} log", "w")
        self.paths[name] = path
        return {"stdout": self.files[name], "stderr": subprocess.STDOUT}

    def start(self, timeout: float = 60.0):
        """jMAVSim, until its TCP server accepts (the probe closed: it waits for the next), then fcu."""
        self.sim = subprocess.Popen(self.sim_cmd, preexec_fn=die_with_parent, start_new_session=True,
                                    **self._out("jmavsim"))
        end = time.monotonic() + timeout
        while True:
            try:
                socket.create_connection(("127.0.0.1", self.port), timeout=0.5).close()
                break
            except OSError:
                self.alive()
                if time.monotonic() > end:
                    self.stop()
                    raise LaunchError(f"jMAVSim did not open TCP port {self.port} within {timeout:g} s")
                time.sleep(0.3)
        self.fc = subprocess.Popen(self.fc_cmd, env=env(), preexec_fn=die_with_parent, **self._out("fc"))
        return self

    def procs(self):
        return [(n, p) for n, p in (("jmavsim", self.sim), ("fc", self.fc)) if p is not None]

    def alive(self):
        for name, p in self.procs():
            if p.poll() is not None:
                f = self.files.get(name)
                if f is not None:
                    f.flush()
                raise LaunchError(f"{'fcu' if name == 'fc' else 'jMAVSim'} exited with code {p.returncode}:\n"
                                  + (_tail(self.paths[name]) if f else ""))

    def stop(self, timeout: float = 10.0) -> dict:
        """SIGINT to the FC, SIGTERM to jMAVSim's process group; wait; kill what does not stop."""
        if self.fc is not None and self.fc.poll() is None:
            self.fc.send_signal(signal.SIGINT)
        if self.sim is not None and self.sim.poll() is None:
            try:
                os.killpg(self.sim.pid, signal.SIGTERM)
            except ProcessLookupError:
                pass
        codes = {}
        for name, p in self.procs():
            try:
                codes[name] = p.wait(timeout)
            except subprocess.TimeoutExpired:
                self.log(f"gcs: {name} did not stop within {timeout:g} s; killing it")
                p.kill()
                codes[name] = p.wait()
        for f in self.files.values():
            f.close()
        return codes
