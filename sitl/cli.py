"""`sitl`: the simulated vehicle process (simulator side of the HIL link)."""
from __future__ import annotations

import argparse
import math
import sys

from .config import ConfigError, load


def _main(argv=None) -> int:
    ap = argparse.ArgumentParser(
        prog="sitl", description="Simulated quadrotor (the paper's model, RK4, Dryden gusts) "
        "stepping in lockstep with a flight controller over the MAVLink HIL link.")
    ap.add_argument("--config", default=None, help="YAML config (default: built-in paper scenario)")
    ap.add_argument("--fc", default="udpout:127.0.0.1:4560",
                    help="HIL link endpoint of the FC (default udpout:127.0.0.1:4560)")
    ap.add_argument("--px4", type=int, nargs="?", const=4560, default=None, metavar="PORT",
                    help="be the TCP server of PX4's simulator interface on PORT (default 4560) that an "
                         "autopilot connects to (PX4 SITL, fcu --hil tcp:...), instead of --fc")
    ap.add_argument("--from-port", type=int, default=0, metavar="PORT",
                    help="send from this local UDP port (default: any free one); give the FC "
                         "--hil-peer 127.0.0.1:PORT, so that only this simulator drives it")
    ap.add_argument("--seed", type=int, default=None, help="gust seed (overrides the config)")
    ap.add_argument("--no-wind", action="store_true", help="disable the gusts")
    ap.add_argument("--wind-window", nargs=2, type=float, metavar=("T_ON", "T_OFF"),
                    help="gust window in flight time, s (overrides the config)")
    ap.add_argument("--realtime", action="store_true", help="pace the simulation to wall time")
    ap.add_argument("--speed", type=float, default=1.0, help="real-time factor when --realtime")
    ap.add_argument("--truth", default=None, help="write the full-rate truth log (.npy) here")
    ap.add_argument("--truth-every", type=int, default=1, help="log every Nth step (default 1)")
    ap.add_argument("--truth-max-mb", type=float, default=2048.0,
                    help="the truth log stops growing at this size, MiB (default 2048: 2.9 h at 1 kHz)")
    ap.add_argument("--duration", type=float, default=None, help="stop after this simulated time, s")
    ap.add_argument("--link-timeout", type=float, default=10.0,
                    help="stop when the FC has not answered for this long, s (default 10)")
    ap.add_argument("--resend", type=float, default=0.25,
                    help="send a state again when its answer has not come for this long, s (default 0.25)")
    ap.add_argument("--hold-at", type=float, default=None, metavar="S",
                    help="hold the simulation clock at S s until the FC answers armed (a mission's start "
                         "that does not depend on the wall clock)")
    ap.add_argument("--progress", type=float, default=0.0, help="print progress every N simulated s")
    a = ap.parse_args(argv)
    try:
        cfg = load(a.config)
        if a.no_wind:
            cfg.wind.enabled = False
        if a.wind_window:
            on, off = a.wind_window
            if not (math.isfinite(on) and math.isfinite(off) and 0 <= on <= off < 1e9):
                raise ConfigError(f"--wind-window {on:g} {off:g}: needs 0 <= T_ON <= T_OFF, finite")
            cfg.wind.window = tuple(a.wind_window)
        if not (math.isfinite(a.speed) and 0.001 <= a.speed <= 1000):
            raise ConfigError(f"--speed {a.speed:g}: a real-time factor from 0.001 to 1000")
        if not (math.isfinite(a.progress) and a.progress >= 0):
            raise ConfigError(f"--progress {a.progress:g}: seconds >= 0")
        if a.seed is not None and not 0 <= a.seed <= 2 ** 32 - 1:
            raise ConfigError(f"--seed {a.seed}: a gust seed is a whole number from 0 to {2 ** 32 - 1}")
        if a.duration is not None and not (0 < a.duration < 1e9):
            raise ConfigError(f"--duration {a.duration:g}: must be > 0 s (and below 1e9 s)")
        if a.truth_every < 1 or not a.truth_max_mb > 0:
            raise ConfigError("--truth-every must be >= 1 and --truth-max-mb > 0")
        if a.hold_at is not None and not (0 <= a.hold_at < 1e9):
            raise ConfigError(f"--hold-at {a.hold_at:g}: must be >= 0 s (and below 1e9 s)")
        if not 0.001 <= a.resend <= 60 or not 0 < a.link_timeout < 1e6:
            raise ConfigError("--resend must be in [0.001, 60] s and --link-timeout > 0")
    except ConfigError as e:
        print(f"sitl: {e}", file=sys.stderr)
        return 2
    # Imported here so that a bad config fails fast and --help stays light.
    from fc.common.link import UdpLink
    from fc.common.tcp_server import TcpServerLink
    from .lockstep import run_lockstep
    from .simulator import Simulator
    from .truthlog import TruthLog
    try:
        if not 0 <= a.from_port < 65536:
            raise ValueError(f"--from-port {a.from_port}: not a UDP port")
        if a.px4 is not None:
            if not 0 < a.px4 < 65536:
                raise ValueError(f"--px4 {a.px4}: not a TCP port")
            link = TcpServerLink(a.px4, sysid=1, compid=25, log=lambda s: print(s, flush=True))
        else:
            link = UdpLink(a.fc, sysid=1, compid=25, local_port=a.from_port)
    except ValueError as e:
        print(f"sitl: {'--px4' if a.px4 is not None else '--fc'}: {e}", file=sys.stderr)
        return 2
    except OSError as e:
        print(f"sitl: {e.strerror or e} ({'--px4' if a.px4 is not None else '--from-port'})", file=sys.stderr)
        return 2
    sim = Simulator(cfg, seed=a.seed)
    truth = TruthLog(a.truth, every=a.truth_every, max_bytes=a.truth_max_mb * 2 ** 20,
                     log=lambda s: print(s, flush=True), n_rotors=sim.n_rotors) if a.truth else None
    seed = cfg.seed if a.seed is None else a.seed
    v = cfg.vehicle
    vehicle = (f"vehicle {v.name or 'rotors'}: {v.n} rotors, motor outputs on the HIL link"
               if cfg.rotor_level else "the paper's vehicle: thrust and torques on the HIL link")
    print(f"sitl: {vehicle}; h = {cfg.step * 1e3:g} ms, seed {seed}, wind "
          f"{'on, window %s s' % (list(cfg.wind.window) if cfg.wind.window else 'always') if cfg.wind.enabled else 'off'}; "
          + (f"HIL link {link.url} (PX4's simulator interface, TCP server)" if a.px4 is not None
             else f"HIL link {a.fc} (from port {link.local_port})"), flush=True)
    return run_lockstep(sim, link, truth=truth, realtime=a.realtime, speed=a.speed,
                        link_timeout=a.link_timeout, resend=a.resend, duration=a.duration, progress=a.progress,
                        log=lambda s: print(s, flush=True), restore_signals=False, hold_at=a.hold_at)


def main(argv=None) -> int:
    """The command; Ctrl-C before the loop has started (during the imports) is exit 130, quietly."""
    try:
        return _main(argv)
    except KeyboardInterrupt:
        print("sitl: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
