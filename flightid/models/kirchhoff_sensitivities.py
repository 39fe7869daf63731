"""Analytic output sensitivities of Kirchhoff's stall model (:mod:`.kirchhoff`): the derivative of
its discrete simulation with respect to the derivative matrix and the initial state.

The longitudinal model's forward sensitivities (:mod:`.longitudinal_sensitivities`) with a sixth
state, the separation point x, and its row X[5] = dx/dtheta carried through every RK4 stage
beside the others. x enters the coefficients through the effective derivative matrix
(CL_alpha ((1 + sqrt(x))/2)^2, CD_sep and Cm_sep times 1 - x): the coefficients' direct
sensitivities hold that dependence, and the longitudinal tangent does the rest. The separation's
equation ``tau1 xdot = x0(alpha - tau2 alphadot) - x`` is differentiated by hand: by x, by alpha
and alphadot (alphadot's own sensitivity from those of udot and wdot), and by a1, alpha*, tau1
and tau2. Where the simulation clamps x to [0, 1] after a step, its sensitivity is zero, as the
clamp makes it. The column layout (which columns of the derivative matrix hold sep, a1,
alpha*, tau1, tau2) and the shortest lag are the caller's, :mod:`.kirchhoff` (which imports this
module, not the reverse).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .lateral import exogenous_between
from .lateral_sensitivities import _rk4_step, _stage
from .longitudinal import _diverged, _outputs_at
from .longitudinal_sensitivities import direct_sensitivities, rates, sensor_sensitivities, tangent_rates
from .terms import SLOTS


@njit(cache=True)
def _effective(D, xs, ih, De, sep, col_ih):
    """The longitudinal (3, 6) derivative matrix at separation ``xs`` and stabiliser ``ih``, into
    ``De``; the lift factor ((1 + sqrt(x))/2)^2 (x clipped to [0, 1]) and its derivative by x
    (``sep``, ``col_ih``: the columns of CD_sep, Cm_sep and of CL_ih, Cm_ih)."""
    for i in range(3):
        for j in range(6):
            De[i, j] = D[i, j]
    xc = min(max(xs, 0.0), 1.0)
    s = 0.5 * (1.0 + math.sqrt(xc))
    dlf = s / (2.0 * math.sqrt(xc)) if 0.0 < xs <= 1.0 else 0.0
    De[0, 1] = D[0, 1] * s * s
    De[0, 0] = D[0, 0] + D[0, col_ih] * ih
    De[1, 0] = D[1, 0] + D[1, sep] * (1.0 - xs)
    De[2, 0] = D[2, 0] + D[2, sep] * (1.0 - xs) + D[2, col_ih] * ih
    return s * s, dlf


@njit(cache=True)
def _separation_directs(D, xs, ih, X, reg, P, lf, dlf, sep, col_ih):
    """``P`` (3, parameters), the coefficients' direct sensitivities: the regressors of their own
    entries (CL_alpha's times the lift factor, CD_sep's and Cm_sep's 1 - x, CL_ih's and Cm_ih's
    the stabiliser ih) and, through the separation point's sensitivities X[5], the lift factor's
    and 1 - x's."""
    width = D.shape[1]
    direct_sensitivities(reg, P, width)
    P[0, 1] = reg[1] * lf
    P[1, width + sep] = 1.0 - xs
    P[2, 2 * width + sep] = 1.0 - xs
    P[0, col_ih] = ih
    P[2, 2 * width + col_ih] = ih
    a, b, c = D[0, 1] * dlf * reg[1], -D[1, sep], -D[2, sep]
    for j in range(X.shape[1]):
        P[0, j] += a * X[5, j]
        P[1, j] += b * X[5, j]
        P[2, j] += c * X[5, j]


@njit(cache=True)
def _separation_rate(x, D, kc, min_tau1, falling, X, values, dF, Fk, dFk):
    """The separation's rate ``Fk[5]`` and its sensitivities ``dFk[5]``: tau1 xdot = x0(alpha
    - tau2 alphadot) - x, alphadot = (u wdot - w udot)/(u^2 + w^2) with those of the rates ``dF``
    (``falling``: tau2 only while alphadot < 0, as :func:`.kirchhoff.delayed_alpha`)."""
    _, Q, alpha, _, _, _, _, _, udot, wdot, N = values
    u, w = x[0], x[1]
    a1, astar, tau1, tau2 = D[0, kc[1]], D[0, kc[2]], D[0, kc[3]], D[0, kc[4]]
    adot = N / Q
    if falling and adot > 0.0:
        tau2 = 0.0  # no delay while alpha rises: neither tau2 nor alphadot moves the argument
    arg = alpha - tau2 * adot - astar
    t = math.tanh(a1 * arg)
    x0, sech2 = 0.5 * (1.0 - t), 1.0 - t * t
    tau = max(tau1, min_tau1)
    Fk[5] = (x0 - x[5]) / tau
    ja1, jastar, jtau1, jtau2 = kc[1], kc[2], kc[3], kc[4]  # their columns in the CL row (row 0)
    for j in range(X.shape[1]):
        du, dw = X[0, j], X[1, j]
        dN = du * wdot + u * dF[1, j] - dw * udot - w * dF[0, j]
        dQ = 2.0 * (u * du + w * dw)
        darg = (u * dw - w * du) / Q - tau2 * (dN * Q - N * dQ) / (Q * Q)
        darg_a1 = 0.0
        if j == jtau2 and not (falling and adot > 0.0):
            darg -= adot
        elif j == jastar:
            darg -= 1.0
        elif j == ja1:
            darg_a1 = arg
        dx0 = -0.5 * sech2 * (a1 * darg + darg_a1)
        dFk[5, j] = (dx0 - X[5, j]) / tau
        if j == jtau1 and tau1 > min_tau1:
            dFk[5, j] -= (x0 - x[5]) / (tau * tau)


