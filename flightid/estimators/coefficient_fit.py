"""How well a linear derivative model explains the measured coefficients.

The models are those of CONVENTIONS.md on both axes (:mod:`.axes`) and any model file's
terms the parameters name (``Cn_beta**3``, :mod:`flightid.models.terms`): lateral ``C = C_0 +
C_beta beta + C_p p s/V + C_r r s/V + C_da da + C_dr dr`` and longitudinal CL, CD, Cm on alpha,
alpha^2, q cbar/(2V), de (and Cm_alphadot where an estimate has it), evaluated with an
estimate's parameters on a record's measured regressors and compared with the record's
measured coefficients (:mod:`flightid.coefficients`). This gives a method that does not fit
the coefficients directly (output error) the same coefficient-keyed fit statistics as the others.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from ..coefficients import stacked_tables
from ..records import FlightRecord
from ..statistics import residual_statistics
from ..models import axes as ax
from ..models.terms import is_contract_column, model_from_parameters, term_columns

#: Optional model terms: coefficient -> regressor, used where the parameters include them.
OPTIONAL_TERMS = {"Cm": ("alphadot",)}


def parameter_values(parameters: dict) -> dict:
    """{name: float} of the parameters given ({name: {"value"}} or {name: value}; None is missing)."""
    values = {}
    for k, v in parameters.items():
        v = v.get("value") if isinstance(v, dict) else v
        if v is not None:
            values[k] = float(v)
    return values


def _terms(coef: str, axis: str, values: dict) -> tuple[str, ...]:
    optional = tuple(x for x in OPTIONAL_TERMS.get(coef, ()) if f"{coef}_{x}" in values)
    return ax.models(axis)[coef] + optional


def model_coefficients(parameters: dict, regressors: pd.DataFrame) -> tuple[pd.DataFrame, list[str]]:
    """The linear models' coefficients (Cy, Cl, Cn, CL, CD, Cm) with ``parameters``
    ({name: {"value"}} or {name: value}; a None value counts as missing) on a regressor table;
    also the parameter names that were missing (taken as 0). A coefficient none of whose
    parameters is given, or whose regressors the table lacks, is left out."""
    values = parameter_values(parameters)
    missing, out = [], {}
    for axis in ax.AXES:
        for c in ax.coefficients(axis):
            terms = _terms(c, axis, values)
            terms += tuple(x for x in regressors.columns if f"{c}_{x}" in values and x not in terms)
            if not any(f"{c}_{x}" in values for x in ("0",) + terms) or not all(x in regressors for x in terms):
                continue
            y = np.full(len(regressors), values.get(f"{c}_0", 0.0))
            for x in terms:
                name = f"{c}_{x}"
                if name not in values:
                    missing.append(name)
                    continue
                y = y + values[name] * regressors[x].to_numpy(dtype=float)
            out[c] = y
    return pd.DataFrame(out), missing


def coefficient_fit(records: list[FlightRecord], parameters: dict, axis: str | None = None) -> dict:
    """{coefficient: residual statistics (and n)} of the linear model with ``parameters`` on the
    records' measured regressors against their measured coefficients, for ``axis`` ("lateral"
    or "longitudinal"; None: every axis the parameters belong to)."""
    values = parameter_values(parameters)
    fit = {}
    for axis in ax.AXES if axis is None else (axis,):
        if not any(ax.axis_of(k) == axis for k in values):
            continue
        extra = tuple(dict.fromkeys(x for c in ax.coefficients(axis) for x in _terms(c, axis, values)
                                    if x in OPTIONAL_TERMS.get(c, ())))
        X, Y = stacked_tables(records, extra, axis)
        terms = [t for ts in model_from_parameters(values, axis).values() for t in ts if not is_contract_column(t, axis)]
        if terms:  # a model file's terms (an estimate names them in its parameters)
            X = pd.concat([X, term_columns(records, axis, list(dict.fromkeys(terms)))], axis=1)
        model, _ = model_coefficients(parameters, X)
        for c in model.columns:
            measured = Y[c].to_numpy(dtype=float)
            fit[c] = {**residual_statistics(measured - model[c].to_numpy(), measured), "n": int(len(measured))}
    return fit
