"""The stretch of a record where a channel is steady: the longest run of samples over which it
stays within a band (its largest less its smallest value at most the band), and the stabiliser's
unit check.

The stall model's flown fit uses it on the horizontal stabiliser ``ih`` (the pilot trims it
during a slow deceleration): where ih leaves the band the fit takes it as an input, or, asked to,
flies only where it is held (:func:`steady_stabiliser` cuts a record to that stretch and says
why); :func:`check_stabiliser` refuses an ih beyond any trim travel (degrees read as rad).
"""

from __future__ import annotations

from collections import deque

import numpy as np

from ..errors import FlightIDError
from .types import FlightRecord

#: The stabiliser band (rad, about 0.3 deg): wider than a held trim's quantisation and
#: jitter, narrower than one trim step (the ATTAS's are about 1 deg).
STABILISER_BAND = 0.005
#: The largest stabiliser angle taken as one (rad, about 20 deg: beyond any trim travel; an ih in
#: degrees reaches it at 0.35 deg).
STABILISER_LIMIT = 0.35


def steady_span(values: np.ndarray, band: float) -> tuple[int, int]:
    """(first, last) sample index of the longest run within ``band`` (the first such run on a tie):
    one pass with the running minimum and maximum of the current run."""
    values = np.asarray(values, dtype=float)
    lo, hi = deque(), deque()
    best, first = (0, 0), 0
    for i, v in enumerate(values):
        while lo and values[lo[-1]] >= v:
            lo.pop()
        while hi and values[hi[-1]] <= v:
            hi.pop()
        lo.append(i)
        hi.append(i)
        while values[hi[0]] - values[lo[0]] > band:
            first += 1
            for q in (lo, hi):
                while q[0] < first:
                    q.popleft()
        if i - first > best[1] - best[0]:
            best = (first, i)
    return best


def steady_stabiliser(record: FlightRecord, band: float | None = STABILISER_BAND) -> tuple[FlightRecord, dict | None]:
    """``record`` cut to its longest stretch with the stabiliser ``ih`` within ``band`` (rad), and a
    note {"window": [t0, t1], "why"}; the record itself and None where it carries no ``ih``, the
    band is None, or the stabiliser stays within the band throughout."""
    if band is None or not record.has("ih"):
        return record, None
    ih = record["ih"]
    a, b = steady_span(ih, band)
    if a == 0 and b == len(ih) - 1:
        return record, None
    t = record.t
    why = (f"the stabiliser ih moves by {np.degrees(np.ptp(ih)):.2f} deg over the record (an input the model "
           f"lacks): flown where it stays within {np.degrees(band):.2f} deg, {t[a]:g}-{t[b]:g} s")
    return record.window(float(t[a]), float(t[b])), {"window": [float(t[a]), float(t[b])], "why": why}


def check_stabiliser(record: FlightRecord) -> None:
    """Refuse a stabiliser channel beyond :data:`STABILISER_LIMIT` (rad): ih in degrees, most likely."""
    ih = record["ih"] if record.has("ih") else np.zeros(1)
    top = float(np.max(np.abs(ih)))
    if not np.isfinite(top) or top > STABILISER_LIMIT:
        raise FlightIDError(f"{record.name}: the stabiliser ih reaches {top:.3g} rad ({np.degrees(top):.3g} deg), "
                            f"beyond any trim travel ({STABILISER_LIMIT} rad): the contract's ih is in rad "
                            "(degrees imported as rad?)")
