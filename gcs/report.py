"""results.json and report.md of an experiment, beside the paper's numbers."""
from __future__ import annotations

import math
import os

import numpy as np

from fc.common.files import write_atomic

from . import analysis, promise_report
from . import markdown as md

PAPER = {
    "table3": {"title": "Table 3, attitude (e_phi, e_theta, e_psi)", "group": "attitude",
               "rows": {"PD": (2.562, 0.079, 526.8, 2.856), "DSMC": (2.533, 0.064, 569.7, 4.842),
                        "ISMC": (1.617, 0.051, 345.6, 0.997)}},
    "table4": {"title": "Table 4, altitude (e_z)", "group": "altitude",
               "rows": {"PD": (10.32, 0.652, 2426, 154.2), "DSMC": (0.8344, 0.0039, 186.4, 0.8275),
                        "ISMC": (10.93, 0.3647, 3463, 110.6)}},
    "table5": {"title": "Table 5, translation (e_x, e_y, e_z), rose", "group": "translation",
               "rows": {"ASMC": (834.5, 3414, 2e5, 8.16e5), "HINF": (817.9, 3407, 1.95e5, 8.12e5),
                        "ISMC": (796.7, 3289, 1.89e5, 7.83e5)}},
}
PAPER_ENERGY = {"circle": {"PD": 1.322e5, "DSMC": 1.253e5, "ISMC": 1.570e5},
                "rose": {"ISMC": 1.614e5, "HINF": 1.342e5, "ASMC": 1.343e5}}


def json_default(o):
    if isinstance(o, (np.floating,)):
        return float(o)
    if isinstance(o, (np.integer,)):
        return int(o)
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, complex):
        return [o.real, o.imag]
    raise TypeError(type(o))


