"""What the comparison report's sections show, computed apart from how they show it: the model
total coefficients of each estimate and their R² against the measured ones, the summary
table, the output-error simulations and their fit, the coefficient curves against alpha,
which method fitted which axis on which record, and every stage's warnings collected once."""

from __future__ import annotations

import re

import numpy as np
import pandas as pd

from ..errors import FlightIDError
from ..estimators.coefficient_fit import model_coefficients as fitted_model_coefficients
from ..records import FlightRecord
from ..records.plausibility import implausible
from ..statistics import r_squared
from . import figures as F
from .axes import ALPHA_TERMS, DERIVATIVES, LONGITUDINAL, OFFSETS, REPORT_AXES, carried_axes, record_axes
from .formatting import fmt_value
from .inputs import diagnostic_sections
from .tables import RELATIVE_ERROR_FLOOR, reference_values


def unique(items) -> list:
    """The items in order, each once."""
    return list(dict.fromkeys(items))


def estimate_warnings(est) -> list[str]:
    """An estimate's warnings (the result field; in the diagnostics for files written before)."""
    d = est.diagnostics or {}
    out = list(est.warnings or d.get("warnings") or [])
    for part in diagnostic_sections(d):  # each axis's diagnosis, for an estimate of both
        ident = part.get("identifiability")
        if isinstance(ident, dict):
            out += [w for w in ident.get("warnings") or [] if w not in out]
    out += [w for w in implausible(est.parameters) if w not in out]  # estimates written by hand or before
    return [str(w) for w in out]


def estimate_timing(est) -> float | None:
    """Wall time of the fit: ``timing_s``, else the diagnostics of files written before."""
    if isinstance(est.timing_s, (int, float)) and np.isfinite(est.timing_s):
        return float(est.timing_s)
    d = est.diagnostics or {}
    for key in ("timing_s", "timings"):
        t = d.get(key)
        t = t.get("total_s") if isinstance(t, dict) else t
        if isinstance(t, (int, float)) and not isinstance(t, bool):
            return float(t)
    return None


def model_coefficients(parameters: dict, regressors: pd.DataFrame) -> tuple[pd.DataFrame, list[str]]:
    """Total coefficients of the linear models of CONVENTIONS.md (Cy, Cl, Cn; CL, CD, Cm) with
    the given parameters on a regressor table; also the parameter names that were missing
    (taken as 0). An axis the parameters say nothing about, or whose regressors the table lacks
    (another axis's table), is left out.

    Each axis is :func:`flightid.estimators.coefficient_fit.model_coefficients` (the one
    evaluation of the models); an axis it does not evaluate (the longitudinal one, while it
    knows the lateral models only), or with an optional term (Cm_alphadot), is evaluated by
    :func:`_axis_model` here."""
    frames, missing_names = [], []
    for axis in REPORT_AXES:
        given = {n: v for n, v in parameters.items() if n in axis.known}
        if not given or not all(x in regressors for xs in axis.models.values() for x in xs):
            continue
        optional = any(n not in axis.parameters for n in given)
        M, miss = fitted_model_coefficients(given, regressors) if not optional else (pd.DataFrame(), [])
        if not any(c in M for c in axis.coefficients):
            M, miss = _axis_model(axis, given, regressors)
        frames.append(M[[c for c in M.columns if c in axis.coefficients]])
        missing_names += miss
    if not frames:
        return pd.DataFrame(index=regressors.index), missing_names
    return pd.concat(frames, axis=1), missing_names


def _axis_model(axis, parameters: dict, regressors: pd.DataFrame) -> tuple[pd.DataFrame, list[str]]:
    """``axis``'s models with the given parameters, as coefficient_fit evaluates the lateral ones;
    an optional term (Cm_alphadot) counts where given."""
    values = reference_values(parameters)
    missing_names, out = [], {}
    for c, xs in axis.models.items():
        if not any(n in values for n in axis.names(c)):
            continue
        y = np.full(len(regressors), values.get(f"{c}_0", 0.0))
        for x in tuple(xs) + tuple(axis.optional.get(c, ())):
            n = f"{c}_{x}"
            if n not in values:
                missing_names += [n] if x in xs else []
                continue
            if x not in regressors:
                raise FlightIDError(f"{n} needs the regressor {x}, which the table lacks")
            y = y + values[n] * regressors[x].to_numpy(dtype=float)
        out[c] = y
    return pd.DataFrame(out, index=regressors.index), missing_names


