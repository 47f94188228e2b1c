"""The simulator: physics + wind stepped one HIL exchange at a time, and its lockstep loop.

`Simulator` is pure (no I/O): `apply(u, armed)` integrates one step and returns the truth-log row.
`run_lockstep` is the thin I/O edge: it sends the state, waits for the FC's answer, steps, repeats.
"""
from __future__ import annotations

import select
import signal
import sys
import time

import numpy as np

from fc.common import hil, hilcodec
from fc.common.link import UdpLink

from fc.common.jit import kernel

from .dynamics import Airframe, airframe_step
from .wind import WIN, Disturbance, disturbance_step


_NO_DRAW = (0.0, 0.0, 0.0, 0.0, 0.0)
_ZERO_U = (0.0, 0.0, 0.0, 0.0)
S12, V3, V4, V5 = "UniTuple(float64, 12)", "UniTuple(float64, 3)", "UniTuple(float64, 4)", "UniTuple(float64, 5)"


@kernel("Tuple((" + S12 + ", boolean, " + V5 + ", " + V4 + ", " + V3 + ", " + V3 + "))("
        "UniTuple(float64, 7), UniTuple(float64, 23), " + WIN + ", " + V3 + ", float64, " + S12
        + ", boolean, " + V5 + ", " + V5 + ", " + V4 + ", boolean, float64, float64)")
def sim_step(vp, f, win, c, r, s, landed, x, n, u, started, tf, h):
    """One simulator step (the process's and the in-process runner's): the disturbance, once the
    flight clock runs (started; tf its time), then the airframe under input u.
    Returns (state, landed, gust filter state, applied input, gust, Delta)."""
    if started:
        x, d, g = disturbance_step(f, win, c, r, x, n, tf, (s[3], s[4], s[5]))
    else:
        d = (0.0, 0.0, 0.0)
        g = (0.0, 0.0, 0.0)
    s, landed, uc = airframe_step(vp, s, landed, u, d, h)
    return s, landed, x, uc, g, d


# the simulator's arrays: constants P, state X, counters I (see Simulator)
P_VP, P_F, P_WIN, P_C, P_R, P_H, P_LEN = 0, 7, 30, 34, 37, 38, 39
X_S, X_LANDED, X_GUST, X_LEN = 0, 12, 13, 18
I_K, I_KARM, I_HUS, I_NOISE, I_LEN = 0, 1, 2, 3, 4
NOISE_BLOCK = 4096          # DrydenGust's block of unit draws


@kernel("void(float64[:], float64[:], int64[:], float64[:, :], UniTuple(float64, 4), boolean, float64[:])")
def sim_apply(P, X, I, noise, u, armed, row):
    """Simulator.apply on the arrays: input u over [t_k, t_k + h], the truth row for t_k written
    into row (26 values, sitl/truthlog.py), k advanced. The gust's unit draws come from noise,
    I[I_NOISE] the next row of it (the caller refills the block when it is used up)."""
    k = I[I_K]
    if armed and I[I_KARM] < 0:
        I[I_KARM] = k
    started = I[I_KARM] >= 0
    h = P[P_H]
    if started:
        tf = (k - I[I_KARM]) * h
        j = I[I_NOISE]
        n = (noise[j, 0], noise[j, 1], noise[j, 2], noise[j, 3], noise[j, 4])
        I[I_NOISE] = j + 1
    else:
        tf = -1.0
        n = (0.0, 0.0, 0.0, 0.0, 0.0)
    s = (X[0], X[1], X[2], X[3], X[4], X[5], X[6], X[7], X[8], X[9], X[10], X[11])
    landed = X[X_LANDED] != 0.0
    x = (X[13], X[14], X[15], X[16], X[17])
    vp = (P[0], P[1], P[2], P[3], P[4], P[5], P[6])
    f = (P[7], P[8], P[9], P[10], P[11], P[12], P[13], P[14], P[15], P[16], P[17], P[18], P[19],
         P[20], P[21], P[22], P[23], P[24], P[25], P[26], P[27], P[28], P[29])
    win = (P[30] != 0.0, P[31] != 0.0, P[32], P[33])
    c = (P[34], P[35], P[36])
    if not armed:
        u = (0.0, 0.0, 0.0, 0.0)
    s1, landed1, x1, uc, g, d = sim_step(vp, f, win, c, P[P_R], s, landed, x, n, u, started, tf, h)
    row[0] = k * h
    row[1] = tf
    for i in range(12):
        row[2 + i] = s[i]
        X[i] = s1[i]
    for i in range(4):
        row[14 + i] = uc[i]
    for i in range(3):
        row[18 + i] = g[i]
        row[21 + i] = d[i]
    row[24] = 1.0 if landed else 0.0
    row[25] = 1.0 if armed else 0.0
    X[X_LANDED] = 1.0 if landed1 else 0.0
    for i in range(5):
        X[13 + i] = x1[i]
    I[I_K] = k + 1


