"""Reliability round 3, through real processes where the case is about processes: the port-claim
folder private to its user, a session that is its simulator, the signing floor never below the
clock, stores that are files, external processes that die with their parent, `sitl --px4`
serving autopilot after autopilot, values bounded at entry."""
import os
import subprocess
import sys
import time

import pytest

from e2e_helpers import ROOT, env

CIRCLE = os.path.join(ROOT, "configs", "experiments", "paper_circle.yaml")


def _gcs(*args, timeout=120, **kw):
    return subprocess.run([sys.executable, "-m", "gcs", *args], capture_output=True, text=True, timeout=timeout,
                          env=dict(env(), **kw.pop("extra_env", {})), **kw)


@pytest.mark.process
def test_a_port_claim_folder_that_is_not_this_users_own_is_refused_and_nothing_outside_it_deleted(tmp_path):
    """The defect: the claim folder replaced by another user's symlink made gcs delete every file
    older than 60 s in the folder it pointed to."""
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    victim = tmp_path / "victim"
    victim.mkdir()
    precious = victim / "precious"
    precious.write_text("keep me")
    old = time.time() - 3600
    os.utime(precious, (old, old))
    claims = tmp / f"quad-smc-sitl-ports-{os.getuid()}"
    claims.symlink_to(victim)
    p = _gcs("experiment", CIRCLE, "--duration", "2", "--controllers", "PD", "--out", str(tmp_path / "a"),
             extra_env={"TMPDIR": str(tmp)})
    assert p.returncode == 1, p.stdout + p.stderr
    assert "symbolic link" in p.stderr and "Traceback" not in p.stderr, p.stderr
    assert precious.read_text() == "keep me"
    claims.unlink()
    claims.mkdir()
    os.chown(claims, 54321, -1) if os.getuid() == 0 else None      # another user's (as root we can make one)
    if os.getuid() == 0:
        p = _gcs("experiment", CIRCLE, "--duration", "2", "--controllers", "PD", "--out", str(tmp_path / "b"),
                 extra_env={"TMPDIR": str(tmp)})
        assert p.returncode == 1 and "belongs to another user (uid 54321" in p.stderr, p.stderr
        os.chown(claims, os.getuid(), -1)
    os.chmod(claims, 0o755)                 # ours but open to others (an earlier version's): made private
    p = _gcs("experiment", CIRCLE, "--duration", "2", "--controllers", "PD", "--out", str(tmp_path / "c"),
             extra_env={"TMPDIR": str(tmp)})
    assert p.returncode == 0, p.stderr[-2000:]
    assert os.stat(claims).st_mode & 0o777 == 0o700


@pytest.mark.process
def test_a_port_search_among_claimed_ports_ends_with_its_reason(tmp_path):
    """The defect: a prepared folder with every port 20000-32767 claimed made gcs experiment spin
    for ever."""
    from gcs.link import launcher
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    claims = tmp / f"quad-smc-sitl-ports-{os.getuid()}"
    claims.mkdir(mode=0o700)
    hi = launcher._FLOOR if launcher._FLOOR and launcher._FLOOR - launcher.FIXED_LOW > 1000 else 65536
    for port in range(launcher.FIXED_LOW if hi < 65536 else 1024, hi):
        (claims / str(port)).touch()
    t0 = time.monotonic()
    p = _gcs("experiment", CIRCLE, "--duration", "2", "--controllers", "PD", "--out", str(tmp_path / "a"),
             extra_env={"TMPDIR": str(tmp)}, timeout=300)
    assert p.returncode == 1 and "no free UDP port on loopback after" in p.stderr, p.stderr[-2000:]
    assert "Traceback" not in p.stderr and time.monotonic() - t0 < 120


