"""Proposition 2: LMI synthesis and verification of PD-like gains, solved with Clarabel.

For the double integrator A = [[0, 1], [0, 0]], B = [0, q], condition (34)

    W = [[P (A - B K) + (A - B K)^T P + alpha P,  P],
         [P,                                     -eps I]]  < 0,    P > 0

is, by its Schur complement, P Acl + Acl^T P + alpha P + (1/eps) P^2 < 0 (the printed eq. (44)
has the wrong sign on P^2). With X = P^-1 and Y = K X this is linear (synthesis):

    A X - B Y + X A^T - Y^T B^T + alpha X + (1/eps) I < 0,    X > 0.

For given gains K, (34) is linear in P (verification).

Feasibility, exactly: with Abar = Acl + (alpha / 2) I the inequality reads Abar X + X Abar^T +
I / eps < 0, X > 0, which holds for some X if and only if Abar is Hurwitz (X = c L, L the
Lyapunov solution of Abar L + L Abar^T = -I, c > 1 / eps). So given gains satisfy (34) for some
P if and only if every pole of A - B K has real part < -alpha / 2, whatever eps (`decay_check`:
what the FC's pre-arm check computes, in microseconds). Eps sets the size of the bound, not
feasibility; and since (A, B) is controllable, synthesis is feasible for every alpha, eps > 0
(the solver may still fail at extreme values: the gains grow with alpha and 1 / eps).

The feasible set holds many gains; the paper's objective (CVX) is not stated. Ours, stated, by
`objective` (the first two with the normalisation X = P^-1 >= I of the synthesis):
  min-gain    minimise kappa >= ||Y||^2 (then ||K|| = ||Y P|| <= sqrt(kappa)): the smallest gain
  min-bound   minimise lambda_max(X) (the largest lambda_min(P) of the synthesis, the smallest
              bound (35) at that P) subject to ||K|| <= gain_cap (K X K^T <= cap^2, X >= I)
  max-margin  maximise verification's margin t (below) over K, ||K|| <= gain_cap: t is not
              a convex function of K, so this is a local search (Nelder-Mead, from min-gain)
(Without a cap the bound objective drives the gains to 1e8 for a bound only 10 % smaller.)
Whatever the objective, the certificate reported is verification's for the gains found:
verification maximises lambda_min(P) for the given K, the tightest ultimate bound (35),
||x||^2 <= eps delta / (lambda_min(P) alpha), that (34) supports; strict inequalities are imposed
with a margin, W <= -MARGIN I.

That alone certifies gains at the solver's tolerance (max eig W = -1e-7 for every gain that is
feasible at all). The certificate's margin says how far inside it is: the largest t with P >= t I
and W <= -t I (`margin`; no other normalisation is needed, since W's block -eps I bounds t by
eps). Gains are called certified only when, besides, t / eps >= MARGIN_REL_MIN: Table 2's at
alpha 0.89, eps 0.05 have t = 0.0122 (t / eps = 0.24), the synthesised (9.27, 11.12) t = 0.0046;
at alpha 3.6 Table 2's are feasible at 1e-7 but t / eps = 4e-5: not certified.

The semidefinite programs are tiny (2 x 2 and 4 x 4 blocks) and are handed to Clarabel directly
in its conic form (`_sdp`: minimise c^T x subject to F0 + sum x_i F_i >= 0), about a millisecond
each; cvxpy, whose import alone takes most of a second, states the same problems independently
in the tests (tests/test_lmi.py), which check that both give the same numbers.
"""
from __future__ import annotations

import math

import clarabel
import numpy as np
from scipy import sparse
from scipy.optimize import minimize

from fc.gaincheck import decay as _decay

A = np.array([[0.0, 1.0], [0.0, 0.0]])
MARGIN = 1e-7
SYNTH_MARGIN = 1e-3   # synthesis keeps clear of the boundary so that verification has slack
PMAX = 1e6    # bound on P (and on X) that keeps an infeasible problem from running away
MARGIN_REL_MIN = 1e-3   # a certificate's margin t / eps below this is the solver's tolerance, not a proof
GAIN_CAP = 100.0        # ||K|| cap of the min-bound and max-margin objectives
GAMMA = 0.1             # reach time (36): V within a factor 1 + GAMMA of its limit eps delta / alpha
CERTIFIED_RULE = ("max eig W < 0 and lambda_min(P) > 0 at the P of the largest lambda_min, and the "
                  f"margin t / eps >= {MARGIN_REL_MIN:g}, t the largest with P >= t I, W <= -t I")
