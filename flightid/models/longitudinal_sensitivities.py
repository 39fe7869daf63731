"""Analytic output sensitivities of the longitudinal model (:mod:`.longitudinal`): the derivative
of the discrete simulation with respect to the 18 derivatives and the initial state.

Forward sensitivities, as :mod:`.lateral_sensitivities` does for the lateral model: beside the
state x = (u, w, q, theta, h) the compiled loop carries X = dx/dtheta (5 x 23: the derivative
matrix's 18 entries, row by row, then the initial u, w, q, theta, h) through every RK4 stage
with the same exogenous values, steps and substeps as :func:`.longitudinal.simulate_record`, so
they are those of the discrete simulation. Each parameter's column is pushed through
:func:`.longitudinal.model_rates` and the sensor outputs of :func:`.longitudinal._outputs_at` by
a forward-mode pass written out line by line beside the values (:func:`_tangent_rates`),
including Cm's alphadot term, which couples the pitching moment to udot and wdot and through
them to every entry of the CL and CD rows. The contract's model and a model file's extra terms
(:mod:`.terms`, their variables' derivatives by the state included); no hidden layer. The
pieces are public to a model with more states (:mod:`.kirchhoff_sensitivities`): the rates'
values (:func:`rates`), the coefficients' direct sensitivities (:func:`direct_sensitivities`),
their tangents (:func:`tangent_rates`) and the sensors' (:func:`sensor_sensitivities`).

With a hidden layer ``NW`` (3, H, 5) of :func:`.longitudinal.model_rates` (the Delta method's
networks trained by output error) the columns go on with its 15 H weights, row by row, neuron by
neuron, in :data:`NEURON_ORDER`; each neuron's term enters its coefficient less its value and
tangent at the inputs' means ``M`` (3, 3), as the estimator unpacks it
(:meth:`~flightid.estimators.network_output_error._NetworkProblem.unpack`): its weights' columns
are the closed-form derivative of that term (backpropagation through the tanh), and the layer's
input gradient joins the derivative matrix in every column's tangent. Not with model-file terms.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .lateral import exogenous_between
from .lateral_sensitivities import _rk4_step, _stage, correct_tangent
from .longitudinal import NEX, _diverged, _outputs_at
from .terms import NO_TERMS, ROWS, SLOTS, mach_at_density, term_tangent

#: Parameters of the sensitivities of the contract's model: the (3, 6) derivative matrix row by
#: row, then the initial state (a model file's terms add their columns to each row; a hidden
#: layer's weights follow).
NPARAM = 18 + 5
#: A neuron's weights in the sensitivities' columns: on the three inputs, the bias, the output weight.
NEURON_ORDER = ("w1", "w2", "w3", "b", "v")


@njit(cache=True)
def _hidden(NW, row, z0, z1, z2, T, G):
    """The hidden layer's term of coefficient ``row`` at the inputs z; its neurons' tanh into
    ``T[row]`` and its input gradient into ``G[row]`` (3)."""
    out = 0.0
    G[row, 0] = G[row, 1] = G[row, 2] = 0.0
    for k in range(NW.shape[1]):
        t = math.tanh(NW[row, k, 0] * z0 + NW[row, k, 1] * z1 + NW[row, k, 2] * z2 + NW[row, k, 3])
        T[row, k] = t
        out += NW[row, k, 4] * t
        sv = (1.0 - t * t) * NW[row, k, 4]
        for m in range(3):
            G[row, m] += sv * NW[row, k, m]
    return out


@njit(cache=True)
def _neuron_column(j, first, NW, M, TM, T, reg):
    """(row, d coefficient / d weight) of the hidden layer's column ``j`` (its first column
    ``first``): the derivative of its neuron's term less that term's value and tangent at the
    means ``M``, ``TM`` the neurons' tanh there, ``T`` at the regressors ``reg``."""
    H = NW.shape[1]
    idx = j - first
    row, k, m = idx // (5 * H), (idx // 5) % H, idx % 5
    z0, z1, z2 = reg[1], reg[2] if row == 1 else reg[3], reg[4]
    t, tm = T[row, k], TM[row, k]
    s, sm, v = 1.0 - t * t, 1.0 - tm * tm, NW[row, k, 4]
    wdz = NW[row, k, 0] * (z0 - M[row, 0]) + NW[row, k, 1] * (z1 - M[row, 1]) + NW[row, k, 2] * (z2 - M[row, 2])
    if m == 4:
        return row, t - tm - sm * wdz
    if m == 3:
        return row, v * (s - sm) + 2.0 * v * tm * sm * wdz
    zm = z0 if m == 0 else z1 if m == 1 else z2
    return row, v * (s - sm) * zm + 2.0 * v * tm * sm * M[row, m] * wdz


