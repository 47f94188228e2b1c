"""The checks of one run that the report prints beside the paper's tables: the position errors
after the climb and outside the gusts, the sliding variables' bands and the adaptive gains (from
the CTRL telemetry), and the truth log's energy and disturbance."""
from __future__ import annotations

import numpy as np

from fc import laws
from fc.param_decl import SUBSYSTEMS, input_gain
from gcs.analysis.estimate import truth_attitude_errors, truth_errors
from gcs.analysis.flags import AIRBORNE, TUMBLE
from gcs.analysis.indices import energy, hover_energy_floor, wrap
from gcs.analysis.rotors import motor_summary
from sitl.truthlog import load as load_truth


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
    """Energy of the applied input and the disturbance statistics from the truth log; on a
    rotor-level vehicle how its motors were driven (gcs.analysis.rotors)."""
    d = load_truth(path, mmap=True)
    tf = d["t_flight"]
    sel = (tf >= 0) & (tf <= duration + 1e-9)
    d = d[sel]
    u = np.stack([d["u_z"], d["tau_phi"], d["tau_theta"], d["tau_psi"]], axis=1)
    t = d["t_flight"]
    F = np.stack([d["delta_x"], d["delta_y"], d["delta_z"]], axis=1)
    on = np.any(F != 0, axis=1)
    motors = motor_summary(d, float(t[1] - t[0])) if len(t) > 1 else None
    lost = lost_control(d)
    return {"rows": int(len(d)), "energy_applied": energy(t, u),
            **({"motors": motors} if motors else {}), **({"lost_control": lost} if lost else {}),
            "hover_floor": hover_energy_floor(mass, g, duration),
            "thrust_saturated_share": float(np.mean(d["u_z"] <= 0.0)) if len(d) else 0.0,
            "disturbance_rms": np.sqrt(np.mean(F[on] ** 2, axis=0)).tolist() if on.any() else [0, 0, 0],
            "disturbance_max": np.abs(F).max(axis=0).tolist() if len(F) else [0, 0, 0],
            "disturbance_on_seconds": float(on.sum() * (t[1] - t[0])) if len(t) > 1 else 0.0}


def lost_control(d) -> dict | None:
    """When and how a run lost its vehicle (truth log over the mission): the first step with roll
    or pitch beyond TUMBLE, or on the ground after the climb, and whether it then lay on the
    ground; None if it never did."""
    bad = np.nonzero((np.abs(d["phi"]) > TUMBLE) | (np.abs(d["theta"]) > TUMBLE)
                     | ((d["landed"] > 0) & (d["t_flight"] > AIRBORNE)))[0]
    if not len(bad):
        return None
    i = int(bad[0])
    t = d["t_flight"]
    after = d["landed"][i:] > 0
    return {"at_s": float(t[i]), "roll": float(d["phi"][i]), "pitch": float(d["theta"][i]),
            "height_m": float(d["pz"][i]), "on_the_ground_from_s": float(t[i + int(np.argmax(after))]) if after.any() else None}


def law_checks(c, p, ctrl, duration, h) -> dict:
    """The sliding variables' bands (laws that declare one) and the auxiliary outputs (laws that
    have one, such as the ASMC's adaptive gains), from the CTRL telemetry of one run."""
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


def share(t, y, a: float, b: float) -> float | None:
    """The share of the integral of y over the whole record that falls in [a, b) (trapezoid rule
    on the samples; None if the integral is 0)."""
    t, y = np.asarray(t, float), np.asarray(y, float)
    if len(t) < 2:
        return None
    seg = 0.5 * (y[1:] + y[:-1]) * np.diff(t)
    tot = float(seg.sum())
    if not tot > 0:
        return None
    m = (t[:-1] >= a) & (t[:-1] < b)
    return float(seg[m].sum()) / tot


def where_errors_come_from(t, e, ta, ea, win) -> dict:
    """Where each group's error accrues (the numbers the report's words are chosen by): the
    initial offset, the shares of the translation ISE and of the attitude IAE in the climb's first
    AIRBORNE s and in the gust window, the largest roll / pitch command in the first 2 s."""
    out = {}
    if len(t):
        out["initial_offset_m"] = float(np.linalg.norm(e[0]))
        n2 = np.sum(e * e, axis=1)
        out["translation_ISE_share_first_10s"] = share(t, n2, -1.0, AIRBORNE)
        if win:
            out["translation_ISE_share_gusts"] = share(t, n2, win[0], win[1])
    if ta is not None and len(ta):
        n1 = np.linalg.norm(ea, axis=1)
        out["attitude_IAE_share_first_10s"] = share(ta, n1, -1.0, AIRBORNE)
        if win:
            out["attitude_IAE_share_gusts"] = share(ta, n1, win[0], win[1])
    return out


def checks(log, exp, ctrl, duration, truth=None):
    """The acceptance figures of one run (exp: gcs.config.experiment.Experiment), from its log;
    with a truth log of a flight on sensors, the position and attitude errors are the truth's
    (what the indices score: the telemetry is the FC's estimate)."""
    if truth is not None and getattr(exp.sitl, "sensors", None) is not None:
        t, e = truth_errors(log, truth, duration)
        ta, ea = truth_attitude_errors(log, truth, duration) if "att_t" in log else (None, None)
    else:
        t = log["pos_t"]
        sel = t <= duration + 1e-9
        t, e = t[sel], (log["pos"] - log["ref"])[sel]
        ta = ea = None
        if "att_t" in log:
            sa = log["att_t"] <= duration + 1e-9
            ta, ea = log["att_t"][sa], (log["att"] - log["att_ref"])[sa]
            ea[:, 2] = wrap(ea[:, 2])
    en = np.linalg.norm(e, axis=1)
    win = exp.wind_window
    out = where_errors_come_from(t, e, ta, ea, win)
    if "att_t" in log:
        early = log["att_t"] <= 2.0
        if early.any():
            out["attitude_command_max_first_2s_rad"] = float(np.abs(log["att_ref"][early, :2]).max())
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
        out.update(law_checks(c, exp.full_params(), ctrl, duration, exp.sitl.step))
    return out
