"""The Kirchhoff stall model fitted to the measured coefficients by maximum likelihood.

FVSysID's test case 27 identifies the ATTAS's quasi-steady stall this way: output error on
the *regression* form of the model, the outputs being the measured CL, CD, Cm (from the
accelerations and the pitch acceleration, the thrust removed) and the measured alpha history
driving the separation point x (:func:`flightid.models.kirchhoff.coefficients_along`; the fits
take the stall model's axis class, :class:`~flightid.models.kirchhoff.KirchhoffAxis`, and use its
coefficient form, so that no estimator imports the stall model: only a model declaring it does). Unlike
the flown model of ``OutputError(model="kirchhoff")`` it needs no integration of the motion
over a long, slowly decelerating record (whose airspeed and height drift with any error of
the thrust and drag), and it reads what the accelerometers say about the coefficients at each
sample.

:func:`fit_stall_coefficients` starts from :func:`~flightid.models.kirchhoff.fit_coefficients`
(equation error: the model's start values), then Gauss-Newton on det(R), R the coefficients' residual covariance
(diagonal) re-estimated each iteration; stds are the Cramér-Rao bounds, widened by the
coloured-residual correction as output error's are (the wider of the two).
:func:`stall_axis_fit` gives the same fit as the longitudinal axis of an estimate: least squares
(``flightid estimate --method ls --model kirchhoff``) fits a model declaring the Kirchhoff state
this way.

It is equation error: the measured alpha, q and de drive the model as if exact. Noise on them
(alpha above all, which also gives alphadot and the separation's argument) biases the
separation's parameters as noisy regressors bias any equation-error estimate; the stds do not
include that bias.
"""

from __future__ import annotations

import numpy as np

from ..records import FlightRecord
from ..statistics import cross_sandwich, residual_statistics, theil_inequality
from .axis_fit import AxisFit

COEFFICIENTS = ("CL", "CD", "Cm")
#: Gauss-Newton iterations at most; the relative change of det(R) that ends them.
MAX_ITERATIONS, TOLERANCE = 50, 1e-7


def _model(theta: np.ndarray, along: list[dict], model) -> np.ndarray:
    """Stacked model coefficients (N, 3) of the parameter vector (``model.form_parameters`` order)."""
    values = dict(zip(model.form_parameters, theta))
    falling = model.hysteresis == "falling"
    return np.concatenate([np.column_stack([model.coefficients_along(values, m, falling)[c] for c in COEFFICIENTS])
                           for m in along])


def _sensitivities(theta: np.ndarray, along: list[dict], model, free: np.ndarray) -> np.ndarray:
    """dY/dtheta (N, 3, p), zero for a fixed parameter: exact for the parameters the model is
    linear in (their design columns, :func:`~.kirchhoff.design_columns`), central differences
    for the separation's four."""
    parameters = model.form_parameters
    values = dict(zip(parameters, theta))
    names = [f"x_{p}" for p in model.separation_parameters]
    S = np.zeros((sum(len(m["alpha"]) for m in along), len(COEFFICIENTS), len(theta)))
    row = 0
    for m in along:
        x = model.separation_along(m["alpha"], m["alphadot"], m["h"], *(values[n] for n in names),
                                   model.hysteresis == "falling")
        design = model.design_columns(m, x)
        for k, c in enumerate(COEFFICIENTS):
            for t, col in zip(model.linear_terms[c], design[c].T):
                S[row:row + len(x), k, parameters.index(f"{c}_{t}")] = col
        row += len(x)
    for j in (parameters.index(n) for n in names):
        h = 1e-6 * max(abs(theta[j]), 0.05)
        tp, tm = theta.copy(), theta.copy()
        tp[j] += h
        tm[j] -= h
        S[:, :, j] = (_model(tp, along, model) - _model(tm, along, model)) / (2 * h)
    return S * free


def _gauss_newton(theta: np.ndarray, along: list[dict], Z: np.ndarray, model,
                  free: np.ndarray) -> tuple[np.ndarray, int]:
    """theta at the minimum of det(R) (step halving), and the iterations taken."""
    E = Z - _model(theta, along, model)
    cost = np.sum(np.log(np.mean(E ** 2, axis=0)))
    for it in range(1, MAX_ITERATIONS + 1):
        Ri = 1.0 / np.mean(E ** 2, axis=0)
        S = _sensitivities(theta, along, model, free)
        F = np.einsum("nkp,k,nkq->pq", S, Ri, S)
        g = np.einsum("nkp,k,nk->p", S, Ri, E)
        step = np.linalg.lstsq(F, g, rcond=None)[0] * free
        for _ in range(10):
            cand = theta + step
            En = Z - _model(cand, along, model)
            new = np.sum(np.log(np.mean(En ** 2, axis=0)))
            if np.isfinite(new) and new <= cost:
                break
            step *= 0.5
        else:
            return theta, it
        change = abs(np.expm1(new - cost))
        theta, E, cost = cand, En, new
        if change < TOLERANCE:
            return theta, it
    return theta, MAX_ITERATIONS


