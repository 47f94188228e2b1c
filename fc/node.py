"""The FC process's node: the sockets of both links, the polling loop, the lockstep fast path and
the wall clock, and nothing else. Around it: the commander (fc/commander.py), which decides and
flies, and the microservices (fc/services/), which speak MAVLink to the ground station, joined
by the router (fc/router.py).

One thread. Each HIL state (simulation clock) runs the control step and is answered at once,
then the step's bookkeeping and the telemetry that is due follow; GCS messages are served
between steps; the services' wall-clock work (heartbeat at 1 Hz, mission upload retries)
runs when it is due. A plain step of a timed mission is one kernel call, fc_exchange (parse
the state, evaluate the reference, control_step, pack the answer); everything else takes the
Python path, which says what is wrong with a state it cannot use. A resent state (the answer
was lost or late) is answered again with the same datagram, never stepped twice; one resent
after the vehicle was armed (or disarmed) since its answer is answered anew, on the state it
gave (a simulator that holds its clock until the FC arms: sitl --hold-at).

The HIL link is a supervised session with one simulator: the one the FC was started for
(`fcu --hil-peer`: nobody else is ever heard), or else the sender of the first valid state.
A state is used only if its time follows the last one's by at most MAX_STEP_US; anything else
is counted and reported (STATUSTEXT, the first few and then every 1000th), never stepped, except
a clock that leaps forward by up to LEAP_US while disarmed (jMAVSim runs free, at its own pace,
until the first answer): that is said and taken, the vehicle on the ground (a lockstep simulator waits for
the answer to it, and would wait for ever). A
new session (another simulator after SIM_SILENCE s of silence, or the same one with its clock
restarted) begins only while the vehicle is disarmed; armed, the session is kept whatever
arrives, and a silent simulator is announced and, after COM_HIL_LOSS_T, met with the failsafe
(fc/services/failsafe.py). Armed, a state from the simulator's address that does not follow is
a sign of another sender there (the simulator died, another process took its port): it is said
once, and until the vehicle disarms only the session's own next step (the last time plus its
step) is taken, so a sender sweeping times cannot land one in the window.
"""
from __future__ import annotations

import math
import select
import signal
import time

import numpy as np

from . import allocation
from .commander import Commander
from .common import hil, hilcodec, sensorcodec
from .common.jit import kernel
from .common.link import UdpLink
from .control import C_U, energy_step, fc_step
from .estimation import fc_sense
from .estimator import E_REST
from .flight import SIM_SILENCE
from .param_table import ParamStore
from .router import Router
from .services import SERVICES
from .services.base import Context, Outbox, R
from .telemetry_format import Packer
from .trajectory import traj_eval

MAX_STEP_US = 100_000       # the largest simulation step a state may follow the last one by
LEAP_US = 10_000_000        # disarmed, a forward leap up to this is taken (a free-running simulator)


class Node:
    """The commander and the services around one GCS link and one HIL link."""

    def __init__(self, gcs: UdpLink, hil_link: UdpLink, params: ParamStore | None = None, log=print,
                 storage: str | None = None, clock=time.monotonic):
        self.gcs = gcs
        self.hil = hil_link
        self.log = log
        frames = tuple(n for S in SERVICES for n in S.FRAMES)
        self.out = Outbox(gcs.mav, gcs.sink, gcs.send_bytes, Packer(gcs.mav, frames), log)
        self.params = params or ParamStore()
        self.commander = Commander(self.params, clock=clock)
        ctx = Context(self.params, self.commander, self.out, clock, log, storage)
        self.services = [S(ctx) for S in SERVICES]
        ctx.services.update({s.NAME: s for s in self.services})
        self.router = ctx.router = Router(self.services, gcs.mav.srcSystem, self.out, gcs.mav.srcComponent)
        self.commander.connect(self.router.event)          # its events go to the services
        self.streams = ctx.services["streams"]

    def after_state(self, time_usec: int, s):
        """The rest of a control step, off the lockstep's critical path: the commander's
        transitions and mission progress, then the telemetry that is due."""
        self.commander.after_state(time_usec, s)
        self.streams.step(time_usec)


@kernel("Tuple((int64, int64, UniTuple(float64, 12), UniTuple(float64, 12), int64, float64))("
        + hilcodec.RO + ", uint8[:], float32[:], "                  # buf, rx_pay, rx_f32
        "boolean, uint8[:], float64[:], float64[:], float64[:], float64[:, :], float64, UniTuple(float64, 3), "
        "float64[:], float64[:], float64[:], float64[:], float64[:], float64[:], float64[:], "  # G M C HO A scratch cmd
        "float64[:], float64[:, :], int64[:], float64[:], int64, int64, float64, float64, "   # TX TC off TY ...
        "uint8[:], uint8[:], float32[:], int64, int64, int64)")
