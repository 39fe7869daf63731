"""Which axes a record excites: how far its controls move (peak to peak within
:data:`EXCURSION_SECONDS`) and the rule of :mod:`flightid.models.axes` on the axes (lateral: da, dr;
longitudinal: de) they belong to. The axis selection of the estimators and the sensor noise of
the simulations use it."""

from __future__ import annotations

import numpy as np

from .records import FlightRecord
from .units import DEG

AXES = ("lateral", "longitudinal")
#: The control inputs that excite each axis.
CONTROLS = {"lateral": ("da", "dr"), "longitudinal": ("de",)}
#: Peak-to-peak movement of a control (within EXCURSION_SECONDS) above which the record may
#: count as a manoeuvre of its axis: a flight-test input is well above it, the pilot's
#: corrections on the other axis of the real ATTAS records stay below it.
MANOEUVRE_EXCURSION = 0.5 * DEG


#: The window of the peak-to-peak: longer than a 3-2-1-1 or a doublet, shorter than a trim change.
EXCURSION_SECONDS = 10.0


#: Share of the other axis's largest excursion a control must reach for its axis to count too:
#: the surfaces of a manoeuvre of both axes move alike, the other axis's corrections far less.
OTHER_AXIS_SHARE = 0.5


def control_movement(record: FlightRecord) -> dict[str, float]:
    """{control: its largest peak-to-peak within EXCURSION_SECONDS, in rad} (0 where the record
    lacks it): how far each control moved about its trim."""
    n = max(int(round(EXCURSION_SECONDS / record.dt)), 1) if len(record) > 1 else 1
    out = {}
    for axis in AXES:
        for c in CONTROLS[axis]:
            x = record[c] if record.has(c) else np.zeros(1)
            out[c] = largest_range(x, n)
    return out


def largest_range(x: np.ndarray, n: int) -> float:
    """The largest peak-to-peak of ``x`` within any ``n`` consecutive samples, in O(len(x)) by
    running maxima and minima over blocks of ``n`` (van Herk / Gil-Werman; numpy alone, so that
    reading a record need not load scipy.ndimage)."""
    x = np.asarray(x, dtype=float)
    if len(x) <= n:
        return float(np.ptp(x)) if len(x) else 0.0
    blocks = np.concatenate([x, np.full(-len(x) % n, x[-1])]).reshape(-1, n)  # the end value repeated
    ranges = []
    for run in (np.maximum, np.minimum):
        ahead = run.accumulate(blocks, axis=1).ravel()
        behind = run.accumulate(blocks[:, ::-1], axis=1)[:, ::-1].ravel()
        ranges.append(run(behind[:len(x) - n + 1], ahead[n - 1:len(x)]))
    return float(np.max(ranges[0] - ranges[1]))


def axis_excursion(moved: dict, axis: str) -> float:
    """The largest movement (:func:`control_movement`) of the axis's controls."""
    return max(moved[c] for c in CONTROLS[axis])


def excited(moved: dict, axis: str) -> bool:
    """The module docstring's rule on one axis, from :func:`control_movement`."""
    other = next(a for a in AXES if a != axis)
    own = axis_excursion(moved, axis)
    return own > MANOEUVRE_EXCURSION and own >= OTHER_AXIS_SHARE * axis_excursion(moved, other)


def excited_axes(record: FlightRecord) -> tuple[str, ...]:
    """The axes whose controls the record moves (the module docstring's rule)."""
    moved = control_movement(record)
    return tuple(a for a in AXES if excited(moved, a))
