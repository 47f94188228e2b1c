"""An attacker on loopback: garbage and forged MAVLink sent to every UDP port of a running `fc`
and `sitl` (their ports read from the logs `gcs experiment` writes), until told to stop.

What it sends, in rounds: random bytes; MAVLink 2 frames truncated or with a bit flipped;
MAVLink 1 frames; forged ODOMETRY (the next plausible times, and a jump of 1e6 s); forged
HIL_ACTUATOR_CONTROLS (plausible, huge, NaN); and to the FC's GCS socket the commands a
hijacker would send (force disarm, a gain of 0, a cleared mission) and floods of requests.
"""
from __future__ import annotations

import math
import os
import random
import re
import socket
import time

from pymavlink.dialects.v20 import common as mavlink
from pymavlink.dialects.v10 import common as mavlink1

from e2e_helpers import Background
from fc.common import hil


def ports_of(out_dir: str, ctrl: str, timeout: float = 60.0):
    """(fc GCS port, fc HIL port, sitl port) from the run's logs, once both have started."""
    end = time.monotonic() + timeout
    fc_log, sitl_log = (os.path.join(out_dir, f"{ctrl}.{n}.log") for n in ("fc", "sitl"))
    while time.monotonic() < end:
        try:
            a = re.search(r"local port (\d+)\); HIL link udpin:[\d.]+:(\d+)", open(fc_log).read())
            b = re.search(r"\(from port (\d+)\)", open(sitl_log).read())
        except OSError:
            a = b = None
        if a and b:
            return int(a.group(1)), int(a.group(2)), int(b.group(1))
        time.sleep(0.05)
    raise TimeoutError("the run's fc and sitl did not start")


class Attacker(Background):
    def __init__(self, ports, seed=7, rate=3000.0):
        super().__init__()
        self.ports = ports
        self.rng = random.Random(seed)
        self.rate = rate
        self.sent = 0
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)        # posing as the vehicle
        self.gs = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)     # posing as a GCS
        self.m1 = mavlink1.MAVLink(None, srcSystem=255, srcComponent=190)
        self.hmav, self.hsink = hil.make_mav(1, 200)

    def _pack(self, mav, msg):
        b = bytes(msg.pack(mav))
        mav.seq = (mav.seq + 1) % 256
        return b

    def datagrams(self, t_guess_us: int):
        r = self.rng
        gs = self.gs
        frames = [self._pack(gs, m) for m in (
            gs.command_long_encode(1, 1, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 0, 21196, 0, 0, 0, 0, 0),
            gs.param_set_encode(1, 1, b"Z_K1", 0.0, mavlink.MAV_PARAM_TYPE_REAL32),
            gs.mission_clear_all_encode(1, 1, 0),
            gs.command_long_encode(1, 1, mavlink.MAV_CMD_DO_SET_MODE, 0, 1, 4, 6, 0, 0, 0, 0))]
        out = [bytes(r.getrandbits(8) for _ in range(r.randint(1, 300)))]
        f = r.choice(frames)
        out.append(f[:r.randint(1, len(f) - 1)])                              # truncated
        g = bytearray(f)
        g[r.randrange(len(g))] ^= 1 << r.randrange(8)                         # a bit flipped
        out.append(bytes(g))
        out.append(self._pack(self.m1, self.m1.command_long_encode(1, 1, 400, 0, 0, 21196, 0, 0, 0, 0, 0)))
        out.append(b"".join([self._pack(gs, gs.param_request_list_encode(1, 1))] * 200))  # a flood
        out += frames
        s = [r.uniform(-5, 5) for _ in range(12)]
        for tu in (t_guess_us, t_guess_us + 1000, 10 ** 12):
            out.append(bytes(hil.encode_state(self.hmav, self.hsink, tu, s)))
        for u in ((30.0, 0.0, 0.0, 0.0), (1e30, -1e32, 1e31, 0.0), (math.nan, 0.0, 0.0, 0.0)):
            out.append(bytes(hil.encode_controls(self.hmav, self.hsink, t_guess_us, u, True)))
        return out

    def run(self):
        t0 = time.monotonic()
        while not self.stop.is_set():
            t_guess = int((time.monotonic() - t0) * 2e6) // 1000 * 1000     # lockstep runs ~2x real time
            for d in self.datagrams(t_guess):
                for p in self.ports:
                    try:
                        self.sock.sendto(d, ("127.0.0.1", p))
                        self.sent += 1
                    except OSError:
                        pass
            time.sleep(len(self.ports) * 16 / self.rate)