@njit(cache=True)
def rates(x, e, D, c, T, F, reg, G, hidden):
    """Rates ``F`` (7: udot, wdot, qdot, thetadot, hdot, fx, fz, as :func:`.longitudinal.model_rates`)
    and the regressors ``reg`` (6 + k: the contract's, then the k extra terms' values) at the state
    ``x``; ``G`` (3, SLOTS) the gradients of the coefficients' terms by their variables; the
    intermediate values the sensitivities use. ``hidden`` (NW, M, TM, TH, GH; H = 0: none): the hidden layer, its neurons' tanh into TH (3, H) and input gradients into GH (3, 3)."""
    NW, TH, GH = hidden[0], hidden[3], hidden[4]
    u, w, q, theta = x[0], x[1], x[2], x[3]
    de, Tt, v, p, r, phi, rho = e[0], e[1], e[2], e[3], e[4], e[5], e[8]
    mass, Ix, Iy, Iz, Ixz, S, cbar, g = c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[20]
    V = math.sqrt(u * u + v * v + w * w)
    Q = u * u + w * w
    alpha = math.atan2(w, u)
    qS = 0.5 * rho * V * V * S
    K = cbar / (2.0 * V)
    qh = q * K
    reg[0], reg[1], reg[2], reg[3], reg[4] = 1.0, alpha, alpha * alpha, qh, de
    G[:, :] = 0.0
    if T.shape[0] > 0:
        term_tangent(D, 6, T, (alpha, qh, de, math.asin(min(max(v / V, -1.0), 1.0)), mach_at_density(V, rho), 0.0,
                           0.0, 0.0), reg[6:], G)
    CL = CD = 0.0
    for m in range(reg.shape[0]):
        if m != 5:
            CL += D[0, m] * reg[m]
            CD += D[1, m] * reg[m]
    if NW.shape[1] > 0:
        CL += _hidden(NW, ROWS[0], alpha, qh, de, TH, GH)
        CD += _hidden(NW, ROWS[1], alpha, reg[2], de, TH, GH)
    ca, sa = math.cos(alpha), math.sin(alpha)
    Xa = qS * (CL * sa - CD * ca)
    Za = -qS * (CL * ca + CD * sa)
    Tx, Tz = Tt * c[18], -Tt * c[19]
    fx, fz = (Xa + Tx) / mass, (Za + Tz) / mass
    cth, sth, cph, sph = math.cos(theta), math.sin(theta), math.cos(phi), math.sin(phi)
    udot = r * v - q * w - g * sth + fx
    wdot = q * u - p * v + g * cth * cph + fz
    N = u * wdot - w * udot
    reg[5] = N / Q * K
    Cm = 0.0
    for m in range(reg.shape[0]):
        Cm += D[2, m] * reg[m]
    if NW.shape[1] > 0:
        Cm += _hidden(NW, ROWS[2], alpha, qh, de, TH, GH)
    M = qS * cbar * Cm + c[9] * Xa - c[7] * Za + c[17] * Tx - c[16] * Tz
    F[0], F[1], F[2] = udot, wdot, (M + (Iz - Ix) * p * r + Ixz * (r * r - p * p)) / Iy
    F[3], F[4], F[5], F[6] = q * cph - r * sph, u * sth - v * sph * cth - w * cph * cth, fx, fz
    return V, Q, alpha, qS, K, CL, CD, Cm, udot, wdot, N