@kernel("UniTuple(int64, 2)(float64[:], float64[:], int64[:], float64[:, :], "
        + hilcodec.RO + ", uint8[:], float32[:], uint8[:], uint8[:], float32[:], float64[:], "
        "int64, int64, int64)")
def sim_exchange(P, X, I, noise, buf, rx_pay, rx_f32, out, tx_pay, tx_f32, row, seq, sysid, compid):
    """One lockstep exchange in one call: the FC's HIL_ACTUATOR_CONTROLS in buf, if it answers
    the present step, applied (sim_apply), and the next ODOMETRY packed into out.
    Returns (code, frame length): code 1 stepped, 0 not such a frame, 3 non-finite values,
    4 a frame for another step (stale)."""
    code, tu, u, armed = hilcodec.unpack_controls(buf, rx_pay, rx_f32)
    if code != 1:
        return code, 0
    if tu != I[I_K] * I[I_HUS]:
        return 4, 0
    sim_apply(P, X, I, noise, u, armed, row)
    s = (X[0], X[1], X[2], X[3], X[4], X[5], X[6], X[7], X[8], X[9], X[10], X[11])
    n = hilcodec.pack_state(out, tx_pay, tx_f32, seq, sysid, compid, I[I_K] * I[I_HUS], s)
    return 1, n


class Simulator:
    """Vehicle + disturbance. The flight clock (gust clock) starts at the first armed step.

    Its state lives in three arrays that the kernels step: P the constants (vehicle, gust
    filters, window, force model, h), X the state (12 states, landed, 5 gust-filter states),
    I the counters (step k, the armed step or -1, h in us, the next unit draw)."""

    def __init__(self, cfg, seed: int | None = None):
        self.cfg = cfg
        self.h = cfg.step
        self.h_us = int(round(cfg.step * 1e6))
        air = Airframe(cfg.vehicle, cfg.initial_state, landed=True)
        dist = Disturbance(cfg.wind, cfg.step, cfg.seed if seed is None else seed)
        self.rng = dist.gust.rng
        self.P = np.array([*air.vp, *dist.gust._f, *(float(v) for v in dist._window), *dist.c,
                           dist.r, float(cfg.step)])
        assert len(self.P) == P_LEN
        self.X = np.array([*air.s, 1.0 if air.landed else 0.0, *dist.gust._x])
        self.I = np.array([0, -1, self.h_us, NOISE_BLOCK], dtype=np.int64)
        self.noise = np.zeros((NOISE_BLOCK, 5))
        self.row = np.zeros(26)

    def refill(self):
        """A new block of unit draws once the last is used up (drawn early, the same sequence)."""
        if self.I[I_NOISE] >= NOISE_BLOCK:
            self.noise[:] = self.rng.standard_normal((NOISE_BLOCK, 5))
            self.I[I_NOISE] = 0

    @property
    def k(self) -> int:
        return int(self.I[I_K])

    @property
    def k_arm(self):
        return None if self.I[I_KARM] < 0 else int(self.I[I_KARM])

    @property
    def time_usec(self) -> int:
        return int(self.I[I_K]) * self.h_us

    @property
    def state(self):
        return tuple(float(v) for v in self.X[0:12])

    @property
    def landed(self) -> bool:
        return bool(self.X[X_LANDED])

    def apply(self, u, armed: bool):
        """Apply input u over [t_k, t_k + h]; returns the truth row for t_k; advances k."""
        self.refill()
        sim_apply(self.P, self.X, self.I, self.noise, tuple(u), bool(armed), self.row)
        return self.row.tolist()

    def exchange(self, buf: bytes, codec):
        """The fast lockstep path (sim_exchange): (code, next ODOMETRY frame or None)."""
        self.refill()
        rx_pay, rx_f32 = hilcodec._RX_CONTROLS
        code, n = sim_exchange(self.P, self.X, self.I, self.noise, np.frombuffer(buf, np.uint8),
                               rx_pay, rx_f32, codec._out, codec._sp, codec._sf, self.row,
                               codec.seq, codec.sysid, codec.compid)
        if code != 1:
            return code, None
        codec.seq = (codec.seq + 1) & 0xFF
        return code, codec._out[:n].tobytes()


