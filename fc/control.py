"""The paper's Figure 2 in one function, `control_step`: pure, state + reference + gains in,
command out, no I/O. The subsystem laws are plug-ins (fc/laws/); this is what they share:
  1. altitude: u_zz from the z subsystem's law, pre-control u_z = M (g + u_zz) / (cos th cos ph)
  2. outer x/y loop: desired accelerations a = r'' - k1 e - k2 e', inverted exactly through (11)
     and (16) into the attitude commands r_theta, r_phi (with the continuous part of u_zz)
  3. attitude reference filter: a second-order command filter gives r, r', r'' for phi, theta
     (the paper does not say how r' and r'' are obtained); psi's reference comes from the mission
  4. attitude subsystems phi, theta, psi: the controller's law for each, u = v / q = v J
     (or the torque itself for a law whose output is physical, as the H-infinity law's).

Every subsystem is the normalised double integrator (21)-(22): e'' = q u + zeta with q = 1 for z
and q = 1 / J for the angles. Table 2's gains are for the normalised input v = q u.

The controller's constants are one float64 vector G (pack_gains, once per gain set) and its
memory one vector M (changed in place by control_step): the header below, then one block per
subsystem z, phi, theta, psi of the layout fc.laws gives (kind, physical, the law's gains;
the law's memory), then the attitude filters' state.
"""
from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from . import allocation, laws
from .common.jit import kernel
from .laws import B_GAINS, B_KIND, B_PHYSICAL, G_BLOCK, M_BLOCK, law_step
from .param_decl import SUBSYSTEMS, input_gain

NAMES = laws.NAMES
# G: header
G_CTRL, G_MASS, G_G, G_J, G_KX, G_KY, G_W2, G_C2, G_TMAX, G_SUB = 0, 1, 2, 3, 6, 8, 10, 11, 12, 16
G_LEN = G_SUB + 4 * G_BLOCK
# M: the four law blocks, then r_phi, r_phi', r_theta, r_theta'
M_FILT = 4 * M_BLOCK
M_LEN = M_FILT + 4
TWO_PI = 2.0 * math.pi
CC_MIN = 1e-3               # |cos(theta) cos(phi)| the altitude pre-control divides by, at least
U_MAX = 1e30                # |u| a command is limited to (N, N m)
# the outputs of control_step, in order
OUT_U, OUT_REF_ATT, OUT_REF_ATT_RATE, OUT_CMD_ATT, OUT_SIGMA, OUT_UZZ, OUT_ERR, OUT_AUX, OUT_LEN = \
    0, 4, 7, 10, 12, 16, 17, 20, 24
# the control clock C (FC_CTRL_RATE on the simulation clock): the next tick and the last step's
# time (us; -1: no step yet), the period (us), the last step's u (held between ticks)
C_NEXT, C_LAST, C_PERIOD, C_U, C_LEN = 0, 1, 2, 3, 7
EARLY = 0.125               # of a period: a sample this much before a tick is on time
H_MAX = 0.1                 # s: the longest step the law is given (the FC's MAX_STEP_US)


@kernel(inline=True)
def control_due(C, tu, h_prev):
    """The control clock at the sample of time tu (us): whether the law runs on it, and its step
    h (the time since its last run, at most H_MAX; h_prev on the first). The law runs on the
    first sample at or after each tick (ticks every C_PERIOD us from its first run, so the mean
    rate is the clock's whatever the sample rate; a sample up to EARLY of a period before a tick
    is on time) and on every sample when the samples come slower; in between the FC holds its
    last command. Advances C when the law runs."""
    last, p = C[C_LAST], C[C_PERIOD]
    if last >= 0.0 and tu < C[C_NEXT] - EARLY * p:
        return False, h_prev
    h = min((tu - last) * 1e-6, H_MAX) if (last >= 0.0 and tu > last) else h_prev
    nxt = C[C_NEXT] + p if last >= 0.0 else tu + p
    C[C_NEXT] = nxt if nxt > tu else tu + p
    C[C_LAST] = tu
    return True, h


@kernel(inline=True)
def hold_u(C, o):
    """The law's u of a step that ran, kept in C to be held until the next."""
    C[C_U], C[C_U + 1], C[C_U + 2], C[C_U + 3] = o[0], o[1], o[2], o[3]