@njit(cache=True)
def direct_sensitivities(reg, P, width):
    """``P`` (3, parameters): each coefficient's derivative by each parameter at fixed state, the
    regressor of its own entry of the derivative matrix (of ``width`` columns; CL and CD have no
    alphadot term)."""
    P[:, :] = 0.0
    for k in range(3):
        for m in range(reg.shape[0]):
            if k == 2 or m != 5:
                P[k, width * k + m] = reg[m]


@njit(cache=True)
def hidden_sensitivities(reg, P, first, hidden):
    """The hidden layer's weights' columns of ``P`` (from column ``first`` on): each neuron's
    term's closed-form derivative by its weights (:func:`_neuron_column`)."""
    NW, M, TM, TH = hidden[0], hidden[1], hidden[2], hidden[3]
    for j in range(first, first + 15 * NW.shape[1]):
        row, dC = _neuron_column(j, first, NW, M, TM, TH, reg)
        P[row, j] = dC


@njit(cache=True)
def tangent_rates(x, e, D, c, X, dF, G, P, values, GH):
    """Sensitivities ``dF`` (7, parameters) of the rates of :func:`rates` (its ``values``, ``G``,
    the hidden layer's input gradients ``GH``) at the state ``x`` of sensitivities ``X`` (5 rows
    used), the coefficients' direct sensitivities ``P`` (:func:`direct_sensitivities`): each
    column pushed through the rates line by line."""
    V, Q, alpha, qS, K, CL, CD, Cm, udot, wdot, N = values
    u, w, q, theta = x[0], x[1], x[2], x[3]
    v, phi, rho = e[2], e[5], e[8]
    mass, Iy, S, cbar, g = c[0], c[2], c[5], c[6], c[20]
    ca, sa = math.cos(alpha), math.sin(alpha)
    cth, sth, cph, sph = math.cos(theta), math.sin(theta), math.cos(phi), math.sin(phi)
    sb = v / V
    beta_V = -sb / (V * math.sqrt(1.0 - sb * sb)) if abs(sb) < 1.0 else 0.0  # d asin(v/V)/dV
    mach_V = mach_at_density(V, rho) / V  # dMach/dV at the density's speed of sound
    # the coefficients' slopes on the state-driven regressors, the hidden layer's included
    L1, L3 = D[0, 1] + G[0, 0] + GH[0, 0], D[0, 3] + G[0, 1] + GH[0, 1]
    B1, B2, B3 = D[1, 1] + G[1, 0] + GH[1, 0], D[1, 2] + GH[1, 1], D[1, 3] + G[1, 1]
    M1, M3 = D[2, 1] + G[2, 0] + GH[2, 0], D[2, 3] + G[2, 1] + GH[2, 1]
    for j in range(X.shape[1]):
        du, dw, dq, dth = X[0, j], X[1, j], X[2, j], X[3, j]
        dV = (u * du + w * dw) / V
        dQ = 2.0 * (u * du + w * dw)
        dal = (u * dw - w * du) / Q
        dqS = rho * S * V * dV
        dK = -K * dV / V
        dreg1, dreg2, dreg3 = dal, 2.0 * alpha * dal, dq * K + q * dK
        dbeta, dmach = beta_V * dV, mach_V * dV
        dCL = L1 * dreg1 + D[0, 2] * dreg2 + L3 * dreg3 + G[0, 3] * dbeta + G[0, 4] * dmach + P[0, j]
        dCD = B1 * dreg1 + B2 * dreg2 + B3 * dreg3 + G[1, 3] * dbeta + G[1, 4] * dmach + P[1, j]
        dXa = dqS * (CL * sa - CD * ca) + qS * (dCL * sa - dCD * ca + (CL * ca + CD * sa) * dal)
        dZa = -dqS * (CL * ca + CD * sa) - qS * (dCL * ca + dCD * sa + (CD * ca - CL * sa) * dal)
        dfx, dfz = dXa / mass, dZa / mass
        dudot = -dq * w - q * dw - g * cth * dth + dfx
        dwdot = dq * u + q * du - g * sth * cph * dth + dfz
        dN = du * wdot + u * dwdot - dw * udot - w * dudot
        dadh = (dN * Q - N * dQ) / (Q * Q) * K + N / Q * dK
        dCm = M1 * dreg1 + D[2, 2] * dreg2 + M3 * dreg3 + D[2, 5] * dadh + G[2, 3] * dbeta + G[2, 4] * dmach \
            + P[2, j]
        dF[0, j], dF[1, j] = dudot, dwdot
        dF[2, j] = (dqS * cbar * Cm + qS * cbar * dCm + c[9] * dXa - c[7] * dZa) / Iy
        dF[3, j] = dq * cph
        dF[4, j] = du * sth - dw * cph * cth + (u * cth + v * sph * sth + w * cph * sth) * dth
        dF[5, j], dF[6, j] = dfx, dfz


