"""The figures drawn from 1 kHz data (gcs.report.figures draws them with the others): signals that
switch every millisecond, the inputs and the sliding variables of the sliding-mode laws, as the
mean over each plotted interval with its min-max band, beside a ZOOM window at full rate."""
from __future__ import annotations

import math

import numpy as np

from fc import laws
from fc.param_decl import input_gain
from gcs.report.style import sty

SUBS = (("z", "z"), ("phi", "\\phi"), ("theta", "\\theta"), ("psi", "\\psi"))
ZOOM = 0.040            # s of full-rate data in the right-hand panels
START_S = 1.0           # s: the first steps from the start's offset set no scale (said when off it)


def _laws(c):
    return laws.laws_of(laws.IDS[c]) if c in laws.IDS else []


def _shade(ax, win):
    if win:
        ax.axvspan(win[0], win[1], color="0.9", zorder=0)


def min_span(ax, span):
    """Widen ax's y-limits about their middle to at least span (constant data stays a line)."""
    y0, y1 = ax.get_ylim()
    if y1 - y0 < span:
        mid = 0.5 * (y0 + y1)
        ax.set_ylim(mid - span / 2, mid + span / 2)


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
        ax[0, 2 * j + 1].set_title(f"{c}: {ZOOM * 1e3:.0f} ms", fontsize=9)
        ax[-1, 2 * j].set_xlabel("t (s)")
        ax[-1, 2 * j + 1].set_xlabel("t (s)")
        ax[-1, 2 * j].set_xlim(0, T)
    fig.suptitle("Sliding variables at 1 kHz (an in-process replay identical to the flight, or the "
                 "telemetry's samples where it is not):\nmean over each interval (line), min-max (band), "
                 f"the band the law settles in (grey); right of each: {z0:g} s and the {ZOOM * 1e3:.0f} ms after it "
                 "at full rate", fontsize=10)
    save(fig, "sliding_variables.png", left=0.9 / width, right=1 - 0.15 / width, top=0.89, bottom=0.07,
         wspace=0.5)
