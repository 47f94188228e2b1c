"""`gcs`: ground-station commands.

    gcs synth --alpha A --eps E [--objective O] [--json] [--physical]   LMI synthesis (Proposition 2)
    gcs synth --verify K1 K2 --alpha A --eps E [--json]                  certify given gains
    gcs synth --alpha LO:HI:N --eps LO:HI:N --out DIR                    the alpha-eps design map
    gcs experiment CONFIG.yaml --out DIR [--duration S] [--controllers PD,DSMC,ISMC] [--seed N]
    gcs analyze LOG.tlog [--json] [--duration S]
    gcs params save|load FILE.params / upload GAINS.yaml [--alpha A --eps E] [--force]
    gcs campaign CONFIG.yaml --out DIR [--seeds 1-32] [--controllers ...] [--duration S] [--workers N | --scheduler ADDR | --serial]
"""
from __future__ import annotations

import argparse
import json
import math
import sys
import time
import warnings

T0 = time.monotonic()           # the command's start, for the wall-time breakdowns

SUBS = ("z", "theta", "phi", "psi")


def _clean(x):
    from .report import json_safe
    return json_safe(x)


def cmd_synth(a) -> int:
    from .design_map import parse_axis
    from .lmi import CERTIFIED_RULE, OBJECTIVES, REACH_RULE, LmiError, synthesize, verify
    warnings.filterwarnings("ignore")
    alphas, epss = parse_axis(a.alpha, "alpha", False), parse_axis(a.eps, "eps", True)
    if alphas is None or epss is None:
        return 2
    delta, delta_source = a.delta, "given (--delta)"
    if a.delta_from:
        try:
            from .promise import delta_from_runs
            delta, files = delta_from_runs(a.delta_from, a.mass)
        except ValueError as e:
            print(f"gcs synth: --delta-from {e}", file=sys.stderr)
            return 2
        delta_source = (f"measured: max ||Delta / M||^2 of the gust force in {len(files)} truth log(s) "
                        f"of {a.delta_from}, M = {a.mass:g} kg")
    if len(alphas) > 1 or len(epss) > 1:
        if a.verify:
            print("gcs synth: --verify takes one alpha and one eps (a map verifies the gains of --gains)",
                  file=sys.stderr)
            return 2
        from .design_map import run
        try:
            run(alphas, epss, a.out or "design_map", a.objective, a.gain_cap, delta, a.x0,
                tuple(a.inertia), a.gains, delta_source)
        except (LmiError, ValueError) as e:
            print(f"gcs synth: {e}", file=sys.stderr)
            return 2
        return 0
    alpha, eps = alphas[0], epss[0]
    J = {"z": None, "theta": a.inertia[1], "phi": a.inertia[0], "psi": a.inertia[2], "x": None, "y": None}
    out = {"alpha": alpha, "eps": eps, "delta": delta, "delta_source": delta_source, "x0": a.x0,
           "input": "physical (B = [0, q_i])" if a.physical else "normalised (B = [0, 1], Table 2)",
           "objective_name": None if a.verify else a.objective,
           "objective": "maximise lambda_min(P) (verification)" if a.verify else OBJECTIVES[a.objective],
           "certified_rule": CERTIFIED_RULE, "reach_time_rule": REACH_RULE, "subsystems": {}}
    cache = {}
    subs = SUBS if a.verify else SUBS + ("x", "y")
    try:
        for s in subs:
            q = 1.0 if (not a.physical or J[s] is None) else 1.0 / J[s]
            if q not in cache:
                if a.verify:
                    cache[q] = verify(a.verify[0], a.verify[1], alpha, eps, q, delta, a.x0)
                else:
                    cache[q] = synthesize(alpha, eps, q, a.objective, a.gain_cap, delta, a.x0)
            r = dict(cache[q])
            if "k1" in r and q != 1.0:
                r["k1_normalised"], r["k2_normalised"] = q * r["k1"], q * r["k2"]
            if s in ("x", "y"):
                r["note"] = ("outer loop, outside the paper's LMI: the normalised double integrator, so the "
                             "same gains as z; the paper flies (2, 2.4) and (2, 5), a slower loop")
            out["subsystems"][s] = r
    except LmiError as e:
        print(f"gcs synth: {e}", file=sys.stderr)
        return 2
    key = "certified" if a.verify else "feasible"
    ok = all(r.get(key) for r in out["subsystems"].values())
    if a.json:
        print(json.dumps(_clean(out), indent=2))
    else:
        what = f"verify k = ({a.verify[0]:g}, {a.verify[1]:g})" if a.verify else f"synthesis, {a.objective}"
        print(f"Proposition 2, {what}: alpha = {alpha:g}, eps = {eps:g}, {out['input']}")
        print(f"  objective: {out['objective']}")
        for s, r in out["subsystems"].items():
            label = s if s not in ("x", "y") else f"{s} (outer)"
            if r.get(key):
                P = r["P"]
                norm = (f" (normalised {r['k1_normalised']:.6g}, {r['k2_normalised']:.6g})"
                        if "k1_normalised" in r else "")
                verdict = "CERTIFIED  " if a.verify else ""
                print(f"  {label:9s} {verdict}k1 = {r['k1']:.6g}  k2 = {r['k2']:.6g}{norm}  "
                      f"P = [[{P[0][0]:.4g}, {P[0][1]:.4g}], [{P[1][0]:.4g}, {P[1][1]:.4g}]]  "
                      f"max eig W = {r['max_eig_W']:.3g}  margin t = {r['margin']:.3g} "
                      f"(t/eps = {r['margin_rel']:.3g})  ||x||^2 <= {r['ultimate_bound_sq']:.4g}  "
                      f"T = {r['reach_time']:.3g} s  [{r['status']}]")
            else:
                why = f": {r['why_not']}" if r.get("why_not") else ""
                print(f"  {label:9s} {'NOT CERTIFIED' if a.verify else 'NO CERTIFIED GAIN'} [{r['status']}]{why}")
        print(f"  delta = {delta:g} ({delta_source}); ||x||^2 <= eps delta / (lambda_min(P) alpha) (35); "
              f"T: {REACH_RULE}, ||x(0)|| = {a.x0:g}")
        print(f"  certified means: {CERTIFIED_RULE}")
    if not ok:
        msg = ("the gains are not certified by (34) at these alpha and eps" if a.verify else
               "the solver found no certified gain at these alpha and eps (some gain satisfies (34) "
               "at every alpha, eps > 0; try a smaller alpha or a larger eps)")
        print(f"gcs synth: {msg}", file=sys.stderr)
        return 1
    if a.verify and not a.json:
        print(f"gcs synth: k = ({a.verify[0]:g}, {a.verify[1]:g}) certified by (34) at alpha = {alpha:g}, "
              f"eps = {eps:g}")
    return 0


