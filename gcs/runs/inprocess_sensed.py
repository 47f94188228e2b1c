"""The in-process runner for a simulator with sensors (gcs.runs.inprocess.simulate sends such
runs here): the same kernels as sitl (sense_and_pack: the sample's datagram) and fcu (its parse,
fc_sense, control_step on the estimate, the mixer), one loop, no transport. The FC's estimator
first has SETTLE_S s on the ground, disarmed, as in three processes (gcs experiment starts the
simulator with --hold-at SETTLE_S: its clock waits there for the FC to arm), so a run here is the
three-process run bit for bit (tests/test_sensors_e2e.py)."""
from __future__ import annotations

import math
import time

import numpy as np

from fc import airframe, allocation
from fc.common import hil
from fc.common.jit import kernel
from fc.common.sensorcodec import SENSOR_OUT, unpack_sensors
from fc.control import OUT_LEN, FlightController, control_due, control_reset, control_step, energy_step
from fc.estimation import Estimation, fc_sense
from fc.estimator import E_REST
from fc.mission_encoding import trajectory_from_items
from fc.trajectory import traj_eval
from gcs.analysis.indices import P_EXP, Q_EXP
from gcs.runs.scoring import (N_REF, _TWO_PI, _held, _record, held_counted, mix_counted, new_scores, streamed_health,
                              streamed_scores)
from sitl.sensed import sense_and_pack
from sitl.simulator import I_HUS, I_K, NOISE_BLOCK, Simulator, sim_apply, sim_apply_rotors
from sitl.truthlog import ROW_TF, dtype, fields

SETTLE_S = 5.0      # s on the ground, disarmed, before an in-process mission on sensors

@kernel
def run_kernel_sensed(e0, n_ex, settle, sub, P, X, I, noise, R, W, rotor, SP, SX, GQ, SN, SI, EC, EX, H, delay,
                      home, A, energy, G, M, C, HO, TX, TC, off, TY, rows, refs, keep, S, PE, QE, scratch, cmd, prev,
                      stats, buf, pay, v, acc_w, est):
    """Exchanges e0 .. e0 + n_ex - 1 of a simulator with sensors under the FC's control, as the
    three processes make them: the sample's datagram packed and parsed (the same float32 and
    integer roundings), the estimator (fc_sense), then, from exchange `settle` on (armed: the
    estimator has had settle exchanges on the ground), control_step on the estimate on the
    control clock C (HO: the law's last outputs, held between its ticks), the mixer or the
    thrust and torques, held over sub steps (rows: one truth row each, scored at every
    step against the reference there). acc_w: the last interval's mean acceleration (in place);
    est gathers the estimate's squared errors (position, attitude) and their count after the
    climb. Returns the energy."""
    hus = I[I_HUS]
    h_ctrl = sub * hus * 1e-6
    nr = len(cmd)
    z4 = (0.0, 0.0, 0.0, 0.0)
    for j in range(n_ex):
        e = e0 + j
        tu = I[I_K] * hus
        s_true = (X[0], X[1], X[2], X[3], X[4], X[5], X[6], X[7], X[8], X[9], X[10], X[11])
        nb, nf = sense_and_pack(s_true, tu, SP, SX, GQ, SN, SI, (acc_w[0], acc_w[1], acc_w[2]), buf, pay, 0, 1, 25)
        code, gps = unpack_sensors(buf[:nb], pay, v)
        EX[E_REST] = 1.0 if e <= settle else 0.0    # disarmed until the FC has answered sample `settle`
        s = fc_sense(EC, EX, H, v, gps, delay, home)
        armed = e >= settle
        u = z4
        ref = traj_eval(TX, TC, off, TY, 0.0)
        if armed:
            if e == settle:
                control_reset(G, M, s[6], s[7])
            ref = traj_eval(TX, TC, off, TY, (e - settle) * h_ctrl)
            due, hc = control_due(C, tu, h_ctrl)
            if due:
                _held(HO, control_step(G, M, s, ref, hc))
            energy = energy_step(energy, HO, h_ctrl)
            if rotor:
                if due:
                    mix_counted(A, s, HO, scratch, cmd, prev, stats, e > settle, float(sub))
                else:
                    held_counted(cmd, stats, float(sub))
            else:
                u = hil.roundtrip_controls((HO[0], HO[1], HO[2], HO[3]))
            t_m = (e - settle) * h_ctrl
            if t_m >= 10.0:         # the estimate's error after the climb
                dx, dy, dz = s[0] - s_true[0], s[1] - s_true[1], s[2] - s_true[2]
                est[0] += dx * dx + dy * dy
                est[1] += dz * dz
                est[2] += (s[6] - s_true[6]) ** 2 + (s[7] - s_true[7]) ** 2
                yw = (s[8] - s_true[8] + math.pi) % _TWO_PI - math.pi
                est[3] += yw * yw
                est[4] += 1.0
                est[5] = max(est[5], math.sqrt(dx * dx + dy * dy))
        elif rotor:
            for i in range(nr):
                cmd[i] = 0.0
        v0, v1, v2 = X[3], X[4], X[5]
        for k in range(sub):
            row = rows[(j * sub + k) if keep else 0]
            if rotor:
                sim_apply_rotors(P, X, I, noise, R, W, cmd, armed, row)
            else:
                sim_apply(P, X, I, noise, u, armed, row)
            if armed:
                rk = traj_eval(TX, TC, off, TY, row[ROW_TF])
                _record(S, PE, QE, row, HO, rk, refs, j * sub + k, keep, P)
        T = sub * hus * 1e-6
        acc_w[0], acc_w[1], acc_w[2] = (X[3] - v0) / T, (X[4] - v1) / T, (X[5] - v2) / T
    return energy


