"""report.md of an experiment: our tables beside the paper's, the checks, the gains' certificates
and promise, what differs and why, the constants the paper leaves open, and the figures. It
writes what the orchestrator (gcs.runs.experiment) computed and passes: it flies nothing."""
from __future__ import annotations

import math
import os

from fc import laws
from fc.common.files import write_atomic
from gcs.analysis.indices import ENERGY_UNIT, ERROR_UNIT, GROUPS, INDEX_NAMES, index_unit
from gcs.config.paper import PAPER, PAPER_ENERGY, paper_value
from gcs.report import figures, promise as promise_report
from gcs.report import markdown as md
from gcs.report.flagwords import label, status
from gcs.report.verdicts import comparison_notes, summary_lines
from gcs.report.markdown import num as _fmt


def open_constants(exp) -> list:
    """The constants the paper leaves open, with the values this experiment used (what, value)."""
    s = exp.sitl
    w = s.wind
    p = exp.params
    tr = exp.trajectory
    return vehicle_constants(s.vehicle, s.rotor_level) + [
        ("Ground contact", "vehicle rests at z = 0 until its thrust exceeds its weight"),
        ("Gust seed", f"{exp.seed}"),
        ("Trajectory", ", ".join(f"{k} = {v}" for k, v in tr.items())),
        ("Yaw reference", f"{tr.get('yaw', 0.0)} rad"),
        ("r', r'' of the attitude reference", f"second-order command filter, {p.get('REF_BW', 20.0):g} rad/s, "
                                              f"damping {p.get('REF_ZETA', 1.0):g}"),
        ("Feed-forward", "PD attitude laws carry r'' (eqs. 15, 20); altitude PD, DSMC and ISMC carry none"),
        ("Outer-loop inversion", "exact inverse of (11), (16); continuous part of u_zz; tilt limit "
                                 f"{p.get('TILT_MAX', 80.0):g} deg"),
        ("Trajectory transport", f"mission waypoints every {tr.get('sample_dt', 0.1)} s; x/y spline knot "
                                 f"every {tr.get('knots_xy', 10)} samples, z every {tr.get('knots_z', 1)}"),
        ("Telemetry rate", f"{p.get('TLM_RATE', 50.0):g} Hz of simulation time"),
        ("LMI objective (gcs synth)", "smallest gain: min kappa >= ||Y||^2 with X = P^-1 >= I"),
    ] + w.describe() + law_constants(exp.controllers, exp.full_params())


def vehicle_constants(v, rotor_level: bool) -> list:
    """The rows that say which vehicle flew: the paper's ideal actuators, or a rotor-level one."""
    if not rotor_level:
        return [("Coriolis term C(eta, eta') of eq. (2)", "C = 0 (treated as uncertainty by the paper)"),
                ("Actuator limits", f"thrust in [{v.thrust_min:g}, {v.thrust_max:g}] N, torques within "
                 + ("no limit" if math.isinf(v.torque_max) else f"+-{v.torque_max:g} N m")
                 + " (the simulator's; the paper sets none)")]
    J = v.inertia
    return [("Vehicle", f"rotor-level: {v.name or 'rotors'}, {v.n} rotors, {v.mass:g} kg, inertia "
             f"diag({J[0]:g}, {J[4]:g}, {J[8]:g}) kg m^2, from {v.source or 'its configuration'}"),
            ("Motors", f"first-order lag, {v.tau_up * 1e3:g} ms up, {v.tau_down * 1e3:g} ms down; "
             f"{v.w_idle:g}..{v.w_max:g} rad/s; thrust {v.k_t:g} w^2 N, drag torque {v.k_q:g} w^2 N m; "
             f"hover at a command of {v.hover_command():.3f}"
             + ("; faults: " + ", ".join(f"rotor {f.rotor} at {f.efficiency:g} from {f.at:g} s"
                                         for f in v.faults) if v.faults else "")),
            ("Rigid body", "Euler's equations with the full inertia (gyroscopic term included), "
             "instead of eq. (2) with C = 0"),
            ("Control allocation", "the laws' eta'' = tau / J to body torques of the airframe's inertia, "
             "PX4's normal-mode desaturation (roll and pitch first, then yaw, thrust only lowered), "
             "motor outputs 0..1 on the HIL link (fc/allocation.py)")]


