"""Data-compatibility check: flight-path reconstruction by an extended Kalman filter and a
Rauch-Tung-Striebel smoother, and the corrected records it yields.

Model (flat earth, body axes, no wind). The measured accelerations (transferred from the
accelerometer position to the CG) and rates drive the kinematic equations

    udot = r v - q w - g sin(theta) + ax        phidot   = p + (q sin(phi) + r cos(phi)) tan(theta)
    vdot = p w - r u + g cos(theta) sin(phi) + ay   thetadot = q cos(phi) - r sin(phi)
    wdot = q u - p v + g cos(theta) cos(phi) + az   psidot   = (q sin(phi) + r cos(phi)) / cos(theta)
    hdot = u sin(theta) - v sin(phi) cos(theta) - w cos(phi) cos(theta)

with (ax, ay, az, p, q, r) = measured - bias and g the WGS84 normal gravity at the record's
latitude and altitude (sidecar ``condition.latitude_deg``; standard gravity where it is not
given). Observations are V, alpha, beta (at the flow sensors' position: the air velocity there
is (u, v, w) + omega x r_flow, alpha and beta with a scale factor and a bias each), phi, theta,
psi and h. The sensor-error parameters (biases of ax, ay, az, p, q, r; bias and scale of alpha
and beta) are common to all records analysed together; each record (manoeuvre) has its own
initial state. Input noise enters as process noise, with additive state noise whose level per
group (velocities, height, attitude) is chosen by the likelihood; measurement noise levels are
estimated from the data and refined from the smoothed residuals.

Estimation (``method="ml"``, the filter-error method): the filter runs with the parameters
fixed and a Levenberg-Marquardt search maximises the likelihood of its innovations; the stds
are the Cramer-Rao bounds. A first filter pass with the parameters as augmented states gives
the start values (``method="ekf"`` stops there: quicker, but that estimate of a weakly
determined parameter such as the sideslip bias can sit many of its stds from the truth).
A flow-angle scale factor is estimated only where the channel moves (its variation at least
``MIN_SCALE_EXCITATION`` times its noise) and comes out with a std below ``MAX_SCALE_STD``;
otherwise it is held at 1 and reported "not identifiable: held at 1" (a lateral manoeuvre
hardly moves alpha: scale times a near-constant only trades against the bias and fits noise).
Time delays of the observed channels are found by a grid search that minimises the filter's
negative log-likelihood (the innovation cost), refined by a parabola; the cost curves are
reported. ``output_error=True`` takes the inputs as exact (the classic output-error
reconstruction, as the ATTAS source did it).

The filter core is numba-compiled (it is run some hundred times); written with loops and a
hand-written Cholesky rather than np.linalg, which keeps numba's compilation on a fresh cache
short. The final pass runs filterpy's :class:`~filterpy.kalman.ExtendedKalmanFilter` with the
same model (``engine="filterpy"``, the two agree to rounding), and the RTS pass uses the stored
priors and linearisations of that pass.

Output: corrected records (delays shifted out, biases removed, scale factors divided out,
accelerations and flow angles transferred to the CG, sensor positions then [0, 0, 0]) whose
sidecar gains ``reconstruction`` = {bias, scale, delay, std, innovations, held, gravity,
estimation, ...}; the smoothed
CG states are extra channels ``u_s v_s w_s V_s alpha_s beta_s phi_s theta_s psi_s h_s``.
The rates are model inputs, not states: their corrected values are the channels p, q, r.
"""

from __future__ import annotations

import copy
import math
import time
from dataclasses import dataclass, field

import numpy as np
from numba import njit

from .units import G0
from .errors import FlightIDError
from .records import FlightRecord, check_writable, read_records, record_paths
from .sensors import flow_at

#: Kinematic states of each record.
STATES = ("u", "v", "w", "phi", "theta", "psi", "h")
#: Measured inputs that drive the kinematics (their biases are estimated).
INPUTS = ("ax", "ay", "az", "p", "q", "r")
#: Observed channels, in the order of the observation vector.
OBSERVATIONS = ("V", "alpha", "beta", "phi", "theta", "psi", "h")
#: Augmented parameter states: (kind, channel), after the seven kinematic states.
PARAMETERS = tuple(("bias", c) for c in INPUTS) + (("bias", "alpha"), ("scale", "alpha"),
                                                   ("bias", "beta"), ("scale", "beta"))
NK, NP = len(STATES), len(PARAMETERS)
NX = NK + NP
NZ = len(OBSERVATIONS)
I_BA, I_KA, I_BB, I_KB = NK + 6, NK + 7, NK + 8, NK + 9
PSI = OBSERVATIONS.index("psi")

#: Smoothed-state channels written into the corrected record.
SMOOTHED_CHANNELS = ("u_s", "v_s", "w_s", "V_s", "alpha_s", "beta_s", "phi_s", "theta_s", "psi_s", "h_s")

#: Lower limits of the noise levels (sensor resolution), per channel, SI units.
NOISE_FLOOR = {"ax": 2e-3, "ay": 2e-3, "az": 2e-3, "p": 2e-5, "q": 2e-5, "r": 2e-5,
               "V": 0.02, "alpha": 5e-5, "beta": 5e-5, "phi": 5e-5, "theta": 5e-5, "psi": 5e-5, "h": 0.1}
#: Prior standard deviations of the parameters (biases in the channel's unit; scales -).
PARAMETER_PRIOR = {"ax": 0.5, "ay": 0.5, "az": 0.5, "p": 0.02, "q": 0.02, "r": 0.02,
                   "alpha": 0.05, "beta": 0.05, "alpha_scale": 0.2, "beta_scale": 0.2}
MIN_RECONSTRUCTION_SAMPLES = 50
#: Default kinematic-state noise, std per sqrt(s) (m/s, rad, m), and the groups whose level is
#: chosen by the likelihood as a multiple of it from :data:`STATE_NOISE_GRID`.
STATE_NOISE = {"u": 0.05, "v": 0.05, "w": 0.05, "phi": 2e-4, "theta": 2e-4, "psi": 2e-4, "h": 0.05}
STATE_GROUP = {"u": "velocity", "v": "velocity", "w": "velocity", "h": "height",
               "phi": "attitude", "theta": "attitude", "psi": "attitude"}
STATE_NOISE_GRID = 10.0 ** np.arange(-3.0, 2.01, 0.5)
#: With ``output_error``: input noise (std per sample) and state noise (per sqrt(s)) small enough
#: to make the filter an output-error method, large enough to keep its covariances regular.
OUTPUT_ERROR_NOISE = {"ax": 1e-4, "ay": 1e-4, "az": 1e-4, "p": 1e-6, "q": 1e-6, "r": 1e-6,
                      "u": 1e-4, "v": 1e-4, "w": 1e-4, "h": 1e-4, "phi": 1e-7, "theta": 1e-7, "psi": 1e-7}
#: A flow-angle scale factor is estimated only where the channel's variation over the records
#: is at least this many times its noise ...
MIN_SCALE_EXCITATION = 3.0
#: ... and its estimated std is at most this; otherwise it is held at 1 (not identifiable).
MAX_SCALE_STD = 0.02


# ---- the model (numba) -----------------------------------------------------------------------
@njit(cache=True)
def _rhs(x, uin):
    ax = uin[0] - x[7]
    ay = uin[1] - x[8]
    az = uin[2] - x[9]
    p = uin[3] - x[10]
    q = uin[4] - x[11]
    r = uin[5] - x[12]
    u, v, w, phi, th = x[0], x[1], x[2], x[3], x[4]
    sf, cf, st, ct = math.sin(phi), math.cos(phi), math.sin(th), math.cos(th)
    dx = np.zeros(NX)
    g = uin[6]
    dx[0] = r * v - q * w - g * st + ax
    dx[1] = p * w - r * u + g * ct * sf + ay
    dx[2] = q * u - p * v + g * ct * cf + az
    dx[3] = p + (q * sf + r * cf) * st / ct
    dx[4] = q * cf - r * sf
    dx[5] = (q * sf + r * cf) / ct
    dx[6] = u * st - v * sf * ct - w * cf * ct
    return dx


@njit(cache=True)
def _axpy(x, a, y):
    """x + a * y for vectors (a loop: numba compiles it in a fraction of an array expression's time)."""
    out = np.empty(x.shape[0])
    for i in range(x.shape[0]):
        out[i] = x[i] + a * y[i]
    return out


