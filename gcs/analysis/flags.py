"""What went wrong in a run, computed from its truth (pure): the failure flags that the reports'
words are chosen by.

A run's **health** is a handful of numbers from its 1 kHz truth: the largest tilt and when the
vehicle was lost, the largest roll / pitch and yaw errors against the attitude command after the
climb and when they first passed their bound, each sliding variable's largest excursion after
the climb (and its last value), the share of steps with an actuator at a limit, the seconds of
gusts, and on sensors the estimate's error. It is made two ways that agree (tests/test_flags.py):
streamed as a run flies in process (gcs/runs/scoring.py: `health_step`, read back by
`streamed_health`), and from a kept truth log with the attitude command and the sliding
variables at every step (`health`: `gcs experiment`, which also scores PX4's run this way).

`flags(health, ...)` turns it into the flags, each a dict with its `id`, its `severity`
("failure": the run's indices measure something else than tracking; "warning": they measure
tracking, with a caveat) and the numbers that decide it. The bounds are stated here, once, and
printed with every report that uses them:

- lost: roll or pitch beyond TUMBLE, or on the ground after the climb (AIRBORNE s);
- attitude runaway: the roll / pitch error against the command beyond ATTITUDE_RUNAWAY after the
  climb; yaw runaway: the (wrapped) yaw error beyond YAW_RUNAWAY after the climb;
- saturated: an actuator at a limit (a motor command at 0 or 1; the ideal vehicle's thrust or a
  torque at its limit) on more than SATURATED_SHARE of the steps;
- sliding mode lost: a sliding variable beyond SLIDING_BANDS of its band after the climb (a
  failure if it is still there at the end: diverged; a warning if it came back);
- estimate off: the estimate's error beyond ESTIMATE_BOUNDS (RMS after the climb);
- no gusts: no gust acted in the flown mission (the window lies beyond it, or the wind is off).
"""
from __future__ import annotations

import math

import numpy as np

from fc import laws
from fc.param_decl import input_gain

# kernel-constants: gcs/runs/scoring.py's health_step reads TUMBLE, AIRBORNE and the runaway bounds
TUMBLE = 1.4                # rad of roll or pitch (80 deg, TILT_MAX): a multirotor flying a mission does not
AIRBORNE = 10.0             # s of mission: the climb is over; on the ground after it, the vehicle is lost
ATTITUDE_RUNAWAY = 0.5      # rad (29 deg) of roll / pitch error against the outer loop's command
YAW_RUNAWAY = 0.5           # rad of yaw error against the yaw reference (wrapped to [-pi, pi))
SATURATED_SHARE = 0.10      # of the steps with an actuator at a limit
SLIDING_BANDS = 100.0       # times the band a law's sliding variable settles in on the ideal vehicle
ESTIMATE_BOUNDS = {"horizontal_rms_m": 5.0, "vertical_rms_m": 1.0, "roll_pitch_rms_rad": 0.1,
                   "yaw_rms_rad": 0.2}
SUBS = ("z", "phi", "theta", "psi")
FAILURE, WARNING = "failure", "warning"
IDS = ("lost", "attitude_runaway", "yaw_runaway", "sliding_diverged", "saturated", "sliding_left_band",
       "estimate_off", "no_gusts")

BOUNDS_TEXT = (f"lost: roll or pitch beyond {TUMBLE:g} rad, or on the ground after the {AIRBORNE:g} s climb; "
               f"runaway: roll / pitch error beyond {ATTITUDE_RUNAWAY:g} rad or yaw error beyond "
               f"{YAW_RUNAWAY:g} rad against the command after the climb; saturated: an actuator at a limit "
               f"on more than {SATURATED_SHARE:.0%} of the steps; sliding mode lost: a sliding variable beyond "
               f"{SLIDING_BANDS:g} times its band after the climb (diverged if still there at the end); estimate "
               "off: RMS error after the climb beyond " + ", ".join(
                   f"{k.rsplit('_', 2)[0].replace('_', '/')} {v:g} {k.rsplit('_', 1)[1]}"
                   for k, v in ESTIMATE_BOUNDS.items()) + "; no gusts: none acted in the flown mission")


def _first(mask, t):
    i = np.nonzero(mask)[0]
    return float(t[i[0]]) if len(i) else None


def _wrap(a):
    return (a + np.pi) % (2 * np.pi) - np.pi


