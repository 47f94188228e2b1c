import json
import subprocess
import sys

import numpy as np
import pytest

from gcs.design.lmi import LmiError, synthesize, verify, w_matrix


def test_table2_gains_are_certified():
    r = verify(11.0762, 7.9104, 0.89, 0.05)
    assert r["certified"]
    # independent check of the certificate
    W = w_matrix(r["P"], [11.0762, 7.9104], 0.89, 0.05)
    assert np.max(np.linalg.eigvalsh(W)) < 0
    assert np.min(np.linalg.eigvalsh(np.array(r["P"]))) > 0


def test_table2_gains_fail_at_large_alpha():
    # READING.md: Table 2 stays feasible up to alpha of about 3.6
    assert verify(11.0762, 7.9104, 3.4, 0.05)["certified"]
    assert not verify(11.0762, 7.9104, 3.9, 0.05)["certified"]


def test_synthesis_gives_certified_stable_gains():
    r = synthesize(0.89, 0.05)
    assert r["feasible"]
    K = [r["k1"], r["k2"]]
    W = w_matrix(r["P"], K, 0.89, 0.05)
    assert np.max(np.linalg.eigvalsh(W)) < 0
    A = np.array([[0, 1], [-K[0], -K[1]]])
    assert np.all(np.linalg.eigvals(A).real < -0.89 / 2)   # decay at least alpha / 2 in V
    assert r["ultimate_bound_sq_per_delta"] == pytest.approx(0.05 / (r["min_eig_P"] * 0.89))


def test_infeasible_and_invalid():
    assert not synthesize(1000.0, 1e-4)["feasible"]
    assert not verify(1.0, 0.1, 0.89, 0.05)["certified"]
    for a, e in ((0, 0.05), (-1, 0.05), (0.89, 0), (float("nan"), 0.05)):
        with pytest.raises(LmiError):
            synthesize(a, e)


def _gcs(*args):
    return subprocess.run([sys.executable, "-m", "gcs", *args], capture_output=True, text=True,
                          timeout=120)


@pytest.mark.process
def test_cli_synth_json():
    p = _gcs("synth", "--alpha", "0.89", "--eps", "0.05", "--json")
    assert p.returncode == 0, p.stderr
    d = json.loads(p.stdout)
    assert set(d["subsystems"]) == {"z", "theta", "phi", "psi", "x", "y"}   # x, y: the outer loop
    for s in d["subsystems"].values():
        assert s["feasible"] and s["status"] == "optimal"
        assert {"k1", "k2", "P", "ultimate_bound_sq"} <= set(s)


@pytest.mark.process
def test_cli_verify_and_errors():
    p = _gcs("synth", "--verify", "11.0762", "7.9104", "--alpha", "0.89", "--eps", "0.05", "--json")
    assert p.returncode == 0 and all(s["certified"] for s in json.loads(p.stdout)["subsystems"].values())
    p = _gcs("synth", "--verify", "1", "0.1", "--alpha", "0.89", "--eps", "0.05")
    assert p.returncode == 1 and "not certified" in p.stderr and "Traceback" not in p.stderr
    p = _gcs("synth", "--alpha", "-1", "--eps", "0.05")
    assert p.returncode == 2 and "alpha" in p.stderr and "Traceback" not in p.stderr
    p = _gcs("synth", "--alpha", "1000", "--eps", "0.0001")
    assert p.returncode == 1 and "no certified gain" in p.stderr and "Traceback" not in p.stderr
    p = _gcs("synth", "--alpha", "abc", "--eps", "0.05")
    assert p.returncode == 2 and "Traceback" not in p.stderr


