"""The FC process's node: the sockets of both links, the polling loop and the wall clock, and
nothing else. Around it: the commander (fc/commander.py), which decides and flies, and the
microservices (fc/services/), which speak MAVLink to the ground station, joined by the router
(fc/router.py).

One thread. Each HIL datagram goes through the session (fc/hil_session.py: which simulator, and
whether its state follows the session's clock), then the exchange (fc/exchange.py: a plain step
of a timed mission is one kernel call, fc_exchange) or the Python path (Commander.on_state, which
says what is wrong with a state it cannot use), and is answered at once; the step's bookkeeping
and the telemetry that is due follow (Stepper). GCS messages are served between steps; the
services' wall-clock work (heartbeat at 1 Hz, mission upload retries) runs when it is due.
Armed, the session is kept whatever arrives, and a silent simulator is announced and, after
COM_HIL_LOSS_T, met with the failsafe (fc/services/failsafe.py).
"""
from __future__ import annotations

import math
import select
import signal
import time

from .commander import Commander
from .common import hil, hilcodec, sensorcodec
from .common.link import UdpLink
from .exchange import RESENT, STEPPED, Exchange
from .flight import SIM_SILENCE
from .hil_session import ANEW, REJECT, RESEND, HilSession
from .param_table import ParamStore
from .router import Router
from .services import SERVICES
from .services.base import Context, Outbox, R
from .telemetry_format import Packer


class Node:
    """The commander and the services around one GCS link and one HIL link."""

    def __init__(self, gcs: UdpLink, hil_link: UdpLink, params: ParamStore | None = None, log=print,
                 storage: str | None = None, clock=time.monotonic):
        self.gcs = gcs
        self.hil = hil_link
        self.log = log
        frames = tuple(n for S in SERVICES for n in S.FRAMES)
        self.out = Outbox(gcs.mav, gcs.sink, gcs.send_bytes, Packer(gcs.mav, frames), log)
        self.params = params or ParamStore()
        self.commander = Commander(self.params, clock=clock)
        ctx = Context(self.params, self.commander, self.out, clock, log, storage)
        self.services = [S(ctx) for S in SERVICES]
        ctx.services.update({s.NAME: s for s in self.services})
        self.router = ctx.router = Router(self.services, gcs.mav.srcSystem, self.out, gcs.mav.srcComponent)
        self.commander.connect(self.router.event)          # its events go to the services
        self.streams = ctx.services["streams"]

    def after_state(self, time_usec: int, s):
        """The rest of a control step, off the lockstep's critical path: the commander's
        transitions and mission progress, then the telemetry that is due."""
        self.commander.after_state(time_usec, s)
        self.streams.step(time_usec)


class Stepper:
    """One HIL datagram through the session, the exchange and the commander: the fast path for
    a plain step of a timed mission, else the Python path, which says what is wrong with a state
    it cannot use; then, off the lockstep's critical path, the step's bookkeeping and telemetry."""

    def __init__(self, node: Node, codec: hilcodec.Codec):
        self.node, self.cmdr, self.flight, self.link = node, node.commander, node.commander.flight, node.hil
        self.session = HilSession(node, node.hil, node.commander)
        self.exchange = Exchange(codec, self.flight)
        self.steps = 0
        self.failures = 0

    def failed(self, e: Exception):
        """A step that raised all the same (a bug: the tests take every value to its extremes
        and expect none): counted and said, and the FC goes on; the state goes unanswered, so
        the simulator sends it again."""
        self.failures += 1
        if self.failures <= 5 or self.failures % 1000 == 0:
            self.node.out.text(f"Internal error in the control step ({self.failures} so far): {type(e).__name__}: "
                               f"{str(e)[:80]}", R.MAV_SEVERITY_CRITICAL)

    def datagram(self, i: int, d: bytes, now: float):
        ses = self.session
        if not ses.admit(i, d):
            return
        fast = self.cmdr.fast_step() if ses.fast_allowed() else None
        if fast is not None and self._fast(d, fast, now):
            return
        self._slow(d, now)

    def _fast(self, d: bytes, fast, now: float) -> bool:
        """A plain step in one kernel call; False: the Python path is to say what the state is."""
        ses, flight = self.session, self.flight
        ltu = -1 if ses.last_tu is None else ses.last_tu
        kind, tu, s, rf, answer, energy = self.exchange.fast(d, fast, ltu)
        if answer is not None:
            ses.answered(tu, answer, True)
            self.link.send_bytes(answer)
            flight.fast_in(tu, s, rf, tuple(flight.ctrl.HO.tolist()) if kind == STEPPED else None, energy)
            self._after(tu, s, now)
            return True
        if kind == RESENT and ses.answered_armed:   # a resent state: answer again, do not step twice
            ses.resend()
            flight.last_hil_wall = now                # (the simulator is there: it holds or resends)
            return True
        return False

    def _slow(self, d: bytes, now: float):
        ses, cmdr, flight = self.session, self.cmdr, self.flight
        sensed = None
        try:
            st = hilcodec.parse_state(d)
            if st is None:          # the sensors of PX4's simulator interface
                sensed = sensorcodec.parse_sensors(d)
                st = None if sensed is None else (sensed[0], None)
            if st is None:          # not our fast path: let pymavlink look at it
                st = next((hil.decode_state(m) for m in self.link.parse(d) if m.get_type() == "ODOMETRY"), None)
        except ValueError as e:
            ses.reject(str(e))
            return
        if st is None:
            return
        tu, s = st
        verdict = ses.judge(tu, flight.sim_alive())
        if verdict == RESEND:       # our answer was lost or late, or its clock is held: answer again,
            ses.resend()            # do not step twice; it is there
            flight.last_hil_wall = now
            return
        if verdict == REJECT:
            return
        if verdict == ANEW:         # resent, and armed (or disarmed) since the answer: answered anew
            s, sensed = flight.last_state, None     # on the state (the estimate) it gave, once
        try:
            if sensed is not None:      # the estimator takes the sample: the laws fly its estimate
                s = flight.est.sense(sensed[1], sensed[2], not cmdr.armed)
            u, armed = cmdr.on_state(tu, s)
        except Exception as e:      # noqa: BLE001 - the autopilot must not stop
            self.failed(e)
            return
        answer = self.exchange.answer(tu, u, armed, s)
        ses.answered(tu, answer, armed)
        self.link.send_bytes(answer)
        self._after(tu, s, now)

    def _after(self, tu: int, s, now: float):
        self.flight.last_hil_wall = now
        try:
            self.node.after_state(tu, s)
        except Exception as e:      # noqa: BLE001 - the autopilot must not stop
            self.failed(e)
        self.steps += 1


