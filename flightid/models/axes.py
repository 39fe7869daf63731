"""Which axis an estimator works on: the one axis selection every estimator shares.

``axis`` is ``"lateral"`` (Cy, Cl, Cn on beta, p s/V, r s/V, da, dr), ``"longitudinal"``
(CL, CD, Cm on alpha, alpha^2, q cbar/(2V), de: CONVENTIONS.md "Longitudinal"), ``"both"``, or
``"auto"`` (the default): each record on the axes it excites. The rule, in one sentence: a
record excites an axis when one of its controls (da, dr; de) moves by more than
``MANOEUVRE_EXCURSION`` peak to peak within some ``EXCURSION_SECONDS`` (a trim change or drift
is slower) and by at least ``OTHER_AXIS_SHARE`` of what the other axis's controls move, and
the record carries the axis's channels. The excursion, not the std over the record, so that a
3-2-1-1 in a long record counts and a slow trim drift does not. A record whose controls moved
but whose channels are missing is a one-line error naming them; one that moves no control goes
to the first axis (lateral, then longitudinal) whose channels it has, with a warning, so that
its estimators diagnose the missing excitation rather than fail; an axis left out because its
controls moved less than the share says so in the statement.
:func:`select_axes` returns the records of each axis and a one-line statement of the choice
(the result's ``diagnostics["axis_selection"]``); :mod:`flightid.estimators.axis_fit` fits and combines the axes'
estimate of the axes' parts.

The coefficients, regressors and parameter names of each axis come from the models of
:mod:`flightid.records` (``LATERAL_REGRESSORS``, ``LONGITUDINAL_MODELS``), not from lists of their own.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..base import check_choice
from ..coefficients import AXIS_COEFFICIENTS, COEFFICIENT_CHANNELS, LONGITUDINAL_REGRESSOR_COLUMNS
from ..errors import FlightIDError
from ..excitation import (AXES, CONTROLS, EXCURSION_SECONDS, MANOEUVRE_EXCURSION, OTHER_AXIS_SHARE, axis_excursion,
                          control_movement, excited)
from ..records import (LATERAL_PARAMETERS, LATERAL_REGRESSORS, LONGITUDINAL_MODELS, LONGITUDINAL_PARAMETERS,
                       STAGE_CHANNELS, FlightRecord, as_records, record_list)
from ..units import DEG

AXIS_CHOICES = ("auto",) + AXES + ("both",)
#: Channels each axis's regressors need (its coefficients need COEFFICIENT_CHANNELS besides,
#: unless the record carries the coefficients themselves).
REGRESSOR_CHANNELS = {"lateral": ("V", "beta", "p", "r", "da", "dr"), "longitudinal": ("V", "alpha", "q", "de")}
#: The methods that fit the measured coefficients (and so need their channels).
COEFFICIENT_METHODS = ("ls", "delta")
#: Methods whose records are checked as another's: the frequency-domain equation error needs
#: what ls needs, the frequency-domain output error what oem needs.
CHECKED_AS = {"fdee": "ls", "fdoe": "oem", "delta-paper": "delta", "delta-refined": "delta", "delta-oe": "delta"}


def coefficients(axis: str) -> tuple[str, ...]:
    """The coefficients of one axis: Cy, Cl, Cn or CL, CD, Cm."""
    return AXIS_COEFFICIENTS[axis]


def models(axis: str) -> dict[str, tuple[str, ...]]:
    """{coefficient: its regressors} of one axis (the contract's linear models)."""
    if axis == "lateral":
        return {c: LATERAL_REGRESSORS for c in coefficients(axis)}
    return dict(LONGITUDINAL_MODELS)


def regressors(axis: str) -> tuple[str, ...]:
    """Every regressor of one axis, in regressor-table order."""
    return LATERAL_REGRESSORS if axis == "lateral" else LONGITUDINAL_REGRESSOR_COLUMNS


def parameter_names(axis: str) -> tuple[str, ...]:
    """The contract's parameter names of one axis (CL_0, CL_alpha, ...)."""
    return LATERAL_PARAMETERS if axis == "lateral" else LONGITUDINAL_PARAMETERS


def axis_of(parameter: str) -> str | None:
    """The axis a parameter name belongs to (None for a name of neither)."""
    coef = parameter.partition("_")[0]
    return next((a for a in AXES if coef in coefficients(a)), None)


def missing_channels(record: FlightRecord, axis: str, method: str = "ls") -> list[str]:
    """The channels ``record`` lacks for ``method`` on ``axis`` (empty: it has them all): those
    of its check stage (:func:`axis_stage`), the axis's regressors and, for the methods
    that fit measured coefficients (ls, delta), the coefficients' channels."""
    need = list(dict.fromkeys(STAGE_CHANNELS.get(axis_stage(method, axis), ()) + REGRESSOR_CHANNELS[axis]))
    if method in COEFFICIENT_METHODS and not all(record.has(c) for c in coefficients(axis)):
        need += [c for c in COEFFICIENT_CHANNELS[axis] if c not in need]
        if not (record.has("qbar") or record.has("rho")):
            need.append("qbar")
    missing = [c for c in need if not record.has(c)]
    if axis == "longitudinal" and not np.isfinite(record.aircraft.cbar):
        missing.append("cbar (sidecar)")
    return missing


def axis_stage(method: str, axis: str) -> str:
    """The record-check stage of ``method`` on ``axis`` ("oem", "oem longitudinal", ...)."""
    return method if axis == "lateral" else f"{method} {axis}"


@dataclass
class AxisChoice:
    """The records each axis is fitted on (``records``: {axis: [records]}), the one-line
    statement of why (``diagnostics["axis_selection"]``) and warnings."""

    records: dict
    statement: str
    warnings: list = field(default_factory=list)

    @property
    def axes(self) -> tuple[str, ...]:
        return tuple(self.records)


def check_axis(axis) -> None:
    check_choice("axis", axis, AXIS_CHOICES)


def select_axes(records, axis: str = "auto", method: str = "ls") -> AxisChoice:
    """The records each axis is fitted on, for the option ``axis`` (see the module docstring),
    each checked for its axis's stage of ``method`` (:func:`axis_stage`).

    ``lateral``, ``longitudinal``, ``both``: every record on the axes asked; one lacking an
    axis's channels is a one-line FlightIDError naming them. ``auto``: each record on the axes
    whose controls it moves and whose channels it has; one whose controls moved but whose
    channels are missing is an error naming them; one that moves no control goes to the first
    axis whose channels it has, with a warning."""
    check_axis(axis)
    recs = record_list(records, method)
    method = CHECKED_AS.get(method, method)
    if axis != "auto":
        axes = AXES if axis == "both" else (axis,)
        for a in axes:
            for rec in recs:
                missing = missing_channels(rec, a, method)
                if missing:
                    raise FlightIDError(f"{rec.name}: {_channels(missing)} missing, needed for the {a} axis")
        chosen, statement, warnings = {a: list(recs) for a in axes}, f"axis {axis}: {' and '.join(axes)}, as asked", []
    else:
        chosen, phrases, warnings = {a: [] for a in AXES}, [], []
        for rec in recs:
            axes, phrase = _record_axes(rec, method, warnings)
            for a in axes:
                chosen[a].append(rec)
            phrases.append(f"{rec.name}: {' and '.join(axes)} ({phrase})")
        chosen = {a: rs for a, rs in chosen.items() if rs}
        statement = (f"axis auto, by the controls each record moves (peak to peak within {EXCURSION_SECONDS:g} s, "
                     f"above {MANOEUVRE_EXCURSION / DEG:g} deg and at least {OTHER_AXIS_SHARE:g} of the other "
                     "axis's): " + "; ".join(phrases))
    by_axis = {a: as_records(rs, axis_stage(method, a)) for a, rs in chosen.items()}
    return AxisChoice(by_axis, statement, warnings)


def _record_axes(rec: FlightRecord, method: str, warnings: list) -> tuple[tuple[str, ...], str]:
    """The axes ``auto`` fits one record on for ``method``, and the phrase saying why."""
    moved = control_movement(rec)
    lacking = {a: missing_channels(rec, a, method) for a in AXES}
    moving = [a for a in AXES if excited(moved, a)]
    phrase = "; ".join(f"{a} {_channels(lacking[a])} missing" if lacking[a] else _movement_phrase(moved, a)
                       for a in AXES)
    axes = tuple(a for a in moving if not lacking[a])
    if axes:
        return axes, phrase
    if moving:  # its controls moved but its channels are not all there
        a = moving[0]
        raise FlightIDError(f"{rec.name}: {_channels(lacking[a])} missing, needed for the {a} axis "
                            f"({_movement_phrase(moved, a)})")
    present = [a for a in AXES if not lacking[a]]
    if not present:
        raise FlightIDError(f"{rec.name}: neither axis can be estimated ({phrase})")
    warnings.append(f"{rec.name}: no control moves by more than {MANOEUVRE_EXCURSION / DEG:g} deg (peak to peak "
                    f"within {EXCURSION_SECONDS:g} s): fitted as {present[0]}, to be diagnosed")
    return (present[0],), phrase


def _channels(names: list[str]) -> str:
    """"channel 'ay'" / "channels 'beta', 'p'" (as FlightRecord.require names them)."""
    return f"channel{'s' if len(names) > 1 else ''} " + ", ".join(f"'{c}'" for c in names)


def _movement_phrase(moved: dict, axis: str) -> str:
    """'de moved 3.0 deg' / 'da, dr did not move' / 'da moved 4.0 deg, dr did not move' / 'da
    moved 1.0 deg, less than 0.5 of the other axis's 3.0 deg'."""
    went = [f"{c} moved {moved[c] / DEG:.1f} deg" for c in CONTROLS[axis] if moved[c] > MANOEUVRE_EXCURSION]
    still = [c for c in CONTROLS[axis] if moved[c] <= MANOEUVRE_EXCURSION]
    parts = went + ([f"{', '.join(still)} did not move"] if still else [])
    if went and not excited(moved, axis):
        other = next(a for a in AXES if a != axis)
        parts.append(f"less than {OTHER_AXIS_SHARE:g} of the other axis's {axis_excursion(moved, other) / DEG:.1f} deg")
    return ", ".join(parts)