def test_certificates_have_a_margin_checked_without_the_synthesis_code():
    """The margin: the largest t with P >= t I and W <= -t I. Re-derived here with numpy alone at
    the P the solver returns: every eigenvalue of W at most -t, of P at least t."""
    import numpy as np
    from gcs.design.lmi import MARGIN_REL_MIN, margin
    t, P = margin(11.0762, 7.9104, 0.89, 0.05)
    assert t == pytest.approx(0.01225, abs=2e-4)                # Table 2
    Acl = np.array([[0.0, 1.0], [-11.0762, -7.9104]])
    P = np.array(P)
    W = np.block([[P @ Acl + Acl.T @ P + 0.89 * P, P], [P, -0.05 * np.eye(2)]])
    assert np.linalg.eigvalsh(W).max() <= -t * (1 - 1e-6) and np.linalg.eigvalsh(P).min() >= t * (1 - 1e-6)
    assert margin(9.27, 11.12, 0.89, 0.05)[0] == pytest.approx(0.0046, abs=2e-4)   # the synthesised gains
    r = verify(11.0762, 7.9104, 3.6, 0.05)        # feasible at the solver's tolerance only
    assert r["max_eig_W"] < 0 and not r["certified"] and r["margin_rel"] < MARGIN_REL_MIN
    assert "solver's tolerance" in r["why_not"] and "margin t / eps" in r["certified_rule"]
    assert margin(1.0, 0.1, 0.89, 0.05)[0] < 1e-8   # infeasible: no margin


# ------------------------------------------------------------------ the issue-13 workflow

def _cvxpy_margin(k1, k2, alpha, eps, q=1.0):
    """The margin problem stated independently with cvxpy (not the project's code)."""
    import cvxpy as cp
    Acl = np.array([[0.0, 1.0], [-q * k1, -q * k2]])
    P = cp.Variable((2, 2), symmetric=True)
    t = cp.Variable()
    W = cp.bmat([[P @ Acl + Acl.T @ P + alpha * P, P], [P, -eps * np.eye(2)]])
    cp.Problem(cp.Maximize(t), [0.5 * (W + W.T) << -t * np.eye(4), P >> t * np.eye(2),
                                P << 1e6 * np.eye(2)]).solve(solver=cp.CLARABEL)
    return float(t.value)


def _cvxpy_min_gain(alpha, eps, q=1.0):
    import cvxpy as cp
    A = np.array([[0.0, 1.0], [0.0, 0.0]])
    B = np.array([[0.0], [q]])
    X = cp.Variable((2, 2), symmetric=True)
    Y = cp.Variable((1, 2))
    kap = cp.Variable()
    M = A @ X - B @ Y + X @ A.T - Y.T @ B.T + alpha * X + np.eye(2) / eps
    cp.Problem(cp.Minimize(kap), [0.5 * (M + M.T) << -1e-3 * np.eye(2), X >> np.eye(2),
                                  cp.bmat([[cp.reshape(kap, (1, 1), order="F"), Y], [Y.T, np.eye(2)]]) >> 0]
               ).solve(solver=cp.CLARABEL)
    return (Y.value @ np.linalg.inv(X.value)).ravel()


@pytest.mark.parametrize("k", [(11.0762, 7.9104), (9.26577, 11.1155), (2.0, 2.4), (50.0, 3.0)])
def test_the_direct_solver_agrees_with_cvxpy(k):
    from gcs.design.lmi import margin
    assert margin(*k, 0.89, 0.05)[0] == pytest.approx(_cvxpy_margin(*k, 0.89, 0.05), rel=1e-4, abs=1e-7)


def test_the_synthesis_agrees_with_cvxpy_and_the_physical_form_is_the_same_loop():
    r = synthesize(0.89, 0.05)
    assert [r["k1"], r["k2"]] == pytest.approx(list(_cvxpy_min_gain(0.89, 0.05)), rel=1e-3)
    rp = synthesize(0.89, 0.05, q=1 / 1.2)
    assert [rp["k1"], rp["k2"]] == pytest.approx(list(_cvxpy_min_gain(0.89, 0.05, 1 / 1.2)), rel=1e-3)
    # B = [0, q], K physical is the loop of B = [0, 1], q K: the same certificate
    v = verify(rp["k1"] / 1.2, rp["k2"] / 1.2, 0.89, 0.05)
    assert v["margin"] == pytest.approx(rp["margin"], rel=1e-4)


