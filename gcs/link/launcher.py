"""Starting and stopping a `sitl` + `fc` pair as two processes, for every caller: `gcs experiment`,
`gcs launch`, `gcs bench` and the tests. Ports are free UDP ports unless given; the processes
run this checkout's code (its root first on PYTHONPATH), unbuffered; they stop with SIGINT
(the simulator first), and are killed if they do not stop within the timeout."""
from __future__ import annotations

import ctypes
import os
import random
import signal
import socket
import stat
import subprocess
import sys
import tempfile
import time

from fc.common.files import open_output
from gcs.errors import ExperimentError

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


class LaunchError(ExperimentError):
    """A process could not be started or stopped as asked (exit status 1, said in one line)."""


def env() -> dict:
    e = dict(os.environ, PYTHONUNBUFFERED="1")
    e["PYTHONPATH"] = ROOT + (os.pathsep + e["PYTHONPATH"] if e.get("PYTHONPATH") else "")
    return e


COMMAND = {"fc": "fcu", "sitl": "sitl"}     # the processes by the names of their commands
_GIVEN = set()      # ports this process has handed out: never twice (two pairs started together)
PORT_DIR = os.path.join(tempfile.gettempdir(), f"quad-smc-sitl-ports-{getattr(os, 'getuid', lambda: 0)()}")
PORT_HOLD = 60.0    # s a claimed port stays another process's
PORT_TRIES = 4000   # ports probed before a search gives up (every one bound or claimed)


def free_udp_port() -> int:
    """A UDP port free now on loopback, handed out once: never twice by this process, and not
    one another process on this machine took through this function in the last PORT_HOLD
    seconds (the kernel may offer a closed probe's port again, to this process or another,
    before the process it was meant for has bound it: two pairs started together, or the test
    suite's parallel workers, would collide). The claims are files in PORT_DIR, this user's
    private folder (claim_dir). Where the kernel's automatic (ephemeral) range is known, the
    port is drawn below it, so that no client's automatic port (pymavlink's, MAVSDK's,
    MAVProxy's udpout) can take it between the probe and the bind; elsewhere it is the kernel's
    pick. After PORT_TRIES ports that were bound or claimed it gives up (LaunchError)."""
    if not _GIVEN:
        _prune_claims()
    for _ in range(PORT_TRIES):
        port = _probe_port()
        if port is None or port in _GIVEN:
            continue
        _GIVEN.add(port)
        if _claim(port):
            return port
    raise LaunchError(f"no free UDP port on loopback after {PORT_TRIES} tries: each was bound or claimed by "
                      f"another process in {PORT_DIR} (claims older than {PORT_HOLD:g} s are void)")


_DIR = {}           # PORT_DIR -> the open descriptor of that folder, checked once


def claim_dir():
    """The descriptor of PORT_DIR, made as this user's, mode 0700, if it is not there (one of
    this user's that others may read is made 0700); refused (LaunchError) if it is a symbolic
    link, not a folder, or another user's, so that no one else can redirect the claims (and
    their pruning) into a folder of theirs. None where no folder can be made (a read-only temp):
    the probe alone."""
    path = PORT_DIR
    if path in _DIR:
        return _DIR[path]
    try:
        os.mkdir(path, 0o700)
    except FileExistsError:
        pass
    except OSError:
        return None
    try:
        fd = os.open(path, os.O_RDONLY | os.O_DIRECTORY | os.O_NOFOLLOW)
    except OSError as e:
        raise LaunchError(f"the port-claim folder {path} is a symbolic link or not a folder ({e.strerror}): "
                          "refused; remove it, or set TMPDIR to a folder of your own") from None
    st = os.fstat(fd)
    if st.st_uid != os.getuid():
        os.close(fd)
        raise LaunchError(f"the port-claim folder {path} belongs to another user (uid {st.st_uid}; this user is "
                          f"uid {os.getuid()}): refused; remove it, or set TMPDIR to a folder of your own")
    if st.st_mode & 0o077:          # ours, but open to others (made so by an earlier version): made private
        os.fchmod(fd, 0o700)
    _DIR[path] = fd
    return fd


def _ephemeral_floor():
    try:
        with open("/proc/sys/net/ipv4/ip_local_port_range") as f:
            return int(f.read().split()[0])
    except (OSError, ValueError, IndexError):
        return None


