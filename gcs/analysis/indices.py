"""Error indices (eq. 70) and control energy (eq. 71), declared once and computed from arrays.

    IAE = int |e| dt,  ISE = int |e|^2 dt,  ITAE = int t |e| dt,  ITSE = int t |e|^2 dt
    E_u = int u^T u dt,  u = (u_z, tau_phi, tau_theta, tau_psi)

Each index is an `Index` (name, p, q): the integral of t^q |e|^p over the mission, its unit the
error's to the p times s to the q + 1. `INDICES` is the one list that everything follows: the
in-process runner's compiled scorer (gcs.runs.inprocess: the exponents as arrays), the log
analysis (gcs.analysis.tlog), the campaign metrics, statistics and claims, the CLI's output and
the report's tables. An index of one's own is one declaration in a module named by the
`QUAD_INDICES` variable (comma separated; tests/plugins/toy_index.py), as laws are.

|e| is the Euclidean norm of a group's error vector: attitude (e_phi, e_theta, e_psi) [Table 3]
against ATTITUDE_TARGET, i.e. the outer loop's r_phi, r_theta of eqs. (19), (14) as the paper
defines them ("attitude_filtered": against the command-filtered reference, from CTRL),
altitude e_z [Table 4], translation (e_x, e_y, e_z) [Table 5]. Integrals are trapezoidal over the
samples, with t counted from the start of the mission.
"""
from __future__ import annotations

import importlib
import math
import os
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Index:
    name: str
    p: int          # power of |e|
    q: int          # power of t
    desc: str = ""
    summary: int | None = None    # its place in campaign.md's summary table (None: campaign.json only)

    def unit(self, group: str) -> str:
        u = ERROR_UNIT[group]
        pe = "" if self.p == 1 else f"^{self.p}"
        pt = "" if self.q == 0 else f"^{self.q + 1}"
        return f"{u}{pe} s{pt}"


def _declared():
    out = [Index("IAE", 1, 0, "integral of |e|", summary=1), Index("ISE", 2, 0, "integral of |e|^2", summary=0),
           Index("ITAE", 1, 1, "integral of t |e|"), Index("ITSE", 2, 1, "integral of t |e|^2")]
    for name in [m.strip() for m in os.environ.get("QUAD_INDICES", "").split(",") if m.strip()]:
        mod = importlib.import_module(name)
        out += list(getattr(mod, "INDICES"))
    if len({i.name for i in out}) != len(out):
        raise ImportError("gcs.analysis.indices: an index is declared twice")
    return tuple(out)


INDICES = _declared()
INDEX_NAMES = tuple(i.name for i in INDICES)
BY_NAME = {i.name: i for i in INDICES}
# the groups the indices are computed for (the paper's tables), and the error's unit in each
GROUPS = ("attitude", "altitude", "translation")
ERROR_UNIT = {"attitude": "rad", "attitude_filtered": "rad", "altitude": "m", "translation": "m"}
# E_u = int (u_z^2 + tau_phi^2 + tau_theta^2 + tau_psi^2) dt sums N^2 s (thrust, N) and (N m)^2 s
# (torques, N m), as eq. (71) does: the one way its unit is written.
ENERGY_UNIT = "N^2 s + (N m)^2 s"
# the campaign's metrics: every index of every group, then the energy
METRICS = tuple(f"{g}_{k}" for g in GROUPS for k in INDEX_NAMES) + ("energy",)
# campaign.md's summary: the indices that say they belong there, in their order, each for every
# group, then the energy (the box plots: the first of them, and the energy)
SUMMARY = tuple(f"{g}_{i.name}" for i in sorted((i for i in INDICES if i.summary is not None),
                                                 key=lambda i: i.summary) for g in GROUPS) + ("energy",)
# the exponents of the indices, in order, for the compiled scorer
P_EXP = np.array([i.p for i in INDICES], dtype=np.float64)
Q_EXP = np.array([i.q for i in INDICES], dtype=np.float64)


def index_unit(group: str, index: str) -> str:
    """The unit of an error index: IAE rad s, ISE m^2 s, ITAE m s^2, ITSE m^2 s^2."""
    return BY_NAME[index].unit(group)


# a rotor-level vehicle's runs add how hard their motors were driven (gcs.runs.inprocess: the
# share of steps with a clipped rotor, the motor commands' total variation per second)
# the metrics a realistic vehicle adds to a campaign's rows, when its runs have them: how hard the
# motors were driven, and on sensors the estimate's error
ROTOR_METRICS = {"rotor_saturated_fraction": "share of steps", "motor_command_variation_per_s": "1/s",
                 "estimate_horizontal_rms_m": "m", "estimate_roll_pitch_rms_rad": "rad"}


def metric_unit(metric: str) -> str:
    """The unit of a campaign metric: GROUP_INDEX (attitude_ISE), energy, or a rotor metric."""
    if metric == "energy":
        return ENERGY_UNIT
    if metric in ROTOR_METRICS:
        return ROTOR_METRICS[metric]
    group, _, index = metric.rpartition("_")
    return index_unit(group, index)


def _trapz(y, t):
    y = np.asarray(y, dtype=float)
    t = np.asarray(t, dtype=float)
    if len(t) < 2:
        return 0.0
    return float(np.sum(0.5 * (y[1:] + y[:-1]) * np.diff(t)))


def integrand(ix: Index, t, n1, n2):
    """t^q |e|^p from the norms |e| (n1) and |e|^2 (n2), computed as the four of the paper always
    were (|e|^2 from the squares, not from |e|; t times it), so that their values do not move."""
    w = n2 if ix.p == 2 else (n1 if ix.p == 1 else n1 ** ix.p)
    return w if ix.q == 0 else (t * w if ix.q == 1 else t ** ix.q * w)


def indices(t, e) -> dict:
    """t: N times (s from mission start); e: N x k errors (or N). Returns every declared index."""
    t = np.asarray(t, dtype=float)
    e = np.asarray(e, dtype=float)
    if e.ndim == 1:
        e = e[:, None]
    if len(t) != len(e):
        raise ValueError("indices: t and e lengths differ")
    n2 = np.sum(e * e, axis=1)
    n1 = np.sqrt(n2)
    return {ix.name: _trapz(integrand(ix, t, n1, n2), t) for ix in INDICES}


def energy(t, u) -> float:
    """Eq. (71) from samples u (N x 4) at times t, by the trapezoid rule (the FC's own integral,
    over every 1 kHz step, is fc.control.energy_step)."""
    u = np.asarray(u, dtype=float)
    return _trapz(np.sum(u * u, axis=1), t)


def hover_energy_floor(mass: float, g: float, T: float) -> float:
    """Eq. (71) for hover thrust alone over T seconds: (M g)^2 T."""
    return (mass * g) ** 2 * T


def wrap(a):
    return (np.asarray(a) + math.pi) % (2 * math.pi) - math.pi
