"""The FC's HIL session: which simulator drives it and whether a state follows its clock.

A supervised session with one simulator: the one the FC was started for (`fcu --hil-peer`: nobody
else is ever heard), or else the sender of the first valid state. A state is used only if its
time follows the last one's by at most MAX_STEP_US; anything else is counted and reported
(STATUSTEXT, the first few and then every 1000th), never stepped, except a clock that leaps
forward by up to LEAP_US while disarmed (jMAVSim runs free, at its own pace, until the first
answer): that is said and taken, the vehicle on the ground (a lockstep simulator waits for the
answer to it, and would wait for ever). A new session (another simulator after SIM_SILENCE s of
silence, or the same one with its clock restarted) begins only while the vehicle is disarmed;
armed, the session is kept whatever arrives. Armed, a state from the simulator's address that
does not follow is a sign of another sender there (the simulator died, another process took its
port): it is said once, and until the vehicle disarms only the session's own next step (the last
time plus its step) is taken, so a sender sweeping times cannot land one in the window.

A resent state (the answer was lost or late) is answered again with the same datagram, never
stepped twice; one resent after the vehicle was armed (or disarmed) since its answer is answered
anew, on the state it gave (a simulator that holds its clock until the FC arms: sitl --hold-at).
"""
from __future__ import annotations

from .common import hilcodec, sensorcodec
from .exchange import MAX_STEP_US
from .services.base import R

LEAP_US = 10_000_000        # disarmed, a forward leap up to this is taken (a free-running simulator)
# what judge() says of a state
STEP, RESEND, ANEW, REJECT = "step", "resend", "anew", "reject"


class HilSession:
    """The session's clock (the last state answered, its answer, the step between states), the
    suspicion of another sender, and the counts of what was refused."""

    def __init__(self, node, link, commander):
        self.node, self.link, self.cmdr = node, link, commander
        self.last_tu = None             # the last state's time answered (us), None: no session yet
        self.last_answer = b""
        self.answered_armed = False     # whether the vehicle was armed when it was answered
        self.step_us = None             # the session's step (us)
        self.suspect = False            # armed, a state that did not follow came from its address
        self.leaps = 0
        self.bad = 0

    def reject(self, why: str):
        self.bad += 1
        if self.bad <= 5 or self.bad % 1000 == 0:
            self.node.out.text(f"HIL state rejected ({self.bad} so far): {why}", R.MAV_SEVERITY_ERROR)

    def admit(self, i: int, d: bytes) -> bool:
        """Whether datagram i (d) is from the session's simulator: a good state from another
        sender makes it the session's while disarmed (after a silence: a new session)."""
        link = self.link
        if link.from_peer(i):
            return True
        try:
            st = hilcodec.parse_state(d) or sensorcodec.parse_sensors(d)
        except ValueError:
            st = None
        if st is None or self.cmdr.armed or not link.accept(i):
            return False            # not a good state: it does not make its sender our peer
        self.node.log(f"fcu: simulator at {link.peer[0]}:{link.peer[1]} on the HIL link")
        if self.last_tu is not None:
            self.last_tu = None
            self.cmdr.new_session()
            self.node.out.text(f"New simulator on the HIL link ({link.peer[0]}:{link.peer[1]}): a new session",
                               R.MAV_SEVERITY_WARNING)
        return True

    def fast_allowed(self) -> bool:
        """The fast path is for the session's own steps: not while a sender is suspected (it
        ends with the arming)."""
        if self.suspect and not self.cmdr.armed:
            self.suspect = False
        return not self.suspect

    def answered(self, tu: int, answer: bytes, armed: bool):
        """The state at tu answered with `answer` (sent by the caller)."""
        if self.last_tu is not None and tu > self.last_tu:
            self.step_us = tu - self.last_tu
        self.last_tu, self.last_answer, self.answered_armed = tu, answer, armed

    def resend(self):
        self.link.send_bytes(self.last_answer)

    def judge(self, tu: int, sim_alive: bool) -> str:
        """What to do with a state at tu on the Python path: RESEND the last answer (the same
        state, the same armed state), ANEW (the same state, armed or disarmed since: answered on
        the state it gave), STEP, or REJECT (said)."""
        last, armed = self.last_tu, self.cmdr.armed
        if tu == last:
            return RESEND if self.answered_armed == armed else ANEW
        if last is not None and not (last < tu <= last + MAX_STEP_US):
            if not armed and last < tu <= last + LEAP_US and sim_alive:
                self.leaps += 1
                if self.leaps <= 3 or self.leaps % 1000 == 0:     # (a simulator running free leaps each sample)
                    self.node.out.text(f"Simulator clock leapt {(tu - last) / 1e6:.3f} s forward (disarmed: taken; "
                                       f"{self.leaps} so far)", R.MAV_SEVERITY_INFO)
            elif armed or sim_alive:
                if armed and not self.suspect and self.step_us is not None:
                    self.suspect = True
                    self.node.out.text(f"HIL: a state at {tu / 1e6:.6f} s does not follow {last / 1e6:.6f} s while "
                                       "armed (another sender at the simulator's address?): only the session's "
                                       f"next step (+{self.step_us} us) is taken until disarmed",
                                       R.MAV_SEVERITY_CRITICAL)
                self.reject(f"time {tu / 1e6:.6f} s does not follow {last / 1e6:.6f} s")
                return REJECT
            else:
                self.last_tu = None          # the simulator restarted after a silence: its own clock
                self.cmdr.new_session()
                self.node.out.text(f"Simulator clock restarted at {tu / 1e6:.3f} s: a new session",
                                   R.MAV_SEVERITY_WARNING)
        elif self.suspect and armed and last is not None and tu != last + self.step_us:
            self.reject(f"time {tu / 1e6:.6f} s is not the session's next step {(last + self.step_us) / 1e6:.6f} s")
            return REJECT
        return STEP
