"""A flight replayed in process at 1 kHz (gcs.runs.inprocess: the same kernels), for what the
telemetry cannot carry: the reference and the sliding variables at every step. A replay is used
only if it reproduces the flight's truth log bit for bit. The orchestrator keeps one `Replays`
per experiment: each run is replayed once, for the promise and the figures alike, and the
replays go when the experiment's report is written (about 68 MB per 500 s run)."""
from __future__ import annotations

import numpy as np

from gcs.runs.inprocess import simulate

COLUMNS = ("px", "py", "pz", "vx", "vy", "vz", "phi", "theta", "psi", "u_z", "tau_phi", "tau_theta", "tau_psi")


class Replays:
    def __init__(self, exp, seed: int, duration: float, items=None):
        self.exp, self.seed, self.duration = exp, seed, duration
        self.items = items if items is not None else exp.items(duration)
        self._done = {}

    def of(self, ctrl: str, truth):
        """ctrl's flight replayed: (t, reference rows of gcs.runs.inprocess.N_REF columns) if it
        reproduces the truth rows (over the mission) bit for bit, else None."""
        key = (ctrl, len(truth))
        if key not in self._done:
            r = simulate(self.exp.sitl, self.exp.params_for(ctrl), self.items, self.duration, seed=self.seed)
            rep = r["truth"]
            n = min(len(rep), len(truth))
            out = None
            if n >= 2 and all(np.array_equal(rep[k][:n], truth[k][:n]) for k in COLUMNS):
                out = rep["t_flight"][:n], r["reference"][:n]
            self._done[key] = out
        return self._done[key]

    def sliding(self, ctrl: str, truth):
        """The sliding variables of ctrl's flight at 1 kHz (t, n x 4), or None."""
        r = self.of(ctrl, truth)
        return None if r is None else (r[0], r[1][:, 6:10])
