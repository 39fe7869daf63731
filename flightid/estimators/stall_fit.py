"""The Kirchhoff stall model fitted to the measured coefficients by maximum likelihood.

FVSysID's test case 27 identifies the ATTAS's quasi-steady stall this way: output error on
the *regression* form of the model, the outputs being the measured CL, CD, Cm (from the
accelerations and the pitch acceleration, the thrust removed) and the measured alpha history
driving the separation point x (:func:`flightid.models.kirchhoff.coefficients_along`). Unlike
the flown model of ``OutputError(model="kirchhoff")`` it needs no integration of the motion
over a long, slowly decelerating record (whose airspeed and height drift with any error of
the thrust and drag), and it reads what the accelerometers say about the coefficients at each
sample.

:func:`fit_stall_coefficients` starts from :func:`~flightid.models.kirchhoff.fit_coefficients`
(equation error), then Gauss-Newton on det(R), R the coefficients' residual covariance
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

from ..models import kirchhoff as K
from ..records import FlightRecord
from ..statistics import cross_sandwich, residual_statistics, theil_inequality
from .axis_fit import AxisFit

COEFFICIENTS = ("CL", "CD", "Cm")
#: Gauss-Newton iterations at most; the relative change of det(R) that ends them.
MAX_ITERATIONS, TOLERANCE = 50, 1e-7


def _names(along: list[dict]) -> tuple:
    """The parameters of the fit: :data:`~.kirchhoff.KIRCHHOFF_PARAMETERS`, and CL_ih, Cm_ih where the records carry ih."""
    return K.KIRCHHOFF_PARAMETERS + (K.STABILISER_PARAMETERS if "ih" in along[0] else ())


def _model(theta: np.ndarray, along: list[dict], falling: bool = False) -> np.ndarray:
    """Stacked model coefficients (N, 3) of the parameter vector (:func:`_names` order)."""
    values = dict(zip(_names(along), theta))
    return np.concatenate([np.column_stack([K.coefficients_along(values, m, falling)[c] for c in COEFFICIENTS])
                           for m in along])


def _sensitivities(theta: np.ndarray, along: list[dict], falling: bool, free: np.ndarray) -> np.ndarray:
    """dY/dtheta (N, 3, p), zero for a fixed parameter: exact for the parameters the model is
    linear in (their design columns, :func:`~.kirchhoff.design_columns`), central differences
    for the separation's four."""
    params = _names(along)
    values = dict(zip(params, theta))
    names = [f"x_{p}" for p in K.SEPARATION_PARAMETERS]
    S = np.zeros((sum(len(m["alpha"]) for m in along), len(COEFFICIENTS), len(theta)))
    row = 0
    for m in along:
        x = K.separation_along(m["alpha"], m["alphadot"], m["h"], *(values[n] for n in names), falling)
        design = K.design_columns(m, x)
        for k, c in enumerate(COEFFICIENTS):
            for t, col in zip(K.linear_terms(m)[c], design[c].T):
                S[row:row + len(x), k, params.index(f"{c}_{t}")] = col
        row += len(x)
    for j in (params.index(n) for n in names):
        h = 1e-6 * max(abs(theta[j]), 0.05)
        tp, tm = theta.copy(), theta.copy()
        tp[j] += h
        tm[j] -= h
        S[:, :, j] = (_model(tp, along, falling) - _model(tm, along, falling)) / (2 * h)
    return S * free


def _gauss_newton(theta: np.ndarray, along: list[dict], Z: np.ndarray, falling: bool,
                  free: np.ndarray) -> tuple[np.ndarray, int]:
    """theta at the minimum of det(R) (step halving), and the iterations taken."""
    E = Z - _model(theta, along, falling)
    cost = np.sum(np.log(np.mean(E ** 2, axis=0)))
    for it in range(1, MAX_ITERATIONS + 1):
        Ri = 1.0 / np.mean(E ** 2, axis=0)
        S = _sensitivities(theta, along, falling, free)
        F = np.einsum("nkp,k,nkq->pq", S, Ri, S)
        g = np.einsum("nkp,k,nk->p", S, Ri, E)
        step = np.linalg.lstsq(F, g, rcond=None)[0] * free
        for _ in range(10):
            cand = theta + step
            En = Z - _model(cand, along, falling)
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