FIXED_LOW = 20000               # below this: the services' and MAVLink's well-known ports (14550, ...)
_FLOOR = _ephemeral_floor()


def _probe_port():
    """A UDP port that binds on loopback now (None: that one did not)."""
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        if _FLOOR is not None and _FLOOR - FIXED_LOW > 1000:
            s.bind(("127.0.0.1", random.randrange(FIXED_LOW, _FLOOR)))
        else:
            s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]
    except OSError:
        return None
    finally:
        s.close()


def _prune_claims():
    """Claims older than PORT_HOLD removed (once per process), so that PORT_DIR stays small: only
    the regular files named by a port number, inside the checked folder."""
    d = claim_dir()
    if d is None:
        return
    now = time.time()
    try:
        names = os.listdir(d)
    except OSError:
        return
    for name in names:
        if not name.isdigit():
            continue
        try:
            st = os.stat(name, dir_fd=d, follow_symlinks=False)
            if stat.S_ISREG(st.st_mode) and now - st.st_mtime > PORT_HOLD:
                os.unlink(name, dir_fd=d)
        except OSError:
            pass


def _claim(port: int) -> bool:
    d = claim_dir()
    if d is None:
        return True                     # no claims possible here (read-only tmp): the probe alone
    name = str(int(port))
    for _ in range(2):
        try:
            fd = os.open(name, os.O_CREAT | os.O_EXCL | os.O_WRONLY | os.O_NOFOLLOW, 0o600, dir_fd=d)
        except FileExistsError:
            try:
                st = os.stat(name, dir_fd=d, follow_symlinks=False)
                if not stat.S_ISREG(st.st_mode) or time.time() - st.st_mtime < PORT_HOLD:
                    return False
                os.unlink(name, dir_fd=d)        # an old claim: its port was bound long ago, or never
            except OSError:
                return False
            continue
        except OSError:
            return True                 # no claims possible here (a full or read-only folder): the probe alone
        os.write(fd, str(os.getpid()).encode())
        os.close(fd)
        return True
    return False


def _tail(path, n=8):
    try:
        with open(path) as f:
            return "".join(f.readlines()[-n:])
    except OSError:
        return ""


def die_with_parent(sig=signal.SIGTERM):
    """In a child, before exec: the kernel sends it sig (SIGTERM) when the process that started
    it dies (Linux PR_SET_PDEATHSIG), so that a `kill -9` of `gcs experiment` does not leave `fc`
    and `sitl` running (and a truth log growing). Elsewhere: nothing (the children stop on a lost
    link). `die_with_parent_killed` is the same with SIGKILL, for a child whose own SIGTERM
    shutdown can hang (PX4 in lockstep waits for simulated time that no longer passes)."""
    if sys.platform.startswith("linux"):
        try:
            ctypes.CDLL(None, use_errno=True).prctl(1, sig, 0, 0, 0)   # PR_SET_PDEATHSIG
        except (OSError, AttributeError):
            pass


def die_with_parent_killed():
    die_with_parent(signal.SIGKILL)


