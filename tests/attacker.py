"""An attacker on loopback: garbage and forged MAVLink sent to every UDP port of a running `fc`
and `sitl` (their ports read from the logs `gcs experiment` writes), until told to stop.

What it sends, in rounds: random bytes; MAVLink 2 frames truncated or with a bit flipped;
MAVLink 1 frames; forged ODOMETRY (the next plausible times, a jump of 1e6 s, values at the
edge of float32); forged HIL_ACTUATOR_CONTROLS (plausible, huge, NaN); the commands a hijacker
would send (force disarm, a gain of 0, a cleared mission) and a careless user's finite but
absurd ones (a reposition to 1e30 m, setpoints of 3e38, a pole-side home, a 36000 deg yaw);
and floods of requests. Every port of a run is known from the FC's first log line, before
either process has sent anything, so the flood can start before the first datagram.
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


FC_LINE = re.compile(r"GCS link udpout:[\d.]+:(\d+) \(local port (\d+)\); HIL link udpin:[\d.]+:(\d+) "
                     r"\(port \d+\), from [\d.]+:(\d+) only")


def ports_of(out_dir: str, ctrl: str, timeout: float = 60.0, poll: float = 0.002):
    """Every port of a run from the FC's first log line, printed before either process sends
    anything: (the ground station's, the FC's GCS, the FC's HIL, the simulator's)."""
    end = time.monotonic() + timeout
    fc_log = os.path.join(out_dir, f"{ctrl}.fc.log")
    while time.monotonic() < end:
        try:
            a = FC_LINE.search(open(fc_log).read())
        except OSError:
            a = None
        if a:
            return tuple(int(a.group(i)) for i in (1, 2, 3, 4))
        time.sleep(poll)
    raise TimeoutError("the run's fc did not start")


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
        for u in ((30.0, 0.0, 0.0, 0.0), (1e30, -1e32, 1e31, 0.0), (math.nan, 0.0, 0.0, 0.0),
                  (3.4e38, -3.4e38, 3e38, -1e38)):
            out.append(bytes(hil.encode_controls(self.hmav, self.hsink, t_guess_us, u, True)))
        # finite but absurd: states at the edge of float32, and the commands of a careless user
        big = [r.choice((1e30, -3e38, 1e38, 1e6, 9.9e5)) for _ in range(12)]
        try:
            out.append(bytes(hil.encode_state(self.hmav, self.hsink, t_guess_us + 1000, big)))
        except OverflowError:           # beyond float32 after the frame conversion: not sendable
            pass
        for m in (gs.command_long_encode(1, 1, mavlink.MAV_CMD_DO_REPOSITION, 0, -1, 0, 0, 1e30, 47.4, 8.5, 1e30),
                  gs.command_int_encode(1, 1, 6, mavlink.MAV_CMD_DO_REPOSITION, 0, 0, -1, 0, 0, 3e38,
                                        2 ** 31 - 1, -2 ** 31, 3.4e38),
                  gs.set_position_target_local_ned_encode(0, 1, 1, 1, 0, 1e30, -3.4e38, 3e38, 1e30, 0, 0,
                                                          0, 0, 0, 1e30, 3e38),
                  gs.param_set_encode(1, 1, b"HOME_LAT", 899999999.0, mavlink.MAV_PARAM_TYPE_INT32),
                  gs.mission_item_int_encode(1, 1, 0, 1, 16, 0, 1, 0, 0, 0, 36000.0, 0, 0, -1e30, 0)):
            out.append(self._pack(gs, m))
        return out

    def run(self):
        t0 = time.monotonic()
        self.started = time.monotonic()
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
