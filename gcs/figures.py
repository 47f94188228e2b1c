"""PNG figures of an experiment, the equivalents of the paper's Figures 3 to 6."""
from __future__ import annotations

import os

from . import analysis

_CYCLE = ("tab:purple", "tab:brown", "tab:pink", "tab:olive", "tab:cyan", "tab:gray")


def sty(c, **over):
    """Line style of a controller (its plug-in's PLOT, fc/laws), with overrides."""
    from fc import laws
    L = laws.BY_NAME.get(c)
    d = dict(L.PLOT) if L is not None else {"ls": "-", "color": _CYCLE[hash(c) % len(_CYCLE)]}
    d.update(over)
    return d


def _laws(c):
    from fc import laws
    return laws.laws_of(laws.IDS[c]) if c in laws.IDS else []


def _plt():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def _shade(ax, win):
    if win:
        ax.axvspan(win[0], win[1], color="0.9", zorder=0)


def make_all(cfg, summary, out_dir) -> list:
    plt = _plt()
    C = summary["controllers"]
    T = summary["duration"]
    win = summary["wind"]["window"] if summary["wind"]["enabled"] else None
    if win and win[0] >= T:
        win = None      # the gust window lies beyond this (short) mission
    logs = {c: analysis.load_tlog(os.path.join(out_dir, r["tlog"])) for c, r in C.items()}
    written = []

    labels = cfg.get("figures") or {}

    def title(key, text):
        return f"{text} ({labels[key]})" if key in labels else text

    def save(fig, name):
        key = name.split(".")[0]
        if key in labels:   # "Fig. 7" -> fig7_paths_3d.png
            name = labels[key].lower().replace(".", "").replace(" ", "") + "_" + name
        p = os.path.join(out_dir, name)
        fig.tight_layout()
        fig.savefig(p, dpi=110)
        plt.close(fig)
        written.append(p)

    # Fig. 3: disturbances (truth log of the first run; the same seed gives the same gusts)
    first = next(iter(C.values()))
    tp = os.path.join(out_dir, first["truth"])
    if os.path.exists(tp):
        from sitl.truthlog import load
        d = load(tp)
        d = d[(d["t_flight"] >= 0) & (d["t_flight"] <= T)][::20]
        fig, ax = plt.subplots(2, 1, figsize=(9, 5.5), sharex=True)
        for k, lab in (("delta_x", "$\\Delta_x$"), ("delta_y", "$\\Delta_y$"), ("delta_z", "$\\Delta_z$")):
            ax[0].plot(d["t_flight"], d[k], label=lab, lw=0.9)
        for k, lab in (("gust_u", "u"), ("gust_v", "v"), ("gust_w", "w")):
            ax[1].plot(d["t_flight"], d[k], label=lab, lw=0.9)
        ax[0].set_ylabel("force (N)")
        ax[1].set_ylabel("gust (m/s)")
        ax[1].set_xlabel("t (s)")
        ax[0].set_title(title("disturbances", "Disturbances applied to the vehicle"))
        for a in ax:
            a.legend(loc="upper left", fontsize=8)
            a.grid(alpha=0.3)
        save(fig, "disturbances.png")

    # Fig. 4: translation errors
    fig, ax = plt.subplots(3, 1, figsize=(9, 7), sharex=True)
    for c, L in logs.items():
        e = L["pos"] - L["ref"]
        for i in range(3):
            ax[i].plot(L["pos_t"], e[:, i], **sty(c, label=c, lw=1.0))
    for i, n in enumerate(("x", "y", "z")):
        ax[i].set_ylabel(f"$e_{n}$ (m)")
        _shade(ax[i], win)
        ax[i].grid(alpha=0.3)
    ax[0].legend(fontsize=8)
    ax[0].set_title(title("translation_errors", "Translational errors") + "; grey: gust window")
    ax[2].set_xlabel("t (s)")
    save(fig, "translation_errors.png")

    # Fig. 5: attitude with references, full run and a close-up in the gust window
    fig, ax = plt.subplots(3, 2, figsize=(11, 7), sharex="col", gridspec_kw={"width_ratios": [2, 1]})
    z0, z1 = (win[0], min(win[0] + 10, win[1])) if win else (0, min(10, T))
    for c, L in logs.items():
        if "att_t" not in L:
            continue
        ta = L["att_t"]
        m = (ta >= z0) & (ta <= z1)
        for i in range(3):
            ax[i, 0].plot(ta, L["att"][:, i], **sty(c, lw=0.9, label=c))
            ax[i, 0].plot(ta, L["att_ref"][:, i], **sty(c, lw=0.7, ls="--", alpha=0.6))
            ax[i, 1].plot(ta[m], L["att"][m, i], **sty(c, lw=0.9))
            ax[i, 1].plot(ta[m], L["att_ref"][m, i], **sty(c, lw=0.7, ls="--", alpha=0.6))
    for i, n in enumerate(("\\phi", "\\theta", "\\psi")):
        ax[i, 0].set_ylabel(f"${n}$ (rad)")
        for j in range(2):
            ax[i, j].grid(alpha=0.3)
        _shade(ax[i, 0], win)
    ax[0, 0].legend(fontsize=8)
    ax[0, 0].set_title(title("attitude", "Attitude (solid) and its reference (dashed)"))
    ax[0, 1].set_title(f"close-up {z0:g}-{z1:g} s")
    ax[2, 0].set_xlabel("t (s)")
    ax[2, 1].set_xlabel("t (s)")
    save(fig, "attitude.png")

    # Fig. 6: 3D paths
    fig = plt.figure(figsize=(7, 6))
    ax = fig.add_subplot(111, projection="3d")
    ref_done = False
    for c, L in logs.items():
        p = L["pos"]
        ax.plot(p[:, 0], p[:, 1], p[:, 2], **sty(c, lw=1.0, label=c))
        if not ref_done:
            r = L["ref"]
            ax.plot(r[:, 0], r[:, 1], r[:, 2], "k--", lw=0.8, label="reference")
            ref_done = True
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_zlabel("z (m)")
    ax.legend(fontsize=8)
    ax.set_title(title("paths_3d", "3D paths"))
    save(fig, "paths_3d.png")

    # control inputs
    fig, ax = plt.subplots(4, 1, figsize=(9, 8), sharex=True)
    for c, L in logs.items():
        if "ctrl" not in L:
            continue
        k = L["ctrl"]
        for i, n in enumerate(("u_z", "tau_phi", "tau_theta", "tau_psi")):
            ax[i].plot(k["t"], k[n], **sty(c, lw=0.6, label=c, ls="-", alpha=0.8))
    for i, n in enumerate(("$u_z$ (N)", "$\\tau_\\phi$ (N m)", "$\\tau_\\theta$ (N m)", "$\\tau_\\psi$ (N m)")):
        ax[i].set_ylabel(n)
        ax[i].grid(alpha=0.3)
        _shade(ax[i], win)
    ax[0].legend(fontsize=8)
    ax[0].set_title("Control inputs (telemetry samples)")
    ax[3].set_xlabel("t (s)")
    save(fig, "control_inputs.png")

    # sliding variables
    sl = [c for c in logs if any(L.SIGMA for L in _laws(c)) and "ctrl" in logs[c]]
    if sl:
        fig, ax = plt.subplots(4, 1, figsize=(9, 8), sharex=True)
        for c in sl:
            k = logs[c]["ctrl"]
            for i, n in enumerate(("z", "phi", "theta", "psi")):
                ax[i].plot(k["t"], k[f"sigma_{n}"], **sty(c, lw=0.6, label=c, ls="-"))
        for i, n in enumerate(("z", "\\phi", "\\theta", "\\psi")):
            ax[i].set_ylabel(f"$\\sigma_{{{n}}}$")
            ax[i].grid(alpha=0.3)
            ax[i].set_xlim(0, min(T, 30))
        ax[0].legend(fontsize=8)
        ax[0].set_title("Sliding variables, first 30 s (" + "; ".join(
            f"{c}: {next(L.SIGMA for L in _laws(c) if L.SIGMA)}" for c in sl) + ")", fontsize=9)
        ax[3].set_xlabel("t (s)")
        save(fig, "sliding_variables.png")
    # the laws' auxiliary outputs (the ASMC's adaptive gains)
    for c in [c for c in logs if any(L.AUX for L in _laws(c)) and "ctrl" in logs[c]]:
        k = logs[c]["ctrl"]
        what = next(L.AUX for L in _laws(c) if L.AUX)
        fig, ax = plt.subplots(1, 1, figsize=(9, 3.5))
        for n in ("z", "phi", "theta", "psi"):
            ax.plot(k["t"], k[f"nu_{n}"], lw=0.8, label=f"$\\hat\\nu_{{{n}}}$")
        _shade(ax, win)
        ax.set_xlabel("t (s)")
        ax.set_ylabel(what.split(" (")[0])
        ax.set_title(f"{c} {what}")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
        save(fig, f"{c.lower()}_gains.png")
    return written
