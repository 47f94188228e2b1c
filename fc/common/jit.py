"""The JIT used by the 1 kHz kernels (physics, wind, controllers, trajectory, frames, codec).

Every kernel is written once, in plain-float Python that numba compiles: the simulator and the
FC processes call the compiled functions step by step, and the in-process runner
(gcs/runs/inprocess.py) compiles one loop around the very same functions. No fastmath: IEEE
arithmetic in the order written, the results equal plain Python's.

The cache. numba caches each compiled kernel keyed by its own source file only: a kernel that
calls a kernel of another file (control_step calls the laws, fc_exchange calls control_step)
is not recompiled when that other file changes, and would silently run the old code. So the
cache lives in a directory named by a fingerprint of every kernel source of the project (the
modules that define kernels, @kernel, or mark themselves as holding constants kernels read, and
of the plug-in modules named in QUAD_LAWS / QUAD_WIND_MODELS): any change to any of them
starts a fresh cache, compiled once (about 15 s), then loaded in a second. The directory is
$NUMBA_CACHE_DIR/<fingerprint> when that variable is set, else
$XDG_CACHE_HOME (~/.cache)/quad-smc-sitl/numba/<fingerprint>; the three newest are kept.

QUAD_NO_JIT=1 runs the same functions as plain Python (slow; for debugging and for checking
that the compiled and interpreted kernels agree).
"""
from __future__ import annotations

import hashlib
import importlib.util
import os
import shutil

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
PACKAGES = ("fc", "sitl", "gcs")
PLUGIN_VARS = ("QUAD_LAWS", "QUAD_WIND_MODELS")
MARK = b"kernel" + b"-constants"     # in a module whose constants kernels read (sitl/truthlog.py)
KEEP = 3


def plugin_modules(var: str) -> list:
    """Module names listed in a plug-in variable (comma separated)."""
    return [m.strip() for m in os.environ.get(var, "").split(",") if m.strip()]


def _kernel_sources() -> list:
    """Every project source that defines or feeds a kernel, and the plug-in modules' sources."""
    out = []
    for pkg in PACKAGES:
        for d, _, files in os.walk(os.path.join(ROOT, pkg)):
            for f in sorted(files):
                if f.endswith(".py"):
                    out.append(os.path.join(d, f))
    for var in PLUGIN_VARS:
        for name in plugin_modules(var):
            try:
                spec = importlib.util.find_spec(name)
            except (ImportError, ValueError):
                spec = None
            out.append(spec.origin if spec is not None and spec.origin else f"<missing {name}>")
    return out


def fingerprint() -> str:
    """16 hex digits naming the kernel sources as they are now (with numba's version)."""
    import numba
    h = hashlib.sha256(f"numba {numba.__version__}".encode())
    for path in _kernel_sources():
        h.update(os.path.relpath(path, ROOT).encode() + b"\0")
        try:
            with open(path, "rb") as f:
                data = f.read()
        except OSError:
            continue
        if path.startswith(ROOT) and b"@kernel" not in data and MARK not in data:
            continue            # no kernel here: its changes cannot make a compiled one stale
        h.update(data)
    return h.hexdigest()[:16]


def cache_dir() -> str:
    base = os.environ.get("NUMBA_CACHE_DIR") or os.path.join(
        os.environ.get("XDG_CACHE_HOME") or os.path.expanduser("~/.cache"), "quad-smc-sitl", "numba")
    return os.path.join(base, fingerprint())


def _prune(path: str):
    """Keep the KEEP most recently used fingerprint directories beside path."""
    base = os.path.dirname(path)
    try:
        os.makedirs(path, exist_ok=True)
        os.utime(path)
        old = [os.path.join(base, d) for d in os.listdir(base)
               if len(d) == 16 and all(c in "0123456789abcdef" for c in d)]
        old.sort(key=lambda p: os.path.getmtime(p), reverse=True)
        for p in old[KEEP:]:
            if p != path:
                shutil.rmtree(p, ignore_errors=True)
    except OSError:
        pass


try:
    if os.environ.get("QUAD_NO_JIT") == "1":
        raise ImportError
    import numba
    from numba import njit as _njit
except ImportError:         # interpreted kernels
    _njit = None
else:
    CACHE_DIR = cache_dir()
    _prune(CACHE_DIR)
    numba.config.CACHE_DIR = CACHE_DIR     # read by numba when each kernel's cache is set up


def kernel(arg=None, inline: bool = False):
    """@kernel: compile as a cached nopython kernel, lazily for the types it is called with.
    @kernel("signature"): compile eagerly (at import, from the cache after the first time) for
    that signature; callers' ints and int tuples are converted to it, so no call in flight
    ever waits for a compilation. @kernel(inline=True): numba inlines it into every kernel
    that calls it (a dispatch over plug-ins, whose branches LLVM alone would leave as a call).
    Without numba all leave the function as Python."""
    if callable(arg):
        return arg if _njit is None else _njit(cache=True, nogil=True)(arg)
    opts = {"cache": True, "nogil": True}
    if inline:
        opts["inline"] = "always"

    def deco(fn):
        if _njit is None:
            return fn
        return _njit(arg, **opts)(fn) if isinstance(arg, str) else _njit(**opts)(fn)
    return deco


JIT = _njit is not None
