"""`gcs synth` over a grid of alpha and eps: the design space of Proposition 2, as JSON and a PNG.

The numbers come from gcs.lmi.design_map (pure); this module picks the systems (the normalised
double integrator of Table 2, which is also the outer x / y loop's; the angles with their physical
input gain q = 1 / J), the gains to verify (a gain file's: Table 2's by default, inner and outer),
writes DIR/design_map.json and DIR/design_map.png, and prints what it did.
"""
from __future__ import annotations

import json
import math
import os
import sys
import time

import numpy as np

from fc.common.files import configs_dir, write_atomic

from . import lmi

DEFAULT_GAINS = os.path.join(configs_dir(), "gains", "table2.yaml")
PAPER_POINT = (0.89, 0.05)


def grid_gains(path: str) -> dict:
    """The gain pairs of a gain file's k section: {name: (k1, k2, 1.0)} (normalised), one entry
    per distinct pair, named by the loops that fly it ("z, theta, phi, psi", "x", "y")."""
    from sitl.config import load_yaml_mapping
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


def run(alphas, epss, out_dir, objective="min-gain", gain_cap=lmi.GAIN_CAP, delta=1.0, x0=1.0,
        inertia=(1.2, 1.2, 1.2), gains_path=None, delta_source="given", log=print) -> dict:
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
                             "whatever eps (gcs/lmi.py). Points marked not certified are the solver's or the "
                             "margin rule's.")
    os.makedirs(out_dir, exist_ok=True)
    jp = os.path.join(out_dir, "design_map.json")
    from .report import json_safe
    write_atomic(jp, json.dumps(json_safe(m), indent=1).encode())
    pp = os.path.join(out_dir, "design_map.png")
    figure(m, pp)
    log(f"gcs synth: {n} points in {m['wall_seconds']:.1f} s; wrote {jp} and {pp}")
    return m


def _grid(m, layer, name, key):
    rows = m[layer][name]
    return np.array([[(p.get(key) if p.get("feasible", p.get("certified")) else np.nan)
                      if p.get(key) is not None else np.nan for p in row] for row in rows], float)


def figure(m, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import LogNorm
    A, E = np.array(m["alphas"]), np.array(m["epss"])
    name = next(iter(m["systems"]))
    fig, axs = plt.subplots(2, 2, figsize=(13, 10), constrained_layout=True)
    d = m["delta"]

    def panel(ax, Z, title, label, log=True, cmap="viridis"):
        Zm = np.ma.masked_invalid(Z.T)
        if Zm.count() == 0:
            ax.text(0.5, 0.5, "no certified point", transform=ax.transAxes, ha="center")
        else:
            pos = Zm[Zm > 0] if log else Zm
            norm = LogNorm(vmin=float(pos.min()), vmax=float(pos.max())) if log and pos.count() else None
            pc = ax.pcolormesh(A, E, np.ma.masked_where(Zm <= 0, Zm) if not log else Zm,
                               shading="nearest", cmap=cmap, norm=norm)
            fig.colorbar(pc, ax=ax, label=label)
        bad = np.isnan(Z.T)
        if bad.any():
            aa, ee = np.meshgrid(A, E)
            ax.plot(aa[bad], ee[bad], "x", color="tab:red", ms=5, label="not certified")
            ax.legend(loc="upper left", bbox_to_anchor=(0.0, -0.1), fontsize=8, frameon=False)   # below: off the data
        ax.plot(*PAPER_POINT, "*", color="w", mec="k", ms=14)
        ax.annotate(" paper (0.89, 0.05)", PAPER_POINT, fontsize=8)
        ax.set_yscale("log")
        ax.set_xlabel("alpha (1/s)")
        ax.set_ylabel("eps")
        ax.set_title(title, fontsize=10)

    bound = np.sqrt(_grid(m, "synthesis", name, "ultimate_bound_sq"))
    panel(axs[0, 0], bound, f"synthesis ({m['objective_name']}), normalised: bound (35) on ||x|| "
          f"for delta = {d:g}", "sqrt(eps delta / (lambda_min(P) alpha))")
    gn = _grid(m, "synthesis", name, "gain_norm")
    Zg = np.ma.masked_invalid(gn.T)
    if Zg.count():
        cs = axs[0, 0].contour(A, E, Zg, levels=[5, 10, 20, 50, 100, 200], colors="w", linewidths=0.8)
        axs[0, 0].clabel(cs, fmt="||K|| %g", fontsize=7)
    panel(axs[0, 1], _grid(m, "synthesis", name, "margin_rel"),
          "synthesis: margin t / eps of the certificate", "t / eps", cmap="magma")
    panel(axs[1, 0], _grid(m, "synthesis", name, "reach_time"),
          f"synthesis: reach time (36), delta = {d:g}, ||x(0)|| = {m['x0']:g}, gamma = {lmi.GAMMA:g}",
          "T (s); white: T = 0, x(0) already inside", log=False, cmap="cividis")
    gname = next(iter(m["gains"]))
    g = m["gains"][gname]
    panel(axs[1, 1], _grid(m, "verification", gname, "margin_rel"),
          f"verification of k = ({g['k1']:g}, {g['k2']:g}) [{gname}]: margin t / eps where certified",
          "t / eps", cmap="magma")
    from fc.gaincheck import decay
    for i, (n, gg) in enumerate(m["gains"].items()):
        a_max = 2.0 * decay(gg["k1"], gg["k2"])
        if A[0] <= a_max <= A[-1]:
            for ax in (axs[1, 1],):
                ax.axvline(a_max, color=f"C{i}", ls="--", lw=1.2,
                           label=f"{n} ({gg['k1']:g}, {gg['k2']:g}): (34) solvable for alpha < {a_max:.3g}")
        else:
            axs[1, 1].plot([], [], color=f"C{i}", ls="--",
                           label=f"{n} ({gg['k1']:g}, {gg['k2']:g}): alpha < {a_max:.3g}")
    axs[1, 1].legend(loc="upper left", bbox_to_anchor=(0.0, -0.1), fontsize=7, frameon=False)
    fig.suptitle("Proposition 2 over alpha and eps: " + m["objective"], fontsize=11)
    fig.savefig(path, dpi=110)
    plt.close(fig)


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
