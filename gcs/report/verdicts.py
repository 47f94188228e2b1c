"""report.md's words that judge: the summary it opens with (what flew, what failed, the verdicts
beside the paper) and "What differs from the paper, and why". Every sentence is chosen by the
numbers of the runs it describes (their flags, checks and indices, computed by the orchestrator);
a sentence whose premise the data do not show is not printed. Presentation only."""
from __future__ import annotations

import math

from fc.laws import ismc
from fc.param_decl import SUBSYSTEMS
from fc.param_table import defaults
from gcs.config.paper import PAPER, PAPER_ENERGY
from gcs.report import flagwords


def ismc_switching_amplitudes(summary) -> dict:
    """Physical amplitude of the ISMC switching input u2 per channel (N for z, N m for angles)."""
    p = defaults(**summary.parameters)
    return {sub: ismc.physical_amplitude(p, sub) for sub in SUBSYSTEMS}


def _value(r, key, idx="ISE"):
    v = (r.indices(key) or {}).get(idx)
    return v if v is not None and math.isfinite(v) else None


def ordering(C: dict, key: str, paper_rows: dict, idx: int = 1, name: str = "ISE") -> str | None:
    """One verdict line: our order of the runs that flew (failed ones named apart), the paper's
    order of the same controllers, and whether they agree; None if nothing is comparable."""
    flown = [c for c in C if _value(C[c], key, name) is not None]
    failed = [c for c in flown if C[c].failed]
    ranked = [c for c in flown if c not in failed]
    ours = sorted(ranked, key=lambda c: _value(C[c], key, name))
    both = [c for c in ours if c in paper_rows]
    paper = sorted(both, key=lambda c: paper_rows[c][idx])
    not_paper = [c for c in ranked if c not in paper_rows]
    txt = f"ours {' < '.join(ours) or 'none'}"
    if failed:
        txt += f" ({', '.join(failed)} failed: not ranked)"
    if len(both) >= 2:
        ours_both = [c for c in ours if c in both]
        txt += (f"; paper {' < '.join(paper)}: " + ("**the same**" if ours_both == paper else "**differs**"))
    else:
        txt += "; fewer than two of them are in the paper's table and flew: no comparison"
    if not_paper:
        txt += f" ({', '.join(not_paper)} not in the paper)"
    return txt