ANALYZE_SLACK = 0.05      # s: the last telemetry sample may fall this short of the mission's end


def cmd_analyze(a) -> int:
    from .analysis import LogError, analyze, load_tlog
    if a.duration is not None and not (math.isfinite(a.duration) and a.duration > 0):
        print(f"gcs analyze: --duration must be a number of seconds > 0, got {a.duration}", file=sys.stderr)
        return 2
    try:
        log = load_tlog(a.log)
    except LogError as e:
        print(f"gcs analyze: {e}", file=sys.stderr)
        return 2
    from .analysis import mission_end
    duration, source = a.duration, "--duration"
    if duration is None:
        duration, source = mission_end(log), "the mission's end, from the log"
        if duration is None:
            source = "the whole log (it does not say where its mission ends)"
    res = {"log": a.log, "duration": duration, "duration_from": source, **analyze(log, duration)}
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
        print(json.dumps(_clean(res), indent=2))
    else:
        print(f"{a.log}: {res['samples']} samples, [0, {res['mission_time']:.2f}] s of mission time ({source})")
        for grp in ("attitude", "altitude", "translation"):
            r = res.get(grp)
            if r:
                from .analysis import index_unit
                print(f"  {grp:12s} " + "  ".join(f"{k} {r[k]:.5g} {index_unit(grp, k)}"
                                                  for k in ("IAE", "ISE", "ITAE", "ITSE")))
        if res.get("energy") is not None:
            from .analysis import ENERGY_UNIT
            print(f"  energy       {res['energy']:.5g} {ENERGY_UNIT} (eq. 71: the FC's 1 kHz integral), "
                  f"{res['energy_sampled']:.5g} from the telemetry samples")
    if short:
        print(f"gcs analyze: WARNING: {short} (exit 1)", file=sys.stderr)
        return 1
    return 0


def _guarded(name: str, fn, interrupted: str = "interrupted") -> int:
    """Run fn(); an ExperimentError is a clear message and its exit status (1 the work failed or
    was refused, 2 bad input: ConfigError), Ctrl-C exit 130."""
    from .experiment import ExperimentError
    try:
        fn()
    except ExperimentError as e:
        print(f"gcs {name}: {e}", file=sys.stderr)
        return e.code
    except KeyboardInterrupt:
        print(f"gcs {name}: {interrupted}", file=sys.stderr)
        return 130
    return 0


