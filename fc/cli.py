"""`fcu` (or `python -m fc`): the flight-controller process. The command is not called `fc`: that
is a bash and zsh builtin (the history editor)."""
from __future__ import annotations

import argparse
import os
import sys


def default_storage(sysid: int) -> str:
    """Where the FC keeps its parameters unless told: with the environment it is installed in
    (a virtual environment's own folder, so each clone and its .venv has its own, as PX4 SITL
    keeps its parameters with its build), else the user's state folder."""
    name = f"fc-sysid{sysid}.json"
    if sys.prefix != sys.base_prefix:           # a virtual environment
        return os.path.join(sys.prefix, "var", "quad-smc-sitl", name)
    base = os.environ.get("XDG_STATE_HOME") or os.path.expanduser("~/.local/state")
    return os.path.join(base, "quad-smc-sitl", name)


def _main(argv=None) -> int:
    ap = argparse.ArgumentParser(
        prog="fcu", description="Flight controller: the paper's PD / DSMC / ISMC behind a MAVLink "
        "autopilot (GCS link), stepped by the simulator's clock (HIL link).")
    ap.add_argument("--hil", default="udpin:127.0.0.1:4560",
                    help="HIL link endpoint: udpin:HOST:PORT, where our simulator sends (default udpin:127.0.0.1:4560), "
                         "or tcp:HOST:PORT, a simulator's TCP server that the FC connects to as PX4 does "
                         "(jMAVSim, Gazebo, sitl --px4)")
    ap.add_argument("--hil-peer", default=None, metavar="HOST:PORT",
                    help="the simulator's address (sitl --from-port): only it may drive the HIL link; "
                         "without it, the first valid state's sender does")
    ap.add_argument("--gcs", default="udpout:127.0.0.1:14550",
                    help="GCS link endpoint (default udpout:127.0.0.1:14550, where QGC/MAVProxy listen)")
    ap.add_argument("--gcs-from-port", type=int, default=0, metavar="PORT",
                    help="send the GCS link (udpout) from this local UDP port (default: any free one), "
                         "so that a ground station can listen to this FC alone")
    ap.add_argument("--sysid", type=int, default=1, help="MAVLink system id (default 1)")
    ap.add_argument("--param", action="append", default=[], metavar="NAME=VALUE",
                    help="set a parameter at start (repeatable; not saved)")
    ap.add_argument("--storage", default=None,
                    help="parameter storage file: loaded at start, written atomically on every "
                    "change (default: in the virtual environment, VENV/var/quad-smc-sitl/"
                    "fc-sysid<N>.json; outside one, ~/.local/state/quad-smc-sitl/)")
    ap.add_argument("--no-storage", action="store_true", help="keep parameters in memory only")
    ap.add_argument("--signing-key", default=None, metavar="FILE",
                    help="MAVLink 2 signing on the GCS link: FILE holds 64 hex digits or a passphrase "
                         "(MAVProxy's 'signing key PASSPHRASE'); changes then need signed messages")
    a = ap.parse_args(argv)
    from .common.link import UdpLink
    from .common.tcp_link import TcpSimLink
    from .node import Node, serve
    from .param_table import ParamError, ParamStore
    if not 1 <= a.sysid <= 255:
        print("fcu: --sysid must be in 1..255", file=sys.stderr)
        return 2
    params = ParamStore()
    storage = None
    if not a.no_storage:
        storage = a.storage or default_storage(a.sysid)
        print(f"fcu: parameters kept in {storage}"
              + ("" if a.storage else " (--storage FILE to choose, --no-storage for none)"), flush=True)
        if os.path.exists(storage):
            from .control import FlightController
            try:
                warns = params.load_file(storage)
                try:
                    FlightController(params.gains())
                except ValueError as e:     # each value in range, together not a controller
                    params = ParamStore()
                    raise ParamError(f"its values make no controller ({e})") from None
                for w in warns:
                    print(f"fcu: {w}", file=sys.stderr)
                print(f"fcu: parameters loaded from {storage}", flush=True)
            except (OSError, ParamError) as e:
                # nothing is lost: the file is kept beside, and changes are saved from now on
                path, bad = storage, f"{storage}.bad"
                try:
                    os.replace(storage, bad)
                    kept = f"kept as {bad}"
                except OSError as e2:
                    kept, storage = f"cannot be moved aside ({e2.strerror}): changes will not be saved", None
                print(f"fcu: cannot load parameters from {path}: {e}; using "
                      f"defaults; the file is {kept}", file=sys.stderr)
    for kv in a.param:
        name, sep, val = kv.partition("=")
        try:
            if not sep:
                raise ParamError(f"--param {kv!r}: expected NAME=VALUE")
            try:
                v = float(val)
            except ValueError:
                raise ParamError(f"--param {kv!r}: {val.strip()!r} is not a number") from None
            params.set(name.strip(), v)
        except ParamError as e:
            print(f"fcu: {e}", file=sys.stderr)
            return 2
    from .control import FlightController
    try:
        FlightController(params.gains())
    except ValueError as e:         # values each in range, together not a controller
        print(f"fcu: the parameters do not make a controller: {e}", file=sys.stderr)
        return 2
    try:
        peer = None
        if a.hil_peer is not None and str(a.hil).startswith("tcp:"):
            raise ValueError("--hil-peer names a UDP simulator's address; over --hil tcp: the FC connects to "
                             "the one simulator it is given, so it does not apply")
        if a.hil_peer is not None:
            host, sep, port = a.hil_peer.rpartition(":")
            if not sep or not port.isdigit() or not 0 < int(port) < 65536:
                raise ValueError(f"--hil-peer {a.hil_peer!r}: expected HOST:PORT")
            peer = (host or "127.0.0.1", int(port))
        if not 0 <= a.gcs_from_port < 65536:
            raise ValueError(f"--gcs-from-port {a.gcs_from_port}: not a UDP port")
        flag = "--gcs"
        gcs = UdpLink(a.gcs, sysid=a.sysid, compid=1, local_port=a.gcs_from_port)
        flag = "--hil"
        if str(a.hil).startswith("tcp:"):      # a simulator's TCP server, as PX4 connects to it
            hil = TcpSimLink(a.hil, sysid=a.sysid, compid=1, log=lambda s: print(s, flush=True))
        else:
            hil = UdpLink(a.hil, sysid=a.sysid, compid=1, relock=2.0, peer=peer)
    except ValueError as e:
        print(f"fcu: {e}", file=sys.stderr)
        return 2
    except OSError as e:
        print(f"fcu: {flag} {e.strerror or e}; another fcu or gcs launch running? give {flag} another port",
              file=sys.stderr)
        return 2
    if a.signing_key:
        from .signing import SigningError, SigningState, enable, load_key
        state = SigningState(storage + ".signing") if storage else None
        try:
            enable(gcs.mav, load_key(a.signing_key), state=state)
        except SigningError as e:
            print(f"fcu: {e}", file=sys.stderr)
            return 2
        if state is not None and state.error:
            print(f"fcu: {'' if state.missing else 'WARNING: '}signing state {state.error}: starting from the clock "
                  "(nothing stamped before this start is taken)", file=sys.stdout if state.missing else sys.stderr,
                  flush=True)
        print("fcu: MAVLink 2 signing on the GCS link: changes need a signed message"
              + (f"; timestamps kept in {state.path}" if state else
                 " (no storage: a new stream must be stamped after this start)"), flush=True)
    for name, link in (("GCS", gcs), ("HIL", hil)):
        if link.kind == "tcp":
            continue                    # the FC connects out, to the simulator it was given
        host = link.sock.getsockname()[0]
        if name == "GCS" and a.signing_key:
            continue                    # signed: what changes the vehicle needs the key
        if link.kind == "udpin" and host != "127.0.0.1":
            print(f"fcu: WARNING: the {name} link listens on {host}:{link.local_port}, reachable from "
                  "other hosts, and MAVLink has no authentication here: anyone who reaches it can "
                  "command the vehicle", file=sys.stderr)
        elif link.kind == "udpout" and link.peer[0] != "127.0.0.1":
            print(f"fcu: WARNING: the {name} link talks to {link.peer[0]}, another host, without "
                  "authentication", file=sys.stderr)
    print(f"fcu: autopilot sysid {a.sysid}; GCS link {a.gcs} (local port {gcs.local_port}); "
          f"HIL link {a.hil} (port {hil.local_port})"
          + (f", from {peer[0]}:{peer[1]} only" if peer else ""), flush=True)
    node = Node(gcs, hil, params, log=lambda s: print(s, flush=True), storage=storage)
    return serve(node, log=lambda s: print(s, flush=True), restore_signals=False)


def main(argv=None) -> int:
    """The command; Ctrl-C before the loop has started (during the imports) is exit 130, quietly."""
    try:
        return _main(argv)
    except KeyboardInterrupt:
        print("fcu: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
