"""A sensitivity analysis's report: sensitivity.json (everything), sensitivity.md (the space, per
claim what decides it and its verdict over the space), sensitivity_morris.png (which factor moves
which claim: Morris mu*, each claim's row over its largest) and sensitivity_sobol.png (total
Sobol indices of the claims' margins)."""
from __future__ import annotations

import math
import os

import numpy as np

from fc.common.files import write_atomic
from gcs.link.jsonio import write_json
from gcs.report import flagwords
from gcs.report import markdown as md


def _r(reading: dict, factors) -> str:
    """A reading, its factors away from default only."""
    d = {f["name"]: f["default"] for f in factors}
    diff = [f"{k} {v:.3g}" for k, v in reading.items() if abs(v - d.get(k, v)) > 1e-12]
    return ", ".join(diff) or "ours (every factor at default)"


def _ci(c) -> str:
    return f"{c['margin']:+.3f} [{c['ci95'][0]:+.3f}, {c['ci95'][1]:+.3f}]"


def _share(s) -> str:
    h = s["holds"]
    return f"{h['share']:.0%} [{h['ci95'][0]:.0%}, {h['ci95'][1]:.0%}] of {s['points']}"


def space_lines(res) -> list:
    out = ["## The space", "",
           f"{len(res['factors'])} open constants, each over its plausible range (sampled uniformly, in its "
           "logarithm where marked); ours is the value the experiments fly. "
           f"Seeds {res['seeds'][0]}-{res['seeds'][-1]} ({len(res['seeds'])}, the same at every point), "
           f"{res['duration']:g} s runs.", ""]
    out += md.header("Factor", "Sets", "Range", "Ours", "Laws", "Where the range comes from")
    for f in res["factors"]:
        sets = f["target"] + (f" ({', '.join(f['params'])})" if f["target"] == "params.scale" else "")
        out.append(md.row(f["name"], sets, f["range"], f"{f['default']:g}", ", ".join(f["controllers"]) or "all",
                          f["source"]))
    return out + [""]


def _points(e) -> list:
    return ([e["default"]] + list(e["morris"]["points"]) + (list(e["sobol"]["points"]) if "sobol" in e else []))


def summary_lines(res) -> list:
    """What flew, what the analysis cannot see, what failed, the verdicts: from its numbers."""
    lines = ["## Summary", ""]
    n = len(res["seeds"])
    for name, e in res["experiments"].items():
        pts = _points(e)
        lines.append(f"**{name}** ({', '.join(e['controllers'])}): {len(pts)} points (ours, "
                     f"{len(e['morris']['points'])} Morris" + (f", {len(e['sobol']['points'])} Sobol" if "sobol" in e else "")
                     + f"), {e['runs']} distinct runs of {e['duration']:g} s on seeds {res['seeds'][0]}-{res['seeds'][-1]} "
                     f"({n}; a run is shared by the points that differ only in factors its law ignores); {len(e['factors'])} factors varied.")
        lines.append("")
        by = {}
        for f, why in (e.get("unseen") or {}).items():
            by.setdefault(why, []).append(f)
        blind = set(e.get("cannot_see") or [])
        for why, fs in by.items():
            lines.append(f"- {'**Cannot see**' if set(fs) <= blind else 'Not varied'}: {', '.join(fs)}: {why}.")
        if e.get("gust_note"):
            lines.append(f"- **Note**: {e['gust_note']}: the gust factors act over that part only.")
        same = sum(1 for po in pts if po.get("seeds_identical"))
        if same:
            lines.append(f"- **Every seed flew the same run** at {same} of {len(pts)} points (nothing random acted "
                         "inside these runs: no gust, no sensor noise): there a margin's interval is of one run, "
                         "and its verdict the sign of one difference, not a test.")
        for c, fc in (e.get("flags") or {}).items():
            each = {k: v for k, v in fc["flags"].items() if k != "no_gusts"}
            if not each:
                continue
            at = sum(1 for po in pts if po.get("failed", {}).get(c))
            lines.append(f"- {'**' + c + ' failed**' if fc['failed'] else c} in {fc['failed']} of {fc['runs']} runs"
                         + (f" (at {at} of {len(pts)} points)" if fc["failed"] else "")
                         + f": {flagwords.count_words(fc['runs'], each)}.")
        if not any(fc["flags"] for fc in (e.get("flags") or {}).values()):
            lines.append("- No run raised a flag.")
        for cid, cl in e["claims"].items():
            dv = e["default"]["claims"][cid]
            sh = e["morris"]["shares"][cid]
            lines.append(f"- {cid}, {cl['text']}: ours **{dv['verdict']}** (margin {_ci(dv)}); holds at "
                         f"{_share(sh)} Morris points.")
        lines.append("")
    lines += ["A point's verdict is its margin's 95 % t interval over the seeds, one claim at one point, with no "
              f"correction for the many points: it describes the point; `gcs campaign` tests a reading. Flags: "
              f"{flagwords.BOUNDS}.", ""]
    return lines


