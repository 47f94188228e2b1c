"""Lockstep over a bad HIL link: a UDP proxy between `sitl` and `fc` that loses, duplicates,
reorders and delays datagrams. The lockstep recovers (resends, answers to resends, stale answers
ignored) without a deadlock, and the flight equals the clean one bit for bit."""
import pytest
import random
import select
import socket
import time

import numpy as np
from numpy.lib.recfunctions import repack_fields

from e2e_helpers import Background
from fc.modes import MISSION
from gcs.link.client import Client
from gcs.link.launcher import Pair, free_udp_port
from gcs.config.trajectories import Circle, mission_items

pytestmark = pytest.mark.process   # starts real processes (tests/conftest.py)

DURATION = 2.0


class Proxy(Background):
    """sitl <-> proxy port <-> fc's HIL port, with faults drawn from a seeded generator."""

    def __init__(self, fc_port, from_port=0, loss=0.03, dup=0.03, reorder=0.03, delay=0.03, seed=5):
        super().__init__()
        self.fc = ("127.0.0.1", fc_port)
        self.s_sim = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)   # the simulator talks to this
        self.s_sim.bind(("127.0.0.1", 0))
        self.port = self.s_sim.getsockname()[1]
        self.s_fc = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)    # the fc sees this as its peer
        self.s_fc.bind(("127.0.0.1", from_port))     # the address the fc was told (--hil-peer)
        self.sim_addr = None
        self.p = dict(loss=loss, dup=dup, reorder=reorder, delay=delay)
        self.rng = random.Random(seed)
        self.counts = dict.fromkeys(("passed", "lost", "duplicated", "reordered", "delayed"), 0)
        self.held = {}            # direction -> a datagram held back (reordering)
        self.late = []            # (due time, socket, datagram, address)

    def _forward(self, key, sock, d, addr):
        r, p, c = self.rng.random(), self.p, self.counts
        if r < p["loss"]:
            c["lost"] += 1
            return
        r -= p["loss"]
        if r < p["dup"]:
            c["duplicated"] += 1
            sock.sendto(d, addr)
        elif r < p["dup"] + p["reorder"] and key not in self.held:
            c["reordered"] += 1
            self.held[key] = (d, addr)          # goes after the next one this way
            return
        elif r < p["dup"] + p["reorder"] + p["delay"]:
            c["delayed"] += 1
            self.late.append((time.monotonic() + self.rng.uniform(0.002, 0.05), sock, d, addr))
            return
        c["passed"] += 1
        sock.sendto(d, addr)
        if key in self.held:
            sock.sendto(*self.held.pop(key))

    def run(self):
        while not self.stop.is_set():
            r, _, _ = select.select([self.s_sim, self.s_fc], [], [], 0.01)
            for s in r:
                d, addr = s.recvfrom(65535)
                if s is self.s_sim:
                    self.sim_addr = addr
                    self._forward("up", self.s_fc, d, self.fc)
                elif self.sim_addr is not None:
                    self._forward("down", self.s_sim, d, self.sim_addr)
            now = time.monotonic()
            for item in [x for x in self.late if x[0] <= now]:
                self.late.remove(item)
                item[1].sendto(item[2], item[3])


def _fly(tmp_path, name, lossy):
    hil_port = free_udp_port()
    truth = str(tmp_path / f"{name}.npy")
    pair = Pair(hil_port=hil_port, truth=truth, seed=3, link_timeout=20,
                sitl_args=("--wind-window", "0.5", "1.5", "--resend", "0.01"))
    proxy = Proxy(hil_port, pair.sitl_port) if lossy else None
    if proxy:
        i = pair.sitl_cmd.index("--fc")
        pair.sitl_cmd[i + 1] = f"udpout:127.0.0.1:{proxy.port}"
        pair.sitl_cmd[pair.sitl_cmd.index("--from-port") + 1] = "0"      # the proxy has its port
        proxy.__enter__()
    c = Client(f"udpin:127.0.0.1:{pair.gcs_port}", peer=pair.gcs_peer)
    try:
        pair.start()
        c.wait_heartbeat(timeout=30)
        c.recv(["LOCAL_POSITION_NED"], timeout=30)
        c.upload_mission(mission_items(Circle(), DURATION, 0.1, 10, 1))
        c.set_mode(MISSION)
        c.arm(True)
        end = time.monotonic() + 120
        while time.monotonic() < end:
            m = c.recv(["DEBUG_FLOAT_ARRAY"], timeout=5, cond=lambda m: m.name == "CTRL")
            assert m is not None, "the flight stopped"
            if m.data[0] >= DURATION + 0.1:         # the rows up to DURATION are written
                break
        c.arm(False, force=True)
    finally:
        c.close()
        pair.stop()
        if proxy:
            proxy.__exit__()
    t = np.load(truth)
    t = t[np.argmax(t["armed"] > 0):]
    fields = [f for f in t.dtype.names if f != "t"]
    return repack_fields(t[t["t_flight"] <= DURATION][fields]), proxy   # without the sim clock


def test_lockstep_recovers_from_loss_duplication_reordering_and_delay(tmp_path):
    clean, _ = _fly(tmp_path, "clean", False)
    bad, proxy = _fly(tmp_path, "lossy", True)
    c = proxy.counts
    print("proxy:", c)
    assert min(c["lost"], c["duplicated"], c["reordered"], c["delayed"]) > 50
    assert len(clean) == int(DURATION * 1000) + 1
    assert bad.tobytes() == clean.tobytes()
