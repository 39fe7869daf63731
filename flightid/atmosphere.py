"""International Standard Atmosphere (troposphere) and airspeed conversions at the CLI edge."""

from __future__ import annotations

import numpy as np

from .units import FT, KT

RHO0 = 1.225          # kg/m^3, sea level


def isa_density(h_m):
    """ISA air density (kg/m^3) at geopotential altitude h (m), valid below 11 km."""
    h = np.asarray(h_m, dtype=float)
    return RHO0 * (1.0 - 2.25577e-5 * h) ** 4.25588


def true_airspeed(indicated_kts: float, altitude_ft: float) -> float:
    """TAS in m/s for an indicated (taken as equivalent) airspeed in knots at an altitude in feet."""
    rho = float(isa_density(altitude_ft * FT))
    return indicated_kts * KT * np.sqrt(RHO0 / rho)