@pytest.mark.process
@pytest.mark.realtime
def test_an_armed_session_is_not_taken_by_a_sender_at_the_dead_simulators_address():
    """The defect: after the simulator died, a process bound at its port (--hil-peer) that swept
    ODOMETRY times 50 ms apart became the simulator while armed."""
    from gcs.link.client import Client
    from gcs.link.launcher import free_udp_port
    from test_hardening_processes import Sim, _fcu, _stop, _texts
    real = free_udp_port()
    g, h, fc = _fcu("--hil-peer", f"127.0.0.1:{real}")
    c = Client(f"udpin:127.0.0.1:{g}")
    sim = Sim(h, real)
    try:
        c.wait_heartbeat(timeout=30)
        tu = 0
        while sim.step(tu) is None:
            pass
        for _ in range(50):
            tu += 1000
            assert sim.step(tu) == tu
        c.arm(True)
        for _ in range(20):
            tu += 1000
            assert sim.step(tu) == tu
        sim.s.close()                                   # the simulator dies; another takes its port
        thief = Sim(h, real)
        thief.s.settimeout(0.02)
        taken = [t for t in range(0, tu + 5_000_000, 50_000) if thief.step(t) is not None]
        assert taken == [], taken[:5]
        thief.s.settimeout(0.3)
        assert thief.step(tu + 1000) == tu + 1000       # only the session's own next step would be
        texts = _texts(c, 1.0)
        said = [t for t in texts if t.startswith("HIL: a state at")]
        assert len(said) == 1 and "another sender at the simulator's address" in said[0], texts
    finally:
        c.close()
        _stop(fc)


def test_an_armed_tcp_session_does_not_reconnect_to_whoever_listens_next():
    """--hil tcp: the FC is the simulator's client; armed, a lost connection is not re-made to
    whatever listens at the port next (the session is its simulator); disarmed, it is."""
    from fc.common.tcp_link import TcpSimLink
    from test_tcp_link import Server, _drain
    srv = Server()
    logs = []
    armed = {"v": False}
    try:
        lk = TcpSimLink(f"tcp:127.0.0.1:{srv.port}", 1, 1, log=logs.append)
        lk.armed = lambda: armed["v"]
        srv.accept()
        armed["v"] = True
        srv.conn.close()
        _drain(lk, 1, timeout=2.0)              # it would retry every RETRY s
        assert sum("connected to" in s for s in logs) == 1, logs
        assert sum("no other is taken until the vehicle is disarmed" in s for s in logs) == 1, logs
        armed["v"] = False
        _drain(lk, 1, timeout=2.0)
        assert sum("connected to" in s for s in logs) == 2, logs
    finally:
        srv.close()


def _restart_with_state(tmp_path, key, store, mutate, name):
    """Fly an fcu with a signing key and storage, capture a signed PARAM_SET, stop it, do
    mutate(state path) and start it again: (was the captured frame served, the texts said, the
    new FC's output)."""
    from gcs.link.client import Client
    from test_hardening_processes import _fcu, _stop, _texts
    from test_signing import captured_set
    g, h, fc = _fcu("--signing-key", str(key), storage=store)
    c = Client(f"udpin:127.0.0.1:{g}", signing_key=str(key))
    try:
        c.wait_heartbeat(timeout=30)
        c.fetch_params(timeout=15)
        sent = captured_set(c, "Z_K1", 12.0)
    finally:
        c.close()
        _stop(fc)
    mutate(f"{store}.signing")
    g, h, fc = _fcu("--signing-key", str(key), storage=store)
    c = Client(f"udpin:127.0.0.1:{g}", signing_key=str(key))
    try:
        c.wait_heartbeat(timeout=30)
        c.fetch_params(timeout=15)
        assert c.set_param("Z_K1", 14.0) == 14.0, name          # the key holder is served
        c.conn.write(sent[0])                                   # captured seconds before the restart
        served = c.recv(["PARAM_VALUE"], timeout=1.5) is not None
        texts = _texts(c, 1.5)
        assert c.fetch_params(timeout=15)["Z_K1"] == 14.0, name
    finally:
        c.close()
        out = _stop(fc)
    return served, texts, out


