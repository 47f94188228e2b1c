"""One process, no transport: the same closed-loop step as sitl + fc, in one compiled loop.

Each exchange does what the lockstep HIL exchange does, minus the sockets: the simulator's sample
(ODOMETRY through its conversions and float32 rounding, fc.common.hil.roundtrip_state; or with
sensors the very datagram sitl would send, packed and parsed, into the FC's estimator), the FC's
step (fc.control.fc_step: the control clock, the law, the mixer) at the mission time the FC would
compute, its answer through the link's rounding (HIL_ACTUATOR_CONTROLS' float32), and the
simulator's step (sitl.simulator.sim_step) on the simulator's arrays, with the wind model's draws
taken from the same generator in the same order. The simulator is armed when the mission starts,
as in `gcs experiment` (MISSION mode, then arm; on sensors after SETTLE_S s on the ground for the
estimator). So a run here reproduces the three-process run's truth log bit for bit
(tests/test_e2e.py, tests/test_rotors_e2e.py, tests/test_sensors_e2e.py), and `run_loop` is one
loop that numba compiles around the very kernels the processes call one by one: every vehicle
(the paper's, rotor-level, on sensors) is data of it (bundles of arrays, a flag each), not a copy.

`simulate` runs one mission, its error indices (every declared one, gcs.analysis.indices)
streamed as it flies (`score_step`; `score` gives the same from a kept truth log);
gcs.runs.campaign runs many on Dask.
"""
from __future__ import annotations

import math
import time
from typing import NamedTuple

import numpy as np

from fc import airframe, allocation
from fc.common import hil
from fc.common.jit import kernel
from fc.common.sensorcodec import SENSOR_OUT, unpack_sensors
from fc.control import OUT_LEN, FcArrays, FlightController, control_reset, energy_step, fc_step
from fc.estimation import Estimation
from fc.estimation import fc_sense
from fc.estimator import E_REST
from fc.mission_encoding import trajectory_from_items
from fc.param_table import ParamStore
from fc.trajectory import traj_eval
from gcs.analysis.indices import P_EXP, Q_EXP, indices, wrap
from gcs.config.trajectories import Circle, mission_items
from gcs.runs.scoring import (N_REF, SCORE_LEN, _TWO_PI, ScoreArrays, _record, link_motors,  # noqa: F401 (N_REF: the replay's)
                              new_scores, streamed_health, streamed_scores)
from sitl.config import load as load_sitl
from sitl.sensed import sense_and_pack
from sitl.simulator import I_HUS, I_K, NOISE_BLOCK, Simulator, sim_step
from sitl.truthlog import ROW_TF, dtype, fields

SETTLE_S = 5.0      # s on the ground, disarmed, before an in-process mission on sensors
Z4 = (0.0, 0.0, 0.0, 0.0)


@kernel(inline=True)
def _sample(X, I, sensing, sens, est, link, e, settle):
    """The FC's view of the simulator's present step: the state through ODOMETRY's roundings, or
    with sensors the sample's datagram packed (sitl's sense_and_pack) and parsed into the
    estimator (fc_sense; at rest, its gyro offsets learnt, until the FC arms at `settle`)."""
    s_true = (X[0], X[1], X[2], X[3], X[4], X[5], X[6], X[7], X[8], X[9], X[10], X[11])
    if not sensing:
        return s_true, hil.roundtrip_state(s_true)
    tu = I[I_K] * I[I_HUS]
    a = link.acc
    nb, nf = sense_and_pack(s_true, tu, sens.SP, sens.SX, sens.GQ, sens.SN, sens.SI, (a[0], a[1], a[2]),
                            link.buf, link.pay, 0, 1, 25)
    code, gps = unpack_sensors(link.buf[:nb], link.pay, link.v)
    est.EX[E_REST] = 1.0 if e <= settle else 0.0    # disarmed until the FC has answered sample `settle`
    return s_true, fc_sense(est.EC, est.EX, est.H, link.v, gps, est.delay, est.home)