def claim_lines(name, e, factors) -> list:
    mo = e["morris"]
    out = [f"## {name}", "",
           f"Controllers {', '.join(e['controllers'])}; factors {', '.join(e['factors'])}. Morris: "
           f"{mo['trajectories']} trajectories on {mo['levels']} levels ({len(mo['points'])} points)"
           + (f"; Sobol: base {e['sobol']['n']} over {', '.join(e['sobol']['factors'])} "
              f"({len(e['sobol']['points'])} points)" if "sobol" in e else "") + ".", "",
           "Margin: the seed-paired mean of ln(the best other / the claimed best), > 0 where the claim holds "
           "(95 % t interval over the seeds; +0.29 is the claimed best's index 1.34 times below the best "
           "other's). Morris mu*: the mean absolute change of the margin when the factor takes one step of "
           "its grid (two thirds of its range on four levels), the others anywhere; Sobol ST: the share of "
           "the margin's variance over the Sobol factors that involves the factor. Holds at: the share of a "
           "design's points where the margin's interval is above 0 (Wilson 95 %); the Morris points cover "
           "the whole space, the Sobol points vary only the Sobol factors.", ""]
    out += md.header("Claim", "Decided by (Morris mu*, top 3)", "Sobol ST (top)", "Ours: margin [95 %]",
                     "Verdict (ours)", "Holds at (Morris points)", "Holds at (Sobol points)",
                     "Largest margin and where")
    for cid, cl in e["claims"].items():
        m = mo["indices"][f"claim:{cid}"]
        top = sorted(m, key=lambda f: -m[f]["mu_star"])[:3]
        dec = ", ".join(f"{f} {m[f]['mu_star']:.3g}" for f in top)
        st = "n/a"
        if "sobol" in e:
            s = e["sobol"]["indices"][f"claim:{cid}"]
            f1 = max(s, key=lambda f: s[f]["ST"])
            st = f"{f1} {s[f1]['ST']:.2f} +- {s[f1]['ST_conf']:.2f}"
        dv = e["default"]["claims"][cid]
        b = e["best_for_claim"][cid]
        out.append(md.row(f"{cid}: {cl['text']}", dec, st, _ci(dv), dv["verdict"], _share(mo["shares"][cid]),
                          _share(e["sobol"]["shares"][cid]) if "sobol" in e else "n/a",
                          f"{_ci(b)} {b['verdict']} at {_r(b['reading'], factors)}"))
    cs = e["closest_sampled"]
    out += ["", f"Closest sampled reading to the paper's tables (RMS of ln ours - ln paper over its "
            f"entries): {cs['distance']:.3f} at {_r(cs['reading'], factors)}; ours: {e['default']['distance']:.3f}.",
            ""]
    return out


