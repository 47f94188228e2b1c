"""Files as the suite opens them (the I/O edge of storage, keys, configs and logs), so that no
path can hang a process, exhaust its memory or be turned against another file:

  read_regular   a whole small file (a config, a key, the parameter storage), up to a size;
                 only a regular file: a FIFO, a device or a directory is refused at once (opened
                 non-blocking, then checked), never waited on or read without end
  open_regular   the same check, for a large file read in chunks (a telemetry log)
  write_atomic   a file replaced in one step: the data go to a temporary file made in the same
                 folder with an unpredictable name (mkstemp: O_EXCL, so a planted symlink is
                 never followed), then renamed over the target; on any failure (a full disk)
                 the temporary file is removed and the target is as it was
  open_output    a log written as it grows (a .tlog, a truth log, a process's output): a symlink,
                 FIFO, device or directory at the path is refused, a regular file truncated
  open_append    a record appended to as it grows (a campaign's runs.jsonl), the same refusals
  replace_with   write_atomic for a writer of a file (pandas' to_parquet, numpy's save)
"""
from __future__ import annotations

import os
import stat
import tempfile


_UMASK = os.umask(0)
os.umask(_UMASK)


class FileError(OSError):
    """A path that is not a file this suite reads or writes (message says why)."""


def _kind(mode: int) -> str:
    if stat.S_ISFIFO(mode):
        return "a FIFO"
    if stat.S_ISCHR(mode) or stat.S_ISBLK(mode):
        return "a device"
    if stat.S_ISDIR(mode):
        return "a directory"
    if stat.S_ISSOCK(mode):
        return "a socket"
    return "not a regular file"


def _open_checked(path: str, flags: int, what: str, mode: int = 0o666) -> int:
    try:
        fd = os.open(path, flags | os.O_NONBLOCK, mode)
    except IsADirectoryError:
        raise FileError(f"{what} {path}: a directory, not a file") from None
    except OSError as e:
        if e.errno == 40:           # ELOOP: O_NOFOLLOW met a symlink
            raise FileError(f"{what} {path}: a symbolic link (refused: write to the file itself)") from None
        if e.errno == 6:            # ENXIO: a FIFO without a reader, opened to write
            raise FileError(f"{what} {path}: a FIFO, not a file") from None
        raise
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            raise FileError(f"{what} {path}: {_kind(st.st_mode)}, not a file")
        os.set_blocking(fd, True)
        return fd
    except BaseException:
        os.close(fd)
        raise


def open_regular(path: str, what: str = "file", follow: bool = True):
    """A regular file opened to read (binary), or FileError / OSError; follow=False refuses a
    symbolic link at the path too (a record the suite also writes: read what it would write)."""
    return os.fdopen(_open_checked(path, os.O_RDONLY | (0 if follow else os.O_NOFOLLOW), what), "rb")


def open_append(path: str, what: str = "record"):
    """A record file opened to append (text), created if need be: a symbolic link, FIFO, device
    or directory at the path is refused (FileError), never written through."""
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    return os.fdopen(_open_checked(path, os.O_WRONLY | os.O_CREAT | os.O_APPEND | os.O_NOFOLLOW, what, 0o666), "a")


def read_regular(path: str, max_bytes: int, what: str = "file") -> bytes:
    """The whole of a regular file of at most max_bytes, or FileError / OSError saying why not."""
    with open_regular(path, what) as f:
        data = f.read(max_bytes + 1)
    if len(data) > max_bytes:
        raise FileError(f"{what} {path}: over {max_bytes} bytes, too large for one")
    return data


def replace_with(path: str, write, fsync: bool = False) -> None:
    """path replaced in one step by what write(f) writes to f, a binary file: a temporary file
    made in the same folder by mkstemp (O_EXCL, an unpredictable name, so a planted file is never
    written through), with the target's mode (or a new file's), then renamed over the target; on
    any failure the temporary file is removed and the target is as it was."""
    d = os.path.dirname(os.path.abspath(path))
    os.makedirs(d, exist_ok=True)
    try:                                # the file's own mode, or a new file's (mkstemp's is 0600)
        mode = os.stat(path).st_mode & 0o777
    except OSError:
        mode = 0o666 & ~_UMASK
    fd, tmp = tempfile.mkstemp(dir=d, prefix=f".{os.path.basename(path)}.", suffix=".tmp")
    try:
        os.fchmod(fd, mode)
        with os.fdopen(fd, "wb") as f:
            write(f)
            f.flush()
            if fsync:
                os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise


def write_atomic(path: str, data: bytes, fsync: bool = True) -> None:
    """data as the new content of path, atomically (see the module's docstring)."""
    replace_with(path, lambda f: f.write(data), fsync=fsync)


def open_output(path: str, what: str = "log", mode: str = "wb"):
    """A log file created or truncated for writing (mode "wb" or "w"), or FileError / OSError."""
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    fd = _open_checked(path, os.O_WRONLY | os.O_CREAT | os.O_NOFOLLOW, what, 0o666)
    try:
        os.ftruncate(fd, 0)
    except BaseException:
        os.close(fd)
        raise
    return os.fdopen(fd, mode)


def configs_dir() -> str:
    """The configs/ folder: the checkout's (beside the packages), or an installed wheel's
    (PREFIX/share/quad-smc-sitl/configs)."""
    import sys
    here = os.path.join(os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))), "configs")
    if os.path.isdir(here):
        return here
    return os.path.join(sys.prefix, "share", "quad-smc-sitl", "configs")
