"""The simulator: the airframe and the disturbance stepped one HIL exchange at a time, pure (no I/O).

`Simulator.apply(u, armed)` integrates one step and returns the truth-log row; `exchange` is the
lockstep's fast path (one kernel: parse the FC's answer, step, pack the next state). The I/O edge
that drives it over the HIL link is sitl/lockstep.py; the in-process runner (gcs/inprocess.py)
calls sim_apply in its own compiled loop.
"""
from __future__ import annotations

import numpy as np

from fc.common import hilcodec
from fc.common.jit import kernel

from . import wind
from .dynamics import Airframe, airframe_step
from .rotors import rotor_airframe_step
from .sensed import Sensed, sense_and_pack
from .truthlog import ROW_ARMED, ROW_DELTA, ROW_GUST, ROW_LANDED, ROW_LEN, ROW_S, ROW_T, ROW_TF, ROW_U


S12 = "UniTuple(float64, 12)"
# the simulator's arrays: constants P (vehicle, h, the disturbance's section), state X (the 12
# states, landed, the wind model's state), counters I (step, armed step, h in us, next draw)
P_VP, P_H, P_WIND = 0, 8, 9
P_LEN = P_WIND + wind.W_LEN
X_S, X_LANDED, X_WIND = 0, 12, 13
X_LEN = X_WIND + wind.WX_LEN
I_K, I_KARM, I_HUS, I_NOISE, I_LEN = 0, 1, 2, 3, 4
NOISE_BLOCK = 4096          # unit draws are taken in blocks; the sequence is one draw a step


@kernel(inline=True)
def _step_begin(P, X, I, noise, armed):
    """The start of a simulator step, whatever the vehicle: the flight clock started on the first
    armed step, the state and ground contact read, the disturbance drawn once the clock runs.
    Returns (k, h, state, landed, flight time or -1, disturbance force, gust)."""
    k = I[I_K]
    if armed and I[I_KARM] < 0:
        I[I_KARM] = k
    started = I[I_KARM] >= 0
    h = P[P_H]
    s = (X[X_S], X[X_S + 1], X[X_S + 2], X[X_S + 3], X[X_S + 4], X[X_S + 5], X[X_S + 6], X[X_S + 7],
         X[X_S + 8], X[X_S + 9], X[X_S + 10], X[X_S + 11])
    landed = X[X_LANDED] != 0.0
    if started:
        tf = (k - I[I_KARM]) * h
        j = I[I_NOISE]
        I[I_NOISE] = j + 1
        d, g = wind.disturbance_step(P, P_WIND, X, X_WIND, noise, j, tf, (s[3], s[4], s[5]))
    else:
        tf = -1.0
        d = (0.0, 0.0, 0.0)
        g = (0.0, 0.0, 0.0)
    return k, h, s, landed, tf, d, g


@kernel(inline=True)
def _step_end(X, I, row, k, h, tf, s, s1, landed, landed1, uc, g, d, armed):
    """The end of a simulator step: the truth row for t_k, the new state, k advanced."""
    row[ROW_T] = k * h
    row[ROW_TF] = tf
    for i in range(12):
        row[ROW_S + i] = s[i]
        X[X_S + i] = s1[i]
    for i in range(4):
        row[ROW_U + i] = uc[i]
    for i in range(3):
        row[ROW_GUST + i] = g[i]
        row[ROW_DELTA + i] = d[i]
    row[ROW_LANDED] = 1.0 if landed else 0.0
    row[ROW_ARMED] = 1.0 if armed else 0.0
    X[X_LANDED] = 1.0 if landed1 else 0.0
    I[I_K] = k + 1


@kernel("void(float64[:], float64[:], int64[:], float64[:, :], UniTuple(float64, 4), boolean, float64[:])")
def sim_apply(P, X, I, noise, u, armed, row):
    """One simulator step on the arrays: input u over [t_k, t_k + h] (zero unless armed), with
    the disturbance once the flight clock runs (from the first armed step); the truth row for
    t_k written into row (sitl/truthlog.py: ROW_*), k advanced. The wind's unit draws come
    from noise, I[I_NOISE] the next row of it (the caller refills the block when it is used up)."""
    k, h, s, landed, tf, d, g = _step_begin(P, X, I, noise, armed)
    vp = (P[P_VP], P[P_VP + 1], P[P_VP + 2], P[P_VP + 3], P[P_VP + 4], P[P_VP + 5], P[P_VP + 6],
          P[P_VP + 7])
    if not armed:
        u = (0.0, 0.0, 0.0, 0.0)
    s1, landed1, uc = airframe_step(vp, s, landed, u, d, h)
    _step_end(X, I, row, k, h, tf, s, s1, landed, landed1, uc, g, d, armed)


