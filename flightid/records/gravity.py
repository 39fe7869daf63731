"""The acceleration of gravity a record was flown in: WGS84 normal gravity at the latitude its
sidecar gives (``condition.latitude_deg``) and its mean height, else standard gravity. The
reconstruction's kinematics and the longitudinal model's equations of motion both take it."""

from __future__ import annotations

import math

import numpy as np

from ..errors import FlightIDError
from ..units import G0
from .types import FlightRecord


def normal_gravity(latitude_deg: float, h_m: float = 0.0) -> float:
    """WGS84 normal gravity (gravitation plus the centrifugal part of the Earth's rotation,
    what a plumb line feels) at a geodetic latitude and height above the ellipsoid: Somigliana's
    formula with the second-order free-air correction (NIMA TR8350.2, eqs. 4-1 and 4-3)."""
    a, f, m = 6378137.0, 1.0 / 298.257223563, 0.00344978650684
    s2 = math.sin(math.radians(latitude_deg)) ** 2
    g0 = 9.7803253359 * (1.0 + 0.00193185265241 * s2) / math.sqrt(1.0 - 0.00669437999013 * s2)
    return g0 * (1.0 - 2.0 / a * (1.0 + f + m - 2.0 * f * s2) * h_m + 3.0 * h_m * h_m / (a * a))


def record_latitude(rec: FlightRecord) -> float | None:
    """The record's geodetic latitude in degrees from its sidecar (``condition.latitude_deg``),
    None when the sidecar does not say."""
    cond = rec.meta.get("condition")
    lat = cond.get("latitude_deg") if isinstance(cond, dict) else None
    if lat is None:
        return None
    try:
        lat = float(lat)
    except (TypeError, ValueError):
        raise FlightIDError(f"{rec.name}: condition.latitude_deg is not a number: {lat!r}") from None
    if not -90.0 <= lat <= 90.0:
        raise FlightIDError(f"{rec.name}: condition.latitude_deg {lat:g} is outside -90..90")
    return lat


def gravity_of(rec: FlightRecord, gravity) -> tuple[float, str]:
    """The acceleration of gravity for ``rec`` under the option ``gravity`` ("wgs84",
    "standard" or a value) and where it came from."""
    if not isinstance(gravity, str):
        return float(gravity), "given"
    if gravity == "standard":
        return G0, "standard gravity"
    lat = record_latitude(rec)
    if lat is None:
        return G0, "standard gravity (the sidecar gives no condition.latitude_deg)"
    h = float(np.nanmean(rec["h"])) if rec.has("h") else 0.0
    return normal_gravity(lat, h), f"WGS84 normal gravity at latitude {lat:.4f} deg, h {h:.0f} m"
