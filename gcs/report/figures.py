"""PNG figures of an experiment: the equivalents of the paper's Figures 3 to 6, the control inputs
and the sliding variables.

Every figure covers the mission, [0, T] of mission time, not the hold after it. The signals that
switch at 1 kHz (the inputs and the sliding variables of the sliding-mode laws) are drawn from
1 kHz data, because 50 Hz telemetry aliases them (an input alternating +-7 N m every millisecond
shows as a constant): the inputs from the truth log, the sliding variables from an in-process
replay of the flight (the same kernels; used only if it reproduces the truth log bit for bit, else
the telemetry samples, and the figure says which). They are drawn as the mean over each plotted
interval with its min-max band, beside a 40 ms window at full rate.
"""
from __future__ import annotations

import os
from dataclasses import dataclass, field

import numpy as np

from gcs.report.fast_figures import (ZOOM, _fast_figure, _laws, _shade, envelope, min_span,  # noqa: F401 (ZOOM,
                                     sliding, zoom_start)                                         # envelope: re-exported)
from gcs.report.style import sty
from gcs.analysis.estimate import truth_errors
from sitl.truthlog import rotor_count

INPUTS = (("u_z", "$u_z$ (N)"), ("tau_phi", "$\\tau_\\phi$ (N m)"), ("tau_theta", "$\\tau_\\theta$ (N m)"),
          ("tau_psi", "$\\tau_\\psi$ (N m)"))
ATT_MIN_SPAN = 0.02     # rad: an attitude axis whose data move by less than NOISE (float32 noise) spans this
NOISE = 1e-6            # rad: so its noise is a flat line; data that move more (a yaw chattering by 1e-4 rad)
MOVING_MIN_SPAN = 1e-5  # are drawn moving, down to this span; below SMALL_SPAN rad the panel says its span
SMALL_SPAN = 0.01


SHOWS = {"disturbances": "the gust and its force on the vehicle, from the truth log",
         "translation_errors": "the position errors e_x, e_y, e_z",
         "attitude": "roll, pitch and yaw with the outer loop's command, and a close-up",
         "paths_3d": "the paths in 3D beside the reference",
         "control_inputs": "thrust and torques as applied, at 1 kHz",
         "motor_commands": "each motor's command as applied, at 1 kHz",
         "rotor_speeds": "each rotor's speed, at 1 kHz",
         "sliding_variables": "each law's sliding variables at 1 kHz with the band it settles in"}


def what_it_shows(name: str, labels: dict) -> str:
    """A figure file's content, and the paper's figure it stands for (labels: the config's
    `figures:`), for the report's list of figures."""
    key = name[:-4]
    for k in labels:
        if key.endswith("_" + k):
            key = k
    if key.endswith("_gains"):
        return f"{key[:-6].upper()}'s adaptive gains (eq. 66)"
    what = SHOWS.get(key, key.replace("_", " "))
    return what + (f" (the paper's {labels[key]})" if key in labels else " (no counterpart in the paper's "
                   "figures for this experiment)" if labels else "")


def stacked_widths(n: int) -> list:
    """Line widths for n series drawn in turn, the first widest: where two runs coincide, the one
    drawn first shows around the one drawn over it."""
    return [0.8 + 1.6 * (n - 1 - k) / max(n - 1, 1) for k in range(n)]


def robust_limits(ax, spans: dict, failed: set) -> dict:
    """y-limits from the runs that did not fail (spans: run -> (min, max) drawn), so that a failed
    run's excursions do not flatten the others; returns the failed runs off that scale."""
    good = [v for c, v in spans.items() if c not in failed]
    if not good or len(good) == len(spans):
        return {}
    lo, hi = min(v[0] for v in good), max(v[1] for v in good)
    pad = 0.08 * max(hi - lo, 1e-9)
    ax.set_ylim(lo - pad, hi + pad)
    y0, y1 = ax.get_ylim()
    return {c: v for c, v in spans.items() if c in failed and (v[0] < y0 or v[1] > y1)}


def proportional_gust(d, wind: dict):
    """c if the force is c times the gust on every axis (the same c, no air-relative term): then
    the two panels of Fig. 3 would be one curve drawn twice. None otherwise."""
    cs = wind.get("drag_coeff") or []
    if not cs or len(set(float(x) for x in cs)) != 1 or float(wind.get("relative", 0.0)) != 0.0:
        return None
    c = float(cs[0])
    if c <= 0:
        return None
    for f, g in (("delta_x", "gust_u"), ("delta_y", "gust_v"), ("delta_z", "gust_w")):
        if not np.allclose(d[f], c * d[g], rtol=1e-9, atol=1e-12):
            return None
    return c