@njit(cache=True)
def sensor_sensitivities(x, ex, i, c, X, dF, S):
    """Sensitivities ``S[i]`` (8 first outputs, parameters) of the outputs of
    :func:`.longitudinal._outputs_at` at sample ``i``, from the rates' ``dF`` there."""
    u, w, q = x[0], x[1], x[2]
    v, p, r = ex[i, 2], ex[i, 3], ex[i, 4]
    xa, ya, za, xf, yf, zf = c[10], c[11], c[12], c[13], c[14], c[15]
    us, vs, ws = u + q * zf - r * yf, v + r * xf - p * zf, w + p * yf - q * xf
    Vs = math.sqrt(us * us + vs * vs + ws * ws)
    uw2 = us * us + ws * ws
    for j in range(X.shape[1]):
        dus, dws, dq = X[0, j] + zf * X[2, j], X[1, j] - xf * X[2, j], X[2, j]
        S[i, 0, j] = (us * dus + ws * dws) / Vs
        S[i, 1, j] = (us * dws - ws * dus) / uw2
        S[i, 2, j] = dq
        S[i, 3, j] = X[3, j]
        S[i, 4, j] = dF[5, j] + za * dF[2, j] + p * ya * dq - 2.0 * xa * q * dq
        S[i, 5, j] = dF[6, j] - xa * dF[2, j] + r * ya * dq - 2.0 * za * q * dq
        S[i, 6, j] = dF[2, j]
        S[i, 7, j] = X[4, j]


@njit(cache=True)
def _tangent(x, e, D, c, T, X, work, hidden):
    """Rates (``work``'s F) and their sensitivities (its dF) of the model at ``x``, ``X``."""
    F, dF, reg, G, P = work[0], work[1], work[2], work[3], work[4]
    values = rates(x, e, D, c, T, F, reg, G, hidden)
    direct_sensitivities(reg, P, D.shape[1])
    hidden_sensitivities(reg, P, D.size + 5, hidden)
    tangent_rates(x, e, D, c, X, dF, G, P, values, hidden[4])


@njit(cache=True)
def _advance_tangent(x, X, ex_from, ex_to, i, substeps, hs, D, c, T, work, rk, hidden):
    """:func:`.longitudinal._advance` of the state ``x`` (5) and its sensitivities ``X`` (5, parameters), in place."""
    F, dF = work[0], work[1]
    e0, em, e1, xs, Xs, K, dK = rk
    for j in range(substeps):
        exogenous_between(ex_from, ex_to, i, j, substeps, e0, em, e1)
        for st in range(4):
            if st == 0:
                xs[:] = x
                Xs[:, :] = X
            else:
                _stage(x, X, hs if st == 3 else 0.5 * hs, F, dF, xs, Xs)
            _tangent(xs, e0 if st == 0 else e1 if st == 3 else em, D, c, T, Xs, work, hidden)
            for m in range(5):
                K[st, m] = F[m]
                dK[st, m, :] = dF[m, :]
        _rk4_step(x, X, K, dK, hs)


