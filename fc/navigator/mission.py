"""MISSION (PX4's mission mode): fly the uploaded mission (c.mission, fc/mission_state.py) from
an item: a timed trajectory on its own clock (jumping in time to the item), or a plain mission's
legs at the cruise speed (fc.mission_encoding.plan_plain), climbing first when started on the ground. Its
progress (the legs flown, the clock's waypoints) goes out as the commander's events."""
from __future__ import annotations

from ..control import NAMES
from ..mavconst import INFO
from ..mission_encoding import plan_plain
from ..modes import AUTO
from ..setpoints import MinJerkPath, hold_from
from .base import FlightMode


class MissionMode(FlightMode):
    ID = AUTO

    def activate(self, c, s, first=0):
        f, m = c.flight, c.mission
        g = c.params.get
        on_ground = f.landed
        m.running = m.started = True
        m.finished = False
        m.cur_seq = first
        m.t0_us = f.t_us
        f.energy = 0.0
        c.emit(("mission_started", first))
        m.land_at_end = False
        if m.traj is not None:
            if first > 1:   # MISSION_SET_CURRENT / start from item: jump in time
                m.t0_us -= int((m.t_first + (first - 1) * m.dt) * 1e6)
            f.start(s, m.traj, reset_ctrl=on_ground)
            f.src_t0_us = m.t0_us
            c.text(f"Mission started ({NAMES[g('CTRL_TYPE')]})", INFO)
        else:
            path, land = plan_plain(m.items, (s[0], s[1], s[2]), s[8], c.origin(),
                                    g("MIS_SPEED"), g("LAND_SPEED"), start_seq=first,
                                    takeoff_alt=g("MIS_TAKEOFF_ALT") if on_ground else None,
                                    home_local=c.home_local, rtl_alt=g("RTL_RETURN_ALT"))
            m.land_at_end = land
            f.start(s, path, reset_ctrl=on_ground)
            c.text(f"Mission started: {path.duration:.0f} s of legs", INFO)

    def done(self, c, s, src):
        m = c.mission
        if m.running and isinstance(src, MinJerkPath) and not m.finished:
            m.finished = True
            c.emit(("path_done",))
        elif m.running and src is m.traj and m.traj is not None:
            # a timed mission at its end (the commander calls this on the last step before it):
            # its last point held, reached by braking from the trajectory's own motion there
            # (past its end the trajectory is that point, velocity and acceleration 0: the outer
            # loop's attitude command would step, and with it the filter's r'' and the PD's torque)
            f, T = c.flight, m.traj.duration
            end = m.traj.eval_flat(T - 1e-9)
            m.finished = True
            c.emit(("timed", T))
            # on the mission's clock (the ground station's mission time goes on), from its end
            f.start(s, hold_from(end, s, tuple(end[0:3]), t0=T), reset_ctrl=False, t0_us=m.t0_us)