def clipped_texts(fig) -> list:
    """The texts of fig (titles, labels, legends, notes) that reach outside the figure: cut off in
    the PNG. A list of the texts; empty when everything shows."""
    fig.canvas.draw()
    r = fig.canvas.get_renderer()
    W, H = fig.bbox.width, fig.bbox.height
    texts = list(fig.texts) + ([fig._suptitle] if fig._suptitle is not None else [])
    for a in fig.axes:
        texts += [a.title, a._left_title, a._right_title, a.xaxis.label, a.yaxis.label] + list(a.texts)
        if a.get_legend() is not None:
            texts += list(a.get_legend().get_texts())
    out = []
    for t in texts:
        if not t.get_visible() or not t.get_text().strip():
            continue
        b = t.get_window_extent(r)
        if b.x0 < -1 or b.y0 < -1 or b.x1 > W + 1 or b.y1 > H + 1:
            out.append(t.get_text())
    return out


def axes_record(fig) -> list:
    """What each 2D axes of fig shows: its limits and each line's data (for the tests)."""
    out = []
    for a in fig.axes:
        if a.name != "rectilinear":
            continue
        lines = [(np.asarray(ln.get_xdata(), float), np.asarray(ln.get_ydata(), float)) for ln in a.get_lines()]
        for col in a.collections:           # the min-max bands (fill_between), not the shaded spans
            if type(col).__name__ in ("PolyCollection", "FillBetweenPolyCollection"):
                for path in col.get_paths():
                    v = np.asarray(path.vertices, float)
                    if len(v):
                        lines.append((v[:, 0], v[:, 1]))
        out.append({"ylim": a.get_ylim(), "xlim": a.get_xlim(), "ylabel": a.get_ylabel(), "lines": lines})
    return out


def _plt():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


@dataclass
class FigureData:
    """What the figures draw, made by the orchestrator (gcs.runs.experiment): each run's telemetry
    log (gcs.analysis.tlog.load_tlog), its 1 kHz truth rows over the mission (or None), and its
    sliding variables at 1 kHz from the in-process replay that reproduced the flight (t, n x 4;
    None: the telemetry's samples are drawn instead)."""
    logs: dict
    truths: dict
    sliding: dict = field(default_factory=dict)


