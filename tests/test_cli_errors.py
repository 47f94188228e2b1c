"""Bad input to the three commands: a clear message and a non-zero exit, never a traceback."""
import os
import subprocess
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
EXP = os.path.join(ROOT, "configs", "experiments", "paper_circle.yaml")


def run(*args, timeout=60):
    env = dict(os.environ, PYTHONPATH=ROOT)
    return subprocess.run([sys.executable, "-m", *args], capture_output=True, text=True,
                          env=env, timeout=timeout)


def _bad(p, code, text):
    assert p.returncode == code, p.stdout + p.stderr
    assert text in p.stderr
    assert "Traceback" not in p.stderr


def test_experiment_bad_configs(tmp_path):
    _bad(run("gcs", "experiment", str(tmp_path / "nope.yaml"), "--out", str(tmp_path / "o")), 1, "cannot read")
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: [unclosed\n")
    _bad(run("gcs", "experiment", str(bad), "--out", str(tmp_path / "o")), 1, "not valid YAML")
    bad.write_text(open(EXP).read().replace("controllers: [PD, DSMC, ISMC]", "controllers: [PD, LQR]"))
    _bad(run("gcs", "experiment", str(bad), "--out", str(tmp_path / "o")), 1, "unknown controller")
    bad.write_text(open(EXP).read().replace("sitl: ../sitl.yaml", f"sitl: {ROOT}/configs/missing.yaml"))
    _bad(run("gcs", "experiment", str(bad), "--out", str(tmp_path / "o")), 1, "cannot read sitl config")
    bad.write_text(open(EXP).read().replace("TLM_RATE: 50.0", "TLM_RATE: -3"))
    bad.write_text(bad.read_text().replace("sitl: ../sitl.yaml", f"sitl: {ROOT}/configs/sitl.yaml")
                   .replace("trajectory: ../", f"trajectory: {ROOT}/configs/")
                   .replace("file: ../gains", f"file: {ROOT}/configs/gains"))
    _bad(run("gcs", "experiment", str(bad), "--out", str(tmp_path / "o")), 1, "TLM_RATE")
    _bad(run("gcs", "experiment", EXP, "--out", str(tmp_path / "o"), "--controllers", "PD,XX"), 1,
         "unknown controller")
    _bad(run("gcs", "experiment", EXP, "--out", str(tmp_path / "o"), "--duration", "-5"), 1, "duration")


def test_sitl_and_fc_bad_arguments(tmp_path):
    cfg = tmp_path / "s.yaml"
    cfg.write_text("step: 0\n")
    _bad(run("sitl", "--config", str(cfg)), 2, "step")
    cfg.write_text("wind: {preset: storm}\n")
    _bad(run("sitl", "--config", str(cfg)), 2, "preset")
    cfg.write_text("vehicle: {coriolis: rigid}\n")
    _bad(run("sitl", "--config", str(cfg)), 2, "coriolis")
    _bad(run("sitl", "--fc", "tcp:1.2.3.4:5"), 2, "bad endpoint")
    _bad(run("fc", "--no-storage", "--param", "Z_K1=-1"), 2, "Z_K1")
    _bad(run("fc", "--no-storage", "--param", "NOPE=1"), 2, "unknown parameter")
    _bad(run("fc", "--no-storage", "--gcs", "udpout:127.0.0.1:0"), 2, "port")
