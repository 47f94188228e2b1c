"""The simulator's side of the HIL link, lockstep: the thin I/O edge around sitl.simulator.

It sends the state of step k, waits for the FC's answer stamped with the same time, steps the
simulator with it (sim_exchange: one kernel call), sends the state of step k + 1, and so on;
the truth row is written while the FC computes. A state whose answer does not come within
`resend` s is sent again; no answer for `link_timeout` s ends the run (exit code 1). Real-time
pacing (`realtime`, `speed`) is a mode of the simulator, not of the FC.

It steps only on the answer to the state it sent: HIL_ACTUATOR_CONTROLS from the FC's address
(fc.common.link drops every other sender), stamped with the state's time, with finite values.
Anything else is counted and reported (the first few, then every 1000th), and the step waits.

`hold_at` (sitl --hold-at S): at the first state at or after S s of simulation the clock stops
until the FC answers that state armed: its disarmed answers are taken as answers (the link is
alive) but not stepped on, and the state is sent again every `resend` s; the FC answers a state
again, armed, once it is armed (fc/node.py). So the time a mission starts at is the same
whatever the wall clock did meanwhile (the ground station's parameters, mission upload, arming),
and a flight on sensors is reproducible bit for bit (the in-process runner settles as long).
"""
from __future__ import annotations

import select
import signal
import sys
import time

from fc.common import hil, hilcodec
from fc.common.link import UdpLink

from .simulator import STALE, STEPPED, UNUSABLE, Simulator


def _answer_armed(d: bytes, sim: Simulator):
    """Whether d is the FC's answer to the present state and says armed (True / False), or None
    (anything else: the exchange below says what)."""
    try:
        a = hilcodec.parse_motors(d, sim.n_rotors) if sim.rotor_level else hilcodec.parse_controls(d)
    except ValueError:
        return None
    if a is None or a[0] != sim.time_usec:
        return None
    return bool(a[2])


