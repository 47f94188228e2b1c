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

PD, DSMC, ISMC, ASMC, HINF = 0, 1, 2, 3, 4
NAMES = {PD: "PD", DSMC: "DSMC", ISMC: "ISMC", ASMC: "ASMC", HINF: "HINF"}
SUBSYSTEMS = ("z", "phi", "theta", "psi")
NAN = float("nan")


def sign(x: float) -> float:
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


class PDLaw:
    __slots__ = ("k1", "k2", "use_ff")

    def __init__(self, k1, k2, use_ff):
        self.k1, self.k2, self.use_ff = k1, k2, use_ff

    def reset(self, e, ed):
        pass

    def update(self, e, ed, ff, h):
        v = -self.k1 * e - self.k2 * ed + (ff if self.use_ff else 0.0)
        return v, v, NAN


class DSMCLaw:
    """Eqs. (27)-(28) in the normalised input w = q u; w(0) = 0."""
    __slots__ = ("k1", "k2", "rho", "w")

    def __init__(self, k1, k2, rho):
        self.k1, self.k2, self.rho = k1, k2, rho
        self.w = 0.0

    def reset(self, e, ed):
        self.w = 0.0

    def update(self, e, ed, ff, h):
        w = self.w
        sigma = self.k1 * e + self.k2 * ed + w
        self.w = w - h * (self.k1 * ed + self.k2 * w + self.rho * sign(sigma))
        return w, w, sigma


class ISMCLaw:
    """Eqs. (54)-(62) in the normalised input; x0 is the state at the first update."""
    __slots__ = ("k1", "k2", "g1", "g2", "amp", "z1", "z2", "e0", "ed0", "started")

    def __init__(self, k1, k2, G, R, q, form):
        self.k1, self.k2 = k1, k2
        self.g1, self.g2 = G
        gg = G[0] * G[0] + G[1] * G[1]
        if gg <= 0:
            raise ValueError("ISMC: G must not be zero")
        if form == 0:
            self.amp = q ** 3 * G[1] * R / gg
        else:
            if G[1] == 0:
                raise ValueError("ISMC textbook form needs G2 != 0")
            self.amp = R / (gg * G[1])
        self.reset(0.0, 0.0)
        self.started = False

    def reset(self, e, ed):
        self.z1 = self.z2 = 0.0
        self.e0, self.ed0 = e, ed
        self.started = True

    def update(self, e, ed, ff, h):
        if not self.started:
            self.reset(e, ed)
        v1 = -self.k1 * e - self.k2 * ed
        s = self.g1 * (e - self.e0 - self.z1) + self.g2 * (ed - self.ed0 - self.z2)
        v2 = -self.amp * sign(s)
        self.z1 += h * ed
        self.z2 += h * v1
        return v1 + v2, v1, s


class ASMCLaw:
    """Eqs. (63)-(66) in the normalised input; nu(0) = 0."""
    __slots__ = ("lam", "ks", "kap1", "kap2", "eps1", "eps2", "nu")

    def __init__(self, lam, ks, kap1, kap2, eps1):
        if not (lam > 0 and ks >= 0 and kap1 >= 0 and kap2 > 0 and eps1 > 0):
            raise ValueError("ASMC needs lambda > 0, k_s >= 0, kappa1 >= 0, kappa2 > 0, eps1 > 0")
        self.lam, self.ks, self.kap1, self.kap2, self.eps1 = lam, ks, kap1, kap2, eps1
        self.eps2 = eps1 / 10.0
        self.nu = 0.0

    def reset(self, e, ed):
        self.nu = 0.0

    def update(self, e, ed, ff, h):
        s = ed + self.lam * e
        v1 = -self.ks * s
        v = v1 - self.nu * sign(s)
        a = abs(s)
        if a >= self.eps2:
            if self.nu > 0.0:
                if a > self.eps1:
                    nd = self.kap1 * a / self.kap2
                elif a < self.eps1:
                    nd = -self.kap1 * self.kap2 / a
                else:
                    nd = 0.0
            else:
                nd = self.kap1 * self.kap2 / a
            nu = self.nu + h * nd
            self.nu = nu if nu > 0.0 else 0.0
        return v, v1, s


