"""What every controller plug-in uses: the sign function, NaN, the sizes of a law's gain and memory
tuples, and a Python wrapper that steps one law on one subsystem (for tests and tools)."""
from __future__ import annotations

import math

import numpy as np

from ..common.jit import kernel

NAN = math.nan
MAX_GAINS = 8            # a law's gain block and memory, at most (the dispatch passes tuples of
MAX_MEMORY = 6           # these sizes: fc/laws/__init__.py:law_step)


@kernel
def sign(x):
    return 1.0 if x > 0.0 else (-1.0 if x < 0.0 else 0.0)


class SubsystemLaw:
    """One law on one double integrator e'' = q u + zeta: `update(e, e', ff, h)` returns
    (v, continuous part of v, sliding variable) with v = q u normalised (a torque for laws
    whose PHYSICAL is true). Gains and memory are readable and settable by their names in the
    law's GAINS and MEMORY (law.nu, law.amp, ...)."""

    def __init__(self, law, gains, attitude_errors=(0.0, 0.0, 0.0)):
        gains = tuple(float(g) for g in gains)
        if len(gains) != len(law.GAINS):
            raise ValueError(f"{law.NAME}: {len(law.GAINS)} gains {law.GAINS}, got {len(gains)}")
        object.__setattr__(self, "law", law)
        object.__setattr__(self, "G", np.zeros(MAX_GAINS))
        object.__setattr__(self, "M", np.zeros(MAX_MEMORY))
        self.G[:len(gains)] = gains
        object.__setattr__(self, "ea", tuple(float(x) for x in attitude_errors))

    def reset(self, e=0.0, ed=0.0):
        self.M[:] = 0.0

    def update(self, e, ed, ff, h):
        v, vc, s, _, m = self.law.step(tuple(float(x) for x in self.G), tuple(float(x) for x in self.M),
                                       float(e), float(ed), float(ff), float(h), self.ea)
        self.M[:] = m
        return v, vc, s

    def __getattr__(self, key):
        law = object.__getattribute__(self, "law")
        if key in law.GAINS:
            return float(self.G[law.GAINS.index(key)])
        if key in law.MEMORY:
            return float(self.M[law.MEMORY.index(key)])
        raise AttributeError(key)

    def __setattr__(self, key, value):
        if key in self.law.GAINS:
            self.G[self.law.GAINS.index(key)] = value
        elif key in self.law.MEMORY:
            self.M[self.law.MEMORY.index(key)] = value
        else:
            raise AttributeError(f"{self.law.NAME} has no gain or memory {key!r}")