def _stds(theta, along, Z, offsets, model, free) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(Cramér-Rao std, coloured-residual std, correlation matrix) at ``theta`` (zero for a fixed parameter)."""
    E = Z - _model(theta, along, model)
    Ri = 1.0 / np.mean(E ** 2, axis=0)
    S = _sensitivities(theta, along, model, free)
    cov = np.linalg.pinv(np.einsum("nkp,k,nkq->pq", S, Ri, S))
    M = sum(cross_sandwich(S[a:b] * Ri[None, :, None], E[a:b]) for a, b in zip(offsets[:-1], offsets[1:]))
    cov_c = cov @ M @ cov
    plain, colored = np.sqrt(np.clip(np.diag(cov), 0, None)), np.sqrt(np.clip(np.diag(cov_c), 0, None))
    d = np.fmax(plain, colored)
    corr = cov_c / np.outer(np.where(colored > 0, colored, 1.0), np.where(colored > 0, colored, 1.0))
    return plain, colored, corr * (d > 0)[:, None]


def fit_stall_coefficients(records: list[FlightRecord] | FlightRecord, model, start: dict | None = None,
                           colored_residual_correction: bool = True, fix: dict | None = None) -> dict:
    """The stall model's maximum-likelihood fit to the records' measured coefficients:
    ``parameters`` {name: {value, std, cramer_rao_std, colored_residual_std}}, ``fit`` per
    coefficient (residual statistics, Theil's U, n), ``iterations``, ``correlation``
    {"parameters", "matrix"}, and ``x`` (the separation point along each record). ``model``: the
    stall model's axis class (:class:`~flightid.models.kirchhoff.KirchhoffAxis`: its coefficient
    form, and its ``hysteresis``, where tau2 acts); ``start``: start values replacing the
    model's own (:meth:`~flightid.models.kirchhoff.KirchhoffAxis.start_values`, the equation-error
    fit); ``colored_residual_correction`` False: the stds are the plain Cramér-Rao bounds; ``fix``
    {parameter: value} held."""
    records = [records] if isinstance(records, FlightRecord) else list(records)
    fix, parameters = dict(fix or {}), model.form_parameters
    along = model.measured_along(records)
    Z = np.concatenate([np.column_stack([m[c] for c in COEFFICIENTS]) for m in along])
    offsets = np.cumsum([0] + [len(m["alpha"]) for m in along])
    given = {**(start or {}), **fix}  # the model's own start values (an equation-error fit) only where needed
    start = {**(model.start_values(records) if set(parameters) - set(given) else {}), **given}
    free = np.array([p not in fix for p in parameters])
    theta, iterations = _gauss_newton(np.array([start[p] for p in parameters]), along, Z, model, free)
    plain, colored, corr = _stds(theta, along, Z, offsets, model, free)
    std = np.fmax(plain, colored) if colored_residual_correction else plain
    Y = _model(theta, along, model)
    fit = {c: {**residual_statistics(Z[:, k] - Y[:, k], Z[:, k]), "theil_u": theil_inequality(Z[:, k], Y[:, k]),
               "n": int(len(Z))} for k, c in enumerate(COEFFICIENTS)}
    values = dict(zip(parameters, map(float, theta)))
    params = {p: ({"value": values[p], "std": float(std[i]), "cramer_rao_std": float(plain[i]),
                   "colored_residual_std": float(colored[i])} if free[i] else
                  {"value": values[p], "std": None, "fixed": True}) for i, p in enumerate(parameters)}
    return {"parameters": params, "fit": fit, "iterations": iterations, "start": start,
            "correlation": {"parameters": list(parameters), "matrix": corr.tolist()},
            "x": [model.coefficients_along(values, m, model.hysteresis == "falling")["x"] for m in along]}


def stall_axis_fit(records: list[FlightRecord], model, start: dict | None = None,
                   colored_residual_correction: bool = True, fix: dict | None = None) -> AxisFit:
    """:func:`fit_stall_coefficients` of the stall model's axis class ``model`` as the
    longitudinal axis of an estimate: its parameters and fit, and diagnostics saying how it was
    fitted (iterations, start values, the stds' kind, the parameters' correlation, the smallest
    separation point reached in each record)."""
    r = fit_stall_coefficients(records, model, start, colored_residual_correction, fix)
    kind = ("the wider of the Cramér-Rao bound and the coloured-residual corrected one"
            if colored_residual_correction else "the Cramér-Rao bound (residuals taken as white)")
    diagnostics = {
        "stall_fit": {"model": "kirchhoff", "form": "the stall model fitted to the measured CL, CD, Cm by maximum "
                      "likelihood, the separation point integrated along the measured alpha (FVSysID test case 27)",
                      "start": r["start"], "separation_min": [float(np.min(x)) for x in r["x"]],
                      "hysteresis": model.hysteresis},
        "iterations": r["iterations"], "converged": r["iterations"] < MAX_ITERATIONS,
        "samples": int(sum(len(x) for x in r["x"])), "standard_errors": {"kind": kind},
        "correlation": r["correlation"]}
    warnings = [] if diagnostics["converged"] else [
        f"longitudinal: the stall fit to the coefficients did not converge in {MAX_ITERATIONS} iterations"]
    return AxisFit(r["parameters"], r["fit"], warnings, diagnostics)
