"""Equation-error least squares: each coefficient regressed on beta, p s/V, r s/V, da, dr.

Per coefficient the linear model of CONVENTIONS.md with intercept is fitted by ordinary
least squares; the result carries standard errors and, per coefficient, R^2 and the
residual statistics of :func:`flightid.statistics.residual_statistics`. Inputs
the data cannot separate are fitted through their identifiable combination and flagged.
"""

from __future__ import annotations

import time

import numpy as np

from ..coefficients import stacked_tables
from ..errors import FlightIDError
from ..records import COEFFICIENTS, REGRESSORS, Estimate, FlightRecord, as_records
from ..statistics import residual_statistics
from . import identifiability as ident
from .base import Estimator


class LeastSquares(Estimator):
    """Equation-error ordinary least squares.

    Parameters
    ----------
    regressors : the regressor names of the linear model (default: beta, p, r, da, dr).

    Std of an estimate: its ordinary least-squares standard error.
    """

    method = "ls"

    def __init__(self, regressors=REGRESSORS):
        self.regressors = regressors

    def _checked_options(self) -> None:
        if isinstance(self.regressors, str) or not all(isinstance(x, str) for x in self.regressors):
            raise FlightIDError(f"regressors must be a list of names (known: {', '.join(REGRESSORS)})")
        bad = [x for x in self.regressors if x not in REGRESSORS]
        if bad:
            raise FlightIDError(f"unknown regressor '{bad[0]}' (known: {', '.join(REGRESSORS)})")

    def fit(self, records: FlightRecord | list[FlightRecord]) -> Estimate:
        started = time.perf_counter()
        self._checked_options()
        recs = as_records(records, "ls")
        regressors = tuple(self.regressors)
        X, Y = stacked_tables(recs)
        X = X[list(regressors)]
        diagnosis = ident.diagnose(X)
        bad = diagnosis.unidentifiable()
        columns, groups = _design_columns(regressors, bad, diagnosis)
        A = np.column_stack([np.ones(len(X))] + [X[c].to_numpy() for c in columns[1:]])
        n, k = A.shape
        if n <= k:
            raise FlightIDError(f"too few samples ({n}) for {k} parameters per coefficient")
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
        return self._result(recs, params, started, fit=fit, warnings=diagnosis.warnings, diagnostics=diagnostics)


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
