"""The in-process runners' scoring, streamed as they fly: the error indices of every declared
index (gcs.analysis.indices) by the trapezoid rule, one step at a time, and the reference rows a
kept run records (gcs.runs.inprocess: run_loop)."""
from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from fc.common import hil
from fc.control import OUT_CMD_ATT, OUT_REF_ATT, OUT_REF_ATT_RATE, OUT_SIGMA
from fc.common.jit import kernel
from gcs.analysis.flags import AIRBORNE, ATTITUDE_RUNAWAY, SUBS, TUMBLE, YAW_RUNAWAY
from gcs.analysis.indices import INDEX_NAMES, INDICES
from sitl.simulator import P_VP
from sitl.truthlog import ROW_DELTA, ROW_LANDED, ROW_S, ROW_TF, ROW_U

N_REF = 16          # per step: reference x, y, z, the attitude command phi_c, theta_c, r_psi, the
                    # sliding variables of z, phi, theta, psi (NaN for laws without one), and the
                    # attitude reference the laws track, r and r' of phi, theta, psi (command-filtered)


# the streamed scores (S of gcs.runs.inprocess.run_loop): [0] samples so far, [1] the last t, [2:5] the last |e| and
# [5:8] the last |e|^2 of attitude, altitude, translation, then [8 + K g + i] the declared index i
# (gcs.analysis.indices.INDICES, K of them) of group g: the trapezoid rule of
# gcs.analysis.indices.indices, one step at a time, for t^q |e|^p with the exponents PE, QE
K_INDICES = len(INDICES)
# then the run's health (gcs.analysis.flags), from H = HEALTH_AT on: [H] the largest tilt, [H+1] when
# the vehicle was lost (-1: never), [H+2] the largest roll / pitch error after the climb, [H+3] when
# it first passed ATTITUDE_RUNAWAY (-1), [H+4] / [H+5] the same of the yaw error, [H+6] the largest
# |psi|, [H+7+i] the largest |sigma_i| after the climb, [H+11+i] its time, [H+15+i] the last |sigma_i|,
# [H+19] rows with a gust force, [H+20] rows with the ideal vehicle's input at a limit
HEALTH_AT = 8 + 3 * K_INDICES
H_LEN = 21
SCORE_LEN = HEALTH_AT + H_LEN
_TWO_PI = 2.0 * math.pi


class ScoreArrays(NamedTuple):
    """What the in-process loop streams, bundled: the scores and health S (SCORE_LEN), the
    indices' exponents PE, QE, the mixer's counts (saturated steps, total variation, steps) and
    its last commands, the estimate's errors (gcs.runs.inprocess: _estimate_error)."""
    S: np.ndarray
    PE: np.ndarray
    QE: np.ndarray
    stats: np.ndarray
    prev: np.ndarray
    E: np.ndarray


def new_scores():
    """The streamed scores and health before the first step (the health's times at -1: not yet)."""
    S = np.zeros(SCORE_LEN)
    for i in (1, 3, 5):
        S[HEALTH_AT + i] = -1.0
    return S


@kernel(inline=True)
def _f(pe, qe, t, n1, n2):
    """t^q |e|^p as gcs.analysis.indices.integrand computes it (the same operations)."""
    w = n2 if pe == 2.0 else (n1 if pe == 1.0 else n1 ** pe)
    return w if qe == 0.0 else (t * w if qe == 1.0 else t ** qe * w)


@kernel
def _trap(S, o, PE, QE, t0, t1, a0, a1, b0, b1):
    dt = t1 - t0
    for i in range(len(PE)):
        S[o + i] += 0.5 * (_f(PE[i], QE[i], t1, a1, b1) + _f(PE[i], QE[i], t0, a0, b0)) * dt


@kernel
def score_step(S, PE, QE, t, ea0, ea1, ea2, ex, ey, ez):
    """One sample of the error indices, streamed: attitude (ea0..2), altitude (ez), translation."""
    ea2 = (ea2 + math.pi) % _TWO_PI - math.pi
    n2a = ea0 * ea0 + ea1 * ea1 + ea2 * ea2
    n2z = ez * ez
    n2t = ex * ex + ey * ey + ez * ez
    n1a, n1z, n1t = math.sqrt(n2a), math.sqrt(n2z), math.sqrt(n2t)
    if S[0] > 0:
        t0 = S[1]
        k = len(PE)
        _trap(S, 8, PE, QE, t0, t, S[2], n1a, S[5], n2a)
        _trap(S, 8 + k, PE, QE, t0, t, S[3], n1z, S[6], n2z)
        _trap(S, 8 + 2 * k, PE, QE, t0, t, S[4], n1t, S[7], n2t)
    S[0] += 1.0
    S[1] = t
    S[2], S[3], S[4] = n1a, n1z, n1t
    S[5], S[6], S[7] = n2a, n2z, n2t


