"""report.md's section on the gains: the certificates verified before flying (gcs.design.certify),
and each loop's promise (gcs.analysis.promise) checked against the run."""
from __future__ import annotations

from gcs.design.certify import lines as cert_lines
from gcs.design.lmi import GAMMA
from gcs.report import markdown as md
from gcs.report.markdown import num as _fmt


def certificate_section(summary) -> list:
    """The gain certificates (verified before flying) and each loop's promise against the run."""
    certs = summary.gain_certificates or {}
    out = ["## Gain certificates (Proposition 2) and their promise, checked in flight", ""]
    chk = certs.get("check")
    if chk:
        out += ["Verified before upload (`gcs/design/certify.py`; certified means: " + chk["rule"] + "):", "", "```"]
        out += (certs.get("lines") or cert_lines(chk)) + ["```", ""]
    else:
        out += ["The experiment's config asks for no certificate (gains: check); the FC's pre-arm "
                "check ran on its own LMI_ALPHA.", ""]
    rows = [(c, r.promise) for c, r in summary.controllers.items() if r.promise]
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
    none = sorted({f"{loop}, k = ({v['k1']:.4g}, {v['k2']:.4g})" for _, p in rows for loop, v in (p.get("loops") or {}).items()
                   if "held" not in v})
    out.append("||x|| is the norm of (e, e') in m and m/s (z, x, y) or rad and rad/s (angles)."
               + (f" A loop whose gains are not certified at this alpha has no promise: here {'; '.join(none)}."
                  if none else ""))
    out.append("")
    return out
