"""A command's refusal, run in the test's own process: `main(argv)` of gcs, sitl or fcu with its
stdout and stderr captured and its exit status returned, as subprocess.run would give them, for
the cases that end before anything starts (bad usage or input: exit 2). A process is seconds of
imports; this is milliseconds. Each command is still run as a real process by a few tests
(tests/test_cli_errors.py), and one that does not refuse as expected fails here instead of
flying: a process it would start is refused (tests/conftest.py) and SIGALRM ends it after
`timeout` seconds."""
import contextlib
import io
import signal
import subprocess

import fc.cli
import gcs.cli
import sitl.cli

MAINS = {"gcs": gcs.cli.main, "sitl": sitl.cli.main, "fc": fc.cli.main, "fcu": fc.cli.main}


class _Alarm(Exception):
    pass


def call(command, *args, timeout=30):
    """Run COMMAND ARGS... in this process; a CompletedProcess with returncode, stdout, stderr."""
    out, err = io.StringIO(), io.StringIO()

    def alarm(signum, frame):
        raise _Alarm(f"{command} {' '.join(args)} still running after {timeout} s")
    old = signal.signal(signal.SIGALRM, alarm)
    signal.alarm(timeout)
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            try:
                code = MAINS[command](list(args))
            except SystemExit as e:          # argparse's usage errors, sys.exit(...)
                code = e.code if isinstance(e.code, int) else (0 if e.code is None else 1)
                if not isinstance(e.code, int) and e.code is not None:
                    print(e.code, file=err)
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)
    return subprocess.CompletedProcess([command, *args], code or 0, out.getvalue(), err.getvalue())