def make_all(exp, summary, out_dir, data: FigureData, plotted: dict | None = None) -> list:
    """Write every figure into out_dir; `plotted`, if given, receives the data drawn (for tests)."""
    plt = _plt()
    P = plotted if plotted is not None else {}
    T = summary.duration
    win = summary.wind["window"] if summary.wind["enabled"] else None
    if win and win[0] >= T:
        win = None      # the gust window lies beyond this (short) mission
    logs, truths = data.logs, data.truths
    written = []
    labels = exp.figures or {}
    z0 = zoom_start(T, win)

    def title(key, text):
        return f"{text} ({labels[key]})" if key in labels else text

    def save(fig, name, **margins):
        """Fixed margins (a computed tight layout costs a quarter of the figures' time) and a
        light PNG compression."""
        key = name.split(".")[0]
        if key in labels:   # "Fig. 7" -> fig7_paths_3d.png
            name = labels[key].lower().replace(".", "").replace(" ", "") + "_" + name
        p = os.path.join(out_dir, name)
        fig.subplots_adjust(**{"left": 0.08, "right": 0.98, "top": 0.93, "bottom": 0.08, "hspace": 0.25,
                               "wspace": 0.22, **margins})
        if plotted is not None:
            P.setdefault("axes", {})[name] = axes_record(fig)
            P.setdefault("clipped", {})[name] = clipped_texts(fig)
        fig.savefig(p, dpi=110, pil_kwargs={"compress_level": 1})
        plt.close(fig)
        written.append(p)

    def mission(t):
        return (t >= -1e-9) & (t <= T + 1e-9)

    # Fig. 3: disturbances (truth log of the first run; the same seed gives the same gusts)
    d = next((v for v in truths.values() if v is not None), None)
    if d is not None:
        d = d[::20]
        note = (summary.gusts or {}).get("note")
        ttl = (title("disturbances", "Disturbances applied to the vehicle")
               + ("\n(" + note.split(":")[0] + ")" if note else ""))
        c = proportional_gust(d, summary.wind)
        if c is not None:       # Delta = c gust on every axis: one panel, the gust on its own scale
            fig, a = plt.subplots(1, 1, figsize=(9, 4))
            for k, lab in (("delta_x", "$\\Delta_x$ (u)"), ("delta_y", "$\\Delta_y$ (v)"), ("delta_z", "$\\Delta_z$ (w)")):
                a.plot(d["t_flight"], d[k], label=lab, lw=0.9)
            a.set_ylabel("force (N)")
            a.set_xlabel("t (s)")
            g = a.secondary_yaxis("right", functions=(lambda f, c=c: f / c, lambda v, c=c: v * c))
            g.set_ylabel("gust (m/s)")
            a.set_title(ttl + f"\nDelta = {c:g} N/(m/s) x gust on every axis: one curve per axis, both scales",
                        fontsize=10)
            a.legend(loc="upper left", fontsize=8)
            a.grid(alpha=0.3)
            a.set_xlim(0, T)
            P["disturbances_panels"] = 1
            save(fig, "disturbances.png", top=0.84, bottom=0.13, right=0.92)
        else:
            fig, ax = plt.subplots(2, 1, figsize=(9, 5.5), sharex=True)
            for k, lab in (("delta_x", "$\\Delta_x$"), ("delta_y", "$\\Delta_y$"), ("delta_z", "$\\Delta_z$")):
                ax[0].plot(d["t_flight"], d[k], label=lab, lw=0.9)
            for k, lab in (("gust_u", "u"), ("gust_v", "v"), ("gust_w", "w")):
                ax[1].plot(d["t_flight"], d[k], label=lab, lw=0.9)
            ax[0].set_ylabel("force (N)")
            ax[1].set_ylabel("gust (m/s)")
            ax[1].set_xlabel("t (s)")
            ax[0].set_title(ttl, fontsize=10)
            for a in ax:
                a.legend(loc="upper left", fontsize=8)
                a.grid(alpha=0.3)
                a.set_xlim(0, T)
            P["disturbances_panels"] = 2
            save(fig, "disturbances.png", top=0.88, bottom=0.1)

    # Fig. 4: translation errors (on sensors: the true position's, which the indices score; the
    # telemetry's position is the FC's estimate)
    sensing = getattr(exp.sitl, "sensors", None) is not None
    fig, ax = plt.subplots(3, 1, figsize=(9, 7), sharex=True)
    for c, L in logs.items():
        if sensing and truths.get(c) is not None:
            te, e = truth_errors(L, truths[c], T)
        else:
            m = mission(L["pos_t"])
            te, e = L["pos_t"][m], L["pos"][m] - L["ref"][m]
        for i in range(3):
            ax[i].plot(te, e[:, i], **sty(c, label=c, lw=1.0))
    for i, n in enumerate(("x", "y", "z")):
        ax[i].set_ylabel(f"$e_{n}$ (m)")
        _shade(ax[i], win)
        ax[i].grid(alpha=0.3)
    ax[0].legend(fontsize=8)
    ax[0].set_title(title("translation_errors", "Translational errors")
                    + (" of the true position (the FC flew its estimate)" if sensing else "")
                    + ("; grey: gust window" if win else ""), fontsize=10 if sensing else None)
    ax[2].set_xlabel("t (s)")
    ax[2].set_xlim(0, T)
    save(fig, "translation_errors.png")

    # Fig. 5: attitude with references, full run and a close-up (one colour per controller; the
    # first drawn widest, so that coinciding runs each stay visible; the scale of the runs that
    # flew, a failed run's excursions beyond it said in the panel)
    fig, ax = plt.subplots(3, 2, figsize=(11, 7), sharex="col", gridspec_kw={"width_ratios": [2, 1]})
    a0, a1 = (win[0], min(win[0] + 10, win[1])) if win else (0, min(10, T))
    drawn = [c for c, L in logs.items() if "att_t" in L]
    widths = stacked_widths(len(drawn))
    failed = {c for c in drawn if c in summary.controllers and summary.controllers[c].failed}
    span = {}
    for k, c in enumerate(drawn):
        L = logs[c]
        ta = L["att_t"]
        m, mz = mission(ta), (ta >= a0) & (ta <= a1)
        col = sty(c)["color"]
        for i in range(3):
            for j, sel in ((0, m), (1, mz)):
                ax[i, j].plot(ta[sel], L["att"][sel, i], color=col, ls="-", lw=widths[k], alpha=0.9,
                              label=c if (i, j) == (0, 0) else None)
                ax[i, j].plot(ta[sel], L["att_ref"][sel, i], color=col, ls="--", lw=0.7, alpha=0.7)
                if sel.any():
                    y = np.concatenate([L["att"][sel, i], L["att_ref"][sel, i]])
                    span.setdefault((i, j), {})[c] = (float(np.nanmin(y)), float(np.nanmax(y)))
    P["attitude_widths"] = dict(zip(drawn, widths))
    for i, n in enumerate(("\\phi", "\\theta", "\\psi")):
        for j in range(2):
            ax[i, j].set_ylabel(f"${n}$ (rad)")
            ax[i, j].grid(alpha=0.3)
            off = robust_limits(ax[i, j], span.get((i, j), {}), failed)
            sp = span.get((i, j), {}).values()
            moves = bool(sp) and max(v[1] for v in sp) - min(v[0] for v in sp) > NOISE
            min_span(ax[i, j], MOVING_MIN_SPAN if moves else ATT_MIN_SPAN)
            y0, y1 = ax[i, j].get_ylim()
            if y1 - y0 < SMALL_SPAN:
                ax[i, j].text(0.99, 0.95, f"the panel spans {1e3 * (y1 - y0):.2g} mrad", ha="right", va="top",
                              transform=ax[i, j].transAxes, fontsize=7)
            if off:
                ax[i, j].text(0.01, 0.04, "off scale (failed): " + "; ".join(
                    f"{c} {lo:.2f} .. {hi:.2f} rad" for c, (lo, hi) in off.items()),
                    transform=ax[i, j].transAxes, fontsize=7, va="bottom",
                    bbox={"facecolor": "white", "alpha": 0.75, "lw": 0, "pad": 1})
            P.setdefault("attitude_off_scale", {})[(i, j)] = off
        _shade(ax[i, 0], win)
    ax[0, 0].legend(fontsize=8)
    ax[0, 0].set_title(title("attitude", ("The FC's attitude estimate" if sensing else "Attitude")
                             + " (solid) and the outer loop's command (dashed); one colour per controller"),
                       fontsize=10)
    ax[0, 1].set_title(f"close-up {a0:g}-{a1:g} s", fontsize=10)
    for j in range(2):
        ax[2, j].set_xlabel("t (s)")
    ax[2, 0].set_xlim(0, T)
    save(fig, "attitude.png", left=0.085, wspace=0.3)

    # Fig. 6: 3D paths
    fig = plt.figure(figsize=(7, 6))
    ax = fig.add_subplot(111, projection="3d")
    if logs:
        L = next(iter(logs.values()))
        m = mission(L["pos_t"])
        r = L["ref"][m]
        ax.plot(r[:, 0], r[:, 1], r[:, 2], "k--", lw=0.8, label="reference", zorder=10)
    n = len(logs)
    widths = stacked_widths(n)
    for k, (c, L) in enumerate(logs.items()):
        m = mission(L["pos_t"])
        p = L["pos"][m]
        # the first drawn widest: where paths coincide (the gust lap), each stays visible
        ax.plot(p[:, 0], p[:, 1], p[:, 2], **sty(c, lw=widths[k], alpha=0.85, label=c))
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_zlabel("z (m)")
    ax.legend(fontsize=8)
    ax.set_title(title("paths_3d", "3D paths"))
    save(fig, "paths_3d.png", left=0.02, right=0.95, top=0.92, bottom=0.05)

    _fast_figure(plt, save, "control_inputs.png", INPUTS,
                 {c: (d["t_flight"], {k: d[k] for k, _ in INPUTS}) for c, d in truths.items() if d is not None},
                 T, win, z0, "Control inputs applied (truth log, 1 kHz)", P.setdefault("control_inputs", {}))
    n_rot = max((rotor_count(d) for d in truths.values() if d is not None), default=0)
    for name, col, label, what in (("motor_commands.png", "cmd", "motor {} (0..1)", "Motor commands as applied"),
                                   ("rotor_speeds.png", "w", "rotor {} (rad/s)", "Rotor speeds")):
        rows = [(f"{col}_{i}", label.format(i)) for i in range(1, n_rot + 1)]      # rotor-level only
        if rows:
            _fast_figure(plt, save, name, rows, {c: (d["t_flight"], {k: d[k] for k, _ in rows})
                                                 for c, d in truths.items() if d is not None},
                         T, win, z0, f"{what} (truth log, 1 kHz)", P.setdefault(name[:-4], {}))
    sliding(plt, save, exp, data, T, win, z0, P.setdefault("sliding_variables", {}))
    # the laws' auxiliary outputs (the ASMC's adaptive gains): smooth, telemetry samples suffice
    for c in [c for c in logs if any(L.AUX for L in _laws(c)) and "ctrl" in logs[c]]:
        k = logs[c]["ctrl"]
        m = mission(k["t"])
        what = next(L.AUX for L in _laws(c) if L.AUX)
        fig, ax = plt.subplots(1, 1, figsize=(9, 3.5))
        for n in ("z", "phi", "theta", "psi"):
            ax.plot(k["t"][m], k[f"nu_{n}"][m], lw=0.8, label=f"$\\hat\\nu_{{{n}}}$")
        _shade(ax, win)
        ax.set_xlabel("t (s)")
        ax.set_ylabel("$\\hat\\nu$ (1/s$^2$ of v)")
        ax.set_title(f"{c} {what}, in the normalised input v's units")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
        ax.set_xlim(0, T)
        save(fig, f"{c.lower()}_gains.png", top=0.88, bottom=0.15)
    return written


