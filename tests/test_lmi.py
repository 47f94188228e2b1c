import json
import subprocess
import sys

import numpy as np
import pytest

from gcs.lmi import LmiError, synthesize, verify, w_matrix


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


def test_cli_synth_json():
    p = _gcs("synth", "--alpha", "0.89", "--eps", "0.05", "--json")
    assert p.returncode == 0, p.stderr
    d = json.loads(p.stdout)
    assert set(d["subsystems"]) == {"z", "theta", "phi", "psi"}
    for s in d["subsystems"].values():
        assert s["feasible"] and s["status"] == "optimal"
        assert {"k1", "k2", "P", "ultimate_bound_sq"} <= set(s)


def test_cli_verify_and_errors():
    p = _gcs("synth", "--verify", "11.0762", "7.9104", "--alpha", "0.89", "--eps", "0.05", "--json")
    assert p.returncode == 0 and all(s["certified"] for s in json.loads(p.stdout)["subsystems"].values())
    p = _gcs("synth", "--verify", "1", "0.1", "--alpha", "0.89", "--eps", "0.05")
    assert p.returncode == 1 and "not certified" in p.stderr and "Traceback" not in p.stderr
    p = _gcs("synth", "--alpha", "-1", "--eps", "0.05")
    assert p.returncode == 2 and "alpha" in p.stderr and "Traceback" not in p.stderr
    p = _gcs("synth", "--alpha", "1000", "--eps", "0.0001")
    assert p.returncode == 1 and "no gain" in p.stderr and "Traceback" not in p.stderr
    p = _gcs("synth", "--alpha", "abc", "--eps", "0.05")
    assert p.returncode == 2 and "Traceback" not in p.stderr


def test_certificates_have_a_margin_checked_without_the_synthesis_code():
    """The margin: the largest t with P >= t I and W <= -t I. Re-derived here with numpy alone at
    the P the solver returns: every eigenvalue of W at most -t, of P at least t."""
    import numpy as np
    from gcs.lmi import MARGIN_REL_MIN, margin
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
