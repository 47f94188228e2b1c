"""The simulator: the airframe and the disturbance stepped one HIL exchange at a time, pure (no I/O).

The simulator's step is written once, `sim_step`: the FC's answer held over the exchange's steps
(the vehicle's own step: sim_apply, or sim_apply_rotors on a rotor-level vehicle), a truth row
each; `sim_sample` packs the next datagram (ODOMETRY, or the sensors'). Every driver calls them:
`sim_exchange` (the lockstep's fast path: parse the FC's answer, sim_step, sim_sample, in one
kernel), `Simulator.answer` / `apply` (its slow path, a step from Python), and the in-process
runner's compiled loop (gcs/runs/inprocess.py). The I/O edge that drives it over the HIL link is
sitl/lockstep.py.
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np

from fc.common import hilcodec
from fc.common.jit import kernel

from . import wind
from .dynamics import Airframe, airframe_step
from .rotors import rotor_airframe_step
from .sensed import Sensed, SensorArrays, sense_and_pack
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
# sim_exchange's codes: stepped, not an answer frame, unusable values (non-finite, a motor output
# outside -1..1), an answer to another step (stale)
STEPPED, NOT_ANSWER, UNUSABLE, STALE = 1, 0, 3, 4


class SimArrays(NamedTuple):
    """The simulator's side of the closed loop, bundled for the compiled loops: P, X, I and the
    unit draws (above), a rotor-level vehicle's rotors R (sitl/rotors.py) and speeds W, and the
    motor outputs cmd it is given."""
    P: np.ndarray
    X: np.ndarray
    I: np.ndarray
    noise: np.ndarray
    R: np.ndarray
    W: np.ndarray
    cmd: np.ndarray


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


@kernel
def _state(X):
    return (X[X_S], X[X_S + 1], X[X_S + 2], X[X_S + 3], X[X_S + 4], X[X_S + 5], X[X_S + 6], X[X_S + 7],
            X[X_S + 8], X[X_S + 9], X[X_S + 10], X[X_S + 11])


@kernel(inline=True)
def sim_step(P, X, I, noise, R, W, cmd, rotor, u, armed, rows, r0, sub):
    """The simulator's step, whatever the vehicle: the FC's answer (u, thrust and torques; or on a
    rotor-level vehicle, R and W its rotors, the motor outputs cmd) held over sub steps of h (the
    exchange: 1 with ODOMETRY, the IMU's interval with sensors), a truth row each into rows[r0 .. r0 + sub);
    the vehicle's own step is sim_apply or sim_apply_rotors. Returns the mean world acceleration
    over the sub steps (what the accelerometer of the next sample measures)."""
    v0 = (X[X_S + 3], X[X_S + 4], X[X_S + 5])
    for j in range(sub):
        if rotor:
            sim_apply_rotors(P, X, I, noise, R, W, cmd, armed, rows[r0 + j])
        else:
            sim_apply(P, X, I, noise, u, armed, rows[r0 + j])
    T = sub * I[I_HUS] * 1e-6
    return ((X[X_S + 3] - v0[0]) / T, (X[X_S + 4] - v0[1]) / T, (X[X_S + 5] - v0[2]) / T)


@kernel(inline=True)
def sim_sample(X, I, sensing, SP, SX, GQ, SN, SI, acc, out, tx_pay, tx_f32, pay, seq, sysid, compid):
    """The datagram of the present step into out: ODOMETRY of the state, or with sensors the
    sample's (HIL_SENSOR, HIL_GPS when due, HIL_STATE_QUATERNION; acc the last interval's mean
    world acceleration). Returns (length, frames)."""
    tu = I[I_K] * I[I_HUS]
    if sensing:
        return sense_and_pack(_state(X), tu, SP, SX, GQ, SN, SI, acc, out, pay, seq, sysid, compid)
    return hilcodec.pack_state(out, tx_pay, tx_f32, seq, sysid, compid, tu, _state(X)), 1


@kernel("UniTuple(int64, 3)(float64[:], float64[:], int64[:], float64[:, :], float64[:], float64[:], float64[:], "
        "boolean, boolean, float64[:], float64[:], float64[:, :], float64[:, :], int64[:], " + hilcodec.RO + ", "
        "uint8[:], float32[:], uint8[:], uint8[:], float32[:], uint8[:], float64[:, :], int64, int64, int64, int64)")
def sim_exchange(P, X, I, noise, R, W, cmd, rotor, sensing, SP, SX, GQ, SN, SI, buf, rx_pay, rx_f32, out,
                 tx_pay, tx_f32, pay, rows, sub, seq, sysid, compid):
    """One lockstep exchange in one call: the FC's answer in buf to the present step (motor
    outputs into cmd on a rotor-level vehicle, else HIL_ACTUATOR_CONTROLS' thrust and torques)
    held over the exchange's sub steps (sim_step), then the next step's datagram into out
    (sim_sample). Returns (code, length, frames): STEPPED, NOT_ANSWER (not such a frame),
    UNUSABLE (non-finite values, or a motor output outside -1..1), STALE (a frame for another
    step); the unpackers' codes are the same numbers."""
    if rotor:
        code, tu, armed = hilcodec.unpack_motors(buf, rx_pay, rx_f32, cmd)
        u = (0.0, 0.0, 0.0, 0.0)
    else:
        code, tu, u, armed = hilcodec.unpack_controls(buf, rx_pay, rx_f32)
    if code != 1:
        return code, 0, 0
    if tu != I[I_K] * I[I_HUS]:
        return STALE, 0, 0
    a = sim_step(P, X, I, noise, R, W, cmd, rotor, u, armed, rows, 0, sub)
    n, nf = sim_sample(X, I, sensing, SP, SX, GQ, SN, SI, a, out, tx_pay, tx_f32, pay, seq, sysid, compid)
    return STEPPED, n, nf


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
        self.sub = getattr(cfg, "substeps", 1)                # steps per HIL exchange
        # the truth rows of the last exchange (sitl/truthlog.py), one a step
        self.rows = np.zeros((self.sub, ROW_LEN + 2 * self.n_rotors))
        self.sensed = None
        if getattr(cfg, "sensors", None) is not None:         # PX4's sensor messages (sitl/sensed.py)
            self.sensed = Sensed(cfg, cfg.seed if seed is None else seed, cfg.vehicle.g, NOISE_BLOCK)
        if not self.rotor_level:
            self.R, self.W, self.cmd = np.zeros(1), np.zeros(0), np.zeros(0)
        z = self.sensed     # the sensors' arrays (empty without sensors: the kernels take them all the same)
        self.sensors = z.arrays if z is not None else SensorArrays(
            np.zeros(1), np.zeros(1), np.zeros((1, 1)), np.zeros((1, 1)), np.zeros(1, np.int64), np.zeros(1, np.uint8))

    @property
    def arrays(self) -> SimArrays:
        return SimArrays(self.P, self.X, self.I, self.noise, self.R, self.W, self.cmd)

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
        return self._sample(codec, (0.0, 0.0, 0.0))

    def _sample(self, codec, acc_world) -> bytes:
        if self.sensed is None:
            return codec.state(self.time_usec, self.state)
        z = self.sensed
        z.refill()
        SP, SX, GQ, SN, SI, pay = self.sensors
        n, nf = sense_and_pack(self.state, self.time_usec, SP, SX, GQ, SN, SI, acc_world, z.out, pay,
                               codec.seq, codec.sysid, codec.compid)
        codec.seq = (codec.seq + nf) & 0xFF
        return z.out[:n].tobytes()

    def _step(self, u, armed: bool):
        """sim_step on the answer u (thrust and torques, or motor outputs): the mean acceleration."""
        self.refill(self.sub)
        if self.rotor_level:
            self.cmd[:] = np.asarray(u, dtype=np.float64)
            u = (0.0, 0.0, 0.0, 0.0)
        return sim_step(self.P, self.X, self.I, self.noise, self.R, self.W, self.cmd, self.rotor_level,
                        tuple(float(x) for x in u), bool(armed), self.rows, 0, self.sub)

    def answer(self, u, armed: bool, codec) -> bytes:
        """The FC's answer u (thrust and torques, or motor outputs) over the exchange's sub
        steps (truth rows in self.rows), and the next datagram (the slow path of the lockstep)."""
        return self._sample(codec, self._step(u, armed))

    @property
    def row(self) -> np.ndarray:
        """The truth row of the last step (the last of the exchange's rows)."""
        return self.rows[-1]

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
        """Apply input u over the exchange's sub steps (the paper's vehicle: thrust and torques; a
        rotor-level one: a normalised command per motor); returns the last truth row; advances k."""
        self._step(u, armed)
        return self.rows[-1].tolist()

    def exchange(self, buf: bytes, codec):
        """The fast lockstep path (sim_exchange): (code, the next datagram or None)."""
        self.refill()
        rx_pay, rx_f32 = hilcodec._RX_CONTROLS
        SP, SX, GQ, SN, SI, pay = self.sensors
        out = codec._out if self.sensed is None else self.sensed.out
        code, n, nf = sim_exchange(self.P, self.X, self.I, self.noise, self.R, self.W, self.cmd, self.rotor_level,
                                   self.sensed is not None, SP, SX, GQ, SN, SI, np.frombuffer(buf, np.uint8),
                                   rx_pay, rx_f32, out, codec._sp, codec._sf, pay, self.rows, self.sub,
                                   codec.seq, codec.sysid, codec.compid)
        if code != STEPPED:
            return code, None
        codec.seq = (codec.seq + nf) & 0xFF
        return code, out[:n].tobytes()