@njit(cache=True)
def simulate_sensitivities(D, x0, X0, ex, ex_from, ex_to, c, h, substeps, T, NW, M):
    """Outputs (n, 8) of :func:`.longitudinal.simulate_record` (the extra terms of the term table
    ``T``, or the hidden layer ``NW`` (3, H, 5); H = 0: none) and their sensitivities
    (n, 8, D.size + 5 + 15 H) by the derivative matrix ``D`` (3, 6 + k), row by row, by the
    estimator's initial state, ``X0`` (5, 5) being d(model state)/d(estimator's state), and by the
    hidden layer's weights (the module docstring; ``M`` (3, 3) the inputs' means per coefficient):
    :func:`filter_sensitivities`' loop with no output to correct by. A diverging simulation yields inf in both."""
    n = ex.shape[0]
    return _run(D, x0, X0, ex, ex_from, ex_to, c, h, substeps, T, NW, M, np.zeros((n, 0)),
                np.zeros(0, dtype=np.int64), np.zeros(0), np.zeros((5, 0)),
                np.zeros((5, 0, D.size + 5 + 15 * NW.shape[1])))


@njit(cache=True)
def filter_sensitivities(D, x0, X0, ex, ex_from, ex_to, c, h, substeps, T, z, cols, bias, K, dK):
    """Outputs (n, 8) of :func:`.longitudinal.filter_record` and their sensitivities (n, 8,
    parameters) with the constant gain ``K`` (5, m) and its sensitivities ``dK`` (5, m,
    parameters), the parameters as :func:`.lateral_sensitivities.filter_sensitivities` has them
    (D's entries, the initial state, the m biases, those of the gain only; no hidden layer). A
    diverging filter yields inf in both."""
    return _run(D, x0, X0, ex, ex_from, ex_to, c, h, substeps, T, np.zeros((3, 0, 5)), np.zeros((3, 3)), z, cols,
                bias, K, dK)


@njit(cache=True)
def _run(D, x0, X0, ex, ex_from, ex_to, c, h, substeps, T, NW, M, z, cols, bias, K, dK):
    """The sensitivity loop of :func:`simulate_sensitivities` and :func:`filter_sensitivities`."""
    n, npar, H = ex.shape[0], dK.shape[2], NW.shape[1]
    out, S = np.empty((n, 8)), np.empty((n, 8, npar))
    x, X = x0.copy(), np.zeros((5, npar))
    X[:, D.size:D.size + 5] = X0
    TM = np.empty((3, H))
    for row in range(3):
        for k in range(H):
            TM[row, k] = math.tanh(NW[row, k, 0] * M[row, 0] + NW[row, k, 1] * M[row, 1]
                                   + NW[row, k, 2] * M[row, 2] + NW[row, k, 3])
    hidden = (NW, M, TM, np.empty((3, H)), np.zeros((3, 3)))
    work = (np.zeros(7), np.zeros((7, npar)), np.empty(D.shape[1]), np.zeros((3, SLOTS)), np.zeros((3, npar)))
    rk = (np.empty(NEX), np.empty(NEX), np.empty(NEX), np.empty(5), np.empty((5, npar)), np.empty((4, 5)),
          np.empty((4, 5, npar)))
    for i in range(n):
        if i > 0:
            _advance_tangent(x, X, ex_from, ex_to, i - 1, substeps, h / substeps, D, c, T, work, rk, hidden)
            if _diverged(x):
                out[i:, :] = np.inf
                S[i:, :, :] = np.inf
                return out, S
        _outputs_at(x, ex, i, D, c, out, NW, T)
        _tangent(x, ex[i], D, c, T, X, work, hidden)
        sensor_sensitivities(x, ex, i, c, X, work[1], S)
        if i < n - 1:
            correct_tangent(x, X, z, i, out, S, cols, bias, K, dK, D.size + 5)
    return out, S
