"""`gcs analyze LOG.tlog`: the error indices of eq. (70) (every declared one, gcs.analysis.indices)
and the energy of eq. (71) from any log with the standard messages."""
from __future__ import annotations

import json
import math
import sys

from gcs.analysis.indices import ENERGY_UNIT, GROUPS, INDEX_NAMES, index_unit
from gcs.analysis.tlog import LogError, analyze, load_tlog, mission_end
from gcs.link.jsonio import json_safe

ANALYZE_SLACK = 0.05      # s: the last telemetry sample may fall this short of the mission's end


def main(a) -> int:
    if a.duration is not None and not (math.isfinite(a.duration) and a.duration > 0):
        print(f"gcs analyze: --duration must be a number of seconds > 0, got {a.duration}", file=sys.stderr)
        return 2
    try:
        log = load_tlog(a.log)
    except LogError as e:
        print(f"gcs analyze: {e}", file=sys.stderr)
        return 2
    duration, source = a.duration, "--duration"
    if duration is None:
        duration, source = mission_end(log), "the mission's end, from the log"
        if duration is None:
            source = "the whole log (it does not say where its mission ends)"
    res = {"log": a.log, "duration": duration, "duration_from": source, **analyze(log, duration)}
    dmg = log.get("damage") or {}
    if dmg.get("bytes"):     # garbage between packets, or packets whose CRC is wrong: said, not hidden
        res["damage"] = dmg
        print(f"gcs analyze: WARNING: {a.log}: {dmg['bytes']} byte(s) frame no MAVLink packet"
              + (f" ({dmg['bad_crc']} packet(s) of the messages read fail their CRC)" if dmg.get("bad_crc") else "")
              + ": the log is damaged; the indices are of what could be read", file=sys.stderr)
    # a log cut short (a killed run, a copy in progress) or a --duration beyond the log: the
    # indices cover less than was asked, which a script must not take for the mission's
    res["complete"] = duration is None or res["mission_time"] >= duration - ANALYZE_SLACK
    short = None
    if not res["complete"]:
        short = (f"the log ends at {res['mission_time']:.2f} s of mission time, but "
                 + (f"--duration asks for {duration:g} s" if source == "--duration" else
                    f"its mission is {duration:g} s long (the FC's t_end)")
                 + f": the indices cover [0, {res['mission_time']:.2f}] s only")
        res["warning"] = short
    if a.json:
        print(json.dumps(json_safe(res), indent=2))
    else:
        print(f"{a.log}: {res['samples']} samples, [0, {res['mission_time']:.2f}] s of mission time ({source})")
        for grp in GROUPS:
            r = res.get(grp)
            if r:
                print(f"  {grp:12s} " + "  ".join(f"{k} {r[k]:.5g} {index_unit(grp, k)}" for k in INDEX_NAMES))
        if res.get("energy") is not None:
            print(f"  energy       {res['energy']:.5g} {ENERGY_UNIT} (eq. 71: the FC's 1 kHz integral), "
                  f"{res['energy_sampled']:.5g} from the telemetry samples")
    if short:
        print(f"gcs analyze: WARNING: {short} (exit 1)", file=sys.stderr)
        return 1
    return 0
