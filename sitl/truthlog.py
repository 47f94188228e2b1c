"""Full-rate truth log: a NumPy .npy file of a structured array, written as the run goes.

Rows are buffered and appended in blocks; the header is rewritten with the final row count when
the log is closed (and at every flush), so the file is a valid .npy that `numpy.load` reads at
any time, even if the process is killed between flushes (only the last block is lost then).
"""
from __future__ import annotations


import numpy as np

from fc.common.files import open_output

FIELDS = (["t", "t_flight"]
          + ["px", "py", "pz", "vx", "vy", "vz", "phi", "theta", "psi", "dphi", "dtheta", "dpsi"]
          + ["u_z", "tau_phi", "tau_theta", "tau_psi"]
          + ["gust_u", "gust_v", "gust_w", "delta_x", "delta_y", "delta_z"]
          + ["landed", "armed"])
DTYPE = np.dtype([(f, "<f8") for f in FIELDS])
# where each group starts in a row (the simulator's kernel writes rows by these names)
# kernel-constants: so fc/common/jit.py's cache fingerprint follows this file
ROW_T, ROW_TF, ROW_S, ROW_U, ROW_GUST, ROW_DELTA, ROW_LANDED, ROW_ARMED = (
    FIELDS.index(f) for f in ("t", "t_flight", "px", "u_z", "gust_u", "delta_x", "landed", "armed"))
ROW_LEN = len(FIELDS)
_HEADER_LEN = 2048  # bytes reserved for the .npy header (magic included)


def fields(n_rotors: int = 0) -> list:
    """The columns of a truth log: FIELDS, and for a rotor-level vehicle of n rotors each motor's
    command as applied (0..1; cmd_1 .. cmd_n, in the airframe's motor order) and each rotor's
    speed at t (w_1 .. w_n, rad/s)."""
    return (list(FIELDS) + [f"cmd_{i}" for i in range(1, n_rotors + 1)]
            + [f"w_{i}" for i in range(1, n_rotors + 1)])


def dtype(n_rotors: int = 0) -> np.dtype:
    return DTYPE if n_rotors == 0 else np.dtype([(f, "<f8") for f in fields(n_rotors)])


def rotor_count(d) -> int:
    """How many rotors a truth log's columns describe (0: the paper's vehicle)."""
    return sum(1 for f in d.dtype.names if f.startswith("cmd_"))


def _header(rows: int, dt=DTYPE) -> bytes:
    d = {"descr": np.lib.format.dtype_to_descr(dt), "fortran_order": False, "shape": (rows,)}
    text = repr(d).encode("latin1")
    pad = _HEADER_LEN - 10 - len(text) - 1
    if pad < 0:
        raise RuntimeError("truth log header does not fit")
    body = text + b" " * pad + b"\n"
    return b"\x93NUMPY\x01\x00" + len(body).to_bytes(2, "little") + body


class TruthLog:
    def __init__(self, path: str, every: int = 1, block: int = 5000, max_bytes: float = 2 ** 31,
                 log=print, n_rotors: int = 0):
        self.path = path
        self.dtype = dt = dtype(n_rotors)
        self.every = max(1, int(every))
        self.max_rows = int(max_bytes // dt.itemsize)   # bounded: a run left alone cannot fill the disk
        self.full = False
        self.log = log
        self.f = open_output(path, "truth log")     # a FIFO or a symlink there: refused
        self.f.write(_header(0, dt))
        self.rows = 0
        self.buf = np.zeros(block, dtype=dt).view("<f8").reshape(block, len(dt.names))
        self.n = 0
        self.k = 0

    def add(self, row):
        """row: a sequence of len(fields(n_rotors)) floats. Past max_bytes the log stops growing (said once)."""
        self.k += 1
        if (self.k - 1) % self.every or self.full:
            return
        if self.rows + self.n >= self.max_rows:
            self.full = True
            self.log(f"sitl: truth log {self.path} reached its limit of {self.max_rows} rows "
                     f"({self.max_rows * self.dtype.itemsize / 2 ** 20:.0f} MiB); no more rows are written")
            return
        self.buf[self.n] = row
        self.n += 1
        if self.n == len(self.buf):
            self.flush()

    def flush(self):
        if self.f is None:
            return
        if self.n:
            self.f.write(self.buf[:self.n].tobytes())
            self.rows += self.n
            self.n = 0
        pos = self.f.tell()
        self.f.seek(0)
        self.f.write(_header(self.rows, self.dtype))
        self.f.seek(pos)
        self.f.flush()

    def close(self):
        if self.f is not None:
            self.flush()
            self.f.close()
            self.f = None


def load(path: str, mmap: bool = False) -> np.ndarray:
    """The log's rows; mmap: mapped from the file, read as they are used (large logs)."""
    return np.load(path, mmap_mode="r" if mmap else None)
