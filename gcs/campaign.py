"""`gcs campaign`: an experiment's controllers over many gust seeds, in one process.

Each run is gcs.inprocess.simulate (the compiled loop around the sitl and fc kernels, bit for bit
the three-process run), scored with the error indices of gcs.analysis sampled at every step.
Runs go to a pool of threads, one per core by default (the compiled loop releases the GIL).
Writes campaign.json (every run, and mean / standard deviation per controller) and campaign.md.
"""
from __future__ import annotations

import json
import os
import time

import numpy as np

GROUPS = ("attitude", "altitude", "translation")
INDICES = ("IAE", "ISE", "ITAE", "ITSE")


def summarise(runs) -> dict:
    """Mean, standard deviation, min and max of every index and the energy, per controller."""
    out = {}
    for name in dict.fromkeys(r["name"] for r in runs):
        rs = [r for r in runs if r["name"] == name]
        s = {"runs": len(rs)}
        for grp in GROUPS:
            s[grp] = {}
            for k in INDICES:
                v = np.array([r[grp][k] for r in rs])
                s[grp][k] = {"mean": float(v.mean()), "std": float(v.std(ddof=1)) if len(v) > 1 else 0.0,
                             "min": float(v.min()), "max": float(v.max())}
        v = np.array([r["energy"] for r in rs])
        s["energy"] = {"mean": float(v.mean()), "std": float(v.std(ddof=1)) if len(v) > 1 else 0.0,
                       "min": float(v.min()), "max": float(v.max())}
        out[name] = s
    return out


def _table(summary) -> str:
    lines = ["| Controller | runs | attitude ISE | altitude ISE | translation ISE | energy |",
             "|---|---|---|---|---|---|"]
    for name, s in summary.items():
        cell = lambda d: f"{d['mean']:.4g} ± {d['std']:.2g}"   # noqa: E731
        lines.append(f"| {name} | {s['runs']} | {cell(s['attitude']['ISE'])} | {cell(s['altitude']['ISE'])} | "
                     f"{cell(s['translation']['ISE'])} | {cell(s['energy'])} |")
    return "\n".join(lines)


def run_campaign(config_path: str, out_dir: str, seeds, controllers=None, duration=None,
                 workers=None, log=print, wind_window=None) -> dict:
    from .experiment import (CTRL_IDS, ConfigError, _gains_certificates, gust_coverage, load_config,
                             make_out_dir, set_wind_window)
    from .inprocess import campaign
    from .report import json_safe
    from .trajectories import mission_items
    cfg = load_config(config_path)
    set_wind_window(cfg, wind_window)
    ctrls = controllers or cfg["controllers"]
    for c in ctrls:
        if c not in CTRL_IDS:
            raise ConfigError(f"unknown controller {c!r}; known: {', '.join(CTRL_IDS)}")
    if not seeds:
        raise ConfigError("no seeds")
    duration = float(duration if duration is not None else cfg["duration"])
    if not (np.isfinite(duration) and duration > 0):
        raise ConfigError(f"duration must be > 0, got {duration}")
    _gains_certificates(cfg, lambda s: None)
    tr = cfg["trajectory"]
    items = mission_items(cfg["trajectory_obj"], duration, float(tr.get("sample_dt", 0.1)),
                          int(tr.get("knots_xy", 10)), int(tr.get("knots_z", 1)))
    jobs = [{"name": c, "seed": int(sd), "sitl_cfg": cfg["sitl"], "items": items, "duration": duration,
             "params": dict(cfg["params"], CTRL_TYPE=CTRL_IDS[c])} for c in ctrls for sd in seeds]
    make_out_dir(out_dir)
    log(f"gcs campaign: {cfg['name']}: {', '.join(ctrls)} x {len(seeds)} seeds = {len(jobs)} runs "
        f"of {duration:g} s, {workers or os.cpu_count()} at a time")
    gust_s, gust_note = gust_coverage(cfg, duration)
    if gust_note:
        log(f"gcs campaign: note: {gust_note}")
    done = [0]
    t0 = time.monotonic()

    def progress(r):
        done[0] += 1
        log(f"gcs campaign: [{done[0]}/{len(jobs)}] {r['name']} seed {r['seed']}: attitude ISE "
            f"{r['attitude']['ISE']:.4g}, altitude ISE {r['altitude']['ISE']:.4g}, energy "
            f"{r['energy']:.4g} ({r['simulated_seconds']:.0f} s in {r['wall_seconds']:.2f} s)")

    res = campaign(jobs, workers=workers, progress=progress)
    summary = summarise(res["runs"])
    out = {"config": cfg["path"], "duration": duration, "seeds": [int(s) for s in seeds],
           "controllers": ctrls, "workers": res["workers"], "wall_seconds": res["wall_seconds"],
           "simulated_seconds": res["simulated_seconds"],
           "simulated_seconds_per_wall_second": res["simulated_seconds_per_wall_second"],
           "indices": "gcs.analysis.indices on every 1 kHz step (the .tlog analysis samples at TLM_RATE)",
           "gusts": {"seconds_in_mission": gust_s, "window": list(cfg["sitl"].wind.window or []),
                     "note": gust_note},
           "summary": summary, "runs": res["runs"]}
    path = os.path.join(out_dir, "campaign.json")
    with open(path, "w") as f:
        json.dump(json_safe(out), f, indent=1)
    md = os.path.join(out_dir, "campaign.md")
    with open(md, "w") as f:
        f.write(f"# Campaign: {cfg['name']}\n\n{len(jobs)} runs of {duration:g} s, seeds "
                f"{seeds[0]}..{seeds[-1]}, in {res['wall_seconds']:.1f} s wall "
                f"({res['simulated_seconds_per_wall_second']:.0f} simulated s per wall s on "
                f"{res['workers']} threads). Mean ± standard deviation over the seeds.\n\n"
                + (f"**Note: {gust_note}.**\n\n" if gust_note else "")
                + _table(summary) + "\n")
    log(_table(summary))
    log(f"gcs campaign: {res['simulated_seconds']:.0f} simulated s in {time.monotonic() - t0:.1f} s wall "
        f"({res['simulated_seconds_per_wall_second']:.0f} per wall s); wrote {path} and {md}")
    return out