def law_constants(controllers, p) -> list:
    """The rows each controller's laws add to the open constants (fc/laws, open_constants)."""
    used = dict.fromkeys(L for c in controllers if c in laws.IDS for L in laws.laws_of(laws.IDS[c]))
    return [row for L in laws.LAWS if L in used for row in L.open_constants(p)]


def write_report(exp, summary, out_dir, figure_data, log=print):
    """report.md and the figures into out_dir. summary: gcs.analysis.results.ExperimentResult;
    figure_data: what the figures draw (gcs.report.figures.FigureData), made by the
    orchestrator: nothing here flies or replays anything."""
    written = []
    try:
        written += figures.make_all(exp, summary, out_dir, figure_data)
    except Exception as e:  # figures are an extra: the report says what failed
        log(f"gcs: figures failed: {e}")
        summary.notes.append(f"figures failed: {e}")
    C = summary.controllers
    lines = [f"# {summary.title or summary.experiment}", ""]
    elsewhere = all(r.flight.get("simulator") for r in C.values())     # every run in another simulator
    lines += [f"Mission {summary.duration:g} s per controller, "
              + (f"RK4 step {summary.step * 1e3:g} ms, " if not elsewhere else "in another simulator (below), ")
              + (f"on the rotor-level vehicle {summary.vehicle['name']} ({summary.vehicle['rotors']} rotors: "
                 "motor outputs on the HIL link; see Constants), " if summary.vehicle and not elsewhere else "")
              + ("the FC on its estimator's estimate from sensors (scored on the truth log), "
                 if any(r.scores.get("estimator") for r in C.values()) else "")
              +
              f"gust seed {summary.seed}. Each run is three processes (`sitl`, `fc`, `gcs`) over "
              "MAVLink 2 / UDP; indices are "
              + ("the truth log's at the telemetry's samples (the telemetry is the FC's estimate)"
                 if any(r.scores.get("estimator") for r in C.values()) else
                 "computed from the telemetry logs (`gcs analyze`)") + ", t counted from the mission start.", ""]
    lines += external_lines(C)
    lines += summary_lines(summary, exp)
    g = summary.gusts or {}
    if g.get("note"):
        lines += [f"**Note: {g['note']}.**", ""]
    if abs(summary.duration - 500.0) > 1e-9:
        lines += [f"The paper's numbers are for 500 s missions; these runs are {summary.duration:g} s. "
                  "The indices integrate over the mission (ITAE and ITSE weigh late errors by t), so "
                  "only 500 s runs compare with the paper's digits; shorter ones, orders at most.", ""]
    tables = exp.tables or {}
    for key in GROUPS:
        pk = tables.get(key)
        lines.append(f"## {key.capitalize()} error indices (eq. 70), e in {ERROR_UNIT[key]}")
        lines.append("")
        units = [f"{k} ({index_unit(key, k)})" for k in INDEX_NAMES]
        lines += md.header("Controller", *units, *(f"paper {u}" for u in units))
        for c, r in C.items():
            v = r.indices(key) or {}
            lines.append(md.row(label(c, r.flags), *(_fmt(v.get(k)) for k in INDEX_NAMES),
                                *(_fmt(paper_value(pk, c, k)) for k in INDEX_NAMES)))
        if pk in PAPER:
            lines.append(f"\nPaper: {PAPER[pk]['title']}.")
        lines.append("")
    if any(r.indices("attitude_filtered") for r in C.values()):
        lines += ["Attitude against the command-filtered reference that the attitude loops track "
                  "(our implementation detail, not a paper table):", ""]
        lines += md.header("Controller", *(f"{k} ({index_unit('attitude', k)})" for k in INDEX_NAMES))
        for c, r in C.items():
            v = r.indices("attitude_filtered") or {}
            lines.append(md.row(label(c, r.flags), *(_fmt(v.get(k)) for k in INDEX_NAMES)))
        lines.append("")
    ek = tables.get("energy")
    lines += ["## Control energy (eq. 71), u = (u_z, tau_phi, tau_theta, tau_psi)", "",
              f"E_u in {ENERGY_UNIT}: thrust in N and torques in N m, squared and summed as "
              f"eq. (71) does. Hover floor (M g)^2 T = {_fmt(summary.hover_energy_floor)} N^2 s.", "",
              "| Controller | E_u (FC, 1 kHz) | E_u (telemetry samples) | E_u applied (truth log) | paper |",
              "|---|---|---|---|---|"]
    for c, r in C.items():
        tl = r.truth_log or {}
        pe = PAPER_ENERGY.get(ek, {}).get(c)
        lines.append(f"| {label(c, r.flags)} | {_fmt(r.energy)} | {_fmt(r.scores.get('energy_sampled'))} | "
                     f"{_fmt(tl.get('energy_applied'))} | {_fmt(pe)} |")
    lines += ["", "## Checks", "",
              "| Controller | status (flags) | max \\|e\\| after 10 s (m) | same, outside gusts | after 60 s | "
              "max \\|e_z\\| calm (m) | rms e_z calm (m) | max \\|e_z\\| in gusts (m) | wall (s) | real-time factor |",
              "|---|---|---|---|---|---|---|---|---|---|"]
    for c, r in C.items():
        k = r.checks
        st = status(r.flags) if r.health is not None else "not judged (no truth log)"
        lines.append(f"| {c} | {st} | {_fmt(k.get('max_position_error_after_10s'))} | "
                     f"{_fmt(k.get('max_position_error_after_10s_outside_gusts'))} | "
                     f"{_fmt(k.get('max_position_error_after_60s'))} | "
                     f"{_fmt(k.get('max_abs_ez_calm'))} | {_fmt(k.get('rms_ez_calm'))} | "
                     f"{_fmt(k.get('max_abs_ez_in_gust_window'))} | {r.flight['wall_seconds']:.1f} | "
                     f"{r.flight['real_time_factor']:.2f} |")
    lines += ["", "\"Calm\": after the 10 s climb, outside the gust window and the 10 s after it.", ""]
    lines += motors_section(C)
    lines += estimator_section(C)
    sl = [(c, r.checks["sliding"]) for c, r in C.items() if "sliding" in r.checks]
    if sl:
        lines += ["### Sliding variables", "", "Each law's sliding variable in its own unit (the band and the "
                  "maximum in the same).", ""]
        lines += md.header("Controller", "subsystem", "unit", "band", "first inside (s)", "share inside after",
                           "max after 10 s")
        for c, d in sl:
            for sub, v in d.items():
                L = laws.law_for(laws.IDS[c], sub)
                unit = getattr(L, "SIGMA_UNIT", {}).get("z" if sub == "z" else "angle", "")
                lines.append(md.row(c, sub, unit, _fmt(v["tolerance"]), _fmt(v["reached_at"]),
                                    f"{v['share_within_after']:.3f}", _fmt(v["max_abs_after_10s"])))
        lines.append("")
    ag = [(c, r.checks["adaptive_gain"]) for c, r in C.items() if "adaptive_gain" in r.checks]
    if ag:
        lines += ["### ASMC adaptive gains (eq. 66)", "", "| subsystem | max | mean | final |",
                  "|---|---|---|---|"]
        for c, d in ag:
            for sub, v in d.items():
                lines.append(f"| {sub} | {_fmt(v['max'])} | {_fmt(v['mean'])} | {_fmt(v['final'])} |")
        lines.append("")
    lines += promise_report.certificate_section(summary)
    lines += ["## What differs from the paper, and why", ""]
    lines += comparison_notes(summary, exp)
    lines += ["", "## Constants the paper leaves open", ""] + md.header("What", "Value used")
    for k, v in summary.open_constants:
        lines.append(md.row(k, v))
    figs = [os.path.basename(p) for p in written if p.endswith(".png")]
    if figs:
        lines += ["", "## Figures", "", "Named by the paper's figure each stands for where it has one (the "
                  "config's `figures:`), else by what it shows:", ""]
        for f in figs:
            lines.append(f"- `{f}`: {figures.what_it_shows(f, exp.figures or {})}")
        lines.append("")
        for f in figs:
            lines.append(f"![{f}]({f})")
    lines += files_lines(summary, C)
    if summary.notes:
        lines += ["", "## Notes", ""] + [f"- {n}" for n in summary.notes]
    path = os.path.join(out_dir, "report.md")
    write_atomic(path, ("\n".join(lines) + "\n").encode(), fsync=False)
    return written + [path]


