"""Equation-error least squares: each coefficient regressed on its model's regressors.

Lateral: Cy, Cl, Cn on beta, p s/V, r s/V, da, dr; longitudinal: CL and Cm on alpha,
q cbar/(2V), de, CD on alpha, alpha^2, de (CONVENTIONS.md "Longitudinal"); the axes a record
is fitted on are those it excites unless asked (``axis``). Per coefficient the linear model
with intercept is fitted by ordinary least squares; the result carries standard errors and, per coefficient, R^2 and the
residual statistics of :func:`flightid.statistics.residual_statistics`. Inputs
the data cannot separate are fitted through their identifiable combination and flagged.
"""

from __future__ import annotations

import time

import numpy as np

from ..coefficients import stacked_tables
from ..errors import FlightIDError
from ..records import COEFFICIENTS, LONGITUDINAL_MODELS, REGRESSORS, Estimate, FlightRecord
from ..statistics import residual_statistics
from . import identifiability as ident
from .base import Estimator, check_choice, combine_axes, used_records


class LeastSquares(Estimator):
    """Equation-error ordinary least squares.

    Parameters
    ----------
    regressors : the regressor names of the lateral linear model (default: beta, p, r, da, dr).
    axis : "auto" (default: each record on the axes whose control inputs it moves, stated in
        ``diagnostics["axis_selection"]``), "lateral", "longitudinal" or "both".

    Std of an estimate: its ordinary least-squares standard error.
    """

    method = "ls"

    def __init__(self, regressors=REGRESSORS, axis="auto"):
        self.regressors = regressors
        self.axis = axis

    def _checked_options(self) -> None:
        check_choice("axis", self.axis, ident.AXIS_CHOICES)
        if isinstance(self.regressors, str) or not all(isinstance(x, str) for x in self.regressors):
            raise FlightIDError(f"regressors must be a list of names (known: {', '.join(REGRESSORS)})")
        bad = [x for x in self.regressors if x not in REGRESSORS]
        if bad:
            raise FlightIDError(f"unknown regressor '{bad[0]}' (known: {', '.join(REGRESSORS)})")

    def fit(self, records: FlightRecord | list[FlightRecord]) -> Estimate:
        started = time.perf_counter()
        self._checked_options()
        by_axis, statement, warnings = ident.records_by_axis(records, self.axis, "ls")
        parts = {a: (self._fit_lateral if a == "lateral" else _fit_longitudinal)(rs) for a, rs in by_axis.items()}
        params, fit, axis_warnings, diagnostics = combine_axes(parts, statement)
        return self._result(used_records(by_axis), params, started, fit=fit, warnings=warnings + axis_warnings,
                            diagnostics=diagnostics)

    def _fit_lateral(self, recs: list[FlightRecord]) -> tuple[dict, dict, list, dict]:
        """Parameters, fit, warnings and diagnostics of Cy, Cl, Cn."""
        regressors = tuple(self.regressors)
        X, Y = stacked_tables(recs)
        X = X[list(regressors)]
        diagnosis = ident.diagnose(X)
        bad = diagnosis.unidentifiable()
        columns, groups, A = _design(X, regressors, diagnosis, "per coefficient")
        n = len(A)
        params, fit, combos = {}, {}, {}
        for coef in COEFFICIENTS:
            entries, fit[coef], found = _fit_coefficient(coef, A, Y[coef].to_numpy(), columns, groups,
                                                         regressors, diagnosis)
            params.update(entries)
            combos.update(found)
        ident.mark_unidentifiable(params, diagnosis)
        for e in params.values():
            if e.get("identifiable", True):
                e.pop("identifiable", None)
        diagnostics = {"identifiability": diagnosis.to_dict(), "samples": n}
        if combos:
            diagnostics["combinations"] = combos
        if bad:
            diagnostics["unidentifiable"] = {f"{c}_{x}": why for c in COEFFICIENTS for x, why in bad.items()}
        return params, fit, list(diagnosis.warnings), diagnostics


