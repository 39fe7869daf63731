"""Equation-error least squares of the lateral (Cy, Cl, Cn) and longitudinal (CL, CD, Cm) models.

Per coefficient the linear model of CONVENTIONS.md with intercept is fitted by ordinary
least squares on that coefficient's own regressors (lateral: beta, p s/V, r s/V, da, dr;
longitudinal: CL and Cm on alpha, q cbar/(2V), de, CD on alpha, alpha^2, de; optionally
Cm_alphadot); the result carries standard errors (by default corrected for coloured
residuals, :func:`colored_covariance`) and, per coefficient, R^2 and the residual statistics
of :func:`flightid.statistics.residual_statistics`. The axes come from
:func:`.axes.select_axes`. Inputs the data cannot separate (:mod:`.identifiability`, one
diagnosis per set of regressors) are fitted through their identifiable combination and flagged.
A model declaring Kirchhoff's separation state (``model="kirchhoff"``) is fitted to the
measured coefficients by :func:`.stall_fit.stall_axis_fit` (its parameters are not linear).
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from ..coefficients import stacked_tables
from ..errors import FlightIDError
from ..records import FlightRecord
from ..base import check_integer
from ..statistics import (JACKKNIFE_BLOCKS, block_jackknife, block_starts, colored_sandwich,
                          residual_autocovariance, residual_statistics, with_structure_error)
from ..models import axes as ax
from ..models.axis import axis_model
from ..models.model_file import contract_terms, models_of
from ..models.terms import parse_term, term_columns
from . import identifiability as ident
from .axis_fit import AxisEstimator, AxisFit
from .stall_fit import stall_axis_fit

#: The optional longitudinal extra: Cm_alphadot on alphadot cbar/(2V).
ALPHADOT = "alphadot"


class LeastSquares(AxisEstimator):
    """Equation-error ordinary least squares.

    Parameters
    ----------
    regressors : None (the contract's models), a list of regressor names of one axis (that of
        its first name: each coefficient of that axis is regressed on them, e.g. a lateral
        subset), or a dict {coefficient: [names]} for the coefficients to change.
    axis : "auto" (default: each record on the axes whose control inputs it moves, stated in
        ``diagnostics["axis_selection"]``), "lateral", "longitudinal" or "both": :mod:`.axes`.
    alphadot : add Cm_alphadot (alphadot cbar/(2V)) to the Cm model.
    colored_residual_correction : widen the standard errors for coloured residuals (default;
        :func:`colored_covariance`, the time-domain correction of Morelli & Klein that SIDPAC
        applies by default); False: the plain s^2 (X'X)^-1, which assumes white residuals.
    jackknife_blocks : contiguous blocks per record of the delete-a-block jackknife that
        measures model-structure error (:func:`~flightid.statistics.block_jackknife`, exact for
        least squares; default 16); 0: none.
    model : a model file (docs/guide.md "Model structure"): its axis's coefficients are regressed
        on the file's terms (in place of ``regressors``); an internal state it declares is not
        fitted here (output error fits it), except Kirchhoff's separation point (``"kirchhoff"``,
        the built-in stall model, or ``[state.x] kind = "kirchhoff"``): its longitudinal axis is
        the stall model fitted to the measured coefficients by maximum likelihood, the state
        integrated along the measured alpha (:mod:`.stall_fit`; no jackknife).

    Std of an estimate: its least-squares standard error, the wider of the plain one and the
    coloured-residual corrected one, replaced by the block jackknife's where that is
    significantly wider (:func:`~flightid.statistics.with_structure_error`; each kind in
    ``diagnostics["standard_errors"]``).
    """

    method = "ls"

    def __init__(self, regressors: list[str] | None = None, axis="auto", alphadot=False, colored_residual_correction=True,
                 jackknife_blocks=JACKKNIFE_BLOCKS, model=None):
        self.regressors = regressors
        self.axis = axis
        self.alphadot = alphadot
        self.colored_residual_correction = colored_residual_correction
        self.jackknife_blocks = jackknife_blocks
        self.model = model

    def _checked_options(self) -> None:
        ax.check_axis(self.axis)
        if not isinstance(self.alphadot, bool):
            raise FlightIDError(f"alphadot must be true or false; got {self.alphadot!r}")
        if not isinstance(self.colored_residual_correction, bool):
            raise FlightIDError(f"colored_residual_correction must be true or false; got "
                                f"{self.colored_residual_correction!r}")
        check_integer("jackknife_blocks", self.jackknife_blocks, 0)
        stall = models_of(self.model, "longitudinal")
        if _stall_state(stall) is not None:
            if self.alphadot:
                raise FlightIDError("alphadot: the kirchhoff stall model has no Cm_alphadot (its alphadot acts "
                                    "through the separation's tau2)")
            if stall.terms != contract_terms("longitudinal"):
                raise FlightIDError("the kirchhoff stall model takes the contract's terms only (least squares "
                                    "fits all 18 of its parameters)")
        for axis in ax.AXES:
            self._models(axis)

    def _models(self, axis: str) -> dict:
        """{coefficient: regressors} of one axis with the options applied (checked)."""
        spec = models_of(self.model, axis)
        if spec is not None:
            models = dict(spec.terms)
            if axis == "longitudinal" and self.alphadot:
                models["Cm"] = models["Cm"] + (ALPHADOT,)
            return models
        models = ax.models(axis)
        if axis == "longitudinal" and self.alphadot:
            models["Cm"] = models["Cm"] + (ALPHADOT,)
        given = self.regressors
        if given is None:
            return models
        known = ax.regressors(axis) + ((ALPHADOT,) if axis == "longitudinal" else ())
        if isinstance(given, dict):
            every = ax.coefficients("lateral") + ax.coefficients("longitudinal")
            unknown = [c for c in given if c not in every]
            if unknown:
                raise FlightIDError(f"regressors given for unknown coefficient '{unknown[0]}' (known: {', '.join(every)})")
            changes = {c: names for c, names in given.items() if c in models}
        else:  # a list: the regressors of the axis its first name belongs to
            _check_names(given, ax.regressors("lateral") + ax.regressors("longitudinal") + (ALPHADOT,))
            own = "lateral" if given and given[0] in ax.regressors("lateral") else "longitudinal"
            changes = {c: given for c in models} if own == axis else {}
        for c, names in changes.items():
            _check_names(names, known)
            models[c] = tuple(names)
        return models

    def _fit_axis(self, recs: list[FlightRecord], axis: str) -> AxisFit:
        """Parameters, fit, warnings and diagnostics of one axis's coefficients, each on its own
        regressors (diagnosed per set of regressors: CD has no q, so a q moving with de does
        not spoil CD_de)."""
        state = _stall_state(models_of(self.model, axis))
        if state is not None:
            return stall_axis_fit(recs, axis_model(axis, self.model), state.given, self.colored_residual_correction)
        models = self._models(axis)
        extra = tuple(dict.fromkeys(x for names in models.values() for x in names if x == ALPHADOT))
        X, Y = stacked_tables(recs, extra, axis)
        X, derived, notes = _with_terms(X, recs, axis, models, models_of(self.model, axis))
        lengths = [len(r) for r in recs]
        ends = np.cumsum(lengths)[:-1] if self.colored_residual_correction else None
        blocks = block_starts(lengths, self.jackknife_blocks) if self.jackknife_blocks else None
        diagnoses = ident.diagnose_models(X, models, derived)
        params, fit, combos, unident, plain = {}, {}, {}, {}, {}
        for coef, names in models.items():
            diagnosis = diagnoses[coef]
            bad = diagnosis.unidentifiable()
            columns, groups, A = _design(X, names, diagnosis, f"of {coef}")
            entries, fit[coef], found, plain[coef] = _fit_coefficient(coef, A, Y[coef].to_numpy(), columns, groups,
                                                                       names, diagnosis, ends, blocks)
            params.update(entries)
            combos.update(found)
            unident.update({f"{coef}_{x}": why for x, why in bad.items() if x in names})
        diagnostics = {"identifiability": ident.diagnoses_to_dict(diagnoses), "samples": int(len(X)),
                       "standard_errors": _standard_errors(plain, ends is not None, blocks is not None)}
        if combos:
            diagnostics["combinations"] = combos
        if unident:
            diagnostics["unidentifiable"] = unident
        return AxisFit(params, fit, notes + ident.diagnosis_warnings(diagnoses), diagnostics)


def _stall_state(spec):
    """The Kirchhoff separation state a model declares (:class:`~flightid.models.kirchhoff.KirchhoffState`), or None."""
    states = spec.state_models.values() if spec is not None else ()
    return next((m for m in states if getattr(m, "kind", None) == "kirchhoff"), None)


def _with_terms(X, recs, axis: str, models: dict, spec) -> tuple:
    """The regressor table with a column for each model term it lacks, the terms' base
    variables for the identifiability diagnosis (a term is never merged with its variable),
    and notes (a declared internal state is not fitted by least squares)."""
    names = list(dict.fromkeys(x for xs in models.values() for x in xs if x not in X.columns))
    notes = [f"{axis}: the internal state '{n}' of the model is not fitted by least squares (output error fits it)"
             for n in (spec.states if spec is not None else ())]
    if not names:
        return X, None, notes
    variables = spec.state_variables() if spec is not None else ()
    extra = term_columns(recs, axis, names, variables)
    X = pd.concat([X, extra], axis=1)
    base = {c: parse_term(c, axis, variables).variables[0] for c in extra.columns}
    return X, {c: b for c, b in base.items() if b in X.columns and b != c}, notes


def _check_names(names, known) -> None:
    if isinstance(names, str) or not isinstance(names, (list, tuple)) or not all(isinstance(x, str) for x in names):
        raise FlightIDError(f"regressors must be a list of names (known: {', '.join(known)})")
    bad = [x for x in names if x not in known]
    if bad:
        raise FlightIDError(f"unknown regressor '{bad[0]}' (known: {', '.join(known)})")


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


def _fit_coefficient(coef, A, y, columns, groups, regressors, diagnosis, ends, blocks=None) -> tuple:
    """OLS of one coefficient: its parameter entries, fit statistics, group combinations and its
    standard errors of each kind {kind: {column: se}}. ``ends``: the first row of each record
    after the first (the coloured-residual correction, per record), or None for none;
    ``blocks``: the first row of each jackknife block (:func:`jackknife_covariance`), or None."""
    n = len(y)
    theta, res, s2, P = ordinary_least_squares(A, y)
    kinds = {"plain": np.sqrt(np.clip(np.diag(s2 * P), 0, None))}          # cov = s^2 (A'A)^-1
    if ends is not None:
        kinds["colored"] = np.sqrt(np.clip(np.diag(colored_covariance(A, res, P, ends)), 0, None))
    se = np.fmax.reduce(list(kinds.values()))
    if blocks is not None:
        kinds["jackknife"] = np.sqrt(np.clip(np.diag(jackknife_covariance(A, res, blocks)), 0, None))
        se = with_structure_error(se, kinds["jackknife"], len(blocks))
    fit = {**residual_statistics(res, y), "n": n}
    entries, combos = coefficient_entries(coef, theta, se, columns, groups, ("0",) + tuple(regressors), diagnosis)
    return entries, fit, combos, {kind: dict(zip(columns, v.tolist())) for kind, v in kinds.items()}


def ordinary_least_squares(A: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray, float, np.ndarray]:
    """OLS of ``y`` on the design ``A``: the estimate, the residuals, the residual variance
    s^2 and P = (A'A)^-1 (pseudo-inverse). Solved on columns scaled to unit norm, so that a
    column of tiny values (a model term's p**3 of a normalised rate) is not cut off as a null
    direction beside the intercept."""
    n, k = A.shape
    scale = np.linalg.norm(A, axis=0)
    scale[scale == 0] = 1.0
    As = A / scale
    theta = np.linalg.lstsq(As, y, rcond=None)[0] / scale
    res = y - A @ theta
    s2 = float(res @ res) / max(n - k, 1)
    P = np.linalg.pinv(As.T @ As) / np.outer(scale, scale)
    return theta, res, s2, P


def jackknife_covariance(A: np.ndarray, res: np.ndarray, blocks) -> np.ndarray:
    """Delete-a-block jackknife covariance of least-squares estimates (design ``A``, residuals
    ``res`` at the estimate, blocks starting at the rows ``blocks``): exact refits, in closed
    form (:func:`~flightid.statistics.block_jackknife`)."""
    starts = np.asarray(blocks, dtype=int)
    G = np.add.reduceat(A * res[:, None], starts, axis=0)
    Fb = np.add.reduceat(A[:, :, None] * A[:, None, :], starts, axis=0)
    return block_jackknife(A.T @ A, G, Fb)


def colored_covariance(A: np.ndarray, res: np.ndarray, P: np.ndarray, ends=()) -> np.ndarray:
    """Covariance of least-squares estimates whose residuals are coloured (Morelli & Klein,
    ch. 5; SIDPAC's default): P [sum_i sum_j A_i' R(i - j) A_j] P n / (n - k), P = (A'A)^-1,
    R the residual's autocovariance (:func:`~flightid.statistics.residual_autocovariance`)
    within each record (rows split at ``ends``; records are independent of each other). With
    white residuals it is the plain s^2 P; the correction only ever widens the plain standard
    error where it is taken as the std (below it is the scatter of the autocovariance estimate)."""
    n, k = A.shape
    M = np.zeros((k, k))
    for rows in np.split(np.arange(n), ends):
        M += colored_sandwich(A[rows], residual_autocovariance(res[rows]))
    return P @ M @ P * (n / max(n - k, 1))


def _standard_errors(kinds: dict, corrected: bool, jackknife: bool) -> dict:
    """What the stds are, with the standard error of each kind of each parameter beside them."""
    used = (["coloured-residual corrected (Morelli & Klein)"] if corrected else []) + \
        []
    out = {"kind": ("the wider of plain s^2 (X'X)^-1 and " + used[0] if used else "plain s^2 (X'X)^-1")
           + ("; the block jackknife where significantly wider (model-structure error)" if jackknife else "")}
    for kind in ("plain", "colored", "jackknife"):
        if any(kind in k for k in kinds.values()):
            out[kind] = {f"{c}_{x}": v for c, k in kinds.items() for x, v in k.get(kind, {}).items()}
    return out


def coefficient_entries(coef, theta, se, columns, groups, names, diagnosis) -> tuple[dict, dict]:
    """The parameter entries ``{coef}_{name}`` of one coefficient's fitted design ``columns``
    (values ``theta``, standard errors ``se``; :func:`_design_columns`), each unidentifiable one
    flagged, and the identifiable combinations of its inseparable groups."""
    entries = {f"{coef}_{x}": {"value": 0.0, "std": None, "identifiable": False} for x in names}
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
    ident.mark_unidentifiable(entries, diagnosis)
    for e in entries.values():
        if e.get("identifiable", True):
            e.pop("identifiable", None)
    return entries, combos
