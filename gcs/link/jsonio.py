"""JSON as the suite writes it (results.json, campaign.json, design_map.json)."""
from __future__ import annotations

import json
import math
from types import MappingProxyType

import numpy as np

from fc.common.files import write_atomic


def json_default(o):
    if isinstance(o, (np.floating,)):
        return float(o)
    if isinstance(o, (np.integer,)):
        return int(o)
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, complex):
        return [o.real, o.imag]
    if isinstance(o, MappingProxyType):
        return dict(o)
    raise TypeError(type(o))


def json_safe(x):
    """Plain JSON values: non-finite floats become null, complex numbers [re, im]."""
    if isinstance(x, complex):
        return [x.real, x.imag]
    if isinstance(x, float) and not math.isfinite(x):
        return None
    if isinstance(x, (dict, MappingProxyType)):
        return {k: json_safe(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [json_safe(v) for v in x]
    return x


def write_json(path: str, data, indent=1, safe=True):
    """data into path, atomically (fc.common.files.write_atomic)."""
    body = json.dumps(json_safe(data) if safe else data, indent=indent, default=json_default)
    write_atomic(path, body.encode())