def _fit_longitudinal(recs: list[FlightRecord]) -> tuple[dict, dict, list, dict]:
    """Parameters, fit, warnings and diagnostics of CL, CD, Cm, each on its own regressors
    (diagnosed per coefficient: CD has no q, so a q moving with de does not spoil CD_de)."""
    X, Y = stacked_tables(recs, axis="longitudinal")
    params, fit, combos, unident, warnings = {}, {}, {}, {}, []
    for coef, xs in LONGITUDINAL_MODELS.items():
        diagnosis = ident.diagnose(X[list(xs)], derived={"alpha2": "alpha"})
        bad = diagnosis.unidentifiable()
        columns, groups, A = _design(X, xs, diagnosis, f"of {coef}")
        entries, fit[coef], found = _fit_coefficient(coef, A, Y[coef].to_numpy(), columns, groups, xs, diagnosis)
        ident.mark_unidentifiable(entries, diagnosis)
        params.update(entries)
        combos.update(found)
        unident.update({f"{coef}_{x}": why for x, why in bad.items()})
        warnings += [w for w in diagnosis.warnings if w not in warnings]
        if coef == "CL":
            identifiability = diagnosis.to_dict()
    for e in params.values():
        if e.get("identifiable", True):
            e.pop("identifiable", None)
    diagnostics = {"identifiability": identifiability, "samples": len(X)}
    if combos:
        diagnostics["combinations"] = combos
    if unident:
        diagnostics["unidentifiable"] = unident
    return params, fit, warnings, diagnostics


def _design(X, regressors, diagnosis, what: str) -> tuple[list[str], list, np.ndarray]:
    """Columns (:func:`_design_columns`), their groups and the design matrix on the table ``X``;
    too few samples for its columns is a one-line error naming ``what`` was fitted."""
    columns, groups = _design_columns(regressors, diagnosis.unidentifiable(), diagnosis)
    A = np.column_stack([np.ones(len(X))] + [X[c].to_numpy() for c in columns[1:]])
    n, k = A.shape
    if n <= k:
        raise FlightIDError(f"too few samples ({n}) for {k} parameters {what}")
    return columns, groups, A


def _design_columns(regressors, bad, diagnosis) -> tuple[list[str], list]:
    """Columns of the design: intercept, each separable regressor, one column per inseparable
    group (its lead input); beside each, the group it stands for (None for a plain column)."""
    columns, groups = ["0"], [None]
    for x in regressors:
        if x not in bad:
            columns.append(x)
            groups.append(None)
    for g in diagnosis.groups:
        columns.append(g["members"][0])
        groups.append(g)
    return columns, groups


def _fit_coefficient(coef, A, y, columns, groups, regressors, diagnosis) -> tuple[dict, dict, dict]:
    """OLS of one coefficient: its parameter entries, fit statistics and group combinations."""
    n, k = A.shape
    theta, *_ = np.linalg.lstsq(A, y, rcond=None)
    res = y - A @ theta
    s2 = float(res @ res) / (n - k)
    cov = s2 * np.linalg.pinv(A.T @ A)          # cov = s^2 (A'A)^-1
    se = np.sqrt(np.clip(np.diag(cov), 0, None))
    fit = {**residual_statistics(res, y), "n": n}
    entries = {f"{coef}_{x}": {"value": 0.0, "std": None, "identifiable": False} for x in ("0",) + tuple(regressors)}
    combos = {}
    for j, (c, g) in enumerate(zip(columns, groups)):
        if g is None:
            entries[f"{coef}_{c}"] = {"value": float(theta[j]), "std": float(se[j])}
            continue
        # theta[j] multiplies the group's lead input: it is sum_m k_m C_m.
        combos[diagnosis.combination_name(coef, g)] = {"value": float(theta[j]), "std": float(se[j])}
        w = np.array([g["ratios"][m] for m in g["members"]])
        for m, wm in zip(g["members"], w):  # minimum-norm split, not an estimate
            entries[f"{coef}_{m}"]["value"] = float(theta[j] * wm / (w @ w))
    return entries, fit, combos
