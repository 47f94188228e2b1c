"""Bad input to the three commands: a clear message and exit status 2, never a traceback (the
convention of every command: 0 done, 1 the work failed or was refused, 2 bad usage or input).
Most cases run each command's main() in this process (tests/cli_inprocess.py: the same code, its
output captured, without seconds of imports per case); the test marked `process` runs one case
of each command as a real process, exit status and all."""
import os
import subprocess
import sys

import pytest
from cli_inprocess import call

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
EXP = os.path.join(ROOT, "configs", "experiments", "paper_circle.yaml")


def run(*args, timeout=60):
    """As a real process: python -m COMMAND ARGS..."""
    env = dict(os.environ, PYTHONPATH=ROOT)
    return subprocess.run([sys.executable, "-m", *args], capture_output=True, text=True,
                          env=env, timeout=timeout)


@pytest.mark.process
def test_each_command_as_a_process_refuses_with_status_2(tmp_path):
    _bad(run("gcs", "experiment", str(tmp_path / "nope.yaml"), "--out", str(tmp_path / "o")), 2, "cannot read")
    _bad(run("gcs", "campaign", EXP, "--out", str(tmp_path / "o"), "--seeds", "1-x"), 2, "gust seed")
    _bad(run("sitl", "--seed", "-3"), 2, "--seed -3")
    _bad(run("fc", "--no-storage", "--param", "Z_K1=-1"), 2, "Z_K1")


def _bad(p, code, text):
    assert p.returncode == code, p.stdout + p.stderr
    assert text in p.stderr
    assert "Traceback" not in p.stderr