@kernel
def health_step(S, P, row, o, ea0, ea1, ea2):
    """One row of the run's health (gcs.analysis.flags.health computes the same from a kept log);
    ea0..2 the attitude errors the indices score, P the simulator's constants (its input limits)."""
    H = HEALTH_AT
    t = row[ROW_TF]
    phi, theta, psi = row[ROW_S + 6], row[ROW_S + 7], row[ROW_S + 8]
    tilt = max(abs(phi), abs(theta))
    S[H] = max(S[H], tilt)
    if S[H + 1] < 0.0 and (tilt > TUMBLE or (row[ROW_LANDED] > 0.0 and t > AIRBORNE)):
        S[H + 1] = t
    S[H + 6] = max(S[H + 6], abs(psi))
    if t >= AIRBORNE:
        rp = math.hypot(ea0, ea1)
        if rp > S[H + 2]:
            S[H + 2] = rp
        if S[H + 3] < 0.0 and rp > ATTITUDE_RUNAWAY:
            S[H + 3] = t
        yw = abs((ea2 + math.pi) % _TWO_PI - math.pi)
        if yw > S[H + 4]:
            S[H + 4] = yw
        if S[H + 5] < 0.0 and yw > YAW_RUNAWAY:
            S[H + 5] = t
        for i in range(4):
            sg = abs(o[OUT_SIGMA + i])
            if sg > S[H + 7 + i]:
                S[H + 7 + i] = sg
                S[H + 11 + i] = t
    for i in range(4):
        S[H + 15 + i] = abs(o[OUT_SIGMA + i])
    if row[ROW_DELTA] != 0.0 or row[ROW_DELTA + 1] != 0.0 or row[ROW_DELTA + 2] != 0.0:
        S[H + 19] += 1.0
    uz, tq = row[ROW_U], P[P_VP + 7]
    if (uz <= P[P_VP + 5] or uz >= P[P_VP + 6] or abs(row[ROW_U + 1]) >= tq or abs(row[ROW_U + 2]) >= tq
            or abs(row[ROW_U + 3]) >= tq):
        S[H + 20] += 1.0


@kernel(inline=True)
def _record(S, PE, QE, row, o, ref, refs, j, keep, P):
    """After a step: its error indices and health streamed (score_step, health_step), and if keep
    its reference row."""
    ea0, ea1, ea2 = row[ROW_S + 6] - o[OUT_CMD_ATT], row[ROW_S + 7] - o[OUT_CMD_ATT + 1], row[ROW_S + 8] - o[OUT_REF_ATT + 2]
    score_step(S, PE, QE, row[ROW_TF], ea0, ea1, ea2, row[ROW_S] - ref[0], row[ROW_S + 1] - ref[1],
               row[ROW_S + 2] - ref[2])
    health_step(S, P, row, o, ea0, ea1, ea2)
    if keep:
        rf = refs[j]
        rf[0], rf[1], rf[2] = ref[0], ref[1], ref[2]
        rf[3], rf[4], rf[5] = o[OUT_CMD_ATT], o[OUT_CMD_ATT + 1], o[OUT_REF_ATT + 2]
        rf[6], rf[7], rf[8], rf[9] = (o[OUT_SIGMA], o[OUT_SIGMA + 1], o[OUT_SIGMA + 2],
                                      o[OUT_SIGMA + 3])
        for i in range(3):
            rf[10 + i] = o[OUT_REF_ATT + i]
            rf[13 + i] = o[OUT_REF_ATT_RATE + i]


def streamed_health(S, h: float, saturated_share=None, estimate=None) -> dict:
    """The health health_step streamed, in gcs.analysis.flags.health's layout (h: the row's step;
    saturated_share: a rotor-level vehicle's from its mixer, else the ideal vehicle's rows)."""
    H = HEALTH_AT
    t = lambda v: None if v < 0.0 else float(v)      # noqa: E731
    rows = int(S[0])
    out = {"rows": rows, "max_tilt_rad": float(S[H]), "lost_at_s": t(S[H + 1]),
           "roll_pitch_error_max_rad": float(S[H + 2]), "roll_pitch_runaway_at_s": t(S[H + 3]),
           "yaw_error_max_rad": float(S[H + 4]), "yaw_runaway_at_s": t(S[H + 5]),
           "psi_max_abs_rad": float(S[H + 6]), "gust_seconds": float(S[H + 19]) * h,
           "saturated_share": (float(saturated_share) if saturated_share is not None
                               else float(S[H + 20]) / max(rows, 1)), "sliding": {}}
    for i, sub in enumerate(SUBS):
        if math.isfinite(S[H + 15 + i]):        # NaN: this subsystem's law has no sliding variable
            out["sliding"][sub] = {"max_after_climb": float(S[H + 7 + i]),
                                   "at_s": float(S[H + 11 + i]) if S[H + 7 + i] > 0 else None,
                                   "final": float(S[H + 15 + i])}
    if estimate is not None:
        out["estimate"] = dict(estimate)
    return out


def streamed_scores(S, energy) -> dict:
    """The indices run_loop streamed, in score()'s layout."""
    out = {}
    for g, grp in enumerate(("attitude", "altitude", "translation")):
        out[grp] = {k: float(S[8 + K_INDICES * g + i]) for i, k in enumerate(INDEX_NAMES)}
    out["energy"] = float(energy)
    return out


@kernel(inline=True)
def link_motors(cmd, prev, stats, due, counting, weight):
    """A rotor-level vehicle's motor commands as HIL_ACTUATOR_CONTROLS carries them (rounded to
    float32 in place when the mixer made them: due), counted into stats: steps with a command at
    0 or 1 (saturated) and steps, weight each (the steps the commands are held for), and the
    commands' total variation (from the second on: counting); gcs.analysis.rotors computes the
    same from a truth log. Between the control clock's ticks they are held: they do not vary."""
    sat = False
    for i in range(len(cmd)):
        c = cmd[i]
        if due:
            c = hil._f32(c)
            cmd[i] = c
            if counting:
                stats[1] += abs(c - prev[i])
            prev[i] = c
        if c <= 0.0 or c >= 1.0:
            sat = True
    if sat:
        stats[0] += weight
    stats[2] += weight
