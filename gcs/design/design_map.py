"""`gcs synth` over a grid of alpha and eps: the design space of Proposition 2, its numbers.

They come from gcs.design.lmi.design_map (pure); this module picks the systems (the normalised
double integrator of Table 2, which is also the outer x / y loop's; the angles with their physical
input gain q = 1 / J) and the gains to verify (a gain file's: Table 2's by default, inner and
outer), and says its progress; the command writes design_map.json (gcs.link.jsonio) and
design_map.png (gcs.report.design_map).
"""
from __future__ import annotations

import math
import os
import sys
import time

import numpy as np

from fc.common.files import configs_dir
from gcs.design import lmi
from sitl.config import load_yaml_mapping

DEFAULT_GAINS = os.path.join(configs_dir(), "gains", "table2.yaml")
PAPER_POINT = (0.89, 0.05)


def grid_gains(path: str) -> dict:
    """The gain pairs of a gain file's k section: {name: (k1, k2, 1.0)} (normalised), one entry
    per distinct pair, named by the loops that fly it ("z, theta, phi, psi", "x", "y")."""
    g = load_yaml_mapping(path, "gain file", ValueError)
    k = g.get("k")
    if not isinstance(k, dict) or not k:
        raise ValueError(f"{path}: no 'k' section of (k1, k2) per loop")
    by = {}
    for loop, v in k.items():
        if not (isinstance(v, (list, tuple)) and len(v) == 2):
            raise ValueError(f"{path}: k.{loop}: two numbers expected")
        try:
            pair = (float(v[0]), float(v[1]))
        except (TypeError, ValueError):
            raise ValueError(f"{path}: k.{loop}: two numbers expected, got {v!r}") from None
        if not all(math.isfinite(x) for x in pair):
            raise ValueError(f"{path}: k.{loop}: finite numbers expected, got {v!r}")
        by.setdefault(pair, []).append(str(loop))
    return {", ".join(loops): (k1, k2, 1.0) for (k1, k2), loops in by.items()}


def compute(alphas, epss, objective="min-gain", gain_cap=lmi.GAIN_CAP, delta=1.0, x0=1.0,
        inertia=(1.2, 1.2, 1.2), gains_path=None, delta_source="given", log=print) -> dict:
    """The map's numbers (gcs.design.lmi.design_map) over the alpha x eps grid, with progress lines;
    gcs.report.design_map draws it."""
    systems = {"normalised (z, x, y; Table 2's form)": 1.0}
    for name, J in zip(("phi", "theta", "psi"), inertia):
        systems[f"{name} physical (q = 1/{J:g})"] = 1.0 / J
    gains = grid_gains(gains_path or DEFAULT_GAINS)
    n = len(alphas) * len(epss)
    log(f"gcs synth: design map of {len(alphas)} x {len(epss)} points (alpha {alphas[0]:g}..{alphas[-1]:g}, "
        f"eps {epss[0]:g}..{epss[-1]:g}), objective {objective}; gains verified: "
        + "; ".join(f"{k} = ({v[0]:g}, {v[1]:g})" for k, v in gains.items()))
    t0 = time.monotonic()
    last = [t0]

    def progress(done, total):
        now = time.monotonic()
        if now - last[0] >= 2.0 or done == total:
            last[0] = now
            rate = done / max(now - t0, 1e-9)
            log(f"gcs synth: {done}/{total} points, {rate:.0f}/s, ETA {(total - done) / rate:.0f} s")

    m = lmi.design_map(alphas, epss, systems, gains, objective, gain_cap, delta, x0, progress)
    m["delta_source"] = delta_source
    m["wall_seconds"] = time.monotonic() - t0
    m["feasibility_note"] = ("(A, B) is controllable, so some gain satisfies (34) at every alpha, eps > 0; "
                             "given gains satisfy it iff every closed-loop pole decays faster than alpha / 2, "
                             "whatever eps (gcs/design/lmi.py). Points marked not certified are the solver's or the "
                             "margin rule's.")
    log(f"gcs synth: {n} points in {m['wall_seconds']:.1f} s")
    return m


def grid(m, layer, name, key):
    """One layer's values of a map as an alpha x eps array (NaN where not certified)."""
    rows = m[layer][name]
    return np.array([[(p.get(key) if p.get("feasible", p.get("certified")) else np.nan)
                      if p.get(key) is not None else np.nan for p in row] for row in rows], float)


def parse_axis(text: str, name: str, log_spaced: bool):
    """'0.89' -> [0.89]; 'LO:HI:N' -> N points (geometric for eps, linear for alpha)."""
    parts = text.split(":")
    try:
        if len(parts) == 1:
            vals = [float(parts[0])]
        elif len(parts) == 3:
            lo, hi, n = float(parts[0]), float(parts[1]), int(parts[2])
            if not (1 <= n <= 1000) or not hi >= lo:
                raise ValueError
            vals = list(np.geomspace(lo, hi, n) if log_spaced and lo > 0 else np.linspace(lo, hi, n))
        else:
            raise ValueError
    except ValueError:
        print(f"gcs synth: --{name} must be a number or LO:HI:N (1 <= N <= 1000, HI >= LO), got {text!r}",
              file=sys.stderr)
        return None
    if not all(math.isfinite(v) and v > 0 for v in vals):
        print(f"gcs synth: --{name} must be finite numbers > 0, got {text!r}", file=sys.stderr)
        return None
    return [float(v) for v in vals]
