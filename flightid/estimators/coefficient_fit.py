"""How well a linear derivative model explains the measured coefficients.

The models are those of CONVENTIONS.md: ``C = C_0 + C_beta beta + C_p p s/V + C_r r s/V + C_da da
+ C_dr dr`` for Cy, Cl, Cn, and the longitudinal ``CL``, ``CD``, ``Cm`` of section
"Longitudinal", evaluated with an estimate's parameters on a record's measured regressors and
compared with the record's measured coefficients (:mod:`flightid.coefficients`). This gives a
method that does not fit the coefficients directly (output error) the same coefficient-keyed
fit statistics as the others.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from ..coefficients import AXIS_COEFFICIENTS, stacked_tables
from ..records import COEFFICIENTS, LONGITUDINAL_MODELS, REGRESSORS, FlightRecord
from ..statistics import residual_statistics

#: coefficient -> the regressors of its linear model (the columns of ``regressor_table``).
MODELS = {**{c: REGRESSORS for c in COEFFICIENTS}, **LONGITUDINAL_MODELS}


def model_coefficients(parameters: dict, regressors: pd.DataFrame) -> tuple[pd.DataFrame, list[str]]:
    """The coefficients of the linear models with ``parameters`` ({name: {"value"}} or
    {name: value}; a None value counts as missing) on a regressor table; also the parameter
    names that were missing (taken as 0). A coefficient none of whose parameters is given, or
    whose regressors the table lacks (the other axis), is left out."""
    values = {}
    for k, v in parameters.items():
        v = v.get("value") if isinstance(v, dict) else v
        if v is not None:
            values[k] = float(v)
    missing, out = [], {}
    for c, xs in MODELS.items():
        if not any(f"{c}_{x}" in values for x in ("0",) + xs) or not all(x in regressors for x in xs):
            continue
        y = np.full(len(regressors), values.get(f"{c}_0", 0.0))
        for x in xs:
            name = f"{c}_{x}"
            if name not in values:
                missing.append(name)
                continue
            y = y + values[name] * regressors[x].to_numpy(dtype=float)
        out[c] = y
    return pd.DataFrame(out), missing


def coefficient_fit(records: list[FlightRecord], parameters: dict, axis: str = "lateral") -> dict:
    """{coefficient: residual statistics (and n)} of the linear model of ``axis`` ("lateral" or
    "longitudinal") with ``parameters`` on the records' measured regressors against their
    measured coefficients."""
    X, Y = stacked_tables(records, axis=axis)
    model, _ = model_coefficients(parameters, X)
    fit = {}
    for c in model.columns:
        if c not in AXIS_COEFFICIENTS[axis]:
            continue
        measured = Y[c].to_numpy(dtype=float)
        fit[c] = {**residual_statistics(measured - model[c].to_numpy(), measured), "n": int(len(measured))}
    return fit
