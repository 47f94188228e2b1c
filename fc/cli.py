"""`fc`: the flight-controller process."""
from __future__ import annotations

import argparse
import sys


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(
        prog="fc", description="Flight controller: the paper's PD / DSMC / ISMC behind a MAVLink "
        "autopilot (GCS link), stepped by the simulator's clock (HIL link).")
    ap.add_argument("--hil", default="udpin:127.0.0.1:4560",
                    help="HIL link endpoint, where the simulator connects (default udpin:127.0.0.1:4560)")
    ap.add_argument("--gcs", default="udpout:127.0.0.1:14550",
                    help="GCS link endpoint (default udpout:127.0.0.1:14550, where QGC/MAVProxy listen)")
    ap.add_argument("--sysid", type=int, default=1, help="MAVLink system id (default 1)")
    ap.add_argument("--param", action="append", default=[], metavar="NAME=VALUE",
                    help="set a parameter at start (repeatable)")
    a = ap.parse_args(argv)
    from .link import UdpLink
    from .node import Autopilot, serve
    from .params import ParamError, ParamStore
    if not 1 <= a.sysid <= 255:
        print("fc: --sysid must be in 1..255", file=sys.stderr)
        return 2
    params = ParamStore()
    for kv in a.param:
        name, sep, val = kv.partition("=")
        try:
            if not sep:
                raise ParamError(f"--param {kv!r}: expected NAME=VALUE")
            params.set(name.strip(), float(val))
        except (ParamError, ValueError) as e:
            print(f"fc: {e}", file=sys.stderr)
            return 2
    try:
        gcs = UdpLink(a.gcs, sysid=a.sysid, compid=1)
        hil = UdpLink(a.hil, sysid=a.sysid, compid=1)
    except (ValueError, OSError) as e:
        print(f"fc: {e}", file=sys.stderr)
        return 2
    print(f"fc: autopilot sysid {a.sysid}; GCS link {a.gcs} (local port {gcs.local_port}); "
          f"HIL link {a.hil} (port {hil.local_port})", flush=True)
    pilot = Autopilot(gcs, hil, params, log=lambda s: print(s, flush=True))
    return serve(pilot, log=lambda s: print(s, flush=True))


if __name__ == "__main__":
    sys.exit(main())