def json_safe(x):
    """Plain JSON values: non-finite floats become null, complex numbers [re, im]."""
    if isinstance(x, complex):
        return [x.real, x.imag]
    if isinstance(x, float) and not math.isfinite(x):
        return None
    if isinstance(x, dict):
        return {k: json_safe(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [json_safe(v) for v in x]
    return x


_clean = json_safe


def sliding_reach(t, sigma, tol):
    """First time |sigma| <= tol, and the share of the time after it spent within tol."""
    t = np.asarray(t)
    s = np.abs(np.asarray(sigma))
    inside = s <= tol
    if not inside.any():
        return None, 0.0
    i = int(np.argmax(inside))
    return float(t[i]), float(inside[i:].mean())


def truth_summary(path, duration, mass, g):
    """Energy of the applied input and the disturbance statistics from the truth log."""
    from sitl.truthlog import load
    d = load(path, mmap=True)
    tf = d["t_flight"]
    sel = (tf >= 0) & (tf <= duration + 1e-9)
    d = d[sel]
    u = np.stack([d["u_z"], d["tau_phi"], d["tau_theta"], d["tau_psi"]], axis=1)
    t = d["t_flight"]
    F = np.stack([d["delta_x"], d["delta_y"], d["delta_z"]], axis=1)
    on = np.any(F != 0, axis=1)
    return {"rows": int(len(d)), "energy_applied": analysis.energy(t, u),
            "hover_floor": analysis.hover_energy_floor(mass, g, duration),
            "thrust_saturated_share": float(np.mean(d["u_z"] <= 0.0)) if len(d) else 0.0,
            "disturbance_rms": np.sqrt(np.mean(F[on] ** 2, axis=0)).tolist() if on.any() else [0, 0, 0],
            "disturbance_max": np.abs(F).max(axis=0).tolist() if len(F) else [0, 0, 0],
            "disturbance_on_seconds": float(on.sum() * (t[1] - t[0])) if len(t) > 1 else 0.0}


def full_params(explicit: dict) -> dict:
    """Every FC parameter's value in a run: the defaults with the experiment's own."""
    from fc.params import defaults
    return defaults(**explicit)


def law_checks(c, p, ctrl, duration, h) -> dict:
    """The sliding variables' bands (laws that declare one) and the auxiliary outputs (laws that
    have one, such as the ASMC's adaptive gains), from the CTRL telemetry of one run."""
    from fc import laws
    from fc.paramspec import SUBSYSTEMS, input_gain
    cid = laws.IDS[ctrl]
    sc = c["t"] <= duration + 1e-9
    tc = c["t"][sc]
    out, reach, aux = {}, {}, {}
    for sub in SUBSYSTEMS:
        L = laws.law_for(cid, sub)
        if hasattr(L, "band"):
            sig = c[f"sigma_{sub}"][sc]
            tol = L.band(p, sub, input_gain(p, sub), h)
            tr, share = sliding_reach(tc, sig, tol)
            reach[sub] = {"tolerance": tol, "reached_at": tr, "share_within_after": share,
                          "max_abs_after_10s": float(np.abs(sig[tc >= 10]).max()) if (tc >= 10).any() else None}
        if L.AUX is not None:
            v = c[f"nu_{sub}"][sc]
            aux[sub] = {"max": float(np.max(v)), "final": float(v[-1]), "mean": float(np.mean(v))}
    if reach:
        out["sliding"] = reach
    if aux:
        out["adaptive_gain"] = aux
    return out


def checks(log, cfg, res, ctrl, duration):
    """The issue's acceptance figures, computed from the log."""
    t = log["pos_t"]
    sel = t <= duration + 1e-9
    t, e = t[sel], (log["pos"] - log["ref"])[sel]
    en = np.linalg.norm(e, axis=1)
    win = cfg["sitl"].wind.window if cfg["sitl"].wind.enabled else None
    out = {}
    for t1 in (10.0, 20.0, 60.0):
        m = t >= t1
        out[f"max_position_error_after_{int(t1)}s"] = float(en[m].max()) if m.any() else None
    if win:
        outside = (t >= 10.0) & ~((t >= win[0]) & (t < win[1] + 10.0))
        out["max_position_error_after_10s_outside_gusts"] = float(en[outside].max()) if outside.any() else None
    calm = t >= 10.0
    if win:
        calm &= ~((t >= win[0]) & (t < win[1] + 10.0))
        gust = (t >= win[0]) & (t < win[1])
        out["max_abs_ez_in_gust_window"] = float(np.abs(e[gust, 2]).max()) if gust.any() else None
    out["max_abs_ez_calm"] = float(np.abs(e[calm, 2]).max()) if calm.any() else None
    out["rms_ez_calm"] = float(np.sqrt(np.mean(e[calm, 2] ** 2))) if calm.any() else None
    c = log.get("ctrl")
    if c is not None:
        out.update(law_checks(c, full_params(cfg["params"]), ctrl, duration, cfg["sitl"].step))
    return out


def build_results(cfg, results, certs, duration, seed, out_dir):
    veh = cfg["sitl"].vehicle
    ctrls = {}
    for c, r in results.items():
        log = analysis.load_tlog(os.path.join(out_dir, r["tlog"]))
        r = dict(r)
        r["checks"] = checks(log, cfg, r, c, duration)
        tp = os.path.join(out_dir, r["truth"])
        if os.path.exists(tp):
            r["truth_log"] = truth_summary(tp, duration, veh.mass, veh.g)
            try:
                r["promise"] = promise_report.promise_of(cfg, {"seed": seed, "duration": duration}, c, tp,
                                                         duration)
            except Exception as e:   # an extra: the report says what failed
                r["promise"] = {"why_not": f"the check failed: {e}"}
        ctrls[c] = r
    wind = cfg["sitl"].wind
    from .experiment import gust_coverage
    gust_s, gust_note = gust_coverage(cfg, duration)
    return _clean({
        "gusts": {"seconds_in_mission": gust_s, "note": gust_note},
        "experiment": cfg["name"], "title": cfg["title"], "config": cfg["path"],
        "duration": duration, "seed": seed, "step": cfg["sitl"].step,
        "controllers": ctrls,
        "gain_certificates": certs,
        "parameters": cfg["params"],
        "wind": wind.as_dict(),
        "hover_energy_floor": analysis.hover_energy_floor(veh.mass, veh.g, duration),
        "paper": {"tables": {k: v for k, v in PAPER.items()}, "energy": PAPER_ENERGY},
        "open_constants": open_constants(cfg),
    })


def open_constants(cfg) -> list:
    s = cfg["sitl"]
    w = s.wind
    p = cfg["params"]
    tr = cfg["trajectory"]
    return [
        ("Coriolis term C(eta, eta') of eq. (2)", "C = 0 (treated as uncertainty by the paper)"),
        ("Ground contact", "vehicle rests at z = 0 until its thrust exceeds its weight"),
        ("Actuator limits", f"thrust in [{s.vehicle.thrust_min:g}, {s.vehicle.thrust_max:g}] N, torques within "
                            + ("no limit" if math.isinf(s.vehicle.torque_max) else f"+-{s.vehicle.torque_max:g} N m")
                            + " (the simulator's; the paper sets none)"),
        ("Gust seed", f"{cfg['seed']}"),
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
    ] + w.describe() + law_constants(cfg.get("controllers", []), full_params(p))


def law_constants(controllers, p) -> list:
    """The rows each controller's laws add to the open constants (fc/laws, open_constants)."""
    from fc import laws
    used = dict.fromkeys(L for c in controllers if c in laws.IDS for L in laws.laws_of(laws.IDS[c]))
    return [row for L in laws.LAWS if L in used for row in L.open_constants(p)]


def _fmt(v):
    if v is None:
        return "n/a"
    if v == 0:
        return "0"
    a = abs(v)
    if a >= 1e5 or a < 1e-3:
        return f"{v:.3e}"
    return f"{v:.4g}"


def write_report(cfg, summary, out_dir, log=print):
    from . import figures
    written = []
    try:
        written += figures.make_all(cfg, summary, out_dir)
    except Exception as e:  # figures are an extra: the report says what failed
        log(f"gcs: figures failed: {e}")
        summary.setdefault("notes", []).append(f"figures failed: {e}")
    C = summary["controllers"]
    lines = [f"# {summary['title'] or summary['experiment']}", ""]
    lines += [f"Mission {summary['duration']:g} s per controller, RK4 step {summary['step'] * 1e3:g} ms, "
              f"gust seed {summary['seed']}. Each run is three processes (`sitl`, `fc`, `gcs`) over "
              "MAVLink 2 / UDP; indices are computed from the telemetry logs (`gcs analyze`), "
              "t counted from the mission start.", ""]
    g = summary.get("gusts") or {}
    if g.get("note"):
        lines += [f"**Note: {g['note']}.**", ""]
    if abs(summary["duration"] - 500.0) > 1e-9:
        lines += [f"The paper's numbers are for 500 s missions; these runs are {summary['duration']:g} s. "
                  "The indices integrate over the mission (ITAE and ITSE weigh late errors by t), so "
                  "only 500 s runs compare with the paper's digits; shorter ones, orders at most.", ""]
    tables = cfg.get("tables") or {}
    for key in ("attitude", "altitude", "translation"):
        pk = tables.get(key)
        lines.append(f"## {key.capitalize()} error indices (eq. 70), e in {analysis.ERROR_UNIT[key]}")
        lines.append("")
        units = [f"{k} ({analysis.index_unit(key, k)})" for k in analysis.INDEX_NAMES]
        lines += md.header("Controller", *units, *(f"paper {u}" for u in units))
        prow = PAPER[pk]["rows"] if pk in PAPER else {}
        for c, r in C.items():
            v = r.get(key) or {}
            p = prow.get(c)
            lines.append(f"| {c} | " + " | ".join(_fmt(v.get(k)) for k in analysis.INDEX_NAMES) + " | "
                         + " | ".join(_fmt(x) for x in (p or (None,) * 4)) + " |")
        if pk in PAPER:
            lines.append(f"\nPaper: {PAPER[pk]['title']}.")
        lines.append("")
    if any(r.get("attitude_filtered") for r in C.values()):
        lines += ["Attitude against the command-filtered reference that the attitude loops track "
                  "(our implementation detail, not a paper table):", ""]
        lines += md.header("Controller", *(f"{k} ({analysis.index_unit('attitude', k)})" for k in analysis.INDEX_NAMES))
        for c, r in C.items():
            v = r.get("attitude_filtered") or {}
            lines.append(f"| {c} | " + " | ".join(_fmt(v.get(k)) for k in analysis.INDEX_NAMES) + " |")
        lines.append("")
    ek = tables.get("energy")
    lines += ["## Control energy (eq. 71), u = (u_z, tau_phi, tau_theta, tau_psi)", "",
              f"E_u in {analysis.ENERGY_UNIT}: thrust in N and torques in N m, squared and summed as "
              f"eq. (71) does. Hover floor (M g)^2 T = {_fmt(summary['hover_energy_floor'])} N^2 s.", "",
              "| Controller | E_u (FC, 1 kHz) | E_u (telemetry samples) | E_u applied (truth log) | paper |",
              "|---|---|---|---|---|"]
    for c, r in C.items():
        tl = r.get("truth_log") or {}
        pe = PAPER_ENERGY.get(ek, {}).get(c)
        lines.append(f"| {c} | {_fmt(r.get('energy'))} | {_fmt(r.get('energy_sampled'))} | "
                     f"{_fmt(tl.get('energy_applied'))} | {_fmt(pe)} |")
    lines += ["", "## Checks", "",
              "| Controller | max \\|e\\| after 10 s (m) | same, outside gusts | after 60 s | max \\|e_z\\| calm (m) | "
              "rms e_z calm (m) | max \\|e_z\\| in gusts (m) | wall (s) | real-time factor |",
              "|---|---|---|---|---|---|---|---|---|"]
    for c, r in C.items():
        k = r["checks"]
        lines.append(f"| {c} | {_fmt(k.get('max_position_error_after_10s'))} | "
                     f"{_fmt(k.get('max_position_error_after_10s_outside_gusts'))} | "
                     f"{_fmt(k.get('max_position_error_after_60s'))} | "
                     f"{_fmt(k.get('max_abs_ez_calm'))} | {_fmt(k.get('rms_ez_calm'))} | "
                     f"{_fmt(k.get('max_abs_ez_in_gust_window'))} | {r['wall_seconds']:.1f} | "
                     f"{r['real_time_factor']:.2f} |")
    lines += ["", "\"Calm\": after the 10 s climb, outside the gust window and the 10 s after it.", ""]
    sl = [(c, r["checks"]["sliding"]) for c, r in C.items() if "sliding" in r["checks"]]
    if sl:
        lines += ["### Sliding variables", "", "Each law's sliding variable in its own unit (the band and the "
                  "maximum in the same).", ""]
        lines += md.header("Controller", "subsystem", "unit", "band", "first inside (s)", "share inside after",
                           "max after 10 s")
        from fc import laws
        for c, d in sl:
            for sub, v in d.items():
                L = laws.law_for(laws.IDS[c], sub)
                unit = getattr(L, "SIGMA_UNIT", {}).get("z" if sub == "z" else "angle", "")
                lines.append(md.row(c, sub, unit, _fmt(v["tolerance"]), _fmt(v["reached_at"]),
                                    f"{v['share_within_after']:.3f}", _fmt(v["max_abs_after_10s"])))
        lines.append("")
    ag = [(c, r["checks"]["adaptive_gain"]) for c, r in C.items() if "adaptive_gain" in r["checks"]]
    if ag:
        lines += ["### ASMC adaptive gains (eq. 66)", "", "| subsystem | max | mean | final |",
                  "|---|---|---|---|"]
        for c, d in ag:
            for sub, v in d.items():
                lines.append(f"| {sub} | {_fmt(v['max'])} | {_fmt(v['mean'])} | {_fmt(v['final'])} |")
        lines.append("")
    lines += promise_report.certificate_section(summary)
    lines += ["## What differs from the paper, and why", ""]
    lines += comparison_notes(summary, tables)
    lines += ["", "## Constants the paper leaves open", ""] + md.header("What", "Value used")
    for k, v in summary["open_constants"]:
        lines.append(md.row(k, v))
    figs = [os.path.basename(p) for p in written if p.endswith(".png")]
    if figs:
        lines += ["", "## Figures", ""]
        for f in figs:
            lines.append(f"![{f}]({f})")
    if summary.get("notes"):
        lines += ["", "## Notes", ""] + [f"- {n}" for n in summary["notes"]]
    figures.clear_replays()
    path = os.path.join(out_dir, "report.md")
    write_atomic(path, ("\n".join(lines) + "\n").encode(), fsync=False)
    return written + [path]


def ismc_switching_amplitudes(summary) -> dict:
    """Physical amplitude of the ISMC switching input u2 per channel (N for z, N m for angles)."""
    from fc.laws import ismc
    from fc.paramspec import SUBSYSTEMS
    p = full_params(summary["parameters"])
    return {sub: ismc.physical_amplitude(p, sub) for sub in SUBSYSTEMS}


def _order(C, key, idx="ISE"):
    vals = [(r[key][idx], c) for c, r in C.items() if r.get(key)]
    return [c for _, c in sorted(vals)]


def comparison_notes(summary, tables) -> list:
    """What our numbers say beside the paper's: orderings and ratios computed, reasons stated."""
    C = summary["controllers"]
    out = []
    for key in ("attitude", "altitude", "translation"):
        pk = tables.get(key)
        if pk not in PAPER:
            continue
        ours = _order(C, key)
        paper = [c for _, c in sorted((v[1], c) for c, v in PAPER[pk]["rows"].items() if c in C)]
        out.append(f"- {key.capitalize()} ISE ordering, best first: ours {' < '.join(ours)}; paper "
                   f"{' < '.join(paper)}{' (same)' if ours == paper else ' (differs)'}.")
    ek = tables.get("energy")
    floor = summary["hover_energy_floor"]
    if ek in PAPER_ENERGY:
        ours = [c for _, c in sorted((r["energy"], c) for c, r in C.items() if r.get("energy") is not None)]
        paper = [c for _, c in sorted((v, c) for c, v in PAPER_ENERGY[ek].items() if c in C)]
        out.append(f"- Energy ordering, lowest first: ours {' < '.join(ours)}; paper {' < '.join(paper)}"
                   f"{' (same)' if ours == paper else ' (differs)'}. Relative to the hover floor: "
                   + ", ".join(f"{c} {100 * (r['energy'] / floor - 1):+.1f} %" for c, r in C.items()
                               if r.get("energy") is not None) + ".")
    if "PD" in C and "DSMC" in C and C["PD"].get("altitude") and C["DSMC"].get("altitude"):
        ratio = C["DSMC"]["altitude"]["ISE"] / max(C["PD"]["altitude"]["ISE"], 1e-300)
        out.append(f"- DSMC vs PD altitude ISE: ratio {ratio:.2f} (paper 0.006). On sigma = 0 the DSMC "
                   "is exactly the PD law u = -(k1 e + k2 e') with the same gains (Section 3.1), and "
                   "the altitude PD has no feed-forward either, so a faithful DSMC tracks altitude like "
                   "the PD; its switching acts only on sigma's reaching phase and chattering band.")
    if "ISMC" in C and C["ISMC"].get("altitude") and tables.get("altitude") == "table4":
        others = [C[c]["altitude"]["ISE"] for c in C if c != "ISMC" and C[c].get("altitude")]
        if others:
            ratio = C["ISMC"]["altitude"]["ISE"] / max(min(others), 1e-300)
            gusts = (summary.get("gusts") or {}).get("seconds_in_mission", 1.0) > 0
            out.append(f"- ISMC altitude ISE is {ratio:.3g} times the best of the others (paper: the "
                       "ISMC's altitude error is large, Table 4). With the literal reading of (56) its "
                       "altitude switching amplitude is M * 10 m/s^2 = 16 N, larger than the gust "
                       "forces, so the integral surface holds e_z at the nominal response "
                       + ("and rejects the gusts; the price is energy." if gusts else
                          "(no gust acted in this run: it says nothing here about rejecting them)."))
        if C["ISMC"].get("energy") is not None:
            amps = ismc_switching_amplitudes(summary)
            sq = sum(a * a for a in amps.values())
            out.append(f"- ISMC energy {C['ISMC']['energy']:.4g} over {summary['duration']:g} s vs the "
                       f"paper's {PAPER_ENERGY.get(ek, {}).get('ISMC', float('nan')):.4g} over 500 s: the switching term "
                       "of each channel is on for the whole flight, amplitudes "
                       + ", ".join(f"{k} {v:.3g}" for k, v in amps.items())
                       + f" (N, N m), which adds about {sq:.0f} N^2 on average, "
                       f"{sq * summary['duration']:.3g} over the mission. Yaw is excited only by the "
                       "float32 rounding of the HIL messages (C = 0, no gust torques), which is enough "
                       "to make its sign term switch.")
    if C and all(r.get("attitude") for r in C.values()):
        out.append("- Attitude indices are dominated by the first seconds: the vehicle starts 4.2 m "
                   "from the reference and the outer loop commands a step of about 0.5 rad at t = 0 "
                   "(eq. 14), which every attitude loop tracks with a lag; only the PD carries the r'' "
                   "feed-forward of eqs. (15), (20), the sliding-mode and H-infinity laws carry none.")
    k = [r["checks"].get("max_position_error_after_10s") for r in C.values()]
    k2 = [r["checks"].get("max_position_error_after_10s_outside_gusts") for r in C.values()]
    if all(v is not None for v in k + k2):
        out.append(f"- After the climb, the largest position error is {max(k):.3g} m; outside the gust "
                   f"window and the 10 s after it, {max(k2):.3g} m. The x/y outer loop is a PD "
                   "(k = (2, 2.4), (2, 5)) with the r'' feed-forward and no integral action, so a "
                   "steady gust force F shifts the vehicle by about F / (M k1).")
    if tables.get("translation") == "table5":
        T = summary["duration"]
        ours = {c: math.sqrt(r["translation"]["ISE"] / T) for c, r in C.items() if r.get("translation")}
        paper = {c: math.sqrt(v[1] / 500.0) for c, v in PAPER["table5"]["rows"].items()}
        out.append("- Size of the translation errors: RMS |e| = sqrt(ISE / T) is "
                   + ", ".join(f"{c} {v:.3g} m" for c, v in ours.items()) + " for us, "
                   + ", ".join(f"{c} {v:.3g} m" for c, v in paper.items()) + " in the paper's Table 5. "
                   "The paper does not give the rose's size or speed (ours: configs/trajectories/rose.yaml); "
                   "our outer loop carries the reference acceleration r'' as feed-forward, so most of "
                   "our error is the initial 4.2 m offset and the gust window, not tracking lag.")
    out.append("- Orders of magnitude, not digits: one gust realisation of an unknown seed, a gust "
               "force model the paper does not state, and a reference filter of our choice.")
    return out
