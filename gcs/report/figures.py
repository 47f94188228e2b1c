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

import math
import os
from dataclasses import dataclass, field

import numpy as np

from fc import laws
from fc.param_decl import input_gain
from gcs.report.style import sty
from gcs.analysis.estimate import truth_errors
from sitl.truthlog import rotor_count

INPUTS = (("u_z", "$u_z$ (N)"), ("tau_phi", "$\\tau_\\phi$ (N m)"), ("tau_theta", "$\\tau_\\theta$ (N m)"),
          ("tau_psi", "$\\tau_\\psi$ (N m)"))
SUBS = (("z", "z"), ("phi", "\\phi"), ("theta", "\\theta"), ("psi", "\\psi"))
ZOOM = 0.040            # s of full-rate data in the right-hand panels
START_S = 1.0           # s: the first steps from the start's offset set no scale (said when off it)
ATT_MIN_SPAN = 0.02     # rad: the smallest span of an attitude axis


def min_span(ax, span):
    """Widen ax's y-limits about their middle to at least span (constant data stays a line)."""
    y0, y1 = ax.get_ylim()
    if y1 - y0 < span:
        mid = 0.5 * (y0 + y1)
        ax.set_ylim(mid - span / 2, mid + span / 2)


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


def _laws(c):
    return laws.laws_of(laws.IDS[c]) if c in laws.IDS else []


def _plt():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def _shade(ax, win):
    if win:
        ax.axvspan(win[0], win[1], color="0.9", zorder=0)


