"""Verify before flying: the certificate of every gain a set of parameter values would fly.

For each controller (fc/laws), the normalised closed loops its subsystems fly (fc.gaincheck:
nominal_gains) are certified by Proposition 2 (gcs.design.lmi.verify: (34) with its margin) at alpha and
eps; the outer x / y loop, which the paper leaves outside the LMI, is verified too and reported,
but does not decide (the FC only needs it stable). `gcs params upload`, `gcs params load` and
`gcs experiment` refuse gains that fail, unless told to force them.
"""
from __future__ import annotations

import warnings
from dataclasses import dataclass, field

from fc import gaincheck, laws
from fc.param_table import ParamError, defaults, gains_to_params
from gcs.design import lmi
from gcs.errors import ExperimentError
from sitl.config import load_yaml_mapping


def certify(values: dict, alpha: float, eps: float, controllers=None) -> dict:
    """values: parameter values (the rest at their defaults). Returns {"ok", "alpha", "eps",
    "gains": [{k1, k2, loops: ["PD z", ...], certificate...}], "failed": [...], "outer": {...}}."""
    p = defaults()
    p.update(values)
    ids = [laws.IDS[c] for c in controllers] if controllers else sorted(laws.NAMES)
    pairs, outer = {}, {}
    for cid in ids:
        name = laws.NAMES[cid]
        for loop, k in gaincheck.nominal_gains(dict(p, CTRL_TYPE=cid)).items():
            if loop in gaincheck.OUTER_LOOPS:
                outer.setdefault(k, set()).add(loop)
            else:
                pairs.setdefault(k, []).append(f"{name} {loop}")
    out = {"alpha": alpha, "eps": eps, "rule": lmi.CERTIFIED_RULE, "gains": [], "outer": []}
    for (k1, k2), loops in pairs.items():
        r = lmi.verify(k1, k2, alpha, eps)
        out["gains"].append({"loops": loops, **r})
    for (k1, k2), loops in outer.items():
        r = lmi.verify(k1, k2, alpha, eps)
        out["outer"].append({"loops": sorted(loops), **r, "stable": gaincheck.decay(k1, k2) > 0})
    out["failed"] = [g for g in out["gains"] if not g["certified"]]
    out["unstable_outer"] = [g for g in out["outer"] if not g["stable"]]
    out["ok"] = not out["failed"] and not out["unstable_outer"]
    return out


def gain_file(path: str) -> dict:
    """A gain file (configs/gains/*.yaml) -> parameter values; ValueError with the reason."""
    g = load_yaml_mapping(path, "gain file", ValueError)
    try:
        return gains_to_params(g)
    except ParamError as e:
        raise ValueError(f"{path}: {e}") from None


def before_upload(current: dict, values: dict, alpha=None, eps=None, only_if_changed=False):
    """The certificate of the gains in force once `values` are uploaded over `current` (the
    autopilot's), at alpha / eps (default the merged LMI_ALPHA / LMI_EPS); None when
    only_if_changed and no controller's gains change. ValueError for values that are no gains."""
    base = defaults()
    merged = {**base, **current, **values}
    try:
        if only_if_changed and all(
                gaincheck.nominal_gains({**merged, "CTRL_TYPE": c}) == gaincheck.nominal_gains(
                    {**base, **current, "CTRL_TYPE": c}) for c in laws.NAMES):
            return None
        alpha = float(alpha if alpha is not None else merged["LMI_ALPHA"])
        eps = float(eps if eps is not None else merged["LMI_EPS"])
        warnings.filterwarnings("ignore")
        return certify(merged, alpha, eps)
    except TypeError as e:
        raise ValueError(str(e)) from None


def _one(g) -> str:
    if g["certified"]:
        return (f"k = ({g['k1']:.6g}, {g['k2']:.6g}) certified, margin t / eps = {g['margin_rel']:.3g}, "
                f"||x||^2 <= {g['ultimate_bound_sq_per_delta']:.4g} delta")
    return f"k = ({g['k1']:.6g}, {g['k2']:.6g}) NOT certified: {g.get('why_not') or g['status']}"


