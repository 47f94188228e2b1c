"""The in-process runners' scoring, streamed as they fly: the error indices of every declared
index (gcs.analysis.indices) by the trapezoid rule, one step at a time, and the reference rows a
kept run records (gcs.runs.inprocess, gcs.runs.inprocess_sensed)."""
from __future__ import annotations

import math

from fc import allocation
from fc.common import hil
from fc.control import OUT_CMD_ATT, OUT_REF_ATT, OUT_REF_ATT_RATE, OUT_SIGMA
from fc.common.jit import kernel
from gcs.analysis.indices import INDEX_NAMES, INDICES
from sitl.truthlog import ROW_S, ROW_TF

N_REF = 16          # per step: reference x, y, z, the attitude command phi_c, theta_c, r_psi, the
                    # sliding variables of z, phi, theta, psi (NaN for laws without one), and the
                    # attitude reference the laws track, r and r' of phi, theta, psi (command-filtered)


# the streamed scores (S of run_kernel): [0] samples so far, [1] the last t, [2:5] the last |e| and
# [5:8] the last |e|^2 of attitude, altitude, translation, then [8 + K g + i] the declared index i
# (gcs.analysis.indices.INDICES, K of them) of group g: the trapezoid rule of
# gcs.analysis.indices.indices, one step at a time, for t^q |e|^p with the exponents PE, QE
K_INDICES = len(INDICES)
SCORE_LEN = 8 + 3 * K_INDICES
_TWO_PI = 2.0 * math.pi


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


@kernel(inline=True)
def _record(S, PE, QE, row, o, ref, refs, j, keep):
    """After a step: its error indices streamed (score_step), and if keep its reference row."""
    score_step(S, PE, QE, row[ROW_TF], row[ROW_S + 6] - o[OUT_CMD_ATT], row[ROW_S + 7] - o[OUT_CMD_ATT + 1],
               row[ROW_S + 8] - o[OUT_REF_ATT + 2], row[ROW_S] - ref[0], row[ROW_S + 1] - ref[1],
               row[ROW_S + 2] - ref[2])
    if keep:
        rf = refs[j]
        rf[0], rf[1], rf[2] = ref[0], ref[1], ref[2]
        rf[3], rf[4], rf[5] = o[OUT_CMD_ATT], o[OUT_CMD_ATT + 1], o[OUT_REF_ATT + 2]
        rf[6], rf[7], rf[8], rf[9] = (o[OUT_SIGMA], o[OUT_SIGMA + 1], o[OUT_SIGMA + 2],
                                      o[OUT_SIGMA + 3])
        for i in range(3):
            rf[10 + i] = o[OUT_REF_ATT + i]
            rf[13 + i] = o[OUT_REF_ATT_RATE + i]


def streamed_scores(S, energy) -> dict:
    """The indices run_kernel streamed, in score()'s layout."""
    out = {}
    for g, grp in enumerate(("attitude", "altitude", "translation")):
        out[grp] = {k: float(S[8 + K_INDICES * g + i]) for i, k in enumerate(INDEX_NAMES)}
    out["energy"] = float(energy)
    return out


@kernel(inline=True)
def _held(HO, o):
    """The law's outputs o of a step that ran, kept in HO for the steps that hold them."""
    for i in range(len(HO)):
        HO[i] = o[i]


@kernel(inline=True)
def held_counted(cmd, stats, weight):
    """mix_counted's count for a step that holds the last commands (they do not vary)."""
    for i in range(len(cmd)):
        if cmd[i] <= 0.0 or cmd[i] >= 1.0:
            stats[0] += weight
            break
    stats[2] += weight


@kernel(inline=True)
def mix_counted(A, s, o, scratch, cmd, prev, stats, counting, weight):
    """The FC's mixer on the law's outputs o at state s, the commands rounded to float32 as
    HIL_ACTUATOR_CONTROLS carries them, and counted into stats: steps with a command at 0 or 1
    (saturated) and steps, weight each (the steps the commands are held for), and the commands'
    total variation (from the second on: counting); gcs.analysis.rotors computes the same from a
    truth log."""
    allocation.mix(A, (s[6], s[7], s[8], s[9], s[10], s[11]), (o[0], o[1], o[2], o[3]), scratch, cmd)
    sat = False
    for i in range(len(cmd)):
        c = hil._f32(cmd[i])
        cmd[i] = c
        if c <= 0.0 or c >= 1.0:
            sat = True
        if counting:
            stats[1] += abs(c - prev[i])
        prev[i] = c
    if sat:
        stats[0] += weight
    stats[2] += weight
