"""What every controller plug-in uses: the sign function, NaN, the sizes of a law's gain and memory
tuples."""
from __future__ import annotations

import math

from ..common.jit import kernel

NAN = math.nan
MAX_GAINS = 8            # a law's gain block and memory, at most (the dispatch passes tuples of
MAX_MEMORY = 6           # these sizes: fc/laws/__init__.py:law_step)


@kernel
def sign(x):
    return 1.0 if x > 0.0 else (-1.0 if x < 0.0 else 0.0)
