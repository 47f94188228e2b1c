"""A campaign's report: campaign.md (its statistics, comparisons and the paper's claims, from
gcs.analysis.campaign) and campaign_boxplots.png."""
from __future__ import annotations

import math
import os

import numpy as np

from fc.common.files import write_atomic
from gcs.analysis.indices import GROUPS, ROTOR_METRICS, SUMMARY, metric_unit
from gcs.report import markdown as md
from gcs.report.style import sty


def _f(v):
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "n/a"
    a = abs(v)
    return f"{v:.3e}" if a and (a >= 1e5 or a < 1e-3) else f"{v:.4g}"


def verdicts_across_points(an) -> list:
    """Claim by claim, its verdict at each grid point with the claimed best's mean [95 % CI] and
    the others' (a vehicle axis: how each verdict moves from the ideal vehicle to a realistic one)."""
    pts = list(an["points"])
    if len(pts) < 2 or not an["claims"]:
        return []
    by = {}
    for cl in an["claims"]:
        by.setdefault((cl["text"], cl["metric"]), {})[cl["point"]] = cl
    lines = ["## How each verdict moves across the grid", "",
             "Each claim at each point: its verdict, then the claimed best's mean [95 % CI] over the "
             "seeds and the others'.", ""]
    lines += md.header("Claim (metric)", *pts)
    for (text, metric), at in by.items():
        cells = []
        for pt in pts:
            cl = at.get(pt)
            if cl is None:
                cells.append("not flown")
                continue
            o = cl["ours"]
            order = [cl["best"]] + [c for c in o if c != cl["best"]]
            cells.append(f"**{cl['verdict']}**: " + "; ".join(
                f"{c} {_f(o[c]['mean'])} [{_f(o[c]['ci95'][0])}, {_f(o[c]['ci95'][1])}]" for c in order if c in o))
        lines.append(md.row(f"{text} ({metric}, {metric_unit(metric)})", *cells))
    return lines + [""]