def _controllers(a):
    return [c.strip().upper() for c in a.controllers.split(",")] if a.controllers else None


def cmd_experiment(a) -> int:
    from .experiment import run_experiment
    return _guarded("experiment", lambda: run_experiment(
        a.config, a.out, duration=a.duration, controllers=_controllers(a), seed=a.seed,
        wind_window=a.wind_window, t0=T0, signing_key=a.signing_key, force=a.force),
        "interrupted; processes stopped")


def cmd_campaign(a) -> int:
    from .campaign import parse_seeds, run_campaign
    seeds = None
    if a.seeds is not None:
        try:
            seeds = parse_seeds(a.seeds)
        except ValueError as e:
            print(f"gcs campaign: --seeds {a.seeds!r}: {e}", file=sys.stderr)
            return 2
    if a.workers is not None and a.workers < 1:
        print("gcs campaign: --workers must be >= 1", file=sys.stderr)
        return 2
    if a.mavlink is not None and a.mavlink < 0:
        print("gcs campaign: --mavlink must be >= 0", file=sys.stderr)
        return 2
    return _guarded("campaign", lambda: run_campaign(
        a.config, a.out, seeds, controllers=_controllers(a), duration=a.duration, workers=a.workers,
        wind_window=a.wind_window, scheduler=a.scheduler, serial=a.serial, mavlink=a.mavlink,
        keep_truth=a.keep_truth or None),
        "interrupted; the runs finished so far are in runs.jsonl (run again to resume)")


def _connect(url, log, signing_key=None):
    from fc.signing import SigningError
    from .client import Client, GcsError
    try:
        c = Client(url, log=log, signing_key=signing_key)
    except SigningError as e:
        raise GcsError(str(e)) from None
    try:
        c.wait_heartbeat(timeout=10.0)
    except GcsError:
        c.close()
        raise
    c.capabilities()
    return c


def _certify_upload(a, current, values) -> bool:
    """Verify before upload (gcs.certify.before_upload); prints the certificate; False if refused."""
    from .certify import before_upload, lines, refusal
    try:
        c = before_upload(current, values, a.alpha, a.eps, only_if_changed=a.action == "load")
    except ValueError as e:
        print(f"gcs params: nothing uploaded: the gains cannot be certified: {e}", file=sys.stderr)
        return False
    if c is None:
        return True                     # the file changes no gain: nothing to certify
    for line in lines(c):
        print(f"gcs params: {line}")
    if c["ok"]:
        return True
    if a.force:
        print(f"gcs params: --force: uploading anyway; {refusal(c)}", file=sys.stderr)
        return True
    print(f"gcs params: nothing uploaded: {refusal(c)}", file=sys.stderr)
    return False


def cmd_params(a) -> int:
    from .client import GcsError
    from .params_file import ParamFileError, read, write
    for name in ("alpha", "eps"):
        v = getattr(a, name)
        if v is not None and not (math.isfinite(v) and v > 0):
            print(f"gcs params: --{name} must be a finite number > 0, got {v}", file=sys.stderr)
            return 2
    try:
        if a.action == "load":
            values = read(a.file)
        elif a.action == "upload":
            from .certify import gain_file
            values = gain_file(a.file)
    except (ParamFileError, ValueError) as e:
        print(f"gcs params: {e}", file=sys.stderr)
        return 2
    try:
        c = _connect(a.connect, print, a.signing_key)
    except GcsError as e:
        print(f"gcs params: {e}", file=sys.stderr)
        return 1
    try:
        current = c.fetch_params()
        if a.action == "save":
            write(a.file, current, dict(c.param_types), a.format, *c.target)
            print(f"gcs params: {len(current)} parameters of system {c.target[0]} written to {a.file}")
            return 0
        if not _certify_upload(a, current, {k: v for k, v in values.items() if k in current}):
            return 1
        failed = []
        changed = 0
        for name, v in values.items():
            if name not in current:
                failed.append(f"{name}: the autopilot has no such parameter")
                continue
            try:
                if current[name] != c.set_param(name, v):
                    changed += 1
            except GcsError as e:
                failed.append(str(e))
        print(f"gcs params: {len(values) - len(failed)} of {len(values)} parameters from {a.file} set "
              f"({changed} changed)")
        for f in failed:
            print(f"gcs params: not set: {f}", file=sys.stderr)
        return 1 if failed else 0
    except GcsError as e:
        print(f"gcs params: {e}", file=sys.stderr)
        return 1
    finally:
        c.close()