def fc_exchange(buf, rx_pay, rx_f32, sensing, srx, v, EC, EX, H, delay, home, G, M, C, HO, A, scratch, cmd,
                TX, TC, off, TY, src_t0_us, last_tu, h_prev, E, out, tx_pay, tx_f32, seq, sysid, compid):
    """One plain step of a timed mission in one call: the simulator's datagram in buf parsed
    (its ODOMETRY; or with sensors its HIL_SENSOR and HIL_GPS into v and the estimator advanced,
    fc/estimation.py: fc_sense, the step flown on the estimate), the reference at the mission
    time, the FC's step (fc.control.fc_step: on the control clock C the law, its outputs into HO,
    on a rotor-level airframe the mixer's motor outputs into cmd; between the clock's ticks the
    last command is sent again), the energy E of eq. (71) advanced, and HIL_ACTUATOR_CONTROLS
    packed into out (thrust and torques, or the motor outputs). Returns (kind, time_usec, state,
    reference, frame length, energy): kind 1 stepped, 7 answered with the last command held, 5
    the state already answered (time_usec == last_tu), 6 a time that does not follow last_tu,
    else the unpacker's code (0 not such a frame, 2 / 3 unusable): the Python path reports those."""
    z12 = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    gps = False
    if sensing:
        code, gps = sensorcodec.unpack_sensors(buf, srx, v)
        tu = np.int64(v[0]) if code == 1 else np.int64(0)
        s = z12
    else:
        code, tu, s = hilcodec.unpack_state(buf, rx_pay, rx_f32)
    if code != 1:
        return code, tu, s, z12, 0, E
    if tu == last_tu:
        return 5, tu, s, z12, 0, E
    if last_tu >= 0 and (tu < last_tu or tu - last_tu > MAX_STEP_US):
        return 6, tu, s, z12, 0, E
    if sensing:
        EX[E_REST] = 0.0            # armed: the gyro's offsets are not learnt at rest
        s = fc_sense(EC, EX, H, v, gps, delay, home)
    h = (tu - last_tu) * 1e-6 if (last_tu >= 0 and tu > last_tu) else h_prev
    ref = traj_eval(TX, TC, off, TY, (tu - src_t0_us) * 1e-6)
    due = fc_step(G, M, C, HO, A, scratch, cmd, s, ref, tu, h, True)
    u = (C[C_U], C[C_U + 1], C[C_U + 2], C[C_U + 3])
    if A[allocation.A_N] > 0:
        n = hilcodec.pack_motors(out, tx_pay, tx_f32, seq, sysid, compid, tu, cmd, True)
    else:
        n = hilcodec.pack_controls(out, tx_pay, tx_f32, seq, sysid, compid, tu, u, True)
    return 1 if due else 7, tu, s, ref, n, energy_step(E, u, h)