class Pair:
    """fc and sitl on one HIL link; the FC's GCS link goes to `gcs` (default
    udpout:127.0.0.1:<gcs_port>). storage: None (--no-storage), a path (--storage), or
    "default" (the FC's own default file). fc_out / sitl_out: None (inherit), "devnull",
    "pipe" (text), or a file path (written, and quoted when a process dies). transport "tcp":
    the HIL link as PX4's simulator interface has it (sitl --px4, fcu --hil tcp:...)."""

    def __init__(self, gcs_port=None, hil_port=None, gcs=None, storage=None, sitl_config=None,
                 seed=None, truth=None, link_timeout=None, realtime=False, speed=1.0, sitl_args=(),
                 fc_out="devnull", sitl_out="devnull", log=print, signing_key=None, transport="udp"):
        taken = {p for p in (gcs_port, hil_port) if p is not None}

        def fresh():
            p = next(p for p in iter(free_udp_port, None) if p not in taken)
            taken.add(p)
            return p
        if gcs_port is None and gcs is None:
            gcs_port = fresh()
        if hil_port is None:
            hil_port = fresh()
        self.gcs_port, self.hil_port = gcs_port, hil_port
        # each link a bound pair from the first datagram: the simulator sends from a port the FC
        # is told (--hil-peer), and the FC sends its GCS link from a port the ground station is
        # told (gcs_peer), so that no other local process is heard on either, even at the start
        self.sitl_port = fresh()
        self.gcs = gcs or f"udpout:127.0.0.1:{gcs_port}"
        if transport == "tcp":      # PX4's simulator interface: the simulator the TCP server, the FC its client
            self.fc_cmd = [sys.executable, "-m", "fc", "--hil", f"tcp:127.0.0.1:{hil_port}", "--gcs", self.gcs]
        else:
            self.fc_cmd = [sys.executable, "-m", "fc", "--hil", f"udpin:127.0.0.1:{hil_port}", "--gcs", self.gcs,
                           "--hil-peer", f"127.0.0.1:{self.sitl_port}"]
        self.gcs_peer = None
        if gcs is None:
            self.gcs_peer = ("127.0.0.1", fresh())
            self.fc_cmd += ["--gcs-from-port", str(self.gcs_peer[1])]
        if signing_key:
            self.fc_cmd += ["--signing-key", signing_key]
        if storage is None:
            self.fc_cmd.append("--no-storage")
        elif storage != "default":
            self.fc_cmd += ["--storage", str(storage)]
        self.sitl_cmd = ([sys.executable, "-m", "sitl", "--px4", str(hil_port)] if transport == "tcp" else
                         [sys.executable, "-m", "sitl", "--fc", f"udpout:127.0.0.1:{hil_port}",
                          "--from-port", str(self.sitl_port)])
        for flag, v in (("--config", sitl_config), ("--seed", seed), ("--truth", truth),
                        ("--link-timeout", link_timeout)):
            if v is not None:
                self.sitl_cmd += [flag, str(v)]
        if realtime:
            self.sitl_cmd += ["--realtime", "--speed", str(speed)]
        self.sitl_cmd += [str(a) for a in sitl_args]
        self.outs = {"fc": fc_out, "sitl": sitl_out}
        self.files = {}
        self.paths = {}
        self.fc = self.sitl = None
        self.log = log

    def _popen(self, name, cmd):
        out = self.outs[name]
        kw = {}
        if out == "devnull":
            kw = {"stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL}
        elif out == "pipe":
            kw = {"stdout": subprocess.PIPE, "stderr": subprocess.STDOUT, "text": True}
        elif out is not None:
            self.files[name] = open_output(out, f"{name} log", "w")     # (its name is its descriptor)
            self.paths[name] = out
            kw = {"stdout": self.files[name], "stderr": subprocess.STDOUT}
        return subprocess.Popen(cmd, env=env(), preexec_fn=die_with_parent, **kw)

    def start_fc(self):
        self.fc = self._popen("fc", self.fc_cmd)
        return self

    def start_sitl(self):
        self.sitl = self._popen("sitl", self.sitl_cmd)
        return self

    def start(self, delay: float = 0.0):
        """Both processes, the FC first (delay s before the simulator)."""
        self.start_fc()
        if delay:
            time.sleep(delay)
        return self.start_sitl()

    def procs(self):
        return [(n, p) for n, p in (("sitl", self.sitl), ("fc", self.fc)) if p is not None]

    def exited(self):
        """(name, exit code) of a process that has ended, else None."""
        for name, p in self.procs():
            if p.poll() is not None:
                return name, p.returncode
        return None

    def alive(self):
        """Raise LaunchError, with the end of its output, if a process has ended."""
        e = self.exited()
        if e is not None:
            name, code = e
            f = self.files.get(name)
            if f is not None:
                f.flush()
            raise LaunchError(f"{COMMAND[name]} exited with code {code}:\n{_tail(self.paths[name]) if f else ''}")

    def stop(self, timeout: float = 10.0) -> dict:
        """SIGINT to both (the simulator first); wait; kill what does not stop. Exit codes."""
        for _, p in self.procs():
            if p.poll() is None:
                p.send_signal(signal.SIGINT)
        codes = {}
        for name, p in self.procs():
            try:
                codes[name] = p.wait(timeout)
            except subprocess.TimeoutExpired:
                self.log(f"gcs: {COMMAND[name]} did not stop within {timeout:g} s; killing it")
                p.kill()
                codes[name] = p.wait()
        for f in self.files.values():
            f.close()
        return codes

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.stop()