@njit(cache=True)
def _mm(A, B):
    """A @ B for small matrices, by loops (no BLAS wrapper to compile; as fast at 17 x 17)."""
    n, m = A.shape
    c = B.shape[1]
    C = np.zeros((n, c))
    for i in range(n):
        for k in range(m):
            a = A[i, k]
            if a != 0.0:
                for j in range(c):
                    C[i, j] += a * B[k, j]
    return C


@njit(cache=True)
def _mmt(A, B):
    """A @ B.T for small matrices, by loops."""
    n, m = A.shape
    c = B.shape[0]
    C = np.empty((n, c))
    for i in range(n):
        for j in range(c):
            v = 0.0
            for k in range(m):
                v += A[i, k] * B[j, k]
            C[i, j] = v
    return C


@njit(cache=True)
def _step(x, u0, u1, dt):
    """One RK4 step from x with the inputs linear between the samples u0 and u1."""
    um = np.empty(u0.shape[0])
    for i in range(u0.shape[0]):
        um[i] = 0.5 * (u0[i] + u1[i])
    k1 = _rhs(x, u0)
    k2 = _rhs(_axpy(x, 0.5 * dt, k1), um)
    k3 = _rhs(_axpy(x, 0.5 * dt, k2), um)
    k4 = _rhs(_axpy(x, dt, k3), u1)
    out = np.empty(NX)
    for i in range(NX):
        out[i] = x[i] + (dt / 6.0) * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
    return out


@njit(cache=True)
def _transition(x, u0, u1, dt, in_var, state_var):
    """Prediction (one RK4 step), its Jacobian F and the process noise Q for one step.

    F = I + A dt + (A dt)^2 / 2 with A the Jacobian of the kinematics (finite differences at
    the mid-step inputs). Input noise acts through the same columns as the input biases:
    Q = F_b diag(in_var) F_b^T, plus additive kinematic-state noise ``state_var * dt``."""
    x1 = _step(x, u0, u1, dt)
    um = np.empty(u0.shape[0])
    for i in range(u0.shape[0]):
        um[i] = 0.5 * (u0[i] + u1[i])
    f0 = _rhs(x, um)
    Adt = np.zeros((NX, NX))
    xp = x.copy()
    for j in range(NK + 6):  # the flow-sensor parameters do not enter the dynamics
        h = 1e-6 * max(1.0, abs(x[j]))
        xp[j] = x[j] + h
        f1 = _rhs(xp, um)
        xp[j] = x[j]
        for i in range(NK):
            Adt[i, j] = (f1[i] - f0[i]) * (dt / h)
    F = _mm(Adt, Adt)
    for i in range(NX):
        for j in range(NX):
            F[i, j] = 0.5 * F[i, j] + Adt[i, j]
        F[i, i] += 1.0
    Q = np.zeros((NX, NX))
    for a in range(NK):
        for b in range(NK):
            s = 0.0
            for m in range(6):
                s += F[a, NK + m] * in_var[m] * F[b, NK + m]
            Q[a, b] = s
        Q[a, a] += state_var[a] * dt
    return x1, F, Q


@njit(cache=True)
def _observe(x, uin, rf):
    """V, alpha, beta at the flow sensors and phi, theta, psi, h, as the instruments read them."""
    p = uin[3] - x[10]
    q = uin[4] - x[11]
    r = uin[5] - x[12]
    uf = x[0] + q * rf[2] - r * rf[1]
    vf = x[1] + r * rf[0] - p * rf[2]
    wf = x[2] + p * rf[1] - q * rf[0]
    V = math.sqrt(uf * uf + vf * vf + wf * wf)
    z = np.empty(NZ)
    z[0] = V
    z[1] = x[I_KA] * math.atan2(wf, uf) + x[I_BA]
    z[2] = x[I_KB] * math.asin(vf / V) + x[I_BB]
    z[3] = x[3]
    z[4] = x[4]
    z[5] = x[5]
    z[6] = x[6]
    return z


@njit(cache=True)
def _observe_jacobian(x, uin, rf):
    z0 = _observe(x, uin, rf)
    H = np.zeros((NZ, NX))
    xp = x.copy()
    for j in range(NX):
        h = 1e-6 * max(1.0, abs(x[j]))
        xp[j] = x[j] + h
        z1 = _observe(xp, uin, rf)
        xp[j] = x[j]
        for i in range(NZ):
            H[i, j] = (z1[i] - z0[i]) / h
    return z0, H


@njit(cache=True)
def _wrap(a):
    return (a + math.pi) % (2.0 * math.pi) - math.pi


@njit(cache=True)
def _cholesky(A):
    """Lower Cholesky factor of a symmetric positive definite matrix (small: at most 17 x 17;
    written out because numba's np.linalg costs many seconds of compilation). A zero factor
    is returned when A is not positive definite."""
    n = A.shape[0]
    L = np.zeros((n, n))
    for j in range(n):
        d = A[j, j]
        for k in range(j):
            d -= L[j, k] * L[j, k]
        if not d > 0.0:
            return np.zeros((n, n))
        L[j, j] = math.sqrt(d)
        for i in range(j + 1, n):
            v = A[i, j]
            for k in range(j):
                v -= L[i, k] * L[j, k]
            L[i, j] = v / L[j, j]
    return L


@njit(cache=True)
def _forward(L, B):
    """L^-1 B for a lower-triangular L and a matrix B (columns solved together)."""
    n, c = B.shape
    X = np.empty((n, c))
    for i in range(n):
        for j in range(c):
            v = B[i, j]
            for k in range(i):
                v -= L[i, k] * X[k, j]
            X[i, j] = v / L[i, i]
    return X


@njit(cache=True)
def _backward(L, B):
    """L^-T B for a lower-triangular L."""
    n, c = B.shape
    X = np.empty((n, c))
    for i in range(n - 1, -1, -1):
        for j in range(c):
            v = B[i, j]
            for k in range(i + 1, n):
                v -= L[k, i] * X[k, j]
            X[i, j] = v / L[i, i]
    return X


@njit(cache=True)
def _ekf(U, Z, RF, starts, X0, P0, p0, P0par, dt, in_var, state_var, R):
    """The extended Kalman filter over all records (concatenated; ``starts`` flags each
    record's first sample, where the kinematic states restart from ``X0[segment]``).
    Parameters with zero prior variance in ``P0par`` stay at their values in ``p0``.

    Returns the filtered and predicted states and covariances, the transition matrices,
    the innovations, their variances, the whitened innovations L^-1 nu (S = L L^T; at the
    observed channels' places), the normalised innovation squared and its degrees of freedom
    per sample, and the total cost sum(nu' S^-1 nu + ln det S) (-2 ln likelihood + const)."""
    n = U.shape[0]
    xf = np.empty((n, NX))
    Pf = np.empty((n, NX, NX))
    xp = np.empty((n, NX))
    Pp = np.empty((n, NX, NX))
    Fs = np.empty((n, NX, NX))
    nu = np.full((n, NZ), np.nan)
    Sd = np.full((n, NZ), np.nan)
    wnu = np.full((n, NZ), np.nan)
    nis = np.zeros(n)
    dof = np.zeros(n)
    cost = 0.0
    seg = -1
    x = np.zeros(NX)
    P = np.zeros((NX, NX))
    idx = np.empty(NZ, dtype=np.int64)
    for k in range(n):
        if starts[k]:
            seg += 1
            F = np.zeros((NX, NX))
            if seg == 0:
                par = p0.copy()
                Ppar = P0par.copy()
            else:
                par = x[NK:].copy()
                Ppar = P[NK:, NK:].copy()
            x = np.zeros(NX)
            x[:NK] = X0[seg]
            x[NK:] = par
            P = np.zeros((NX, NX))
            P[:NK, :NK] = P0
            P[NK:, NK:] = Ppar
            for i in range(NP):
                F[NK + i, NK + i] = 1.0
        else:
            x, F, Q = _transition(x, U[k - 1], U[k], dt, in_var, state_var)
            P = _mmt(_mm(F, P), F)
            for i in range(NX):
                for j in range(NX):
                    P[i, j] += Q[i, j]
        xp[k] = x
        Pp[k] = P
        Fs[k] = F
        # update with the channels observed at this sample
        zh, Hfull = _observe_jacobian(x, U[k], RF[k])
        m = 0
        for i in range(NZ):
            if not math.isnan(Z[k, i]):
                idx[m] = i
                m += 1
        if m > 0:
            H = np.empty((m, NX))
            y = np.empty((m, 1))
            for a in range(m):
                i = idx[a]
                H[a] = Hfull[i]
                y[a, 0] = Z[k, i] - zh[i]
                if i == PSI:
                    y[a, 0] = _wrap(y[a, 0])
            HP = _mm(H, P)
            S = _mmt(HP, H)
            for a in range(m):
                S[a, a] += R[idx[a]]
            L = _cholesky(S)
            if L[0, 0] == 0.0:
                cost = np.inf
                break
            Kt = _backward(L, _forward(L, HP))  # (P H' S^-1)'
            wy = _forward(L, y)
            for i in range(NX):
                for a in range(m):
                    x[i] += Kt[a, i] * y[a, 0]
            # Joseph form: P = (I - K H) P (I - K H)' + K R K'
            IKH = _mm(np.ascontiguousarray(Kt.T), H)
            for i in range(NX):
                for j in range(NX):
                    IKH[i, j] = -IKH[i, j]
                IKH[i, i] += 1.0
            KR = np.empty((NX, m))
            for i in range(NX):
                for a in range(m):
                    KR[i, a] = Kt[a, i] * R[idx[a]]
            P = _mmt(_mm(IKH, P), IKH)
            KRK = _mm(KR, Kt)
            for i in range(NX):
                for j in range(i, NX):
                    v = 0.5 * (P[i, j] + P[j, i]) + KRK[i, j]
                    P[i, j] = v
                    P[j, i] = v
            q = 0.0
            logdet = 0.0
            for a in range(m):
                q += wy[a, 0] * wy[a, 0]
                logdet += 2.0 * math.log(L[a, a])
                nu[k, idx[a]] = y[a, 0]
                Sd[k, idx[a]] = S[a, a]
                wnu[k, idx[a]] = wy[a, 0]
            cost += q + logdet
            nis[k] = q
            dof[k] = m
        xf[k] = x
        Pf[k] = P
    return xf, Pf, xp, Pp, Fs, nu, Sd, wnu, nis, dof, cost


