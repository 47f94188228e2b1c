"""Local NED <-> geodetic, flat-earth around a home point (enough for a SITL field of a few km)."""
from __future__ import annotations

import math

R_EARTH = 6378137.0


def ned_to_global(n, e, d, home):
    """home = (lat_deg, lon_deg, alt_m AMSL) -> (lat_deg, lon_deg, alt_m AMSL)."""
    lat0, lon0, alt0 = home
    lat = lat0 + math.degrees(n / R_EARTH)
    lon = lon0 + math.degrees(e / (R_EARTH * math.cos(math.radians(lat0))))
    return lat, lon, alt0 - d


def global_to_ned(lat, lon, alt, home):
    lat0, lon0, alt0 = home
    n = math.radians(lat - lat0) * R_EARTH
    e = math.radians(lon - lon0) * R_EARTH * math.cos(math.radians(lat0))
    return n, e, alt0 - alt