def run_lockstep(sim: Simulator, link: UdpLink, truth=None, realtime: bool = False,
                 speed: float = 1.0, link_timeout: float = 10.0, resend: float = 0.25,
                 duration: float | None = None, progress: float = 0.0, log=print,
                 spin: float = 0.0005) -> int:
    """Lockstep loop. Returns an exit code: 0 on a clean stop, 3 when the FC link is lost."""
    stop = {"flag": False}

    def _stop(signum, frame):
        stop["flag"] = True

    old = {s: signal.signal(s, _stop) for s in (signal.SIGINT, signal.SIGTERM)}
    codec = hilcodec.Codec(link.mav.srcSystem, link.mav.srcComponent)
    enc = codec.state
    wall0 = time.monotonic()
    next_progress = progress if progress > 0 else None
    code = 0
    answered_once = False
    try:
        buf = enc(sim.time_usec, sim.state)
        link.send_bytes(buf)
        t_sent = time.monotonic()
        t_wait0 = t_sent
        while not stop["flag"]:
            # the FC answers within ~100 us: poll the socket for a short while before sleeping
            # in select, which saves the wake-up latency of a blocking wait on every step
            data = link.poll(spin)
            if not data:
                r, _, _ = select.select([link.sock], [], [], resend)
                data = link.recv_raw() if r else []
            nxt = None          # the next state's frame, once an answer has stepped the simulator
            for d in data:
                if nxt is not None:
                    break           # the rest answer a step already taken (or are noise)
                kind, frame = sim.exchange(d, codec)
                if kind == 1:
                    nxt = frame
                    continue
                if kind == 4:       # an answer to another step (a resend crossed ours)
                    continue
                c = None
                if kind == 3:
                    log(f"sitl: rejected controls at t = {sim.time_usec / 1e6:.3f} s: non-finite "
                        "values; holding")
                    c = (sim.time_usec, (0.0, 0.0, 0.0, 0.0), False)
                else:               # not our fast path: let pymavlink look at it
                    for m in link.parse(d):
                        if m.get_type() == "HIL_ACTUATOR_CONTROLS" and m.time_usec == sim.time_usec:
                            try:
                                c = hil.decode_controls(m)
                            except ValueError as e:
                                log(f"sitl: rejected controls: {e}; holding")
                                c = (sim.time_usec, (0.0, 0.0, 0.0, 0.0), False)
                if c is not None and c[0] == sim.time_usec:
                    sim.apply(c[1], c[2])
                    nxt = enc(sim.time_usec, sim.state)
            now = time.monotonic()
            if nxt is None:
                if now - t_wait0 > link_timeout:
                    log(f"sitl: no answer from the FC at {link.url} for {link_timeout:.0f} s "
                        f"(t = {sim.time_usec / 1e6:.3f} s): link lost, stopping")
                    code = 3
                    break
                if now - t_sent >= resend:
                    link.send_bytes(buf)
                    t_sent = now
                continue
            if not answered_once:
                answered_once = True
                log(f"sitl: FC answered; lockstep running ({'real time x%g' % speed if realtime else 'as fast as possible'})")
            row = sim.row
            if duration is not None and sim.time_usec >= duration * 1e6:
                if truth is not None:
                    truth.add(row)
                log(f"sitl: reached the requested {duration:g} s of simulation")
                break
            if realtime:
                lag = sim.time_usec / 1e6 / speed - (time.monotonic() - wall0)
                if lag > 0:
                    time.sleep(lag)
            if next_progress is not None and sim.time_usec / 1e6 >= next_progress:
                wall = time.monotonic() - wall0
                log(f"sitl: t = {sim.time_usec / 1e6:.0f} s, {sim.time_usec / 1e6 / max(wall, 1e-9):.1f}x real time")
                next_progress += progress
            buf = nxt
            link.send_bytes(buf)
            t_sent = t_wait0 = time.monotonic()
            if truth is not None:       # while the FC computes its answer
                truth.add(row)
    finally:
        for s, h in old.items():
            signal.signal(s, h)
        if truth is not None:
            truth.close()
    wall = time.monotonic() - wall0
    t = sim.time_usec / 1e6
    log(f"sitl: stopped at t = {t:.3f} s after {wall:.1f} s wall ({t / max(wall, 1e-9):.2f}x real time)"
        + (f"; truth log {truth.path} ({truth.rows} rows)" if truth is not None else ""))
    sys.stdout.flush()
    return code
