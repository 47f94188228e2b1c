"""One command per output folder, and paths that mean what the shell means. The defects: two
experiments into one folder both wrote into it; `scripts/fly-paper --out X` took X relative to the
project's root, not to the shell's directory."""
import os
import subprocess
import sys

import pytest

from e2e_helpers import ROOT


def test_a_folder_is_held_while_its_command_runs_and_let_go_after(tmp_path):
    from gcs.config.experiment import make_out_dir
    from gcs.link import outdir
    seen = []

    @outdir.holding
    def command(path):
        make_out_dir(path, "gcs test")
        seen.append(open(os.path.join(path, outdir.LOCK)).read())
        make_out_dir(path, "gcs test")              # the same process again: held already, no refusal
        return 7
    assert command(str(tmp_path / "a")) == 7 and command(str(tmp_path / "a")) == 7      # let go in between
    assert seen[0].startswith(f"gcs test, pid {os.getpid()}, since ")
    assert open(os.path.join(tmp_path / "a", outdir.LOCK)).read() == ""        # nothing held now
    (tmp_path / "b").mkdir()
    os.symlink("/dev/null", tmp_path / "b" / outdir.LOCK)
    with pytest.raises(outdir.ExperimentError, match="symbolic link"):
        outdir.claim(str(tmp_path / "b"), "gcs test")


_HOLD = """
import sys, time
from gcs.config.experiment import make_out_dir
make_out_dir(sys.argv[1], "gcs experiment")
print("held", flush=True)
time.sleep(60)
"""


@pytest.mark.process
def test_a_second_command_on_a_held_folder_is_refused_with_the_first_ones_pid(tmp_path):
    from cli_inprocess import call
    out = tmp_path / "runs"
    holder = subprocess.Popen([sys.executable, "-c", _HOLD, str(out)], stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "held"
        for argv in (["experiment", os.path.join(ROOT, "configs", "experiments", "paper_circle.yaml"), "--duration",
                      "2", "--controllers", "PD"],
                     ["campaign", os.path.join(ROOT, "configs", "campaigns", "paper_circle.yaml"), "--seeds", "1",
                      "--duration", "2", "--serial"],
                     ["sensitivity", os.path.join(ROOT, "configs", "sensitivity", "paper.yaml"), "--duration", "2",
                      "--seeds", "1", "--serial", "--morris-only"]):
            p = call("gcs", *argv, "--out", str(out))
            assert p.returncode == 1, (argv[0], p.stdout, p.stderr)
            assert f"in use by another command (gcs experiment, pid {holder.pid}, since" in p.stderr, p.stderr
        assert sorted(os.listdir(out)) == [".gcs.lock"]          # nothing written beside it
    finally:
        holder.kill()
        holder.wait()
    # the holder gone (killed: the kernel drops its lock), the folder is free
    from gcs.link import outdir
    outdir.claim(str(out), "gcs test")
    outdir.release(str(out))


@pytest.mark.process
def test_the_scripts_take_paths_from_the_shells_directory(tmp_path):
    """scripts/fly-paper writes results/ where it is run, and takes --out relative to there."""
    here = tmp_path / "elsewhere"
    here.mkdir()
    p = subprocess.run(["bash", os.path.join(ROOT, "scripts", "fly-paper"), "--duration", "1", "--controllers", "PD",
                        "--out", "mine"], cwd=here, capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stdout[-2000:] + p.stderr[-2000:]
    assert (here / "mine" / "report.md").exists() and not os.path.exists(os.path.join(ROOT, "mine"))
    assert f"output in mine" in p.stdout