def summary_lines(summary, exp) -> list:
    """What flew, what failed, the verdicts: built from the runs' flags and indices."""
    C = summary.controllers
    tables = exp.tables or {}
    s = exp.sitl
    what = ("on the rotor-level vehicle " + (summary.vehicle or {}).get("name", "") if summary.vehicle else
            "on the paper's vehicle (eqs. 1-3)")
    if getattr(s, "sensors", None) is not None:
        what += " with sensors, the FC on its estimate"
    g = summary.gusts or {}
    gs = g.get("seconds_in_mission")
    win = s.wind.window
    healths = [r.health for r in C.values() if r.health]
    acted = max((h.get("gust_seconds") or 0.0) for h in healths) if healths else gs
    if not s.wind.enabled:
        gust = "no gusts (the wind is disabled)"
    elif acted is not None and acted <= 0:
        gust = (f"**no gust acted** (the window {win[0]:g}-{win[1]:g} s lies beyond the {summary.duration:g} s "
                "mission: nothing here says how a law rejects gusts; move it with --wind-window)" if win else
                "**no gust acted**")
    elif win:
        gust = f"gusts in {win[0]:g}-{win[1]:g} s of flight ({acted if acted is not None else gs:.0f} s of them in the mission)"
    else:
        gust = "gusts throughout"
    elsewhere = all(r.flight.get("simulator") for r in C.values())
    lines = ["## Summary", "",
             f"**What flew**: {', '.join(C)}, {summary.duration:g} s each, "
             + (f"in {next(iter(C.values())).flight['simulator']['name']} (not our simulator: no truth log, "
                "no gusts)" if elsewhere else f"{what}, {gust}") + f", seed {summary.seed}.", "",
             "**What failed** (flags from the truth log; bounds below):", ""]
    flagged = {c: r.flags for c, r in C.items() if r.health is not None}
    lines += flagwords.run_lines(flagged, bool(summary.vehicle))
    no_health = [c for c, r in C.items() if r.health is None]
    if no_health:
        lines.append(f"- {', '.join(no_health)}: not judged (no truth log and attitude telemetry to compute "
                     "its flags from).")
    lines += ["", "**Verdicts beside the paper** (ISE, best first; one seed: orders of magnitude, not digits; "
              "`gcs campaign` tests the paper's claims over many seeds):", ""]
    n = 0
    for key in ("attitude", "altitude", "translation"):
        pk = tables.get(key)
        if pk in PAPER:
            o = ordering(C, key, PAPER[pk]["rows"])
            lines.append(f"- {key.capitalize()} ({PAPER[pk]['title'].split(',')[0]}): {o}.")
            n += 1
    ek = tables.get("energy")
    if ek in PAPER_ENERGY:
        en = [c for c, r in C.items() if r.energy is not None and math.isfinite(r.energy)]
        failed = [c for c in en if C[c].failed]
        ours = sorted([c for c in en if c not in failed], key=lambda c: C[c].energy)
        both = [c for c in ours if c in PAPER_ENERGY[ek]]
        paper = sorted(both, key=lambda c: PAPER_ENERGY[ek][c])
        txt = f"- Energy, lowest first: ours {' < '.join(ours) or 'none'}"
        if failed:
            txt += f" ({', '.join(failed)} failed: not ranked)"
        txt += (f"; paper {' < '.join(paper)}: " + ("**the same**" if both == paper else "**differs**")
                if len(both) >= 2 else "; no comparison")
        none = [c for c in C if c not in en]
        if none:
            txt += f" ({', '.join(none)}: no FC-side energy; its applied energy is in the energy table)"
        lines.append(txt + ".")
        n += 1
    if not n:
        lines.append("- This experiment prints none of the paper's tables.")
    lines += ["", f"Flags: {flagwords.BOUNDS}.", ""]
    return lines


def _pct(v):
    return f"{v:.0%}" if v is not None else "n/a"


