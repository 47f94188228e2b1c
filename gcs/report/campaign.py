"""A campaign's report: campaign.md (its statistics, comparisons and the paper's claims, from
gcs.analysis.campaign) and campaign_boxplots.png."""
from __future__ import annotations

import math
import os

import numpy as np

from fc.common.files import write_atomic
from gcs.analysis.indices import GROUPS, ROTOR_METRICS, SUMMARY, metric_unit
from gcs.analysis import stats
from gcs.report import flagwords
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


def summary_lines(s, res, an, gust_note, claims_note) -> list:
    """What flew, what failed (the runs' flags, counted), the verdicts, and what the seeds can
    detect: built from the campaign's numbers."""
    n = len(s.seeds)
    lines = ["## Summary", "",
             f"**What flew**: `{s.experiment}`: {', '.join(s.controllers)} x {n} gust seeds x {len(s.points)} grid "
             f"point(s) = {res['runs']} runs of {s.duration:g} s"
             + (f"; **{gust_note}**" if gust_note else "") + ".", "",
             "**What failed** (each run's flags from its truth, streamed as it flew; bounds below):", ""]
    bad = []
    for pt, ctrls in (an.get("flags") or {}).items():
        for c, fc in ctrls.items():
            each = {k: v for k, v in fc["flags"].items() if k != "no_gusts"}
            if not each:
                continue
            where = f" [{pt}]" if len(an["flags"]) > 1 else ""
            head = (f"**{c}{where}: failed on {fc['failed']} of {fc['runs']} seeds**" if fc["failed"]
                    else f"{c}{where}: flew every seed, with warnings")
            bad.append(f"- {head}: {flagwords.count_words(fc['runs'], each)}.")
    lines += bad or ["- No run raised a flag."]
    fam = an.get("family") or {}
    lines += ["", "**Verdicts** (the paper's claims; the test and its family below):", ""]
    if claims_note:
        lines += [f"- Not tested: {claims_note}."]
    elif not an["claims"]:
        lines += ["- This experiment has no claims of the paper (or not all their controllers were flown)."]
    else:
        for cl in an["claims"]:
            t = cl["test"]
            pt = f" [{cl['point']}]" if len(an["points"]) > 1 else ""
            fails = "; ".join(f"{k} failed on {v} of {t['n']} seeds" for k, v in cl["failed_runs"].items())
            lines.append(f"- {cl['text']} ({cl['metric']}){pt}: **{cl['verdict']}** (it holds on {t['seeds_holding']} of "
                         f"{t['n']} seeds; {cl['best']} at {t['ratio']:.4g} [{t['ratio_ci95'][0]:.4g}, "
                         f"{t['ratio_ci95'][1]:.4g}] times the best other)" + (f"; {fails}" if fails else "") + ".")
        need = fam.get("seeds_needed")
        lines += ["", f"The family: the {fam['claims']} claims this campaign tests, Holm-corrected at "
                  f"{fam['alpha']:g}; each claim's test: {fam['test']}. With every seed agreeing the smallest p "
                  f"of {n} seeds is 2 / 2^{n} = {stats.smallest_p(n):.2g}; Holm's first threshold is "
                  f"{fam['alpha']:g} / {fam['claims']} = {fam['alpha'] / fam['claims']:.2g}, so a verdict in this "
                  f"family needs at least {need} seeds"
                  + (f": **these {n} cannot give one**; a claim on which every seed agrees says so." if n < need
                     else f"; these {n} can.")]
    lines += ["", f"Flags: {flagwords.BOUNDS}.", ""]
    return lines


def write_report(out_dir, s, res, an, runs, gust_note, claims_note, checks=()) -> list:
    """campaign.md and campaign_boxplots.png into out_dir; s: the campaign (gcs.config.campaign.Campaign)."""
    lines = [f"# Campaign: {s.name}", ""] + summary_lines(s, res, an, gust_note, claims_note)
    lines += ["## How it flew", "",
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
              "the energy of eq. (71), its health (the flags). Statistics over the seeds: mean with its 95 % "
              "confidence interval (Student t), median, standard deviation.", ""]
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
        lines += ["Margin: the seed-paired ln(best other / claimed best); the ratio e^-margin is the claimed best's "
                  "metric over the best other's (below 1: the claim holds on average). p: the claim's test, Holm over "
                  f"the {an['family']['claims']} claims. The pairs: every other controller against the claimed best "
                  f"(median difference, rank-biserial r, Holm p over all {len(an['comparisons'])} pairwise "
                  "comparisons of the campaign: a description, not the claim's test).", "",
                  "| Claim | source | paper | ours: mean [95 % CI] over the seeds | margin [95 % CI] | ratio [95 % CI] | "
                  "seeds holding | p (Holm, claims) | pairs | verdict |",
                  "|---|---|---|---|---|---|---|---|---|---|"]
        for cl in an["claims"]:
            t = cl["test"]
            paper = ", ".join(f"{c} {_f(v)}" for c, v in cl["paper"].items()) or "stated, no value"
            ours = "; ".join(f"{c} {_f(v['mean'])} [{_f(v['ci95'][0])}, {_f(v['ci95'][1])}]"
                             for c, v in cl["ours"].items())
            vs = "; ".join(f"vs {c['b']}: {_f(c['median_difference'])}, r {c.get('rank_biserial', 0):+.2f}, "
                           f"p {_f(c['p_holm'])}" for c in cl["vs"])
            pt = f" [{cl['point']}]" if len(an["points"]) > 1 else ""
            lines.append(md.row(f"{cl['text']} ({cl['metric']}, {metric_unit(cl['metric'])}){pt}", cl["source"],
                                paper, ours, f"{t['margin']:+.3f} [{t['ci95'][0]:+.3f}, {t['ci95'][1]:+.3f}]",
                                f"{t['ratio']:.3g} [{t['ratio_ci95'][0]:.3g}, {t['ratio_ci95'][1]:.3g}]",
                                f"{t['seeds_holding']} of {t['n']}", _f(t["p_holm"]), vs, f"**{cl['verdict']}**"))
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