def files_lines(summary, C) -> list:
    """What each run left in the folder, with the truth logs' size and whether they stay."""
    tl = summary.truth_logs or {}
    b = tl.get("bytes") or {}
    out = ["", "## Files", "", "- `results.json`: every number of this report (per controller: indices, energy, "
           "checks, flags, the truth log's summary, the promise)"]
    tlogs = [r.flight["tlog"] for r in C.values() if r.flight.get("tlog")]
    if tlogs:
        out.append(f"- {', '.join(f'`{t}`' for t in tlogs)}: the telemetry logs (pymavlink's `mavlogdump.py`, "
                   "`gcs analyze`); `*.params`: the parameters flown (QGroundControl's format); `*.fc.log`, `*.sitl.log`: "
                   "what the two processes printed")
    if b:
        mb = sum(b.values()) / 1e6
        names = ", ".join(f"`{C[c].flight['truth']}`" for c in b if c in C)
        out.append(f"- {names}: the truth logs, every state, input and "
                   f"gust at 1 kHz, {mb:.0f} MB in all ({max(b.values()) / 1e6:.0f} MB the largest): "
                   + ("this report's figures and checks were made from them; delete them when done, or fly with "
                      "`--drop-truth`" if tl.get("kept", True) else "**removed** after this report was written "
                      "(`--drop-truth`): its numbers and figures stay; they cannot be redrawn from this folder"))
    return out