def figure(res, path) -> str:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    exps = list(res["experiments"].values())
    names = [f["name"] for f in res["factors"]]
    rows, labels = [], []
    for e in exps:
        for cid in e["claims"]:
            m = e["morris"]["indices"][f"claim:{cid}"]
            v = np.array([m[f]["mu_star"] if f in m else np.nan for f in names])
            top = np.nanmax(v) if np.any(np.isfinite(v)) and np.nanmax(v) > 0 else 1.0
            rows.append(v / top)
            cl = e["claims"][cid]
            others = [c for c in cl["among"] if c != cl["best"]]
            labels.append(f"{e['experiment']}: {cl['best']} < {', '.join(others)}, {cl['metric']}")
    fig, ax = plt.subplots(figsize=(max(8.0, 3.5 + 0.6 * len(names)), 1.6 + 0.34 * len(rows)))
    a = np.ma.masked_invalid(np.array(rows))
    im = ax.imshow(a, cmap="viridis", vmin=0, vmax=1, aspect="auto")
    for i, r in enumerate(rows):
        for j, v in enumerate(r):
            if np.isfinite(v):
                ax.text(j, i, f"{v:.2f}", ha="center", va="center", fontsize=6,
                        color="black" if v > 0.6 else "white")
    blind = [all(n in (e.get("cannot_see") or []) for e in exps) for n in names]
    ax.set_xticks(range(len(names)), [f"{n} (cannot act)" if b else n for n, b in zip(names, blind)],
                  rotation=45, ha="right")
    ax.set_yticks(range(len(labels)), labels, fontsize=8)
    ax.set_title("Which open constant moves which claim (Morris mu*, each row over its largest;\n"
                 "blank: the factor cannot change that experiment's runs, sensitivity.md says why)", fontsize=9)
    fig.colorbar(im, ax=ax, fraction=0.03, pad=0.02, label="mu* / row's largest")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def sobol_figure(res, path) -> str | None:
    exps = [e for e in res["experiments"].values() if "sobol" in e]
    if not exps:
        return None
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(len(exps), 1, figsize=(9, 3.2 * len(exps)), squeeze=False)
    for ax, e in zip(axes[:, 0], exps):
        fs, cids = e["sobol"]["factors"], list(e["claims"])
        w = 0.8 / len(fs)
        top = 1.2
        for i, f in enumerate(fs):
            st = [e["sobol"]["indices"][f"claim:{c}"][f]["ST"] for c in cids]
            ci = [e["sobol"]["indices"][f"claim:{c}"][f]["ST_conf"] for c in cids]
            ax.bar(np.arange(len(cids)) + i * w, st, w, yerr=ci, capsize=2, label=f)
            top = max(top, max(st) * 1.1)
        ax.set_xticks(np.arange(len(cids)) + 0.4 - w / 2, cids, rotation=30, ha="right", fontsize=8)
        ax.set_ylabel("total Sobol index ST")
        ax.set_ylim(0, top)       # ST is in [0, 1]; a small sample's estimate may exceed 1
        ax.set_title(f"{e['experiment']}: total Sobol indices of the claims' margins (95 % bootstrap)", fontsize=9)
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def write_report(out_dir, space, res) -> list:
    js = os.path.join(out_dir, "sensitivity.json")
    write_json(js, res, indent=1)
    lines = [f"# Sensitivity of the paper's claims: {space.name}", "",
             f"`gcs sensitivity {os.path.relpath(space.path)}`: which open constant decides which claim of "
             "Sections 4.1 and 4.2, and whether any plausible reading reverses our verdict.", ""]
    lines += summary_lines(res)
    lines += space_lines(res)
    for name, e in res["experiments"].items():
        lines += claim_lines(name, e, res["factors"])
    c = res["cost"]
    lines += ["## Cost", "", f"{c['wall_seconds']:.0f} s wall on {c['workers']} worker(s) ({c['backend']}): "
              + "; ".join(f"{k} {v['wall_seconds']:.0f} s ({v['flight_wall_seconds']:.0f} s flying)"
                          for k, v in c["per_experiment"].items()) + ".", ""]
    figs = [figure(res, os.path.join(out_dir, "sensitivity_morris.png")),
            sobol_figure(res, os.path.join(out_dir, "sensitivity_sobol.png"))]
    lines += ["![Morris](sensitivity_morris.png)", ""] + (["![Sobol](sensitivity_sobol.png)", ""] if figs[1] else [])
    mdp = os.path.join(out_dir, "sensitivity.md")
    write_atomic(mdp, ("\n".join(lines) + "\n").encode())
    return [js, mdp] + [f for f in figs if f]


