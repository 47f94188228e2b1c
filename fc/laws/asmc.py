"""ASMC, adaptive sliding mode, eqs. (63)-(66), in the normalised input v = q u:

    s  = e' + lambda e                                    (63)
    v  = v1 + v2,  v1 = -k_s s,  v2 = -nu sign(s)         (64)-(65)

The adaptive law (66) is printed garbled; it is read literally, Plestan-style, with
gamma = sign(|s| - eps1) and omega = |s| / kappa2:

    nu' = kappa1 omega^gamma gamma   if nu > 0 and |s| >= eps2
          (outside the band: kappa1 |s| / kappa2, growing; inside: -kappa1 kappa2 / |s|)
    nu' = kappa1 kappa2 / |s|        if nu = 0 and |s| >= eps2 (restart from zero)
    nu' = 0                          otherwise;   eps2 = eps1 / 10,  nu >= 0,  nu(0) = 0

lambda, k_s, kappa1, kappa2 and eps1 are not given by the paper (configs/gains/robust.yaml).
The adaptive gain nu is the law's auxiliary output (telemetry CTRL nu_*).
"""
from __future__ import annotations

from ..common.jit import kernel
from ..param_decl import Spec, name, per_subsystem
from .base import sign

ID = 3
NAME = "ASMC"
TITLE = "adaptive sliding mode (eqs. 63-66)"
GAINS = ("lam", "ks", "kap1", "kap2", "eps1", "eps2")
MEMORY = ("nu",)
ANCHOR = None
PHYSICAL = False
SIGMA = "s = e' + lambda e (eq. 63)"
SIGMA_UNIT = {"z": "m/s", "angle": "rad/s"}
AUX = "adaptive gain nu_hat (eq. 66)"
_KEYS = ("lambda", "k_s", "kappa1", "kappa2", "eps1")
_SUFFIX = ("AS_LAM", "AS_KS", "AS_KAP1", "AS_KAP2", "AS_EPS1")
PARAMS = tuple(per_subsystem([
    Spec("AS_LAM", 1.4002, 1e-3, 1e3, "1/s", "ASMC surface slope lambda, s = e' + lambda e (eq. 63)"),
    Spec("AS_KS", 7.9104, 0.0, 1e4, "1/s", "ASMC linear gain k_s, v1 = -k_s s (eq. 64, normalised)"),
    Spec("AS_KAP1", 20.0, 0.0, 1e5, "", "ASMC adaptation rate kappa1 (eq. 66)"),
    Spec("AS_KAP2", 1.0, 1e-6, 1e5, "", "ASMC adaptation scale kappa2 (eq. 66)"),
    Spec("AS_EPS1", 0.05, 1e-6, 1e3, "", "ASMC band eps1 on |s| (eq. 66); eps2 = eps1 / 10")]))
GLOBAL_PARAMS = ()
SUBSYSTEM_LAWS = {}
CONFIG = {"asmc": dict(zip(_KEYS, _SUFFIX))}
PLOT = {"ls": "-.", "color": "tab:red"}


def check(lam, ks, kap1, kap2, eps1):
    if not (lam > 0 and ks >= 0 and kap1 >= 0 and kap2 > 0 and eps1 > 0):
        raise ValueError("ASMC needs lambda > 0, k_s >= 0, kappa1 >= 0, kappa2 > 0, eps1 > 0")


def gains(lam, ks, kap1, kap2, eps1):
    """The gain block from the five constants (eps2 = eps1 / 10); ValueError if unusable."""
    check(lam, ks, kap1, kap2, eps1)
    return (lam, ks, kap1, kap2, eps1, eps1 / 10.0)


def pack(p, sub, q):
    return gains(*(p[name(sub, s)] for s in _SUFFIX))


def linear(p, sub, q):
    """The normalised PD gains of the linear part: v1 = -k_s (e' + lambda e) (fc/gaincheck.py)."""
    lam, ks = p[name(sub, "AS_LAM")], p[name(sub, "AS_KS")]
    return ks * lam, ks


def open_constants(p):
    return [("ASMC (63)-(66)", "s = e' + lambda e, v = -k_s s - nu sign(s); (66) read literally: "
             "nu' = kappa1 (|s|/kappa2)^g g, g = sign(|s| - eps1), restart kappa1 kappa2 / |s| at nu = 0, "
             "frozen for |s| < eps2 = eps1/10; " + "; ".join(
                 f"{sub}: lambda {p[name(sub, 'AS_LAM')]:g}, k_s {p[name(sub, 'AS_KS')]:g}, "
                 f"kappa1 {p[name(sub, 'AS_KAP1')]:g}, kappa2 {p[name(sub, 'AS_KAP2')]:g}, "
                 f"eps1 {p[name(sub, 'AS_EPS1')]:g}" for sub in ("z", "phi", "theta", "psi")))]


@kernel
def step(g, m, e, ed, ff, h, ea):
    """(v, v1, s, nu after the step, memory with nu)."""
    lam, ks, kap1, kap2, eps1, eps2 = g[0], g[1], g[2], g[3], g[4], g[5]
    nu = m[0]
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
    return v, v1, s, nu, (nu,) + m[1:]
