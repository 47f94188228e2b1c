"""The paper's controllers: pure functions of state + reference + gains, no I/O.

Structure (the paper's Figure 2, in `FlightController.update`):
  1. altitude: u_zz from the z subsystem controller, pre-control u_z = M (g + u_zz) / (cos th cos ph)
  2. outer x/y loop: desired accelerations a = r'' - k1 e - k2 e', inverted exactly through (11)
     and (16) into the attitude commands r_theta, r_phi (with the continuous part of u_zz)
  3. attitude reference filter: a second-order command filter gives r, r', r'' for phi, theta
     (the paper does not say how r' and r'' are obtained); psi's reference comes from the mission
  4. attitude subsystems phi, theta, psi: the same controller family as altitude.

Every subsystem is the normalised double integrator (21)-(22): e'' = q u + zeta with q = 1 for z
and q = 1 / J for the angles. Table 2's gains are for the normalised input v = q u, so each
controller computes v and the physical input is u = v / q (as in eqs. (10), (15), (20)).

Controllers (CTRL_TYPE):
  0 PD    v = -k1 e - k2 e' + ff  (ff = r'' for the angles, eqs. (15), (20); none for z, eq. (7))
  1 DSMC  sigma = k1 e + k2 e' + w,  w' = -(k1 e' + k2 w + rho sign(sigma)),  v = w  (27)-(28)
  2 ISMC  v = v1 + v2, v1 = -k1 e - k2 e',
          s = G (x - x0 - integral [e', v1] dt)                                      (55)
          literal reading of (56) (ISMC_FORM = 0): with T = [N_B, B]^T, calB = T B = [0, q^2]:
              u2 = -calB^T G^T rho sign(s), rho = R / (G G^T)  ->  v2 = -q^3 G2 R/(G G^T) sign(s)
          textbook reading (ISMC_FORM = 1): u2 = -(G B)^-1 rho sign(s) -> v2 = -R/(G G^T G2) sign(s)
  3 ASMC  s = e' + lambda e, v = -k_s s - nu sign(s)                               (63)-(65)
          (66), read literally with gamma = sign(|s| - eps1), omega = |s| / kappa2:
              nu' = kappa1 omega^gamma gamma   if nu > 0 and |s| >= eps2
                    (outside the band: kappa1 |s| / kappa2, growing; inside: -kappa1 kappa2 / |s|)
              nu' = kappa1 kappa2 / |s|        if nu = 0 and |s| >= eps2 (restart from zero)
              nu' = 0                          otherwise;   eps2 = eps1 / 10, nu >= 0
          for z and the three angles.
  4 HINF  attitude: tau = b * Y(e_phi, e_theta, e_psi) - a * e'  (eqs. 67-68, Razmavar et al. 2021)
          with Y of eq. (68) evaluated at the attitude errors and eta read as the attitude-rate
          error; near zero Y = -2 e, so tau ~ -(2 b) e - a e', a PD in torque units.
          Altitude: the PD law (H-infinity is attitude only in the paper).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .jit import kernel

PD, DSMC, ISMC, ASMC, HINF = 0, 1, 2, 3, 4
NAMES = {PD: "PD", DSMC: "DSMC", ISMC: "ISMC", ASMC: "ASMC", HINF: "HINF"}
SUBSYSTEMS = ("z", "phi", "theta", "psi")
NAN = float("nan")


@kernel
def sign(x):
    return 1.0 if x > 0.0 else (-1.0 if x < 0.0 else 0.0)


@dataclass
class Gains:
    ctrl: int = PD
    k: dict = field(default_factory=lambda: {s: (11.0762, 7.9104) for s in SUBSYSTEMS})
    kx: tuple = (2.0, 2.4)
    ky: tuple = (2.0, 5.0)
    rho: dict = field(default_factory=lambda: {"z": 30.0, "phi": 40.0, "theta": 40.0, "psi": 40.0})
    R: dict = field(default_factory=lambda: {"z": 2.0, "phi": 1.0, "theta": 1.0, "psi": 2.0})
    G: dict = field(default_factory=lambda: {s: (0.1, 0.1) for s in SUBSYSTEMS})
    ismc_form: int = 0
    mass: float = 1.6
    J: tuple = (1.2, 1.2, 1.2)
    g: float = 9.8
    ref_bw: float = 20.0
    ref_zeta: float = 1.0
    tilt_max: float = math.radians(80.0)
    # ASMC (lambda, k_s, kappa1, kappa2, eps1) per subsystem, normalised units
    asmc: dict = field(default_factory=lambda: {s: (1.4002, 7.9104, 20.0, 1.0, 0.05) for s in SUBSYSTEMS})
    # H-infinity (a, b) per angle, torque units: a = k2 J, b = k1 J / 2 (Table 2's PD near zero)
    hinf: dict = field(default_factory=lambda: {s: (9.49248, 6.64572) for s in ("phi", "theta", "psi")})

    def q(self, sub: str) -> float:
        return 1.0 if sub == "z" else 1.0 / self.J[SUBSYSTEMS.index(sub) - 1]


# ---------------------------------------------------------------- the laws, as kernels
# Each takes its constants, its memory and the error (e, e'), and returns the normalised input
# v, its continuous part, the sliding variable, and the new memory.

@kernel
def pd_law(k1, k2, use_ff, e, ed, ff):
    v = -k1 * e - k2 * ed + (ff if use_ff else 0.0)
    return v, v, math.nan


@kernel
def dsmc_law(k1, k2, rho, w, e, ed, h):
    """Eqs. (27)-(28): returns (v, v, sigma, w_next)."""
    sigma = k1 * e + k2 * ed + w
    return w, w, sigma, w - h * (k1 * ed + k2 * w + rho * sign(sigma))


@kernel
def ismc_law(k1, k2, g1, g2, amp, z1, z2, e0, ed0, e, ed, h):
    """Eqs. (54)-(62): returns (v, v1, s, z1_next, z2_next)."""
    v1 = -k1 * e - k2 * ed
    s = g1 * (e - e0 - z1) + g2 * (ed - ed0 - z2)
    v2 = -amp * sign(s)
    return v1 + v2, v1, s, z1 + h * ed, z2 + h * v1


@kernel
def asmc_law(lam, ks, kap1, kap2, eps1, eps2, nu, e, ed, h):
    """Eqs. (63)-(66): returns (v, v1, s, nu_next)."""
    s = ed + lam * e
    v1 = -ks * s
    v = v1 - nu * sign(s)
    a = abs(s)
    if a >= eps2:
        if nu > 0.0:
            if a > eps1:
                nd = kap1 * a / kap2
            elif a < eps1:
                nd = -kap1 * kap2 / a
            else:
                nd = 0.0
        else:
            nd = kap1 * kap2 / a
        nu = nu + h * nd
        nu = nu if nu > 0.0 else 0.0
    return v, v1, s, nu


@kernel
def hinf_Y(phi, theta, psi):
    """The vector Y of eq. (68)."""
    sf, cf = math.sin(phi), math.cos(phi)
    st, ct = math.sin(theta), math.cos(theta)
    sp, cp = math.sin(psi), math.cos(psi)
    return (sp * st * cf - sf * (cp + ct),
            -st * (1.0 + cp * cf) - sp * sf,
            cp * st * sf - sp * (cf + ct))


@kernel
def command_filter(w2, c2, r, rd, c, h):
    """Second-order command filter r'' = w^2 (c - r) - 2 zeta w r' (semi-implicit Euler):
    returns (r, r', r'') after the step."""
    rdd = w2 * (c - r) - c2 * rd
    rd = rd + h * rdd
    r = r + h * rd
    return r, rd, rdd


class PDLaw:
    __slots__ = ("k1", "k2", "use_ff")

    def __init__(self, k1, k2, use_ff):
        self.k1, self.k2, self.use_ff = k1, k2, use_ff

    def reset(self, e, ed):
        pass

    def update(self, e, ed, ff, h):
        return pd_law(self.k1, self.k2, self.use_ff, e, ed, ff)


class DSMCLaw:
    """Eqs. (27)-(28) in the normalised input w = q u; w(0) = 0."""
    __slots__ = ("k1", "k2", "rho", "w")

    def __init__(self, k1, k2, rho):
        self.k1, self.k2, self.rho = k1, k2, rho
        self.w = 0.0

    def reset(self, e, ed):
        self.w = 0.0

    def update(self, e, ed, ff, h):
        v, vc, sigma, self.w = dsmc_law(self.k1, self.k2, self.rho, self.w, e, ed, h)
        return v, vc, sigma


def ismc_amplitude(G, R, q, form):
    """The switching amplitude of v2 (see the module docstring)."""
    gg = G[0] * G[0] + G[1] * G[1]
    if gg <= 0:
        raise ValueError("ISMC: G must not be zero")
    if form == 0:
        return q ** 3 * G[1] * R / gg
    if G[1] == 0:
        raise ValueError("ISMC textbook form needs G2 != 0")
    return R / (gg * G[1])


class ISMCLaw:
    """Eqs. (54)-(62) in the normalised input; x0 is the state at the first update."""
    __slots__ = ("k1", "k2", "g1", "g2", "amp", "z1", "z2", "e0", "ed0", "started")

    def __init__(self, k1, k2, G, R, q, form):
        self.k1, self.k2 = k1, k2
        self.g1, self.g2 = G
        self.amp = ismc_amplitude(G, R, q, form)
        self.reset(0.0, 0.0)
        self.started = False

    def reset(self, e, ed):
        self.z1 = self.z2 = 0.0
        self.e0, self.ed0 = e, ed
        self.started = True

    def update(self, e, ed, ff, h):
        if not self.started:
            self.reset(e, ed)
        v, v1, s, self.z1, self.z2 = ismc_law(self.k1, self.k2, self.g1, self.g2, self.amp,
                                              self.z1, self.z2, self.e0, self.ed0, e, ed, h)
        return v, v1, s


def _check_asmc(lam, ks, kap1, kap2, eps1):
    if not (lam > 0 and ks >= 0 and kap1 >= 0 and kap2 > 0 and eps1 > 0):
        raise ValueError("ASMC needs lambda > 0, k_s >= 0, kappa1 >= 0, kappa2 > 0, eps1 > 0")


class ASMCLaw:
    """Eqs. (63)-(66) in the normalised input; nu(0) = 0."""
    __slots__ = ("lam", "ks", "kap1", "kap2", "eps1", "eps2", "nu")

    def __init__(self, lam, ks, kap1, kap2, eps1):
        _check_asmc(lam, ks, kap1, kap2, eps1)
        self.lam, self.ks, self.kap1, self.kap2, self.eps1 = lam, ks, kap1, kap2, eps1
        self.eps2 = eps1 / 10.0
        self.nu = 0.0

    def reset(self, e, ed):
        self.nu = 0.0

    def update(self, e, ed, ff, h):
        v, v1, s, self.nu = asmc_law(self.lam, self.ks, self.kap1, self.kap2, self.eps1,
                                     self.eps2, self.nu, e, ed, h)
        return v, v1, s


def hinf_torque(gains: "Gains", e, ed):
    """Eq. (67): tau = b Y(e) - a e' per axis (phi, theta, psi), N m."""
    Y = hinf_Y(*e)
    out = []
    for i, sub in enumerate(("phi", "theta", "psi")):
        a, b = gains.hinf[sub]
        out.append(b * Y[i] - a * ed[i])
    return tuple(out)


# ---------------------------------------------------------------- the whole controller
# Constants G (float64 vector, built once per gain set by pack_gains) and memory M (float64
# vector, changed in place by control_step).
G_CTRL, G_MASS, G_G, G_J, G_KX, G_KY, G_W2, G_C2, G_TMAX = 0, 1, 2, 3, 6, 8, 10, 11, 12
G_SUB, G_SUB_LEN = 16, 16        # per subsystem: kind k1 k2 rho g1 g2 amp lam ks kap1 kap2 eps1 eps2 ff ha hb
G_LEN = G_SUB + 4 * G_SUB_LEN
M_SUB_LEN = 6                    # per subsystem: w or nu, z1, z2, e0, ed0, started
M_FILT = 4 * M_SUB_LEN           # r_phi, r_phi', r_theta, r_theta'
M_LEN = M_FILT + 4
NO_LAW = 4.0                     # kind of an H-infinity angle: no subsystem law, eq. (67)
OUT_LEN = 24                     # u(4) ref_att(3) ref_att_rate(3) cmd_att(2) sigma(4) u_zz err(3) nu(4)


def law_kind(ctrl: int, sub: str) -> int:
    if ctrl == PD or (ctrl == HINF and sub == "z"):
        return PD
    if ctrl in (DSMC, ISMC, ASMC):
        return ctrl
    if ctrl == HINF:
        return int(NO_LAW)
    raise ValueError(f"unknown controller {ctrl}")


def pack_gains(g: Gains) -> np.ndarray:
    """The constants of control_step; raises ValueError for gains a law cannot take."""
    G = np.zeros(G_LEN)
    G[G_CTRL] = g.ctrl
    G[G_MASS], G[G_G] = g.mass, g.g
    G[G_J:G_J + 3] = g.J
    G[G_KX:G_KX + 2] = g.kx
    G[G_KY:G_KY + 2] = g.ky
    G[G_W2] = g.ref_bw * g.ref_bw
    G[G_C2] = 2.0 * g.ref_zeta * g.ref_bw
    G[G_TMAX] = math.tan(g.tilt_max)
    for i, sub in enumerate(SUBSYSTEMS):
        o = G_SUB + G_SUB_LEN * i
        kind = law_kind(g.ctrl, sub)
        k1, k2 = g.k[sub]
        G[o:o + 4] = (kind, k1, k2, g.rho[sub])
        if kind == ISMC:
            G[o + 4:o + 7] = (g.G[sub][0], g.G[sub][1], ismc_amplitude(g.G[sub], g.R[sub], g.q(sub), g.ismc_form))
        if kind == ASMC:
            lam, ks, kap1, kap2, eps1 = g.asmc[sub]
            _check_asmc(lam, ks, kap1, kap2, eps1)
            G[o + 7:o + 13] = (lam, ks, kap1, kap2, eps1, eps1 / 10.0)
        G[o + 13] = 1.0 if sub != "z" else 0.0
        if sub != "z":
            G[o + 14:o + 16] = g.hinf[sub]
    return G


@kernel
def _sub_law(G, M, i, e, ed, ff, h):
    """Subsystem i's law: (v, continuous part, sliding variable); M updated."""
    o = G_SUB + G_SUB_LEN * i
    m = M_SUB_LEN * i
    kind = G[o]
    if kind == 0.0:
        return pd_law(G[o + 1], G[o + 2], G[o + 13] != 0.0, e, ed, ff)
    if kind == 1.0:
        v, vc, sig, M[m] = dsmc_law(G[o + 1], G[o + 2], G[o + 3], M[m], e, ed, h)
        return v, vc, sig
    if kind == 2.0:
        if M[m + 5] == 0.0:            # x(t0): the surface starts at the present error
            M[m + 1] = 0.0
            M[m + 2] = 0.0
            M[m + 3] = e
            M[m + 4] = ed
            M[m + 5] = 1.0
        v, v1, sig, M[m + 1], M[m + 2] = ismc_law(G[o + 1], G[o + 2], G[o + 4], G[o + 5], G[o + 6],
                                                  M[m + 1], M[m + 2], M[m + 3], M[m + 4], e, ed, h)
        return v, v1, sig
    v, v1, sig, M[m] = asmc_law(G[o + 7], G[o + 8], G[o + 9], G[o + 10], G[o + 11], G[o + 12],
                                M[m], e, ed, h)
    return v, v1, sig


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
    vz, vz_cont, sig_z = _sub_law(G, M, 0, ez, ezd, 0.0, h)
    gg = G[G_G]
    cc = math.cos(theta) * math.cos(phi)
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
    # 4. attitude subsystems (v = q u -> u = v / q = v J)
    nan = math.nan
    if G[G_CTRL] == 4.0:
        Y = hinf_Y(phi - rph, theta - rth, psi - rpsi)
        o = G_SUB + G_SUB_LEN
        t1 = G[o + 15] * Y[0] - G[o + 14] * (s[9] - rphd)
        o += G_SUB_LEN
        t2 = G[o + 15] * Y[1] - G[o + 14] * (s[10] - rthd)
        o += G_SUB_LEN
        t3 = G[o + 15] * Y[2] - G[o + 14] * (s[11] - rpsid)
        sig_ph = sig_th = sig_ps = nan
    else:
        vph, _, sig_ph = _sub_law(G, M, 1, phi - rph, s[9] - rphd, rphdd, h)
        vth, _, sig_th = _sub_law(G, M, 2, theta - rth, s[10] - rthd, rthdd, h)
        vps, _, sig_ps = _sub_law(G, M, 3, psi - rpsi, s[11] - rpsid, rpsidd, h)
        t1, t2, t3 = vph * G[G_J], vth * G[G_J + 1], vps * G[G_J + 2]
    n0 = n1 = n2 = n3 = nan
    if G[G_CTRL] == 3.0:
        n0, n1, n2, n3 = M[0], M[M_SUB_LEN], M[2 * M_SUB_LEN], M[3 * M_SUB_LEN]
    return (u_z, t1, t2, t3, rph, rth, rpsi, rphd, rthd, rpsid, ph_c, th_c,
            sig_z, sig_ph, sig_th, sig_ps, vz, ex, ey, ez, n0, n1, n2, n3)


class Output:
    """control_step's outputs, named; the tuple is kept as it came and sliced on demand (the
    FC reads u on every step, the rest only for telemetry)."""
    __slots__ = ("o",)

    def __init__(self, o):
        self.o = o

    u = property(lambda self: self.o[0:4])              # (u_z, tau_phi, tau_theta, tau_psi), paper frame
    ref_att = property(lambda self: self.o[4:7])        # filtered (r_phi, r_theta, r_psi)
    ref_att_rate = property(lambda self: self.o[7:10])
    cmd_att = property(lambda self: self.o[10:12])      # unfiltered outer-loop commands (phi_c, theta_c)
    sigma = property(lambda self: self.o[12:16])        # sliding variables (z, phi, theta, psi); NaN for PD
    u_zz = property(lambda self: self.o[16])
    err = property(lambda self: self.o[17:20])          # (e_x, e_y, e_z)
    nu = property(lambda self: self.o[20:24])           # ASMC adaptive gains (z, phi, theta, psi)


class FlightController:
    """Altitude + outer position loop + attitude loops, stepped at the HIL rate (control_step)."""

    def __init__(self, gains: Gains):
        self.G = None
        self.M = np.zeros(M_LEN)
        self.started = False
        self.set_gains(gains)

    def set_gains(self, gains: Gains):
        """New gains in flight: a subsystem whose law keeps its kind keeps its memory, so the
        input stays continuous; one that changes kind starts from zero."""
        G = pack_gains(gains)
        if self.G is not None:
            for i in range(4):
                o = G_SUB + G_SUB_LEN * i
                if G[o] != self.G[o]:
                    self.M[M_SUB_LEN * i:M_SUB_LEN * (i + 1)] = 0.0
        self.gains, self.G = gains, G

    def reanchor(self):
        """A new reference in flight: integral surfaces restart from the present error (ISMC's
        x(t0)); dynamic and adaptive states are kept, so the input stays continuous."""
        for i in range(4):
            self.M[M_SUB_LEN * i + 5] = 0.0

    def reset(self, s):
        """Start of a mission: controller memories cleared, filters at the current attitude."""
        control_reset(self.G, self.M, s[6], s[7])
        self.started = True

    def nu(self):
        return tuple(float(self.M[M_SUB_LEN * i]) for i in range(4))

    def update(self, s, ref, h: float) -> Output:
        """s: paper-frame state; ref: (pos, vel, acc, yaw, yaw_rate, yaw_acc) paper frame."""
        (rx, ry, rz), (rxd, ryd, rzd), (rxdd, rydd, rzdd), rpsi, rpsid, rpsidd = ref
        return self.update_flat(s, (rx, ry, rz, rxd, ryd, rzd, rxdd, rydd, rzdd, rpsi, rpsid, rpsidd), h)

    def update_flat(self, s, ref, h: float) -> Output:
        """The same with ref flat: (x, y, z, x', y', z', x'', y'', z'', psi, psi', psi'')."""
        if not self.started:
            self.reset(s)
        return Output(control_step(self.G, self.M, tuple(s), ref, h))