@kernel("void(float64[:], float64[:], int64[:], float64[:, :], float64[:], float64[:], float64[:], "
        "boolean, float64[:])")
def sim_apply_rotors(P, X, I, noise, R, W, cmd, armed, row):
    """sim_apply for a rotor-level vehicle (sitl/rotors.py: R its parameters, W its rotor speeds,
    advanced in place): the normalised motor commands cmd over [t_k, t_k + h] (the motors stop
    unless armed); the truth row's inputs are the mean thrust and body torques the rotors gave,
    and it goes on with the commands and the rotor speeds at t_k (ROW_LEN + i, ROW_LEN + n + i)."""
    k, h, s, landed, tf, d, g = _step_begin(P, X, I, noise, armed)
    n = len(W)
    for i in range(n):
        c = cmd[i]
        row[ROW_LEN + i] = 0.0 if not (armed and c > 0.0) else (1.0 if c > 1.0 else c)  # as applied
        row[ROW_LEN + n + i] = W[i]
    s1, landed1, uc = rotor_airframe_step(R, W, s, landed, cmd, armed, tf, d, h)
    _step_end(X, I, row, k, h, tf, s, s1, landed, landed1, uc, g, d, armed)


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
    s = (X[X_S], X[X_S + 1], X[X_S + 2], X[X_S + 3], X[X_S + 4], X[X_S + 5], X[X_S + 6], X[X_S + 7],
         X[X_S + 8], X[X_S + 9], X[X_S + 10], X[X_S + 11])
    n = hilcodec.pack_state(out, tx_pay, tx_f32, seq, sysid, compid, I[I_K] * I[I_HUS], s)
    return 1, n


@kernel("UniTuple(int64, 2)(float64[:], float64[:], int64[:], float64[:, :], float64[:], float64[:], "
        "float64[:], " + hilcodec.RO + ", uint8[:], float32[:], uint8[:], uint8[:], float32[:], "
        "float64[:], int64, int64, int64)")
def sim_exchange_rotors(P, X, I, noise, R, W, cmd, buf, rx_pay, rx_f32, out, tx_pay, tx_f32, row, seq,
                        sysid, compid):
    """sim_exchange for a rotor-level vehicle: the FC's motor outputs (one per rotor, into cmd)
    applied with sim_apply_rotors. Codes as sim_exchange's (3: an output outside -1..1)."""
    code, tu, armed = hilcodec.unpack_motors(buf, rx_pay, rx_f32, cmd)
    if code != 1:
        return code, 0
    if tu != I[I_K] * I[I_HUS]:
        return 4, 0
    sim_apply_rotors(P, X, I, noise, R, W, cmd, armed, row)
    s = (X[X_S], X[X_S + 1], X[X_S + 2], X[X_S + 3], X[X_S + 4], X[X_S + 5], X[X_S + 6], X[X_S + 7],
         X[X_S + 8], X[X_S + 9], X[X_S + 10], X[X_S + 11])
    n = hilcodec.pack_state(out, tx_pay, tx_f32, seq, sysid, compid, I[I_K] * I[I_HUS], s)
    return 1, n


@kernel
def _state(X):
    return (X[X_S], X[X_S + 1], X[X_S + 2], X[X_S + 3], X[X_S + 4], X[X_S + 5], X[X_S + 6], X[X_S + 7],
            X[X_S + 8], X[X_S + 9], X[X_S + 10], X[X_S + 11])


@kernel
def _hold(P, X, I, noise, R, W, cmd, rotor, u, armed, rows, sub):
    """The answer held over sub steps (a truth row each); returns the mean world acceleration."""
    v0 = (X[X_S + 3], X[X_S + 4], X[X_S + 5])
    for j in range(sub):
        if rotor:
            sim_apply_rotors(P, X, I, noise, R, W, cmd, armed, rows[j])
        else:
            sim_apply(P, X, I, noise, u, armed, rows[j])
    T = sub * I[I_HUS] * 1e-6
    return ((X[X_S + 3] - v0[0]) / T, (X[X_S + 4] - v0[1]) / T, (X[X_S + 5] - v0[2]) / T)


