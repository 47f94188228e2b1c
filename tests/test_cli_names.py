"""Every command the README documents runs when typed in bash (and would in zsh): none is a shell
builtin or keyword, and each answers --help under its own name."""
import pytest
import os
import re
import subprocess
import sys

from e2e_helpers import ROOT

pytestmark = pytest.mark.process   # starts real processes (tests/conftest.py)

# zsh's builtins and reserved words (zshbuiltins(1), zshmisc(1)) that bash's `type` cannot tell us
ZSH = set("""- . : [ alias autoload bg bindkey break builtin bye cd chdir command compadd compgen
compset continue declare dirs disable disown echo emulate enable eval exec exit export false fc fg
float functions getln getopts hash history integer jobs kill let limit local log logout noglob popd
print printf pushd pushln pwd r read readonly rehash return sched set setopt shift source suspend test
times trap true ttyctl type typeset ulimit umask unalias unfunction unhash unlimit unset unsetopt vared
wait whence where which zcompile zformat zle zmodload zparseopts zstyle do done esac then elif else fi
for case if while function repeat time until select coproc nocorrect foreach end""".split())


def _scripts():
    text = open(os.path.join(ROOT, "pyproject.toml")).read()
    block = text.split("[project.scripts]", 1)[1].split("\n[", 1)[0]
    return [m.group(1) for m in re.finditer(r"^(\w[\w-]*)\s*=", block, re.M)]


def test_the_commands_are_no_shell_builtins_and_answer_help():
    names = _scripts()
    assert set(names) == {"sitl", "fcu", "gcs"}
    env = dict(os.environ, PATH=os.path.dirname(sys.executable) + os.pathsep + os.environ.get("PATH", ""))
    for name in names:
        assert name not in ZSH, name
        kind = subprocess.run(["bash", "-c", f"type -t {name}"], capture_output=True, text=True, env=env)
        assert kind.stdout.strip() == "file", (name, kind.stdout)
        h = subprocess.run(["bash", "-c", f"{name} --help"], capture_output=True, text=True, env=env, timeout=60)
        assert h.returncode == 0 and f"usage: {name}" in h.stdout, (name, h.stdout[:300], h.stderr[-300:])
    readme = open(os.path.join(ROOT, "README.md")).read()
    documented = set(re.findall(r"^\| `([a-z][\w-]*)[ `]", readme, re.M))   # the command table
    assert documented <= set(names), documented


def test_gcs_launch_says_where_its_parameters_are_stops_with_130_and_names_a_busy_port(tmp_path):
    """Ctrl-C ends `gcs launch` with 130, as every command; a second one on the same HIL port says
    which port and which option moves it, before starting anything; the parameter file is the
    environment's own (not one every clone shares), and said."""
    import signal
    import time
    from gcs.link.launcher import env, free_udp_port
    hil, g = free_udp_port(), free_udp_port()
    args = [sys.executable, "-m", "gcs", "launch", "--fast", "--hil-port", str(hil), "--gcs", f"udpout:127.0.0.1:{g}",
            "--storage", str(tmp_path / "fc.json")]
    p = subprocess.Popen(args, env=env(), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                         start_new_session=True)
    try:
        end = time.monotonic() + 60
        seen = ""
        while "lockstep running" not in seen and time.monotonic() < end:
            seen += p.stdout.readline()
        assert "lockstep running" in seen, seen
        assert f"parameters kept in {tmp_path / 'fc.json'}" in seen
        second = subprocess.run(args, env=env(), capture_output=True, text=True, timeout=60)
        assert second.returncode == 1 and f"UDP port {hil} (the HIL link)" in second.stderr
        assert "--hil-port" in second.stderr, second.stderr
        os.killpg(p.pid, signal.SIGINT)             # Ctrl-C in its terminal: the whole group
        assert p.wait(timeout=30) == 130
        rest = p.stdout.read()
        assert "Traceback" not in rest and "KeyboardInterrupt" not in rest, rest[-2000:]
        assert "sitl: stopped" in rest and "fcu: stopped" in rest, rest[-2000:]
    finally:
        if p.poll() is None:
            p.kill()
    from fc.cli import default_storage
    assert default_storage(1).startswith(sys.prefix) and "fc-sysid1.json" in default_storage(1)