@pytest.mark.process
def test_a_lost_or_unusable_signing_state_never_lets_a_replay_in(tmp_path):
    """The defect: FILE.signing deleted, truncated, garbage, a FIFO, /dev/zero or a directory let a
    signed PARAM_SET captured seconds before the restart in (the floor fell to 0), unannounced when
    deleted or unwritable; a timestamp >= 2^64 in it crashed the FC at every start."""
    key = tmp_path / "key"
    key.write_text("staple42\n")

    def rm(p):
        os.remove(p)

    def cut(p):
        data = open(p, "rb").read()
        open(p, "wb").write(data[:len(data) // 2])

    def garbage(p):
        open(p, "wb").write(os.urandom(300))

    def fifo(p):
        os.remove(p)
        os.mkfifo(p)

    def dev_zero(p):
        os.remove(p)
        os.symlink("/dev/zero", p)

    def folder(p):
        os.remove(p)
        os.mkdir(p)

    def huge(p):
        open(p, "w").write('{"timestamp": 18446744073709551616, "streams": [[0, 255, 190, 18446744073709551616]]}')
    for name, mutate in (("deleted", rm), ("truncated", cut), ("garbage", garbage), ("fifo", fifo),
                         ("/dev/zero", dev_zero), ("directory", folder), ("2^64", huge)):
        store = tmp_path / name.replace("/", "_").replace("^", "") / "fc.json"
        store.parent.mkdir()
        served, texts, out = _restart_with_state(tmp_path, key, store, mutate, name)
        assert not served, name
        said = [t for t in texts if t.startswith("Signing state")]
        assert said and "nothing stamped before this start is taken" in said[0], (name, texts)
        assert "Traceback" not in out, (name, out[-2000:])
    assert os.path.isdir(tmp_path / "directory" / "fc.json.signing")       # unwritable: said, nothing replaced


def test_a_signing_key_of_nul_bytes_or_zeros_is_refused(tmp_path):
    from fc.signing import SigningError, load_key
    nul = tmp_path / "nul"
    nul.write_bytes(b"\x00" * 64)
    zeros = tmp_path / "zeros"
    zeros.write_text("0" * 64)
    with pytest.raises(SigningError, match="control characters"):
        load_key(str(nul))
    with pytest.raises(SigningError, match="all zeros"):
        load_key(str(zeros))
    ok = tmp_path / "ok"
    ok.write_text("ab" * 32)
    assert load_key(str(ok)) == bytes.fromhex("ab" * 32)


class _Reader:
    """A process's output lines, read in a thread, waited for with a bound."""

    def __init__(self, p):
        import threading
        self.p, self.lines = p, []
        threading.Thread(target=self._run, daemon=True).start()

    def _run(self):
        for line in self.p.stdout:
            self.lines.append(line)

    def wait(self, text, timeout):
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if any(text in x for x in self.lines):
                return True
            time.sleep(0.05)
        return False


@pytest.mark.process
@pytest.mark.realtime
def test_sitl_px4_survives_bad_fields_drops_a_silent_client_and_serves_autopilot_after_autopilot(tmp_path):
    """The defect: `sitl --px4` died on one SET_MESSAGE_INTERVAL with a NaN parameter sent before
    any HEARTBEAT, a silent first client held it for ever, and it never served a second autopilot
    after the first left mid-lockstep."""
    import signal
    import socket
    from fc.common.hil import make_mav
    from gcs.link.client import Client
    from gcs.link.launcher import free_udp_port
    from fc.common.tcp_server import SILENT_S
    port = free_udp_port()
    sitl = subprocess.Popen([sys.executable, "-m", "sitl", "--px4", str(port), "--config",
                             os.path.join(ROOT, "configs", "sitl.yaml"), "--link-timeout", "60"],
                            env=env(), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    out = _Reader(sitl)
    fcs = []
    try:
        assert out.wait("waiting for the autopilot", 30), out.lines
        mav, sink = make_mav(1, 1)
        bad = socket.create_connection(("127.0.0.1", port), timeout=5)
        for p1, p2 in ((float("nan"), 5000.0), (115.0, float("inf")), (1e30, 1.0), (-5.0, 0.0)):
            mav.send(mav.command_long_encode(0, 0, 511, 0, p1, p2, 0, 0, 0, 0, 0))
            bad.sendall(bytes(sink.buf))
        bad.sendall(os.urandom(2000))
        bad.close()                             # (it survives: asked of it at the end)
        silent = socket.create_connection(("127.0.0.1", port), timeout=5)      # says nothing, holds on

        def fcu():
            g = free_udp_port()
            p = subprocess.Popen([sys.executable, "-m", "fc", "--hil", f"tcp:127.0.0.1:{port}", "--gcs",
                                  f"udpout:127.0.0.1:{g}", "--no-storage"], env=env(),
                                 stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
            fcs.append(p)
            return g, p
        g1, fc1 = fcu()
        assert out.wait("said nothing (no HEARTBEAT)", SILENT_S + 20), "".join(out.lines)
        assert out.wait("autopilot 1 heard; the simulation starts", 30), "".join(out.lines)
        c = Client(f"udpin:127.0.0.1:{g1}")
        c.wait_heartbeat(timeout=30)
        first = c.recv(["LOCAL_POSITION_NED"], timeout=20)
        assert first is not None
        c.close()
        fc1.send_signal(signal.SIGKILL)                         # the autopilot leaves mid-lockstep
        fc1.wait(timeout=10)
        g2, fc2 = fcu()
        assert out.wait("a new autopilot on the link; the simulation goes on", 40), "".join(out.lines)
        c = Client(f"udpin:127.0.0.1:{g2}")
        c.wait_heartbeat(timeout=30)
        a = c.recv(["LOCAL_POSITION_NED"], timeout=20)
        assert a is not None
        b = c.recv(["LOCAL_POSITION_NED"], timeout=20, cond=lambda m: m.time_boot_ms >= a.time_boot_ms + 500)
        assert b is not None                                    # stepping again: its clock goes on
        c.close()
        silent.close()
        assert sitl.poll() is None and "Traceback" not in "".join(out.lines)
    finally:
        for p in fcs + [sitl]:
            if p.poll() is None:
                p.send_signal(signal.SIGINT)
                try:
                    p.wait(timeout=15)
                except subprocess.TimeoutExpired:
                    p.kill()


class _SensorSim:
    """A stand-in simulator of PX4's interface on UDP: [HIL_STATE_QUATERNION] HIL_SENSOR datagrams."""

    def __init__(self, h):
        import socket
        from fc.common.hil import make_mav
        self.s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.s.bind(("127.0.0.1", 0))
        self.s.settimeout(0.3)
        self.h = h
        self.mav, self.sink = make_mav(1, 200)

    def _frame(self, msg):
        self.mav.send(msg)
        return bytes(self.sink.buf)

    def send(self, tu, q=(1.0, 0.0, 0.0, 0.0), acc=(0.0, 0.0, -9.81), rates=(0.0, 0.0, 0.0)):
        hsq = self._frame(self.mav.hil_state_quaternion_encode(tu, list(q), *rates, 473977420, 85455940, 488000,
                                                               0, 0, 0, 0, 0, 0, 0, -1000))
        sen = self._frame(self.mav.hil_sensor_encode(tu, *acc, 0.0, 0.0, 0.0, 0.2, 0.0, 0.4, 955.0, 0.0, 488.0,
                                                     20.0, 0x1FFF))
        self.s.sendto(hsq + sen, ("127.0.0.1", self.h))

    def answer(self, tu=None):
        """The time of the answer to tu (None: the next answer), older answers passed over."""
        import socket
        from fc.common.hil import make_mav
        while True:
            try:
                d = self.s.recvfrom(512)[0]
            except socket.timeout:
                return None
            m = make_mav(1, 1)[0].parse_buffer(d)
            t = m[0].time_usec if m else None
            if tu is None or t == tu:
                return t

    def step(self, tu, wait=10.0, **kw):
        """Send the state until it is answered (a lockstep simulator resends), within wait s."""
        end = time.monotonic() + wait
        while True:
            self.send(tu, **kw)
            t = self.answer(tu)
            if t is not None or time.monotonic() > end:
                return t


@pytest.mark.process
def test_sensor_values_beyond_what_they_can_be_and_clocks_beyond_what_the_link_carries_are_refused():
    """The defects: with EST_TRUTH 1 a NaN quaternion in HIL_STATE_QUATERNION reached the control
    step (an internal error; the vehicle answered with thrust 0); HIL_SENSOR's 1e30 was taken;
    every forward leap while disarmed printed a STATUSTEXT (~990 a second); the clock could be
    pushed past what time_boot_ms carries (2^32 ms) and past 2^63 us."""
    from gcs.link.client import Client
    from fc.common.hilcodec import TIME_MAX_US
    from test_hardening_processes import Sim, _fcu, _stop, _texts
    g, h, fc = _fcu("--param", "EST_TRUTH=1")
    c = Client(f"udpin:127.0.0.1:{g}")
    sim = _SensorSim(h)
    try:
        c.wait_heartbeat(timeout=30)
        tu = 0
        assert sim.step(tu, wait=60.0) == tu                       # (the FC up)
        for _ in range(5):
            tu += 4000
            assert sim.step(tu) == tu
        nan = float("nan")
        for bad in ({"q": (nan, 0.0, 0.0, 0.0)}, {"q": (0.0, 0.0, 0.0, 0.0)}, {"acc": (1e30, 0.0, 0.0)},
                    {"rates": (0.0, 0.0, 1e30)}, {"q": (5.0, 0.0, 0.0, 0.0)}):
            assert sim.step(tu + 4000, wait=1.0, **bad) is None, bad       # never answered: the state is refused
        tu += 4000
        assert sim.step(tu) == tu                                   # the good one is
        for _ in range(30):                                         # forward leaps, disarmed: taken
            tu += 500_000
            assert sim.step(tu) == tu
        texts = _texts(c, 1.5)
        assert not [t for t in texts if "Internal error" in t], texts
        assert any("out-of-range value" in t for t in texts), texts
        leaps = [t for t in texts if t.startswith("Simulator clock leapt")]
        assert 1 <= len(leaps) <= 3, leaps                          # said, not 30 times
    finally:
        c.close()
        _stop(fc)
    g, h, fc = _fcu()
    c = Client(f"udpin:127.0.0.1:{g}")
    odo = Sim(h)
    try:
        c.wait_heartbeat(timeout=30)                # the FC is up
        for t_bad in (TIME_MAX_US + 1, 1 << 63, (1 << 64) - 1):
            odo.state(t_bad)
            assert odo.answer() is None, t_bad
        assert any(odo.step(0) == 0 for _ in range(20))
    finally:
        c.close()
        _stop(fc)


def _pids_with(text):
    """The processes whose command line holds text."""
    out = []
    for pid in os.listdir("/proc"):
        if pid.isdigit():
            try:
                with open(f"/proc/{pid}/cmdline", "rb") as f:
                    if text.encode() in f.read():
                        out.append(int(pid))
            except OSError:
                pass
    return out


@pytest.mark.process
def test_a_killed_experiment_takes_px4_and_its_simulator_with_it(tmp_path):
    """The defect: kill -9 of `gcs experiment --px4` left PX4 running 10 s later (its own session,
    no parent-death signal; and SIGTERM alone does not stop a PX4 whose lockstep simulator is gone:
    its shutdown waits for simulated time). Every process it started is gone soon after its death
    (the kernel's SIGKILL to PX4, SIGTERM to its simulator)."""
    import signal
    from px4_helpers import PX4
    if not os.path.exists(PX4):
        pytest.skip("PX4 SITL is not here (../shared/sims/px4-sitl)")
    out = tmp_path / "out"
    p = subprocess.Popen([sys.executable, "-m", "gcs", "experiment",
                          os.path.join(ROOT, "configs", "experiments", "iris_sensors_circle.yaml"), "--duration", "60",
                          "--controllers", "PD", "--px4", PX4, "--out", str(out)], env=env(),
                         stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    work = str(out / "PX4.work")
    try:
        end = time.monotonic() + 240
        while time.monotonic() < end and not _pids_with(work):
            assert p.poll() is None, p.stdout.read()[-3000:]
            time.sleep(0.5)
        started = _pids_with(work)
        assert started, "PX4 never started"
        log = out / "PX4.sitl.log"
        end = time.monotonic() + 120        # PX4 booted: its simulator has heard it
        while time.monotonic() < end and "heard" not in (log.read_text() if log.exists() else ""):
            assert p.poll() is None
            time.sleep(0.2)
        p.send_signal(signal.SIGKILL)
        p.wait(timeout=10)
        end = time.monotonic() + 30         # (bounded: on a loaded machine the simulator's stop takes seconds)
        while time.monotonic() < end and (_pids_with(work) or _pids_with(str(out / "PX4.truth.npy"))):
            time.sleep(0.2)
        left = _pids_with(work) + _pids_with(str(out / "PX4.truth.npy"))
        assert not left, "outlived it: " + "; ".join(open(f"/proc/{q}/cmdline", "rb").read().replace(b"\0", b" ")
                                                      .decode()[:200] for q in left if os.path.exists(f"/proc/{q}"))
    finally:
        for pid in _pids_with(work) + _pids_with(str(out)):
            try:
                os.kill(pid, signal.SIGKILL)
            except ProcessLookupError:
                pass


@pytest.mark.process
def test_a_campaigns_store_is_files_only_and_a_bad_line_is_skipped_with_a_warning(tmp_path):
    """The defects: a planted runs.parquet.tmp symlink had its target overwritten with Parquet, a
    runs.jsonl symlink was appended through, a FIFO hung, /dev/zero raised MemoryError, and one bad
    line in runs.jsonl (binary, a list id, missing fields) was a traceback on resume."""
    camp = os.path.join(ROOT, "configs", "campaigns", "paper_circle.yaml")
    args = ("campaign", camp, "--seeds", "1-2", "--duration", "2", "--serial", "--controllers", "PD")
    victim = tmp_path / "victim"
    victim.write_text("keep me")
    d = tmp_path / "tmpl"
    d.mkdir()
    (d / "runs.parquet.tmp").symlink_to(victim)          # the old fixed temp name, planted
    p = _gcs(*args, "--out", str(d))
    assert p.returncode == 0, p.stderr[-2000:]
    assert victim.read_text() == "keep me" and (d / "runs.parquet").is_file()
    for name, make in (("link", lambda f: f.symlink_to(victim)), ("fifo", lambda f: os.mkfifo(f)),
                       ("zero", lambda f: f.symlink_to("/dev/zero")), ("dir", lambda f: f.mkdir())):
        out = tmp_path / name
        out.mkdir()
        make(out / "runs.jsonl")
        p = _gcs(*args, "--out", str(out), timeout=60)
        assert p.returncode == 2, (name, p.stdout[-500:], p.stderr[-2000:])
        assert "runs.jsonl" in p.stderr and "Traceback" not in p.stderr, (name, p.stderr[-2000:])
        assert victim.read_text() == "keep me", name
    # one bad line of each kind among good ones: skipped, counted, said; those runs fly again
    good = (d / "runs.jsonl").read_text().splitlines()
    bad = [b"\x00\xff\xfe binary", b'{"id": ["a", "list"], "point": "base", "controller": "PD", "seed": 1, "flags": ""}',
           b'{"id": "x"}', b"[1, 2, 3]", b'{"id": "cut short', b"\xc3"]
    (d / "runs.jsonl").write_bytes(b"\n".join(bad + [good[0].encode()]) + b"\n")
    p = _gcs(*args, "--out", str(d))
    assert p.returncode == 0 and "Traceback" not in p.stderr, p.stderr[-2000:]
    assert f"warning: {len(bad)} line(s) of" in p.stdout and "their runs fly again" in p.stdout, p.stdout[-2000:]
    assert "1 already in" in p.stdout and "1 to fly" in p.stdout, p.stdout[-2000:]


def test_unclear_errors_are_one_line_refusals(tmp_path):
    """The defects: --jmavsim-speed nan and a jMAVSim command that exits were tracebacks,
    --px4-speed nan / inf hung, an --out that is a file or cannot be made and `gcs synth --out
    /dev/null/m` tracebacks; --hil-peer with --hil tcp: logged but not applied; `sitl --speed nan`
    and `--wind-window nan nan` accepted; `gcs calibrate --evaluations 0` and `--factors ,`
    accepted; a damaged tlog analysed without a word."""
    from cli_inprocess import call
    iris = os.path.join(ROOT, "configs", "experiments", "iris_sensors_circle.yaml")
    exe = tmp_path / "exits"
    exe.write_text("#!/bin/sh\nexit 3\n")
    exe.chmod(0o755)
    for args, text in ((["--px4", str(exe), "--px4-speed", "nan"], "--px4-speed nan"),
                       (["--px4", str(exe), "--px4-speed", "inf"], "--px4-speed inf"),
                       (["--jmavsim", str(exe), "--jmavsim-speed", "nan"], "--jmavsim-speed nan")):
        p = call("gcs", "experiment", iris, "--duration", "2", "--out", str(tmp_path / "o"), *args)
        assert p.returncode == 2 and text in p.stderr and "Traceback" not in p.stderr, (args, p.stderr)
    afile = tmp_path / "a_file"
    afile.write_text("x")
    p = call("gcs", "experiment", CIRCLE, "--duration", "2", "--out", str(afile))
    assert p.returncode == 2 and "not a directory" in p.stderr and "Traceback" not in p.stderr, p.stderr
    p = call("gcs", "synth", "--alpha", "0.1:1:3", "--eps", "0.01:0.1:3", "--out", "/dev/null/m")
    assert p.returncode == 2 and "--out /dev/null/m" in p.stderr and "Traceback" not in p.stderr, p.stderr
    p = call("fcu", "--hil", "tcp:127.0.0.1:4560", "--hil-peer", "127.0.0.1:5000", "--no-storage")
    assert p.returncode == 2 and "--hil-peer" in p.stderr and "does not apply" in p.stderr, p.stderr
    for args in (["--speed", "nan"], ["--wind-window", "nan", "nan"], ["--speed", "inf"]):
        p = call("sitl", *args)
        assert p.returncode == 2 and args[0] in p.stderr, (args, p.stderr)
    space = os.path.join(ROOT, "configs", "sensitivity", "paper.yaml")
    for args, text in ((["--evaluations", "0"], "--evaluations 0"), (["--factors", ","], "name at least one")):
        p = call("gcs", "calibrate", space, "--out", str(tmp_path / "cal"), "--serial", *args)
        assert p.returncode == 2 and text in p.stderr and "Traceback" not in p.stderr, (args, p.stderr)


@pytest.mark.process
def test_a_jmavsim_command_that_exits_is_a_one_line_failure(tmp_path):
    iris = os.path.join(ROOT, "configs", "experiments", "iris_sensors_circle.yaml")
    exe = tmp_path / "exits"
    exe.write_text("#!/bin/sh\necho 'no java here' >&2\nexit 3\n")
    exe.chmod(0o755)
    p = _gcs("experiment", iris, "--duration", "2", "--controllers", "PD", "--jmavsim", str(exe),
             "--out", str(tmp_path / "o"), timeout=180)
    assert p.returncode == 1 and "Traceback" not in p.stderr, p.stderr[-3000:]
    assert "exited with code 3" in p.stderr, p.stderr[-3000:]


def _small_tlog() -> bytes:
    """A .tlog of 200 samples of the standard messages, as a ground station logs them."""
    import struct
    from pymavlink.dialects.v20 import common as mavlink
    mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    out = b""
    for k in range(200):
        ms = 20 * k
        for m in (mavlink.MAVLink_local_position_ned_message(ms, 0.01 * k, 0.0, -4.0, 0.5, 0.0, 0.0),
                  mavlink.MAVLink_position_target_local_ned_message(ms, 1, 0, 0.01 * k, 0.0, -4.0, 0.5, 0, 0, 0, 0, 0,
                                                                    0.0, 0.0),
                  mavlink.MAVLink_attitude_message(ms, 0.01, 0.02, 0.0, 0.0, 0.0, 0.0),
                  mavlink.MAVLink_attitude_target_message(ms, 0, [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0, 0.5)):
            out += struct.pack(">Q", 1_700_000_000_000_000 + ms * 1000) + m.pack(mav)
    return out


def test_a_damaged_tlog_is_said_when_analysed(tmp_path):
    from cli_inprocess import call
    raw = _small_tlog()
    c = len(raw) // 2
    bad = tmp_path / "damaged.tlog"
    bad.write_bytes(raw[:c] + b"\x00" * 37 + b"\x55" * 11 + raw[c:])
    good = tmp_path / "good.tlog"
    good.write_bytes(raw)
    p = call("gcs", "analyze", str(good))
    assert "damaged" not in p.stderr, p.stderr
    p = call("gcs", "analyze", str(bad))
    assert p.returncode in (0, 1) and "the log is damaged" in p.stderr and "frame no MAVLink packet" in p.stderr, p.stderr
