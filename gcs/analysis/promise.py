"""Predicted against measured: the bound Proposition 2 promises for a run's disturbance, beside
the error the run reached.

Each loop (z, phi, theta, psi; the outer x, y) is the normalised double integrator x = (e, e'),
and with its nominal gains K = (k1, k2) (fc.gaincheck.nominal_gains) the flight is system (33):

    x' = (A - B K) x + zeta,     zeta = (0, e'' + k1 e + k2 e')

so zeta is measured, not assumed: it holds everything the nominal loop does not (the gust, the
coupling between loops, the sliding-mode terms, the pre-control's approximations). From 1 kHz
signals of the truth log and of the in-process replay's reference (e'' by forward differences
over the RK4 step), over the window [t0, end] with t0 = T0 (after the climb):

    delta      = max ||zeta||^2 over the window
    promised   (35) ||x||^2 <= eps delta / (lambda_min(P) alpha); after the reach time (36),
               T = (1/alpha) ln((alpha V0 - eps delta) / (eps delta gamma)), V0 = x(t0)^T P x(t0),
               ||x||^2 <= (1 + gamma) times that; at every t, the envelope of (47)
    measured   max ||x||^2 after t0 + T, and whether the envelope of (47) held at every sample

The promise must hold for the measured delta (it is the comparison lemma along the flown
trajectory): the check is of the certificate and of the numbers. The designer's a-priori delta,
the gust alone (||Delta_axis / M||^2 for z, x, y; the angles see no gust torque in this model),
is shown beside it, with whether the bound computed from it held.
"""
from __future__ import annotations

import glob
import math
import os

import numpy as np

from fc.gaincheck import nominal_gains
from fc.param_table import defaults
from gcs.design import lmi
from sitl.truthlog import load as load_truth

T0 = 10.0          # s of mission: the window starts after the climb
LOOPS = ("z", "phi", "theta", "psi", "x", "y")
GUST = {"z": "delta_z", "x": "delta_x", "y": "delta_y"}


def gust_delta(truth, mass: float) -> float:
    """max ||Delta / M||^2 of the gust force over a truth log (the vector: it bounds each axis)."""
    a2 = (np.asarray(truth["delta_x"]) ** 2 + np.asarray(truth["delta_y"]) ** 2
          + np.asarray(truth["delta_z"]) ** 2) / (mass * mass)
    return float(a2.max()) if len(a2) else 0.0


def delta_from_runs(path: str, mass: float):
    """delta = max ||Delta / M||^2 over the truth logs of a run's folder (or one .truth.npy), and
    the files read; ValueError with the reason."""
    files = sorted(glob.glob(os.path.join(path, "*.truth.npy"))) if os.path.isdir(path) else [path]
    if not files:
        raise ValueError(f"{path}: no *.truth.npy in this folder")
    try:
        return max(gust_delta(load_truth(f, mmap=True), mass) for f in files), files
    except (OSError, ValueError, KeyError) as e:
        raise ValueError(f"{path}: not a truth log ({e})") from None


def _wrap(a):
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def signals(truth, ref, h: float) -> dict:
    """{loop: (e, e', e'')} at the truth log's steps from the replay's reference rows
    (gcs.runs.scoring.N_REF columns); e'' by forward differences (the last sample repeated)."""
    d = truth

    def fwd(v):
        out = np.empty_like(v)
        out[:-1] = np.diff(v) / h
        out[-1] = out[-2] if len(v) > 1 else 0.0
        return out

    out = {}
    for loop, p, v, c in (("x", "px", "vx", 0), ("y", "py", "vy", 1), ("z", "pz", "vz", 2)):
        r = np.asarray(ref[:, c], float)
        e = np.asarray(d[p], float) - r
        ed = np.asarray(d[v], float) - fwd(r)
        out[loop] = (e, ed, fwd(ed))
    for i, (loop, a, ad) in enumerate((("phi", "phi", "dphi"), ("theta", "theta", "dtheta"),
                                       ("psi", "psi", "dpsi"))):
        e = np.asarray(d[a], float) - ref[:, 10 + i]
        if loop == "psi":
            e = _wrap(e)
        ed = np.asarray(d[ad], float) - ref[:, 13 + i]
        out[loop] = (e, ed, fwd(ed))
    return out


