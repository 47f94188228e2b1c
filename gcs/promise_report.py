"""report.md's section on the gains: the certificates verified before flying, and each loop's
promise (gcs/promise.py) checked against the run, from its truth log and the in-process replay."""
from __future__ import annotations

from . import markdown as md


def _fmt(v):
    from .report import _fmt as f
    return f(v)


def promise_of(cfg, summary_stub, ctrl, truth_path, duration):
    """The predicted-against-measured check of one run (gcs/promise.py), from the truth log and
    the in-process replay; None, with the reason, if the replay does not reproduce the log."""
    from sitl.truthlog import load
    from . import figures, promise
    from fc.laws import IDS
    d = load(truth_path, mmap=True)
    d = d[(d["t_flight"] >= 0) & (d["t_flight"] <= duration + 1e-9)]
    rep = figures.replay(cfg, summary_stub, ctrl, d)
    if rep is None:
        return {"why_not": "the in-process replay does not reproduce the truth log"}
    n = len(rep[0])
    chk = cfg.get("gains_check") or {}
    p = dict(cfg["params"], CTRL_TYPE=IDS[ctrl])
    from fc.params import defaults
    base = defaults()
    alpha = float(chk.get("alpha", p.get("LMI_ALPHA", base["LMI_ALPHA"])))
    eps = float(chk.get("eps", p.get("LMI_EPS", base["LMI_EPS"])))
    t0 = min(promise.T0, duration / 2.0)
    return {"alpha": alpha, "eps": eps, "t0": t0,
            "loops": promise.run_promises(d[:n], rep[1], p, alpha, eps, cfg["sitl"].step,
                                          cfg["sitl"].vehicle.mass, t0)}


def certificate_section(summary) -> list:
    """The gain certificates (verified before flying) and each loop's promise against the run."""
    from .lmi import GAMMA
    certs = summary.get("gain_certificates") or {}
    out = ["## Gain certificates (Proposition 2) and their promise, checked in flight", ""]
    chk = certs.get("check")
    if chk:
        from .certify import lines as cert_lines
        out += ["Verified before upload (`gcs/certify.py`; certified means: " + chk["rule"] + "):", "", "```"]
        out += (certs.get("lines") or cert_lines(chk)) + ["```", ""]
    else:
        out += ["The experiment's config asks for no certificate (gains: check); the FC's pre-arm "
                "check ran on its own LMI_ALPHA.", ""]
    rows = [(c, r["promise"]) for c, r in summary["controllers"].items() if r.get("promise")]
    if not rows:
        return out
    p0 = next((p for _, p in rows if "loops" in p), None)
    if p0 is None:
        return out + [f"Promise not checked: {rows[0][1].get('why_not')}.", ""]
    out += [f"Each loop flies x' = (A - B K) x + zeta, x = (e, e'), with its nominal gains; zeta = e'' + k1 e + "
            f"k2 e' is measured at 1 kHz (truth log and the in-process replay's reference) over "
            f"[{p0['t0']:g} s, end]; delta = max zeta^2. Promised: ||x|| <= sqrt((1 + gamma) eps delta / "
            f"(lambda_min(P) alpha)) after the reach time T of (36) (gamma = {GAMMA:g}, V0 = x(t0)^T P x(t0)), "
            f"and the envelope of (47) at every sample; alpha = {p0['alpha']:g}, eps = {p0['eps']:g}. "
            "The gust columns use the gust alone as delta (||Delta_axis / M||^2, the designer's "
            "a-priori figure; the angles see no gust torque in this model).", "",
            "| Controller | loop | k | delta (run) | T (s) | promised max \\|x\\| | measured max \\|x\\| | "
            "measured rms | inside (47) at every sample (worst \\|x\\|^2 / envelope) | held | delta (gust) | promised (gust) | held (gust) |",
            "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for c, p in rows:
        if "loops" not in p:
            out.append(md.row(c, "-", "", p.get("why_not"), *[""] * 9))
            continue
        for loop, v in p["loops"].items():
            k = f"({v['k1']:.4g}, {v['k2']:.4g})"
            if "held" not in v:
                out.append(md.row(c, loop, k, f"no promise: {v.get('why_not')}", *[""] * 9))
                continue
            g = v.get("gust") or {}
            gh = {True: "yes", False: "**no**", None: "n/a"}[g.get("held")] if g else "n/a"
            out.append(f"| {c} | {loop} | {k} | {_fmt(v['delta'])} | {_fmt(v['reach_time'])} | "
                       f"{_fmt(v['bound_after_T'])} | {_fmt(v['measured_after_T'])} | "
                       f"{_fmt(v['measured_rms_after_T'])} | "
                       f"{'yes' if v['envelope_held'] else '**no**'} ({_fmt(v['envelope_worst_ratio'])}) | "
                       f"{'yes' if v['held'] else '**NO**'} | "
                       f"{_fmt(g.get('delta')) if g else 'n/a'} | "
                       f"{_fmt(g.get('bound_after_T')) if g else 'n/a'} | {gh} |")
    out.append("")
    out.append("||x|| is the norm of (e, e') in "
               "m and m/s (z, x, y) or rad and rad/s (angles). A loop whose gains are not certified at "
               "this alpha has no promise (Table 2's outer y gains (2, 5) decay at 0.438 /s < alpha / 2).")
    out.append("")
    return out