def envelope(t, y, bins: int = 1200) -> dict:
    """The mean of y over each of about `bins` equal intervals, with its min and max."""
    t, y = np.asarray(t, float), np.asarray(y, float)
    k = max(1, len(t) // bins)
    n = len(t) // k * k
    T, Y = t[:n].reshape(-1, k), y[:n].reshape(-1, k)
    dt = float(t[1] - t[0]) if len(t) > 1 else 0.0
    return {"t": T.mean(1), "mean": Y.mean(1), "min": Y.min(1), "max": Y.max(1), "every_s": k * dt}


def zoom_start(T: float, win) -> float:
    """Where the full-rate window sits: 1 s into the gusts if they act, else mid-mission."""
    if win and win[0] + 1.0 + ZOOM <= T:
        return win[0] + 1.0
    return max(0.0, T / 2.0)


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
        fig.savefig(p, dpi=110, pil_kwargs={"compress_level": 1})
        plt.close(fig)
        written.append(p)

    def mission(t):
        return (t >= -1e-9) & (t <= T + 1e-9)

    # Fig. 3: disturbances (truth log of the first run; the same seed gives the same gusts)
    d = next((v for v in truths.values() if v is not None), None)
    if d is not None:
        d = d[::20]
        fig, ax = plt.subplots(2, 1, figsize=(9, 5.5), sharex=True)
        for k, lab in (("delta_x", "$\\Delta_x$"), ("delta_y", "$\\Delta_y$"), ("delta_z", "$\\Delta_z$")):
            ax[0].plot(d["t_flight"], d[k], label=lab, lw=0.9)
        for k, lab in (("gust_u", "u"), ("gust_v", "v"), ("gust_w", "w")):
            ax[1].plot(d["t_flight"], d[k], label=lab, lw=0.9)
        ax[0].set_ylabel("force (N)")
        ax[1].set_ylabel("gust (m/s)")
        ax[1].set_xlabel("t (s)")
        note = (summary.gusts or {}).get("note")
        ax[0].set_title(title("disturbances", "Disturbances applied to the vehicle")
                        + ("\n(" + note.split(":")[0] + ")" if note else ""), fontsize=10)
        for a in ax:
            a.legend(loc="upper left", fontsize=8)
            a.grid(alpha=0.3)
            a.set_xlim(0, T)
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

    # Fig. 5: attitude with references, full run and a close-up (one colour per controller)
    fig, ax = plt.subplots(3, 2, figsize=(11, 7), sharex="col", gridspec_kw={"width_ratios": [2, 1]})
    a0, a1 = (win[0], min(win[0] + 10, win[1])) if win else (0, min(10, T))
    for c, L in logs.items():
        if "att_t" not in L:
            continue
        ta = L["att_t"]
        m, mz = mission(ta), (ta >= a0) & (ta <= a1)
        col = sty(c)["color"]
        for i in range(3):
            for j, sel in ((0, m), (1, mz)):
                ax[i, j].plot(ta[sel], L["att"][sel, i], color=col, ls="-", lw=0.9, label=c if (i, j) == (0, 0) else None)
                ax[i, j].plot(ta[sel], L["att_ref"][sel, i], color=col, ls="--", lw=0.7, alpha=0.7)
    for i, n in enumerate(("\\phi", "\\theta", "\\psi")):
        for j in range(2):
            ax[i, j].set_ylabel(f"${n}$ (rad)")
            ax[i, j].grid(alpha=0.3)
            min_span(ax[i, j], ATT_MIN_SPAN)    # float noise (1e-8 rad) drawn as a flat line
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
    for k, (c, L) in enumerate(logs.items()):
        m = mission(L["pos_t"])
        p = L["pos"][m]
        # the first drawn widest: where paths coincide (the gust lap), each stays visible
        ax.plot(p[:, 0], p[:, 1], p[:, 2], **sty(c, lw=0.8 + 1.6 * (n - 1 - k) / max(n - 1, 1),
                                                 alpha=0.85, label=c))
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
        ax.set_ylabel(what.split(" (")[0] + " (normalised, 1/s^2 units of v)")
        ax.set_title(f"{c} {what}")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
        ax.set_xlim(0, T)
        save(fig, f"{c.lower()}_gains.png", top=0.88, bottom=0.15)
    return written


def _fast_figure(plt, save, name, rows, series, T, win, z0, what, out):
    """rows: ((key, label), ...); series: {controller: (t, {key: y})} at full rate. Left: the
    envelope over the mission; right: ZOOM s at full rate. out receives what is drawn."""
    fig, ax = plt.subplots(len(rows), 2, figsize=(12, 2.1 * len(rows) + 0.8), sharex="col",
                           gridspec_kw={"width_ratios": [3, 1]})
    ax = np.atleast_2d(ax)
    every = None
    for c, (t, ys) in series.items():
        st = sty(c)
        zm = (t >= z0) & (t < z0 + ZOOM)
        for i, (key, label) in enumerate(rows):
            y = ys[key]
            if y is None or not np.isfinite(y).any():
                continue
            ev = envelope(t, y)
            every = ev["every_s"]
            ax[i, 0].fill_between(ev["t"], ev["min"], ev["max"], color=st["color"], alpha=0.18, lw=0)
            ax[i, 0].plot(ev["t"], ev["mean"], color=st["color"], ls=st.get("ls", "-"), lw=0.9,
                          label=c if i == 0 else None)
            ax[i, 1].step(t[zm], y[zm], where="post", color=st["color"], lw=0.9)
            out.setdefault(c, {})[key] = {"envelope": ev, "zoom_t": t[zm], "zoom": y[zm]}
    for i, (key, label) in enumerate(rows):
        ax[i, 0].set_ylabel(label)
        ax[i, 1].set_ylabel(label)
        _shade(ax[i, 0], win)
        for j in range(2):
            ax[i, j].grid(alpha=0.3)
        # the scale of the flight, not of its first steps (the PD's 250 N m at t = 0 would make
        # the +-3.5 N m of the rest a flat line): limits from t >= START_S, the start's peak said
        lo, hi, peak = math.inf, -math.inf, None
        for c, (t, ys) in series.items():
            y = ys[key]
            if y is None or not np.isfinite(y).any():
                continue
            late = t >= min(START_S, T / 4)
            if late.any():
                lo, hi = min(lo, np.nanmin(y[late])), max(hi, np.nanmax(y[late]))
            early = ~late & np.isfinite(y)
            if early.any():
                j = int(np.argmax(np.abs(np.where(early, y, 0.0))))
                if peak is None or abs(y[j]) > abs(peak[1]):
                    peak = (t[j], y[j], c)
        if math.isfinite(lo):
            pad = 0.08 * max(hi - lo, 1e-9)
            ax[i, 0].set_ylim(lo - pad, hi + pad)
            min_span(ax[i, 0], 1e-3)
            y0, y1 = ax[i, 0].get_ylim()
            if peak is not None and not y0 <= peak[1] <= y1:
                ax[i, 0].text(0.01, 0.95, f"off scale before {START_S:g} s: {peak[2]} {peak[1]:.3g} at "
                              f"t = {peak[0]:.3f} s", transform=ax[i, 0].transAxes, fontsize=7, va="top")
            out.setdefault("_ylim", {})[key] = ax[i, 0].get_ylim()
    ax[0, 0].legend(fontsize=8, loc="upper right")
    ms = f"{every * 1e3:.0f} ms" if every else "each interval"
    ax[0, 0].set_title(f"{what}: the mean over every {ms} (line) and its min-max (band)", fontsize=10)
    ax[0, 1].set_title(f"{z0:g} s to {z0 + ZOOM:g} s at full rate", fontsize=10)
    ax[-1, 0].set_xlabel("t (s)")
    ax[-1, 1].set_xlabel("t (s)")
    ax[-1, 0].set_xlim(0, T)
    save(fig, name, left=0.07, wspace=0.12, top=0.94)


def sliding(plt, save, exp, data, T, win, z0, out):
    """The sliding variables of the laws that have one, one column pair per controller (their
    units differ), with the band each law settles in."""
    logs = data.logs
    ctrls = [c for c in logs if any(L.SIGMA for L in _laws(c)) and "ctrl" in logs[c]]
    if not ctrls:
        return
    width = max(10.0, 6.5 * len(ctrls))
    fig, ax = plt.subplots(4, 2 * len(ctrls), figsize=(width, 9), sharex="col",
                           gridspec_kw={"width_ratios": [3, 1] * len(ctrls)})
    ax = np.atleast_2d(ax)
    p = exp.full_params()
    for j, c in enumerate(ctrls):
        rep = data.sliding.get(c)
        if rep is not None:
            t, S = rep
            src = "1 kHz, in-process replay identical to the flight"
        else:
            k = logs[c]["ctrl"]
            m = (k["t"] >= 0) & (k["t"] <= T + 1e-9)
            t, S = k["t"][m], np.stack([k[f"sigma_{s}"][m] for s, _ in SUBS], 1)
            src = "telemetry samples (replay not identical)"
        out[c] = {"source": src}
        col = sty(c)["color"]
        for i, (sub, tex) in enumerate(SUBS):
            L = laws.law_for(laws.IDS[c], sub)
            y = S[:, i]
            a, b = ax[i, 2 * j], ax[i, 2 * j + 1]
            if L.SIGMA is None or not np.isfinite(y).any():
                a.text(0.5, 0.5, f"{L.NAME}: no sliding variable", ha="center", transform=a.transAxes)
                continue
            ev = envelope(t, y)
            a.fill_between(ev["t"], ev["min"], ev["max"], color=col, alpha=0.25, lw=0)
            a.plot(ev["t"], ev["mean"], color=col, lw=0.9)
            band = L.band(p, sub, input_gain(p, sub), exp.sitl.step) if hasattr(L, "band") else None
            after = t >= min(2.0, T / 4)
            lim = np.nanmax(np.abs(y[after])) if after.any() else np.nanmax(np.abs(y))
            lim = max(lim, band or 0.0) * 1.3 or 1.0
            a.set_ylim(-lim, lim)       # the band's scale; the reaching phase may leave the plot
            zm = (t >= z0) & (t < z0 + ZOOM)
            b.step(t[zm], y[zm], where="post", color=col, lw=0.9)
            b.set_ylabel(f"${tex}$ ({getattr(L, 'SIGMA_UNIT', {}).get('z' if sub == 'z' else 'angle', '')})", fontsize=9)
            for x in (a, b):
                if band:
                    x.axhspan(-band, band, color="0.85", zorder=0)
                x.grid(alpha=0.3)
            unit = getattr(L, "SIGMA_UNIT", {}).get("z" if sub == "z" else "angle", "")
            a.set_ylabel(f"${tex}$: {L.SIGMA.split(' (')[0].split(' =')[0]} ({unit})", fontsize=9)
            out[c][sub] = {"envelope": ev, "band": band, "ylim": lim, "zoom": y[zm]}
        ax[0, 2 * j].set_title(f"{c} ({'1 kHz replay' if rep is not None else 'telemetry samples'})", fontsize=10)
        ax[0, 2 * j + 1].set_title(f"{c}, {z0:g}-{z0 + ZOOM:g} s", fontsize=10)
        ax[-1, 2 * j].set_xlabel("t (s)")
        ax[-1, 2 * j + 1].set_xlabel("t (s)")
        ax[-1, 2 * j].set_xlim(0, T)
    fig.suptitle("Sliding variables at 1 kHz (an in-process replay identical to the flight, or the "
                 "telemetry's samples where it is not):\nmean over each interval (line), min-max (band), "
                 "the band the law settles in (grey); right: 40 ms at full rate", fontsize=10)
    save(fig, "sliding_variables.png", left=0.9 / width, right=1 - 0.15 / width, top=0.89, bottom=0.07,
         wspace=0.5)
