"""One process, no transport: the same physics and control kernels as sitl + fc, in one loop.

Each step does what the lockstep HIL exchange does, minus the sockets and the codec: the state
goes through the ODOMETRY conversions and float32 rounding (fc.common.hil.roundtrip_state), the FC's
control_step runs on it at the mission time the FC would compute, and the input goes back
through the HIL_ACTUATOR_CONTROLS rounding (fc.common.hil.roundtrip_controls) into the simulator's own
step (sitl.simulator.sim_apply, on the simulator's arrays), with the wind model's draws taken from the same
generator in the same order. The
simulator is armed on the first step, which is when the mission starts in `gcs experiment`
(MISSION mode, then arm). So a run here reproduces the three-process run's truth log bit for bit
(tests/test_e2e.py), and it is the loop `run_kernel` that numba compiles around the very
kernels the processes call one by one.

`simulate` runs one mission, its error indices (every declared one, gcs.analysis.indices)
streamed as it flies (`score_step`; `score` gives the same from a kept truth log);
gcs.runs.campaign runs many on Dask.
"""
from __future__ import annotations

import time

import numpy as np

from fc.common import hil
from fc.control import OUT_LEN, FlightController, control_due, control_reset, control_step, energy_step
from fc.common.jit import kernel
from fc.mission_encoding import trajectory_from_items
from fc.param_table import ParamStore
from fc.trajectory import traj_eval
from gcs.analysis.indices import P_EXP, Q_EXP, indices, wrap
from gcs.config.trajectories import Circle, mission_items
from sitl.config import load as load_sitl
from fc import airframe, allocation
from gcs.runs.inprocess_sensed import SETTLE_S, simulate_sensed
from gcs.runs.scoring import (N_REF, SCORE_LEN, _held, _record, held_counted, mix_counted,  # noqa: F401 (N_REF: the replay's)
                              new_scores, streamed_health, streamed_scores)
from sitl.simulator import NOISE_BLOCK, Simulator, sim_apply, sim_apply_rotors
from sitl.truthlog import dtype, fields


@kernel
def run_kernel(k0, n, h_us, P, X, I, noise, energy, G, M, C, HO, TX, TC, off, TY, rows, refs, keep, S, PE, QE):
    """Steps k0 .. k0 + n - 1 of the simulator (P, X, I: sitl.simulator.Simulator's arrays; noise:
    their n unit draws) under the FC's control on its control clock C (fc.control.control_due;
    HO: the law's last outputs, held between the clock's ticks); fills rows (n x 26, the truth
    log) and refs (n x N_REF) if keep, else writes every row into rows[0]; streams the error
    indices and the run's health into S (SCORE_LEN, gcs/runs/scoring.py; PE, QE the indices'
    exponents) either way.
    Returns the energy."""
    h = h_us * 1e-6
    for j in range(n):
        k = k0 + j
        tu = k * h_us
        sr = hil.roundtrip_state((X[0], X[1], X[2], X[3], X[4], X[5], X[6], X[7], X[8], X[9],
                                  X[10], X[11]))
        if k == 0:
            control_reset(G, M, sr[6], sr[7])
        ref = traj_eval(TX, TC, off, TY, tu * 1e-6)
        due, hc = control_due(C, tu, h)
        if due:
            _held(HO, control_step(G, M, sr, ref, hc))
        energy = energy_step(energy, HO, h)
        u = hil.roundtrip_controls((HO[0], HO[1], HO[2], HO[3]))
        # the simulator's step, armed from step 0
        row = rows[j] if keep else rows[0]
        sim_apply(P, X, I, noise, u, True, row)
        _record(S, PE, QE, row, HO, ref, refs, j, keep, P)
    return energy


@kernel
def run_kernel_rotors(k0, n, h_us, P, X, I, noise, R, W, A, energy, G, M, C, HO, TX, TC, off, TY, rows, refs,
                      keep, S, PE, QE, scratch, cmd, prev, stats):
    """run_kernel for a rotor-level vehicle: each step the law's (u_z, tau) goes through the FC's
    mixer (fc/allocation.py: mix, A from the FC's airframe parameters) to normalised motor
    commands, float32 as HIL_ACTUATOR_CONTROLS carries them, into sim_apply_rotors (held between
    the control clock's ticks, as the FC holds them). stats gathers the steps with a motor
    command at 0 or 1 (saturated), the commands' total variation and the steps
    (gcs.analysis.rotors computes the same from a truth log)."""
    h = h_us * 1e-6
    for j in range(n):
        k = k0 + j
        tu = k * h_us
        sr = hil.roundtrip_state((X[0], X[1], X[2], X[3], X[4], X[5], X[6], X[7], X[8], X[9],
                                  X[10], X[11]))
        if k == 0:
            control_reset(G, M, sr[6], sr[7])
        ref = traj_eval(TX, TC, off, TY, tu * 1e-6)
        due, hc = control_due(C, tu, h)
        if due:
            _held(HO, control_step(G, M, sr, ref, hc))
            mix_counted(A, sr, HO, scratch, cmd, prev, stats, k > 0, 1.0)
        else:
            held_counted(cmd, stats, 1.0)
        energy = energy_step(energy, HO, h)
        row = rows[j] if keep else rows[0]
        sim_apply_rotors(P, X, I, noise, R, W, cmd, True, row)
        _record(S, PE, QE, row, HO, ref, refs, j, keep, P)
    return energy