def who(loops) -> str:
    """["PD z", "PD phi", "DSMC z", ...] -> "PD, DSMC: z, phi; HINF: z"."""
    by = {}
    for lp in loops:
        c, sub = lp.split(" ", 1)
        by.setdefault(c, []).append(sub)
    groups = {}
    for c, subs in by.items():
        groups.setdefault(tuple(subs), []).append(c)
    return "; ".join(f"{', '.join(cs)}: {', '.join(subs)}" for subs, cs in groups.items())


def lines(c: dict) -> list:
    """The summary, one line per distinct gain pair (for the terminal, the log and STATUSTEXT)."""
    out = [f"Proposition 2 at alpha {c['alpha']:g}, eps {c['eps']:g}:"]
    for g in c["gains"]:
        out.append(f"  {who(g['loops'])}: {_one(g)}")
    for g in c["outer"]:
        name = f"outer {'/'.join(g['loops'])}"
        if not g["stable"]:
            out.append(f"  {name}: k = ({g['k1']:.6g}, {g['k2']:.6g}) UNSTABLE: refused")
        elif g["certified"]:
            out.append(f"  {name} (needs only stability; also {_one(g)})")
        else:
            out.append(f"  {name}: k = ({g['k1']:.6g}, {g['k2']:.6g}) stable, which is what an outer loop needs "
                       f"(outside the LMI, as in the paper); not certified at this alpha: "
                       f"{g.get('why_not') or g['status']}")
    return out


UPLOAD_HINT = "--force uploads them anyway; the FC then refuses to arm unless LMI_ARM_CHK = 0"


def refusal(c: dict, hint: str = UPLOAD_HINT) -> str:
    why = [f"{who(g['loops'])} k = ({g['k1']:.6g}, {g['k2']:.6g}): {g.get('why_not') or g['status']}"
           for g in c["failed"]]
    why += [f"outer {'/'.join(g['loops'])} k = ({g['k1']:.6g}, {g['k2']:.6g}) is unstable"
            for g in c["unstable_outer"]]
    return (f"gains not certified by Proposition 2 at alpha = {c['alpha']:g}, eps = {c['eps']:g}: "
            + "; ".join(why) + (f" ({hint})" if hint else ""))


@dataclass(frozen=True)
class Certificates:
    """What an experiment's gains came to before anything flies: `record` (results.json's
    gain_certificates: the synthesis and the check), `lines` (said, logged, written into each
    tlog), and `params`, the parameter values the runs must set because of it (synthesised
    gains, the FC's LMI_ALPHA / LMI_EPS, LMI_ARM_CHK = 0 when forced)."""
    record: dict = field(default_factory=dict)
    lines: tuple = ()
    params: dict = field(default_factory=dict)
    forced: str | None = None          # the refusal that --force overrode


def before_flight(params: dict, controllers, check=None, synth=None, force=False) -> Certificates:
    """Check (or synthesise) an experiment's LMI gains: `check` / `synth` as its config says
    ({alpha, eps}); ExperimentError with the reason when they are not certified, unless force."""
    warnings.filterwarnings("ignore")
    record, over = {}, {}
    if synth:
        a, e = float(synth["alpha"]), float(synth["eps"])
        r = lmi.synthesize(a, e)
        if not r.get("feasible"):
            raise ExperimentError(f"gain synthesis infeasible at alpha = {a}, eps = {e}")
        for p in ("Z", "PHI", "THE", "PSI"):
            over[f"{p}_K1"], over[f"{p}_K2"] = r["k1"], r["k2"]
        record["synth"] = r
    out_lines, forced = [], None
    if check:
        a, e = float(check["alpha"]), float(check["eps"])
        c = certify({**params, **over}, a, e, controllers=controllers)
        over["LMI_ALPHA"], over["LMI_EPS"] = a, e        # the FC's own check agrees
        out_lines = lines(c)
        if not c["ok"]:
            if not force:
                raise ExperimentError(refusal(c, "--force flies them anyway, with the FC's LMI_ARM_CHK = 0"))
            over["LMI_ARM_CHK"] = 0
            out_lines.append("--force: flying gains that are not certified (LMI_ARM_CHK = 0)")
            forced = refusal(c, None)
        record["check"] = c
        record["lines"] = out_lines
    return Certificates(record, tuple(out_lines), over, forced)
