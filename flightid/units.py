"""Unit constants: the one place where degrees, feet, knots and standard gravity are defined.

Inside the toolkit everything is SI and radians (CONVENTIONS.md); these constants convert at
the edges (CLI options, importers, plots, JSBSim's English units). Multiply to get SI:
``10 * DEG`` is 10 degrees in radians, ``160 * KT`` is 160 knots in m/s.
"""

from __future__ import annotations

import math

DEG = math.pi / 180.0        # rad per degree
FT = 0.3048                  # m per foot (exact)
KT = 1852.0 / 3600.0         # m/s per knot (exact)
G0 = 9.80665                 # m/s^2, standard gravity
