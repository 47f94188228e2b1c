"""`gcs`: ground-station commands; the parser here, each command in gcs.commands.

    gcs synth --alpha A --eps E [--objective O] [--json] [--physical]   LMI synthesis (Proposition 2)
    gcs synth --verify K1 K2 --alpha A --eps E [--json]                  certify given gains
    gcs synth --alpha LO:HI:N --eps LO:HI:N --out DIR                    the alpha-eps design map
    gcs experiment CONFIG.yaml --out DIR [--duration S] [--controllers PD,DSMC,ISMC] [--seed N] [--px4 CMD | --jmavsim CMD]
    gcs analyze LOG.tlog [--json] [--duration S]
    gcs params save|load FILE.params / upload GAINS.yaml [--alpha A --eps E] [--force]
    gcs campaign CONFIG.yaml --out DIR [--seeds 1-32] [--controllers ...] [--duration S] [--workers N | --scheduler ADDR | --serial]
    gcs sensitivity SPACE.yaml --out DIR [--seeds 1-8] [--duration S] [--wind-window T_ON T_OFF] [--morris-only] [--workers N | --scheduler ADDR | --serial]
    gcs calibrate SPACE.yaml --out DIR [--evaluations N] [--factors a,b] [--wind-window T_ON T_OFF]   the reading closest to the paper
    gcs launch [--speed X | --fast] [--gcs udpout:HOST:PORT]
    gcs bench
"""
from __future__ import annotations

import argparse
import importlib
import math
import sys
import time