def simulate(sitl_cfg, params: dict, items, duration: float, seed: int | None = None,
             keep_truth: bool = True) -> dict:
    """Fly the timed-trajectory mission `items` for `duration` s; returns truth rows and energy."""
    store = ParamStore()
    rotor_level = getattr(sitl_cfg, "rotor_level", False)
    if rotor_level:       # the FC's airframe parameters for its vehicle (as gcs experiment sets them)
        params = {**airframe.vehicle_params(sitl_cfg.vehicle.as_dict()), **params}
    for k, v in params.items():
        store.set(k, v)
    if getattr(sitl_cfg, "sensors", None) is not None:     # gcs/runs/inprocess_sensed.py
        return simulate_sensed(sitl_cfg, store, items, duration, seed, keep_truth, SETTLE_S)
    ctrl = FlightController(store.gains())
    traj, _, _ = trajectory_from_items(items)
    n = int(round(duration / sitl_cfg.step)) + 1
    sim = Simulator(sitl_cfg, seed=seed)
    h_us = sim.h_us
    rows = np.zeros((n if keep_truth else 1, len(fields(sim.n_rotors))))
    refs = np.zeros((n if keep_truth else 1, N_REF))
    energy = 0.0
    S = new_scores()
    HO = np.zeros(OUT_LEN)
    if store.get("CA_ROTOR_COUNT") != sim.n_rotors:
        raise ValueError(f"the FC's airframe has CA_ROTOR_COUNT {store.get('CA_ROTOR_COUNT')}, the "
                         f"simulator's vehicle {sim.n_rotors} rotors" + (" (0: the paper's vehicle)"
                                                                          if not sim.n_rotors else ""))
    if rotor_level:       # the FC's mixer, from its airframe parameters (fc/airframe.py)
        why = airframe.problems(store.gains())
        if why:
            raise ValueError(f"the FC would refuse to arm: airframe: {why}")
        A = airframe.allocation_array(store.gains())
        nr = sim.n_rotors
        scratch, cmd, prev, stats = np.zeros(3 * allocation.MAX_ROTORS), np.zeros(nr), np.zeros(nr), np.zeros(3)
    t0 = time.perf_counter()
    # in blocks of NOISE_BLOCK steps, each with the block of unit draws the simulator takes:
    # the same sequence, and memory that does not grow with the mission
    for k0 in range(0, n, NOISE_BLOCK):
        m = min(NOISE_BLOCK, n - k0)
        sim.refill()
        rw, rf = (rows[k0:k0 + m], refs[k0:k0 + m]) if keep_truth else (rows, refs)
        if rotor_level:
            energy = run_kernel_rotors(k0, m, h_us, sim.P, sim.X, sim.I, sim.noise, sim.R, sim.W, A,
                                       energy, ctrl.G, ctrl.M, ctrl.C, HO, traj.X, traj.C, traj.off, traj.Y, rw, rf,
                                       keep_truth, S, P_EXP, Q_EXP, scratch, cmd, prev, stats)
        else:
            energy = run_kernel(k0, m, h_us, sim.P, sim.X, sim.I, sim.noise, energy, ctrl.G, ctrl.M, ctrl.C, HO,
                                traj.X, traj.C, traj.off, traj.Y, rw, rf, keep_truth, S, P_EXP, Q_EXP)
    s = sim.state
    wall = time.perf_counter() - t0
    res = {"steps": n, "wall_seconds": wall, "simulated_seconds": n * h_us * 1e-6,
           "real_time_factor": n * h_us * 1e-6 / wall, "energy": energy, "final_state": list(s)}
    res["scores"] = streamed_scores(S, energy)
    if rotor_level:
        res["rotors"] = {"saturated_fraction": stats[0] / max(stats[2], 1.0),
                         "command_variation_per_s": stats[1] / (n * h_us * 1e-6),
                         "final_speeds": [float(x) for x in sim.W]}
    res["health"] = streamed_health(S, h_us * 1e-6, res["rotors"]["saturated_fraction"] if rotor_level else None)
    if keep_truth:
        res["truth"] = rows.view(dtype(sim.n_rotors)).ravel()
        res["reference"] = refs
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