def comparison_notes(summary, exp) -> list:
    """What our numbers say beside the paper's: ratios and where the errors come from, each
    reason said only where the runs' numbers show it."""
    C = summary.controllers
    tables = exp.tables or {}
    ok = {c: r for c, r in C.items() if not r.failed}
    out = []
    floor = summary.hover_energy_floor
    ek = tables.get("energy")
    en = {c: r.energy for c, r in C.items() if r.energy is not None and math.isfinite(r.energy)}
    if en and floor:
        out.append("- Energy relative to the hover floor (M g)^2 T: "
                   + ", ".join(f"{c} {100 * (v / floor - 1):+.1f} %" for c, v in en.items()) + ".")
    gusts_acted = any((r.health or {}).get("gust_seconds", 0) > 0 for r in C.values())
    pd, ds = ok.get("PD"), ok.get("DSMC")
    if pd and ds and _value(pd, "altitude") and _value(ds, "altitude") is not None:
        ratio = _value(ds, "altitude") / _value(pd, "altitude")
        s = f"- DSMC vs PD altitude ISE: ratio {ratio:.2f} (paper 0.006)."
        if 0.5 <= ratio <= 2.0:
            s += (" On sigma = 0 the DSMC is exactly the PD law u = -(k1 e + k2 e') with the same gains (Section "
                  "3.1), and the altitude PD has no feed-forward either: a faithful DSMC tracks altitude like the "
                  f"PD, as here (within a factor {max(ratio, 1 / ratio):.2f}).")
        else:
            sh = ((ds.checks.get("sliding") or {}).get("z") or {}).get("share_within_after")
            s += (f" Here they differ by a factor {max(ratio, 1 / ratio):.2f}, more than the DSMC's being the PD "
                  "on sigma = 0 allows" + (f": its z sliding variable was inside its band {sh:.0%} of the time "
                                           "after first reaching it" if sh is not None else "") + ".")
        out.append(s)
    if "ISMC" in C and tables.get("altitude") == "table4" and _value(C["ISMC"], "altitude") is not None:
        r = C["ISMC"]
        others = {c: _value(x, "altitude") for c, x in C.items() if c != "ISMC" and _value(x, "altitude")}
        if others:
            best = min(others, key=others.get)
            ratio = _value(r, "altitude") / others[best]
            s = (f"- ISMC altitude ISE is {ratio:.3g} times the best of the others' ({best}; paper: the ISMC's "
                 "altitude error is large, Table 4).")
            if r.failed:
                s += " Its run failed (Summary): this says nothing of the law's altitude loop."
            elif not gusts_acted:
                s += " No gust acted in this run: it says nothing here about rejecting them."
            else:
                ez = r.checks.get("max_abs_ez_in_gust_window")
                ezo = [x.checks.get("max_abs_ez_in_gust_window") for c, x in C.items() if c != "ISMC"]
                ezo = [v for v in ezo if v is not None]
                amp = ismc_switching_amplitudes(summary)["z"]
                fz = ((r.truth_log or {}).get("disturbance_max") or [None] * 3)[2]
                if ez is not None and ezo and ez < min(ezo):
                    s += (f" In the gusts its |e_z| stayed within {ez:.3g} m against {min(ezo):.3g} m for the best "
                          f"other: its altitude switching amplitude is {amp:.3g} N"
                          + (f", {'more' if amp > fz else 'less'} than the largest vertical gust force {fz:.3g} N"
                             if fz is not None else "") + ", and the integral surface holds e_z at the nominal "
                          "response; the price is energy.")
                elif ez is not None and ezo:
                    s += (f" In the gusts its |e_z| reached {ez:.3g} m against {min(ezo):.3g} m for the best other: "
                          "it did not reject them better here.")
            out.append(s)
        if r.energy is not None and math.isfinite(r.energy):
            amps = ismc_switching_amplitudes(summary)
            sq = sum(a * a for a in amps.values())
            pe = PAPER_ENERGY.get(ek, {}).get("ISMC")
            s = (f"- ISMC energy {r.energy:.4g} over {summary.duration:g} s" + (f" (paper {pe:.4g} over 500 s)" if pe else "")
                 + f", {r.energy / floor:.2f} times the hover floor. Its switching amplitudes ("
                 + ", ".join(f"{k} {v:.3g}" for k, v in amps.items()) + " N, N m) add "
                 f"{sq:.0f} N^2 while on, {sq * summary.duration:.3g} over the mission if always on")
            if "PD" in en:
                s += f"; it used {r.energy - en['PD']:.3g} more than the PD"
            s += "."
            sat = next((f for f in r.flags if f["id"] == "saturated"), None)
            applied = (r.truth_log or {}).get("energy_applied")
            if sat and applied is not None:
                rel = abs(applied - r.energy) / r.energy
                s += (f" Its inputs sat at a limit on {sat['share']:.0%} of the steps" + (
                    f", yet the energy applied (truth log, {applied:.4g}) is within {max(rel, 1e-4):.2%} of the law's: the limit "
                    "cut little of it" if rel < 0.01 else f", so the energy applied (truth log) was {applied:.4g}, "
                    f"{rel:.0%} off the law's") + ".")
            if not summary.vehicle and getattr(exp.sitl, "sensors", None) is None and not exp.trajectory.get("yaw"):
                s += (" On this vehicle nothing but the float32 rounding of the HIL messages excites yaw (C = 0, "
                      "no gust torque, yaw reference 0).")
            out.append(s)
    att = {c: r.checks.get("attitude_IAE_share_first_10s") for c, r in ok.items()}
    att = {c: v for c, v in att.items() if v is not None}
    if att:
        dom = [c for c, v in att.items() if v > 0.5]
        off = next((r.checks.get("initial_offset_m") for r in C.values() if r.checks.get("initial_offset_m")), None)
        cmd = max((r.checks.get("attitude_command_max_first_2s_rad") or 0.0) for r in C.values())
        s = "- Share of the attitude IAE accrued in the first 10 s: " + ", ".join(f"{c} {v:.0%}" for c, v in att.items()) + "."
        if dom:
            s += (f" For {', '.join(dom)} the start dominates: the vehicle starts {off:.2g} m from the reference and "
                  f"the outer loop commands up to {cmd:.2f} rad of roll / pitch in the first 2 s"
                  + ("; only the PD's attitude laws carry the r'' feed-forward of eqs. (15), (20)" if "PD" in C
                     and len(C) > 1 else "") + "." if off else ".")
        else:
            s += " In these runs the flight after the start dominates it."
        out.append(s)
    k = {c: r.checks.get("max_position_error_after_10s") for c, r in ok.items()}
    k2 = {c: r.checks.get("max_position_error_after_10s_outside_gusts") for c, r in ok.items()}
    if k and all(v is not None for v in k.values()):
        p = defaults(**summary.parameters)
        s = f"- After the climb, the largest position error of a run that flew is {max(k.values()):.3g} m"
        if gusts_acted and all(v is not None for v in k2.values()):
            inside, outside = max(k.values()), max(k2.values())
            s += f"; outside the gust window and the 10 s after it, {outside:.3g} m"
            if inside > 1.5 * outside:
                s += (f". The gusts set it: the x/y outer loop is a PD (k = ({p['X_K1']:g}, {p['X_K2']:g}), "
                      f"({p['Y_K1']:g}, {p['Y_K2']:g})) with the r'' feed-forward and no integral action, so a "
                      "steady gust force F shifts the vehicle by about F / (M k1)")
            else:
                est = [((r.scores.get("estimator") or {}).get("horizontal_m") or {}).get("max") for r in ok.values()]
                est = [v for v in est if v is not None]
                s += ": the gusts do not set it"
                if est and max(est) >= 0.7 * inside:
                    s += (f"; the estimate's own error does (the FC flew its estimate, whose horizontal error "
                          f"reached {max(est):.3g} m)")
        out.append(s + ".")
    if tables.get("translation") == "table5":
        T = summary.duration
        ours = {c: math.sqrt(_value(r, "translation") / T) for c, r in C.items() if _value(r, "translation") is not None}
        paper = {c: math.sqrt(v[1] / 500.0) for c, v in PAPER["table5"]["rows"].items()}
        s = ("- Size of the translation errors: RMS |e| = sqrt(ISE / T) is "
             + ", ".join(f"{c} {v:.3g} m" for c, v in ours.items()) + " for us, "
             + ", ".join(f"{c} {v:.3g} m" for c, v in paper.items()) + " in the paper's Table 5 (the paper does "
             "not give the rose's size or speed; ours: configs/trajectories/rose.yaml).")
        parts = [f"{c} {_pct(r.checks.get('translation_ISE_share_first_10s'))} in the first 10 s"
                 + (f", {_pct(r.checks.get('translation_ISE_share_gusts'))} in the gusts"
                    if r.checks.get("translation_ISE_share_gusts") is not None else "") for c, r in C.items()]
        out.append(s + " Of each translation ISE: " + "; ".join(parts) + ".")
    out.append("- Orders of magnitude, not digits: one " + ("gust realisation of an unknown seed, a gust force "
               "model the paper does not state" if gusts_acted else "seed with no gust in the mission")
               + ", and a reference filter of our choice.")
    return out