def record_axes_noted(cmp, rec: FlightRecord, rname: str, axes=None) -> list:
    """The axes of ``axes`` (default the report's) the record has the channels of; for the
    others a note of what it lacks."""
    have, lacking = record_axes(rec, cmp.axes if axes is None else axes)
    for name, miss in lacking.items():
        cmp.skipped.append(f"record {rname} has no {', '.join(miss)}: its {name} figures and fit are omitted")
    return have


def _model_fit(cmp, lab, est, recs) -> dict[str, float]:
    """R² of the model total coefficients against the measured ones over the estimate's records,
    per coefficient of the axes the estimate carries."""
    meas: dict[str, list] = {}
    model: dict[str, list] = {}
    for rec in recs:
        for axis in record_axes_noted(cmp, rec, rec.name, carried_axes([est.parameters])):
            if not fitted_on(est, rec, axis):
                continue
            try:
                X, Y = cmp.tables(rec, axis)
            except FlightIDError as exc:
                cmp.skipped.append(f"{lab}: no {axis.name} model fit on record {rec.name} ({exc})")
                continue
            M, absent = model_coefficients(est.parameters, X)
            if absent:
                cmp.skipped.append(f"{lab}: parameters {', '.join(absent)} missing from the estimate, taken as 0 "
                                   "in the model coefficients")
            for c in M:
                meas.setdefault(c, []).append(Y[c].to_numpy())
                model.setdefault(c, []).append(M[c].to_numpy())
    return {c: r_squared(np.concatenate(meas[c]), np.concatenate(model[c])) for c in meas}


def _within_two_std(table: pd.DataFrame, lab: str, names) -> str | None:
    err, std = table.get(f"{lab} error"), table.get(f"{lab} std")
    if err is None or std is None:
        return None
    err, std = err.reindex(list(names)), std.reindex(list(names))
    ok = err.notna() & std.notna() & (std > 0)
    return f"{int((err[ok].abs() <= 2 * std[ok]).sum())}/{int(ok.sum())}" if ok.any() else None


def _determined(table: pd.DataFrame, lab: str, names) -> pd.Series:
    """The relative errors of ``lab`` on ``names`` that are estimates: a value the method gives and
    determines (a parameter it marks not identifiable holds no estimate)."""
    rel = table[f"{lab} error %"].reindex(list(names))
    ident = table[f"{lab} identifiable"].reindex(list(names))
    return rel[rel.notna() & (ident.astype(object) != False)]  # noqa: E712 (None: not given)


def summary_frame(cmp) -> pd.DataFrame:
    """One row per method: fit, what was estimated, accuracy against the base, time, warnings."""
    rows = []
    for lab, est, recs in zip(cmp.labels, cmp.estimates, cmp.est_records):
        row = {"method": lab, "records": ", ".join(r.name for r in recs) or "-"}
        fit = _model_fit(cmp, lab, est, recs)
        row.update({f"R2 {c}": fit.get(c) for c in report_coefficients(cmp)})
        row["unidentifiable"] = int(sum(1 for e in est.parameters.values() if e.get("identifiable", True) is False))
        row["missing"] = int(sum(1 for a in carried_axes([est.parameters]) for p in a.parameters
                                 if p not in est.parameters))
        if cmp.base is not None:
            derivs, offsets = judged_rows(cmp, DERIVATIVES), judged_rows(cmp, OFFSETS)
            rel = _determined(cmp.table, lab, relative_rows(cmp)).abs()
            row["median |error| %"] = float(rel.median()) if len(rel) else None
            row["median over"] = len(rel)
            row["within 2 std"] = _within_two_std(cmp.table, lab, derivs)
            row["offsets within 2 std"] = _within_two_std(cmp.table, lab, offsets)
        row["time s"] = estimate_timing(est)
        row["warnings"] = len(estimate_warnings(est))
        rows.append(row)
    return pd.DataFrame(rows).set_index("method")


def report_coefficients(cmp) -> list[str]:
    return [c for a in cmp.axes for c in a.coefficients]


def table_rows(cmp, names) -> list[str]:
    """Of ``names``, those the parameter table has a row of, in its order."""
    return [n for n in cmp.table.index if n in names]


