"""The ranges a value must lie in before the FC takes it (pure): the mission area, what the vehicle
can fly, and the widths of the integers it is later packed into. Every setpoint, mission item and
command is checked against these where it enters (fc/services, fc/mission_encoding.py, fc/commander.py)
and refused with a reason, the old state kept; angles are wrapped, never refused.

  the mission area   within AREA_RADIUS (10 km) of the local origin (HOME_LAT / HOME_LON), where
                     the flat-earth frame of fc/common/geo.py holds, and ALT_MIN .. ALT_MAX (m, z up)
                     from the origin's altitude (HOME_ALT)
  motion             speeds up to SPEED_MAX, accelerations up to ACCEL_MAX, yaw rates up to
                     YAW_RATE_MAX (PX4's MC_YAWRATE_MAX, 200 deg/s)
"""
from __future__ import annotations

import math

AREA_RADIUS = 10_000.0      # m from the local origin: beyond it the flat-earth frame is not valid
ALT_MIN = -500.0            # m below the origin's altitude (a valley below the home)
ALT_MAX = 5_000.0           # m above it
SPEED_MAX = 30.0            # m/s, feasibility limit of a setpoint or a timed trajectory
ACCEL_MAX = 30.0            # m/s^2
YAW_RATE_MAX = math.radians(200.0)   # rad/s
TWO_PI = 2.0 * math.pi


def wrap_pi(a: float) -> float:
    """An angle in rad wrapped into [-pi, pi) (finite in, finite out)."""
    return a - TWO_PI * math.floor((a + math.pi) / TWO_PI)


def area_text() -> str:
    return f"the area: {AREA_RADIUS / 1000:g} km around the origin, {ALT_MIN:g} to {ALT_MAX:g} m"


def why_not_position(p) -> str | None:
    """Why a position (paper frame, None parts open) is not one the FC flies, else None."""
    x, y, z = p
    if not all(v is None or math.isfinite(v) for v in p):
        return "not finite"
    if x is not None and math.hypot(x, y) > AREA_RADIUS:
        return f"{math.hypot(x, y) / 1000:.3g} km from the origin ({area_text()})"
    if z is not None and not ALT_MIN <= z <= ALT_MAX:
        return f"altitude {z:.4g} m ({area_text()})"
    return None


def why_not_vector(v, limit: float, what: str, unit: str) -> str | None:
    if v is None:
        return None
    if not all(math.isfinite(c) for c in v):
        return f"{what} not finite"
    n = math.sqrt(sum(c * c for c in v))
    return None if n <= limit else f"{what} {n:.3g} {unit} (limit {limit:g} {unit})"


def saturate_int(v, lo: int, hi: int) -> int:
    """An integer field's value: rounded, limited to [lo, hi] (0 for NaN)."""
    if v != v:
        return 0
    if v >= hi:
        return hi
    if v <= lo:
        return lo
    return int(round(v))


INT_RANGES = {"uint8_t": (0, 255), "int8_t": (-128, 127), "uint16_t": (0, 65535),
              "int16_t": (-32768, 32767), "uint32_t": (0, 2 ** 32 - 1), "int32_t": (-2 ** 31, 2 ** 31 - 1),
              "uint64_t": (0, 2 ** 64 - 1), "int64_t": (-2 ** 63, 2 ** 63 - 1)}
FLT_MAX = 3.4028234663852886e38


def saturate_field(ftype: str, v):
    """A MAVLink field's value made packable, as a C cast to its type would make it where C is
    defined: floats beyond float32's range become +-inf, integers are rounded and limited to
    their type's range (NaN: 0); arrays element by element; text and bytes unchanged."""
    if isinstance(v, (list, tuple)):
        return [saturate_field(ftype, x) for x in v]
    if ftype == "float":
        v = float(v)
        return v if -FLT_MAX <= v <= FLT_MAX or v != v else math.copysign(math.inf, v)
    r = INT_RANGES.get(ftype)
    if r is None or isinstance(v, (bytes, str)):
        return v
    return saturate_int(float(v) if not isinstance(v, int) else v, *r)