OBJECTIVES = {
    "min-gain": "minimise kappa >= ||Y||^2 with X = P^-1 >= I (smallest gain)",
    "min-bound": "minimise lambda_max(X), X = P^-1 >= I, with ||K|| <= gain cap (smallest bound (35) "
                 "at the synthesis P)",
    "max-margin": "maximise verification's margin t over K with ||K|| <= gain cap (a local search, "
                  "Nelder-Mead from the min-gain gains; t is not convex in K)",
}
REACH_RULE = (f"eq. (36): the time after which V = x^T P x stays within 1 + gamma (gamma = {GAMMA:g}) "
              "of its limit eps delta / alpha, from V(0) = lambda_max(P) ||x(0)||^2")

_E = (np.array([[1.0, 0.0], [0.0, 0.0]]), np.array([[0.0, 1.0], [1.0, 0.0]]),
      np.array([[0.0, 0.0], [0.0, 1.0]]))      # the basis of the symmetric 2 x 2 variables
_I2, _I4, _Z2 = np.eye(2), np.eye(4), np.zeros((2, 2))
_R2 = math.sqrt(2.0)
_STATUS = {"Solved": "optimal", "AlmostSolved": "optimal_inaccurate",
           "PrimalInfeasible": "infeasible", "AlmostPrimalInfeasible": "infeasible_inaccurate",
           "DualInfeasible": "unbounded", "AlmostDualInfeasible": "unbounded_inaccurate"}


class LmiError(ValueError):
    """Bad inputs (non-positive alpha or eps, non-finite gains, ...)."""


def _check(alpha, eps):
    for name, v in (("alpha", alpha), ("eps", eps)):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0:
            raise LmiError(f"{name} must be a finite number > 0, got {v!r}")


def _check_q(q):
    if isinstance(q, bool) or not isinstance(q, (int, float)) or not math.isfinite(q) or q == 0:
        raise LmiError(f"q must be a finite non-zero number, got {q!r}")


def _check_gains(k1, k2):
    for name, v in (("k1", k1), ("k2", k2)):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise LmiError(f"{name} must be a finite number, got {v!r}")


def _B(q):
    return np.array([[0.0], [float(q)]])


def _acl(k1, k2, q):
    return A - _B(q) @ np.array([[k1, k2]], dtype=float)


def _svec(M):
    """Clarabel's PSD triangle: the upper triangle by columns, off-diagonals times sqrt(2)."""
    n = M.shape[0]
    return np.array([M[i, j] * (1.0 if i == j else _R2) for j in range(n) for i in range(j + 1)])


def _sdp(c, lmis, lin=()):
    """Minimise c^T x subject to F0 + sum_i x_i F_i >= 0 for each (F0, [F_1 .. F_n]) in lmis and
    g^T x <= h for each (g, h) in lin. Returns (status, x or None); status as cvxpy names them."""
    n = len(c)
    rows, b, cones = [], [], []
    if lin:
        for g, h in lin:
            rows.append(np.asarray(g, float))
            b.append(float(h))
        cones.append(clarabel.NonnegativeConeT(len(lin)))
    for F0, Fs in lmis:                 # s = b - A x = svec(F0 + sum x_i F_i) in the PSD cone
        rows.extend(np.stack([-_svec(F) for F in Fs], axis=1))
        b.extend(_svec(F0))
        cones.append(clarabel.PSDTriangleConeT(F0.shape[0]))
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    solver = clarabel.DefaultSolver(sparse.csc_matrix((n, n)), np.asarray(c, float),
                                    sparse.csc_matrix(np.array(rows)), np.array(b), cones, settings)
    sol = solver.solve()
    name = str(sol.status).rsplit(".", 1)[-1]
    status = _STATUS.get(name, name.lower())
    return status, (np.array(sol.x) if status in ("optimal", "optimal_inaccurate") else None)


def _sym(x):
    return np.array([[x[0], x[1]], [x[1], x[2]]])


def decay_check(k1: float, k2: float, alpha: float, q: float = 1.0) -> dict:
    """(34) holds for some P iff every pole of A - B K has real part < -alpha / 2 (module
    docstring): the decay of the slowest pole, the slack against alpha / 2, the verdict. Plain
    arithmetic (the FC's pre-arm check); for any eps."""
    decay = _decay(q * k1, q * k2)
    slack = decay - alpha / 2.0
    return {"decay": decay, "slack": slack, "ok": bool(slack > 0)}


def w_matrix(P, K, alpha, eps, q=1.0):
    """The matrix W of eq. (34) for given P and K."""
    P = np.asarray(P, float)
    K = np.asarray(K, float).reshape(1, 2)
    Acl = A - _B(q) @ K
    top = P @ Acl + Acl.T @ P + alpha * P
    return np.block([[top, P], [P, -eps * np.eye(2)]])