def calibration_summary(res) -> list:
    """The calibration's caveats and outcome, from its numbers: runs of another length than the
    paper's, factors that cannot act, runs that failed, each claim at the closest reading."""
    lines = ["## Summary", ""]
    if res.get("duration_note"):
        lines.append(f"- **Warning**: {res['duration_note']}.")
    for name, e in (res.get("experiments") or {}).items():
        by = {}
        for f, why in (e.get("unseen") or {}).items():
            by.setdefault(why, []).append(f)
        blind = set(e.get("cannot_see") or [])
        for why, fs in by.items():
            lines.append(f"- {name}: {'**cannot see**' if set(fs) <= blind else 'not varied'}: "
                         f"{', '.join(fs)}: {why}.")
        if e.get("gust_note"):
            lines.append(f"- {name}: **note**: {e['gust_note']}.")
        for c, fc in (e.get("flags") or {}).items():
            each = {k: v for k, v in fc["flags"].items() if k != "no_gusts"}
            if each:
                lines.append(f"- {name}: {'**' + c + ' failed**' if fc['failed'] else c} in {fc['failed']} of "
                             f"{fc['runs']} runs: {flagwords.count_words(fc['runs'], each)}.")
    d = res["distance"]
    lines.append(f"- Distance: ours {d['ours']:.3f}, closest {d['calibrated']:.3f}"
                 + (" (no reading tried came closer than ours)" if d["calibrated"] >= d["ours"] else "") + ".")
    for c in res["claims"].values():
        lines.append(f"- {c['experiment']} {c['claim']}, {c['text']}: ours {c['ours']['verdict']}, at the closest "
                     f"reading {c['calibrated']['verdict']}; "
                     + ("holds at some reading flown" if c["holds_somewhere"] else "holds at none of the readings flown")
                     + ".")
    return lines + [""]


def calibration_report(out_dir, res) -> str:
    fac = [{"name": f["name"], "default": f["default"]} for f in res["factor_table"]]
    lines = [f"# The reading closest to the paper: {res['space']}", ""] + calibration_summary(res) + [
             f"`gcs calibrate {os.path.relpath(res['config'])}`. Distance: the root mean square of ln(ours) - "
             f"ln(paper) over the {len(res['entries'])} entries of the paper's tables and energies that the "
             f"experiments fly; ours the mean of ln over seeds {res['seeds'][0]}-{res['seeds'][-1]}, "
             f"{res['duration']:g} s runs. Calibrated: {', '.join(res['factors']) or 'no factor'} ({res['why']}); "
             f"{len(res['evaluations'])} readings, {res['wall_seconds']:.0f} s.", "",
             f"**Distance: ours {res['distance']['ours']:.3f}, closest {res['distance']['calibrated']:.3f}** "
             f"(a factor e^d = {math.exp(res['distance']['ours']):.2f} and "
             f"{math.exp(res['distance']['calibrated']):.2f} off on a typical entry), at "
             f"{_r(res['reading'], fac)}.", ""]
    lines += md.header("Experiment", "Controller", "Index", "Paper", "Ours", "Closest reading")
    for e in res["entries"]:
        lines.append(md.row(e["experiment"], e["controller"], e["metric"], md.num(e["paper"]), md.num(e["ours"]),
                            md.num(e["calibrated"])))
    lines += ["", "## Each claim: ours, at the closest reading, and the reading that favours it most", "",
              "Margin: the seed-paired mean of ln(the best other / the claimed best) with its 95 % t interval; "
              "the largest over every reading flown (the sensitivity designs' points and the calibration's).", ""]
    lines += md.header("Claim", "Ours", "Closest reading", "Largest margin", "There", "Holds somewhere?")
    for c in res["claims"].values():
        b = c["best"]
        lines.append(md.row(f"{c['experiment']} {c['claim']}: {c['text']}", f"{_ci(c['ours'])} {c['ours']['verdict']}",
                            f"{_ci(c['calibrated'])} {c['calibrated']['verdict']}", f"{_ci(b)} {b['verdict']}",
                            _r(b["reading"], fac), f"yes (of {b['of_points']})" if c["holds_somewhere"]
                            else f"no (of {b['of_points']} readings)"))
    mdp = os.path.join(out_dir, "calibration.md")
    write_atomic(mdp, ("\n".join(lines) + "\n").encode())
    return mdp
