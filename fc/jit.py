"""The JIT used by the 1 kHz kernels (physics, wind, controllers, trajectory, frames).

Every kernel is written once, in plain-float Python that numba compiles: the simulator and the
FC processes call the compiled functions step by step, and the in-process runner
(gcs/inprocess.py) compiles one loop around the very same functions. Compiled code is cached
next to the sources (numba's cache=True), so only the first run after a change compiles.
No fastmath: IEEE arithmetic in the order written, the results equal plain Python's.

QUAD_NO_JIT=1 runs the same functions as plain Python (slow; for debugging and for checking
that the compiled and interpreted kernels agree).
"""
from __future__ import annotations

import os

try:
    if os.environ.get("QUAD_NO_JIT") == "1":
        raise ImportError
    from numba import njit as _njit
except ImportError:         # interpreted kernels
    _njit = None


def kernel(arg):
    """@kernel: compile as a cached nopython kernel, lazily for the types it is called with.
    @kernel("signature"): compile eagerly (at import, from the cache after the first time) for
    that signature; callers' ints and int tuples are converted to it, so no call in flight
    ever waits for a compilation. Without numba both leave the function as Python."""
    if isinstance(arg, str):
        def deco(fn):
            return fn if _njit is None else _njit(arg, cache=True, nogil=True)(fn)
        return deco
    return arg if _njit is None else _njit(cache=True, nogil=True)(arg)


JIT = _njit is not None
