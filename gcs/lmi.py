"""Proposition 2: LMI synthesis and verification of PD-like gains, with cvxpy + Clarabel.

For the double integrator A = [[0, 1], [0, 0]], B = [0, q], condition (34)

    W = [[P (A - B K) + (A - B K)^T P + alpha P,  P],
         [P,                                     -eps I]]  < 0,    P > 0

is, by its Schur complement, P Acl + Acl^T P + alpha P + (1/eps) P^2 < 0 (the printed eq. (44)
has the wrong sign on P^2). With X = P^-1 and Y = K X this is linear (synthesis):

    A X - B Y + X A^T - Y^T B^T + alpha X + (1/eps) I < 0,    X > 0.

For given gains K, (34) is linear in P (verification).

The feasible set holds many gains; the paper's objective (CVX) is not stated. Ours, stated:
the smallest gain, minimise kappa subject to [[kappa, Y], [Y^T, I]] >= 0 (||Y||^2 <= kappa)
and X >= I, so that ||K|| = ||Y P|| <= sqrt(kappa). (Maximising lambda_min(P) instead, i.e.
minimising the ultimate bound (35) directly, drives the gains to 1e8 for a bound only 10 %
smaller: not a useful design.) Verification maximises lambda_min(P) for the given K, which gives
the tightest ultimate bound (35), ||x||^2 <= eps delta / (lambda_min(P) alpha), that the
certificate supports. Strict inequalities are imposed with a margin: W <= -margin I.

That alone certifies gains at the solver's tolerance (max eig W = -1e-7 for every gain that is
feasible at all, Table 2's included). The certificate's margin says how far inside it is: the
largest t with P >= t I and W <= -t I (`margin`; no other normalisation is needed, since W's block
-eps I bounds t by eps). Gains are called certified only when, besides, t / eps >= MARGIN_REL_MIN:
Table 2's at alpha 0.89, eps 0.05 have t = 0.0122 (t / eps = 0.24), the synthesised (9.27, 11.12)
t = 0.0046; at alpha 3.6 Table 2's are feasible at 1e-7 but t / eps = 4e-5: not certified.
"""
from __future__ import annotations

import math

import numpy as np

A = np.array([[0.0, 1.0], [0.0, 0.0]])
MARGIN = 1e-7
SYNTH_MARGIN = 1e-3   # synthesis keeps clear of the boundary so that verification has slack
PMAX = 1e6    # bound on P in verification: keeps an infeasible problem from running away
MARGIN_REL_MIN = 1e-3   # a certificate's margin t / eps below this is the solver's tolerance, not a proof
CERTIFIED_RULE = ("max eig W < 0 and lambda_min(P) > 0 at the P of the largest lambda_min, and the "
                  f"margin t / eps >= {MARGIN_REL_MIN:g}, t the largest with P >= t I, W <= -t I")


class LmiError(ValueError):
    """Bad inputs (non-positive alpha or eps, non-finite gains, ...)."""


def _check(alpha, eps):
    for name, v in (("alpha", alpha), ("eps", eps)):
        if not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0:
            raise LmiError(f"{name} must be a finite number > 0, got {v!r}")


def _B(q):
    return np.array([[0.0], [float(q)]])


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


def certificate(P, K, alpha, eps, q=1.0, delta=1.0) -> dict:
    """Numbers that certify (34) for P, K: eigenvalues, ultimate bound per delta, reach time."""
    W = w_matrix(P, K, alpha, eps, q)
    lw = float(np.max(np.linalg.eigvalsh(0.5 * (W + W.T))))
    lp = float(np.min(np.linalg.eigvalsh(P)))
    Acl = A - _B(q) @ np.asarray(K, float).reshape(1, 2)
    return {"max_eig_W": lw, "min_eig_P": lp, "holds": bool(lw < 0 and lp > 0),
            "closed_loop_poles": [complex(z) for z in np.linalg.eigvals(Acl)],
            "ultimate_bound_sq_per_delta": ultimate_bound_sq(eps, 1.0, lp, alpha),
            "ultimate_bound_sq": ultimate_bound_sq(eps, delta, lp, alpha)}


def _solve(prob):
    import cvxpy as cp
    try:
        prob.solve(solver=cp.CLARABEL)
    except cp.error.SolverError as e:
        return f"solver_error: {e}"
    return prob.status