def run_lockstep(sim: Simulator, link: UdpLink, truth=None, realtime: bool = False,
                 speed: float = 1.0, link_timeout: float = 10.0, resend: float = 0.25,
                 duration: float | None = None, progress: float = 0.0, log=print,
                 spin: float = 0.0005, restore_signals: bool = True, hold_at: float | None = None) -> int:
    """Lockstep loop. Returns an exit code: 0 on a clean stop, 1 when the FC link is lost."""
    stop = {"flag": False}

    def _stop(signum, frame):
        stop["flag"] = True

    old = {s: signal.signal(s, _stop) for s in (signal.SIGINT, signal.SIGTERM)}
    codec = hilcodec.Codec(link.mav.srcSystem, link.mav.srcComponent)
    wall0 = time.monotonic()
    next_progress = progress if progress > 0 else None
    code = 0
    answered_once = False
    rejected = 0
    hold_us = None if hold_at is None else int(round(hold_at * 1e6))
    held_said = False

    def reject(why):
        nonlocal rejected
        rejected += 1
        if rejected <= 5 or rejected % 1000 == 0:
            log(f"sitl: rejected controls at t = {sim.time_usec / 1e6:.3f} s ({rejected} so far): {why}")
    try:
        buf = sim.frame(codec)
        reliable = getattr(link, "reliable", False)     # a TCP stream: nothing is resent on it
        free_after = getattr(link, "free_run_after", None)
        sent = link.send_bytes(buf)
        t_sent = time.monotonic()
        t_first = t_sent if sent else None
        t_wait0 = t_sent
        session = getattr(link, "session", 0)     # a TCP server's autopilots: a new one gets the sample
        while not stop["flag"]:
            if getattr(link, "session", 0) != session:
                session = link.session
                answered_once = False       # it runs free again until this autopilot's first answer
                sent = link.send_bytes(buf)
                t_sent = t_wait0 = time.monotonic()
                t_first = t_sent if sent else None
                if session > 1:
                    log(f"sitl: a new autopilot on the link; the simulation goes on from t = {sim.time_usec / 1e6:.3f} s")
            # the FC answers within ~100 us: poll the socket for a short while before sleeping
            # in select, which saves the wake-up latency of a blocking wait on every step
            data = link.poll(spin)
            if not data:
                r, _, _ = select.select([link], [], [], resend if answered_once or free_after is None
                                        else min(resend, sim.sub * sim.h))
                data = link.recv_raw() if r else []
            nxt = None          # the next state's frame, once an answer has stepped the simulator
            for d in data:
                if nxt is not None:
                    break           # the rest answer a step already taken (or are noise)
                if hold_us is not None and sim.time_usec >= hold_us:
                    a = _answer_armed(d, sim)
                    if a is False:      # held: the FC answers, disarmed; the clock waits for it armed
                        t_wait0 = time.monotonic()
                        if not held_said:
                            held_said = True
                            log(f"sitl: holding the clock at t = {sim.time_usec / 1e6:.3f} s until the FC arms")
                        continue
                    if a is True:
                        hold_us = None
                        log(f"sitl: FC armed at t = {sim.time_usec / 1e6:.3f} s; the clock runs")
                kind, frame = sim.exchange(d, codec)
                if kind == STEPPED:
                    nxt = frame
                    continue
                if kind == STALE:   # an answer to another step (a resend crossed ours)
                    continue
                c = None
                if kind == UNUSABLE:
                    reject(hilcodec.MOTOR_RANGE if sim.rotor_level else "non-finite values")
                    continue
                for m in link.parse(d):     # not our fast path: let pymavlink look at it
                    if m.get_type() == "HIL_ACTUATOR_CONTROLS" and m.time_usec == sim.time_usec:
                        try:
                            c = (hil.decode_motors(m, sim.n_rotors) if sim.rotor_level
                                 else hil.decode_controls(m))
                        except ValueError as e:
                            reject(str(e))
                if c is not None and c[0] == sim.time_usec:
                    nxt = sim.answer(c[1], c[2], codec)
            now = time.monotonic()
            free = False
            if nxt is None and free_after is not None and not answered_once and sent \
                    and now - t_first >= free_after and now - t_sent >= sim.sub * sim.h:
                # no answer yet: the simulator runs free in real time, motors off, until the
                # autopilot's first answer (PX4 answers only once its control loop runs)
                nxt, free = sim.answer((0.0,) * (sim.n_rotors if sim.rotor_level else 4), False, codec), True
            if nxt is None:
                if not getattr(link, "connected", True):
                    t_wait0 = now           # a TCP server waiting for its autopilot: no timeout yet
                if now - t_wait0 > link_timeout:
                    log(f"sitl: no answer from the FC at {link.url} for {link_timeout:.0f} s "
                        f"(t = {sim.time_usec / 1e6:.3f} s): link lost, stopping")
                    code = 1        # the work failed: the FC went away
                    break
                holding = hold_us is not None and sim.time_usec >= hold_us     # (resent: the FC answers it anew once armed)
                if now - t_sent >= resend and (not (reliable and sent) or holding):
                    sent = link.send_bytes(buf)
                    t_sent = now
                    if sent and t_first is None:
                        t_first = now
                continue
            if not answered_once and not free:
                answered_once = True
                log(f"sitl: FC answered; lockstep running ({'real time x%g' % speed if realtime else 'as fast as possible'})")
            rows = sim.rows
            if duration is not None and sim.time_usec >= duration * 1e6:
                if truth is not None:
                    for row in rows:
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
            buf = nxt
            sent = link.send_bytes(buf)
            t_sent = t_wait0 = time.monotonic()
            if truth is not None:       # while the FC computes its answer
                for row in rows:
                    truth.add(row)
    finally:
        if truth is not None:
            truth.close()
        if restore_signals:     # (a process keeps its handler to the end: a second Ctrl-C, or the
            for s, h in old.items():    # launcher's SIGINT after the terminal's, is no traceback)
                signal.signal(s, h)
    wall = time.monotonic() - wall0
    t = sim.time_usec / 1e6
    log(f"sitl: stopped at t = {t:.3f} s after {wall:.1f} s wall ({t / max(wall, 1e-9):.2f}x real time)"
        + (f"; truth log {truth.path} ({truth.rows} rows)" if truth is not None else "")
        + (f"; {rejected} controls rejected" if rejected else "")
        + (f"; {link.foreign} datagrams from others than the FC dropped" if link.foreign else ""))
    sys.stdout.flush()
    return code