def check(t, e, ed, edd, k1, k2, alpha, eps, t0=T0, gust=None) -> dict:
    """The promise of (35)-(36) and (47) for one loop against what it did (module docstring)."""
    cert = lmi.verify(float(k1), float(k2), alpha, eps)
    out = {"k1": float(k1), "k2": float(k2), "certified": cert["certified"], "t0": t0}
    if not cert["certified"]:
        out["why_not"] = cert.get("why_not") or cert["status"]
        return out
    P = np.array(cert["P"])
    lam = cert["min_eig_P"]
    sel = t >= t0 - 1e-9
    if sel.sum() < 3:
        out["why_not"] = f"the mission is shorter than the window's start ({t0:g} s)"
        return out
    ts, x1, x2, a = t[sel][:-1], e[sel][:-1], ed[sel][:-1], edd[sel][:-1]
    zeta = a + k1 * x1 + k2 * x2
    delta = float(np.max(zeta * zeta))
    n2 = x1 * x1 + x2 * x2
    V0 = float(P[0, 0] * x1[0] ** 2 + 2 * P[0, 1] * x1[0] * x2[0] + P[1, 1] * x2[0] ** 2)
    lim = eps * delta / alpha
    envelope = ((V0 - lim) * np.exp(-alpha * (ts - ts[0])) + lim) / lam          # (47)
    T = lmi.reach_time(alpha, eps, delta, V0)
    after = ts >= ts[0] + T
    bound = lmi.ultimate_bound_sq(eps, delta, lam, alpha)
    measured = float(n2[after].max()) if after.any() else None
    out.update({"delta": delta, "zeta_rms": float(np.sqrt(np.mean(zeta * zeta))), "V0": V0,
                "min_eig_P": lam, "margin_rel": cert["margin_rel"], "reach_time": T,
                "bound": math.sqrt(bound), "bound_after_T": math.sqrt((1 + lmi.GAMMA) * bound),
                "measured_after_T": math.sqrt(measured) if measured is not None else None,
                "measured_rms_after_T": float(np.sqrt(np.mean(n2[after]))) if after.any() else None,
                "envelope_held": bool(np.all(n2 <= envelope * (1 + 1e-9) + 1e-15)),
                "envelope_worst_ratio": float(np.max(n2 / np.maximum(envelope, 1e-300)))})
    out["held"] = bool(out["envelope_held"] and (measured is None or measured <= (1 + lmi.GAMMA) * bound))
    if gust is not None:
        Tg = lmi.reach_time(alpha, eps, gust, V0) if gust > 0 else math.inf
        bg = lmi.ultimate_bound_sq(eps, gust, lam, alpha)
        ag = ts >= ts[0] + Tg
        mg = float(n2[ag].max()) if ag.any() else None
        out["gust"] = {"delta": gust, "reach_time": Tg, "bound_after_T": math.sqrt((1 + lmi.GAMMA) * bg),
                       "measured_after_T": math.sqrt(mg) if mg is not None else None,
                       "held": None if mg is None else bool(mg <= (1 + lmi.GAMMA) * bg)}
    return out


def run_promises(truth, ref, params: dict, alpha: float, eps: float, h: float, mass: float,
                 t0: float = T0) -> dict:
    """Every loop's check for one run (truth log rows and the replay's reference rows alike)."""
    p = defaults()
    p.update(params)
    K = nominal_gains(p)
    t = np.asarray(truth["t_flight"], float)
    sig = signals(truth, ref, h)
    inside = (t >= t0 - 1e-9)
    out = {}
    for loop in LOOPS:
        g = None
        if loop in GUST:
            col = np.asarray(truth[GUST[loop]], float)[inside]
            g = float(np.max((col / mass) ** 2)) if len(col) else 0.0
        out[loop] = check(t, *sig[loop], *K[loop], alpha, eps, t0, g)
    return out


def promise_of(exp, ctrl: str, truth, replay, duration: float) -> dict:
    """The predicted-against-measured check of one run of exp (gcs.config.experiment.Experiment):
    its truth rows over the mission and the in-process replay that reproduced them (t, reference
    rows: gcs.runs.replay), or the reason there is none."""
    if replay is None:
        return {"why_not": "the in-process replay does not reproduce the truth log"}
    n = len(replay[0])
    chk = exp.gains_check or {}
    p = exp.params_for(ctrl)
    base = defaults()
    alpha = float(chk.get("alpha", p.get("LMI_ALPHA", base["LMI_ALPHA"])))
    eps = float(chk.get("eps", p.get("LMI_EPS", base["LMI_EPS"])))
    t0 = min(T0, duration / 2.0)
    return {"alpha": alpha, "eps": eps, "t0": t0,
            "loops": run_promises(truth[:n], replay[1], p, alpha, eps, exp.sitl.step, exp.sitl.vehicle.mass, t0)}
