"""A telemetry log as arrays, and its error indices and energy (gcs.analysis.indices).

`load_tlog` reads any .tlog with the standard messages (LOCAL_POSITION_NED with
POSITION_TARGET_LOCAL_NED, ATTITUDE with ATTITUDE_TARGET, matched by time_boot_ms); the FC's
DEBUG_FLOAT_ARRAY "CTRL" adds the mission clock, the exact control inputs, the sliding variables
and the FC's 1 kHz energy integral when present. `analyze` gives every declared index of every
group over [0, duration] of mission time, and the energy.
"""
from __future__ import annotations

import functools
import os

import numpy as np

from fc.telemetry_format import CTRL_FIELDS
from gcs.analysis.indices import energy, indices, wrap
from gcs.link import tlogread


def _quat_to_euler(q):
    q = np.asarray(q, dtype=float)
    q = q / np.linalg.norm(q, axis=1, keepdims=True)
    w, x, y, z = q.T
    roll = np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = np.arcsin(np.clip(2 * (w * y - z * x), -1, 1))
    yaw = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return np.stack([roll, pitch, yaw], axis=1)


class LogError(ValueError):
    pass


def load_tlog(path: str, frame: dict | None = None) -> dict:
    """Read a telemetry log into arrays (paper frame, z up). Raises LogError with a reason. A file
    is parsed once per version (its size and modification time): the experiment's summary, its
    checks and its figures all read the same arrays.

    frame: the log of an autopilot whose local frame is not the simulator's (PX4: its origin is
    where it booted) and whose mission clock is not in its telemetry: {"t0_ms": the mission's
    start on its clock, "origin_ned": its local origin in the simulator's NED frame}. Each
    position is then paired with the last target sent at or before it (PX4 streams the two from
    different topics), each attitude with the last attitude target."""
    if not os.path.exists(path):
        raise LogError(f"{path}: no such file")
    st = os.stat(path)
    key = None if frame is None else (float(frame["t0_ms"]), tuple(float(v) for v in frame["origin_ned"]))
    return _load_tlog(os.path.abspath(path), st.st_size, st.st_mtime_ns, key)


@functools.lru_cache(maxsize=8)
def _load_tlog(path: str, size: int, mtime_ns: int, frame=None) -> dict:
    try:
        msgs = tlogread.read(path, TLOG_TYPES)
    except OSError as e:
        raise LogError(f"{path}: cannot read: {e}") from None
    return _from_messages(path, msgs, frame)


def _held(a: dict, b: dict):
    """(times of a, a's values, b's last value at or before each): b held between its samples;
    a's samples before b's first are left out."""
    ka, kb = np.array(sorted(a), dtype=float), np.array(sorted(b), dtype=float)
    j = np.searchsorted(kb, ka, side="right") - 1
    ok = j >= 0
    vb = [b[k] for k in sorted(b)]
    return ka[ok], np.array([a[k] for k, o in zip(sorted(a), ok) if o]), np.array([vb[i] for i in j[ok]])


TLOG_TYPES = ("LOCAL_POSITION_NED", "POSITION_TARGET_LOCAL_NED", "ATTITUDE", "ATTITUDE_TARGET",
              "DEBUG_FLOAT_ARRAY")