def judged_rows(cmp, names) -> list[str]:
    """Of ``names``, the table's rows the base (truth, else reference) gives a value of."""
    col = "truth" if cmp.truth is not None else "reference"
    if col not in cmp.table:
        return []
    return [n for n in table_rows(cmp, names) if pd.notna(cmp.table.loc[n, col])]


def relative_rows(cmp) -> list[str]:
    """The derivatives the median relative error is taken over: a base value of at least
    RELATIVE_ERROR_FLOOR in magnitude."""
    col = "truth" if cmp.truth is not None else "reference"
    return [n for n in judged_rows(cmp, DERIVATIVES) if abs(float(cmp.table.loc[n, col])) >= RELATIVE_ERROR_FLOOR]


def evaluate_combination(label: str, values: dict) -> float | None:
    """Value of 'Cl_da + 0.95*Cl_dr' (the identifiability module's names) from a value table."""
    total = 0.0
    for term in label.split(" + "):
        k, _, name = term.rpartition("*")
        name = name.strip()
        if name not in values:
            return None
        try:
            total += (float(k) if k else 1.0) * values[name]
        except ValueError:
            return None
    return total


def split_stage(note: str) -> tuple[str | None, str]:
    """("stage", "text") of a ``"[stage] text"`` note; (None, note) without a stage."""
    m = re.match(r"^\[([^\]]+)\] (.*)$", str(note))
    return (m.group(1), m.group(2)) if m else (None, str(note))


def record_warnings(rec: FlightRecord) -> list[str]:
    out = []
    recon = rec.meta.get("reconstruction")
    for src in (rec.meta, recon if isinstance(recon, dict) else {}):
        w = src.get("warnings") if isinstance(src, dict) else None
        out += [w] if isinstance(w, str) else [str(x) for x in w or []]
    return out


#: The Delta smoother's advice, and what is true instead once the records were reconstructed.
RECONSTRUCT_FIRST = "reconstruct the flight path first"


AFTER_RECONSTRUCTION = ("the flight-path reconstruction these records went through left them (errors its model "
                        "does not hold; see its innovations)")


def warning_lines(cmp) -> list[str]:
    """Every stage's warnings, each text once with the stages that raised it."""
    raised = [split_stage(n) for n in cmp.notes]
    if cmp.reconstruction is not None:
        raised += [("reconstruction", str(w)) for w in getattr(cmp.reconstruction, "warnings", []) or []]
    for rec, rname in zip(cmp.records, cmp.record_labels):
        raised += [(f"record {rname}", w) for w in record_warnings(rec)]
    for lab, est in zip(cmp.labels, cmp.estimates):
        raised += [(lab, w) for w in estimate_warnings(est)]
    by_text: dict[str, list[str]] = {}
    for src, text in raised:
        if cmp.reconstructed:
            text = text.replace(RECONSTRUCT_FIRST, AFTER_RECONSTRUCTION)
        srcs = by_text.setdefault(text, [])
        if src and src not in srcs:
            srcs.append(src)
    return [(f"[{', '.join(srcs)}] " if srcs else "") + text for text, srcs in by_text.items()]


def independent_regressors(X: pd.DataFrame) -> pd.DataFrame:
    """The regressors less those that are functions of another (alpha² of alpha): the diagnosis
    judges the inputs; how well alpha² is told from alpha is :func:`alpha_term_lines`'."""
    return X.drop(columns=[x for x in ALPHA_TERMS[1:] if x in X])


def axis_users(cmp, rec: FlightRecord, axis) -> list:
    """(label, estimate) of the methods that estimated ``axis``'s parameters from ``rec``: an
    estimate that names the records of each axis (``diagnostics["axis_records"]``, e.g. the
    elevator record on the longitudinal axis, the aileron one on the lateral) is drawn on those."""
    return [(lab, est) for lab, est in cmp.users(rec) if axis.carried_by(est.parameters) and fitted_on(est, rec, axis)]


def fitted_axes(cmp, rec: FlightRecord, axes: list) -> list:
    """Of ``axes``, those some method fitted on ``rec``; all of them where none says (a record
    no estimate used, or estimates naming no records per axis)."""
    named = [est for _, est in cmp.users(rec) if (est.diagnostics or {}).get("axis_records")]
    return [a for a in axes if any(a.carried_by(e.parameters) and fitted_on(e, rec, a) for e in named)] if named else axes


