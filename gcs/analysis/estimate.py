"""A flight on sensors (the FC flew its estimate): the truth log against the telemetry.

With sensors the FC's telemetry is its estimate, so the telemetry's indices measure the error of
the estimate against the reference, not the vehicle's. Here both are taken at the telemetry's
samples (the same clock: the simulation's): the truth log's state at each sample gives

- the indices on truth (translation, altitude against the reference the FC reports; attitude
  against its attitude command), which replace the telemetry's in results.json and report.md;
- the estimate's error (telemetry minus truth): horizontal and vertical position, roll and pitch,
  yaw, RMS and max, over the mission after the climb (t >= AFTER s).
"""
from __future__ import annotations

import numpy as np

from gcs.analysis.indices import indices

AFTER = 10.0        # s of mission: the climb is over (the checks' "after 10 s")


def _at(truth, t):
    """Truth rows at the mission times t (the nearest step; both on the simulation clock)."""
    tf = truth["t_flight"]
    i = np.clip(np.searchsorted(tf, t - 5e-7), 0, len(tf) - 1)
    return truth[i]


def _wrap(a):
    return (a + np.pi) % (2 * np.pi) - np.pi


def _stats(e) -> dict:
    e = np.abs(np.asarray(e, float))
    return {"rms": float(np.sqrt(np.mean(e ** 2))) if len(e) else None,
            "max": float(e.max()) if len(e) else None}


def _sampled(log, key, truth, duration):
    """(the telemetry's times over the mission, their selection, the truth rows at them)."""
    t = log[key]
    sel = t <= duration + 1e-9
    return t[sel], sel, _at(truth, t[sel])


def truth_errors(log: dict, truth, duration: float):
    """(the telemetry's times over the mission, the true position's error from the reference
    there): what a flight on sensors is scored on."""
    t, sel, tr = _sampled(log, "pos_t", truth, duration)
    return t, np.stack([tr["px"], tr["py"], tr["pz"]], axis=1) - log["ref"][sel]


def truth_attitude_errors(log: dict, truth, duration: float):
    """(the telemetry's attitude times over the mission, the true attitude's error from the
    attitude command there, yaw wrapped): what a flight on sensors is scored on."""
    ta, sa, tt = _sampled(log, "att_t", truth, duration)
    ea = np.stack([tt["phi"], tt["theta"], tt["psi"]], axis=1) - log["att_ref"][sa]
    ea[:, 2] = _wrap(ea[:, 2])
    return ta, ea


def on_truth(log: dict, truth, duration: float) -> tuple:
    """(indices on truth in analyze()'s layout for translation, altitude, attitude; the
    estimate's error) over [0, duration] of mission time."""
    t, sel, tr = _sampled(log, "pos_t", truth, duration)
    p = np.stack([tr["px"], tr["py"], tr["pz"]], axis=1)
    e = p - log["ref"][sel]
    scores = {"translation": indices(t, e), "altitude": indices(t, e[:, 2])}
    de = log["pos"][sel] - p
    late = t >= AFTER
    err = {"after_s": AFTER, "samples": int(late.sum()),
           "horizontal_m": _stats(np.hypot(de[late, 0], de[late, 1])),
           "vertical_m": _stats(de[late, 2])}
    if "att_t" in log:
        ta, sa, tt = _sampled(log, "att_t", truth, duration)
        a = np.stack([tt["phi"], tt["theta"], tt["psi"]], axis=1)
        _, ea = truth_attitude_errors(log, truth, duration)
        scores["attitude"] = indices(ta, ea)
        da = log["att"][sa] - a
        da[:, 2] = _wrap(da[:, 2])
        la = ta >= AFTER
        err["roll_pitch_rad"] = _stats(np.hypot(da[la, 0], da[la, 1]))
        err["yaw_rad"] = _stats(da[la, 2])
    return scores, err