@kernel(inline=True)
def _estimate_error(E, s, s_true):
    """The estimate's squared errors (horizontal, vertical, roll / pitch, yaw), their count and
    the largest horizontal error, gathered after the climb."""
    dx, dy, dz = s[0] - s_true[0], s[1] - s_true[1], s[2] - s_true[2]
    E[0] += dx * dx + dy * dy
    E[1] += dz * dz
    E[2] += (s[6] - s_true[6]) ** 2 + (s[7] - s_true[7]) ** 2
    yw = (s[8] - s_true[8] + math.pi) % _TWO_PI - math.pi
    E[3] += yw * yw
    E[4] += 1.0
    E[5] = max(E[5], math.sqrt(dx * dx + dy * dy))


@kernel(inline=True)
def run_loop(e0, n_ex, settle, sub, sim, rotor, sensing, sens, fc, est, tr, sc, link, rows, refs, keep, energy):
    """Exchanges e0 .. e0 + n_ex - 1 of the closed loop, as the three processes make them: the
    sample (_sample), from exchange `settle` on (armed) the FC's step (fc_step) on the mission's
    clock and its answer through the link (the mixer's commands or the thrust and torques in
    float32), then the simulator's sub steps (sim_step; rows: one truth row each, scored at every
    step against the reference there). Bundles: sim (sitl.simulator.SimArrays), sens
    (sitl.sensed.SensorArrays), fc (fc.control.FcArrays), est (fc.estimation.EstArrays), tr
    (fc.trajectory.TrajArrays), sc (gcs.runs.scoring.ScoreArrays), link (this module's
    LinkArrays). rows / refs: the truth log and reference (n x width, if keep; else the last
    exchange's). Returns the energy."""
    P, X, I, noise, R, W = sim.P, sim.X, sim.I, sim.noise, sim.R, sim.W
    G, M, C, HO, A, scratch, cmd = fc.G, fc.M, fc.C, fc.HO, fc.A, fc.scratch, fc.cmd
    S, PE, QE = sc.S, sc.PE, sc.QE
    hus = I[I_HUS]
    h_ctrl = sub * hus * 1e-6
    t0_us = settle * sub * hus
    for j in range(n_ex):
        e = e0 + j
        tu = I[I_K] * hus
        s_true, s = _sample(X, I, sensing, sens, est, link, e, settle)
        armed = e >= settle
        u = Z4
        ref = s_true                # (a placeholder until armed: no reference is flown)
        if armed:
            if e == settle:
                control_reset(G, M, s[6], s[7])
            ref = traj_eval(tr.X, tr.C, tr.off, tr.Y, (tu - t0_us) * 1e-6)
            due = fc_step(G, M, C, HO, A, scratch, cmd, s, ref, tu, h_ctrl, rotor)
            energy = energy_step(energy, HO, h_ctrl)
            if rotor:
                link_motors(cmd, sc.prev, sc.stats, due, e > settle, float(sub))
            else:
                u = hil.roundtrip_controls((HO[0], HO[1], HO[2], HO[3]))
            if sensing and (e - settle) * h_ctrl >= 10.0:
                _estimate_error(sc.E, s, s_true)
        elif rotor:
            for i in range(len(cmd)):
                cmd[i] = 0.0
        r0 = j * sub if keep else 0
        a = sim_step(P, X, I, noise, R, W, cmd, rotor, u, armed, rows, r0, sub)
        if sensing:
            link.acc[0], link.acc[1], link.acc[2] = a
        if armed:
            for k in range(sub):
                row = rows[r0 + k]
                # one step an exchange: its own reference; with sensors each step's at its time
                rk = traj_eval(tr.X, tr.C, tr.off, tr.Y, row[ROW_TF]) if sensing else ref
                _record(S, PE, QE, row, HO, rk, refs, r0 + k, keep, P)
    return energy


# run_loop compiled once per kind of vehicle: rotor and sensing constants there (and without sensors
# one step an exchange, no time on the ground), so that the compiler drops the branches a kind never
# takes (the loop itself is written once, above)
@kernel
def _loop_ideal(e0, n_ex, settle, sub, sim, sens, fc, est, tr, sc, link, rows, refs, keep, energy):
    return run_loop(e0, n_ex, 0, 1, sim, False, False, sens, fc, est, tr, sc, link, rows, refs, keep, energy)


