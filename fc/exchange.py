"""The FC's side of one lockstep exchange: `fc_exchange`, one kernel for a plain step of a timed
mission (parse the simulator's datagram, the estimator on sensors, the reference, fc_step, pack
the answer), and `Exchange`, which binds the codec's and the parsers' buffers once and hands the
node its answer's bytes; the Python path's answer (`Exchange.answer`) for every other step.
The node (fc/node.py) reads none of the codec's internals."""
from __future__ import annotations

import numpy as np

from . import allocation
from .common import hilcodec, sensorcodec
from .common.jit import kernel
from .control import C_U, energy_step, fc_step
from .estimation import fc_sense
from .estimator import E_REST
from .trajectory import traj_eval

MAX_STEP_US = 100_000       # the largest simulation step a state may follow the last one by
# fc_exchange's kinds (else the unpacker's code: 0 not such a frame, 2 / 3 unusable)
STEPPED, RESENT, NOT_NEXT, HELD = 1, 5, 6, 7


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
    reference, frame length, energy): kind STEPPED, HELD (answered with the last command held),
    RESENT (the state already answered: time_usec == last_tu), NOT_NEXT (a time that does not
    follow last_tu), else the unpacker's code (0 not such a frame, 2 / 3 unusable): the Python
    path reports those."""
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
        return RESENT, tu, s, z12, 0, E
    if last_tu >= 0 and (tu < last_tu or tu - last_tu > MAX_STEP_US):
        return NOT_NEXT, tu, s, z12, 0, E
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
    return STEPPED if due else HELD, tu, s, ref, n, energy_step(E, u, h)


class Exchange:
    """fc_exchange with its buffers bound once (the datagram's parse scratch, the sensors' values,
    the answer's frame): `fast` runs a plain step and returns its answer's bytes; `answer` packs
    the Python path's."""

    def __init__(self, codec: hilcodec.Codec, flight):
        self.codec, self.flight = codec, flight
        self.rx = hilcodec.RX_STATE
        self.srx = sensorcodec.RX
        self.v = np.zeros(sensorcodec.SENSOR_OUT)

    def fast(self, d: bytes, fast, last_tu: int):
        """(kind, time_usec, state, reference, answer bytes or None, energy) of fc_exchange on the
        datagram d with the commander's constants `fast` (Commander.fast_step)."""
        f, est, c = self.flight, self.flight.est, self.codec
        out, cp, cf = c.tx_buffers
        kind, tu, s, rf, n, energy = fc_exchange(
            np.frombuffer(d, np.uint8), *self.rx, est.sensing, self.srx, self.v, est.EC, est.EX, est.H, est.delay,
            est.home, *fast[:3], f.ctrl.HO, *f.mixer.arrays, *fast[3:], last_tu, f.h, f.energy, out, cp, cf,
            c.seq, c.sysid, c.compid)
        if kind != STEPPED and kind != HELD:
            return kind, tu, s, rf, None, energy
        c.seq = (c.seq + 1) & 0xFF
        return kind, tu, s, rf, out[:n].tobytes(), energy

    def answer(self, tu: int, u, armed: bool, s) -> bytes:
        """The Python path's answer at tu: the motor outputs on a rotor-level airframe (held
        between the control clock's ticks), else thrust and torques."""
        f, mixer = self.flight, self.flight.mixer
        if mixer.n:
            motors = mixer.cmd[:mixer.n] if f.held else mixer.motors(s, u, armed)
            return self.codec.motors(tu, motors, armed)
        return self.codec.controls(tu, u, armed)
