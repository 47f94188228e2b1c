"""`gcs synth`: the LMI synthesis of Proposition 2 per subsystem (and the outer loop), the
certificate of given gains (--verify), or the alpha-eps design map (a grid of either)."""
from __future__ import annotations

import json
import os
import sys
import warnings

from gcs.analysis.promise import delta_from_runs
from gcs.design import design_map as dmap
from gcs.design.design_map import parse_axis
from gcs.design.lmi import CERTIFIED_RULE, OBJECTIVES, REACH_RULE, LmiError, synthesize, verify
from gcs.link.jsonio import json_safe, write_json
from gcs.report.design_map import figure

SUBS = ("z", "theta", "phi", "psi")


def design_map(alphas, epss, out_dir, objective, gain_cap, delta, x0, inertia, gains_path, delta_source,
               log=print) -> dict:
    """The map's numbers (gcs.design.design_map), then DIR/design_map.json and .png."""
    try:
        os.makedirs(out_dir, exist_ok=True)
    except OSError as e:
        raise ValueError(f"--out {out_dir}: {e.strerror or e}") from None
    m = dmap.compute(alphas, epss, objective, gain_cap, delta, x0, inertia, gains_path, delta_source, log)
    jp, pp = os.path.join(out_dir, "design_map.json"), os.path.join(out_dir, "design_map.png")
    write_json(jp, m, indent=1)
    figure(m, pp)
    log(f"gcs synth: wrote {jp} and {pp}")
    return m


def main(a) -> int:
    warnings.filterwarnings("ignore")
    alphas, epss = parse_axis(a.alpha, "alpha", False), parse_axis(a.eps, "eps", True)
    if alphas is None or epss is None:
        return 2
    if a.delta is not None:
        delta, delta_source = a.delta, "given (--delta)"
    else:
        delta, delta_source = 1.0, "no --delta given: a unit bound, so (35) and (36) read per unit of delta"
    if a.delta_from:
        try:
            delta, files = delta_from_runs(a.delta_from, a.mass)
        except ValueError as e:
            print(f"gcs synth: --delta-from {e}", file=sys.stderr)
            return 2
        delta_source = (f"measured: max ||Delta / M||^2 of the gust force in {len(files)} truth log(s) "
                        f"of {a.delta_from}, M = {a.mass:g} kg")
    if len(alphas) > 1 or len(epss) > 1:
        if a.verify:
            print("gcs synth: --verify takes one alpha and one eps (a map verifies the gains of --gains)",
                  file=sys.stderr)
            return 2
        try:
            design_map(alphas, epss, a.out or "design_map", a.objective, a.gain_cap, delta, a.x0,
                       tuple(a.inertia), a.gains, delta_source)
        except (LmiError, ValueError) as e:
            print(f"gcs synth: {e}", file=sys.stderr)
            return 2
        return 0
    alpha, eps = alphas[0], epss[0]
    J = {"z": None, "theta": a.inertia[1], "phi": a.inertia[0], "psi": a.inertia[2], "x": None, "y": None}
    out = {"alpha": alpha, "eps": eps, "delta": delta, "delta_source": delta_source, "x0": a.x0,
           "input": "physical (B = [0, q_i])" if a.physical else "normalised (B = [0, 1], Table 2)",
           "objective_name": None if a.verify else a.objective,
           "objective": "maximise lambda_min(P) (verification)" if a.verify else OBJECTIVES[a.objective],
           "certified_rule": CERTIFIED_RULE, "reach_time_rule": REACH_RULE, "subsystems": {}}
    cache = {}
    subs = SUBS if a.verify else SUBS + ("x", "y")
    try:
        for s in subs:
            q = 1.0 if (not a.physical or J[s] is None) else 1.0 / J[s]
            if q not in cache:
                if a.verify:
                    cache[q] = verify(a.verify[0], a.verify[1], alpha, eps, q, delta, a.x0)
                else:
                    cache[q] = synthesize(alpha, eps, q, a.objective, a.gain_cap, delta, a.x0)
            r = dict(cache[q])
            if "k1" in r and q != 1.0:
                r["k1_normalised"], r["k2_normalised"] = q * r["k1"], q * r["k2"]
            if s in ("x", "y"):
                r["note"] = ("outer loop, outside the paper's LMI: the normalised double integrator, so the "
                             "same gains as z; the paper flies (2, 2.4) and (2, 5), a slower loop")
            out["subsystems"][s] = r
    except LmiError as e:
        print(f"gcs synth: {e}", file=sys.stderr)
        return 2
    key = "certified" if a.verify else "feasible"
    ok = all(r.get(key) for r in out["subsystems"].values())
    if a.json:
        print(json.dumps(json_safe(out), indent=2))
    else:
        what = f"verify k = ({a.verify[0]:g}, {a.verify[1]:g})" if a.verify else f"synthesis, {a.objective}"
        print(f"Proposition 2, {what}: alpha = {alpha:g}, eps = {eps:g}, {out['input']}")
        print(f"  objective: {out['objective']}")
        for s, r in out["subsystems"].items():
            label = s if s not in ("x", "y") else f"{s} (outer)"
            if r.get(key):
                P = r["P"]
                norm = (f" (normalised {r['k1_normalised']:.6g}, {r['k2_normalised']:.6g})"
                        if "k1_normalised" in r else "")
                verdict = "CERTIFIED  " if a.verify else ""
                print(f"  {label:9s} {verdict}k1 = {r['k1']:.6g}  k2 = {r['k2']:.6g}{norm}  "
                      f"P = [[{P[0][0]:.4g}, {P[0][1]:.4g}], [{P[1][0]:.4g}, {P[1][1]:.4g}]]  "
                      f"max eig W = {r['max_eig_W']:.3g}  margin t = {r['margin']:.3g} "
                      f"(t/eps = {r['margin_rel']:.3g})  ||x||^2 <= {r['ultimate_bound_sq']:.4g}  "
                      f"T = {r['reach_time']:.3g} s  [{r['status']}]")
            else:
                why = f": {r['why_not']}" if r.get("why_not") else ""
                print(f"  {label:9s} {'NOT CERTIFIED' if a.verify else 'NO CERTIFIED GAIN'} [{r['status']}]{why}")
        print(f"  delta = {delta:g} ({delta_source}); ||x||^2 <= eps delta / (lambda_min(P) alpha) (35); "
              f"T: {REACH_RULE}, ||x(0)|| = {a.x0:g}")
        print(f"  certified means: {CERTIFIED_RULE}")
        if not a.physical:
            print(f"  at alpha = {alpha:g} (34) is feasible for a gain k exactly when both closed-loop poles decay faster "
                  f"than alpha / 2, whatever eps: k2 > {alpha:g} and k1 > {alpha / 2:g} (k2 - {alpha / 2:g}); "
                  + ("these gains are one point of that set" if a.verify else
                     f"the objective picks one point of it ({a.objective}; Table 2's (11.0762, 7.9104) is another: "
                     "docs/RESULTS.md)"))
    if not ok:
        msg = ("the gains are not certified by (34) at these alpha and eps" if a.verify else
               "the solver found no certified gain at these alpha and eps (some gain satisfies (34) "
               "at every alpha, eps > 0; try a smaller alpha or a larger eps)")
        print(f"gcs synth: {msg}", file=sys.stderr)
        return 1
    if a.verify and not a.json:
        print(f"gcs synth: k = ({a.verify[0]:g}, {a.verify[1]:g}) certified by (34) at alpha = {alpha:g}, "
              f"eps = {eps:g}")
    return 0


ANALYZE_SLACK = 0.05      # s: the last telemetry sample may fall this short of the mission's end