def hinf_Y(phi: float, theta: float, psi: float):
    """The vector Y of eq. (68)."""
    sf, cf = math.sin(phi), math.cos(phi)
    st, ct = math.sin(theta), math.cos(theta)
    sp, cp = math.sin(psi), math.cos(psi)
    return (sp * st * cf - sf * (cp + ct),
            -st * (1.0 + cp * cf) - sp * sf,
            cp * st * sf - sp * (cf + ct))


def hinf_torque(gains: "Gains", e, ed):
    """Eq. (67): tau = b Y(e) - a e' per axis (phi, theta, psi), N m."""
    Y = hinf_Y(*e)
    out = []
    for i, sub in enumerate(("phi", "theta", "psi")):
        a, b = gains.hinf[sub]
        out.append(b * Y[i] - a * ed[i])
    return tuple(out)


def make_law(g: Gains, sub: str):
    k1, k2 = g.k[sub]
    if g.ctrl == PD or (g.ctrl == HINF and sub == "z"):
        return PDLaw(k1, k2, use_ff=(sub != "z"))
    if g.ctrl == ASMC:
        return ASMCLaw(*g.asmc[sub])
    if g.ctrl == HINF:
        return None   # attitude by hinf_torque
    if g.ctrl == DSMC:
        return DSMCLaw(k1, k2, g.rho[sub])
    if g.ctrl == ISMC:
        return ISMCLaw(k1, k2, g.G[sub], g.R[sub], g.q(sub), g.ismc_form)
    raise ValueError(f"unknown controller {g.ctrl}")


class CommandFilter:
    """Second-order command filter r'' = w^2 (c - r) - 2 zeta w r' (semi-implicit Euler)."""
    __slots__ = ("w2", "c2", "r", "rd")

    def __init__(self, bw, zeta, r0=0.0):
        self.w2 = bw * bw
        self.c2 = 2.0 * zeta * bw
        self.r, self.rd = r0, 0.0

    def step(self, c, h):
        rdd = self.w2 * (c - self.r) - self.c2 * self.rd
        self.rd += h * rdd
        self.r += h * self.rd
        return self.r, self.rd, rdd


@dataclass
class Output:
    u: tuple            # (u_z, tau_phi, tau_theta, tau_psi), N and N m, paper frame
    ref_att: tuple      # filtered (r_phi, r_theta, r_psi)
    ref_att_rate: tuple
    cmd_att: tuple      # unfiltered outer-loop commands (phi_c, theta_c)
    sigma: tuple        # sliding variables (z, phi, theta, psi); NaN for PD
    u_zz: float
    err: tuple          # (e_x, e_y, e_z)
    nu: tuple = (NAN, NAN, NAN, NAN)   # ASMC adaptive gains (z, phi, theta, psi)