def lost_lines(C) -> list:
    """The runs that lost their vehicle, said exactly (gcs.analysis.checks.lost_control)."""
    out = []
    for c, r in C.items():
        lost = (r.truth_log or {}).get("lost_control")
        if not lost:
            continue
        m = (r.truth_log or {}).get("motors")
        why = ""
        if m:
            w = max(m["per_rotor"], key=lambda x: x["longest_at_a_limit_s"])
            why = (f"; its motors were at a limit in {m['saturated_fraction']:.0%} of the steps (rotor {w['rotor']} "
                   f"at most {w['longest_at_a_limit_s']:.2f} s on end), chattering {m['command_variation_per_s']:.0f}/s")
        est = r.scores.get("estimator")
        if est and est.get("roll_pitch_rad"):
            why += f"; its estimate's roll / pitch error {est['roll_pitch_rad']['rms']:.2f} rad RMS"
        ground = lost["on_the_ground_from_s"]
        out.append(f"- **{c} lost the vehicle**: roll {lost['roll']:.2f} rad, pitch {lost['pitch']:.2f} rad at "
                   f"t = {lost['at_s']:.2f} s, {lost['height_m']:.1f} m up"
                   + (f", on the ground from {ground:.1f} s" if ground is not None else "") + why + ".")
    return (["### Runs that lost the vehicle", ""] + out + [""]) if out else []


