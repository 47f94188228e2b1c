"""Local NED <-> geodetic, flat-earth around a home point (enough for a SITL field of a few km).

Every finite input gives a finite, valid output: latitudes are kept within [-90, 90] and
longitudes wrapped into [-180, 180) (a home near a pole or the antimeridian, where the flat
earth stretches, still gives coordinates that fit GLOBAL_POSITION_INT's integers)."""
from __future__ import annotations

import math

from .jit import kernel

R_EARTH = 6378137.0


@kernel
def wrap_lon(lon: float) -> float:
    return lon - 360.0 * math.floor((lon + 180.0) / 360.0)


@kernel
def ned_to_global(n, e, d, home):
    """home = (lat_deg, lon_deg, alt_m AMSL) -> (lat_deg, lon_deg, alt_m AMSL)."""
    lat0, lon0, alt0 = home
    lat = min(90.0, max(-90.0, lat0 + math.degrees(n / R_EARTH)))
    c = max(math.cos(math.radians(lat0)), 1e-9)
    lon = wrap_lon(lon0 + math.degrees(e / (R_EARTH * c)))
    return lat, lon, alt0 - d


@kernel
def global_to_ned(lat, lon, alt, home):
    lat0, lon0, alt0 = home
    n = math.radians(lat - lat0) * R_EARTH
    e = math.radians(wrap_lon(lon - lon0)) * R_EARTH * math.cos(math.radians(lat0))
    return n, e, alt0 - alt