@njit(cache=True)
def _tangent(x, e, D, c, X, kc, min_tau1, falling, work):
    """Rates (6, state order, into ``work``'s Fk) and their sensitivities (dFk) at ``x``, ``X``;
    ``work``'s F, dF keep the longitudinal rates' seven (the sensors use them)."""
    F, dF, reg, G, P, De, Fk, dFk, hidden, terms = work
    ih = e[e.shape[0] - 1]
    lf, dlf = _effective(D, x[5], ih, De, kc[0], kc[5])
    values = rates(x, e, De, c, terms, F, reg, G, hidden)
    _separation_directs(D, x[5], ih, X, reg, P, lf, dlf, kc[0], kc[5])
    tangent_rates(x, e, De, c, X, dF, G, P, values, hidden[4])
    for m in range(5):
        Fk[m] = F[m]
        dFk[m, :] = dF[m, :]
    _separation_rate(x, D, kc, min_tau1, falling, X, values, dF, Fk, dFk)


@njit(cache=True)
def _advance_tangent(x, X, ex_from, ex_to, i, substeps, hs, D, c, kc, min_tau1, falling, work, rk):
    """:func:`.kirchhoff._advance` of the state ``x`` (6) and its sensitivities ``X`` (6, parameters), in place."""
    Fk, dFk = work[6], work[7]
    e0, em, e1, xs, Xs, K, dK = rk
    for j in range(substeps):
        exogenous_between(ex_from, ex_to, i, j, substeps, e0, em, e1)
        for st in range(4):
            if st == 0:
                xs[:] = x
                Xs[:, :] = X
            else:
                _stage(x, X, hs if st == 3 else 0.5 * hs, Fk, dFk, xs, Xs)
            _tangent(xs, e0 if st == 0 else e1 if st == 3 else em, D, c, Xs, kc, min_tau1, falling, work)
            for m in range(6):
                K[st, m] = Fk[m]
                dK[st, m, :] = dFk[m, :]
        _rk4_step(x, X, K, dK, hs)
        if not 0.0 <= x[5] <= 1.0:  # clamped: held at the bound whatever the parameters
            x[5] = min(max(x[5], 0.0), 1.0)
            X[5, :] = 0.0


@njit(cache=True)
def _initial_separation(x, X, D, kc):
    """The separation point at its static value for the first alpha, and its sensitivities."""
    a1, astar = D[0, kc[1]], D[0, kc[2]]
    Q = x[0] * x[0] + x[1] * x[1]
    arg = math.atan2(x[1], x[0]) - astar
    t = math.tanh(a1 * arg)
    x[5] = 0.5 * (1.0 - t)
    for j in range(X.shape[1]):
        X[5, j] = -0.5 * (1.0 - t * t) * a1 * (x[0] * X[1, j] - x[1] * X[0, j]) / Q
    X[5, kc[1]] += -0.5 * (1.0 - t * t) * arg
    X[5, kc[2]] += 0.5 * (1.0 - t * t) * a1


@njit(cache=True)
def simulate_sensitivities(D, x0, X0, ex, ex_from, ex_to, c, h, substeps, kc, min_tau1, falling):
    """Outputs (n, 9) of :func:`.kirchhoff.simulate_record` and their sensitivities (n, 9, D.size + 5)
    by the derivative matrix ``D`` (3, 12), row by row, and by the estimator's initial state,
    ``X0`` (5, 5) being d(u, w, q, theta, h)/d(estimator's state); ``ex`` the exogenous table, the
    stabiliser ih its last column; ``kc`` the columns of sep, a1, alpha*, tau1, tau2, ih, ``min_tau1``
    the shortest lag and ``falling`` the hysteresis, as
    :mod:`.kirchhoff` has them. A diverging simulation yields inf in both."""
    n, npar = ex.shape[0], D.size + 5
    out, S = np.empty((n, 9)), np.empty((n, 9, npar))
    x, X = np.empty(6), np.zeros((6, npar))
    x[:5] = x0
    X[:5, D.size:] = X0
    _initial_separation(x, X, D, kc)
    work = (np.zeros(7), np.zeros((7, npar)), np.empty(6), np.zeros((3, SLOTS)), np.zeros((3, npar)),
            np.empty((3, 6)), np.zeros(6), np.zeros((6, npar)),
            (np.zeros((3, 0, 5)), np.zeros((3, 3)), np.zeros((3, 0)), np.zeros((3, 0)), np.zeros((3, 3))),
            np.zeros((0, 2 * SLOTS)))  # no terms, made here: numba types a global array read-only (another compilation)
    nex = ex.shape[1]
    rk = (np.empty(nex), np.empty(nex), np.empty(nex), np.empty(6), np.empty((6, npar)), np.empty((4, 6)),
          np.empty((4, 6, npar)))
    for i in range(n):
        if i > 0:
            _advance_tangent(x, X, ex_from, ex_to, i - 1, substeps, h / substeps, D, c, kc, min_tau1, falling, work,
                             rk)
            if _diverged(x) or not np.isfinite(x[5]):
                out[i:, :] = np.inf
                S[i:, :, :] = np.inf
                return out, S
        _tangent(x, ex[i], D, c, X, kc, min_tau1, falling, work)
        _outputs_at(x, ex, i, work[5], c, out, work[8][0], work[9])
        out[i, 8] = x[5]
        sensor_sensitivities(x, ex, i, c, X, work[1], S)
        S[i, 8, :] = X[5, :]
    return out, S
