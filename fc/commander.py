"""The commander: it alone decides arming and flight modes, and runs the flight step by step.

Pure: no pymavlink, no sockets. Requests (arm, set a mode, start a mission, take off, go to a
point, a new mission, a setpoint) return a MAV_RESULT and say why they refuse; what happens as it
flies (a text, a leg of the mission reached, a new reference) goes out as events through `emit`,
which the router hands to the services (fc/router.py). The wall clock is `clock`; the
simulation clock is the HIL state's time.

Flight modes (fc/modes.py: PX4's custom-mode layout, so that MAVSDK, QGroundControl and MAVProxy
all read and request them alike); a request the FC does not fly exactly is refused, never mapped:
  HOLD      on the ground: motors idle; in the air: hold the position where HOLD began, or fly
            to the point of a MAV_CMD_DO_REPOSITION and hold there (PX4's Hold)
  MISSION   fly the uploaded mission from its current item; arming in MISSION starts it on the
            same step (as PX4's mission mode does); MAV_CMD_MISSION_START starts it at its
            first item; leaving MISSION pauses it, coming back resumes at the current item; a
            complete mission holds its end until it is started again or its current item set
  OFFBOARD  follow streamed SET_POSITION_TARGET_LOCAL_NED; entered only while setpoints arrive;
            after OFB_LOSS_T s without one, HOLD (PX4's offboard loss)
  TAKEOFF   climb to the takeoff altitude (MIS_TAKEOFF_ALT, or MAV_CMD_NAV_TAKEOFF's), then HOLD
  LAND      descend at LAND_SPEED, disarm on touch-down
  RTL       climb to RTL_RETURN_ALT above home (if lower), fly over the home position, land,
            disarm
Home is where the vehicle stands when the first HIL state arrives, and where it is armed.

The step (on_state; the node's one-kernel fast path for plain timed steps, then Flight.fast_in): the clock, a
pending action begun (a mission, a mode's reference), the reference of the active source, the
controller (fc/control.py); after the answer is sent, after_state: ends of legs, missions,
takeoff and landing, the offboard loss.

Events: ("text", text, severity), ("home",) the home was set, ("reference", t0_us) a new
reference started at t0_us, ("mission_started", first) the mission flies from item first,
("leg", seq) a plain mission flies item seq, ("path_done",) its last leg is flown,
("mission_landed",) it ended in a landing, ("timed", t) a timed mission is at mission time t.
"""
from __future__ import annotations

import math
import time

from . import navigator
from .control import NAMES
from .flight import Flight
from .gaincheck import GainCheck
from .mavconst import (ACCEPTED, DENIED, FAILED, FORCE_DISARM, INFO, TEMPORARILY_REJECTED,  # noqa: F401
                       UNSUPPORTED, WARNING)
from .mission_state import Mission
from .modes import AUTO, HOLD, LAND, MODE_NAMES, OFFBOARD, RTL, TAKEOFF, decode  # noqa: F401
from .setpoints import MinJerkPath
from .trajectory import Trajectory


def _flown(m, src, t: float, h: float) -> bool:
    """Whether src is flown to its end at its time t: a timed mission one step early (its next
    step would be past it: MissionMode.done brakes from its motion there), anything else at it."""
    end = getattr(src, "duration", 0.0)
    if m.running and src is m.traj and type(src) is Trajectory:
        return t + h >= end - 1e-9
    return t >= end