@njit(cache=True)
def _rts(xf, Pf, xp, Pp, Fs, active):
    """Rauch-Tung-Striebel pass over the stored filter results. Only the ``active`` states
    (those with prior variance) take part; fixed parameters keep their values."""
    n = xf.shape[0]
    na = active.shape[0]
    xs = xf.copy()
    Ps = Pf.copy()
    for k in range(n - 2, -1, -1):
        A = _mmt(Pf[k], Fs[k + 1])
        Aat = np.empty((na, NX))
        Ppa = np.empty((na, na))
        for j in range(na):
            Aat[j] = A[:, active[j]]
            for i in range(na):
                Ppa[i, j] = Pp[k + 1][active[i], active[j]]
        L = _cholesky(Ppa)
        Cat = _backward(L, _forward(L, Aat))  # (Aa inv(Ppa))^T
        C = np.zeros((NX, NX))
        for j in range(na):
            C[:, active[j]] = Cat[j]
        dx = np.empty((NX, 1))
        for i in range(NX):
            dx[i, 0] = xs[k + 1, i] - xp[k + 1, i]
        corr = _mm(C, dx)
        D = np.empty((NX, NX))
        for i in range(NX):
            for j in range(NX):
                D[i, j] = Ps[k + 1, i, j] - Pp[k + 1, i, j]
        CDC = _mmt(_mm(C, D), C)
        for i in range(NX):
            xs[k, i] = xf[k, i] + corr[i, 0]
            for j in range(NX):
                Ps[k, i, j] = Pf[k, i, j] + CDC[i, j]
    return xs, Ps


def _ekf_filterpy(U, Z, RF, starts, X0, P0, p0, P0par, dt, in_var, state_var, R):
    """The same filter as :func:`_ekf`, step by step with filterpy's ExtendedKalmanFilter."""
    from filterpy.kalman import ExtendedKalmanFilter

    class KinematicEKF(ExtendedKalmanFilter):
        def predict_x(self, u=0):
            self.x = self._next  # computed with F and Q by _transition (one RK4 step)

    n = U.shape[0]
    ekf = KinematicEKF(dim_x=NX, dim_z=NZ)
    xf, xp = np.empty((n, NX)), np.empty((n, NX))
    Pf, Pp, Fs = (np.empty((n, NX, NX)) for _ in range(3))
    nu, Sd, wnu = np.full((n, NZ), np.nan), np.full((n, NZ), np.nan), np.full((n, NZ), np.nan)
    nis, dof = np.zeros(n), np.zeros(n)
    cost, seg = 0.0, -1
    fixed_F = np.zeros((NX, NX))
    fixed_F[NK:, NK:] = np.eye(NP)

    def residual(z, zh, rows):
        y = z - zh
        if PSI in rows:
            j = rows.index(PSI)
            y[j] = (y[j] + math.pi) % (2 * math.pi) - math.pi
        return y

    for k in range(n):
        if starts[k]:
            seg += 1
            par, Ppar = (p0.copy(), P0par.copy()) if seg == 0 else (ekf.x[NK:].copy(), ekf.P[NK:, NK:].copy())
            ekf.x = np.concatenate([X0[seg], par])
            P = np.zeros((NX, NX))
            P[:NK, :NK], P[NK:, NK:] = P0, Ppar
            ekf.P = P
            F = fixed_F
        else:
            ekf._next, F, ekf.Q = _transition(ekf.x, U[k - 1], U[k], dt, in_var, state_var)
            ekf.F = F
            ekf.predict()
        xp[k], Pp[k], Fs[k] = ekf.x, ekf.P, F
        rows = [i for i in range(NZ) if not math.isnan(Z[k, i])]
        if rows:
            zh, H = _observe_jacobian(ekf.x, U[k], RF[k])
            ekf.update(Z[k, rows], HJacobian=lambda _x, H=H: H[rows], Hx=lambda _x, zh=zh: zh[rows],
                       R=np.diag(R[rows]), residual=lambda a, b: residual(a, b, rows))
            ekf.P = 0.5 * (ekf.P + ekf.P.T)
            y, S = ekf.y, ekf.S
            q = float(y @ ekf.SI @ y)
            cost += q + float(np.linalg.slogdet(S)[1])
            nis[k], dof[k] = q, len(rows)
            nu[k, rows], Sd[k, rows] = y, np.diag(S)
            wnu[k, rows] = np.linalg.solve(np.linalg.cholesky(S), y)
        xf[k], Pf[k] = ekf.x, ekf.P
    return xf, Pf, xp, Pp, Fs, nu, Sd, wnu, nis, dof, cost


# ---- data preparation ------------------------------------------------------------------------
def normal_gravity(latitude_deg: float, h_m: float = 0.0) -> float:
    """WGS84 normal gravity (gravitation plus the centrifugal part of the Earth's rotation,
    what a plumb line feels) at a geodetic latitude and height above the ellipsoid: Somigliana's
    formula with the second-order free-air correction (NIMA TR8350.2, eqs. 4-1 and 4-3)."""
    a, f, m = 6378137.0, 1.0 / 298.257223563, 0.00344978650684
    s2 = math.sin(math.radians(latitude_deg)) ** 2
    g0 = 9.7803253359 * (1.0 + 0.00193185265241 * s2) / math.sqrt(1.0 - 0.00669437999013 * s2)
    return g0 * (1.0 - 2.0 / a * (1.0 + f + m - 2.0 * f * s2) * h_m + 3.0 * h_m * h_m / (a * a))


def record_latitude(rec: FlightRecord) -> float | None:
    """The record's geodetic latitude in degrees from its sidecar (``condition.latitude_deg``),
    None when the sidecar does not say."""
    cond = rec.meta.get("condition")
    lat = cond.get("latitude_deg") if isinstance(cond, dict) else None
    if lat is None:
        return None
    try:
        lat = float(lat)
    except (TypeError, ValueError):
        raise FlightIDError(f"{rec.name}: condition.latitude_deg is not a number: {lat!r}") from None
    if not -90.0 <= lat <= 90.0:
        raise FlightIDError(f"{rec.name}: condition.latitude_deg {lat:g} is outside -90..90")
    return lat