def _from_messages(path: str, msgs: dict, frame=None) -> dict:
    lp, pt, att, at, ctrl = {}, {}, {}, {}, []
    for _, m in msgs["LOCAL_POSITION_NED"]:
        lp[m["time_boot_ms"]] = (m["x"], m["y"], m["z"], m["vx"], m["vy"], m["vz"])
    for _, m in msgs["POSITION_TARGET_LOCAL_NED"]:
        pt[m["time_boot_ms"]] = (m["x"], m["y"], m["z"], m["vx"], m["vy"], m["vz"])
    for _, m in msgs["ATTITUDE"]:
        att[m["time_boot_ms"]] = (m["roll"], m["pitch"], m["yaw"])
    for _, m in msgs["ATTITUDE_TARGET"]:
        at[m["time_boot_ms"]] = tuple(m["q"])
    for _, m in msgs["DEBUG_FLOAT_ARRAY"]:
        if m["name"] == "CTRL":
            ctrl.append((m["time_usec"], m["data"]))
    if not pt or not lp:
        raise LogError(f"{path}: no LOCAL_POSITION_NED / POSITION_TARGET_LOCAL_NED pairs: "
                       "not a flight log, or no mission was flown")
    out = {"path": path}
    # mission clock: from the FC's CTRL array when present, else the first position target
    if frame is not None:
        t0_ms = frame[0]
    elif ctrl:
        tu = np.array([c[0] for c in ctrl], dtype=np.int64)
        data = np.array([c[1][:len(CTRL_FIELDS)] for c in ctrl], dtype=float)
        i0 = int(np.argmin(data[:, 0]))
        t0_ms = (tu[i0] - int(round(data[i0, 0] * 1e6))) / 1000.0
        out["ctrl"] = {name: data[:, i] for i, name in enumerate(CTRL_FIELDS)}
        out["ctrl"]["t"] = (tu / 1000.0 - t0_ms) / 1000.0
    else:
        t0_ms = float(min(pt))
    if frame is None:
        keys = sorted(set(lp) & set(pt))
        P = np.array([lp[k] for k in keys])
        R = np.array([pt[k] for k in keys])
        kt = np.array(keys, dtype=float)
    else:                       # another autopilot's local frame: shifted into the simulator's
        kt, P, R = _held(lp, pt)
        o = np.array(frame[1] + (0.0, 0.0, 0.0))
        P, R = P + o, R + o
    t = (kt - t0_ms) / 1000.0
    sel = t >= -1e-9
    # NED -> z up: x = N, y = -E, z = -D
    flip = np.array([1.0, -1.0, -1.0])
    out["pos_t"] = t[sel]
    out["pos"] = P[sel, :3] * flip
    out["vel"] = P[sel, 3:6] * flip
    out["ref"] = R[sel, :3] * flip
    akeys = sorted(set(att) & set(at)) if frame is None else (att and at and sorted(att))
    if akeys:
        if frame is None:
            A = np.array([att[k] for k in akeys])
            Q = _quat_to_euler(np.array([at[k] for k in akeys]))
            ka = np.array(akeys, dtype=float)
        else:
            ka, A, Qr = _held(att, at)
            Q = _quat_to_euler(Qr)
        ta = (ka - t0_ms) / 1000.0
        sa = ta >= -1e-9
        out["att_t"] = ta[sa]
        out["att"] = A[sa] * flip          # (phi, theta, psi) = (roll, -pitch, -yaw)
        out["att_ref"] = Q[sa] * flip
    out["damage"] = dict(msgs.get(tlogread.DAMAGE) or {"bytes": 0, "bad_crc": 0})
    return out


def mission_end(log: dict):
    """The mission's own length (s) as the FC reported it (CTRL t_end), or None if the log does
    not say (a log of an older FC, or no timed reference)."""
    c = log.get("ctrl")
    if c is None or "t_end" not in c:
        return None
    v = c["t_end"][np.isfinite(c["t_end"]) & (c["t_end"] > 0)]
    return float(v[-1]) if len(v) else None


def analyze(log: dict, duration: float | None = None) -> dict:
    """Indices and energy from a loaded log, over [0, duration] of mission time."""
    res = {}
    t = log["pos_t"]
    sel = t <= duration + 1e-9 if duration else np.ones(len(t), bool)
    e = log["pos"][sel] - log["ref"][sel]
    res["translation"] = indices(t[sel], e)
    res["altitude"] = indices(t[sel], e[:, 2])
    res["samples"] = int(sel.sum())
    res["mission_time"] = float(t[sel][-1]) if sel.any() else 0.0
    if "att_t" in log:
        ta = log["att_t"]
        sa = ta <= duration + 1e-9 if duration else np.ones(len(ta), bool)
        ea = log["att"][sa] - log["att_ref"][sa]
        ea[:, 2] = wrap(ea[:, 2])
        res["attitude"] = indices(ta[sa], ea)
    else:
        res["attitude"] = None
    if "ctrl" in log:   # against the filtered reference the attitude loops track (CTRL 9-11)
        c = log["ctrl"]
        tc = c["t"]
        sc = tc <= duration + 1e-9 if duration else np.ones(len(tc), bool)
        ef = np.stack([c["phi"] - c["r_phi"], c["theta"] - c["r_theta"],
                       wrap(c["psi"] - c["r_psi"])], axis=1)[sc]
        res["attitude_filtered"] = indices(tc[sc], ef)
    if "ctrl" in log:
        c = log["ctrl"]
        tc = c["t"]
        sc = tc <= duration + 1e-9 if duration else np.ones(len(tc), bool)
        u = np.stack([c["u_z"], c["tau_phi"], c["tau_theta"], c["tau_psi"]], axis=1)[sc]
        res["energy"] = float(c["energy"][sc][-1]) if sc.any() else 0.0
        res["energy_sampled"] = energy(tc[sc], u)
        res["controller"] = int(c["ctrl"][0])
    else:
        res["energy"] = res["energy_sampled"] = None
    return res