def serve(node: Node, log=print, spin: float = 0.0003, restore_signals: bool = True) -> int:
    """Main loop: HIL states answered at once, GCS served between steps, until SIGINT/SIGTERM."""
    stop = {"flag": False}

    def _stop(signum, frame):
        stop["flag"] = True

    old = {s: signal.signal(s, _stop) for s in (signal.SIGINT, signal.SIGTERM)}
    hil_link, gcs, cmdr, router = node.hil, node.gcs, node.commander, node.router
    flight = cmdr.flight
    hil_link.relock = SIM_SILENCE
    codec = hilcodec.Codec(hil_link.mav.srcSystem, hil_link.mav.srcComponent)
    socks = [hil_link, gcs]          # (their fileno(): a TCP link's socket changes when it reconnects)
    hil_link.armed = lambda: cmdr.armed     # a simulator's TCP link says it in its heartbeats
    steps = 0
    bad = 0

    def reject(why):
        nonlocal bad
        bad += 1
        if bad <= 5 or bad % 1000 == 0:
            node.out.text(f"HIL state rejected ({bad} so far): {why}", R.MAV_SEVERITY_ERROR)
    failures = 0

    def failed(e):
        """A step that raised all the same (a bug: the tests take every value to its extremes
        and expect none): counted and said, and the FC goes on; the state goes unanswered, so
        the simulator sends it again."""
        nonlocal failures
        failures += 1
        if failures <= 5 or failures % 1000 == 0:
            node.out.text(f"Internal error in the control step ({failures} so far): {type(e).__name__}: "
                          f"{str(e)[:80]}", R.MAV_SEVERITY_CRITICAL)
    est = flight.est
    sensed_v = np.zeros(sensorcodec.SENSOR_OUT)
    gcs_busy = 0    # steps left of reading the GCS socket on every step
    last_tu, last_answer, answered_armed = None, b"", False
    # armed, a state that does not follow is a sign of another sender at the simulator's address
    # (it died and someone took its port): from then on only the session's own next step is taken
    step_us, suspect = None, False
    leaps = 0
    try:
        next_tick = router.tick(time.monotonic())
        while not stop["flag"]:
            # poll the HIL socket for a short while after each answer (the next state follows
            # within ~100 us in lockstep) before sleeping in select
            data = hil_link.poll(spin)
            if data:
                r = [hil_link]
                # the GCS socket is read every step while a ground station is talking to us
                # (mission upload: one item per round trip), every 32 steps otherwise
                if gcs_busy or steps % 32 == 0:
                    r.append(gcs)
                if gcs_busy:
                    gcs_busy -= 1
            else:
                r, _, _ = select.select(socks, [], [], min(0.05, max(0.0, next_tick - time.monotonic())))
                if hil_link in r:
                    data = hil_link.recv_raw()
            now = time.monotonic()
            for i, d in enumerate(data):
                if not hil_link.from_peer(i):       # open to a new simulator (disarmed, after silence)
                    try:
                        st = hilcodec.parse_state(d) or sensorcodec.parse_sensors(d)
                    except ValueError:
                        st = None
                    if st is None or cmdr.armed or not hil_link.accept(i):
                        continue            # not a good state: it does not make its sender our peer
                    node.log(f"fcu: simulator at {hil_link.peer[0]}:{hil_link.peer[1]} on the HIL link")
                    if last_tu is not None:
                        last_tu = None
                        cmdr.new_session()
                        node.out.text(f"New simulator on the HIL link ({hil_link.peer[0]}:{hil_link.peer[1]}): "
                                      "a new session", R.MAV_SEVERITY_WARNING)
                if suspect and not cmdr.armed:
                    suspect = False
                fast = None if suspect else cmdr.fast_step()
                if fast is not None:    # a plain step of a timed mission: one kernel call
                    ltu = -1 if last_tu is None else last_tu
                    kind, tu, s, rf, n, energy = fc_exchange(
                        np.frombuffer(d, np.uint8), *hilcodec._RX_STATE, est.sensing, sensorcodec._RX, sensed_v,
                        est.EC, est.EX, est.H, est.delay, est.home, *fast[:3], flight.ctrl.HO,
                        *flight.mixer.arrays, *fast[3:], ltu, flight.h, flight.energy, codec._out, codec._cp,
                        codec._cf, codec.seq, codec.sysid, codec.compid)
                    if kind == 1 or kind == 7:
                        if last_tu is not None and tu > last_tu:
                            step_us = tu - last_tu
                        codec.seq = (codec.seq + 1) & 0xFF
                        last_tu, last_answer, answered_armed = tu, codec._out[:n].tobytes(), True
                        hil_link.send_bytes(last_answer)
                        flight.fast_in(tu, s, rf, tuple(flight.ctrl.HO.tolist()) if kind == 1 else None, energy)
                        flight.last_hil_wall = now
                        try:
                            node.after_state(tu, s)
                        except Exception as e:  # noqa: BLE001 - the autopilot must not stop
                            failed(e)
                        steps += 1
                        continue
                    if kind == 5 and answered_armed:    # a resent state: answer again, do not step twice
                        hil_link.send_bytes(last_answer)
                        flight.last_hil_wall = now      # (the simulator is there: it holds or resends)
                        continue        # anything else: the Python path below says what it is
                sensed = None
                try:
                    st = hilcodec.parse_state(d)
                    if st is None:          # the sensors of PX4's simulator interface
                        sensed = sensorcodec.parse_sensors(d)
                        st = None if sensed is None else (sensed[0], None)
                    if st is None:          # not our fast path: let pymavlink look at it
                        st = next((hil.decode_state(m) for m in hil_link.parse(d)
                                   if m.get_type() == "ODOMETRY"), None)
                except ValueError as e:
                    reject(str(e))
                    continue
                if st is None:
                    continue
                tu, s = st
                if tu == last_tu and answered_armed == cmdr.armed:  # the simulator resent a state: our
                    hil_link.send_bytes(last_answer)    # answer was lost or late, or its clock is held;
                    flight.last_hil_wall = now          # answer again, do not step twice; it is there
                    continue
                if tu == last_tu:       # resent, and armed (or disarmed) since the answer: answered anew
                    s, sensed = flight.last_state, None     # on the state (the estimate) it gave, once
                elif last_tu is not None and not (last_tu < tu <= last_tu + MAX_STEP_US):
                    if not cmdr.armed and last_tu < tu <= last_tu + LEAP_US and flight.sim_alive():
                        leaps += 1
                        if leaps <= 3 or leaps % 1000 == 0:     # (a simulator running free leaps each sample)
                            node.out.text(f"Simulator clock leapt {(tu - last_tu) / 1e6:.3f} s forward (disarmed: "
                                          f"taken; {leaps} so far)", R.MAV_SEVERITY_INFO)
                    elif cmdr.armed or flight.sim_alive():
                        if cmdr.armed and not suspect and step_us is not None:
                            suspect = True
                            node.out.text(f"HIL: a state at {tu / 1e6:.6f} s does not follow {last_tu / 1e6:.6f} s "
                                          "while armed (another sender at the simulator's address?): only the "
                                          f"session's next step (+{step_us} us) is taken until disarmed",
                                          R.MAV_SEVERITY_CRITICAL)
                        reject(f"time {tu / 1e6:.6f} s does not follow {last_tu / 1e6:.6f} s")
                        continue
                    else:
                        last_tu = None          # the simulator restarted after a silence: its own clock
                        cmdr.new_session()
                        node.out.text(f"Simulator clock restarted at {tu / 1e6:.3f} s: a new session",
                                      R.MAV_SEVERITY_WARNING)
                elif suspect and cmdr.armed and last_tu is not None and tu != last_tu + step_us:
                    reject(f"time {tu / 1e6:.6f} s is not the session's next step {(last_tu + step_us) / 1e6:.6f} s")
                    continue
                try:
                    if sensed is not None:      # the estimator takes the sample: the laws fly its estimate
                        s = est.sense(sensed[1], sensed[2], not cmdr.armed)
                    u, armed = cmdr.on_state(tu, s)
                except Exception as e:      # noqa: BLE001 - the autopilot must not stop
                    failed(e)
                    continue
                mixer = flight.mixer
                if mixer.n:     # between the control clock's ticks the motor outputs are held
                    motors = mixer.cmd[:mixer.n] if flight.held else mixer.motors(s, u, armed)
                if last_tu is not None and tu > last_tu:
                    step_us = tu - last_tu
                last_tu, last_answer = tu, (codec.motors(tu, motors, armed) if mixer.n else codec.controls(tu, u, armed))
                answered_armed = armed
                hil_link.send_bytes(last_answer)
                flight.last_hil_wall = now
                try:
                    node.after_state(tu, s)
                except Exception as e:      # noqa: BLE001
                    failed(e)
                steps += 1
            if gcs in r:
                for m in gcs.recv():
                    router.handle(m, now)
                    gcs_busy = 2000
                    next_tick = now         # a service may have work now (a mission upload)
            if now >= next_tick:
                next_tick = router.tick(now)
            # armed, the HIL session is never handed to another sender, however long it is silent
            hil_link.relock = math.inf if cmdr.armed else SIM_SILENCE
    finally:
        if restore_signals:     # (the process keeps its handler to the end: a second SIGINT is no traceback)
            for s, h in old.items():
                signal.signal(s, h)
    said = []
    for name, link in (("HIL", hil_link), ("GCS", gcs)):
        n = [(link.foreign, "from others dropped"), (link.bad_packets, "not MAVLink"),
             (link.mavlink1, "MAVLink 1 refused"), (link.excess, "repeated or excess in a datagram")]
        if any(k for k, _ in n):
            said.append(f"{name} link: " + ", ".join(f"{k} {w}" for k, w in n if k))
    if bad:
        said.append(f"{bad} HIL states rejected")
    if failures:
        said.append(f"{failures} control steps failed (internal errors)")
    if gcs.mav.signing.secret_key is not None:
        said.append(f"{gcs.mav.signing.reject_count} GCS messages refused by signing "
                    f"(unsigned, badly signed or replayed), {gcs.mav.signing.goodsig_count} good signatures")
    if router.not_for_us:
        said.append(f"{router.not_for_us} GCS messages for another system or component")
    log(f"fcu: stopped after {steps} control steps"
        + (f" (t = {flight.t_us / 1e6:.3f} s)" if flight.t_us is not None else "")
        + ("; " + "; ".join(said) if said else ""))
    return 0
