"""How fast a partner our simulator is for PX4 SITL, beside jMAVSim, in one run.

usage: python scripts/bench_px4_partner.py PX4_LAUNCHER JMAVSIM_LAUNCHER [--factor F] [--seconds S] [--rounds N]

PX4 (airframe 10016) flies on the ground, disarmed, in lockstep with each simulator in turn,
A/B/A/B: jMAVSim at `-f F` (PX4_SIM_SPEED_FACTOR F), `sitl --px4` paced at F (the Iris on its
sensors, 250 Hz), and `sitl --px4` as fast as PX4 answers. Each figure is PX4's clock (the
time_boot_ms of its telemetry) over the wall clock for S seconds once the lockstep runs. Prints a
table and the machine's load; writes nothing."""
import argparse
import os
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

from pymavlink import mavutil  # noqa: E402

from gcs.link.px4_sitl import Px4InOurSim  # noqa: E402
from gcs.runs.px4 import SET_PARAMS  # noqa: E402


def rate(sim, seconds):
    """PX4's clock over the wall's, from its telemetry on its ground-station link."""
    m = mavutil.mavlink_connection(sim.gcs_url, source_system=255)
    try:
        t_end = time.monotonic() + 120
        first = None
        while time.monotonic() < t_end:
            m.mav.heartbeat_send(6, 8, 0, 0, 0)
            x = m.recv_match(type="ATTITUDE", blocking=True, timeout=1.0)
            if x is None:
                continue
            now = time.monotonic()
            if first is None:
                first = (now, x.time_boot_ms)
                t_end = now + seconds
            last = (now, x.time_boot_ms)
        if first is None or last[0] - first[0] < 1.0:
            raise RuntimeError("PX4 sent no telemetry")
        return (last[1] - first[1]) / 1e3 / (last[0] - first[0])
    finally:
        m.close()


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("px4")
    ap.add_argument("jmavsim")
    ap.add_argument("--factor", type=float, default=10.0)
    ap.add_argument("--seconds", type=float, default=20.0)
    ap.add_argument("--rounds", type=int, default=2)
    a = ap.parse_args()
    F = a.factor
    partners = {
        f"jMAVSim -f {F:g}": dict(speed=F, simulator_cmd=[os.path.abspath(a.jmavsim), "{port}", "250", "-f", f"{F:g}"]),
        f"sitl --px4, paced at {F:g}": dict(speed=F),
        "sitl --px4, as fast as PX4 answers": dict(speed=None),
    }
    got = {k: [] for k in partners}
    print(f"load before: {os.getloadavg()[0]:.2f} ({os.cpu_count()} cores)", flush=True)
    for r in range(a.rounds):
        for name, kw in partners.items():
            with tempfile.TemporaryDirectory() as d:
                sim = Px4InOurSim(a.px4, os.path.join(ROOT, "configs", "sitl_iris_sensors.yaml"),
                                  workdir=os.path.join(d, "px4"), seed=1, sitl_args=("--no-wind",),
                                  sitl_out=os.path.join(d, "sim.log"), params=SET_PARAMS, **kw)
                os.makedirs(sim.workdir)
                sim.start()
                try:
                    time.sleep(5.0)         # boot: PX4's modules, the simulator's first samples
                    got[name].append(rate(sim, a.seconds))
                finally:
                    sim.stop()
            print(f"round {r + 1}: {name}: {got[name][-1]:.2f}x real time", flush=True)
    print(f"load after: {os.getloadavg()[0]:.2f}")
    print("\n| partner of PX4 SITL | real-time factor, each round | mean |\n|---|---|---|")
    for name, v in got.items():
        print(f"| {name} | {', '.join(f'{x:.2f}' for x in v)} | {sum(v) / len(v):.2f} |")


if __name__ == "__main__":
    main()