def simulate_sensed(sitl_cfg, store, items, duration: float, seed, keep_truth: bool, settle_s: float):
    """simulate() for a simulator with sensors (run_kernel_sensed): settle_s s on the ground,
    disarmed, for the estimator to converge, then the mission, armed."""
    ctrl = FlightController(store.gains())
    traj, _, _ = trajectory_from_items(items)
    sim = Simulator(sitl_cfg, seed=seed)
    sub = sim.sub
    h_ctrl = sub * sim.h_us * 1e-6
    settle = int(round(settle_s / h_ctrl))
    n_ex = settle + int(round(duration / h_ctrl)) + 1
    nrows = (n_ex - settle) * sub if keep_truth else 1
    width = len(fields(sim.n_rotors))
    rows_all = np.zeros((n_ex * sub if keep_truth else 1, width))
    refs = np.zeros((n_ex * sub if keep_truth else 1, N_REF))
    est = Estimation(store)
    rotor = sim.rotor_level
    A = airframe.allocation_array(store.gains()) if rotor else np.zeros(allocation.A_LEN)
    nr = sim.n_rotors
    scratch, cmd, prev, stats = np.zeros(3 * allocation.MAX_ROTORS), np.zeros(nr), np.zeros(nr), np.zeros(3)
    z = sim.sensed
    S = new_scores()
    v = np.zeros(SENSOR_OUT)
    acc_w = np.zeros(3)
    E = np.zeros(6)
    energy = 0.0
    HO = np.zeros(OUT_LEN)
    per = max(1, NOISE_BLOCK // sub)
    t0 = time.perf_counter()
    for e0 in range(0, n_ex, per):
        m = min(per, n_ex - e0)
        sim.refill(m * sub)
        z.refill(m)
        rw, rf = (rows_all[e0 * sub:(e0 + m) * sub], refs[e0 * sub:(e0 + m) * sub]) if keep_truth else (rows_all, refs)
        energy = run_kernel_sensed(e0, m, settle, sub, sim.P, sim.X, sim.I, sim.noise, sim.R, sim.W, rotor, z.SP, z.SX,
                                   z.GQ, z.SN, z.SI, est.EC, est.EX, est.H, est.delay, est.home, A, energy, ctrl.G,
                                   ctrl.M, ctrl.C, HO, traj.X, traj.C, traj.off, traj.Y, rw, rf, keep_truth, S, P_EXP, Q_EXP,
                                   scratch, cmd, prev, stats, z.out, z.pay, v, acc_w, E)
    wall = time.perf_counter() - t0
    n = n_ex * sub
    sim_s = (n_ex - settle) * h_ctrl
    res = {"steps": n, "wall_seconds": wall, "simulated_seconds": n * sim.h_us * 1e-6,
           "real_time_factor": n * sim.h_us * 1e-6 / wall, "energy": energy, "final_state": list(sim.state),
           "settle_seconds": settle * h_ctrl, "scores": streamed_scores(S, energy)}
    c = max(E[4], 1.0)
    res["estimator"] = {"horizontal_rms_m": math.sqrt(E[0] / c), "horizontal_max_m": float(E[5]),
                        "vertical_rms_m": math.sqrt(E[1] / c), "roll_pitch_rms_rad": math.sqrt(E[2] / c),
                        "yaw_rms_rad": math.sqrt(E[3] / c)}
    if rotor:
        res["rotors"] = {"saturated_fraction": stats[0] / max(stats[2], 1.0),
                         "command_variation_per_s": stats[1] / max(sim_s, 1e-9),
                         "final_speeds": [float(x) for x in sim.W]}
    res["health"] = streamed_health(S, sim.h_us * 1e-6, res["rotors"]["saturated_fraction"] if rotor else None,
                                    res["estimator"])
    if keep_truth:
        kept = rows_all[settle * sub:settle * sub + nrows]
        res["truth"] = kept.copy().view(dtype(sim.n_rotors)).ravel()
        res["reference"] = refs[settle * sub:settle * sub + nrows]
    return res
