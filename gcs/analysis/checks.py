"""The checks of one run that the report prints beside the paper's tables: the position errors
after the climb and outside the gusts, the sliding variables' bands and the adaptive gains (from
the CTRL telemetry), and the truth log's energy and disturbance."""
from __future__ import annotations

import numpy as np

from fc import laws
from fc.param_decl import SUBSYSTEMS, input_gain
from gcs.analysis.indices import energy, hover_energy_floor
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


TUMBLE = 1.4        # rad of roll or pitch (80 deg, TILT_MAX): a multirotor flying a mission does not
AIRBORNE = 10.0     # s of mission: the climb is over; on the ground after it, the vehicle is lost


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


def checks(log, exp, ctrl, duration):
    """The acceptance figures of one run (exp: gcs.config.experiment.Experiment), from its log."""
    t = log["pos_t"]
    sel = t <= duration + 1e-9
    t, e = t[sel], (log["pos"] - log["ref"])[sel]
    en = np.linalg.norm(e, axis=1)
    win = exp.wind_window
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
        out.update(law_checks(c, exp.full_params(), ctrl, duration, exp.sitl.step))
    return out