@kernel
def _loop_rotors(e0, n_ex, settle, sub, sim, sens, fc, est, tr, sc, link, rows, refs, keep, energy):
    return run_loop(e0, n_ex, 0, 1, sim, True, False, sens, fc, est, tr, sc, link, rows, refs, keep, energy)


@kernel
def _loop_sensed(e0, n_ex, settle, sub, sim, sens, fc, est, tr, sc, link, rows, refs, keep, energy):
    return run_loop(e0, n_ex, settle, sub, sim, False, True, sens, fc, est, tr, sc, link, rows, refs, keep, energy)


@kernel
def _loop_rotors_sensed(e0, n_ex, settle, sub, sim, sens, fc, est, tr, sc, link, rows, refs, keep, energy):
    return run_loop(e0, n_ex, settle, sub, sim, True, True, sens, fc, est, tr, sc, link, rows, refs, keep, energy)


LOOPS = {(False, False): _loop_ideal, (True, False): _loop_rotors, (False, True): _loop_sensed,
         (True, True): _loop_rotors_sensed}


class LinkArrays(NamedTuple):
    """The in-process link's scratch: the sample's datagram and payload, its parsed values, the
    last interval's mean world acceleration (the next sample's accelerometer)."""
    buf: np.ndarray
    pay: np.ndarray
    v: np.ndarray
    acc: np.ndarray


