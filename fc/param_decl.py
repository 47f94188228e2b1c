"""One parameter's declaration (name <= 16 characters, type, default, range, unit, description),
and the helpers that declare one per subsystem. The FC's table (fc/param_table.py) is made of these,
from its own core declarations and from each controller plug-in's (fc/laws/)."""
from __future__ import annotations

import struct
from dataclasses import dataclass

REAL32 = 9   # MAV_PARAM_TYPE_REAL32
INT32 = 6    # MAV_PARAM_TYPE_INT32

SUBSYSTEMS = ("z", "phi", "theta", "psi")
ANGLES = SUBSYSTEMS[1:]
PREFIX = {"z": "Z", "phi": "PHI", "theta": "THE", "psi": "PSI"}     # parameter name prefixes
LONG = {"z": "altitude", "phi": "roll", "theta": "pitch", "psi": "yaw"}


@dataclass(frozen=True)
class Param:
    name: str
    type: int
    default: float
    min: float
    max: float
    unit: str
    desc: str

    def __post_init__(self):
        if not 0 < len(self.name) <= 16:
            raise ValueError(f"parameter name {self.name!r}: 1 to 16 characters")
        if not self.min <= self.default <= self.max:
            raise ValueError(f"parameter {self.name}: default {self.default} outside its range")


@dataclass(frozen=True)
class Spec:
    """A parameter declared for several subsystems: NAME becomes <prefix>_NAME (Z_RHO, PHI_RHO...);
    default is one number or one per subsystem; desc is prefixed with the subsystem's name."""
    suffix: str
    default: object
    min: float
    max: float
    unit: str
    desc: str
    type: int = REAL32


def per_subsystem(specs, subsystems=SUBSYSTEMS) -> list:
    """Declarations for each subsystem in turn, each with all specs in their order."""
    out = []
    for sub in subsystems:
        for s in specs:
            d = s.default[sub] if isinstance(s.default, dict) else s.default
            out.append(Param(f"{PREFIX[sub]}_{s.suffix}", s.type, d, s.min, s.max, s.unit,
                             f"{LONG[sub]}: {s.desc}"))
    return out


def name(sub: str, suffix: str) -> str:
    """The parameter name of a per-subsystem parameter: name("theta", "K1") == "THE_K1"."""
    return f"{PREFIX[sub]}_{suffix}"


def f32(x: float) -> float:
    return struct.unpack("<f", struct.pack("<f", x))[0]


def inertia(p, sub: str) -> float:
    """J of an angle from the parameter values p (VEH_J_PHI, VEH_J_THE, VEH_J_PSI)."""
    return p[f"VEH_J_{PREFIX[sub]}"]


def input_gain(p, sub: str) -> float:
    """q of the subsystem's double integrator e'' = q u: 1 for z, 1 / J for the angles."""
    return 1.0 if sub == "z" else 1.0 / inertia(p, sub)