def ultimate_bound_sq(eps: float, delta: float, min_eig_P: float, alpha: float) -> float:
    """Eq. (35): ||x||^2 <= eps delta / (lambda_min(P) alpha) for ||zeta||^2 <= delta."""
    return eps * delta / (min_eig_P * alpha) if min_eig_P > 0 else math.inf


def reach_time(alpha: float, eps: float, delta: float, V0: float, gamma: float = GAMMA) -> float:
    """Eq. (36), T = (1/alpha) ln((alpha V0 - eps delta) / (eps delta gamma)): from (46), the
    time after which V stays within a factor 1 + gamma of its limit eps delta / alpha; 0 if it
    starts there, inf for delta = 0 (the limit 0 is reached only asymptotically)."""
    lim = eps * delta / alpha
    if V0 <= (1.0 + gamma) * lim:
        return 0.0
    if lim <= 0:
        return math.inf
    return math.log((alpha * V0 - eps * delta) / (eps * delta * gamma)) / alpha


def certificate(P, K, alpha, eps, q=1.0, delta=1.0, x0=1.0) -> dict:
    """Numbers that certify (34) for P, K: eigenvalues, ultimate bound per delta, reach time."""
    W = w_matrix(P, K, alpha, eps, q)
    lw = float(np.max(np.linalg.eigvalsh(0.5 * (W + W.T))))
    ev = np.linalg.eigvalsh(np.asarray(P, float))
    lp, lmax = float(ev[0]), float(ev[-1])
    Acl = A - _B(q) @ np.asarray(K, float).reshape(1, 2)
    return {"max_eig_W": lw, "min_eig_P": lp, "max_eig_P": lmax, "holds": bool(lw < 0 and lp > 0),
            "closed_loop_poles": [complex(z) for z in np.linalg.eigvals(Acl)],
            "ultimate_bound_sq_per_delta": ultimate_bound_sq(eps, 1.0, lp, alpha),
            "ultimate_bound_sq": ultimate_bound_sq(eps, delta, lp, alpha),
            "delta": delta, "x0": x0, "reach_time": reach_time(alpha, eps, delta, lmax * x0 * x0),
            "reach_time_rule": REACH_RULE}


def margin(k1: float, k2: float, alpha: float, eps: float, q: float = 1.0):
    """The largest t with P >= t I and W <= -t I for these gains, and its P: (t, P); t = 0 (to
    the solver's tolerance) when (34) has no solution."""
    Acl = _acl(k1, k2, q)
    Wi = [np.block([[E @ Acl + Acl.T @ E + alpha * E, E], [E, _Z2]]) for E in _E]
    W0 = np.block([[_Z2, _Z2], [_Z2, -eps * _I2]])
    status, x = _sdp([0, 0, 0, -1.0], [
        (-W0, [-F for F in Wi] + [-_I4]),                # -W - t I >= 0
        (np.zeros((2, 2)), list(_E) + [-_I2]),           # P - t I >= 0
        (PMAX * _I2, [-E for E in _E] + [_Z2])])         # P <= PMAX I
    if x is None:
        return 0.0, None
    return max(float(x[3]), 0.0), _sym(x)


def _max_min_eig(Acl, alpha, eps, m):
    """The P with the largest lambda_min subject to W <= -m I, PMAX I >= P: (status, P or None)."""
    Wi = [np.block([[E @ Acl + Acl.T @ E + alpha * E, E], [E, _Z2]]) for E in _E]
    W0 = np.block([[_Z2, _Z2], [_Z2, -eps * _I2]])
    status, x = _sdp([0, 0, 0, -1.0], [
        (-W0 - m * _I4, [-F for F in Wi] + [np.zeros((4, 4))]),        # W <= -m I
        (np.zeros((2, 2)), list(_E) + [-_I2]),                         # P >= s I
        (PMAX * _I2, [-E for E in _E] + [_Z2])],                       # P <= PMAX I
        lin=[([0, 0, 0, -1.0], -MARGIN)])                              # s >= MARGIN
    return status, (_sym(x) if x is not None else None)


