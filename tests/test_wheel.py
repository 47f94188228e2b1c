"""The project as a user installs it from a wheel: built from this tree, installed into a fresh
virtual environment (its dependencies taken from the test environment's site-packages by a .pth
line, so nothing is downloaded), and run from a folder outside the tree: every sub-package is
there, the configs are found where the wheel put them, and a short experiment flies through the
installed commands."""
import pytest
import json
import os
import subprocess
import sys
import sysconfig
import venv

from e2e_helpers import ROOT

pytestmark = pytest.mark.process   # starts real processes (tests/conftest.py)


def test_a_wheel_installs_everything_and_flies(tmp_path):
    wheels = tmp_path / "wheels"
    p = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(wheels), ROOT],
                       capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stderr[-3000:]
    whl = next(wheels.glob("quad_smc_sitl-*.whl"))
    env_dir = tmp_path / "fresh"
    venv.EnvBuilder(with_pip=True).create(env_dir)
    py = env_dir / "bin" / "python"
    site = subprocess.run([str(py), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                          capture_output=True, text=True, check=True).stdout.strip()
    # the dependencies (numpy, numba, pymavlink, ...) from this environment; not the project itself
    with open(os.path.join(site, "deps.pth"), "w") as f:
        f.write(sysconfig.get_paths()["purelib"] + "\n")
    p = subprocess.run([str(py), "-m", "pip", "install", "--no-deps", "--no-index", "-q", str(whl)],
                       capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr[-3000:]
    work = tmp_path / "elsewhere"
    work.mkdir()
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH",)}

    def run(*args, timeout=600):
        return subprocess.run(list(args), capture_output=True, text=True, cwd=str(work), env=env, timeout=timeout)
    p = run(str(py), "-c", "import fc, fc.common.files, fc.laws, fc.services, sitl.wind, gcs.analysis, json; "
            "from fc.common.files import configs_dir; "
            "print(json.dumps({'fc': fc.__file__, 'configs': configs_dir()}))")
    assert p.returncode == 0, p.stderr[-3000:]
    where = json.loads(p.stdout)
    assert where["fc"].startswith(str(env_dir)) and where["configs"].startswith(str(env_dir)), where
    configs = where["configs"]
    for f in ("sitl.yaml", "sitl_iris_sensors.yaml", "experiments/paper_circle.yaml",
              "experiments/iris_sensors_circle.yaml", "campaigns/paper_rose.yaml", "gains/table2.yaml",
              "trajectories/rose.yaml", "vehicles/iris.yaml", "airframes/jmavsim.params",
              "sensitivity/paper.yaml"):
        assert os.path.exists(os.path.join(configs, f)), f
    bin_ = env_dir / "bin"
    p = run(str(bin_ / "gcs"), "synth", "--verify", "11.0762", "7.9104", "--alpha", "0.89", "--eps", "0.05")
    assert p.returncode == 0 and "certified by (34)" in p.stdout, p.stdout + p.stderr
    for cmd in ("fcu", "sitl"):
        p = run(str(bin_ / cmd), "--help")
        assert p.returncode == 0 and "usage" in p.stdout
    p = run(str(bin_ / "gcs"), "experiment", os.path.join(configs, "experiments", "paper_circle.yaml"),
            "--out", "run", "--duration", "3", "--controllers", "PD")
    assert p.returncode == 0, p.stdout[-2000:] + p.stderr[-3000:]
    res = json.loads((work / "run" / "results.json").read_text())
    assert res["controllers"]["PD"]["exit_codes"] == {"sitl": 0, "fc": 0}
