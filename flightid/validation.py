"""Validation of identified models on manoeuvres they were not fitted to.

Each estimate (of any method: its derivatives are all the model takes) is flown as the
output-error model of its axis (:func:`flightid.estimators.output_error.simulate_outputs`, the
one simulation path) through each validation record's inputs, from the record's measured
initial state. Only the output biases are refit, by linear least squares on the residuals (a
constant per output: the mean residual): by default those of the accelerations, whose
offsets no derivative can absorb (the axis's ``default_biases``, as in the output-error fit),
and those the estimate's own fit estimated (its ``biases`` option, e.g. a pitch gyro's). A stall
model is flown only where the record's stabiliser is steady, as its fit was (an input it lacks).
With ``segments`` the model is re-initialised from the measured state at each segment's start
(as a proof of match re-trims), so that Theil's U per segment shows where along a long record
the model departs from the flight instead of one figure for the whole. The biases stay one
constant per output over the record; ``segment_table`` has Theil's U per segment.
An estimate that says it did not estimate the offsets C_0 (fdee) has them refit on the record
as well, from its coefficients (the mean of each less the estimate's derivative terms). Per output: Theil's inequality coefficient, R^2 and the residual statistics of
:func:`flightid.statistics.residual_statistics`. :func:`validate` returns a
:class:`ValidationResult`; :mod:`flightid.report.validation` writes and shows it, and its
``validate_cli`` is ``flightid validate``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from .coefficients import stacked_tables
from .base import stall_hysteresis
from .errors import FlightIDError
from .estimators.coefficient_fit import model_coefficients
from .estimators.output_error import piece_edges, simulate_outputs
from .excitation import AXES, CONTROLS, excited_axes
from .models.axis import BIAS_CHOICES, estimate_axis_model
from .records import Estimate, FlightRecord, as_records, load_estimates, read_records, unique_labels
from .records.steady import STABILISER_BAND, steady_stabiliser
from .statistics import residual_statistics, theil_inequality

#: Columns of the validation table, one row per method, record, axis and output.
COLUMNS = ("method", "record", "axis", "output", "n", "theil_u", "R2", "residual_std", "lag1_autocorrelation",
           "durbin_watson", "max_abs_residual", "bias")
#: Columns of the per-segment table (``segments`` given): one row per method, record, axis,
#: output and segment (numbered from 1; its start and end in record seconds).
SEGMENT_COLUMNS = ("method", "record", "axis", "output", "segment", "start", "end", "n", "theil_u")


@dataclass
class ValidationResult:
    """The validation of every estimate on every record: ``table`` (one row per method,
    record, axis and output, :data:`COLUMNS`), ``summary`` (per method, record and axis: the
    mean Theil U and R^2 over the outputs), the model outputs behind them (``models``:
    {(record label, axis): {method label: {output: array}}}), and warnings."""

    labels: list
    estimates: list
    records: list
    record_labels: list
    table: pd.DataFrame
    models: dict = field(default_factory=dict)
    warnings: list = field(default_factory=list)
    segment_table: pd.DataFrame = field(default_factory=lambda: pd.DataFrame(columns=list(SEGMENT_COLUMNS)))

    @property
    def summary(self) -> pd.DataFrame:
        if self.table.empty:
            return pd.DataFrame(columns=["method", "record", "axis", "theil_u", "R2", "outputs"])
        g = self.table.groupby(["method", "record", "axis"], sort=False)
        return g.agg(theil_u=("theil_u", "mean"), R2=("R2", "mean"), outputs=("output", "count")).reset_index()

    def method_score(self) -> dict:
        """{method label: mean Theil U over every validated output} (lower predicts better)."""
        return {lab: float(self.table.loc[self.table["method"] == lab, "theil_u"].mean()) for lab in self.labels
                if (self.table["method"] == lab).any()}


def validate(estimates, records, labels=None, biases: str = "default", strict: bool = True,
             model=None, segments=None) -> ValidationResult:
    """Fly each estimate's model on each record (see the module docstring).

    ``estimates``: Estimates or EST.json paths (a list, one, or {label: estimate});
    ``records``: FlightRecords or record paths. One-line errors: an estimate with neither
    axis's derivatives (with ``strict`` False: left out, with a warning), a record without the
    model's outputs, a record that excites no axis of the estimates. ``model``: a model file
    whose axis's terms every estimate is flown with (by default each estimate's own terms,
    which its parameter names spell). ``segments``: None (each record flown whole from its
    start, the default), seconds per segment (a number: each record cut as the output-error
    fit's ``segments`` cuts it, :func:`~flightid.estimators.output_error.segmented`), or a list of
    segment starts in record seconds (the record's start always begins one); a start outside a
    record or starts not increasing are one-line errors. Not taken from the estimate's fit: the
    estimates of one call are flown alike, so their U compare."""
    if biases not in BIAS_CHOICES:
        raise FlightIDError(f"biases must be one of {', '.join(BIAS_CHOICES)}, got {biases!r}")
    segments = check_segments(segments)
    labs, ests, _ = load_estimates(estimates, labels)
    recs = _records(records)
    rlabs = unique_labels(r.name for r in recs)
    est_axes, warnings = [], []
    for lab, est in zip(labs, ests):
        try:
            est_axes.append(_estimate_axes(lab, est, model))
        except FlightIDError as exc:
            if strict:
                raise
            est_axes.append(())
            warnings.append(f"{exc}: not validated")
    rows, models, pieces = [], {}, []
    for rec, rlab in zip(recs, rlabs):
        for axis in _record_axes(rec, rlab, est_axes):
            for lab, est, axes in zip(labs, ests, est_axes):
                if axis not in axes:
                    if axes:
                        warnings.append(f"{lab} has no {axis} derivatives: not validated on {rlab}")
                    continue
                if _fitted_on(est, rec):
                    warnings.append(f"{lab} was fitted on {rlab}: its validation there is not independent")
                flown = estimate_axis_model(axis, est.parameters, model, stall_hysteresis(est))
                y, got, note, per = _validate_one(est, rec, flown, biases, model, segments)
                pieces += [{"method": lab, "record": rlab, "axis": axis, **r} for r in per]
                if note:
                    warnings.append(f"{lab} on {rlab}: {note}")
                models.setdefault((rlab, axis), {})[lab] = y
                rows += [{"method": lab, "record": rlab, "axis": axis, **r} for r in got]
                bad = [r["output"] for r in got if not math.isfinite(r["theil_u"])]
                if bad:
                    warnings.append(f"{lab} on {rlab}: the model diverges ({', '.join(bad)} not finite)")
    return ValidationResult(labs, ests, recs, rlabs, pd.DataFrame(rows, columns=list(COLUMNS)), models, warnings,
                            pd.DataFrame(pieces, columns=list(SEGMENT_COLUMNS)))


def check_segments(segments):
    """None, a positive number of seconds, or a list of increasing segment starts (seconds);
    else a one-line error. Returns a float, a tuple of floats or None."""
    if segments is None:
        return None
    if isinstance(segments, (int, float)) and not isinstance(segments, bool):
        if not (math.isfinite(segments) and segments > 0):
            raise FlightIDError(f"segments must be a positive number of seconds or a list of starts, got {segments!r}")
        return float(segments)
    try:
        starts = tuple(float(x) for x in segments)
    except (TypeError, ValueError):
        raise FlightIDError(f"segments must be a number of seconds or a list of starts in seconds, got {segments!r}") from None
    if not starts or not all(math.isfinite(x) for x in starts):
        raise FlightIDError(f"segments: the starts must be finite seconds, got {segments!r}")
    if any(b <= a for a, b in zip(starts[:-1], starts[1:])):
        raise FlightIDError(f"segments: the starts must increase, got {', '.join(f'{x:g}' for x in starts)}")
    return starts


def segment_edges(rec: FlightRecord, flown: FlightRecord, segments) -> list[int]:
    """Sample indices into ``flown`` (``rec`` or a stretch of it) where segments begin, and its
    length last. A start outside ``rec`` is a one-line error; one outside the stretch flown
    is dropped (the stretch's start always begins a segment)."""
    n = len(flown)
    if segments is None:
        return [0, n]
    if isinstance(segments, float):
        return piece_edges(flown.t, segments)
    t0, t1 = rec.t[0], rec.t[-1]
    bad = [s for s in segments if s < t0 - 1e-9 or s >= t1]
    if bad:
        raise FlightIDError(f"segment start {bad[0]:g} s is outside record {rec.name} ({t0:g}-{t1:g} s)")
    idx = np.searchsorted(flown.t, np.asarray(segments) - 1e-9)
    return sorted({0, n} | {int(i) for i in idx if 1 < i < n - 1})


def _records(records) -> list[FlightRecord]:
    if isinstance(records, FlightRecord):
        return [records]
    records = list(records)
    if not records:
        raise FlightIDError("no records to validate on")
    paths = [r for r in records if not isinstance(r, FlightRecord)]
    read = iter(read_records(paths)) if paths else iter(())
    return as_records([r if isinstance(r, FlightRecord) else next(read) for r in records], "validation")


def _estimate_axes(label: str, est, model=None) -> tuple:
    """The axes whose every derivative ``est`` has; none is a one-line error naming what the
    lateral model (or the nearer-complete one) lacks."""
    models = {a: estimate_axis_model(a, est.parameters, model, stall_hysteresis(est)) for a in AXES}
    have = tuple(a for a in AXES if all(p in est.parameters or p in _offsets_to_refit(est)
                                        for p in models[a].parameters))
    if not have:
        lacks = {a: [p for p in models[a].parameters if p not in est.parameters] for a in AXES}
        # the axis the estimate has most derivatives of (the lateral one when it has none)
        axis = max(AXES, key=lambda a: len(models[a].parameters) - len(lacks[a]))
        raise FlightIDError(f"estimate {label} lacks the {axis} derivative(s) {', '.join(lacks[axis])} "
                            "its model needs to be flown")
    return have


def _offsets_to_refit(est) -> set:
    """The offsets C_0 an estimate says it did not estimate (fdee: they drop out of the
    frequency domain): validation refits them on the record, as it refits the output biases."""
    return {p for p in (est.diagnostics or {}).get("not_estimated", {}) if p.endswith("_0")}


def _with_offsets(est, rec: FlightRecord, axis):
    """``est`` with its unestimated offsets C_0 of ``axis`` set on ``rec``: the mean of each
    measured coefficient less the estimate's derivatives times the regressors."""
    missing = [p for p in _offsets_to_refit(est) if p in axis.parameters and p not in est.parameters]
    if not missing:
        return est
    X, Y = stacked_tables(rec, axis=axis.name)
    model, _ = model_coefficients(est.parameters, X)  # the offsets absent: taken as 0
    out = Estimate.from_dict(est.to_dict())
    for name in missing:
        coef = name[:-2]
        out.parameters[name] = {"value": float(np.mean(Y[coef] - model[coef])), "std": None}
    return out


def _record_axes(rec: FlightRecord, rlab: str, est_axes: list) -> list:
    """The axes ``rec`` is validated on: those it excites that some estimate has."""
    wanted = {a for axes in est_axes for a in axes}
    axes = [a for a in excited_axes(rec) if a in wanted]
    if not axes and wanted:
        names = " or ".join(f"{a} ({', '.join(CONTROLS[a])})" for a in AXES if a in wanted)
        raise FlightIDError(f"record {rlab} does not excite the {names} axis of the estimates: "
                            "its controls do not move as a manoeuvre of that axis (see flightid.models.axes), "
                            "nothing to validate")
    return axes


def _fitted_on(est, rec: FlightRecord) -> bool:
    names = est.record if isinstance(est.record, list) else [est.record]
    return rec.name in names


def _validate_one(est, rec: FlightRecord, axis, biases: str, model=None, segments=None) -> tuple:
    """The model's outputs on ``rec`` (biases refit; NaN outside the stretch flown), one
    statistics row per output, a note where only a stretch of ``rec`` was flown (a stall
    model without the stabiliser input flies its steady stabiliser, as its fit flew:
    :func:`~flightid.records.steady.steady_stabiliser`),
    and with ``segments`` one row per output and segment (Theil's U)."""
    missing = [o for o in axis.outputs if o != "h" and not rec.has(o)]
    if len(missing) == len([o for o in axis.outputs if o != "h"]):
        raise FlightIDError(f"record {rec.name} has none of the {axis.name} outputs ({', '.join(axis.outputs)})")
    flown, note = rec, None
    if getattr(axis, "hysteresis", None) and not getattr(axis, "stabiliser", False):  # no ih input: its steady part
        flown, note = steady_stabiliser(rec, (est.options or {}).get("stabiliser_band", STABILISER_BAND))
    keep = np.isin(rec.t, flown.t)
    edges = segment_edges(rec, flown, segments)
    df = _flown_pieces(_with_offsets(est, flown, axis), flown, axis.name, model, edges)
    refit = {"default": tuple(axis.default_biases) + _own_biases(est, axis), "all": axis.outputs, "none": ()}[biases]
    outputs = [o for o in axis.outputs if o in df and (o != "h" or np.ptp(flown[o]) > 0)]
    y, rows = {}, []
    for o in outputs:
        z, m = flown[o], df[o].to_numpy(dtype=float)
        b = float(np.mean(z - m)) if o in refit and np.all(np.isfinite(m)) else 0.0
        y[o] = np.full(len(rec), np.nan)
        y[o][keep] = m + b
        if np.all(np.isfinite(m)):
            stats, theil = residual_statistics(z - (m + b), z), theil_inequality(z, m + b)
        else:
            stats, theil = {k: float("nan") for k in COLUMNS[6:11]}, float("nan")
        rows.append({"output": o, "n": len(z), "theil_u": theil, **stats, "bias": b})
    per = [] if segments is None else _segment_rows(flown, y, keep, outputs, edges)
    return y, rows, (note or {}).get("why"), per


def _flown_pieces(est, flown: FlightRecord, axis: str, model, edges: list[int]) -> pd.DataFrame:
    """The model flown over each piece ``edges`` cut ``flown`` into, each from the measured state
    at its start, end to end."""
    t = flown.t
    parts = [simulate_outputs(est, flown.window(t[a], t[b - 1]) if (a, b) != (0, len(flown)) else flown,
                              axis=axis, fitted_state=False, model=model) for a, b in zip(edges[:-1], edges[1:])]
    return pd.concat(parts, ignore_index=True)


def _segment_rows(flown: FlightRecord, y: dict, keep, outputs, edges: list[int]) -> list[dict]:
    """Theil's U of each output on each segment (the biases those of the whole record)."""
    rows, t = [], flown.t
    for o in outputs:
        z, m = flown[o], y[o][keep]
        for k, (a, b) in enumerate(zip(edges[:-1], edges[1:]), 1):
            u = theil_inequality(z[a:b], m[a:b]) if np.all(np.isfinite(m[a:b])) else float("nan")
            rows.append({"output": o, "segment": k, "start": float(t[a]), "end": float(t[b - 1]), "n": b - a,
                         "theil_u": u})
    return rows


def _own_biases(est, axis) -> tuple:
    """The outputs of ``axis`` whose biases the estimate's own fit estimated beyond the axis's
    default ones (its ``biases`` option, a list): validation refits them too."""
    own = (est.options or {}).get("biases")
    return tuple(o for o in own if o in axis.outputs) if isinstance(own, (list, tuple)) else ()
