"""The words of the failure flags (gcs.analysis.flags): one sentence per flag, chosen by its id
and filled with its numbers, a short status for a table's cell, and counts over many runs
(campaigns, sensitivity analyses). Presentation only: the flags are computed elsewhere."""
from __future__ import annotations

from gcs.analysis.flags import AIRBORNE, BOUNDS_TEXT, FAILURE

NAMES = {"lost": "lost the vehicle", "attitude_runaway": "attitude runaway", "yaw_runaway": "yaw runaway",
         "sliding_diverged": "sliding variable diverged", "saturated": "actuators saturated",
         "sliding_left_band": "left its sliding mode", "estimate_off": "estimate off the truth",
         "no_gusts": "no gusts acted"}
ESTIMATE_WORDS = {"horizontal_rms_m": ("horizontal", "m"), "vertical_rms_m": ("vertical", "m"),
                  "roll_pitch_rms_rad": ("roll / pitch", "rad"), "yaw_rms_rad": ("yaw", "rad")}


def _when(f) -> str:
    """'passed 0.5 rad at t = 62.0 s', or that it was beyond already when the climb ended."""
    if f["at_s"] <= AIRBORNE + 1e-9:
        return f"was beyond {f['bound_rad']:g} rad already when the {AIRBORNE:g} s climb ended"
    return f"passed {f['bound_rad']:g} rad at t = {f['at_s']:.1f} s"


def sentence(f: dict, rotor_level: bool = False) -> str:
    """What one flag says, with its numbers."""
    i = f["id"]
    if i == "lost":
        return f"lost the vehicle at t = {f['at_s']:.1f} s (tilt up to {f['max_tilt_rad']:.2f} rad)"
    if i == "attitude_runaway":
        return (f"attitude runaway: its roll / pitch error {_when(f)} (up to {f['max_rad']:.2f} rad)")
    if i == "yaw_runaway":
        turn = f.get("psi_max_abs_rad")
        return (f"yaw runaway: its yaw error {_when(f)} (up to {f['max_rad']:.2f} rad"
                + (f"; |psi| reached {turn:.2f} rad" if turn is not None else "") + ")")
    if i in ("sliding_diverged", "sliding_left_band"):
        what = "diverged" if i == "sliding_diverged" else "left its band and came back"
        return (f"its {f['subsystem']} sliding variable {what}: {f['max']:.3g} at t = {f['at_s']:.1f} s, "
                f"{f['bands']:.0f} times its band {f['band']:.3g}; {f['final_bands']:.0f} bands at the end")
    if i == "saturated":
        what = "a motor command at 0 or 1" if rotor_level else "its thrust or a torque at the vehicle's limit"
        return (f"actuators saturated: {what} on {f['share']:.0%} of the steps (bound {f['bound']:.0%}): "
                "the vehicle did not get all of the law's command")
    if i == "estimate_off":
        return "its estimate was off the truth: " + ", ".join(
            f"{ESTIMATE_WORDS[k][0]} RMS {v:.3g} {ESTIMATE_WORDS[k][1]} (bound {f['bounds'][k]:g})"
            for k, v in f["errors"].items())
    if i == "no_gusts":
        return ("no gust acted in the flown mission" + ("" if f.get("wind_enabled", True) else " (wind disabled)"))
    return i


def status(flags: list) -> str:
    """A table cell: 'ok', or the flags' names, failures in bold."""
    fl = [f for f in flags if f["id"] != "no_gusts"]       # said once for the experiment, not per run
    if not fl:
        return "ok"
    fail = [NAMES[f["id"]] for f in fl if f["severity"] == FAILURE]
    warn = [NAMES[f["id"]] for f in fl if f["severity"] != FAILURE]
    return "; ".join(([f"**failed: {', '.join(dict.fromkeys(fail))}**"] if fail else [])
                     + ([f"warning: {', '.join(dict.fromkeys(warn))}"] if warn else []))


def label(c: str, flags: list) -> str:
    """A controller's name in a table, marked when its run failed."""
    return f"{c} (failed)" if any(f["severity"] == FAILURE for f in flags) else c


def run_lines(runs: dict, rotor_level: bool = False) -> list:
    """One bullet per run: its flags' sentences, or that it raised none."""
    out = []
    for c, fl in runs.items():
        fl = [f for f in fl if f["id"] != "no_gusts"]
        if not fl:
            out.append(f"- {c}: flew the mission, no flag.")
            continue
        fails = [f for f in fl if f["severity"] == FAILURE]
        words = "; ".join(sentence(f, rotor_level) for f in fl)
        out.append(f"- **{c}: failed**: {words}. Its indices measure a failed flight, not tracking."
                   if fails else f"- {c}: flew the mission, with a warning: {words}.")
    return out


def counts(rows: list, key: str = "flags") -> dict:
    """Over many runs' rows (each with a comma list of flag ids in `key`): flag id -> count."""
    out = {}
    for r in rows:
        for i in set((r.get(key) or "").split(",")) - {""}:
            out[i] = out.get(i, 0) + 1
    return out


def count_words(n_runs: int, c: dict) -> str:
    """'lost the vehicle 12 of 32, actuators saturated 32 of 32' (failures first), or 'none'."""
    order = list(NAMES)
    parts = [f"{NAMES.get(i, i)} {k} of {n_runs}" for i, k in sorted(c.items(), key=lambda x: order.index(x[0])
                                                                       if x[0] in order else 99)]
    return ", ".join(parts) or "none"


BOUNDS = BOUNDS_TEXT