class Commander:
    def __init__(self, params, emit=lambda ev: None, clock=time.monotonic):
        self.params = params
        self.emit = emit
        self.clock = clock
        self.flight = Flight(params, emit, clock)
        self.mission = Mission()      # the mission: its items, current item and progress
        self.modes = navigator.modes()
        self.mode = HOLD
        self.armed = False
        self.pending = None           # action to start on the next HIL step
        self.home_local = (0.0, 0.0, 0.0)
        self.offboard = None
        self.last_sp_wall = None
        self.sp = None
        self.takeoff_alt = None
        self.home_set = False
        self.gain_check = GainCheck(params, self.text)      # the pre-arm check of the gains
        self.arm_checks = [self.flight.mixer.watch(lambda: self.armed), self.flight.est.check]  # + services

    def connect(self, emit):
        """Where the events go (the router, once the services exist): the flight's too."""
        self.emit = self.flight.emit = emit
        self.gain_check.say_if_failing()

    def subscribers(self) -> list:
        """What follows the parameters (their on_params(store), in this order): the flight's
        controller, then the gain check."""
        return [self.flight, self.gain_check]

    def text(self, text: str, severity=INFO):
        self.emit(("text", text, severity))

    # ---------------------------------------------------------------- what it knows
    def origin(self):
        g = self.params.get
        return (g("HOME_LAT") * 1e-7, g("HOME_LON") * 1e-7, g("HOME_ALT"))

    def setpoints_fresh(self) -> bool:
        return self.last_sp_wall is not None and self.clock() - self.last_sp_wall < 1.0

    def landed_state(self) -> str:
        if self.flight.landed:
            return "on_ground"
        if self.mode in (LAND, RTL) and self.flight.source is not None:
            return "landing"
        return "takeoff" if self.mode == TAKEOFF else "in_air"

    # ---------------------------------------------------------------- requests
    def can_change_mission(self):
        if self.mission.running:
            return False, "a mission is being flown"
        return True, ""

    def mission_changed(self, items, traj, t_first, dt):
        self.mission.changed(items, traj, t_first, dt)
        if not items and self.mode == AUTO and not self.armed:
            self.mode = HOLD

    def setpoint(self, sp, now: float):
        """An offboard setpoint (pos, vel, acc, yaw, yaw_rate; None where not given), at wall time now."""
        self.last_sp_wall = now
        self.sp = sp
        if self.offboard is not None and self.mode == OFFBOARD:
            self.offboard.update(self.flight.sim_t, *sp)

    def arm(self, arm: bool, force: bool = False):
        if arm:
            if self.armed:
                return ACCEPTED
            if not self.flight.sim_alive():
                self.text("Arming denied: no simulator on the HIL link", WARNING)
                return TEMPORARILY_REJECTED
            for check in self.arm_checks:
                why = check()
                if why:
                    self.text(f"Arming denied: {why}", WARNING)
                    return DENIED
            if self.mode == AUTO and not self.mission.items:
                self.text("Arming denied: AUTO mode without a mission", WARNING)
                return DENIED
            if self.mode == OFFBOARD and not self.setpoints_fresh():
                self.text("Arming denied: no offboard setpoints", WARNING)
                return DENIED
            if not self.gain_check.ok:
                if force:
                    self.text("Arming forced with gains that fail the pre-arm check", WARNING)
                elif self.params.get("LMI_ARM_CHK"):
                    self.text("Arming denied: " + self.gain_check.text, WARNING)
                    return DENIED
            self.armed = True
            st = self.flight.last_state
            if st is not None:
                self._set_home(st)
            self.text(f"Armed ({NAMES.get(self.params.get('CTRL_TYPE'), '?')}, {MODE_NAMES[self.mode]})")
            if self.mode == AUTO:
                m = self.mission
                if m.finished:              # a mission flown to its end flies again from the start
                    m.cur_seq, m.finished = 0, False
                self.pending = ("mission", m.resume_seq())
            elif self.mode in (OFFBOARD, TAKEOFF, LAND, RTL):
                self.pending = ("mode", self.mode)
            return ACCEPTED
        if not self.armed:
            return ACCEPTED
        if not self.flight.landed and not force:
            self.text("Disarm denied: in the air (use force)", WARNING)
            return DENIED
        self._disarm("Disarmed")
        return ACCEPTED

    def _disarm(self, why):
        self.armed = False
        self.mission.running = False
        self.pending = None
        self.flight.source = None
        if self.mode != AUTO:
            self.mode = HOLD
        self.text(why)

    def request_mode(self, base: int, main: int, sub: int):
        """A mode request in PX4's layout (DO_SET_MODE params 1-3, or SET_MODE split)."""
        mode, why = decode(base, main, sub)
        if mode is None:
            self.text(f"Mode change refused: {why}", WARNING)
            return DENIED
        return self.set_mode(mode)

    def set_mode(self, mode: int):
        name = MODE_NAMES[mode]
        if mode == AUTO and not self.mission.items:
            self.text("MISSION refused: no mission", WARNING)
            return DENIED
        if mode == OFFBOARD and not self.setpoints_fresh():
            self.text("OFFBOARD refused: stream setpoints first", WARNING)
            return DENIED
        if mode in (LAND, RTL) and not self.armed:
            self.text(f"{name} refused: not armed", WARNING)
            return DENIED
        if mode == TAKEOFF:
            if self.mode == TAKEOFF:
                return ACCEPTED
            return self.takeoff(None)
        if mode == self.mode and (mode != AUTO or self.mission.running or not self.armed):
            return ACCEPTED
        self.mode = mode
        self.text(f"Mode {name}")
        if self.armed:
            if mode == AUTO:
                if self.mission.finished:
                    self.text("Mission complete: holding its end (start it again to fly it again)")
                    self.pending = ("mode", HOLD)
                else:
                    self.pending = ("mission", self.mission.resume_seq())
            else:
                self.pending = ("mode", mode)
        return ACCEPTED

    def mission_start(self, first=0.0, last=-1.0):
        """MAV_CMD_MISSION_START: fly the mission from item first (params as sent: floats)."""
        n = len(self.mission.items)
        if not n:
            self.text("Mission start denied: no mission", WARNING)
            return DENIED
        if not (0 <= first < n and first == int(first)):
            self.text(f"Mission start denied: first item {first:g} not in 0..{n - 1}", WARNING)
            return DENIED
        if not (last in (-1, 0, n - 1) or not math.isfinite(last)):
            self.text(f"Mission start denied: last item {last:g}: only the mission's end "
                      f"({n - 1}, or -1) is supported", WARNING)
            return DENIED
        if not self.armed:
            self.text("Mission start denied: not armed", WARNING)
            return DENIED
        self.mode = AUTO
        self.mission.finished = False
        self.mission.cur_seq = int(first)
        self.pending = ("mission", int(first))
        return ACCEPTED

    def set_current(self, seq: int):
        """The mission's current item was set to seq: a mission in flight starts again there, a
        paused or complete one will resume there."""
        m = self.mission
        m.cur_seq = seq
        m.finished = False
        if m.running:
            self.pending = ("mission", seq)

    def takeoff(self, rel_alt):
        """Climb to rel_alt m above home (None: MIS_TAKEOFF_ALT), then HOLD (fc/navigator/takeoff.py)."""
        return self.modes[TAKEOFF].request(self, rel_alt)

    def reposition(self, pos, yaw, speed=None):
        """MAV_CMD_DO_REPOSITION: fly to pos (paper frame; None parts: keep) in HOLD and hold."""
        return self.modes[HOLD].reposition(self, pos, yaw, speed)

    def new_session(self):
        """A new simulator on the HIL link, or the same one restarted (disarmed only: the node
        never begins one while armed): its clock and its vehicle are its own, so the home is
        learnt again from its first state."""
        self.flight.new_session()
        self.home_set = False

    def failsafe(self, action: str, why: str):
        """A failsafe's action (fc/services/failsafe.py): "hold", "rtl", "land" or "disarm",
        said with its reason; nothing when disarmed."""
        if not self.armed:
            return
        if action == "disarm":
            self._disarm(f"{why}: disarmed (failsafe)")
            return
        mode = {"hold": HOLD, "rtl": RTL, "land": LAND}[action]
        self.text(f"{why}: {MODE_NAMES[mode]} (failsafe)", WARNING)
        self.mission.running = False
        self.mode = mode
        self.pending = ("mode", mode)

    def _set_home(self, s):
        self.home_local = (s[0], s[1], s[2])
        self.home_set = True
        self.emit(("home",))

    # ---------------------------------------------------------------- the flight, step by step
    def _begin(self, s):
        """The pending action, at state s: the mode asked for entered (fc/navigator)."""
        kind, arg = self.pending
        self.pending = None
        if kind == "mission":
            self.modes[AUTO].activate(self, s, arg)
            return
        self.mission.running = False
        if kind == "goto":
            self.modes[HOLD].activate(self, s, arg)
        else:
            self.modes[arg].activate(self, s)

    def landing_done(self, s):
        """A landing flown to its end (LAND, RTL, or a mission's): disarmed once on the ground."""
        m = self.mission
        if self.flight.landed:
            if m.running:
                self.emit(("mission_landed",))
                m.running = False
                m.finished = True
            self._disarm("Landed: disarmed")

    def _transitions(self, s):
        """Ends of legs, missions, takeoff and landing; each mode's own checks (the offboard loss)."""
        f = self.flight
        src = f.source
        t = f.ref_time()
        m = self.mission
        if self.modes[self.mode].step(self, s):
            return
        if m.running and isinstance(src, MinJerkPath):
            leg = src.leg_at(t)
            if leg is not None and leg.seq >= 0 and leg.seq != m.cur_seq:
                m.cur_seq = leg.seq
                self.emit(("leg", leg.seq))
        if not _flown(m, src, t, f.h):
            return
        if self.mode in (LAND, RTL) or (m.running and m.land_at_end):
            self.landing_done(s)
        elif self.mode in (TAKEOFF, HOLD):
            self.modes[self.mode].done(self, s, src)
        else:           # a mission flown to its end is the mission's, whatever was asked meanwhile
            self.modes[AUTO].done(self, s, src)

    def on_state(self, time_usec: int, s):
        """One control step at simulation time time_usec; returns (u, armed) to send back.
        The step's bookkeeping follows in after_state(), once u is on its way."""
        self.flight.clock_in(time_usec, s)
        if not self.home_set:
            self._set_home(s)
        if self.armed and self.pending is not None:
            self._begin(s)
        return self.flight.control(s, self.armed), self.armed

    def fast_step(self):
        """The constants of the node's fast path (fc.exchange.fc_exchange) when the next step is a
        plain step of a timed mission (armed, flying its trajectory, nothing pending), else None."""
        f = self.flight
        src = f.source
        if not (self.armed and self.pending is None and type(src) is Trajectory and f.ctrl.started):
            return None
        return (f.ctrl.G, f.ctrl.M, f.ctrl.C, src.X, src.C, src.off, src.Y, f.src_t0_us)

    def after_state(self, time_usec: int, s):
        """The rest of a control step, off the lockstep's critical path: mission progress and
        mode transitions (they act from the next step on)."""
        f = self.flight
        if f.out is not None:
            self._transitions(s)
            m = self.mission
            if m.running and m.traj is not None and f.source is m.traj:
                tm = f.ref_time()
                if tm >= m.traj.duration:
                    m.finished = True
                self.emit(("timed", tm))