class FcArrays(NamedTuple):
    """The FC's side of the closed loop, bundled for the compiled loops: the gains G, the law's
    memory M, the control clock C, the law's outputs HO held between its ticks, the mixer's
    allocation A (A_N = 0: the paper's vehicle, thrust and torques out), its scratch and its motor
    outputs cmd."""
    G: np.ndarray
    M: np.ndarray
    C: np.ndarray
    HO: np.ndarray
    A: np.ndarray
    scratch: np.ndarray
    cmd: np.ndarray


@kernel(inline=True)
def fc_step(G, M, C, HO, A, scratch, cmd, s, ref, tu, h_sample, mixing):
    """The FC's step, written once (the FC's fast path, its Python path through
    FlightController.on_clock and the in-process runner call it): on the control clock C at the
    sample of time tu (control_due), the law (control_step) on the state s and the reference ref;
    its outputs kept in HO and its u in C, held between the clock's ticks; on a rotor-level
    airframe (mixing, and A: the mixer's allocation, A_N > 0) the motor outputs mixed into cmd.
    Returns whether the law ran (due)."""
    due, h = control_due(C, tu, h_sample)
    if due:
        o = control_step(G, M, s, ref, h)
        hold_u(C, o)
        for i in range(len(HO)):
            HO[i] = o[i]
        if mixing and A[allocation.A_N] > 0:
            allocation.mix(A, (s[6], s[7], s[8], s[9], s[10], s[11]), (o[0], o[1], o[2], o[3]), scratch, cmd)
    return due


def clock(rate_hz: float) -> np.ndarray:
    """A control clock for FC_CTRL_RATE = rate_hz, before its first step."""
    C = np.zeros(C_LEN)
    C[C_LAST], C[C_PERIOD] = -1.0, 1e6 / rate_hz
    return C


@kernel
def command_filter(w2, c2, r, rd, c, h):
    """Second-order command filter r'' = w^2 (c - r) - 2 zeta w r' (semi-implicit Euler):
    returns (r, r', r'') after the step."""
    rdd = w2 * (c - r) - c2 * rd
    rd = rd + h * rdd
    r = r + h * rd
    return r, rd, rdd


@kernel(inline=True)
def bounded(v):
    """A command the HIL link can carry: within +-U_MAX (float32's range, with room), NaN as 0.
    The simulator's actuators limit it further; in a flight the paper's way this never acts."""
    if v != v:
        return 0.0
    return U_MAX if v > U_MAX else (-U_MAX if v < -U_MAX else v)


@kernel
def energy_step(E, u, h):
    """Eq. (71), E_u = integral u^T u dt, advanced over one control step with u held."""
    return E + (u[0] * u[0] + u[1] * u[1] + u[2] * u[2] + u[3] * u[3]) * h


def pack_gains(p) -> np.ndarray:
    """The constants of control_step from the parameter values p (a mapping name -> value with
    every parameter, fc.param_table); raises ValueError for gains a law cannot take."""
    G = np.zeros(G_LEN)
    ctrl = int(p["CTRL_TYPE"])
    G[G_CTRL] = ctrl
    G[G_MASS], G[G_G] = p["VEH_MASS"], p["VEH_GRAV"]
    G[G_J:G_J + 3] = (p["VEH_J_PHI"], p["VEH_J_THE"], p["VEH_J_PSI"])
    G[G_KX:G_KX + 2] = (p["X_K1"], p["X_K2"])
    G[G_KY:G_KY + 2] = (p["Y_K1"], p["Y_K2"])
    bw = p["REF_BW"]
    G[G_W2] = bw * bw
    G[G_C2] = 2.0 * p["REF_ZETA"] * bw
    G[G_TMAX] = math.tan(math.radians(p["TILT_MAX"]))
    for i, sub in enumerate(SUBSYSTEMS):
        o = G_SUB + G_BLOCK * i
        G[o:o + G_BLOCK] = laws.pack_block(ctrl, sub, p, input_gain(p, sub))
    return G


@kernel
def _law(G, M, i, e, ed, ff, h, ea):
    o = G_SUB + G_BLOCK * i
    return law_step(G[o + B_KIND], G, o + B_GAINS, M, M_BLOCK * i, e, ed, ff, h, ea)


@kernel("void(float64[:], float64[:], float64, float64)")
def control_reset(G, M, phi, theta):
    """Start of a mission: law memories cleared, attitude filters at the current attitude."""
    for j in range(M_LEN):
        M[j] = 0.0
    M[M_FILT] = phi
    M[M_FILT + 2] = theta


