"""Equation-error least squares: each coefficient regressed on beta, p s/V, r s/V, da, dr.

Per coefficient the linear model of CONVENTIONS.md with intercept is fitted by ordinary
least squares; the result carries standard errors, R^2 and residual diagnostics. Inputs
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


class LeastSquares:
    """Equation-error ordinary least squares.

    Parameters
    ----------
    regressors : the regressor names of the linear model (default: beta, p, r, da, dr).
    """

    method = "ls"

    def __init__(self, regressors=REGRESSORS):
        self.regressors = tuple(regressors)

    def fit(self, records: FlightRecord | list[FlightRecord]) -> Estimate:
        t0 = time.perf_counter()
        recs = as_records(records, "ls")
        X, Y = stacked_tables(recs)
        X = X[list(self.regressors)]
        diagnosis = ident.diagnose(X)
        bad = diagnosis.unidentifiable()
        # Design: intercept, each separable regressor, one column per inseparable group.
        columns, weights = ["0"], [None]
        for x in self.regressors:
            if x not in bad:
                columns.append(x)
                weights.append(None)
        for g in diagnosis.groups:
            columns.append(g["members"][0])
            weights.append(g)
        A = np.column_stack([np.ones(len(X))] + [X[c].to_numpy() for c in columns[1:]])
        n, k = A.shape
        if n <= k:
            raise FlightIDError(f"too few samples ({n}) for {k} parameters per coefficient")
        params, fit, cov_by_coef, combos = {}, {}, {}, {}
        for coef in COEFFICIENTS:
            y = Y[coef].to_numpy()
            theta, *_ = np.linalg.lstsq(A, y, rcond=None)
            res = y - A @ theta
            s2 = float(res @ res) / (n - k)
            cov = s2 * np.linalg.pinv(A.T @ A)
            se = np.sqrt(np.clip(np.diag(cov), 0, None))
            fit[coef] = residual_statistics(res, y)
            fit[coef]["n"] = n
            entries = {f"{coef}_{x}": {"value": 0.0, "std": None, "identifiable": False} for x in ("0",) + self.regressors}
            for j, (c, g) in enumerate(zip(columns, weights)):
                if g is None:
                    entries[f"{coef}_{c}"] = {"value": float(theta[j]), "std": float(se[j])}
                else:
                    # theta[j] multiplies the group's lead input: it is sum_m k_m C_m.
                    label = diagnosis.combination_name(coef, g)
                    combos[label] = {"value": float(theta[j]), "std": float(se[j])}
                    w = np.array([g["ratios"][m] for m in g["members"]])
                    for m, wm in zip(g["members"], w):  # minimum-norm split, not an estimate
                        entries[f"{coef}_{m}"]["value"] = float(theta[j] * wm / (w @ w))
            params.update(entries)
            cov_by_coef[coef] = ([f"{coef}_{c}" for c in columns], cov)
        ident.mark_unidentifiable(params, diagnosis)
        for name, e in params.items():
            if not e.get("identifiable", True):
                e["identifiable"] = False
            else:
                e.pop("identifiable", None)
        diagnostics = {
            "fit": fit,
            "identifiability": diagnosis.to_dict(),
            "warnings": list(diagnosis.warnings),
            "samples": n,
            "timing_s": time.perf_counter() - t0,
        }
        if combos:
            diagnostics["combinations"] = combos
        if bad:
            diagnostics["unidentifiable"] = {f"{c}_{x}": why for c in COEFFICIENTS for x, why in bad.items()}
        return Estimate(self.method, params, [r.name for r in recs] if len(recs) > 1 else recs[0].name, diagnostics)