def fitted_on(est, rec: FlightRecord, axis) -> bool:
    """Whether ``est`` fitted ``axis`` on ``rec`` (an estimate naming no records per axis: yes)."""
    return rec.name in ((est.diagnostics or {}).get("axis_records") or {}).get(axis.name, [rec.name])


def alpha_curves(X: pd.DataFrame, Y: pd.DataFrame, users, base: dict | None, base_label: str) -> list:
    """Per longitudinal coefficient whose model has alpha: the measured values against alpha and,
    per method (and the truth/reference), the model line over the record's alpha range with the
    other regressors held at their means, and the method's partial residuals. A method without
    the offset C_0 gets the line through its points' mean, and its legend says so."""
    curves = []
    alpha = X["alpha"].to_numpy(dtype=float)
    grid = np.linspace(alpha.min(), alpha.max(), 61)
    sources = [(lab, reference_values(est.parameters)) for lab, est in users]
    for c, xs in LONGITUDINAL.models.items():
        if "alpha" not in xs:
            continue
        terms = tuple(xs) + tuple(LONGITUDINAL.optional.get(c, ()))
        others = [x for x in terms if x not in ALPHA_TERMS and x in X]
        held = {x: float(X[x].mean()) for x in others}
        measured = Y[c].to_numpy(dtype=float)

        def line(v, a, offset):
            return (offset + sum(v.get(f"{c}_{x}", 0.0) * a ** (2 if x == "alpha2" else 1) for x in ALPHA_TERMS if x in xs)
                    + sum(v.get(f"{c}_{x}", 0.0) * m for x, m in held.items()))

        def partial(v):
            return measured - sum(v.get(f"{c}_{x}", 0.0) * (X[x].to_numpy(dtype=float) - held[x]) for x in others)

        def curve(v, points):
            offset = v.get(f"{c}_0")
            if offset is None:  # no C_0: the line through the points' mean
                offset = float(np.mean(points - line(v, alpha, 0.0)))
            text = ", ".join(f"{c}_{x} = {fmt_value(v.get(f'{c}_{x}'))} /rad" + ("²" if x == "alpha2" else "")
                             for x in ALPHA_TERMS if x in xs)
            return line(v, grid, offset), text + ("" if f"{c}_0" in v else f" (no {c}_0: through its points)")
        cv = F.AlphaCurve(c, alpha, measured, grid, held, {}, {}, {})
        for lab, v in sources:
            if any(n in v for n in LONGITUDINAL.names(c)):
                cv.partial[lab] = partial(v)
                cv.lines[lab], cv.slopes[lab] = curve(v, cv.partial[lab])
        if base and any(n in base for n in LONGITUDINAL.names(c)):
            cv.base_line, cv.slopes[base_label] = curve(base, partial(base))
        if cv.lines:
            curves.append(cv)
    return curves


def output_simulator(axis):
    """The output-error module's simulation of ``axis``'s model as f(estimate, record) -> DataFrame
    of outputs."""
    from ..estimators.output_error import simulate_outputs  # deferred: its model loads numba

    return lambda est, rec: simulate_outputs(est, rec, axis=axis.name)


def output_fit(rec, users, simulate, channels):
    """Measured and model outputs of each output-error estimate on one record, and per output
    (label, channel, rms residual, R²)."""
    models = {}
    for lab, est in users:
        df = simulate(est, rec)
        models[lab] = {c: df[c].to_numpy(dtype=float) for c in channels if c in df}
    measured = {c: rec[c] for c in channels if rec.has(c) and any(c in m for m in models.values())}
    if not measured:
        raise FlightIDError("the record has none of the model's outputs")
    stats = [(lab, c, float(np.sqrt(np.mean((measured[c] - m[c]) ** 2))), r_squared(measured[c], m[c]))
             for lab, m in models.items() for c in measured if c in m]
    return measured, models, stats


def bootstrap_members(diagnostics: dict) -> dict[str, list]:
    """Per parameter, the bootstrap networks' values (refined mode), where the estimate stores them."""
    members = diagnostics.get("bootstrap")
    if isinstance(members, dict) and isinstance(members.get("members"), dict):
        members = members["members"]
    return {k: v for k, v in members.items() if isinstance(v, (list, tuple))} if isinstance(members, dict) else {}