def write_report(out_dir, s, res, an, runs, gust_note, claims_note, checks=()) -> list:
    """campaign.md and campaign_boxplots.png into out_dir; s: the campaign (gcs.config.campaign.Campaign)."""
    lines = [f"# Campaign: {s.name}", "",
             f"Experiment `{s.experiment}`: {', '.join(s.controllers)} x {len(s.seeds)} gust seeds "
             f"({s.seeds[0]}..{s.seeds[-1]}) x {len(s.points)} grid point(s) = {res['runs']} runs of "
             f"{s.duration:g} s, on {res['backend']}; {res['wall_seconds']:.1f} s wall start to finish, "
             f"{res['simulated_seconds_per_wall_second']:.0f} simulated s per wall s"
             + (f" ({res['reused']} runs reused from an earlier run of this campaign)" if res.get("reused") else "") + ".",
             "", "Each run: the in-process loop of the sitl and fc kernels ("
             + (f"at each grid point the vehicle it names ({', '.join(res['vehicles'])}; a rotor-level one "
                "flown through the FC's control allocation, motor outputs on the HIL link), bit for bit the "
                "three-process flight" if res.get("vehicles") else
                f"the rotor-level vehicle {res['vehicle']['name']} ({res['vehicle']['rotors']} rotors with "
                "their motors' lag, from " + res['vehicle']['source'] + ") flown through the FC's control "
                "allocation; bit for bit the three-process flight, motor outputs on the HIL link"
                if res.get("vehicle") else "bit for bit the three-process flight")
             + "), its error indices (eq. 70) streamed at 1 kHz against the reference the FC flies, "
             "the energy of eq. (71). Statistics over the seeds: mean with its 95 % confidence interval "
             "(Student t), median, standard deviation. Comparisons paired by seed: Wilcoxon signed-rank "
             "test, effect size r (matched-pairs rank-biserial, negative: the first has less), p values "
             f"Holm-corrected over all {len(an['comparisons'])} comparisons.", ""]
    if gust_note:
        lines += [f"**Note: {gust_note}.**", ""]
    for pt, ctrls in an["points"].items():
        if len(an["points"]) > 1:
            lines += [f"## Grid point {pt}", ""]
        lines += md.header("Controller", "metric", "unit", "mean [95 % CI]", "median", "std")
        for c, ms in ctrls.items():
            for m in SUMMARY + tuple(m for m in ROTOR_METRICS if m in ms):
                v = ms[m]
                lines.append(md.row(c, m, metric_unit(m), f"{_f(v['mean'])} [{_f(v['ci95'][0])}, {_f(v['ci95'][1])}]",
                                    _f(v["median"]), _f(v["std"])))
        lines.append("")
    lines += ["## The paper's claims", ""]
    if claims_note:
        lines += [f"Not tested: {claims_note}.", ""]
    elif not an["claims"]:
        lines += ["This experiment has no claims of the paper (or not all their controllers were flown).", ""]
    else:
        lines += ["| Claim | source | paper | ours: mean [95 % CI] over the seeds | comparisons (median difference, r, Holm p) | verdict |",
                  "|---|---|---|---|---|---|"]
        for cl in an["claims"]:
            paper = ", ".join(f"{c} {_f(v)}" for c, v in cl["paper"].items()) or "stated, no value"
            ours = "; ".join(f"{c} {_f(v['mean'])} [{_f(v['ci95'][0])}, {_f(v['ci95'][1])}]"
                             for c, v in cl["ours"].items())
            vs = "; ".join(f"vs {c['b']}: {_f(c['median_difference'])}, r {c.get('rank_biserial', 0):+.2f}, "
                           f"p {_f(c['p_holm'])}" for c in cl["vs"])
            pt = f" [{cl['point']}]" if len(an["points"]) > 1 else ""
            lines.append(md.row(f"{cl['text']} ({cl['metric']}, {metric_unit(cl['metric'])}){pt}", cl["source"],
                                paper, ours, vs, f"**{cl['verdict']}**"))
        lines.append("")
    lines += verdicts_across_points(an)
    if checks:
        lines += ["## The same runs over MAVLink", "",
                  "A sample re-flown through three processes (`sitl` + `fc` over MAVLink, as `gcs experiment`): "
                  "the 1 kHz truth logs compared with the in-process runs', the indices scored from them with "
                  "the campaign's, the FC's energy (float32 in its telemetry) with the campaign's.", "",
                  "| run | controller | seed | truth rows | truth bit-identical | indices, worst relative difference | "
                  "energy over MAVLink | campaign energy | equal to float32 |", "|---|---|---|---|---|---|---|---|---|"]
        for c in checks:
            lines.append(f"| {c['id']} | {c['controller']} | {c['seed']} | {c['truth_rows']} | "
                         f"{'yes' if c['truth_bit_identical'] else '**no**'} | {c['indices_worst_relative_difference']:.1e} | "
                         f"{c['energy_mavlink']} | {c['energy_campaign']:.10g} | "
                         f"{'yes' if c['energy_equal_to_float32'] else '**no**'} |")
        lines.append("")
    lines += ["## Files", "", "- `runs.parquet`, `runs.jsonl`: one row per run (pandas: "
              "`pd.read_parquet('runs.parquet')`)", "- `campaign.json`: the statistics, comparisons and claims",
              "- `campaign_boxplots.png`: the distributions over the seeds", ""]
    path = os.path.join(out_dir, "campaign.md")
    write_atomic(path, ("\n".join(lines) + "\n").encode(), fsync=False)
    png = os.path.join(out_dir, "campaign_boxplots.png")
    boxplots(runs, s, png)
    return [path, png]


def boxplots(runs, s, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    ms = SUMMARY[:len(GROUPS)] + ("energy",)     # the first summary index of each group, and the energy
    pts = list(dict.fromkeys(r["point"] for r in runs))
    fig, axs = plt.subplots(len(pts), len(ms), figsize=(4 * len(ms), 3.6 * len(pts)), squeeze=False,
                            constrained_layout=True)
    for i, pt in enumerate(pts):
        for j, m in enumerate(ms):
            ax = axs[i][j]
            data = [[r[m] for r in runs if r["point"] == pt and r["controller"] == c] for c in s.controllers]
            bp = ax.boxplot(data, showmeans=True, patch_artist=True,
                            medianprops={"color": "black", "lw": 1.6},       # seen on a box of any colour
                            meanprops={"marker": "^", "markerfacecolor": "white", "markeredgecolor": "black"})
            ax.set_xticks(range(1, len(s.controllers) + 1), s.controllers)
            for patch, c in zip(bp["boxes"], s.controllers):
                patch.set_facecolor(sty(c).get("color", "tab:blue"))
                patch.set_alpha(0.35)
            for k, (d, c) in enumerate(zip(data, s.controllers)):
                ax.plot(np.full(len(d), k + 1) + np.linspace(-0.12, 0.12, len(d)), d, ".", ms=3,
                        color=sty(c).get("color", "k"))
            ax.set_title(f"{m}" + (f" [{pt}]" if len(pts) > 1 else ""), fontsize=10)
            ax.set_ylabel(metric_unit(m), fontsize=9)
            ax.set_yscale("log")
    fig.suptitle(f"{s.name}: {len(s.seeds)} gust seeds, {s.duration:g} s runs "
                 "(box: quartiles, line: median, triangle: mean)", fontsize=11)
    fig.savefig(path, dpi=100)
    plt.close(fig)
