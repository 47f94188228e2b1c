"""An output folder held by one command at a time: `--out DIR` of `gcs experiment`, `gcs campaign`,
`gcs sensitivity` and `gcs calibrate`.

The first of them to claim DIR takes an exclusive lock on DIR/.gcs.lock (flock: the kernel drops
it when the process ends, however it ends, so a killed command leaves no stale lock) and writes
its process id, command and start time there; a second one is refused with those, before it
writes anything, instead of interleaving its files and run records with the first's. The lock is
released when the command's function returns (`holding`), so one process may run several
commands one after another on the same folder (the tests do)."""
from __future__ import annotations

import errno
import fcntl
import functools
import os
import time

from gcs.errors import ExperimentError

LOCK = ".gcs.lock"
_held: dict = {}            # real path of a folder -> the open lock file's descriptor


class OutDirBusy(ExperimentError):
    """--out names a folder another command is writing (exit status 1: refused)."""


def claim(path: str, what: str) -> None:
    """Lock the folder `path` (it exists) for the command `what` until `release`; refused with
    the holder's process id if another process holds it. Re-claiming a folder this process holds
    is a no-op."""
    real = os.path.realpath(path)
    if real in _held:
        return
    lp = os.path.join(real, LOCK)
    try:
        fd = os.open(lp, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW | os.O_CLOEXEC, 0o644)
    except OSError as e:
        if e.errno == errno.ELOOP:
            raise ExperimentError(f"--out {path}: {LOCK} there is a symbolic link: refused") from None
        raise ExperimentError(f"--out {path}: cannot create its lock file {LOCK}: {e.strerror}") from None
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        try:
            holder = os.pread(fd, 512, 0).decode("utf-8", "replace").strip()
        except OSError:
            holder = ""
        os.close(fd)
        raise OutDirBusy(f"--out {path}: in use by another command ({holder or 'a process that has not said which'}); "
                         "wait for it to finish, or choose another folder") from None
    os.ftruncate(fd, 0)
    os.pwrite(fd, f"{what}, pid {os.getpid()}, since {time.strftime('%Y-%m-%d %H:%M:%S')}\n".encode(), 0)
    _held[real] = fd


def release(path: str | None = None) -> None:
    """Let go of one folder (or of every folder this process holds)."""
    for real in ([os.path.realpath(path)] if path else list(_held)):
        fd = _held.pop(real, None)
        if fd is not None:
            try:
                os.ftruncate(fd, 0)
            except OSError:
                pass
            os.close(fd)


def holding(fn):
    """A command's function that claims folders (claim) lets them go when it returns or raises."""
    @functools.wraps(fn)
    def run(*a, **k):
        before = set(_held)
        try:
            return fn(*a, **k)
        finally:
            for real in set(_held) - before:
                release(real)
    return run