class FlightController:
    """Altitude + outer position loop + attitude loops, stepped at the HIL rate."""

    def __init__(self, gains: Gains):
        self.set_gains(gains)
        self.filters = None

    def set_gains(self, gains: Gains):
        old = getattr(self, "laws", None)
        self.gains = gains
        self.laws = {s: make_law(gains, s) for s in SUBSYSTEMS}
        if old is not None:  # keep controller memory across a gain change of the same type
            for s in SUBSYSTEMS:
                a, b = old[s], self.laws[s]
                if type(a) is type(b):
                    for slot in ("w", "z1", "z2", "e0", "ed0", "started", "nu"):
                        if hasattr(a, slot) and slot in type(b).__slots__:
                            setattr(b, slot, getattr(a, slot))
        if getattr(self, "filters", None):
            for f in self.filters:
                f.w2 = gains.ref_bw ** 2
                f.c2 = 2.0 * gains.ref_zeta * gains.ref_bw

    def reanchor(self):
        """A new reference in flight: integral surfaces restart from the present error (ISMC's
        x(t0)); dynamic and adaptive states are kept, so the input stays continuous."""
        for law in self.laws.values():
            if isinstance(law, ISMCLaw):
                law.started = False

    def reset(self, s):
        """Start of a mission: controller memories cleared, filters at the current attitude."""
        g = self.gains
        self.laws = {sub: make_law(g, sub) for sub in SUBSYSTEMS}
        self.filters = (CommandFilter(g.ref_bw, g.ref_zeta, s[6]),
                        CommandFilter(g.ref_bw, g.ref_zeta, s[7]))

    def update(self, s, ref, h: float) -> Output:
        """s: paper-frame state; ref: (pos, vel, acc, yaw, yaw_rate, yaw_acc) paper frame."""
        g = self.gains
        if self.filters is None:
            self.reset(s)
        (rx, ry, rz), (rxd, ryd, rzd), (rxdd, rydd, rzdd), rpsi, rpsid, rpsidd = ref
        phi, theta, psi = s[6], s[7], s[8]
        ex, ey, ez = s[0] - rx, s[1] - ry, s[2] - rz
        exd, eyd, ezd = s[3] - rxd, s[4] - ryd, s[5] - rzd
        laws = self.laws
        # 1. altitude and its pre-control
        vz, vz_cont, sig_z = laws["z"].update(ez, ezd, 0.0, h)
        cc = math.cos(theta) * math.cos(phi)
        u_z = g.mass * (g.g + vz) / cc
        # 2. outer loop: exact inversion of (11), (16) with the continuous part of u_zz
        kx1, kx2 = g.kx
        ky1, ky2 = g.ky
        ax = rxdd - kx1 * ex - kx2 * exd
        ay = rydd - ky1 * ey - ky2 * eyd
        den = g.g + vz_cont
        if den < 0.1 * g.g:
            den = 0.1 * g.g
        A, B = ax / den, ay / den
        cps, sps = math.cos(psi), math.sin(psi)
        tmax = math.tan(g.tilt_max)
        tt = A * cps + B * sps
        tt = tmax if tt > tmax else (-tmax if tt < -tmax else tt)
        th_c = math.atan(tt)
        tp = math.cos(th_c) * (A * sps - B * cps)
        tp = tmax if tp > tmax else (-tmax if tp < -tmax else tp)
        ph_c = math.atan(tp)
        # 3. attitude references
        fph, fth = self.filters
        rph, rphd, rphdd = fph.step(ph_c, h)
        rth, rthd, rthdd = fth.step(th_c, h)
        # 4. attitude subsystems (v = q u -> u = v / q = v J)
        J = g.J
        if g.ctrl == HINF:
            e = (phi - rph, theta - rth, psi - rpsi)
            ed = (s[9] - rphd, s[10] - rthd, s[11] - rpsid)
            tq = hinf_torque(g, e, ed)
            u = (u_z, tq[0], tq[1], tq[2])
            sig_ph = sig_th = sig_ps = NAN
        else:
            vph, _, sig_ph = laws["phi"].update(phi - rph, s[9] - rphd, rphdd, h)
            vth, _, sig_th = laws["theta"].update(theta - rth, s[10] - rthd, rthdd, h)
            vps, _, sig_ps = laws["psi"].update(psi - rpsi, s[11] - rpsid, rpsidd, h)
            u = (u_z, vph * J[0], vth * J[1], vps * J[2])
        nu = (NAN, NAN, NAN, NAN)
        if g.ctrl == ASMC:
            nu = tuple(laws[k].nu for k in SUBSYSTEMS)
        return Output(u, (rph, rth, rpsi), (rphd, rthd, rpsid), (ph_c, th_c),
                      (sig_z, sig_ph, sig_th, sig_ps), vz, (ex, ey, ez), nu)
