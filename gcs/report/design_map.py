"""design_map.png: the alpha-eps design map of gcs.design.design_map drawn, four panels (the bound
(35) with the gains' norm, the margin, the reach time, and a gain file's certified region)."""
from __future__ import annotations

import numpy as np

from fc.gaincheck import decay
from gcs.design import lmi
from gcs.design.design_map import PAPER_POINT, grid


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

    bound = np.sqrt(grid(m, "synthesis", name, "ultimate_bound_sq"))
    panel(axs[0, 0], bound, f"synthesis ({m['objective_name']}), normalised: bound (35) on ||x|| "
          f"for delta = {d:g}", "sqrt(eps delta / (lambda_min(P) alpha))")
    gn = grid(m, "synthesis", name, "gain_norm")
    Zg = np.ma.masked_invalid(gn.T)
    if Zg.count():
        cs = axs[0, 0].contour(A, E, Zg, levels=[5, 10, 20, 50, 100, 200], colors="w", linewidths=0.8)
        axs[0, 0].clabel(cs, fmt="||K|| %g", fontsize=7)
    panel(axs[0, 1], grid(m, "synthesis", name, "margin_rel"),
          "synthesis: margin t / eps of the certificate", "t / eps", cmap="magma")
    panel(axs[1, 0], grid(m, "synthesis", name, "reach_time"),
          f"synthesis: reach time (36), delta = {d:g}, ||x(0)|| = {m['x0']:g}, gamma = {lmi.GAMMA:g}",
          "T (s); white: T = 0, x(0) already inside", log=False, cmap="cividis")
    gname = next(iter(m["gains"]))
    g = m["gains"][gname]
    panel(axs[1, 1], grid(m, "verification", gname, "margin_rel"),
          f"verification of k = ({g['k1']:g}, {g['k2']:g}) [{gname}]: margin t / eps where certified",
          "t / eps", cmap="magma")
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


