"""The simulator: physics + wind stepped one HIL exchange at a time, and its lockstep loop.

`Simulator` is pure (no I/O): `apply(u, armed)` integrates one step and returns the truth-log row.
`run_lockstep` is the thin I/O edge: it sends the state, waits for the FC's answer, steps, repeats.
"""
from __future__ import annotations

import select
import signal
import sys
import time

from fc import hil, hilcodec
from fc.link import UdpLink

from fc.jit import kernel

from .dynamics import Airframe, airframe_step
from .wind import WIN, Disturbance, disturbance_step


_NO_DRAW = (0.0, 0.0, 0.0, 0.0, 0.0)
_ZERO_U = (0.0, 0.0, 0.0, 0.0)
S12, V3, V4, V5 = "UniTuple(float64, 12)", "UniTuple(float64, 3)", "UniTuple(float64, 4)", "UniTuple(float64, 5)"


@kernel("Tuple((" + S12 + ", boolean, " + V5 + ", " + V4 + ", " + V3 + ", " + V3 + "))("
        "UniTuple(float64, 7), UniTuple(float64, 23), " + WIN + ", " + V3 + ", float64, " + S12
        + ", boolean, " + V5 + ", " + V5 + ", " + V4 + ", boolean, float64, float64)")
def sim_step(vp, f, win, c, r, s, landed, x, n, u, started, tf, h):
    """One simulator step (the process's and the in-process runner's): the disturbance, once the
    flight clock runs (started; tf its time), then the airframe under input u.
    Returns (state, landed, gust filter state, applied input, gust, Delta)."""
    if started:
        x, d, g = disturbance_step(f, win, c, r, x, n, tf, (s[3], s[4], s[5]))
    else:
        d = (0.0, 0.0, 0.0)
        g = (0.0, 0.0, 0.0)
    s, landed, uc = airframe_step(vp, s, landed, u, d, h)
    return s, landed, x, uc, g, d


class Simulator:
    """Vehicle + disturbance. The flight clock (gust clock) starts at the first armed step."""

    def __init__(self, cfg, seed: int | None = None):
        self.cfg = cfg
        self.h = cfg.step
        self.h_us = int(round(cfg.step * 1e6))
        self.air = Airframe(cfg.vehicle, cfg.initial_state, landed=True)
        self.dist = Disturbance(cfg.wind, cfg.step, cfg.seed if seed is None else seed)
        self.k = 0
        self.k_arm = None

    @property
    def time_usec(self) -> int:
        return self.k * self.h_us

    @property
    def state(self):
        return self.air.s

    def apply(self, u, armed: bool):
        """Apply input u over [t_k, t_k + h]; returns the truth row for t_k; advances k."""
        if armed and self.k_arm is None:
            self.k_arm = self.k
        air, dist = self.air, self.dist
        s, landed = air.s, air.landed
        if self.k_arm is not None:
            tf = (self.k - self.k_arm) * self.h
            n = dist.gust._noise()
        else:
            tf, n = -1.0, _NO_DRAW
        air.s, air.landed, dist.gust._x, uc, g, d = sim_step(
            air.vp, dist.gust._f, dist._window, dist.c, dist.r, s, landed, dist.gust._x, n,
            tuple(u) if armed else _ZERO_U, self.k_arm is not None, tf, self.h)
        row = [self.k * self.h, tf, *s, *uc, *g, *d, float(landed), float(armed)]
        self.k += 1
        return row


def run_lockstep(sim: Simulator, link: UdpLink, truth=None, realtime: bool = False,
                 speed: float = 1.0, link_timeout: float = 10.0, resend: float = 0.25,
                 duration: float | None = None, progress: float = 0.0, log=print,
                 spin: float = 0.0005) -> int:
    """Lockstep loop. Returns an exit code: 0 on a clean stop, 3 when the FC link is lost."""
    stop = {"flag": False}

    def _stop(signum, frame):
        stop["flag"] = True

    old = {s: signal.signal(s, _stop) for s in (signal.SIGINT, signal.SIGTERM)}
    codec = hilcodec.Codec(link.mav.srcSystem, link.mav.srcComponent)
    enc = codec.state
    wall0 = time.monotonic()
    next_progress = progress if progress > 0 else None
    code = 0
    answered_once = False
    try:
        buf = enc(sim.time_usec, sim.state)
        link.send_bytes(buf)
        t_sent = time.monotonic()
        t_wait0 = t_sent
        while not stop["flag"]:
            # the FC answers within ~100 us: poll the socket for a short while before sleeping
            # in select, which saves the wake-up latency of a blocking wait on every step
            data = link.poll(spin)
            if not data:
                r, _, _ = select.select([link.sock], [], [], resend)
                data = link.recv_raw() if r else []
            got = None
            for d in data:
                try:
                    c = hilcodec.parse_controls(d)
                except ValueError as e:
                    log(f"sitl: rejected controls at t = {sim.time_usec / 1e6:.3f} s: {e}; holding")
                    c = (sim.time_usec, (0.0, 0.0, 0.0, 0.0), False)
                if c is None:       # not our fast path: let pymavlink look at it
                    for m in link.parse(d):
                        if m.get_type() == "HIL_ACTUATOR_CONTROLS" and m.time_usec == sim.time_usec:
                            try:
                                c = hil.decode_controls(m)
                            except ValueError as e:
                                log(f"sitl: rejected controls: {e}; holding")
                                c = (sim.time_usec, (0.0, 0.0, 0.0, 0.0), False)
                if c is not None and c[0] == sim.time_usec:
                    got = c
            now = time.monotonic()
            if got is None:
                if now - t_wait0 > link_timeout:
                    log(f"sitl: no answer from the FC at {link.url} for {link_timeout:.0f} s "
                        f"(t = {sim.time_usec / 1e6:.3f} s): link lost, stopping")
                    code = 3
                    break
                if now - t_sent >= resend:
                    link.send_bytes(buf)
                    t_sent = now
                continue
            _, u, armed = got
            if not answered_once:
                answered_once = True
                log(f"sitl: FC answered; lockstep running ({'real time x%g' % speed if realtime else 'as fast as possible'})")
            row = sim.apply(u, armed)
            if duration is not None and sim.time_usec >= duration * 1e6:
                if truth is not None:
                    truth.add(row)
                log(f"sitl: reached the requested {duration:g} s of simulation")
                break
            if realtime:
                lag = sim.time_usec / 1e6 / speed - (time.monotonic() - wall0)
                if lag > 0:
                    time.sleep(lag)
            if next_progress is not None and sim.time_usec / 1e6 >= next_progress:
                wall = time.monotonic() - wall0
                log(f"sitl: t = {sim.time_usec / 1e6:.0f} s, {sim.time_usec / 1e6 / max(wall, 1e-9):.1f}x real time")
                next_progress += progress
            buf = enc(sim.time_usec, sim.state)
            link.send_bytes(buf)
            t_sent = t_wait0 = time.monotonic()
            if truth is not None:       # while the FC computes its answer
                truth.add(row)
    finally:
        for s, h in old.items():
            signal.signal(s, h)
        if truth is not None:
            truth.close()
    wall = time.monotonic() - wall0
    t = sim.time_usec / 1e6
    log(f"sitl: stopped at t = {t:.3f} s after {wall:.1f} s wall ({t / max(wall, 1e-9):.2f}x real time)"
        + (f"; truth log {truth.path} ({truth.rows} rows)" if truth is not None else ""))
    sys.stdout.flush()
    return code
