"""Reliability round 3, through real processes where the case is about processes: the port-claim
folder private to its user, a session that is its simulator, the signing floor never below the
clock, stores that are files, external processes that die with their parent, `sitl --px4`
serving autopilot after autopilot, values bounded at entry."""
import os
import subprocess
import sys
import time

import pytest

from e2e_helpers import ROOT, env

CIRCLE = os.path.join(ROOT, "configs", "experiments", "paper_circle.yaml")


def _gcs(*args, timeout=120, **kw):
    return subprocess.run([sys.executable, "-m", "gcs", *args], capture_output=True, text=True, timeout=timeout,
                          env=dict(env(), **kw.pop("extra_env", {})), **kw)


@pytest.mark.process
def test_a_port_claim_folder_that_is_not_this_users_own_is_refused_and_nothing_outside_it_deleted(tmp_path):
    """The defect: the claim folder replaced by another user's symlink made gcs delete every file
    older than 60 s in the folder it pointed to."""
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    victim = tmp_path / "victim"
    victim.mkdir()
    precious = victim / "precious"
    precious.write_text("keep me")
    old = time.time() - 3600
    os.utime(precious, (old, old))
    claims = tmp / f"quad-smc-sitl-ports-{os.getuid()}"
    claims.symlink_to(victim)
    p = _gcs("experiment", CIRCLE, "--duration", "2", "--controllers", "PD", "--out", str(tmp_path / "a"),
             extra_env={"TMPDIR": str(tmp)})
    assert p.returncode == 1, p.stdout + p.stderr
    assert "symbolic link" in p.stderr and "Traceback" not in p.stderr, p.stderr
    assert precious.read_text() == "keep me"
    claims.unlink()
    claims.mkdir(mode=0o755)
    os.chmod(claims, 0o755)                                         # not private
    p = _gcs("experiment", CIRCLE, "--duration", "2", "--controllers", "PD", "--out", str(tmp_path / "b"),
             extra_env={"TMPDIR": str(tmp)})
    assert p.returncode == 1 and "not private to this user" in p.stderr and "mode 0o755" in p.stderr, p.stderr


@pytest.mark.process
def test_a_port_search_among_claimed_ports_ends_with_its_reason(tmp_path):
    """The defect: a prepared folder with every port 20000-32767 claimed made gcs experiment spin
    for ever."""
    from gcs.link import launcher
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    claims = tmp / f"quad-smc-sitl-ports-{os.getuid()}"
    claims.mkdir(mode=0o700)
    hi = launcher._FLOOR if launcher._FLOOR and launcher._FLOOR - launcher.FIXED_LOW > 1000 else 65536
    for port in range(launcher.FIXED_LOW if hi < 65536 else 1024, hi):
        (claims / str(port)).touch()
    t0 = time.monotonic()
    p = _gcs("experiment", CIRCLE, "--duration", "2", "--controllers", "PD", "--out", str(tmp_path / "a"),
             extra_env={"TMPDIR": str(tmp)}, timeout=300)
    assert p.returncode == 1 and "no free UDP port on loopback after" in p.stderr, p.stderr[-2000:]
    assert "Traceback" not in p.stderr and time.monotonic() - t0 < 120