def noise_level(x: np.ndarray) -> float:
    """Robust white-noise std of a sampled signal from its second differences
    (var(d2 n) = 6 var(n); the median absolute deviation ignores the manoeuvre's own curvature)."""
    d2 = x[2:] - 2.0 * x[1:-1] + x[:-2]
    return float(1.4826 * np.median(np.abs(d2 - np.median(d2))) / math.sqrt(6.0))


def shift(t: np.ndarray, x: np.ndarray, delay: float) -> np.ndarray:
    """x(t + delay): a channel with its delay shifted out; NaN beyond the record's end."""
    if delay == 0:
        return x.copy()
    return np.interp(t + delay, t, x, left=np.nan, right=np.nan)


@dataclass
class _Segment:
    record: FlightRecord
    t: np.ndarray
    inputs: np.ndarray        # (n, 7): ax, ay, az at the CG, p, q, r (measured, biases in), g
    obs: np.ndarray           # (n, 7): measured observations (psi unwrapped), NaN where absent
    omega_dot: np.ndarray     # (n, 3)
    accel_position: np.ndarray
    flow_position: np.ndarray
    gravity: float            # m/s^2, the kinematics' g for this record
    gravity_source: str


def _check_channel(rec: FlightRecord, ch: str) -> np.ndarray:
    x = rec[ch]
    if np.ptp(x) == 0:
        raise FlightIDError(f"{rec.name}: channel '{ch}' is constant ({x[0]:g} in every sample): a dead or "
                            "missing sensor cannot take part in the flight-path reconstruction")
    return x


# ---- results --------------------------------------------------------------------------------
@dataclass
class ReconstructionResult:
    """What the reconstruction found.

    ``records``: corrected records (one per input record); ``bias``, ``scale``, ``delay``:
    estimates keyed by channel (the contract's sensor-error convention); ``std``: their
    standard deviations, {"bias": {...}, "scale": {...}, "delay": {...}}; ``innovation``:
    innovation statistics and the consistency test; ``delay_cost``: the cost curves of the
    delay search {channel: {"delay": [...], "cost": [...]}}; ``identifiable``: per parameter,
    whether the data reduced its prior uncertainty markedly; ``held``: the scale factors the data
    cannot determine, held at 1 (their value 1 and std None in ``scale``/``std``), with the
    reason; ``gravity``: g used per record and where it came from; ``warnings``; ``timing_s``.
    """

    records: list
    bias: dict
    scale: dict
    delay: dict
    std: dict
    innovation: dict
    delay_cost: dict = field(default_factory=dict)
    identifiable: dict = field(default_factory=dict)
    warnings: list = field(default_factory=list)
    timing_s: dict = field(default_factory=dict)
    noise: dict = field(default_factory=dict)
    held: dict = field(default_factory=dict)
    gravity: dict = field(default_factory=dict)
    estimation: dict = field(default_factory=dict)

    def summary(self) -> str:
        """A short table of the estimated sensor errors and the innovation statistics."""
        lines = [f"{'parameter':<16}{'estimate':>13}{'std':>12}"]
        for kind, unit_of in (("bias", _UNIT), ("scale", {}), ("delay", {})):
            vals = getattr(self, kind)
            for ch, v in vals.items():
                s = self.std.get(kind, {}).get(ch)
                unit = {"bias": unit_of.get(ch, ""), "scale": "-", "delay": "s"}[kind]
                flag = "" if self.identifiable.get(f"{kind}_{ch}", True) else "  (not identifiable)"
                if f"{kind}_{ch}" in self.held:
                    flag = "  (not identifiable: held at 1)"
                s_txt = f"{s:12.3g}" if s is not None and np.isfinite(s) else f"{'-':>12}"
                lines.append(f"{kind + ' ' + ch:<16}{v:13.4g}{s_txt}  {unit}{flag}")
        inn = self.innovation
        lines.append("")
        lines.append(f"innovations: NIS mean {inn['nis_ratio']:.3f} x expected "
                     f"(99 % band {inn['nis_band'][0]:.3f}-{inn['nis_band'][1]:.3f}), "
                     f"{'consistent' if inn['consistent'] else 'INCONSISTENT'}")
        chans = inn["channels"]
        lines.append(f"{'channel':<8}{'rms':>11}{'norm. ms':>10}{'lag-1 r':>9}")
        for ch, c in chans.items():
            lines.append(f"{ch:<8}{c['rms']:11.4g}{c['normalised_ms']:10.3f}{c['lag1']:9.3f}")
        return "\n".join(lines)


_UNIT = {"ax": "m/s^2", "ay": "m/s^2", "az": "m/s^2", "p": "rad/s", "q": "rad/s", "r": "rad/s",
         "alpha": "rad", "beta": "rad"}


