"""`gcs launch`: a sitl + fcu pair in the foreground for QGroundControl, MAVProxy or a script."""
from __future__ import annotations

import math
import signal
import socket
import sys
import time

from fc.cli import default_storage
from fc.common.link import parse_endpoint
from gcs.link.launcher import Pair


def main(a) -> int:
    try:
        parse_endpoint(a.gcs)
    except ValueError as e:
        print(f"gcs launch: --gcs: {e}", file=sys.stderr)
        return 2
    if not (math.isfinite(a.speed) and a.speed > 0):
        print(f"gcs launch: --speed must be a number > 0, got {a.speed}", file=sys.stderr)
        return 2
    probe = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        probe.bind(("127.0.0.1", a.hil_port))
    except OSError as e:
        print(f"gcs launch: UDP port {a.hil_port} (the HIL link) cannot be used: {e.strerror} (another "
              "`gcs launch` or `fcu` running? stop it, or give this one another: --hil-port N)", file=sys.stderr)
        return 1
    finally:
        probe.close()
    storage = a.storage or default_storage(1)
    print(f"gcs launch: parameters kept in {storage}" + ("" if a.storage else " (--storage FILE to choose)"),
          flush=True)
    pair = Pair(gcs=a.gcs, hil_port=a.hil_port, storage=storage, sitl_config=a.config,
                link_timeout=30, realtime=not a.fast, speed=a.speed, fc_out=None, sitl_out=None,
                signing_key=a.signing_key)
    print(f"gcs launch: fc sends its GCS link to {a.gcs} (point QGroundControl or "
          f"`mavproxy.py --master udpin:0.0.0.0:{a.gcs.rsplit(':', 1)[1]}` there); HIL link on "
          f"udpin:127.0.0.1:{a.hil_port}; "
          f"{'lockstep, as fast as possible' if a.fast else ('real time' if a.speed == 1 else f'{a.speed:g}x real time')}. "
          "Ctrl-C stops both.", flush=True)
    if not a.signing_key:
        print("gcs launch: the GCS link is not signed: any process that can send from the ground "
              "station's address can command the vehicle (--signing-key FILE; docs/PROTOCOL.md)", flush=True)
    # Ctrl-C reaches the whole process group: the pair may see it and exit before this loop
    # does, so the interruption is a flag (the exit status says it whatever came first)
    interrupted = []

    def on_int(signum, frame):
        interrupted.append(signum)
        raise KeyboardInterrupt
    old = signal.signal(signal.SIGINT, on_int)
    pair.start(delay=0.3)
    code = 0
    try:
        while pair.exited() is None:
            time.sleep(0.2)
        code = pair.exited()[1]
        time.sleep(0.2)             # a Ctrl-C that stopped the pair is handled here, if it was one
        print(f"gcs launch: a process exited (code {code}); stopping the other", file=sys.stderr)
    except KeyboardInterrupt:
        pass
    finally:
        signal.signal(signal.SIGINT, signal.SIG_IGN)        # (a second Ctrl-C while stopping)
        pair.stop()
        signal.signal(signal.SIGINT, old)
    if interrupted:
        code = 130                  # interrupted: the convention of every command
    print("gcs launch: stopped", flush=True)
    return code