def test_experiment_bad_configs(tmp_path):
    _bad(call("gcs", "experiment", str(tmp_path / "nope.yaml"), "--out", str(tmp_path / "o")), 2, "cannot read")
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: [unclosed\n")
    _bad(call("gcs", "experiment", str(bad), "--out", str(tmp_path / "o")), 2, "not valid YAML")
    bad.write_text(open(EXP).read().replace("controllers: [PD, DSMC, ISMC]", "controllers: [PD, LQR]"))
    _bad(call("gcs", "experiment", str(bad), "--out", str(tmp_path / "o")), 2, "unknown controller")
    bad.write_text(open(EXP).read().replace("sitl: ../sitl.yaml", f"sitl: {ROOT}/configs/missing.yaml"))
    _bad(call("gcs", "experiment", str(bad), "--out", str(tmp_path / "o")), 2, "cannot read sitl config")
    bad.write_text(open(EXP).read().replace("TLM_RATE: 50.0", "TLM_RATE: -3"))
    bad.write_text(bad.read_text().replace("sitl: ../sitl.yaml", f"sitl: {ROOT}/configs/sitl.yaml")
                   .replace("trajectory: ../", f"trajectory: {ROOT}/configs/")
                   .replace("file: ../gains", f"file: {ROOT}/configs/gains"))
    _bad(call("gcs", "experiment", str(bad), "--out", str(tmp_path / "o")), 2, "TLM_RATE")
    _bad(call("gcs", "experiment", EXP, "--out", str(tmp_path / "o"), "--controllers", "PD,XX"), 2,
         "unknown controller")
    _bad(call("gcs", "experiment", EXP, "--out", str(tmp_path / "o"), "--duration", "-5"), 2, "duration")


def test_sitl_and_fc_bad_arguments(tmp_path):
    cfg = tmp_path / "s.yaml"
    cfg.write_text("step: 0\n")
    _bad(call("sitl", "--config", str(cfg)), 2, "step")
    cfg.write_text("wind: {preset: storm}\n")
    _bad(call("sitl", "--config", str(cfg)), 2, "preset")
    cfg.write_text("vehicle: {coriolis: rigid}\n")
    _bad(call("sitl", "--config", str(cfg)), 2, "coriolis")
    _bad(call("sitl", "--fc", "tcp:1.2.3.4:5"), 2, "bad endpoint")
    _bad(call("fc", "--no-storage", "--param", "Z_K1=-1"), 2, "Z_K1")
    _bad(call("fc", "--no-storage", "--param", "NOPE=1"), 2, "unknown parameter")
    _bad(call("fc", "--no-storage", "--gcs", "udpout:127.0.0.1:0"), 2, "port")


def test_bad_input_is_status_2_everywhere(tmp_path):
    f = tmp_path / "a_file"
    f.write_text("x")
    _bad(call("gcs", "experiment", EXP, "--out", str(f)), 2, "exists and is not a directory")
    _bad(call("gcs", "campaign", EXP, "--out", str(f), "--seeds", "1", "--duration", "1"), 2,
         "exists and is not a directory")
    _bad(call("gcs", "experiment", EXP, "--out", str(tmp_path / "o"), "--duration", "nan"), 2, "duration")
    for d in ("-1", "nan", "0"):
        _bad(call("gcs", "analyze", str(f), "--duration", d), 2, "--duration")
    _bad(call("gcs", "analyze", str(tmp_path / "missing.tlog")), 2, "no such file")
    _bad(call("fc", "--no-storage", "--param", "Z_K1=abc"), 2, "'abc' is not a number")
    _bad(call("gcs", "launch", "--speed", "0"), 2, "--speed")
    _bad(call("gcs", "synth", "--alpha", "-1", "--eps", "0.05"), 2, "--alpha")
    _bad(call("gcs", "params", "load", str(tmp_path / "missing.params")), 2, "missing.params")


def test_absurd_sizes_and_values_are_status_2_with_their_names(tmp_path):
    """Seeds, durations and values that would take the machine's memory or a traceback before."""
    camp = os.path.join(ROOT, "configs", "campaigns", "paper_circle.yaml")
    out = str(tmp_path / "o")
    _bad(call("gcs", "campaign", camp, "--out", out, "--seeds", "1-1000000000"), 2, "at most 100000")
    for s in ("-3", "1e20", "1-x"):
        _bad(call("gcs", "campaign", camp, "--out", out, "--seeds", s), 2, "gust seed")
    _bad(call("gcs", "campaign", camp, "--out", out, "--seeds", "1", "--duration", "1e12"), 2, "--duration 1e+12 s")
    _bad(call("gcs", "experiment", EXP, "--out", out, "--duration", "1e12"), 2, "--duration 1e+12 s")
    _bad(call("gcs", "experiment", EXP, "--out", out, "--seed", "-3"), 2, "--seed -3")
    _bad(call("sitl", "--seed", "-3"), 2, "--seed -3")
    for v in ("1e39", "1e308", "-1e39"):
        _bad(call("fc", "--no-storage", "--param", f"Z_K1={v}"), 2, "Z_K1")
    gains = tmp_path / "g.yaml"
    gains.write_text("k:\n  z: [1e308, 2]\n")
    exp = tmp_path / "exp.yaml"
    exp.write_text(f"sitl: {ROOT}/configs/sitl.yaml\ntrajectory: {ROOT}/configs/trajectories/circle.yaml\n"
                   f"gains: {{file: [{ROOT}/configs/gains/table2.yaml, {gains}]}}\n")
    _bad(call("gcs", "experiment", str(exp), "--out", out), 2, "Z_K1")
    bomb = tmp_path / "bomb.yaml"
    lines = ['a: &a ["lol","lol","lol","lol","lol","lol","lol","lol","lol"]']
    lines += [f"{n}: &{n} [" + ",".join([f"*{m}"] * 9) + "]" for n, m in zip("bcdefghi", "abcdefgh")]
    bomb.write_text("\n".join(lines) + f"\ntitle: *i\nsitl: {ROOT}/configs/sitl.yaml\n")
    _bad(call("gcs", "experiment", str(bomb), "--out", out), 2, "alias")
    params = tmp_path / "p.params"
    params.write_text("Z_K1 nan\n")
    _bad(call("gcs", "params", "load", str(params)), 2, "p.params:1: Z_K1: 'nan' is not a finite number")
    fifo = tmp_path / "fifo.tlog"
    os.mkfifo(fifo)
    _bad(call("gcs", "analyze", str(fifo)), 2, "a FIFO")
    _bad(call("gcs", "analyze", "/dev/zero"), 2, "a device")
    _bad(call("gcs", "experiment", str(fifo), "--out", out), 2, "a FIFO")