def verify(k1: float, k2: float, alpha: float, eps: float, q: float = 1.0, delta: float = 1.0,
           x0: float = 1.0) -> dict:
    """Is (34) feasible in P for the given gains? The margin t first (`margin`), then the P of the
    largest lambda_min for the bound (35) with W <= -max(MARGIN, t / 1000) I, checked here with
    numpy (if it fails that check, again with t / 100 and t / 10; then the margin's P, which has
    W <= -t I, is the one reported)."""
    _check(alpha, eps)
    _check_q(q)
    _check_gains(k1, k2)
    Acl = _acl(k1, k2, q)
    dc = decay_check(k1, k2, alpha, q)
    out = {"alpha": alpha, "eps": eps, "q": q, "k1": k1, "k2": k2,
           "objective": "maximise lambda_min(P)", "decay": dc["decay"], "decay_slack": dc["slack"]}
    t, Pm = margin(k1, k2, alpha, eps, q)
    status, Pv = ("infeasible", None)
    if Pm is not None and t > 0:
        for share in (1e-3, 1e-2, 1e-1):    # a larger slack if the solver's P fails the check
            status, Pv = _max_min_eig(Acl, alpha, eps, max(MARGIN, share * t))
            if Pv is not None and certificate(Pv, [k1, k2], alpha, eps, q)["holds"]:
                break
            Pv = None
        if Pv is None and certificate(Pm, [k1, k2], alpha, eps, q)["holds"]:
            status, Pv = "optimal (the margin's P)", Pm
    out["status"] = status
    if Pv is None:
        out["certified"] = False
        out["margin"], out["margin_rel"] = t, t / eps
        out["why_not"] = (f"the slowest closed-loop pole decays at {dc['decay']:.4g} /s, not faster "
                          f"than alpha / 2 = {alpha / 2:.4g} /s: (34) has no solution" if not dc["ok"]
                          else f"the solver found no P that satisfies (34) when checked ({status})")
        return out
    cert = certificate(Pv, [k1, k2], alpha, eps, q, delta, x0)
    ok = bool(cert["holds"]) and t / eps >= MARGIN_REL_MIN
    out.update({"certified": ok, "P": Pv.tolist(), **cert, "margin": t, "margin_rel": t / eps,
                "margin_P": Pm.tolist(), "certified_rule": CERTIFIED_RULE})
    if not ok:
        out["why_not"] = (f"(34) holds only at the solver's tolerance: margin t / eps = {t / eps:.2g} "
                          f"< {MARGIN_REL_MIN:g}")
    return out


def synthesize(alpha: float, eps: float, q: float = 1.0, objective: str = "min-gain",
               gain_cap: float = GAIN_CAP, delta: float = 1.0, x0: float = 1.0) -> dict:
    """Gains K = [k1, k2] for (34) by the objective named (see above), with verification's
    certificate for them."""
    _check(alpha, eps)
    _check_q(q)
    if objective not in OBJECTIVES:
        raise LmiError(f"unknown objective {objective!r}; known: {', '.join(OBJECTIVES)}")
    if not (isinstance(gain_cap, (int, float)) and math.isfinite(gain_cap) and gain_cap > 0):
        raise LmiError(f"the gain cap must be a finite number > 0, got {gain_cap!r}")
    B = _B(q)
    # variables: X (3), Y (2), then one scalar: kappa, tau or m
    Mx = [A @ E + E @ A.T + alpha * E for E in _E]
    My = [-(B @ e) - (B @ e).T for e in (np.array([[1.0, 0.0]]), np.array([[0.0, 1.0]]))]
    M0 = _I2 / eps
    big = lambda F: np.pad(F, ((0, 1), (0, 1)))                        # noqa: E731 (2x2 in a 3x3)
    Yr = [np.zeros((3, 3)) for _ in range(2)]
    for j in range(2):
        Yr[j][2, j] = Yr[j][j, 2] = 1.0
    lmis = [(-_I2, list(_E) + [_Z2, _Z2, _Z2]),                        # X >= I
            (PMAX * _I2, [-E for E in _E] + [_Z2, _Z2, _Z2])]          # X <= PMAX I
    lmis.append((-M0 - SYNTH_MARGIN * _I2, [-F for F in Mx] + [-F for F in My] + [_Z2]))
    c = [0, 0, 0, 0, 0, 1.0]
    if objective in ("min-gain", "max-margin"):       # [[kappa, Y], [Y^T, I]] >= 0
        Yk = [np.zeros((3, 3)) for _ in range(2)]
        for j in range(2):
            Yk[j][0, j + 1] = Yk[j][j + 1, 0] = 1.0
        K0 = np.zeros((3, 3))
        K0[1:, 1:] = _I2
        Kk = np.zeros((3, 3))
        Kk[0, 0] = 1.0
        lmis.append((K0, [np.zeros((3, 3))] * 3 + Yk + [Kk]))
    else:                                             # [[X, Y^T], [Y, cap^2]] >= 0: K X K^T <= cap^2
        C0 = np.zeros((3, 3))
        C0[2, 2] = gain_cap ** 2
        lmis.append((C0, [big(E) for E in _E] + Yr + [np.zeros((3, 3))]))
        if objective == "min-bound":                  # tau I - X >= 0
            lmis.append((_Z2, [-E for E in _E] + [_Z2, _Z2, _I2]))
    status, x = _sdp(c, lmis)
    out = {"alpha": alpha, "eps": eps, "q": q, "status": status, "objective_name": objective,
           "objective": OBJECTIVES[objective]}
    if objective != "min-gain":
        out["gain_cap"] = gain_cap
    if x is None:
        out["feasible"] = False
        out["why_not"] = f"the solver found no gain ({status})"
        return out
    Xv = _sym(x)
    K = (x[3:5] @ np.linalg.inv(Xv)).ravel()
    if objective == "max-margin":
        K, out["search"] = _max_margin(K, alpha, eps, q, gain_cap)
    # the certificate reported is verify()'s: the P with the largest lambda_min for this K
    v = verify(float(K[0]), float(K[1]), alpha, eps, q, delta, x0)
    out.update({k: v[k] for k in v if k not in ("objective", "status", "certified")})
    out["gain_norm"] = float(np.hypot(K[0], K[1]))
    out["certificate_status"] = v["status"]
    out["feasible"] = bool(v["certified"])
    return out


