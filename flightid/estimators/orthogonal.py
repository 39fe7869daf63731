"""Multivariate orthogonal functions: which terms each coefficient's model needs (SIDPAC's ``mof``).

Morelli, "Global nonlinear aerodynamic modeling using multivariate orthogonal functions",
J. Aircraft 32(2), 1995, and Morelli & Klein, ch. 5. Per coefficient the candidate terms of the
pool (the same pool as stepwise regression, :func:`.stepwise.candidate_pool`) are made mutually
orthogonal by Gram-Schmidt, after the constant function and the terms held in, so that the
least-squares fit of the coefficient on the orthogonal functions is one number per function,
``a_k = q_k'z``, and each function lowers the residual sum of squares by ``a_k^2`` whatever else
is in the model. The candidates are orthogonalised in the order of their correlation with the
measured coefficient: ``order="greedy"`` (default) takes next the candidate whose part
orthogonal to the functions so far correlates most with it (the largest reduction of the
residual), ``order="correlation"`` orders them once by the correlation of the candidates
themselves. A candidate that is, to ``tolerance``, a combination of the functions before it
gives no function and is listed as left out.

The orthogonal functions are ranked by their reduction of the residual sum of squares, and as
many of the best as minimise the predicted squared error ``PSE = SSE/N + sigma_max^2 p/N``
(the same PSE as stepwise regression: ``sigma_max^2`` the coefficient's variance about its
mean) are retained. A function is made of its candidate and of every candidate generated
before it, so with correlated candidates a function generated late but ranked high brings all
of those into the model; p therefore counts the ordinary terms of the retained functions (with
the intercept: every candidate generated up to the last one retained), or, with
``penalty="functions"``, the retained functions themselves (SIDPAC's offit; its alternative
is the first). The retained functions are then
decomposed into the ordinary terms they are made of (``Z = Q R``: the model ``Q a`` is
``Z R^-1 a``); an ordinary term whose part of the model has an rms below ``drop`` times the
coefficient's standard deviation is dropped (SIDPAC's 0.1 %), the held-in terms never. The
model of the remaining terms is refitted by least squares with the stds of stepwise
regression's refit (the wider of the plain and the coloured-residual corrected standard error).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit
from scipy.linalg import solve_triangular

from ..base import check_choice, check_number
from .stepwise import CoefficientStructure, TermSelection, refit

#: SIDPAC's threshold to keep an ordinary term of the decomposed model: its rms part of the
#: model relative to the coefficient's (0.1 %).
DROP = 1e-3
#: Relative norm below which a candidate's orthogonal part counts as zero (a combination of
#: the functions before it).
TOLERANCE = 1e-8


@dataclass
class RankedFunction:
    """One row of the ranking: the orthogonal function generated from candidate ``term`` (the
    ``position``-th generated, 0 the held-in start model), its reduction of the residual sum of
    squares as a fraction of the coefficient's, and the model's R^2 and PSE with it and every
    function ranked before it."""

    rank: int
    term: str
    position: int
    reduction: float
    R2: float
    PSE: float


class OrthogonalFunctions(TermSelection):
    """Multivariate orthogonal function modelling of one axis's measured coefficients (see the
    module docstring).

    Parameters
    ----------
    order : "greedy" (next the candidate whose orthogonal part correlates most with the
        coefficient) or "correlation" (the candidates ordered once by their own correlation).
    drop : an ordinary term of the decomposed model is dropped where its part of the model has
        an rms below ``drop`` times the coefficient's standard deviation (0.001).
    tolerance : relative norm below which a candidate's orthogonal part counts as zero.
    penalty : what the PSE's p counts: "terms" (the ordinary terms the retained functions are
        made of: every candidate generated up to the last retained function) or "functions"
        (the retained orthogonal functions, as SIDPAC's offit).
    """

    method = "mof"

    def __init__(self, axis="lateral", terms=(), pool="default", keep="linear", colored_residual_correction=True,
                 order="greedy", drop=DROP, tolerance=TOLERANCE, penalty="terms", smoothing="none"):
        super().__init__(axis, terms, pool, keep, colored_residual_correction, smoothing)
        self.order, self.drop, self.tolerance, self.penalty = order, drop, tolerance, penalty

    def _checked_options(self) -> None:
        super()._checked_options()
        check_choice("order", self.order, ("greedy", "correlation"))
        check_choice("penalty", self.penalty, ("terms", "functions"))
        check_number("drop", self.drop, 0.0, 1.0, high_open=True)
        check_number("tolerance", self.tolerance, 0.0, 1.0, low_open=True, high_open=True)

    def _coefficient(self, coef, X, y, keep, ends, unexcited) -> CoefficientStructure:
        A, names, cols, held, excluded = self._candidates(X, keep, unexcited)
        used = [names[j] for j in cols]
        Z, scale = _standardised(A[:, cols])
        zc = y - y.mean()
        gen = orthogonalise(Z, zc, held, self.order, float(self.tolerance))
        for j in gen.dependent:
            excluded[used[j]] = "a combination of the orthogonal functions before it"
        held_n = len([j for j in gen.order[:len(held)] if j in held])
        ranking, chosen = rank_functions(gen, zc, [used[j] for j in gen.order], held_n, self.penalty)
        theta = decompose(gen, [r.position - 1 for r in ranking[1:chosen + 1]], zc, held_n)
        sd = float(np.sqrt(zc @ zc / len(zc)))
        ordinary = [i for i in range(len(gen.order))
                    if i < held_n or abs(theta[i]) / np.sqrt(len(zc)) > self.drop * sd]
        terms = tuple(used[gen.order[i]] for i in ordinary)
        params, vif, cond, fit = refit(coef, A[:, [names.index(t) for t in terms]], y, terms, ends)
        decomposed = {used[gen.order[i]]: float(theta[i] / scale[gen.order[i]])
                      for i in range(len(gen.order)) if theta[i] != 0.0}
        details = {"orthogonality": gen.orthogonality, "functions": len(gen.order), "decomposed": decomposed,
                   "dropped": [t for t in decomposed if t not in terms]}
        return CoefficientStructure(coef, ranking, chosen, terms, params, vif, cond, excluded, fit, details)


def _standardised(A: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The columns centred (orthogonal to the constant function) and of unit norm; their norms."""
    Z = A - A.mean(axis=0)
    norm = np.sqrt(np.einsum("ij,ij->j", Z, Z))
    return Z / norm, norm


@dataclass
class Generated:
    """Orthogonal functions: ``Q`` (orthonormal columns), ``R`` (upper triangular, ``Z[:, order]
    = Q R``), ``order`` the candidate column of each function, ``dependent`` the candidates that
    gave none, ``orthogonality`` the largest |q_i'q_j - delta_ij|."""

    Q: np.ndarray
    R: np.ndarray
    order: list
    dependent: list
    orthogonality: float


def orthogonalise(Z: np.ndarray, z: np.ndarray, first=(), order="greedy", tolerance=TOLERANCE) -> Generated:
    """Gram-Schmidt on the unit-norm centred columns ``Z``: the columns ``first`` in their
    order, then the rest in ``order`` ("greedy": the one whose orthogonal part has the largest
    |correlation| with ``z``; "correlation": by |Z_j'z| once). Modified Gram-Schmidt over the
    columns not yet taken, and the taken column orthogonalised a second time against every
    function so far, so that the functions are orthogonal to rounding."""
    first = [int(j) for j in first]
    left = [j for j in range(Z.shape[1]) if j not in first]
    if order == "correlation":
        left.sort(key=lambda j: -abs(float(Z[:, j] @ z)))
    start = np.array(first + left, dtype=np.int64)
    Q, C, taken, dependent, diagonal = _gram_schmidt(np.ascontiguousarray(Z.T), np.ascontiguousarray(z), start,
                                                     len(first), order == "greedy", float(tolerance))
    k = len(taken)
    R = C[:k][:, taken]
    R[np.arange(k), np.arange(k)] = diagonal
    return Generated(Q.T, np.triu(R), taken.tolist(), dependent.tolist(), float(_largest_overlap(Q)) if k else 0.0)


@njit(cache=True)
def _dot(a, b) -> float:
    s = 0.0
    for i in range(a.shape[0]):
        s += a[i] * b[i]
    return s


@njit(cache=True)
def _axpy(a, x, y) -> None:
    """y += a x in place."""
    for i in range(x.shape[0]):
        y[i] += a * x[i]


@njit(cache=True)
def _largest_overlap(Q) -> float:
    """The largest |q_i'q_j - delta_ij| of the rows of ``Q``."""
    worst = 0.0
    for i in range(Q.shape[0]):
        for j in range(i + 1):
            worst = max(worst, abs(_dot(Q[i], Q[j]) - (1.0 if i == j else 0.0)))
    return worst


@njit(cache=True)
def _gram_schmidt(Z, z, start, n_first, greedy, tolerance):
    """The kernel of :func:`orthogonalise` on the candidates as rows ``Z`` (m x n), in the order
    ``start`` (the first ``n_first`` fixed; greedy: the rest chosen step by step): the functions
    as rows, C[k, j] candidate j's coefficient on function k, the candidates taken, the
    dependent ones, and the norms (R's diagonal)."""
    m, n = Z.shape
    W = Z.copy()  # row j: candidate j's part orthogonal to the functions so far
    perm = start.copy()
    Q, C = np.zeros((m, n)), np.zeros((m, m))
    taken, dependent, diagonal = np.empty(m, np.int64), np.empty(m, np.int64), np.empty(m)
    k, nd = 0, 0
    for pos in range(m):
        if greedy and pos >= n_first:
            best, score = pos, -1.0
            for ii in range(pos, m):
                w2 = _dot(W[perm[ii]], W[perm[ii]])
                if w2 > tolerance * tolerance:
                    s = _dot(W[perm[ii]], z) ** 2 / w2
                    if s > score:
                        best, score = ii, s
            perm[pos], perm[best] = perm[best], perm[pos]
        j = perm[pos]
        w = W[j].copy()
        for i in range(k):  # the second pass: what rounding left of the functions so far
            c = _dot(Q[i], w)
            C[i, j] += c
            _axpy(-c, Q[i], w)
        norm = np.sqrt(_dot(w, w))
        if norm <= tolerance:
            dependent[nd] = j
            nd += 1
            continue
        for t in range(n):
            Q[k, t] = w[t] / norm
        for ii in range(pos + 1, m):
            c = _dot(Q[k], W[perm[ii]])
            C[k, perm[ii]] = c
            _axpy(-c, Q[k], W[perm[ii]])
        taken[k], diagonal[k] = j, norm
        k += 1
    return Q[:k], C, taken[:k], dependent[:nd], diagonal[:k]


def rank_functions(gen: Generated, z: np.ndarray, terms: list, held: int, penalty: str = "terms") -> tuple[list, int]:
    """The ranking: row 0 the start model (the intercept and the ``held`` first functions),
    then the other functions by their reduction ``a_k^2`` of the residual sum of squares, with
    the model's R^2 and PSE as each joins; and the row of minimum PSE. The PSE's p counts the
    ordinary terms the retained functions are made of (``penalty="terms"``: every candidate
    generated up to the last retained function, and the intercept) or the retained functions
    (``"functions"``)."""
    n, sst = len(z), float(z @ z)
    a2 = (gen.Q.T @ z) ** 2
    free = sorted(range(held, len(a2)), key=lambda k: -a2[k])
    sse = sst - float(a2[:held].sum())
    sigma2, last = sst / n, held
    rows = [RankedFunction(0, ", ".join(terms[:held]), 0, (sst - sse) / sst if sst > 0 else 0.0,
                           1.0 - sse / sst if sst > 0 else float("nan"), sse / n + sigma2 * (held + 1) / n)]
    for r, k in enumerate(free, 1):
        sse = max(sse - float(a2[k]), 0.0)
        last = max(last, k + 1)
        p = 1 + (last if penalty == "terms" else held + r)
        rows.append(RankedFunction(r, terms[k], k + 1, float(a2[k]) / sst if sst > 0 else 0.0,
                                   1.0 - sse / sst if sst > 0 else float("nan"), sse / n + sigma2 * p / n))
    return rows, int(np.argmin([row.PSE for row in rows]))


def decompose(gen: Generated, retained, z: np.ndarray, held: int) -> np.ndarray:
    """The model of the held-in and the ``retained`` functions (indices into the generated
    ones) in the ordinary (standardised) columns ``Z[:, order]``: ``R^-1 a`` with ``a`` the
    functions' coefficients, zero for the functions not retained."""
    a = np.zeros(len(gen.order))
    keep = list(range(held)) + list(retained)
    a[keep] = gen.Q[:, keep].T @ z
    return solve_triangular(gen.R, a) if len(a) else a