def _stds(theta, along, Z, offsets, falling, free) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(Cramér-Rao std, coloured-residual std, correlation matrix) at ``theta`` (zero for a fixed parameter)."""
    E = Z - _model(theta, along, falling)
    Ri = 1.0 / np.mean(E ** 2, axis=0)
    S = _sensitivities(theta, along, falling, free)
    cov = np.linalg.pinv(np.einsum("nkp,k,nkq->pq", S, Ri, S))
    M = sum(cross_sandwich(S[a:b] * Ri[None, :, None], E[a:b]) for a, b in zip(offsets[:-1], offsets[1:]))
    cov_c = cov @ M @ cov
    plain, colored = np.sqrt(np.clip(np.diag(cov), 0, None)), np.sqrt(np.clip(np.diag(cov_c), 0, None))
    d = np.fmax(plain, colored)
    corr = cov_c / np.outer(np.where(colored > 0, colored, 1.0), np.where(colored > 0, colored, 1.0))
    return plain, colored, corr * (d > 0)[:, None]


def fit_stall_coefficients(records: list[FlightRecord] | FlightRecord, start: dict | None = None,
                           colored_residual_correction: bool = True, fix: dict | None = None,
                           hysteresis: str = "both", stabiliser: bool = False) -> dict:
    """The stall model's maximum-likelihood fit to the records' measured coefficients:
    ``parameters`` {name: {value, std, cramer_rao_std, colored_residual_std}}, ``fit`` per
    coefficient (residual statistics, Theil's U, n), ``iterations``, ``correlation``
    {"parameters", "matrix"}, and ``x`` (the separation point along each record). ``start``:
    start values replacing those of the equation-error fit (:func:`~.kirchhoff.fit_coefficients`);
    ``colored_residual_correction`` False: the stds are the plain Cramér-Rao bounds; ``fix``
    {parameter: value} held; ``hysteresis`` where tau2 acts (:data:`~.kirchhoff.HYSTERESIS`);
    ``stabiliser``: the records' ih an input, CL_ih and Cm_ih estimated too."""
    records = [records] if isinstance(records, FlightRecord) else list(records)
    falling, fix = hysteresis == "falling", dict(fix or {})
    along = K.measured_along(records, stabiliser)
    names = _names(along)
    Z = np.concatenate([np.column_stack([m[c] for c in COEFFICIENTS]) for m in along])
    offsets = np.cumsum([0] + [len(m["alpha"]) for m in along])
    given = {**(start or {}), **fix}
    start = {**(K.fit_coefficients(records, falling, stabiliser) if set(names) - set(given) else {}), **given}
    free = np.array([p not in fix for p in names])
    theta, iterations = _gauss_newton(np.array([start[p] for p in names]), along, Z, falling, free)
    plain, colored, corr = _stds(theta, along, Z, offsets, falling, free)
    std = np.fmax(plain, colored) if colored_residual_correction else plain
    Y = _model(theta, along, falling)
    fit = {c: {**residual_statistics(Z[:, k] - Y[:, k], Z[:, k]), "theil_u": theil_inequality(Z[:, k], Y[:, k]),
               "n": int(len(Z))} for k, c in enumerate(COEFFICIENTS)}
    values = dict(zip(names, map(float, theta)))
    params = {p: ({"value": values[p], "std": float(std[i]), "cramer_rao_std": float(plain[i]),
                   "colored_residual_std": float(colored[i])} if free[i] else
                  {"value": values[p], "std": None, "fixed": True}) for i, p in enumerate(names)}
    return {"parameters": params, "fit": fit, "iterations": iterations, "start": start,
            "correlation": {"parameters": list(names), "matrix": corr.tolist()},
            "x": [K.coefficients_along(values, m, falling)["x"] for m in along]}


def stall_axis_fit(records: list[FlightRecord], start: dict | None = None,
                   colored_residual_correction: bool = True, fix: dict | None = None,
                   hysteresis: str = "both") -> AxisFit:
    """:func:`fit_stall_coefficients` as the longitudinal axis of an estimate: its parameters and
    fit, and diagnostics saying how it was fitted (iterations, start values, the stds' kind, the
    parameters' correlation, the smallest separation point reached in each record)."""
    r = fit_stall_coefficients(records, start, colored_residual_correction, fix, hysteresis)
    kind = ("the wider of the Cramér-Rao bound and the coloured-residual corrected one"
            if colored_residual_correction else "the Cramér-Rao bound (residuals taken as white)")
    diagnostics = {
        "stall_fit": {"model": "kirchhoff", "form": "the stall model fitted to the measured CL, CD, Cm by maximum "
                      "likelihood, the separation point integrated along the measured alpha (FVSysID test case 27)",
                      "start": r["start"], "separation_min": [float(np.min(x)) for x in r["x"]],
                      "hysteresis": hysteresis},
        "iterations": r["iterations"], "converged": r["iterations"] < MAX_ITERATIONS,
        "samples": int(sum(len(x) for x in r["x"])), "standard_errors": {"kind": kind},
        "correlation": r["correlation"]}
    warnings = [] if diagnostics["converged"] else [
        f"longitudinal: the stall fit to the coefficients did not converge in {MAX_ITERATIONS} iterations"]
    return AxisFit(r["parameters"], r["fit"], warnings, diagnostics)