@kernel("UniTuple(int64, 3)(float64[:], float64[:], int64[:], float64[:, :], float64[:], float64[:], float64[:], "
        "boolean, float64[:], float64[:], float64[:, :], float64[:, :], int64[:], " + hilcodec.RO + ", uint8[:], "
        "float32[:], uint8[:], uint8[:], float64[:, :], int64, int64, int64, int64)")
def sim_exchange_sensed(P, X, I, noise, R, W, cmd, rotor, SP, SX, GQ, SN, SI, buf, rx_pay, rx_f32,
                        out, pay, rows, sub, seq, sysid, compid):
    """One lockstep exchange with sensors: the FC's answer to the present sample (motor outputs
    into cmd on a rotor-level vehicle, else thrust and torques) held over sub steps, then the
    next sample's datagram into out. Returns (code, length, frames): code as sim_exchange's."""
    if rotor:
        code, tu, armed = hilcodec.unpack_motors(buf, rx_pay, rx_f32, cmd)
        u = (0.0, 0.0, 0.0, 0.0)
    else:
        code, tu, u, armed = hilcodec.unpack_controls(buf, rx_pay, rx_f32)
    if code != 1:
        return code, 0, 0
    if tu != I[I_K] * I[I_HUS]:
        return 4, 0, 0
    a = _hold(P, X, I, noise, R, W, cmd, rotor, u, armed, rows, sub)
    n, nf = sense_and_pack(_state(X), I[I_K] * I[I_HUS], SP, SX, GQ, SN, SI, a, out, pay, seq, sysid, compid)
    return 1, n, nf


