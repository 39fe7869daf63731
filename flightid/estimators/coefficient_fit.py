"""How well a linear derivative model explains the measured coefficients.

The model is that of CONVENTIONS.md, ``C = C_0 + C_beta beta + C_p p s/V + C_r r s/V + C_da da
+ C_dr dr``, evaluated with an estimate's parameters on a record's measured regressors and
compared with the record's measured coefficients (:mod:`flightid.coefficients`). This gives a
method that does not fit the coefficients directly (output error) the same coefficient-keyed
fit statistics as the others.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from ..coefficients import stacked_tables
from ..records import COEFFICIENTS, REGRESSORS, FlightRecord
from ..statistics import residual_statistics


def model_coefficients(parameters: dict, regressors: pd.DataFrame) -> tuple[pd.DataFrame, list[str]]:
    """Cy, Cl, Cn of the linear model with ``parameters`` ({name: {"value"}} or {name: value};
    a None value counts as missing) on a regressor table; also the parameter names that were
    missing (taken as 0). A coefficient none of whose parameters is given is left out."""
    values = {}
    for k, v in parameters.items():
        v = v.get("value") if isinstance(v, dict) else v
        if v is not None:
            values[k] = float(v)
    missing, out = [], {}
    for c in COEFFICIENTS:
        if not any(f"{c}_{x}" in values for x in ("0",) + REGRESSORS):
            continue
        y = np.full(len(regressors), values.get(f"{c}_0", 0.0))
        for x in REGRESSORS:
            name = f"{c}_{x}"
            if name not in values:
                missing.append(name)
                continue
            y = y + values[name] * regressors[x].to_numpy(dtype=float)
        out[c] = y
    return pd.DataFrame(out), missing


def coefficient_fit(records: list[FlightRecord], parameters: dict) -> dict:
    """{coefficient: residual statistics (and n)} of the linear model with ``parameters`` on the
    records' measured regressors against their measured coefficients."""
    X, Y = stacked_tables(records)
    model, _ = model_coefficients(parameters, X)
    fit = {}
    for c in model.columns:
        measured = Y[c].to_numpy(dtype=float)
        fit[c] = {**residual_statistics(measured - model[c].to_numpy(), measured), "n": int(len(measured))}
    return fit