def simulate(sitl_cfg, params: dict, items, duration: float, seed: int | None = None,
             keep_truth: bool = True, settle_s: float = SETTLE_S) -> dict:
    """Fly the timed-trajectory mission `items` for `duration` s (on sensors after settle_s s on
    the ground, disarmed, for the estimator); returns truth rows, energy, scores and health."""
    store = ParamStore()
    rotor = getattr(sitl_cfg, "rotor_level", False)
    if rotor:       # the FC's airframe parameters for its vehicle (as gcs experiment sets them)
        params = {**airframe.vehicle_params(sitl_cfg.vehicle.as_dict()), **params}
    for k, v in params.items():
        store.set(k, v)
    sim = Simulator(sitl_cfg, seed=seed)
    sensing = sim.sensed is not None
    if store.get("CA_ROTOR_COUNT") != sim.n_rotors:
        raise ValueError(f"the FC's airframe has CA_ROTOR_COUNT {store.get('CA_ROTOR_COUNT')}, the "
                         f"simulator's vehicle {sim.n_rotors} rotors" + (" (0: the paper's vehicle)"
                                                                          if not sim.n_rotors else ""))
    if rotor and not sensing:   # (on sensors the estimator's own checks stand in: as before)
        why = airframe.problems(store.gains())
        if why:
            raise ValueError(f"the FC would refuse to arm: airframe: {why}")
    ctrl = FlightController(store.gains())
    traj, _, _ = trajectory_from_items(items)
    A = airframe.allocation_array(store.gains()) if rotor else np.zeros(allocation.A_LEN)
    fc = FcArrays(ctrl.G, ctrl.M, ctrl.C, np.zeros(OUT_LEN), A, np.zeros(3 * allocation.MAX_ROTORS), sim.cmd)
    est = Estimation(store)
    sub = sim.sub
    h_ctrl = sub * sim.h_us * 1e-6
    settle = int(round(settle_s / h_ctrl)) if sensing else 0
    n_ex = settle + int(round(duration / h_ctrl)) + 1
    width = len(fields(sim.n_rotors))
    rows = np.zeros((n_ex * sub if keep_truth else sub, width))
    refs = np.zeros((n_ex * sub if keep_truth else 1, N_REF))
    sc = ScoreArrays(new_scores(), P_EXP, Q_EXP, np.zeros(3), np.zeros(sim.n_rotors), np.zeros(6))
    z = sim.sensed
    link = LinkArrays(z.out if sensing else np.zeros(1, np.uint8), sim.sensors.pay, np.zeros(SENSOR_OUT), np.zeros(3))
    energy = 0.0
    per = max(1, NOISE_BLOCK // sub)
    loop = LOOPS[bool(rotor), sensing]
    t0 = time.perf_counter()
    # in blocks of NOISE_BLOCK steps, each with the block of unit draws the simulator takes:
    # the same sequence, and memory that does not grow with the mission
    for e0 in range(0, n_ex, per):
        m = min(per, n_ex - e0)
        sim.refill(m * sub)
        if sensing:
            z.refill(m)
        rw, rf = (rows[e0 * sub:(e0 + m) * sub], refs[e0 * sub:(e0 + m) * sub]) if keep_truth else (rows, refs)
        energy = loop(e0, m, settle, sub, sim.arrays, sim.sensors, fc, est.arrays, traj.arrays, sc, link, rw, rf,
                      keep_truth, energy)
    wall = time.perf_counter() - t0
    n = n_ex * sub
    flown = (n_ex - settle) * h_ctrl
    res = {"steps": n, "wall_seconds": wall, "simulated_seconds": n * sim.h_us * 1e-6,
           "real_time_factor": n * sim.h_us * 1e-6 / wall, "energy": energy, "final_state": list(sim.state)}
    if sensing:
        res["settle_seconds"] = settle * h_ctrl
    res["scores"] = streamed_scores(sc.S, energy)
    E = sc.E
    c = max(E[4], 1.0)
    estimate = None if not sensing else {
        "horizontal_rms_m": math.sqrt(E[0] / c), "horizontal_max_m": float(E[5]),
        "vertical_rms_m": math.sqrt(E[1] / c), "roll_pitch_rms_rad": math.sqrt(E[2] / c),
        "yaw_rms_rad": math.sqrt(E[3] / c)}
    if estimate is not None:
        res["estimator"] = estimate
    if rotor:
        st = sc.stats
        res["rotors"] = {"saturated_fraction": st[0] / max(st[2], 1.0),
                         "command_variation_per_s": st[1] / (max(flown, 1e-9) if sensing else n * sim.h_us * 1e-6),
                         "final_speeds": [float(x) for x in sim.W]}
    res["health"] = streamed_health(sc.S, sim.h_us * 1e-6, res["rotors"]["saturated_fraction"] if rotor else None,
                                    estimate)
    if keep_truth:
        kept = rows[settle * sub:settle * sub + (n_ex - settle) * sub]
        res["truth"] = (kept.copy() if settle else kept).view(dtype(sim.n_rotors)).ravel()
        res["reference"] = refs[settle * sub:settle * sub + (n_ex - settle) * sub]
    return res


def score(res: dict, duration: float | None = None) -> dict:
    """The error indices of gcs.analysis from a kept run, sampled at every step (1 kHz):
    translation and altitude against the reference, attitude against the outer loop's command
    (what ATTITUDE_TARGET carries), and the control energy."""
    d, ref = res["truth"], res["reference"]
    t = d["t_flight"]
    sel = t <= duration + 1e-9 if duration else np.ones(len(t), bool)
    e = np.stack([d["px"] - ref[:, 0], d["py"] - ref[:, 1], d["pz"] - ref[:, 2]], axis=1)[sel]
    ea = np.stack([d["phi"] - ref[:, 3], d["theta"] - ref[:, 4], wrap(d["psi"] - ref[:, 5])], axis=1)[sel]
    return {"translation": indices(t[sel], e), "altitude": indices(t[sel], e[:, 2]),
            "attitude": indices(t[sel], ea), "energy": res["energy"]}


def warm() -> float:
    """Compile (or load from the cache) every kernel: those the processes use and this loop.
    Returns the seconds it took (about 15 s after an install or a change, 1-2 s after)."""
    t = time.perf_counter()
    import fc.node  # noqa: F401  (the FC's exchange kernel and the HIL codec's, on import: its point)
    cfg = load_sitl(None)            # the built-in vehicle: configs/sitl.yaml's (tested equal)
    simulate(cfg, {}, mission_items(Circle(), 1.0, 0.1, 10, 1), 0.01)
    return time.perf_counter() - t


if __name__ == "__main__":
    warm()
    print(f"compiled kernels ready ({time.process_time():.1f} s of CPU with the imports; about 15 s "
          "when they are compiled, after an install or a change)")