def health(truth, att_cmd, sigma=None, limits=None, saturated_share=None, estimate=None) -> dict:
    """A run's health from its truth rows over the mission (sitl/truthlog.py's columns), the
    attitude command at each row (n x 3: phi_c, theta_c, the yaw reference; what the attitude
    indices score against) and, for a law that has them, its sliding variables at each row
    (n x 4, NaN where a subsystem has none). saturated_share: the share of steps with an
    actuator at a limit (gcs.analysis.rotors for a rotor-level vehicle); else, with limits =
    (thrust_min, thrust_max, torque_max) of the ideal vehicle, the share of rows whose applied
    input sits at one (the simulator clamps to exactly the limit); estimate: the estimate's
    error on sensors (gcs.analysis.estimate's RMS figures)."""
    t = np.asarray(truth["t_flight"], float)
    phi, theta, psi = (np.asarray(truth[k], float) for k in ("phi", "theta", "psi"))
    tilt = np.maximum(np.abs(phi), np.abs(theta))
    lost = (tilt > TUMBLE) | ((np.asarray(truth["landed"]) > 0) & (t > AIRBORNE))
    att_cmd = np.asarray(att_cmd, float)
    late = t >= AIRBORNE
    rp = np.hypot(phi - att_cmd[:, 0], theta - att_cmd[:, 1])
    yw = np.abs(_wrap(psi - att_cmd[:, 2]))
    if saturated_share is None and limits is not None and len(t):
        lo, hi, tq = limits
        at = (np.asarray(truth["u_z"]) <= lo) | (np.asarray(truth["u_z"]) >= hi)
        for k in ("tau_phi", "tau_theta", "tau_psi"):
            at |= np.abs(np.asarray(truth[k])) >= tq
        saturated_share = float(at.mean())
    gust = (np.asarray(truth["delta_x"]) != 0) | (np.asarray(truth["delta_y"]) != 0) | (np.asarray(truth["delta_z"]) != 0)
    h = {"rows": int(len(t)), "max_tilt_rad": float(tilt.max()) if len(t) else 0.0,
         "lost_at_s": _first(lost, t),
         "roll_pitch_error_max_rad": float(rp[late].max()) if late.any() else 0.0,
         "roll_pitch_runaway_at_s": _first(late & (rp > ATTITUDE_RUNAWAY), t),
         "yaw_error_max_rad": float(yw[late].max()) if late.any() else 0.0,
         "yaw_runaway_at_s": _first(late & (yw > YAW_RUNAWAY), t),
         "psi_max_abs_rad": float(np.abs(psi).max()) if len(t) else 0.0,
         "gust_seconds": float(gust.sum() * (t[1] - t[0])) if len(t) > 1 else 0.0,
         "saturated_share": saturated_share, "sliding": {}}
    if sigma is not None:
        sigma = np.asarray(sigma, float)
        for i, sub in enumerate(SUBS):
            s = np.abs(sigma[:, i])
            if not np.isfinite(s).any():
                continue
            sl = np.where(late & np.isfinite(s), s, -1.0)
            j = int(np.argmax(sl))
            h["sliding"][sub] = {"max_after_climb": float(max(sl[j], 0.0)), "at_s": float(t[j]) if sl[j] >= 0 else None,
                                 "final": float(s[-1])}
    if estimate is not None:
        h["estimate"] = dict(estimate)
    return h


def flags(h: dict, bands: dict | None = None, wind_enabled: bool = True) -> list:
    """The flags a run's health raises (see the module's docstring), failures first. bands: the
    band of each subsystem's sliding variable (the law's `band`; None: no sliding flags)."""
    out = []
    if h.get("lost_at_s") is not None:
        out.append({"id": "lost", "severity": FAILURE, "at_s": h["lost_at_s"], "max_tilt_rad": h["max_tilt_rad"]})
    if h.get("roll_pitch_runaway_at_s") is not None:
        out.append({"id": "attitude_runaway", "severity": FAILURE, "at_s": h["roll_pitch_runaway_at_s"],
                    "max_rad": h["roll_pitch_error_max_rad"], "bound_rad": ATTITUDE_RUNAWAY})
    if h.get("yaw_runaway_at_s") is not None:
        out.append({"id": "yaw_runaway", "severity": FAILURE, "at_s": h["yaw_runaway_at_s"],
                    "max_rad": h["yaw_error_max_rad"], "psi_max_abs_rad": h.get("psi_max_abs_rad"),
                    "bound_rad": YAW_RUNAWAY})
    for sub, s in (h.get("sliding") or {}).items():
        b = (bands or {}).get(sub)
        if not b or not b > 0 or s.get("at_s") is None:
            continue
        ratio = s["max_after_climb"] / b
        if ratio > SLIDING_BANDS:
            final = s["final"] / b
            out.append({"id": "sliding_diverged" if final > SLIDING_BANDS else "sliding_left_band",
                        "severity": FAILURE if final > SLIDING_BANDS else WARNING, "subsystem": sub,
                        "at_s": s["at_s"], "max": s["max_after_climb"], "bands": ratio, "final_bands": final,
                        "band": b})
    sat = h.get("saturated_share")
    if sat is not None and sat > SATURATED_SHARE:
        out.append({"id": "saturated", "severity": WARNING, "share": float(sat), "bound": SATURATED_SHARE})
    est = h.get("estimate") or {}
    off = {k: float(est[k]) for k, v in ESTIMATE_BOUNDS.items() if est.get(k) is not None and est[k] > v}
    if off:
        out.append({"id": "estimate_off", "severity": WARNING, "errors": off,
                    "bounds": {k: ESTIMATE_BOUNDS[k] for k in off}})
    if h.get("gust_seconds") is not None and h["gust_seconds"] <= 0:
        out.append({"id": "no_gusts", "severity": WARNING, "wind_enabled": bool(wind_enabled)})
    rank = {FAILURE: 0, WARNING: 1}
    return sorted(out, key=lambda f: (rank[f["severity"]], IDS.index(f["id"])))


def failed(fl: list) -> bool:
    """Whether any flag is a failure: the run's indices do not measure tracking."""
    return any(f["severity"] == FAILURE for f in fl)


def sliding_bands(params: dict, controller: str, h: float) -> dict:
    """The band of each subsystem's sliding variable for the laws of `controller` that declare
    one (fc/laws: `band`), from the full parameter set."""
    if controller not in laws.IDS:
        return {}
    out = {}
    for sub in SUBS:
        L = laws.law_for(laws.IDS[controller], sub)
        if hasattr(L, "band"):
            try:
                out[sub] = float(L.band(params, sub, input_gain(params, sub), h))
            except (KeyError, ValueError, ZeroDivisionError):
                continue
    return out


def finite_or_none(v):
    return float(v) if v is not None and math.isfinite(v) else None