@kernel("UniTuple(float64, 24)(float64[:], float64[:], UniTuple(float64, 12), UniTuple(float64, 12), float64)")
def control_step(G, M, s, ref, h):
    """One step of Figure 2. s: paper-frame state (12); ref: (x, y, z, x', y', z', x'', y'', z'',
    psi, psi', psi''). Returns the OUT_LEN outputs; M is updated in place."""
    rx, ry, rz, rxd, ryd, rzd, rxdd, rydd, rzdd, rpsi, rpsid, rpsidd = ref
    phi, theta, psi = s[6], s[7], s[8]
    ex, ey, ez = s[0] - rx, s[1] - ry, s[2] - rz
    exd, eyd, ezd = s[3] - rxd, s[4] - ryd, s[5] - rzd
    # 1. altitude and its pre-control
    vz, vz_cont, sig_z, aux_z = _law(G, M, 0, ez, ezd, 0.0, h, (0.0, 0.0, 0.0))
    gg = G[G_G]
    cc = math.cos(theta) * math.cos(phi)
    if abs(cc) < CC_MIN:        # tilted by ~90 deg: the pre-control's division kept finite
        cc = math.copysign(CC_MIN, cc)
    u_z = G[G_MASS] * (gg + vz) / cc
    # 2. outer loop: exact inversion of (11), (16) with the continuous part of u_zz
    ax = rxdd - G[G_KX] * ex - G[G_KX + 1] * exd
    ay = rydd - G[G_KY] * ey - G[G_KY + 1] * eyd
    den = gg + vz_cont
    if den < 0.1 * gg:
        den = 0.1 * gg
    A, B = ax / den, ay / den
    cps, sps = math.cos(psi), math.sin(psi)
    tmax = G[G_TMAX]
    tt = A * cps + B * sps
    tt = tmax if tt > tmax else (-tmax if tt < -tmax else tt)
    th_c = math.atan(tt)
    tp = math.cos(th_c) * (A * sps - B * cps)
    tp = tmax if tp > tmax else (-tmax if tp < -tmax else tp)
    ph_c = math.atan(tp)
    # 3. attitude references
    f = M_FILT
    rph, rphd, rphdd = command_filter(G[G_W2], G[G_C2], M[f], M[f + 1], ph_c, h)
    rth, rthd, rthdd = command_filter(G[G_W2], G[G_C2], M[f + 2], M[f + 3], th_c, h)
    M[f], M[f + 1], M[f + 2], M[f + 3] = rph, rphd, rth, rthd
    # 4. attitude subsystems (v = q u -> u = v / q = v J, unless the law gives the torque)
    # the yaw error the short way round: psi comes from a quaternion, within (-pi, pi], while the
    # reference may be anywhere (an unwrapped trajectory, an offboard setpoint at +-pi)
    eps = psi - rpsi
    eps -= TWO_PI * math.floor((eps + math.pi) / TWO_PI)
    ea = (phi - rph, theta - rth, eps)
    vph, _, sig_ph, aux_ph = _law(G, M, 1, ea[0], s[9] - rphd, rphdd, h, ea)
    vth, _, sig_th, aux_th = _law(G, M, 2, ea[1], s[10] - rthd, rthdd, h, ea)
    vps, _, sig_ps, aux_ps = _law(G, M, 3, ea[2], s[11] - rpsid, rpsidd, h, ea)
    o = G_SUB + B_PHYSICAL
    t1 = vph if G[o + G_BLOCK] != 0.0 else vph * G[G_J]
    t2 = vth if G[o + 2 * G_BLOCK] != 0.0 else vth * G[G_J + 1]
    t3 = vps if G[o + 3 * G_BLOCK] != 0.0 else vps * G[G_J + 2]
    return (bounded(u_z), bounded(t1), bounded(t2), bounded(t3), rph, rth, rpsi, rphd, rthd, rpsid, ph_c, th_c,
            sig_z, sig_ph, sig_th, sig_ps, vz, ex, ey, ez, aux_z, aux_ph, aux_th, aux_ps)


