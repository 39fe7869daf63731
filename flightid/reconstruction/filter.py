"""The extended Kalman filter and the Rauch-Tung-Striebel smoother of the reconstruction.

The filter's covariance covers only the *active* states ``act`` (the kinematic states and the
free parameters): a fixed parameter has no variance, and leaving it out of the covariance
gives the same numbers as carrying its zero rows at a fraction of the cost. :func:`ekf` is
the compiled engine of the searches (run some hundred times per fit); :func:`ekf_filterpy`
is the same filter step by step with filterpy's ExtendedKalmanFilter, the engine of the final
pass; both use the model functions of :mod:`.model`, and a test pins one to the other.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .linalg import backward, cholesky, forward, mm, mmt
from .model import NK, NX, NZ, PSI, observe_jacobian, transition, wrap

#: Names of the arrays a filter pass returns, in order.
OUTPUTS = ("xf", "Pf", "xp", "Pp", "Fs", "nu", "Sd", "wnu", "nis", "dof", "cost")


@njit(cache=True)
def _restart(X0_seg, P0, p0, P0par, x, P, first):
    """State and covariance at a record's first sample: its own initial kinematic state, the
    parameters (and their covariance) carried over from the previous record."""
    na = P.shape[0]
    xn = x.copy() if not first else p0.copy()
    xn[:NK] = X0_seg
    Pn = np.zeros((na, na))
    Pn[:NK, :NK] = P0
    for i in range(NK, na):
        for j in range(NK, na):
            Pn[i, j] = P0par[i - NK, j - NK] if first else P[i, j]
    return xn, Pn


@njit(cache=True)
def _update(x, P, y, H, Rm, act):
    """Measurement update (Joseph form) with innovation ``y`` (m x 1), Jacobian ``H`` (m x na)
    and noise variances ``Rm``; returns P, the whitened innovation L^-1 y, S and its factor L
    (a zero L when S is not positive definite)."""
    na, m = act.shape[0], y.shape[0]
    HP = mm(H, P)
    S = mmt(HP, H)
    for a in range(m):
        S[a, a] += Rm[a]
    L = cholesky(S)
    if L[0, 0] == 0.0:
        return P, y, S, L
    Kt = backward(L, forward(L, HP))  # (P H' S^-1)'
    wy = forward(L, y)
    for i in range(na):
        for a in range(m):
            x[act[i]] += Kt[a, i] * y[a, 0]
    IKH = mm(np.ascontiguousarray(Kt.T), H)
    for i in range(na):
        for j in range(na):
            IKH[i, j] = -IKH[i, j]
        IKH[i, i] += 1.0
    KR = np.empty((na, m))
    for i in range(na):
        for a in range(m):
            KR[i, a] = Kt[a, i] * Rm[a]
    P = mmt(mm(IKH, P), IKH)
    KRK = mm(KR, Kt)
    for i in range(na):
        for j in range(i, na):
            v = 0.5 * (P[i, j] + P[j, i]) + KRK[i, j]
            P[i, j] = v
            P[j, i] = v
    return P, wy, S, L


@njit(cache=True)
def ekf(U, Z, RF, starts, X0, P0, p0, P0par, act, dt, in_var, state_var, R):
    """The extended Kalman filter over all records (concatenated; ``starts`` flags each
    record's first sample, where the kinematic states restart from ``X0[segment]``).
    ``p0``: the full state's parameter values (length NX); ``act``: the states with a
    covariance (the first NK are the kinematic states); ``P0par``: prior covariance of the
    free parameters ``act[NK:]``.

    Returns the filtered and predicted states and covariances, the transition matrices
    (covariances and transitions over ``act``), the innovations, their variances, the whitened
    innovations L^-1 nu (S = L L^T; at the observed channels' places), the normalised innovation
    squared and its degrees of freedom per sample, and the total cost sum(nu' S^-1 nu + ln det S)
    (-2 ln likelihood + const)."""
    n, na = U.shape[0], act.shape[0]
    xf, xp = np.empty((n, NX)), np.empty((n, NX))
    Pf, Pp, Fs = np.empty((n, na, na)), np.empty((n, na, na)), np.empty((n, na, na))
    nu, Sd, wnu = np.full((n, NZ), np.nan), np.full((n, NZ), np.nan), np.full((n, NZ), np.nan)
    nis, dof = np.zeros(n), np.zeros(n)
    cost, seg = 0.0, -1
    x, P = p0.copy(), np.zeros((na, na))
    idx = np.empty(NZ, dtype=np.int64)
    for k in range(n):
        if starts[k]:
            seg += 1
            x, P = _restart(X0[seg], P0, p0, P0par, x, P, seg == 0)
            F = np.zeros((na, na))
            for i in range(NK, na):
                F[i, i] = 1.0
        else:
            x, F, Q = transition(x, U[k - 1], U[k], dt, in_var, state_var, act)
            P = mmt(mm(F, P), F) + Q
        xp[k], Pp[k], Fs[k] = x, P, F
        zh, Hfull = observe_jacobian(x, U[k], RF[k], act)
        m = 0
        for i in range(NZ):
            if not math.isnan(Z[k, i]):
                idx[m] = i
                m += 1
        if m > 0:
            H, y, Rm = np.empty((m, na)), np.empty((m, 1)), np.empty(m)
            for a in range(m):
                i = idx[a]
                H[a], Rm[a] = Hfull[i], R[i]
                y[a, 0] = wrap(Z[k, i] - zh[i]) if i == PSI else Z[k, i] - zh[i]
            P, wy, S, L = _update(x, P, y, H, Rm, act)
            if L[0, 0] == 0.0:
                cost = np.inf
                break
            q, logdet = 0.0, 0.0
            for a in range(m):
                q += wy[a, 0] * wy[a, 0]
                logdet += 2.0 * math.log(L[a, a])
                nu[k, idx[a]], Sd[k, idx[a]], wnu[k, idx[a]] = y[a, 0], S[a, a], wy[a, 0]
            cost += q + logdet
            nis[k], dof[k] = q, m
        xf[k], Pf[k] = x, P
    return xf, Pf, xp, Pp, Fs, nu, Sd, wnu, nis, dof, cost


@njit(cache=True)
def rts(xf, Pf, xp, Pp, Fs, act):
    """Rauch-Tung-Striebel pass over the stored filter results (covariances over ``act``);
    the states outside ``act`` keep their values."""
    n, na = xf.shape[0], act.shape[0]
    xs, Ps = xf.copy(), Pf.copy()
    for k in range(n - 2, -1, -1):
        A = mmt(Pf[k], Fs[k + 1])
        L = cholesky(Pp[k + 1])
        C = np.ascontiguousarray(backward(L, forward(L, np.ascontiguousarray(A.T))).T)  # A inv(Pp)
        dx = np.empty((na, 1))
        for i in range(na):
            dx[i, 0] = xs[k + 1, act[i]] - xp[k + 1, act[i]]
        corr = mm(C, dx)
        CDC = mmt(mm(C, Ps[k + 1] - Pp[k + 1]), C)
        for i in range(na):
            xs[k, act[i]] = xf[k, act[i]] + corr[i, 0]
        Ps[k] = Pf[k] + CDC
    return xs, Ps


def ekf_filterpy(U, Z, RF, starts, X0, P0, p0, P0par, act, dt, in_var, state_var, R):
    """The same filter as :func:`ekf`, step by step with filterpy's ExtendedKalmanFilter (over the
    ``act`` states; the rest of the state vector is carried beside it)."""
    from filterpy.kalman import ExtendedKalmanFilter  # deferred: filterpy is only the final pass's engine

    class KinematicEKF(ExtendedKalmanFilter):
        def predict_x(self, u=0):
            self.x = self._next  # computed with F and Q by transition() (one RK4 step)

    n, na = U.shape[0], len(act)
    ekf_ = KinematicEKF(dim_x=na, dim_z=NZ)
    xf, xp = np.empty((n, NX)), np.empty((n, NX))
    Pf, Pp, Fs = (np.empty((n, na, na)) for _ in range(3))
    nu, Sd, wnu = np.full((n, NZ), np.nan), np.full((n, NZ), np.nan), np.full((n, NZ), np.nan)
    nis, dof = np.zeros(n), np.zeros(n)
    cost, seg, full = 0.0, -1, p0.copy()
    fixed_F = np.zeros((na, na))
    fixed_F[NK:, NK:] = np.eye(na - NK)

    def residual(z, zh, rows):
        y = z - zh
        if PSI in rows:
            j = rows.index(PSI)
            y[j] = (y[j] + math.pi) % (2 * math.pi) - math.pi
        return y

    for k in range(n):
        if starts[k]:
            seg += 1
            full, ekf_.P = _restart(X0[seg], P0, p0, P0par, full, ekf_.P if seg else np.zeros((na, na)), seg == 0)
            F = fixed_F
        else:
            nxt, F, ekf_.Q = transition(full, U[k - 1], U[k], dt, in_var, state_var, act)
            ekf_.x, ekf_._next, ekf_.F = full[act], nxt[act], F
            ekf_.predict()
            full = nxt
        ekf_.x = full[act]
        xp[k], Pp[k], Fs[k] = full, ekf_.P, F
        rows = [i for i in range(NZ) if not math.isnan(Z[k, i])]
        if rows:
            zh, H = observe_jacobian(full, U[k], RF[k], act)
            ekf_.update(Z[k, rows], HJacobian=lambda _x, H=H: H[rows], Hx=lambda _x, zh=zh: zh[rows],
                        R=np.diag(R[rows]), residual=lambda a, b: residual(a, b, rows))
            ekf_.P = 0.5 * (ekf_.P + ekf_.P.T)
            y, S = ekf_.y, ekf_.S
            q = float(y @ ekf_.SI @ y)
            cost += q + float(np.linalg.slogdet(S)[1])
            nis[k], dof[k] = q, len(rows)
            nu[k, rows], Sd[k, rows] = y, np.diag(S)
            wnu[k, rows] = np.linalg.solve(np.linalg.cholesky(S), y)
            full = full.copy()
            full[act] = ekf_.x
        xf[k], Pf[k] = full, ekf_.P
    return xf, Pf, xp, Pp, Fs, nu, Sd, wnu, nis, dof, cost