class Simulator:
    """Vehicle + disturbance. The flight clock (gust clock) starts at the first armed step.

    Its state lives in three arrays that the kernels step: P the constants (vehicle, h, the
    disturbance's section: window, force model, wind model and its constants), X the state (12
    states, landed, the wind model's state), I the counters (step k, the armed step or -1, h in
    us, the next unit draw); the layouts are P_*, X_*, I_* above and sitl.wind's W_*."""

    def __init__(self, cfg, seed: int | None = None):
        self.cfg = cfg
        self.h = cfg.step
        self.h_us = int(round(cfg.step * 1e6))
        self.rotor_level = getattr(cfg, "rotor_level", False)
        if self.rotor_level:              # sitl/rotors.py's arrays; the rotors at rest
            s0 = tuple(float(x) for x in cfg.initial_state)
            landed, vp = s0[2] <= 0.0, (0.0,) * 8
            self.R = cfg.vehicle.params()
            self.W = np.zeros(cfg.vehicle.n)
            self.cmd = np.zeros(cfg.vehicle.n)
        else:
            air = Airframe(cfg.vehicle, cfg.initial_state, landed=True)
            s0, landed, vp = air.s, air.landed, air.vp
        Pw, Xw, self.rng, draws = wind.pack(cfg.wind, cfg.step, cfg.seed if seed is None else seed)
        self.P = np.zeros(P_LEN)
        self.P[P_VP:P_VP + 8] = vp
        self.P[P_H] = float(cfg.step)
        self.P[P_WIND:] = Pw
        self.X = np.zeros(X_LEN)
        self.X[X_S:X_S + 12] = s0
        self.X[X_LANDED] = 1.0 if landed else 0.0
        self.X[X_WIND:] = Xw
        self.I = np.array([0, -1, self.h_us, NOISE_BLOCK], dtype=np.int64)
        self.draws = draws       # the wind model's draws fill the first columns of a block
        self.noise = np.zeros((NOISE_BLOCK, wind.MAX_DRAWS))
        self.n_rotors = cfg.vehicle.n if self.rotor_level else 0
        self.row = np.zeros(ROW_LEN + 2 * self.n_rotors)     # the truth row (sitl/truthlog.py)
        self.sub = getattr(cfg, "substeps", 1)                # steps per HIL exchange
        self.sensed = None
        if getattr(cfg, "sensors", None) is not None:         # PX4's sensor messages (sitl/sensed.py)
            self.sensed = Sensed(cfg, cfg.seed if seed is None else seed, cfg.vehicle.g, NOISE_BLOCK)
            self.rows = np.zeros((self.sub, len(self.row)))   # the truth rows of the last exchange
        else:
            self.rows = self.row.reshape(1, -1)
        if not self.rotor_level:
            self.R, self.W, self.cmd = np.zeros(1), np.zeros(0), np.zeros(0)

    def refill(self, need: int | None = None):
        """Unit draws for the next exchange (sub steps; or `need` steps): once fewer are left in
        the block, the rest moves to its start and new draws follow (the same sequence, one
        draw a step)."""
        j = int(self.I[I_NOISE])
        if j + (self.sub if need is None else need) > NOISE_BLOCK:
            r = NOISE_BLOCK - j
            if r > 0:
                self.noise[:r, :self.draws] = self.noise[j:, :self.draws]
            self.noise[r:, :self.draws] = self.rng.standard_normal((NOISE_BLOCK - r, self.draws))
            self.I[I_NOISE] = 0
        if self.sensed is not None and need is None:
            self.sensed.refill()

    def frame(self, codec) -> bytes:
        """The datagram of the present step: ODOMETRY, or the sensors' (at rest: no acceleration)."""
        if self.sensed is None:
            return codec.state(self.time_usec, self.state)
        return self._sensed_frame(codec, (0.0, 0.0, 0.0))

    def _sensed_frame(self, codec, acc_world) -> bytes:
        z = self.sensed
        self.refill()
        n, nf = sense_and_pack(self.state, self.time_usec, z.SP, z.SX, z.GQ, z.SN, z.SI, acc_world, z.out,
                               z.pay, codec.seq, codec.sysid, codec.compid)
        codec.seq = (codec.seq + nf) & 0xFF
        return z.out[:n].tobytes()

    def answer(self, u, armed: bool, codec) -> bytes:
        """The FC's answer u (thrust and torques, or motor outputs) over the exchange's sub
        steps (truth rows in self.rows), and the next datagram (the slow path of the lockstep)."""
        v0 = self.state[3:6]
        for j in range(self.sub):
            self.apply(u, armed)
            self.rows[j] = self.row
        if self.sensed is None:
            return codec.state(self.time_usec, self.state)
        T = self.sub * self.h
        v1 = self.state[3:6]
        return self._sensed_frame(codec, tuple((b - a) / T for a, b in zip(v0, v1)))

    @property
    def k(self) -> int:
        return int(self.I[I_K])

    @property
    def time_usec(self) -> int:
        return int(self.I[I_K]) * self.h_us

    @property
    def state(self):
        return tuple(float(v) for v in self.X[X_S:X_S + 12])

    @property
    def landed(self) -> bool:
        return bool(self.X[X_LANDED])

    def apply(self, u, armed: bool):
        """Apply input u over [t_k, t_k + h] (the paper's vehicle: thrust and torques; a rotor-level
        one: a normalised command per motor); returns the truth row for t_k; advances k."""
        self.refill()
        if self.rotor_level:
            sim_apply_rotors(self.P, self.X, self.I, self.noise, self.R, self.W,
                             np.asarray(u, dtype=np.float64), bool(armed), self.row)
        else:
            sim_apply(self.P, self.X, self.I, self.noise, tuple(u), bool(armed), self.row)
        return self.row.tolist()

    def exchange(self, buf: bytes, codec):
        """The fast lockstep path (sim_exchange): (code, next ODOMETRY frame or None)."""
        self.refill()
        rx_pay, rx_f32 = hilcodec._RX_CONTROLS
        if self.sensed is not None:
            z = self.sensed
            code, n, nf = sim_exchange_sensed(self.P, self.X, self.I, self.noise, self.R, self.W, self.cmd,
                                              self.rotor_level, z.SP, z.SX, z.GQ, z.SN, z.SI,
                                              np.frombuffer(buf, np.uint8), rx_pay, rx_f32, z.out, z.pay,
                                              self.rows, self.sub, codec.seq, codec.sysid, codec.compid)
            if code != 1:
                return code, None
            codec.seq = (codec.seq + nf) & 0xFF
            return code, z.out[:n].tobytes()
        if self.rotor_level:
            code, n = sim_exchange_rotors(self.P, self.X, self.I, self.noise, self.R, self.W, self.cmd,
                                          np.frombuffer(buf, np.uint8), rx_pay, rx_f32, codec._out,
                                          codec._sp, codec._sf, self.row, codec.seq, codec.sysid,
                                          codec.compid)
        else:
            code, n = sim_exchange(self.P, self.X, self.I, self.noise, np.frombuffer(buf, np.uint8),
                                   rx_pay, rx_f32, codec._out, codec._sp, codec._sf, self.row,
                                   codec.seq, codec.sysid, codec.compid)
        if code != 1:
            return code, None
        codec.seq = (codec.seq + 1) & 0xFF
        return code, codec._out[:n].tobytes()