T0 = time.monotonic()           # the command's start, for the wall-time breakdowns


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="gcs", description="Ground station for the sitl/fc pair.")
    sub = ap.add_subparsers(dest="cmd", required=True)
    s = sub.add_parser("synth", help="LMI gain synthesis / verification / design map (Proposition 2)")
    s.add_argument("--alpha", required=True,
                   help="decay rate alpha > 0, or LO:HI:N for a map (N linearly spaced values)")
    s.add_argument("--eps", required=True,
                   help="epsilon > 0 of eq. (34), or LO:HI:N for a map (N geometrically spaced values)")
    s.add_argument("--objective", choices=("min-gain", "min-bound", "max-margin"), default="min-gain",
                   help="what the synthesis optimises (default min-gain; see gcs/design/lmi.py)")
    s.add_argument("--gain-cap", type=float, default=100.0,
                   help="||K|| cap of min-bound and max-margin (default 100)")
    s.add_argument("--delta", type=float, default=None,
                   help="disturbance bound ||zeta||^2 <= delta for the bound (35) and time (36) (default 1: a "
                        "unit bound, the figures then per unit of delta)")
    s.add_argument("--delta-from", default=None, metavar="RUN",
                   help="delta measured from a run: the gust force of its truth logs (a folder or .truth.npy)")
    s.add_argument("--mass", type=float, default=1.6, help="M for --delta-from (default Table 1's 1.6 kg)")
    s.add_argument("--x0", type=float, default=1.0, help="||x(0)|| for the reach time (36) (default 1)")
    s.add_argument("--verify", type=float, nargs=2, metavar=("K1", "K2"), help="check these gains")
    s.add_argument("--gains", default=None, metavar="FILE",
                   help="a map verifies this gain file's k pairs (default configs/gains/table2.yaml)")
    s.add_argument("--out", default=None, help="a map's folder (design_map.json, design_map.png; default ./design_map)")
    s.add_argument("--physical", action="store_true",
                   help="use B = [0, 1/J] for the angles instead of the normalised B = [0, 1]")
    s.add_argument("--inertia", type=float, nargs=3, default=(1.2, 1.2, 1.2),
                   metavar=("J_PHI", "J_THETA", "J_PSI"), help="for --physical and maps (default Table 1)")
    s.add_argument("--json", action="store_true", help="print JSON")
    s.set_defaults(command="synth:main")
    e = sub.add_parser("experiment", help="fly an experiment through sitl + fc over MAVLink")
    e.add_argument("config", help="experiment YAML (configs/experiments/...)")
    e.add_argument("--out", required=True, help="output directory")
    e.add_argument("--duration", type=float, default=None, help="mission length, s (default: config)")
    e.add_argument("--controllers", default=None, help="comma list, e.g. PD,DSMC,ISMC")
    e.add_argument("--signing-key", default=None, metavar="FILE",
                   help="sign each run's GCS link with this key (64 hex digits or a passphrase)")
    e.add_argument("--seed", type=int, default=None, help="gust seed (default: config)")
    e.add_argument("--force", action="store_true",
                   help="fly gains that Proposition 2 does not certify (the FC's LMI_ARM_CHK set to 0)")
    e.add_argument("--wind-window", type=float, nargs=2, metavar=("T_ON", "T_OFF"), default=None,
                   help="move the gust window (s of flight time), e.g. 20 40 for a 60 s mission")
    e.add_argument("--drop-truth", action="store_true",
                   help="remove the 1 kHz truth logs (*.truth.npy, about 0.2 MB per simulated second each) once "
                        "the report and figures are made; the report, results.json, figures and .tlog stay")
    e.add_argument("--px4", default=None, metavar="CMD",
                   help="also fly PX4's own controller: CMD starts PX4 SITL (airframe 10016, a working folder "
                        "as its argument); it flies the reference in offboard mode in sitl --px4 (sensor configs)")
    e.add_argument("--px4-speed", type=float, default=4.0, metavar="X",
                   help="real-time factor of the PX4 run (PX4_SIM_SPEED_FACTOR, the simulator paced; default 4)")
    e.add_argument("--jmavsim", default=None, metavar="CMD",
                   help="fly the laws in jMAVSim instead of our simulator: CMD starts it (CMD PORT RATE -f SPEED); "
                        "the FC gets jMAVSim's airframe (configs/airframes/jmavsim.params); no gusts, no truth log")
    e.add_argument("--jmavsim-speed", type=float, default=4.0, metavar="X",
                   help="jMAVSim's lockstep speed (-f; default 4)")
    e.set_defaults(command="flights:experiment")
    ca = sub.add_parser("campaign", help="many in-process runs on Dask, scored, with statistics and the paper's claims")
    ca.add_argument("config", help="campaign YAML (configs/campaigns/...) or an experiment YAML")
    ca.add_argument("--seeds", default=None, help="gust seeds: 1-32, or 1,4,9 (default: the config's, else 1-8)")
    ca.add_argument("--controllers", default=None, help="comma list (default: the config's)")
    ca.add_argument("--duration", type=float, default=None, help="mission length, s (default: config)")
    ca.add_argument("--workers", type=int, default=None, help="local Dask worker processes (default: cores)")
    ca.add_argument("--scheduler", default=None, metavar="ADDRESS",
                    help="a running Dask scheduler (tcp://HOST:8786) instead of a local cluster")
    ca.add_argument("--serial", action="store_true", help="one run at a time in this process (no Dask)")
    ca.add_argument("--keep-truth", action="store_true",
                    help="keep each run's 1 kHz truth log in DIR/truth/ (about 100 MB per 500 s run)")
    ca.add_argument("--mavlink", type=int, default=None, metavar="N",
                    help="then re-fly N of the runs through sitl + fc over MAVLink and compare (default: "
                         "the config's mavlink_sample, else 0)")
    ca.add_argument("--wind-window", type=float, nargs=2, metavar=("T_ON", "T_OFF"), default=None,
                    help="move the gust window (s of flight time)")
    ca.add_argument("--out", required=True,
                    help="output directory (runs.parquet, runs.jsonl, campaign.json, campaign.md); "
                         "finished runs found there are not flown again")
    ca.set_defaults(command="flights:campaign")
    for name, what in (("sensitivity", "Morris then Sobol sensitivity of the paper's claims over a space of "
                                        "open constants (configs/sensitivity/)"),
                       ("calibrate", "the reading of the open constants closest to the paper's Tables 3-5 "
                                     "and energies, and which reading makes each claim hold")):
        sp = sub.add_parser(name, help=what)
        sp.add_argument("space", help="space YAML (configs/sensitivity/...)")
        sp.add_argument("--out", required=True, help="output directory (shared by both commands: runs found "
                        "there in DIR/<experiment>/runs.jsonl are not flown again)")
        sp.add_argument("--seeds", default=None, help="gust seeds (default: the space's; at least 8 settle a point)")
        sp.add_argument("--duration", type=float, default=None, help="mission length, s (default: the space's)")
        sp.add_argument("--wind-window", type=float, nargs=2, metavar=("T_ON", "T_OFF"), default=None,
                        help="move the gust window (s of flight time) in every experiment, e.g. 20 40 for 60 s "
                             "runs; a gust-start factor's range moves with it")
        sp.add_argument("--workers", type=int, default=None, help="local Dask worker processes (default: cores)")
        sp.add_argument("--scheduler", default=None, metavar="ADDRESS",
                        help="a running Dask scheduler (tcp://HOST:8786) instead of a local cluster")
        sp.add_argument("--serial", action="store_true", help="one run at a time in this process (no Dask)")
        if name == "sensitivity":
            sp.add_argument("--morris-only", action="store_true", help="the screening alone, no Sobol indices")
        else:
            sp.add_argument("--evaluations", type=int, default=None,
                            help="readings the optimiser may try (default: the space's calibrate.evaluations)")
            sp.add_argument("--factors", default=None,
                            help="comma list of the factors to calibrate (default: those DIR/sensitivity.json "
                                 "ranks first for the distance, else every continuous one)")
        sp.set_defaults(command=f"sensitivity:{name}")
    n = sub.add_parser("analyze", help="error indices and energy from a .tlog")
    n.add_argument("log")
    n.add_argument("--duration", type=float, default=None, help="analyse [0, S] of mission time")
    n.add_argument("--json", action="store_true")
    n.set_defaults(command="analyze:main")
    pp = sub.add_parser("params", help="save / load parameters as QGroundControl / MAVProxy files")
    pp.add_argument("action", choices=("save", "load", "upload"),
                    help="save / load a parameter file; upload a gain file (configs/gains/*.yaml)")
    pp.add_argument("file")
    pp.add_argument("--alpha", type=float, default=None,
                    help="certify the gains at this alpha (default: the FC's LMI_ALPHA)")
    pp.add_argument("--eps", type=float, default=None,
                    help="certify the gains at this eps (default: the FC's LMI_EPS)")
    pp.add_argument("--force", action="store_true", help="upload gains that are not certified")
    pp.add_argument("--connect", default="udpin:0.0.0.0:14550",
                    help="where the autopilot's GCS link arrives (default udpin:0.0.0.0:14550)")
    pp.add_argument("--format", choices=("qgc", "mavproxy"), default="qgc", help="for save")
    pp.add_argument("--signing-key", default=None, metavar="FILE",
                    help="sign with this key (64 hex digits or a passphrase), as the FC's --signing-key")
    pp.set_defaults(command="params:main")
    la = sub.add_parser("launch", help="start a sitl + fc pair in the foreground")
    la.add_argument("--speed", type=float, default=1.0,
                    help="simulated seconds per wall second (default 1: real time, as PX4 and ArduPilot SITL)")
    la.add_argument("--fast", action="store_true", help="lockstep as fast as the two processes go")
    la.add_argument("--realtime", action="store_true", help="real time (the default; kept for old scripts)")
    la.add_argument("--gcs", default="udpout:127.0.0.1:14550",
                    help="the FC's GCS link (default udpout:127.0.0.1:14550)")
    la.add_argument("--hil-port", type=int, default=4560, help="HIL link port (default 4560)")
    la.add_argument("--config", default=None, help="sitl config (default: the paper's scenario)")
    la.add_argument("--storage", default=None, help="fc parameter storage file")
    la.add_argument("--signing-key", default=None, metavar="FILE",
                    help="the FC signs its GCS link with this key and obeys only signed changes")
    la.set_defaults(command="launch:main")
    be = sub.add_parser("bench", help="speed figures of this machine, as one JSON object")
    be.add_argument("--duration", type=float, default=500.0,
                    help="the long lockstep flight, s (default 500: the paper's mission)")
    be.add_argument("--short", type=float, default=50.0,
                    help="the short lockstep flight and the two-pairs case, s (default 50)")
    be.add_argument("--inprocess-duration", type=float, default=500.0, help="in-process runs, s")
    be.add_argument("--campaign-runs", type=int, default=8, help="runs in the campaign case (default 8)")
    be.add_argument("--out", default=None, help="where the bench logs go (default: a temp dir)")
    be.add_argument("--log", default=None, help="also time `gcs analyze` on this log")
    be.add_argument("--vehicles", action="store_true",
                    help="only the cost of each part of a realistic vehicle beside the ideal one (lockstep "
                         "flights of --short s, in-process runs of --inprocess-duration s)")
    be.set_defaults(command="bench:main")
    a, extra = ap.parse_known_args(argv)
    if extra:       # said by the subcommand, with its own usage (a typo in its flag: --durtion)
        sub.choices[a.cmd].error(f"unrecognized arguments: {' '.join(extra)}")
    if a.cmd == "synth":
        if a.delta is not None and a.delta_from:
            print("gcs synth: --delta and --delta-from: give one", file=sys.stderr)
            return 2
        for name in ("delta", "gain_cap", "x0", "mass"):
            v = getattr(a, name)
            if v is None:
                continue
            if not math.isfinite(v) or v <= 0:
                print(f"gcs synth: --{name.replace('_', '-')} must be a finite number > 0, got {v}", file=sys.stderr)
                return 2
        if a.verify and not all(math.isfinite(v) for v in a.verify):
            print("gcs synth: --verify gains must be finite", file=sys.stderr)
            return 2
        if any(not (math.isfinite(j) and j > 0) for j in a.inertia):
            print("gcs synth: --inertia values must be > 0", file=sys.stderr)
            return 2
    a.t0 = T0
    module, func = a.command.split(":")
    # the one place a command's module is imported when it is run: `gcs --help` and a bad
    # argument stay light (the commands bring numba's kernels, the solvers, Dask)
    return getattr(importlib.import_module(f"gcs.commands.{module}"), func)(a)


if __name__ == "__main__":
    sys.exit(main())