def test_feasibility_is_exactly_the_decay_test():
    """(34) has a solution iff every closed-loop pole decays faster than alpha / 2, whatever eps."""
    from gcs.design.lmi import decay_check
    rng = np.random.default_rng(3)
    n = 0
    for _ in range(60):
        k1, k2 = rng.uniform(0.1, 40), rng.uniform(0.1, 20)
        alpha, eps = rng.uniform(0.05, 6), 10 ** rng.uniform(-2, 0)
        d = decay_check(k1, k2, alpha)
        if abs(d["slack"]) < 0.03 * alpha:
            continue                        # too close to the boundary for the margin rule
        r = verify(k1, k2, alpha, eps)
        assert r["certified"] == d["ok"], (k1, k2, alpha, eps, r.get("why_not"))
        n += 1
    assert n > 40


def test_objectives_do_what_they_say():
    from gcs.design.lmi import OBJECTIVES
    g = synthesize(0.89, 0.05, objective="min-gain")
    b = synthesize(0.89, 0.05, objective="min-bound", gain_cap=100)
    m = synthesize(0.89, 0.05, objective="max-margin", gain_cap=50)
    for r in (g, b, m):
        assert r["feasible"] and r["objective"] == OBJECTIVES[r["objective_name"]]
    assert b["ultimate_bound_sq"] < g["ultimate_bound_sq"] and b["gain_norm"] <= 100 * (1 + 1e-6)
    assert m["margin"] > g["margin"] and m["gain_norm"] <= 50 * (1 + 1e-6)
    with pytest.raises(LmiError):
        synthesize(0.89, 0.05, objective="fastest")
    with pytest.raises(LmiError):
        synthesize(0.89, 0.05, objective="min-bound", gain_cap=-1)
    for bad in (float("inf"), True, "1", None):
        with pytest.raises(LmiError):
            verify(bad, 1.0, 0.89, 0.05)


def test_reach_time_of_eq36():
    import math
    from gcs.design.lmi import reach_time
    a, e, d, V0, g = 0.89, 0.05, 2.0, 3.0, 0.1
    T = reach_time(a, e, d, V0, g)
    lim = e * d / a
    assert (V0 - lim) * math.exp(-a * T) == pytest.approx(g * lim)          # from (46)
    assert T == pytest.approx(math.log((a * V0 - e * d) / (e * d * g)) / a)  # (36) as printed
    assert reach_time(a, e, d, 1.05 * lim, g) == 0.0
    assert reach_time(a, e, 0.0, V0, g) == math.inf


def test_design_map_and_its_region():
    from gcs.design.lmi import design_map
    m = design_map([0.5, 2.0, 3.9], [0.01, 0.1], {"n": 1.0},
                   {"t2": (11.0762, 7.9104, 1.0), "y": (2.0, 5.0, 1.0)}, delta=2.0)
    assert len(m["synthesis"]["n"]) == 3 and len(m["synthesis"]["n"][0]) == 2
    assert all(p["feasible"] for row in m["synthesis"]["n"] for p in row)
    # Table 2 certified for alpha < 3.64 at every eps; the paper's y gains only below 0.877
    assert [m["verification"]["t2"][i][0]["certified"] for i in range(3)] == [True, True, False]
    assert [m["verification"]["y"][i][1]["certified"] for i in range(3)] == [True, False, False]
    p = m["synthesis"]["n"][0][1]
    assert p["ultimate_bound_sq"] == pytest.approx(2.0 * p["ultimate_bound_sq_per_delta"])
    with pytest.raises(LmiError):
        design_map([0.0], [0.1], {"n": 1.0})


