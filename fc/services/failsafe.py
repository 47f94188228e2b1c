"""The failsafes of lost links, on the wall clock (PX4's commander watches the same two):

  the simulator   no HIL state for SIM_SILENCE (2 s): "Simulator stalled" (CRITICAL), SYS_STATUS
                  reports the sensors unhealthy, arming is refused; in lockstep no simulated time
                  passes meanwhile, so a simulator that comes back (its clock following) flies on
                  as if nothing happened, and that is said too. Armed and silent for
                  COM_HIL_LOSS_T s (0: never), the FC has lost every sensor a real vehicle has:
                  it disarms, as PX4's flight termination stops the motors when no attitude
                  estimate is left. The session is never handed to another sender while armed
                  (fc/node.py).
  the ground      NAV_DLL_ACT (PX4's data-link loss action: 0 none, 1 HOLD, 2 RTL, 3 LAND) after
  station         COM_DL_LOSS_T s without a HEARTBEAT from a ground station (MAV_TYPE_GCS) while
                  armed, except in the modes COM_DLL_EXCEPT exempts (bits: 1 MISSION, 2 HOLD,
                  4 OFFBOARD); "Data link lost" and "Data link regained" are said; the mode is
                  not restored when it comes back (PX4). While NAV_DLL_ACT is set, arming needs a
                  ground station's heartbeat within COM_DL_LOSS_T.
"""
from __future__ import annotations

from ..modes import AUTO, HOLD, OFFBOARD
from ..flight import SIM_SILENCE
from .base import R, Service

DLL_ACTIONS = {1: "hold", 2: "rtl", 3: "land"}
EXCEPT_BITS = {AUTO: 1, HOLD: 2, OFFBOARD: 4}


class Failsafes(Service):
    NAME = "failsafe"
    MESSAGES = {"HEARTBEAT": "heartbeat"}

    def __init__(self, ctx):
        super().__init__(ctx)
        self.last_gcs = None          # wall time of the last ground-station heartbeat
        self.dl_lost = False
        self.dl_exempt_said = False
        self.sim_stalled_at = None    # wall time of the last state when a stall was said
        self.sim_lost_said = False
        ctx.commander.arm_checks.append(self.arm_check)

    def heartbeat(self, m, now):
        if m.type != R.MAV_TYPE_GCS:
            return
        self.last_gcs = now
        if self.dl_lost or self.dl_exempt_said:
            self.dl_lost = self.dl_exempt_said = False
            self.out.text("Data link regained")

    def arm_check(self):
        p = self.ctx.params
        if p.get("NAV_DLL_ACT") and not self._gcs_fresh(self.ctx.clock()):
            return "no ground station heartbeat (NAV_DLL_ACT is set)"
        return None

    def _gcs_fresh(self, now) -> bool:
        return self.last_gcs is not None and now - self.last_gcs <= self.ctx.params.get("COM_DL_LOSS_T")

    def tick(self, now):
        c = self.ctx.commander
        f = c.flight
        p = self.ctx.params
        # the simulator
        last = f.last_hil_wall
        if last is not None and f.t_us is not None:
            silent = now - last
            if silent > SIM_SILENCE and self.sim_stalled_at != last:
                self.sim_stalled_at = last
                self.sim_lost_said = False
                self.out.text(f"Simulator stalled: no HIL state for {silent:.1f} s"
                              + (" (armed: the flight waits with the simulated world)" if c.armed else ""),
                              R.MAV_SEVERITY_CRITICAL)
            elif self.sim_stalled_at is not None and self.sim_stalled_at != last and silent <= SIM_SILENCE:
                self.out.text(f"Simulator back after {last - self.sim_stalled_at:.1f} s without a state")
                self.sim_stalled_at = None
            loss = p.get("COM_HIL_LOSS_T")
            if c.armed and loss > 0 and silent > loss and not self.sim_lost_said:
                self.sim_lost_said = True
                c.failsafe("disarm", f"Simulator lost for {silent:.0f} s (COM_HIL_LOSS_T)")
        # the ground station
        act = p.get("NAV_DLL_ACT")
        if c.armed and act and self.last_gcs is not None and not self.dl_lost and not self._gcs_fresh(now):
            if p.get("COM_DLL_EXCEPT") & EXCEPT_BITS.get(c.mode, 0):
                if not self.dl_exempt_said:     # acted on if the mode changes to one not exempt
                    self.dl_exempt_said = True
                    self.out.text("Data link lost: the mode is exempt (COM_DLL_EXCEPT)", R.MAV_SEVERITY_WARNING)
            else:
                self.dl_lost = True
                c.failsafe(DLL_ACTIONS[act], f"Data link lost for {now - self.last_gcs:.0f} s")
        return now + 0.1
