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

from . import gaincheck
from .control import NAMES
from .flight import Flight
from .limits import why_not_position, wrap_pi
from .mission import plan_plain
from .modes import AUTO, HOLD, LAND, MODE_NAMES, OFFBOARD, RTL, TAKEOFF, decode  # noqa: F401
from .setpoints import Hold, MinJerkPath, Offboard
from .trajectory import Trajectory
FORCE_DISARM = 21196
CUSTOM_MODE_ENABLED = 1                      # MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
# MAV_RESULT and MAV_SEVERITY values
ACCEPTED, TEMPORARILY_REJECTED, DENIED, UNSUPPORTED, FAILED = 0, 1, 2, 3, 4
ERROR, WARNING, INFO = 3, 4, 6


class Commander:
    def __init__(self, params, emit=lambda ev: None, clock=time.monotonic):
        self.params = params
        self.emit = emit
        self.clock = clock
        self.flight = Flight(params, emit, clock)
        self.items = []               # the mission: its items, and if timed its trajectory
        self.traj = None
        self.t_first = 0.0
        self.dt_wp = 0.0
        self.mode = HOLD
        self.armed = False
        self.running = False          # a mission is being flown
        self.land_at_end = False
        self.pending = None           # action to start on the next HIL step
        self.t0_us = 0
        self.home_local = (0.0, 0.0, 0.0)
        self.offboard = None
        self.last_sp_wall = None
        self.sp = None
        self.takeoff_alt = None
        self.home_set = False
        self.cur_seq = 0              # the mission's current item (where MISSION resumes)
        self.started = False          # the mission has been started since it was uploaded / set
        self.finished = False         # ... and has reached its end
        self.gain_check = gaincheck.check(params.gains())   # the pre-arm check of the gains
        self.arm_checks = []          # the services' own pre-arm checks: () -> a refusal or None

    def connect(self, emit):
        """Where the events go (the router, once the services exist): the flight's too."""
        self.emit = self.flight.emit = emit
        if not self.gain_check["ok"]:
            self.text(self.gain_check["text"], WARNING)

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
    def set_gains(self, params):
        """New parameter values (ValueError if the controller cannot take them); then the pre-arm
        gain check, said when it fails and when it passes again."""
        values = params.gains()
        self.flight.ctrl.set_gains(values)
        was = self.gain_check["ok"]
        self.gain_check = gaincheck.check(values)
        if not self.gain_check["ok"]:
            self.text(self.gain_check["text"], WARNING)
        elif not was:
            self.text(self.gain_check["text"])

    def can_change_mission(self):
        if self.running:
            return False, "a mission is being flown"
        return True, ""

    def mission_changed(self, items, traj, t_first, dt):
        self.items = list(items)
        self.traj = traj
        self.t_first, self.dt_wp = t_first, dt
        self.cur_seq, self.started, self.finished = 0, False, False
        if not items and self.mode == AUTO and not self.armed:
            self.mode = HOLD

    def mission_state(self) -> str:
        """none, not_started, active, paused or complete (MISSION_CURRENT.mission_state)."""
        if not self.items:
            return "none"
        if self.finished:
            return "complete"
        if self.running:
            return "active"
        return "paused" if self.started else "not_started"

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
            if self.mode == AUTO and not self.items:
                self.text("Arming denied: AUTO mode without a mission", WARNING)
                return DENIED
            if self.mode == OFFBOARD and not self.setpoints_fresh():
                self.text("Arming denied: no offboard setpoints", WARNING)
                return DENIED
            if not self.gain_check["ok"]:
                if force:
                    self.text("Arming forced with gains that fail the pre-arm check", WARNING)
                elif self.params.get("LMI_ARM_CHK"):
                    self.text("Arming denied: " + self.gain_check["text"], WARNING)
                    return DENIED
            self.armed = True
            st = self.flight.last_state
            if st is not None:
                self._set_home(st)
            self.text(f"Armed ({NAMES.get(self.params.get('CTRL_TYPE'), '?')}, {MODE_NAMES[self.mode]})")
            if self.mode == AUTO:
                if self.finished:           # a mission flown to its end flies again from the start
                    self.cur_seq, self.finished = 0, False
                self.pending = ("mission", self._resume_seq())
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
        self.running = False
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
        if mode == AUTO and not self.items:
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
        if mode == self.mode and (mode != AUTO or self.running or not self.armed):
            return ACCEPTED
        self.mode = mode
        self.text(f"Mode {name}")
        if self.armed:
            if mode == AUTO:
                if self.finished:
                    self.text("Mission complete: holding its end (start it again to fly it again)")
                    self.pending = ("mode", HOLD)
                else:
                    self.pending = ("mission", self._resume_seq())
            else:
                self.pending = ("mode", mode)
        return ACCEPTED

    def _resume_seq(self):
        return self.cur_seq if 0 <= self.cur_seq < len(self.items) else 0

    def mission_start(self, first=0.0, last=-1.0):
        """MAV_CMD_MISSION_START: fly the mission from item first (params as sent: floats)."""
        n = len(self.items)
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
        self.finished = False
        self.cur_seq = int(first)
        self.pending = ("mission", int(first))
        return ACCEPTED

    def set_current(self, seq: int):
        """The mission's current item was set to seq: a mission in flight starts again there, a
        paused or complete one will resume there."""
        self.cur_seq = seq
        self.finished = False
        if self.running:
            self.pending = ("mission", seq)

    def takeoff(self, rel_alt):
        """Climb to rel_alt m above home (None: MIS_TAKEOFF_ALT), then HOLD."""
        lo, hi = 0.2, 100.0
        g = self.params.get
        if rel_alt is None:
            rel_alt = g("MIS_TAKEOFF_ALT")
        if not (math.isfinite(rel_alt) and lo <= rel_alt <= hi):
            amsl = g("HOME_ALT") + self.home_local[2]
            self.text(f"Takeoff refused: {rel_alt + amsl:.1f} m AMSL is {rel_alt:+.1f} m from home "
                      f"({amsl:.1f} m AMSL), not {lo:g} to {hi:g} m above it (NAV_TAKEOFF param7 is "
                      "AMSL; NaN for MIS_TAKEOFF_ALT)", WARNING)
            return DENIED
        if self.armed and not self.flight.landed:
            self.text("Takeoff refused: already in the air", WARNING)
            return DENIED
        self.takeoff_alt = rel_alt
        if self.mode != TAKEOFF:
            self.text("Mode TAKEOFF")
        self.mode = TAKEOFF
        self.running = False
        if self.armed:
            self.pending = ("mode", TAKEOFF)
        return ACCEPTED

    def reposition(self, pos, yaw, speed=None):
        """MAV_CMD_DO_REPOSITION: fly to pos (paper frame; None parts: keep) in HOLD and hold."""
        if not self.armed or self.flight.landed:
            self.text("Reposition refused: not flying (take off first)", WARNING)
            return DENIED
        s = self.flight.last_state
        tgt = tuple(s[i] if pos[i] is None else pos[i] for i in range(3))
        why = why_not_position(tgt)
        if why is None and not 0.2 <= tgt[2] - self.home_local[2] <= 500:
            why = f"{tgt[2] - self.home_local[2]:.4g} m above home, not 0.2 to 500 m"
        if why is not None:
            self.text(f"Reposition refused: the point is {why}", WARNING)
            return DENIED
        if yaw is not None:
            if not math.isfinite(yaw):
                yaw = None
            else:
                yaw = wrap_pi(yaw)
        if self.mode != HOLD:
            self.text("Mode HOLD")
        self.mode = HOLD
        self.running = False
        self.pending = ("goto", (tgt, yaw, speed))
        return ACCEPTED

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
        self.running = False
        self.mode = mode
        self.pending = ("mode", mode)

    def _set_home(self, s):
        self.home_local = (s[0], s[1], s[2])
        self.home_set = True
        self.emit(("home",))

    # ---------------------------------------------------------------- the flight, step by step
    def _begin(self, s):
        kind, arg = self.pending
        self.pending = None
        f = self.flight
        on_ground = f.landed
        here = (s[0], s[1], s[2])
        g = self.params.get
        if kind == "goto":
            self.running = False
            tgt, yaw, speed = arg
            path = MinJerkPath(here, s[8]).add(tgt, speed or g("MIS_SPEED"), yaw)
            self.flight.start(s, path, reset_ctrl=False)
            return
        if kind == "mission":
            self.running = True
            self.started = True
            self.finished = False
            self.cur_seq = arg
            self.t0_us = f.t_us
            f.energy = 0.0
            self.emit(("mission_started", arg))
            self.land_at_end = False
            if self.traj is not None:
                first = arg
                if first > 1:   # MISSION_SET_CURRENT / start from item: jump in time
                    self.t0_us -= int((self.t_first + (first - 1) * self.dt_wp) * 1e6)
                f.start(s, self.traj, reset_ctrl=on_ground)
                f.src_t0_us = self.t0_us
                self.text(f"Mission started ({NAMES[g('CTRL_TYPE')]})")
            else:
                path, land = plan_plain(self.items, here, s[8], self.origin(),
                                        g("MIS_SPEED"), g("LAND_SPEED"), start_seq=arg,
                                        takeoff_alt=g("MIS_TAKEOFF_ALT") if on_ground else None,
                                        home_local=self.home_local, rtl_alt=g("RTL_RETURN_ALT"))
                self.land_at_end = land
                self.flight.start(s, path, reset_ctrl=on_ground)
                self.text(f"Mission started: {path.duration:.0f} s of legs")
            return
        self.running = False
        mode = arg
        if mode == HOLD:
            if on_ground:
                f.source = None         # idle on the ground
            else:
                self.flight.start(s, Hold(here, s[8]), reset_ctrl=False)
        elif mode == TAKEOFF:
            alt = self.takeoff_alt or g("MIS_TAKEOFF_ALT")
            path = MinJerkPath(here, s[8]).add((s[0], s[1], self.home_local[2] + alt), g("MIS_SPEED"))
            self.flight.start(s, path, reset_ctrl=on_ground)
            self.takeoff_alt = None
        elif mode == LAND:
            path = MinJerkPath(here, s[8]).add((s[0], s[1], -0.3), g("LAND_SPEED"))
            self.flight.start(s, path, reset_ctrl=on_ground)
        elif mode == RTL:
            hx, hy, _ = self.home_local
            up = max(s[2], self.home_local[2] + g("RTL_RETURN_ALT"))
            path = MinJerkPath(here, s[8]).add((s[0], s[1], up), g("MIS_SPEED")) \
                .add((hx, hy, up), g("MIS_SPEED")).add((hx, hy, -0.3), g("LAND_SPEED"))
            self.flight.start(s, path, reset_ctrl=on_ground)
        elif mode == OFFBOARD:
            ob = Offboard(here, s[8])
            if self.sp:
                ob.update(f.sim_t, *self.sp)
            self.offboard = ob
            self.flight.start(s, ob, reset_ctrl=on_ground)

    def _transitions(self, s):
        """Ends of legs, missions, takeoff and landing; the offboard loss failsafe."""
        f = self.flight
        src = f.source
        t = f.ref_time()
        if self.mode == OFFBOARD and src is self.offboard and src is not None:
            if src.last_t is not None and f.sim_t - src.last_t > self.params.get("OFB_LOSS_T"):
                self.text("Offboard setpoints lost: HOLD", WARNING)
                self.mode = HOLD
                self.flight.start(s, Hold((s[0], s[1], s[2]), s[8]), reset_ctrl=False)
            return
        dur = getattr(src, "duration", 0.0)
        if self.running and isinstance(src, MinJerkPath):
            leg = src.leg_at(t)
            if leg is not None and leg.seq >= 0 and leg.seq != self.cur_seq:
                self.cur_seq = leg.seq
                self.emit(("leg", leg.seq))
        if t < dur:
            return
        if self.mode in (LAND, RTL) or (self.running and self.land_at_end):
            if f.landed:
                if self.running:
                    self.emit(("mission_landed",))
                    self.running = False
                    self.finished = True
                self._disarm("Landed: disarmed")
            return
        if self.mode == TAKEOFF:
            self.mode = HOLD
            self.text("Takeoff complete: HOLD")
            self.flight.start(s, Hold(src.end, src.end_yaw), reset_ctrl=False)
        elif self.mode == HOLD and isinstance(src, MinJerkPath):
            self.flight.start(s, Hold(src.end, src.end_yaw), reset_ctrl=False)   # reposition done
        elif self.running and isinstance(src, MinJerkPath) and not self.finished:
            self.finished = True
            self.emit(("path_done",))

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
        """The constants of the node's fast path (fc.node.fc_exchange) when the next step is a
        plain step of a timed mission (armed, flying its trajectory, nothing pending), else None."""
        f = self.flight
        src = f.source
        if not (self.armed and self.pending is None and type(src) is Trajectory and f.ctrl.started):
            return None
        return (f.ctrl.G, f.ctrl.M, src.X, src.C, src.off, src.Y, f.src_t0_us)

    def after_state(self, time_usec: int, s):
        """The rest of a control step, off the lockstep's critical path: mission progress and
        mode transitions (they act from the next step on)."""
        f = self.flight
        if f.out is not None:
            self._transitions(s)
            if self.running and self.traj is not None and f.source is self.traj:
                tm = f.ref_time()
                if tm >= self.traj.duration:
                    self.finished = True
                self.emit(("timed", tm))