@pytest.mark.process
def test_cli_design_map(tmp_path):
    p = _gcs("synth", "--alpha", "0.5:3:3", "--eps", "0.01:0.1:2", "--out", str(tmp_path))
    assert p.returncode == 0, p.stderr
    assert "6 points" in p.stdout and "design_map.png" in p.stdout
    d = json.loads((tmp_path / "design_map.json").read_text())
    assert d["objective_name"] == "min-gain" and len(d["alphas"]) == 3 and len(d["epss"]) == 2
    assert (tmp_path / "design_map.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    for args in (["--alpha", "3:1:4", "--eps", "0.05"], ["--alpha", "0.5:1", "--eps", "0.05"],
                 ["--alpha", "0.89", "--eps", "0.05", "--objective", "best"],
                 ["--alpha", "0.89", "--eps", "0.05", "--gain-cap", "-3"],
                 ["--alpha", "0.89", "--eps", "0.05", "--delta-from", str(tmp_path / "nothing")],
                 ["--alpha", "0.5:1:2", "--eps", "0.05", "--verify", "1", "2"],
                 ["--alpha", "0.5:1:2", "--eps", "0.05", "--gains", str(tmp_path / "design_map.json")]):
        p = _gcs("synth", *args, "--out", str(tmp_path / "x"))
        assert p.returncode == 2 and "Traceback" not in p.stderr, (args, p.stderr)


@pytest.mark.process
def test_cli_objectives_and_measured_delta(tmp_path):
    from sitl.truthlog import DTYPE
    rows = np.zeros(5, DTYPE)
    rows["delta_z"] = [0, 0.8, -1.6, 0, 0]          # N: max (1.6 / 1.6)^2 = 1
    np.save(tmp_path / "PD.truth.npy", rows)
    p = _gcs("synth", "--alpha", "0.89", "--eps", "0.05", "--objective", "min-bound", "--json",
             "--delta-from", str(tmp_path))
    assert p.returncode == 0, p.stderr
    d = json.loads(p.stdout)
    assert d["delta"] == pytest.approx(1.0) and "measured" in d["delta_source"]
    assert d["objective_name"] == "min-bound" and set(d["subsystems"]) == {"z", "theta", "phi", "psi", "x", "y"}
    z = d["subsystems"]["z"]
    assert z["reach_time"] > 0 and z["ultimate_bound_sq"] == pytest.approx(z["ultimate_bound_sq_per_delta"])


def test_synth_says_what_it_was_given_and_the_set_its_gains_belong_to():
    """The defect: `gcs synth --verify 12 7.9104` printed "delta = 1 (given (--delta))" with no
    --delta given, and nothing on how Table 2's gains relate to what the synthesis returns."""
    from cli_inprocess import call
    p = call("gcs", "synth", "--verify", "12", "7.9104", "--alpha", "0.89", "--eps", "0.05")
    assert p.returncode == 0, p.stderr
    assert "given (--delta)" not in p.stdout and "delta = 1 (no --delta given: a unit bound" in p.stdout
    assert "k2 > 0.89 and k1 > 0.445 (k2 - 0.445); these gains are one point of that set" in p.stdout
    p = call("gcs", "synth", "--verify", "12", "7.9104", "--alpha", "0.89", "--eps", "0.05", "--delta", "2")
    assert "delta = 2 (given (--delta))" in p.stdout
    p = call("gcs", "synth", "--alpha", "0.89", "--eps", "0.05")
    assert p.returncode == 0 and "Table 2's (11.0762, 7.9104) is another" in p.stdout
    p = call("gcs", "synth", "--alpha", "0.89", "--eps", "0.05", "--delta", "2", "--delta-from", "x")
    assert p.returncode == 2 and "give one" in p.stderr
    # the set stated is exact: a gain just inside it is certified, one just outside is not
    assert verify(2.0, 1.2, 0.89, 0.05)["certified"]
    assert not verify(0.445 * (0.95 - 0.445) * 0.99, 0.95, 0.89, 0.05)["certified"]
    assert not verify(5.0, 0.88, 0.89, 0.05)["certified"]