def motors_section(C) -> list:
    """How hard each run drove its motors (a rotor-level vehicle's truth log: gcs.analysis.rotors)."""
    runs = [(c, (r.truth_log or {}).get("motors")) for c, r in C.items()]
    runs = [(c, m) for c, m in runs if m]
    if not runs:
        return lost_lines(C)
    lines = lost_lines(C) + ["### Motors", "", "Saturated: a step with at least one motor command at 0 or 1 (the allocation "
             "asked a motor for more than it has, or for less than idle). Chattering: the total variation "
             "of the motor commands per second. The most saturated rotor: its share of steps at 0 and at "
             "1 and its longest stretch at a limit.", ""]
    lines += md.header("Controller", "steps saturated", "chattering (1/s)", "most saturated rotor",
                       "at 0", "at 1", "longest at a limit (s)", "rotor speeds (rad/s)")
    for c, m in runs:
        w = max(m["per_rotor"], key=lambda r: (r["share_at_0"] + r["share_at_1"], r["longest_at_a_limit_s"]))
        lo = min(r["speed_min"] for r in m["per_rotor"])
        hi = max(r["speed_max"] for r in m["per_rotor"])
        lines.append(md.row(c, f"{m['saturated_fraction']:.3f}", _fmt(m["command_variation_per_s"]),
                            w["rotor"], f"{w['share_at_0']:.3f}", f"{w['share_at_1']:.3f}",
                            _fmt(w["longest_at_a_limit_s"]), f"{lo:.0f} .. {hi:.0f}"))
    return lines + [""]


def estimator_section(C) -> list:
    """The estimate against the truth (a flight on sensors: gcs.analysis.estimate)."""
    runs = [(c, r.scores.get("estimator")) for c, r in C.items() if r.scores.get("estimator")]
    if not runs:
        return []
    after = runs[0][1]["after_s"]
    lines = ["### The FC's estimate against the truth", "",
             "The FC flew on its estimator (sensors, not the true state): the indices above are the "
             "truth log's at the telemetry's samples; the telemetry's own (the estimate against the "
             "reference) are in results.json (`telemetry_indices`). The estimate's error, telemetry "
             f"minus truth, after {after:g} s of mission:", ""]
    lines += md.header("Controller", "horizontal RMS (m)", "horizontal max (m)", "vertical RMS (m)",
                       "vertical max (m)", "roll / pitch RMS (rad)", "roll / pitch max (rad)", "yaw RMS (rad)",
                       "yaw max (rad)")
    for c, e in runs:
        g = lambda k, s: _fmt((e.get(k) or {}).get(s))      # noqa: E731
        lines.append(md.row(c, g("horizontal_m", "rms"), g("horizontal_m", "max"), g("vertical_m", "rms"),
                            g("vertical_m", "max"), g("roll_pitch_rad", "rms"), g("roll_pitch_rad", "max"),
                            g("yaw_rad", "rms"), g("yaw_rad", "max")))
    return lines + [""]


def external_lines(C) -> list:
    """What differs in the runs flown with a counterpart that is not ours (gcs.runs.px4, --jmavsim)."""
    out = []
    px = C.get("PX4")
    if px is not None:
        sp = ", ".join(f"{k} {v:g}" for k, v in (px.flight.get("set_params") or {}).items())
        out += ["**PX4**: PX4 SITL's own multicopter controller and estimator (EKF2; " + sp + ") in `sitl "
                "--px4` on the same vehicle, sensors and gusts, flying the reference offboard (position, "
                "velocity, acceleration); scored on the same truth, its attitude error against its own "
                "ATTITUDE_TARGET; no FC-side energy, sliding variables or promise (docs/RESULTS.md).", ""]
    sims = {c: r.flight["simulator"] for c, r in C.items() if r.flight.get("simulator")}
    if sims:
        s = next(iter(sims.values()))
        out += [f"**Flown in {s['name']}** ({', '.join(sims)}; {s['speed']:g}x real time), not in our simulator: "
                f"its vehicle (the FC's airframe {s['airframe']}), its sensors, none of the configuration's "
                "gusts, and no truth log: the indices are the FC's telemetry (its estimate, or the "
                "simulator's ground truth with EST_TRUTH 2).", ""]
    return out