def cmd_launch(a) -> int:
    from fc.common.link import parse_endpoint
    from .launcher import Pair
    try:
        parse_endpoint(a.gcs)
    except ValueError as e:
        print(f"gcs launch: --gcs: {e}", file=sys.stderr)
        return 2
    if not (math.isfinite(a.speed) and a.speed > 0):
        print(f"gcs launch: --speed must be a number > 0, got {a.speed}", file=sys.stderr)
        return 2
    import socket
    probe = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        probe.bind(("127.0.0.1", a.hil_port))
    except OSError as e:
        print(f"gcs launch: UDP port {a.hil_port} (the HIL link) cannot be used: {e.strerror} (another "
              "`gcs launch` or `fcu` running? stop it, or give this one another: --hil-port N)", file=sys.stderr)
        return 1
    finally:
        probe.close()
    from fc.cli import default_storage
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
    pair.start(delay=0.3)
    code = 0
    try:
        while pair.exited() is None:
            time.sleep(0.2)
        code = pair.exited()[1]
        print(f"gcs launch: a process exited (code {code}); stopping the other", file=sys.stderr)
    except KeyboardInterrupt:
        code = 130                  # interrupted: the convention of every command
    finally:
        pair.stop()
    print("gcs launch: stopped", flush=True)
    return code


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="gcs", description="Ground station for the sitl/fc pair.")
    sub = ap.add_subparsers(dest="cmd", required=True)
    s = sub.add_parser("synth", help="LMI gain synthesis / verification / design map (Proposition 2)")
    s.add_argument("--alpha", required=True,
                   help="decay rate alpha > 0, or LO:HI:N for a map (N linearly spaced values)")
    s.add_argument("--eps", required=True,
                   help="epsilon > 0 of eq. (34), or LO:HI:N for a map (N geometrically spaced values)")
    s.add_argument("--objective", choices=("min-gain", "min-bound", "max-margin"), default="min-gain",
                   help="what the synthesis optimises (default min-gain; see gcs/lmi.py)")
    s.add_argument("--gain-cap", type=float, default=100.0,
                   help="||K|| cap of min-bound and max-margin (default 100)")
    s.add_argument("--delta", type=float, default=1.0,
                   help="disturbance bound ||zeta||^2 <= delta for the bound (35) and time (36) (default 1)")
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
    s.set_defaults(func=cmd_synth)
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
    e.set_defaults(func=cmd_experiment)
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
    ca.set_defaults(func=cmd_campaign)
    n = sub.add_parser("analyze", help="error indices and energy from a .tlog")
    n.add_argument("log")
    n.add_argument("--duration", type=float, default=None, help="analyse [0, S] of mission time")
    n.add_argument("--json", action="store_true")
    n.set_defaults(func=cmd_analyze)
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
    pp.set_defaults(func=cmd_params)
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
    la.set_defaults(func=cmd_launch)
    be = sub.add_parser("bench", help="speed figures of this machine, as one JSON object")
    be.add_argument("--duration", type=float, default=500.0,
                    help="the long lockstep flight, s (default 500: the paper's mission)")
    be.add_argument("--short", type=float, default=50.0,
                    help="the short lockstep flight and the two-pairs case, s (default 50)")
    be.add_argument("--inprocess-duration", type=float, default=500.0, help="in-process runs, s")
    be.add_argument("--campaign-runs", type=int, default=8, help="runs in the campaign case (default 8)")
    be.add_argument("--out", default=None, help="where the bench logs go (default: a temp dir)")
    be.add_argument("--log", default=None, help="also time `gcs analyze` on this log")
    be.set_defaults(func=lambda a: __import__("gcs.bench", fromlist=["main"]).main(a))
    a, extra = ap.parse_known_args(argv)
    if extra:       # said by the subcommand, with its own usage (a typo in its flag: --durtion)
        sub.choices[a.cmd].error(f"unrecognized arguments: {' '.join(extra)}")
    if a.cmd == "synth":
        for name in ("delta", "gain_cap", "x0", "mass"):
            v = getattr(a, name)
            if not math.isfinite(v) or v <= 0:
                print(f"gcs synth: --{name.replace('_', '-')} must be a finite number > 0, got {v}", file=sys.stderr)
                return 2
        if a.verify and not all(math.isfinite(v) for v in a.verify):
            print("gcs synth: --verify gains must be finite", file=sys.stderr)
            return 2
        if any(not (math.isfinite(j) and j > 0) for j in a.inertia):
            print("gcs synth: --inertia values must be > 0", file=sys.stderr)
            return 2
    return a.func(a)


if __name__ == "__main__":
    sys.exit(main())
