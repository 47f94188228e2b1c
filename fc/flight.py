"""The flight as it runs: the control loop on the simulator's clock. Pure (no I/O).

It holds what the FC knows of the vehicle (the last HIL state, its time, whether it rests on the
ground), the active reference source (a timed trajectory, minimum-jerk legs, a hold, offboard
setpoints: fc/trajectory.py, fc/setpoints.py), the controller (fc/control.py) and its energy
integral (eq. 71). The commander (fc/commander.py) decides which source flies and when.
"""
from __future__ import annotations

import time

from .airframe import Mixer
from .estimation import Estimation
from .control import FlightController, Output, energy_step
from .setpoints import Offboard
from .trajectory import Trajectory

_energy = getattr(energy_step, "py_func", energy_step)     # eq. (71), one step (plain Python here)
MAX_H = 0.1                   # s: the longest control step (the node's MAX_STEP_US)
SIM_SILENCE = 2.0             # s of wall time without a HIL state: the simulator is away (stalled)
LAND_Z, LAND_VZ = 0.15, 0.2   # m, m/s: on the ground, by an estimate (height above home, climb rate)


class Flight:
    def __init__(self, params, emit=lambda ev: None, clock=time.monotonic):
        self.emit = emit
        self.clock = clock
        self.ctrl = FlightController(params.gains())
        self.mixer = Mixer(params)    # the airframe's motor outputs (none on the paper's vehicle)
        self.est = Estimation(params)     # the estimate, when the simulator sends sensors
        self.t_us = None              # last simulation time seen
        self.last_state = None
        self.landed = True
        self.h = 0.001
        self.last_hil_wall = None     # wall time of the last HIL state (the node sets it)
        self.source = None            # the active reference generator
        self.src_t0_us = 0            # simulation time (us) at which it started
        self.out = None               # the controller's outputs of the last step (fc.control.Output)
        self.u = (0.0, 0.0, 0.0, 0.0)
        self.held = False             # the last step held the command before it (the control clock)
        self.ref_flat = None
        self.energy = 0.0

    @property
    def sim_t(self) -> float:
        return (self.t_us or 0) * 1e-6

    @property
    def ref(self):
        """The reference of the last step: (pos, vel, acc, yaw, yaw', yaw''), paper frame."""
        r = self.ref_flat
        return None if r is None else (r[0:3], r[3:6], r[6:9], r[9], r[10], r[11])

    def ref_time(self) -> float:
        """Seconds since the active reference started (integer microseconds first, so that the
        in-process runner, gcs/runs/inprocess.py, reproduces it bit for bit)."""
        return ((self.t_us or 0) - self.src_t0_us) * 1e-6

    def sim_alive(self) -> bool:
        return self.t_us is not None and self.clock() - (self.last_hil_wall or -1e9) <= SIM_SILENCE

    def on_params(self, store):
        """New parameter values: the controller's gains (ValueError if it cannot take them), the
        airframe's mixer."""
        self.ctrl.set_gains(store.gains())
        self.mixer.on_params(store)
        self.est.on_params(store)

    def new_session(self):
        """Another simulator, or the same one restarted (only while disarmed): its clock is its
        own, so no step is measured across the two (the next h is the last one)."""
        self.t_us = None
        self.last_state = None
        self.est.reset()

    def clock_in(self, time_usec: int, s):
        """A new HIL state: the simulation clock, the step h (at most MAX_H), the state, ground
        contact."""
        if self.t_us is not None and time_usec > self.t_us:
            self.h = min((time_usec - self.t_us) * 1e-6, MAX_H)
        self.t_us = time_usec
        self.last_state = s
        if self.est.sensing:      # an estimate is never exactly on the ground: within its noise
            self.landed = s[2] <= LAND_Z and abs(s[5]) < LAND_VZ
        else:
            self.landed = s[2] <= 1e-3 and abs(s[5]) < 1e-3

    def start(self, s, source, reset_ctrl: bool, t0_us=None):
        """Fly source from now on: the controller starts afresh (on the ground) or keeps its
        memories and restarts its integral surfaces (in the air). t0_us: the simulation time of
        the source's t = 0 (default now; a timed mission's braking keeps the mission's clock)."""
        self.source = source
        self.src_t0_us = (self.t_us or 0) if t0_us is None else int(t0_us)
        self.emit(("reference", self.src_t0_us))   # the streams sample the reference's clock from its t = 0
        if reset_ctrl:
            self.ctrl.reset(s)
        else:
            self.ctrl.reanchor()

    def control(self, s, armed: bool):
        """The controller on the active source's reference, on the control clock (FC_CTRL_RATE);
        u (zero when idle; the last one held between the clock's ticks: held is then True)."""
        out = None
        u = (0.0, 0.0, 0.0, 0.0)
        self.held = False
        if armed and self.source is not None:
            src = self.source
            if type(src) is Offboard:
                src.step(self.h)
            if type(src) is Trajectory:
                rf = src.eval_flat(self.ref_time())
            else:
                (rx, ry, rz), (rxd, ryd, rzd), (rxdd, rydd, rzdd), rpsi, rpsid, rpsidd = src.eval(self.ref_time())
                rf = (rx, ry, rz, rxd, ryd, rzd, rxdd, rydd, rzdd, rpsi, rpsid, rpsidd)
            out = self.ctrl.on_clock(s, rf, self.t_us, self.h)
            self.ref_flat = rf
            if out is None:         # between two ticks: the last command held
                self.held = True
                self.energy = _energy(self.energy, self.u, self.h)
                return self.u
            self.energy = _energy(self.energy, out.o, self.h)
            u = out.u
        self.u, self.out = u, out
        return u

    def fast_in(self, tu: int, s, rf, o, energy):
        """The bookkeeping of a step that the fast path computed (its energy integral too; o None:
        a step that held the last command)."""
        self.clock_in(tu, s)
        self.est.t = tu * 1e-6
        self.ref_flat = rf
        self.energy = energy
        self.held = o is None
        if o is not None:
            out = self.out = Output(o)
            self.u = out.u