# ---- the estimator ---------------------------------------------------------------------------
class FlightPathReconstruction:
    """Flight-path reconstruction (data-compatibility check) of one or more records of one flight.

    Parameters
    ----------
    estimate_delays : search time delays of the observed channels (default True).
    delay_channels : channels whose delay is searched (default: alpha, beta, V, phi, theta).
    max_delay : upper end of the delay search, s (the search starts at 0).
    delay_threshold : cost reduction (-2 ln likelihood ratio) below which a channel's delay is
        taken as zero: the data do not show it.
    biases : input/flow channels whose bias is estimated (default ax ay az p q r alpha beta).
    scales : flow angles whose scale factor is estimated (default alpha, beta).
    sensor_positions : "sidecar" (the positions in each record's sidecar) or "cg" (take every
        channel as measured at the CG, e.g. to test that assumption by the innovation cost).
    state_noise : additive process noise of the kinematic states, std per sqrt(s), dict by
        state name (u, v, w, phi, theta, psi, h), for unmodelled motion such as turbulence.
        A group (height; velocities; attitude angles) given here keeps its level; the others
        are scaled by the likelihood (``estimate_state_noise``).
    estimate_state_noise : choose the state-noise level of each group by maximum likelihood
        (a grid of multipliers of :data:`STATE_NOISE`) after the first maximum-likelihood pass
        (default True; ``method="ml"`` only).
    output_error : take the measured accelerations and rates as exact and the kinematics as
        perfect (no input or state noise): the classic output-error flight-path reconstruction,
        as the ATTAS source did it. Each record's initial state is still estimated (the filter's
        initial covariance). Its stds are valid only where turbulence and input noise are
        negligible; the default filter's likelihood tells whether they are.
    noise : measurement/input noise std by channel; given values are kept, others are estimated.
    method : how the sensor-error parameters are estimated: "ml" (default) by maximum
        likelihood, the filter-error method (the filter runs with the parameters fixed and a
        Levenberg-Marquardt search minimises the innovation cost; stds are Cramer-Rao bounds), or
        "ekf", as augmented states of the filter (one pass each; faster, but a weakly determined
        parameter, e.g. the sideslip bias, can land many of its stds from the truth).
    iterations : estimation passes after the delay search (noise levels updated in between).
    max_ml_iterations : Levenberg-Marquardt iterations of each maximum-likelihood pass.
    engine : "filterpy" (final pass with filterpy's ExtendedKalmanFilter) or "numba".
    gravity : "wgs84" (default: WGS84 normal gravity at the sidecar's ``condition.latitude_deg``
        and the record's mean altitude; standard gravity where the sidecar gives no latitude),
        "standard" (9.80665 m/s^2) or a value in m/s^2. A wrong g is not harmless: it enters
        the three force equations through g cos(theta) sin(phi) etc. and, left to the biases,
        the part that varies with the attitude spills into the flow-angle parameters.
    """

    def __init__(self, estimate_delays: bool = True, delay_channels=("alpha", "beta", "V", "phi", "theta"),
                 max_delay: float = 0.4, delay_threshold: float = 25.0, biases=("ax", "ay", "az", "p", "q", "r", "alpha", "beta"),
                 scales=("alpha", "beta"), sensor_positions: str = "sidecar", state_noise: dict | None = None,
                 noise: dict | None = None, iterations: int = 3, engine: str = "filterpy",
                 gravity: str | float = "wgs84", method: str = "ml", max_ml_iterations: int = 8,
                 estimate_state_noise: bool = True, output_error: bool = False):
        self.estimate_delays = bool(estimate_delays)
        self.delay_channels = tuple(delay_channels)
        self.max_delay = float(max_delay)
        self.delay_threshold = float(delay_threshold)
        self.biases = tuple(biases)
        self.scales = tuple(scales)
        self.sensor_positions = sensor_positions
        self.state_noise = dict(state_noise or {})
        self.noise = dict(noise or {})
        self.iterations = int(iterations)
        self.engine = engine
        if isinstance(gravity, str):
            if gravity not in ("wgs84", "standard"):
                raise FlightIDError("reconstruction: gravity must be 'wgs84', 'standard' or a number in m/s^2")
        elif not (isinstance(gravity, (int, float)) and 9.7 <= float(gravity) <= 9.9):
            raise FlightIDError(f"reconstruction: gravity {gravity!r} is not an Earth value (9.7-9.9 m/s^2)")
        self.gravity = gravity
        if method not in ("ml", "ekf"):
            raise FlightIDError("reconstruction: method must be 'ml' (maximum likelihood) or 'ekf' (augmented states)")
        self.method = method
        self.max_ml_iterations = int(max_ml_iterations)
        if self.iterations < 1 or self.max_ml_iterations < 1:
            raise FlightIDError("reconstruction: iterations and max_ml_iterations must be at least 1")
        self._held: dict = {}  # scale factors held at 1 in the current fit, with the reason
        self._state_scale: dict = {}  # state-noise multipliers by group in the current fit
        self.output_error = bool(output_error)
        self.estimate_state_noise = bool(estimate_state_noise) and not self.output_error
        if self.output_error and (self.state_noise or any(ch in self.noise for ch in INPUTS)):
            raise FlightIDError("reconstruction: output_error takes the inputs as exact; it cannot be combined "
                                "with state_noise or input noise levels")
        bad = [c for c in self.delay_channels if c not in OBSERVATIONS]
        bad += [c for c in self.biases if c not in INPUTS + ("alpha", "beta")]
        bad += [c for c in self.scales if c not in ("alpha", "beta")]
        if bad:
            raise FlightIDError(f"reconstruction: unknown channel(s) {', '.join(bad)}")
        if sensor_positions not in ("sidecar", "cg"):
            raise FlightIDError("reconstruction: sensor_positions must be 'sidecar' or 'cg'")
        if engine not in ("filterpy", "numba"):
            raise FlightIDError("reconstruction: engine must be 'filterpy' or 'numba'")
        if not 0 <= self.max_delay <= 2.0:
            raise FlightIDError("reconstruction: max_delay must be between 0 and 2 s")

    # -- preparation --
    def _segments(self, records) -> list[_Segment]:
        from .coefficients import angular_accelerations, transfer_to_cg

        segs = []
        for rec in records:
            rec.validate("reconstruct")
            if len(rec) < MIN_RECONSTRUCTION_SAMPLES:
                raise FlightIDError(f"{rec.name}: too few samples ({len(rec)}) for a flight-path reconstruction; "
                                    f"at least {MIN_RECONSTRUCTION_SAMPLES} are needed")
            if segs and abs(rec.dt - segs[0].record.dt) > 1e-3 * segs[0].record.dt:
                raise FlightIDError(f"{rec.name}: sample interval {rec.dt:g} s differs from "
                                    f"{segs[0].record.name}'s {segs[0].record.dt:g} s; resample first")
            for ch in ("V", "alpha", "beta", "p", "q", "r", "phi", "theta", "ax", "ay", "az"):
                _check_channel(rec, ch)
            omega = np.column_stack([rec["p"], rec["q"], rec["r"]])
            omega_dot = np.column_stack(angular_accelerations(rec))
            if self.sensor_positions == "cg":
                pa, pf = np.zeros(3), np.zeros(3)
            else:
                pa, pf = rec.sensor_position("accel_position"), rec.sensor_position("flow_position")
            a_cg = transfer_to_cg(np.column_stack([rec["ax"], rec["ay"], rec["az"]]), omega, omega_dot, pa)
            g, g_source = self._gravity(rec)
            inputs = np.column_stack([a_cg, omega, np.full(len(rec), g)])
            obs = np.full((len(rec), NZ), np.nan)
            for i, ch in enumerate(OBSERVATIONS):
                if rec.has(ch) and (ch not in ("psi", "h") or np.ptp(rec[ch]) > 0):
                    obs[:, i] = np.unwrap(rec[ch]) if ch == "psi" else rec[ch]
            segs.append(_Segment(rec, rec.t, inputs, obs, omega_dot, pa, pf, g, g_source))
        return segs

    def _gravity(self, rec: FlightRecord) -> tuple[float, str]:
        """The acceleration of gravity for ``rec`` and where it came from."""
        if not isinstance(self.gravity, str):
            return float(self.gravity), "given"
        if self.gravity == "standard":
            return G0, "standard gravity"
        lat = record_latitude(rec)
        if lat is None:
            return G0, "standard gravity (the sidecar gives no condition.latitude_deg)"
        h = float(np.nanmean(rec["h"])) if rec.has("h") else 0.0
        return normal_gravity(lat, h), f"WGS84 normal gravity at latitude {lat:.4f} deg, h {h:.0f} m"

    def _noise(self, segs) -> tuple[np.ndarray, np.ndarray]:
        """Input and observation noise std (given, or estimated with a floor)."""
        def level(ch, arrays):
            if ch in self.noise:
                return float(self.noise[ch])
            vals = [noise_level(a[np.isfinite(a)]) for a in arrays if np.sum(np.isfinite(a)) > 10]
            return max(float(np.median(vals)) if vals else 0.0, NOISE_FLOOR[ch])

        if self.output_error:
            sig_in = np.array([OUTPUT_ERROR_NOISE[ch] for ch in INPUTS])
        else:
            sig_in = np.array([level(ch, [s.inputs[:, i] for s in segs]) for i, ch in enumerate(INPUTS)])
        sig_z = np.array([level(ch, [s.obs[:, i] for s in segs]) for i, ch in enumerate(OBSERVATIONS)])
        return sig_in, sig_z

    def _stack(self, segs, delays, params, tail=0):
        """Concatenated inputs, delay-shifted observations, flow positions, segment starts and
        the initial kinematic states (from the first measurements, current parameter values).
        ``tail`` samples at each record's end are left unobserved (so that the costs of all
        candidate delays in a search sum over the same samples)."""
        U = np.concatenate([s.inputs for s in segs])
        Zs, X0 = [], []
        for s in segs:
            z = s.obs.copy()
            for i, ch in enumerate(OBSERVATIONS):
                if delays.get(ch, 0.0):
                    z[:, i] = shift(s.t, z[:, i], delays[ch])
            if tail:
                z[-tail:] = np.nan
            Zs.append(z)
            X0.append(self._initial_state(z, s.inputs[0], s.flow_position, params))
        Z = np.concatenate(Zs)
        RF = np.concatenate([np.broadcast_to(s.flow_position, (len(s.t), 3)) for s in segs])
        starts = np.zeros(len(U), dtype=np.bool_)
        starts[np.cumsum([0] + [len(s.t) for s in segs[:-1]])] = True
        return U, Z, np.ascontiguousarray(RF), starts, np.array(X0)

    @staticmethod
    def _initial_state(z, uin, rf, params):
        first = [z[np.isfinite(z[:, i]), i][0] if np.any(np.isfinite(z[:, i])) else 0.0 for i in range(NZ)]
        V, am, bm, phi, theta, psi, h = first
        alpha = (am - params[6]) / params[7]
        beta = (bm - params[8]) / params[9]
        vel = np.array([V * math.cos(alpha) * math.cos(beta), V * math.sin(beta), V * math.sin(alpha) * math.cos(beta)])
        omega = uin[3:6] - params[3:6]
        vel -= np.cross(omega, rf)  # air velocity at the boom -> at the CG
        return np.array([*vel, phi, theta, psi, h])

    def _priors(self):
        P0 = np.diag(np.array([1.0, 1.0, 1.0, 0.01, 0.01, 0.01, 5.0]) ** 2)
        std = []
        for kind, ch in PARAMETERS:
            if kind == "bias":
                std.append(PARAMETER_PRIOR[ch] if ch in self.biases else 0.0)
            else:
                free = ch in self.scales and f"scale_{ch}" not in self._held
                std.append(PARAMETER_PRIOR[ch + "_scale"] if free else 0.0)
        return P0, np.diag(np.array(std) ** 2)

    def _unexcited_scales(self, segs, sig_z) -> dict:
        """The flow-angle scale factors the data cannot determine because the channel hardly
        moves: its variation over all the records (noise removed) is less than
        ``MIN_SCALE_EXCITATION`` times its noise. A scale factor then only trades against the
        bias (scale * x + bias with x nearly constant) and fits the noise: the filter's
        linearised parameter update regresses the measurement on a state estimate whose error is
        as large as the signal, which drags the scale towards 0 (an errors-in-variables bias)
        far outside its reported std."""
        held = {}
        for ch in self.scales:
            i = OBSERVATIONS.index(ch)
            x = np.concatenate([s.obs[:, i] for s in segs])
            x = x[np.isfinite(x)]
            noise = float(sig_z[i])
            signal = math.sqrt(max(float(np.var(x)) - noise ** 2, 0.0))
            if signal < MIN_SCALE_EXCITATION * noise:
                held[f"scale_{ch}"] = (f"scale of {ch} not identifiable: held at 1 ({ch} hardly moves: its variation "
                                       f"{signal:.2g} rad is {signal / noise:.2g} times its noise {noise:.2g} rad, "
                                       f"less than {MIN_SCALE_EXCITATION:g}); the {ch} bias is then the offset at "
                                       f"the records' mean {ch}")
        return held

    def _hold_imprecise(self, cov) -> bool:
        """Hold at 1 the free scale factors whose estimated std (``cov``: covariance of the ten
        parameters) exceeds ``MAX_SCALE_STD``: too uncertain to correct anything, and a sign
        that the estimate is fitting noise. True when it held one."""
        _, P0par = self._priors()
        added = False
        for i, (kind, ch) in enumerate(PARAMETERS):
            if kind != "scale" or P0par[i, i] == 0:
                continue
            sd = math.sqrt(max(float(cov[i, i]), 0.0))
            if sd > MAX_SCALE_STD:
                self._held[f"scale_{ch}"] = (f"scale of {ch} not identifiable: held at 1 (its std would be {sd:.2g}, "
                                             f"more than {MAX_SCALE_STD:g}); the {ch} bias is then the offset at the "
                                             f"records' mean {ch}")
                added = True
        return added

    def _fixed_held(self, params: np.ndarray) -> np.ndarray:
        """``params`` with the held scale factors set to 1."""
        out = params.copy()
        for i, (kind, ch) in enumerate(PARAMETERS):
            if f"{kind}_{ch}" in self._held:
                out[i] = 1.0
        return out

    @staticmethod
    def _augmented_cov(res) -> np.ndarray:
        return res["Ps"][0, NK:, NK:].copy()

    def _maximum_likelihood(self, segs, delays, params, sig_in, sig_z):
        """Maximum-likelihood values of the free parameters (the filter-error method): the filter
        runs with the parameters fixed, and a Levenberg-Marquardt search minimises the sum of the
        squared whitened innovations, with their sensitivities by forward differences. The
        covariance is the inverse of the information matrix J'J (Cramer-Rao bound).

        Why not the augmented-state estimate: a parameter carried as a filter state is updated by
        a linearised regression on state estimates; where the data determine it weakly (the
        sideslip bias, known only through the attitude changes) that estimate lands many of its
        own stds away from the likelihood's maximum."""
        _, P0par = self._priors()
        free = np.where(np.diag(P0par) > 0)[0]
        full = np.zeros((NP, NP))
        if len(free) == 0:
            return params, full, {"ml_iterations": 0}
        step = 1e-3 * np.sqrt(np.diag(P0par)[free])  # first differences; then 0.1 std

        def evaluate(theta):
            pp = params.copy()
            pp[free] = theta
            r = self._run(segs, delays, pp, sig_in, sig_z, augmented=False)
            e = r["wnu"][mask]
            cost = float(r["cost"])
            return e, cost, cost - float(e @ e)  # whitened innovations, cost, sum of ln det S

        mask = np.isfinite(self._run(segs, delays, params, sig_in, sig_z, augmented=False)["wnu"])
        theta = params[free].copy()
        e0, c0, ld0 = evaluate(theta)
        lam, it, converged = 1e-3, 0, False
        cov = np.zeros((len(free), len(free)))
        for it in range(1, self.max_ml_iterations + 1):
            # Sensitivities by forward differences. The gradient of cost/2 is J'e (exact for the
            # squares) plus half the gradient of ln det S (the scale factors change S through H).
            J = np.empty((e0.size, len(free)))
            dld = np.empty(len(free))
            for j in range(len(free)):
                th = theta.copy()
                th[j] += step[j]
                ej, _, ldj = evaluate(th)
                J[:, j] = (ej - e0) / step[j]
                dld[j] = (ldj - ld0) / step[j]
            M = J.T @ J
            g = J.T @ e0 + 0.5 * dld
            try:
                cov = np.linalg.inv(M)
            except np.linalg.LinAlgError:
                cov = np.linalg.pinv(M)
            sd = np.sqrt(np.maximum(np.diag(cov), 1e-300))
            step = np.clip(0.1 * sd, 1e-6 * step, step)  # differences small against the std
            while True:
                d = -np.linalg.solve(M + lam * np.diag(np.diag(M)), g)
                e1, c1, ld1 = evaluate(theta + d)
                if np.isfinite(c1) and c1 <= c0:
                    theta, e0, c0, ld0 = theta + d, e1, c1, ld1
                    lam = max(lam / 10.0, 1e-7)
                    break
                lam *= 10.0
                if lam > 1e4:  # no step lowers the cost: at the minimum to rounding
                    d = np.zeros_like(d)
                    break
            if np.all(np.abs(d) < 0.01 * sd):
                converged = True
                break
        out = params.copy()
        out[free] = theta
        full[np.ix_(free, free)] = cov
        return out, full, {"ml_iterations": it, "ml_converged": converged, "ml_cost": c0}

    def _state_var(self):
        """Variances (per second) of the additive kinematic-state noise: the defaults (or the
        ``state_noise`` given), times the multipliers the likelihood chose for each group."""
        default = dict(STATE_NOISE)
        default.update({k: float(v) for k, v in self.state_noise.items()})
        unknown = set(default) - set(STATES)
        if unknown:
            raise FlightIDError(f"reconstruction: state_noise for unknown state(s) {', '.join(sorted(unknown))}")
        if self.output_error:
            default = {k: OUTPUT_ERROR_NOISE[k] for k in STATES}
        std = np.array([default[s] * self._state_scale.get(STATE_GROUP[s], 1.0) for s in STATES])
        return std ** 2

    def _state_noise_scan(self, segs, delays, params, sig_in, sig_z) -> dict:
        """Maximum-likelihood level of the kinematic-state noise, by group (height; velocities;
        attitude angles): a grid of multipliers of the default levels, one group after
        the other, with the parameters fixed. The noise stands for what the kinematics miss
        (turbulence, unmodelled sensor dynamics); more of it than the data show makes every
        std too large, less makes them too small."""
        curves = {}
        for group in ("height", "velocity", "attitude"):
            if any(STATE_GROUP[st] == group for st in self.state_noise):
                continue  # the user's level is kept
            costs = []
            for m in STATE_NOISE_GRID:
                self._state_scale[group] = float(m)
                costs.append(float(self._run(segs, delays, params, sig_in, sig_z, augmented=False)["cost"]))
            j = int(np.argmin(costs))
            self._state_scale[group] = float(STATE_NOISE_GRID[j])
            curves[group] = {"multiplier": STATE_NOISE_GRID.tolist(), "cost": [c - costs[j] for c in costs],
                             "chosen": float(STATE_NOISE_GRID[j])}
        return curves

    def _run(self, segs, delays, params, sig_in, sig_z, engine="numba", smooth=False, tail=0, augmented=True):
        """One filter pass (and the smoother with ``smooth``); with ``augmented`` the free
        parameters are filter states (prior as in :meth:`_priors`), else all are fixed."""
        U, Z, RF, starts, X0 = self._stack(segs, delays, params, tail)
        P0, P0par = self._priors()
        if not augmented:
            P0par = np.zeros_like(P0par)
        dt = segs[0].record.dt
        args = (U, Z, RF, starts, X0, P0, params, P0par, dt, sig_in ** 2, self._state_var(), sig_z ** 2)
        out = (_ekf if engine == "numba" else _ekf_filterpy)(*args)
        res = dict(zip(("xf", "Pf", "xp", "Pp", "Fs", "nu", "Sd", "wnu", "nis", "dof", "cost"), out))
        if not np.isfinite(res["cost"]) or not np.all(np.isfinite(res["xf"])):
            raise FlightIDError("flight-path reconstruction diverged (non-finite states): check the units and "
                                "signs of the channels and the sensor positions")
        if smooth:
            active = np.concatenate([np.arange(NK), NK + np.where(np.diag(P0par) > 0)[0]]).astype(np.int64)
            res["xs"], res["Ps"] = _rts(res["xf"], res["Pf"], res["xp"], res["Pp"], res["Fs"], active)
        res.update(U=U, Z=Z, RF=RF, starts=starts)
        return res

    def _residual_noise(self, res, sig_z):
        """Observation noise re-estimated from the smoothed residuals (with the floor)."""
        xs, U, RF, Z = res["xs"], res["U"], res["RF"], res["Z"]
        zh = np.array([_observe(xs[k], U[k], RF[k]) for k in range(len(xs))])
        e = Z - zh
        e[:, PSI] = (e[:, PSI] + np.pi) % (2 * np.pi) - np.pi
        new = sig_z.copy()
        for i, ch in enumerate(OBSERVATIONS):
            if ch in self.noise:
                continue
            ok = np.isfinite(e[:, i])
            if ok.sum() > 10:
                new[i] = max(float(np.sqrt(np.mean(e[ok, i] ** 2))), NOISE_FLOOR[ch])
        return new

    # -- delay search --
    def _delay_search(self, segs, params, sig_in, sig_z, dt, warnings):
        """Coordinate search: each channel's delay over the whole grid with the others held,
        then a second sweep over +-2 samples around each result. The minimum is refined by a
        parabola through its neighbours; a delay is adopted only where it lowers the cost by
        more than ``delay_threshold`` below zero delay (a likelihood-ratio test)."""
        delays = {ch: 0.0 for ch in OBSERVATIONS}
        curves = {}
        n_grid = int(round(self.max_delay / dt)) + 1
        grid = np.arange(n_grid) * dt
        chans = [c for c in self.delay_channels
                 if np.any(np.isfinite(np.concatenate([s.obs[:, OBSERVATIONS.index(c)] for s in segs])))]
        for sweep in range(2):
            for ch in chans:
                if sweep == 0:
                    idx = np.arange(n_grid)
                else:
                    j0 = int(round(delays[ch] / dt))
                    idx = np.unique(np.r_[0, np.arange(max(j0 - 2, 0), min(j0 + 3, n_grid))])
                costs = np.array([self._run(segs, dict(delays, **{ch: float(grid[j])}), params, sig_in, sig_z,
                                            tail=n_grid)["cost"] for j in idx])
                j = int(np.argmin(costs))
                best, std = float(grid[idx[j]]), float("nan")
                if 0 < j < len(idx) - 1 and idx[j + 1] - idx[j - 1] == 2:
                    c0, c1, c2 = costs[j - 1], costs[j], costs[j + 1]
                    curv = (c0 - 2 * c1 + c2) / dt ** 2
                    if curv > 0:
                        best = float(grid[idx[j]] + 0.5 * dt * (c0 - c2) / (c0 - 2 * c1 + c2))
                        std = math.sqrt(2.0 / curv)  # cost = -2 ln L + const
                gain = float(costs[0] - costs[j])  # idx[0] is always delay 0
                if gain < self.delay_threshold:
                    best, std = 0.0, float("nan")
                elif sweep == 1 and idx[j] == n_grid - 1:
                    warnings.append(f"delay of {ch} at the end of the search range ({self.max_delay:g} s): "
                                    "raise max_delay or check the channel")
                delays[ch] = best
                if sweep == 0:
                    curves[ch] = {"delay": grid.tolist(), "cost": (costs - costs.min()).tolist()}
                curves[ch].update(std=std, gain=gain, adopted=bool(gain >= self.delay_threshold))
        return {ch: delays[ch] for ch in chans}, curves

    # -- public --
    def fit(self, records: FlightRecord | list[FlightRecord]) -> ReconstructionResult:
        t_start = time.perf_counter()
        self._held, self._state_scale = {}, {}
        recs = list(records) if isinstance(records, (list, tuple)) else [records]
        if not recs:
            raise FlightIDError("reconstruction: no records given")
        segs = self._segments(recs)
        dt = segs[0].record.dt
        warnings: list[str] = []
        sig_in, sig_z = self._noise(segs)
        params = np.array([0.0] * 6 + [0.0, 1.0, 0.0, 1.0])
        timing = {}
        self._held = self._unexcited_scales(segs, sig_z)

        # First pass: the parameters as augmented states of the filter, for start values and the
        # noise levels, without delays.
        res = self._run(segs, {}, params, sig_in, sig_z, smooth=True)
        if self.method == "ekf" and self._hold_imprecise(self._augmented_cov(res)):
            res = self._run(segs, {}, params, sig_in, sig_z, smooth=True)
        params = self._fixed_held(res["xs"][0, NK:].copy())
        sig_z = self._residual_noise(res, sig_z)
        delays, curves = {}, {}
        if self.estimate_delays and self.max_delay > 0:
            t0 = time.perf_counter()
            delays, curves = self._delay_search(segs, params, sig_in, sig_z, dt, warnings)
            timing["delay_search_s"] = time.perf_counter() - t0
        state_curves = {}
        ml_info: dict = {}
        t0 = time.perf_counter()
        for it in range(self.iterations):
            last = it == self.iterations - 1
            if self.method == "ml":
                params, cov, ml_info = self._maximum_likelihood(segs, delays, params, sig_in, sig_z)
                if self._hold_imprecise(cov):  # a scale the data do not determine: hold, again
                    params = self._fixed_held(params)
                    params, cov, ml_info = self._maximum_likelihood(segs, delays, params, sig_in, sig_z)
                if it == 0 and self.estimate_state_noise:
                    # The state-noise level, once the parameters are near their maximum-likelihood
                    # values (with the first pass's, the noise would have to cover their errors).
                    t1 = time.perf_counter()
                    state_curves = self._state_noise_scan(segs, delays, params, sig_in, sig_z)
                    timing["state_noise_s"] = time.perf_counter() - t1
                    if last:
                        params, cov, ml_info = self._maximum_likelihood(segs, delays, params, sig_in, sig_z)
                if not last:
                    res = self._run(segs, delays, params, sig_in, sig_z, smooth=True, augmented=False)
            else:
                res = self._run(segs, delays, params, sig_in, sig_z, engine=self.engine if last else "numba",
                                smooth=True)
                params, cov = res["xs"][0, NK:].copy(), self._augmented_cov(res)
            if not last:
                sig_z = self._residual_noise(res, sig_z)
        timing["estimation_s"] = time.perf_counter() - t0
        if self.method == "ml":  # the final pass: states for the corrected records, innovations
            t0 = time.perf_counter()
            res = self._run(segs, delays, params, sig_in, sig_z, engine=self.engine, smooth=True, augmented=False)
            timing["final_pass_s"] = time.perf_counter() - t0
        innovation = self._innovation_stats(res, warnings)
        est = params
        _, P0par = self._priors()
        bias, scale, std, ident = {}, {}, {"bias": {}, "scale": {}, "delay": {}}, {}
        held = dict(self._held)
        for i, (kind, ch) in enumerate(PARAMETERS):
            if f"{kind}_{ch}" in held:
                scale[ch] = 1.0
                std[kind][ch] = None
                ident[f"{kind}_{ch}"] = False
                warnings.append(held[f"{kind}_{ch}"])
                continue
            if P0par[i, i] == 0:
                continue
            sd = float(math.sqrt(max(cov[i, i], 0.0)))
            (bias if kind == "bias" else scale)[ch] = float(est[i])
            std[kind][ch] = sd
            ident[f"{kind}_{ch}"] = bool(sd < 0.3 * math.sqrt(P0par[i, i]))
            if not ident[f"{kind}_{ch}"]:
                warnings.append(f"{kind} of {ch} is poorly determined by these data (std {sd:.3g}, "
                                f"prior {math.sqrt(P0par[i, i]):.3g}); its value is not an estimate")
        for ch, c in curves.items():
            std["delay"][ch] = c["std"]
        result = ReconstructionResult(
            records=[], bias=bias, scale=scale, delay={ch: float(d) for ch, d in delays.items()}, std=std,
            innovation=innovation, delay_cost=curves, identifiable=ident, warnings=warnings, held=held,
            gravity={sg.record.name: {"g": sg.gravity, "source": sg.gravity_source} for sg in segs},
            noise={"inputs": dict(zip(INPUTS, sig_in.tolist())), "observations": dict(zip(OBSERVATIONS, sig_z.tolist())),
                   "states": dict(zip(STATES, np.sqrt(self._state_var()).tolist())), "state_noise_search": state_curves},
            estimation={"method": self.method, **ml_info})
        result.records = self._corrected(segs, res, result)
        timing["total_s"] = time.perf_counter() - t_start
        result.timing_s = timing
        for r in result.records:
            r.meta["reconstruction"]["timing_s"] = timing
        return result

    # -- diagnostics --
    def _innovation_stats(self, res, warnings) -> dict:
        nu, Sd, nis, dof = res["nu"], res["Sd"], res["nis"], res["dof"]
        total_dof = float(dof.sum())
        if total_dof == 0:
            raise FlightIDError("reconstruction: no observations")
        from scipy.stats import chi2  # imported here: scipy.stats is slow to import

        ratio = float(nis.sum() / total_dof)
        lo, hi = chi2.ppf([0.005, 0.995], total_dof) / total_dof
        chans = {}
        for i, ch in enumerate(OBSERVATIONS):
            ok = np.isfinite(nu[:, i])
            if ok.sum() < 3:
                continue
            e = nu[ok, i]
            z = e / np.sqrt(Sd[ok, i])
            zc = z - z.mean()
            chans[ch] = {"rms": float(np.sqrt(np.mean(e ** 2))), "mean": float(e.mean()),
                         "normalised_ms": float(np.mean(z ** 2)),
                         "lag1": float(zc[1:] @ zc[:-1] / (zc @ zc)) if zc @ zc > 0 else 0.0}
        # Statistically inconsistent *and* practically off by more than 25 %: say so.
        consistent = bool(lo <= ratio <= hi) or abs(ratio - 1.0) <= 0.25
        if ratio > 25.0:
            raise FlightIDError(f"flight-path reconstruction failed: innovations are {ratio:.0f} times their "
                                "predicted variance (diverged filter); check units, signs, sensor positions "
                                "and broken channels")
        if not consistent:
            worst = max(chans, key=lambda c: abs(math.log(max(chans[c]["normalised_ms"], 1e-12))))
            warnings.append(f"innovations inconsistent with their covariance: normalised innovation squared is "
                            f"{ratio:.2f} times its expected value (99 % band {lo:.3f}-{hi:.3f}); worst channel "
                            f"{worst} ({chans[worst]['normalised_ms']:.2f}); the stds are not trustworthy")
        return {"nis_ratio": ratio, "nis_band": [float(lo), float(hi)], "dof": total_dof, "consistent": consistent,
                "cost": float(res["cost"]), "channels": chans}

    # -- corrected records --
    def _corrected(self, segs, res, result) -> list[FlightRecord]:
        from .coefficients import transfer_to_cg

        out = []
        b, k = result.bias, result.scale
        dt = segs[0].record.dt
        max_d = max([d for d in result.delay.values()] + [0.0])
        trim = int(math.ceil(max_d / dt - 1e-6)) if max_d > 0 else 0
        offset = 0
        for s in segs:
            rec = s.record
            n = len(rec)
            keep = n - trim
            if keep < MIN_RECONSTRUCTION_SAMPLES:
                raise FlightIDError(f"{rec.name}: too short once the delays are shifted out")
            t = s.t
            ch = {}
            for name in rec.data.columns:
                ch[name] = rec[name]
            for name, d in result.delay.items():
                if rec.has(name) and d:
                    ch[name] = shift(t, rec[name], d)
            for name in ("p", "q", "r"):
                ch[name] = ch[name] - b.get(name, 0.0)
            omega = np.column_stack([ch["p"], ch["q"], ch["r"]])
            a = np.column_stack([ch["ax"] - b.get("ax", 0.0), ch["ay"] - b.get("ay", 0.0), ch["az"] - b.get("az", 0.0)])
            a = transfer_to_cg(a, omega, s.omega_dot, s.accel_position)
            ch["ax"], ch["ay"], ch["az"] = a[:, 0], a[:, 1], a[:, 2]
            alpha_f = (ch["alpha"] - b.get("alpha", 0.0)) / k.get("alpha", 1.0)
            beta_f = (ch["beta"] - b.get("beta", 0.0)) / k.get("beta", 1.0)
            V, alpha, beta = flow_at(ch["V"], alpha_f, beta_f, omega, -np.asarray(s.flow_position))
            ch["V"], ch["alpha"], ch["beta"] = V, alpha, beta
            xs = res["xs"][offset:offset + n]
            offset += n
            u, v, w = xs[:, 0], xs[:, 1], xs[:, 2]
            Vs = np.sqrt(u * u + v * v + w * w)
            smoothed = {"u_s": u, "v_s": v, "w_s": w, "V_s": Vs, "alpha_s": np.arctan2(w, u),
                        "beta_s": np.arcsin(v / Vs), "phi_s": xs[:, 3], "theta_s": xs[:, 4], "psi_s": xs[:, 5],
                        "h_s": xs[:, 6]}
            ch.update(smoothed)
            data = rec.data.iloc[:keep].copy().reset_index(drop=True)
            for name, arr in ch.items():
                data[name] = np.asarray(arr)[:keep]
            meta = copy.deepcopy(rec.meta)
            original = {"accel_position": s.accel_position.tolist(), "flow_position": s.flow_position.tolist()}
            sensors = dict(meta.get("sensors") or {})
            sensors["accel_position"] = [0.0, 0.0, 0.0]
            sensors["flow_position"] = [0.0, 0.0, 0.0]
            meta["sensors"] = sensors
            meta["reconstruction"] = {
                "bias": dict(result.bias), "scale": dict(result.scale), "delay": dict(result.delay),
                "std": {kk: dict(vv) for kk, vv in result.std.items()},
                "innovations": result.innovation, "identifiable": dict(result.identifiable),
                "held": dict(result.held), "gravity": dict(result.gravity), "estimation": dict(result.estimation),
                "original_sensors": original, "sensor_positions_used": self.sensor_positions,
                "records": [sg.record.name for sg in segs], "trimmed_samples": trim,
                "smoothed_channels": list(SMOOTHED_CHANNELS), "noise": result.noise,
                "delay_cost": result.delay_cost, "warnings": list(result.warnings),
                "method": ("sensor errors by maximum likelihood (filter-error method: EKF + RTS smoother, "
                           "Levenberg-Marquardt on the innovations, Cramer-Rao stds)" if self.method == "ml" else
                           "EKF (augmented biases/scales) + RTS smoother") + "; delays by innovation-cost search",
            }
            meta["source"] = str(meta.get("source", "")) + "; reconstructed (data-compatibility check)"
            out.append(FlightRecord(data, meta, rec.name))
        return out


def reconstruct_cli(args) -> None:
    """``flightid reconstruct IN.csv [IN2.csv ...] -o STEM``: reconstruct, write, summarise."""
    records = read_records(args.records)
    stems = [args.output] if len(records) == 1 else [f"{args.output}_{i + 1}" for i in range(len(records))]
    for s in stems:  # check every output before any work
        check_writable(record_paths(s), args.force)
    result = FlightPathReconstruction(estimate_delays=not getattr(args, "no_delays", False)).fit(records)
    print(result.summary())
    if result.delay_cost:
        print("")
        print("delay search (cost above its minimum, by delay):")
        for ch, c in result.delay_cost.items():
            pts = "  ".join(f"{d:.2f}:{v:.0f}" for d, v in zip(c["delay"], c["cost"]))
            print(f"  {ch:<6} {pts}")
    for w in result.warnings:
        print(f"warning: {w}")
    for rec, s in zip(result.records, stems):
        csv_path, _ = rec.write(s, force=args.force)
        print(f"wrote {csv_path} ({len(rec)} samples)")
    print(f"time {result.timing_s['total_s']:.2f} s")