def synthesize(alpha: float, eps: float, q: float = 1.0) -> dict:
    """Gains K = [k1, k2] and certificate P for (34), with the smallest gain (see above)."""
    _check(alpha, eps)
    if not math.isfinite(q) or q == 0:
        raise LmiError(f"q must be a finite non-zero number, got {q!r}")
    import cvxpy as cp
    B = _B(q)
    X = cp.Variable((2, 2), symmetric=True)
    Y = cp.Variable((1, 2))
    kappa = cp.Variable()
    I2 = np.eye(2)
    M = A @ X - B @ Y + X @ A.T - Y.T @ B.T + alpha * X + (1.0 / eps) * I2
    cons = [0.5 * (M + M.T) << -SYNTH_MARGIN * I2, X >> I2,
            cp.bmat([[cp.reshape(kappa, (1, 1), order="F"), Y], [Y.T, I2]]) >> 0]
    prob = cp.Problem(cp.Minimize(kappa), cons)
    status = _solve(prob)
    out = {"alpha": alpha, "eps": eps, "q": q, "status": status,
           "objective": "minimise kappa >= ||Y||^2 with X = P^-1 >= I (smallest gain)"}
    if status not in ("optimal", "optimal_inaccurate") or X.value is None:
        out["feasible"] = False
        return out
    Xv = 0.5 * (X.value + X.value.T)
    K = (Y.value @ np.linalg.inv(Xv)).ravel()
    # the certificate reported is verify()'s: the P with the largest lambda_min for this K
    v = verify(float(K[0]), float(K[1]), alpha, eps, q)
    out.update({k: v[k] for k in v if k not in ("objective", "status", "certified")})
    out["certificate_status"] = v["status"]
    out["feasible"] = bool(v["certified"])
    return out


def margin(k1: float, k2: float, alpha: float, eps: float, q: float = 1.0):
    """The largest t with P >= t I and W <= -t I for these gains, and its P: (t, P); t = 0 (to
    the solver's tolerance) when (34) has no solution."""
    import cvxpy as cp
    Acl = A - _B(q) @ np.array([[k1, k2]], dtype=float)
    P = cp.Variable((2, 2), symmetric=True)
    t = cp.Variable()
    I2 = np.eye(2)
    W = cp.bmat([[P @ Acl + Acl.T @ P + alpha * P, P], [P, -eps * I2]])
    prob = cp.Problem(cp.Maximize(t), [0.5 * (W + W.T) << -t * np.eye(4), P >> t * I2, P << PMAX * I2])
    status = _solve(prob)
    if status not in ("optimal", "optimal_inaccurate") or t.value is None:
        return 0.0, None
    return max(float(t.value), 0.0), 0.5 * (P.value + P.value.T)


def verify(k1: float, k2: float, alpha: float, eps: float, q: float = 1.0) -> dict:
    """Is (34) feasible in P for the given gains? Returns the certificate if so."""
    _check(alpha, eps)
    for name, v in (("k1", k1), ("k2", k2)):
        if not math.isfinite(v):
            raise LmiError(f"{name} must be finite, got {v!r}")
    import cvxpy as cp
    K = np.array([[k1, k2]], dtype=float)
    Acl = A - _B(q) @ K
    P = cp.Variable((2, 2), symmetric=True)
    s = cp.Variable()
    I2 = np.eye(2)
    top = P @ Acl + Acl.T @ P + alpha * P
    W = cp.bmat([[top, P], [P, -eps * I2]])
    cons = [0.5 * (W + W.T) << -MARGIN * np.eye(4), P >> s * I2, s >= MARGIN, P << PMAX * I2]
    prob = cp.Problem(cp.Maximize(s), cons)
    status = _solve(prob)
    out = {"alpha": alpha, "eps": eps, "q": q, "k1": k1, "k2": k2, "status": status,
           "objective": "maximise lambda_min(P)"}
    if status not in ("optimal", "optimal_inaccurate") or P.value is None:
        out["certified"] = False
        return out
    Pv = 0.5 * (P.value + P.value.T)
    cert = certificate(Pv, [k1, k2], alpha, eps, q)
    t, Pm = margin(k1, k2, alpha, eps, q)
    ok = bool(cert["holds"]) and t / eps >= MARGIN_REL_MIN
    out.update({"certified": ok, "P": Pv.tolist(), **cert, "margin": t, "margin_rel": t / eps,
                "margin_P": Pm.tolist() if Pm is not None else None, "certified_rule": CERTIFIED_RULE})
    if cert["holds"] and not ok:
        out["why_not"] = (f"(34) holds only at the solver's tolerance: margin t / eps = {t / eps:.2g} "
                          f"< {MARGIN_REL_MIN:g}")
    return out
