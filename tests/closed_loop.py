"""The FC's node (tests/fake_fc.py: no sockets, a fake wall clock) flying the real simulator
(sitl.simulator, configs/sitl.yaml) in closed loop, through the HIL frames both sides pack and
parse, as the node's Python path and the lockstep do it: for the property tests that take values
to their extremes and fly. Every state the FC cannot use is counted (rejected), every answer
the simulator cannot use too (unusable); both should be rare, and neither may raise."""
import math
import os

from fake_fc import FakeFC
from fc.common import hilcodec
from sitl.config import load
from sitl.simulator import Simulator

SITL_YAML = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "configs", "sitl.yaml")


class Loop:
    def __init__(self, params=None, seed=1):
        self.fc = FakeFC(params)
        self.sim = Simulator(load(SITL_YAML), seed=seed)
        self.sim_codec = hilcodec.Codec(1, 25)
        self.fc_codec = hilcodec.Codec(1, 1)
        self.rejected = 0           # states the FC did not take (out of its range)
        self.unusable = 0           # answers the simulator did not take (must stay 0)
        self.steps = 0

    def step(self, n=1):
        fc, sim = self.fc, self.sim
        cmdr, node = fc.cmdr, fc.node
        for _ in range(n):
            frame = self.sim_codec.state(sim.time_usec, sim.state)
            try:
                tu, s = hilcodec.parse_state(frame)
            except ValueError:
                self.rejected += 1
                sim.apply((0.0, 0.0, 0.0, 0.0), cmdr.armed)   # (the simulator would wait; the world goes on)
                continue
            u, armed = cmdr.on_state(tu, s)
            node.after_state(tu, s)
            cmdr.flight.last_hil_wall = fc.clock()
            kind, _ = sim.exchange(self.fc_codec.controls(tu, u, armed), self.sim_codec)
            if kind != 1:
                self.unusable += 1
                sim.apply((0.0, 0.0, 0.0, 0.0), armed)
            self.steps += 1
            fc.clock.t += 0.001             # the wall clock at real time

    def finite(self) -> bool:
        return all(math.isfinite(v) for v in self.sim.state)