def serve(node: Node, log=print, spin: float = 0.0003, restore_signals: bool = True) -> int:
    """Main loop: HIL states answered at once, GCS served between steps, until SIGINT/SIGTERM."""
    stop = {"flag": False}

    def _stop(signum, frame):
        stop["flag"] = True

    old = {s: signal.signal(s, _stop) for s in (signal.SIGINT, signal.SIGTERM)}
    hil_link, gcs, cmdr, router = node.hil, node.gcs, node.commander, node.router
    hil_link.relock = SIM_SILENCE
    stepper = Stepper(node, hilcodec.Codec(hil_link.mav.srcSystem, hil_link.mav.srcComponent))
    socks = [hil_link, gcs]          # (their fileno(): a TCP link's socket changes when it reconnects)
    hil_link.armed = lambda: cmdr.armed     # a simulator's TCP link says it in its heartbeats
    gcs_busy = 0    # steps left of reading the GCS socket on every step
    try:
        next_tick = router.tick(time.monotonic())
        while not stop["flag"]:
            # poll the HIL socket for a short while after each answer (the next state follows
            # within ~100 us in lockstep) before sleeping in select
            data = hil_link.poll(spin)
            if data:
                r = [hil_link]
                # the GCS socket is read every step while a ground station is talking to us
                # (mission upload: one item per round trip), every 32 steps otherwise
                if gcs_busy or stepper.steps % 32 == 0:
                    r.append(gcs)
                if gcs_busy:
                    gcs_busy -= 1
            else:
                r, _, _ = select.select(socks, [], [], min(0.05, max(0.0, next_tick - time.monotonic())))
                if hil_link in r:
                    data = hil_link.recv_raw()
            now = time.monotonic()
            for i, d in enumerate(data):
                stepper.datagram(i, d, now)
            if gcs in r:
                for m in gcs.recv():
                    router.handle(m, now)
                    gcs_busy = 2000
                    next_tick = now         # a service may have work now (a mission upload)
            if now >= next_tick:
                next_tick = router.tick(now)
            # armed, the HIL session is never handed to another sender, however long it is silent
            hil_link.relock = math.inf if cmdr.armed else SIM_SILENCE
    finally:
        if restore_signals:     # (the process keeps its handler to the end: a second SIGINT is no traceback)
            for s, h in old.items():
                signal.signal(s, h)
    log(_stopped(node, stepper))
    return 0


def _stopped(node: Node, stepper: Stepper) -> str:
    """The line the FC ends with: its steps, and what each link and the session refused."""
    said = []
    for name, link in (("HIL", node.hil), ("GCS", node.gcs)):
        n = [(link.foreign, "from others dropped"), (link.bad_packets, "not MAVLink"),
             (link.mavlink1, "MAVLink 1 refused"), (link.excess, "repeated or excess in a datagram")]
        if any(k for k, _ in n):
            said.append(f"{name} link: " + ", ".join(f"{k} {w}" for k, w in n if k))
    if stepper.session.bad:
        said.append(f"{stepper.session.bad} HIL states rejected")
    if stepper.failures:
        said.append(f"{stepper.failures} control steps failed (internal errors)")
    sig = node.gcs.mav.signing
    if sig.secret_key is not None:
        said.append(f"{sig.reject_count} GCS messages refused by signing "
                    f"(unsigned, badly signed or replayed), {sig.goodsig_count} good signatures")
    if node.router.not_for_us:
        said.append(f"{node.router.not_for_us} GCS messages for another system or component")
    t_us = node.commander.flight.t_us
    return (f"fcu: stopped after {stepper.steps} control steps" + (f" (t = {t_us / 1e6:.3f} s)" if t_us is not None
                                                                    else "") + ("; " + "; ".join(said) if said else ""))