def _max_margin(K, alpha, eps, q, cap):
    """Local search of the K with the largest margin t, ||K|| <= cap, from K."""
    K = np.asarray(K, float)
    if np.hypot(*K) > cap:
        K = K * (cap / np.hypot(*K))

    def f(k):
        n = math.hypot(k[0], k[1])
        if n > cap or not (k[0] > 0 and k[1] > 0):
            return 1.0 + n
        return -margin(float(k[0]), float(k[1]), alpha, eps, q)[0]

    r = minimize(f, K, method="Nelder-Mead", options={"xatol": 1e-4, "fatol": 1e-7, "maxfev": 400})
    best = r.x if r.fun <= f(K) else K
    return best, {"evaluations": int(r.nfev), "start": K.tolist()}


def _point(r, keep_P=False) -> dict:
    """The numbers of one certificate that a design map keeps."""
    keys = ("feasible", "certified", "status", "k1", "k2", "gain_norm", "margin", "margin_rel",
            "min_eig_P", "max_eig_W", "ultimate_bound_sq", "ultimate_bound_sq_per_delta",
            "reach_time", "decay", "decay_slack", "why_not")
    out = {k: r[k] for k in keys if k in r}
    if keep_P and "P" in r:
        out["P"] = r["P"]
    return out


def design_map(alphas, epss, systems: dict, gains: dict | None = None, objective: str = "min-gain",
               gain_cap: float = GAIN_CAP, delta: float = 1.0, x0: float = 1.0, progress=None) -> dict:
    """The alpha-eps design space. systems: {name: q}, each synthesised at every point (one
    synthesis per distinct q); gains: {name: (k1, k2, q)}, each verified at every point. Returns
    {"alphas", "epss", "synthesis": {name: [[point for eps] for alpha]}, "verification": ...}."""
    alphas, epss = [float(a) for a in alphas], [float(e) for e in epss]
    for a in alphas:
        _check(a, 1.0)
    for e in epss:
        _check(1.0, e)
    gains = gains or {}
    synth = {n: [[None] * len(epss) for _ in alphas] for n in systems}
    ver = {n: [[None] * len(epss) for _ in alphas] for n in gains}
    total, done = len(alphas) * len(epss), 0
    for i, a in enumerate(alphas):
        for j, e in enumerate(epss):
            cache = {}
            for n, q in systems.items():
                if q not in cache:
                    cache[q] = _point(synthesize(a, e, q, objective, gain_cap, delta, x0))
                synth[n][i][j] = cache[q]
            vc = {}
            for n, (k1, k2, q) in gains.items():
                if (k1, k2, q) not in vc:
                    vc[(k1, k2, q)] = _point(verify(k1, k2, a, e, q, delta, x0))
                ver[n][i][j] = vc[(k1, k2, q)]
            done += 1
            if progress:
                progress(done, total)
    return {"alphas": alphas, "epss": epss, "objective_name": objective,
            "objective": OBJECTIVES[objective], "gain_cap": gain_cap, "delta": delta, "x0": x0,
            "systems": {n: {"q": q} for n, q in systems.items()},
            "gains": {n: {"k1": k, "k2": kk, "q": q} for n, (k, kk, q) in gains.items()},
            "certified_rule": CERTIFIED_RULE, "reach_time_rule": REACH_RULE,
            "synthesis": synth, "verification": ver}