class Output:
    """control_step's outputs, named; the tuple is kept as it came and sliced on demand (the
    FC reads u on every step, the rest only for telemetry)."""
    __slots__ = ("o",)

    def __init__(self, o):
        self.o = o

    u = property(lambda self: self.o[OUT_U:OUT_U + 4])          # (u_z, tau_phi, tau_theta, tau_psi), paper frame
    ref_att = property(lambda self: self.o[OUT_REF_ATT:OUT_REF_ATT + 3])    # filtered (r_phi, r_theta, r_psi)
    ref_att_rate = property(lambda self: self.o[OUT_REF_ATT_RATE:OUT_REF_ATT_RATE + 3])
    cmd_att = property(lambda self: self.o[OUT_CMD_ATT:OUT_CMD_ATT + 2])    # outer-loop commands (phi_c, theta_c)
    sigma = property(lambda self: self.o[OUT_SIGMA:OUT_SIGMA + 4])  # sliding variables (z, phi, theta, psi); NaN: none
    u_zz = property(lambda self: self.o[OUT_UZZ])
    err = property(lambda self: self.o[OUT_ERR:OUT_ERR + 3])        # (e_x, e_y, e_z)
    aux = property(lambda self: self.o[OUT_AUX:OUT_AUX + 4])        # the laws' auxiliary outputs (ASMC: nu_hat)


class FlightController:
    """Altitude + outer position loop + attitude loops, stepped at the HIL rate (control_step).
    Built from the parameter values (a mapping name -> value with every parameter)."""

    def __init__(self, params):
        self.G = None
        self.M = np.zeros(M_LEN)
        self.C = clock(params["FC_CTRL_RATE"])
        self.HO = np.zeros(OUT_LEN)             # the law's last outputs (fc_step keeps them)
        self._nomix = (np.zeros(allocation.A_LEN), np.zeros(3 * allocation.MAX_ROTORS), np.zeros(0))
        self.started = False
        self.set_gains(params)

    def set_gains(self, params):
        """New gains in flight: a subsystem whose law keeps its kind keeps its memory, so the
        input stays continuous; one that changes kind starts from zero."""
        G = pack_gains(params)
        if self.G is not None:
            for i in range(4):
                o = G_SUB + G_BLOCK * i
                if G[o + B_KIND] != self.G[o + B_KIND]:
                    self.M[M_BLOCK * i:M_BLOCK * (i + 1)] = 0.0
        self.G = G
        self.C[C_PERIOD] = 1e6 / params["FC_CTRL_RATE"]     # from the next tick on

    def reanchor(self):
        """A new reference in flight: integral surfaces restart from the present error (ISMC's
        x(t0)); dynamic and adaptive states are kept, so the input stays continuous."""
        for i in range(4):
            j = laws.anchor(self.G[G_SUB + G_BLOCK * i + B_KIND])
            if j is not None:
                self.M[M_BLOCK * i + j] = 0.0

    def reset(self, s):
        """Start of a mission: controller memories cleared, filters at the current attitude."""
        control_reset(self.G, self.M, s[6], s[7])
        self.C[C_NEXT], self.C[C_LAST] = 0.0, -1.0     # the control clock from the first step
        self.started = True

    def update(self, s, ref, h: float) -> Output:
        """s: paper-frame state; ref: (pos, vel, acc, yaw, yaw_rate, yaw_acc) paper frame."""
        (rx, ry, rz), (rxd, ryd, rzd), (rxdd, rydd, rzdd), rpsi, rpsid, rpsidd = ref
        return self.update_flat(s, (rx, ry, rz, rxd, ryd, rzd, rxdd, rydd, rzdd, rpsi, rpsid, rpsidd), h)

    def update_flat(self, s, ref, h: float) -> Output:
        """The same with ref flat: (x, y, z, x', y', z', x'', y'', z'', psi, psi', psi'')."""
        if not self.started:
            self.reset(s)
        return Output(control_step(self.G, self.M, tuple(s), ref, h))

    def on_clock(self, s, ref, tu: int, h_sample: float) -> Output | None:
        """update_flat on the control clock at the sample of time tu (us): the Output when the
        law runs, None when the FC holds its last command (control_due)."""
        if not self.started:
            self.reset(s)
        A, scratch, cmd = self._nomix       # (the FC's Python path mixes apart: fc/airframe.py's Mixer)
        if not fc_step(self.G, self.M, self.C, self.HO, A, scratch, cmd, tuple(s), ref, tu, h_sample, False):
            return None
        return Output(tuple(self.HO.tolist()))
