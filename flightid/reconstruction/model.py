"""The kinematic model of the flight-path reconstruction, written once and compiled (numba).

State vector x (length :data:`NX`): the kinematic states :data:`STATES` of the record, then the
sensor-error parameters :data:`SENSOR_PARAMETERS` (biases of the six inputs, bias and scale of alpha
and beta, misalignment angles of the accelerometer and rate-gyro triads). The measured
accelerations (transferred to the CG) and rates, less their biases and turned back from the
triads' axes (measured = R(angles) @ true + bias, :func:`flightid.sensors.misalignment_matrix`),
drive the kinematics (flat earth, body axes, no wind)::

    udot = r v - q w - g sin(theta) + ax        phidot   = p + (q sin(phi) + r cos(phi)) tan(theta)
    vdot = p w - r u + g cos(theta) sin(phi) + ay   thetadot = q cos(phi) - r sin(phi)
    wdot = q u - p v + g cos(theta) cos(phi) + az   psidot   = (q sin(phi) + r cos(phi)) / cos(theta)
    hdot = u sin(theta) - v sin(phi) cos(theta) - w cos(phi) cos(theta)

The accelerometer readings are transferred to the CG before the misalignment is turned back:
the lever-arm terms are small, so the error of that order is misalignment times lever-arm
acceleration, negligible. Observations: V, alpha, beta at the flow sensors (air velocity
(u, v, w) + omega x r_flow; each flow angle with a scale factor and a bias), phi, theta, psi, h.

Both filter engines (the compiled one of the searches, filterpy's of the final pass) call
:func:`transition` and :func:`observe_jacobian`, and the corrected records are computed with the
same convention (:func:`flightid.sensors.misaligned`): one model.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..sensors import misalignment_matrix
from .linalg import axpy

#: Kinematic states of each record.
STATES = ("u", "v", "w", "phi", "theta", "psi", "h")
#: Measured inputs that drive the kinematics.
INPUTS = ("ax", "ay", "az", "p", "q", "r")
#: Observed channels, in the order of the observation vector.
OBSERVATIONS = ("V", "alpha", "beta", "phi", "theta", "psi", "h")
#: Misalignment angles of a triad, in the order of the 3-2-1 sequence's arguments.
ANGLES = ("phi", "theta", "psi")
#: The sensor-error parameters: (kind, channel), after the seven kinematic states.
SENSOR_PARAMETERS = (tuple(("bias", c) for c in INPUTS) + (("bias", "alpha"), ("scale", "alpha"), ("bias", "beta"),
                                                   ("scale", "beta"))
              + tuple(("misalignment", f"{triad}_{a}") for triad in ("accel", "gyro") for a in ANGLES))
#: Their names in results: ``bias_ax``, ``scale_alpha``, ``misalignment_gyro_psi``, ...
SENSOR_PARAMETER_NAMES = tuple(f"{kind}_{ch}" for kind, ch in SENSOR_PARAMETERS)
#: Parameter values that mean "no error".
NEUTRAL = np.array([0.0 if kind != "scale" else 1.0 for kind, _ in SENSOR_PARAMETERS])
NK, NP = len(STATES), len(SENSOR_PARAMETERS)
NX = NK + NP
NZ = len(OBSERVATIONS)
I_BA, I_KA, I_BB, I_KB = NK + 6, NK + 7, NK + 8, NK + 9
I_MA, I_MG = NK + 10, NK + 13  # first accelerometer / rate-gyro misalignment angle
PSI = OBSERVATIONS.index("psi")


@njit(cache=True, inline="always")
def _unturned(x, uin, first, i_angle):
    """Three measured inputs from ``first`` less their biases, turned back from the triad's axes
    (R.T @ v with the angles at ``x[i_angle:i_angle + 3]``)."""
    v0 = uin[first] - x[NK + first]
    v1 = uin[first + 1] - x[NK + first + 1]
    v2 = uin[first + 2] - x[NK + first + 2]
    if x[i_angle] == 0.0 and x[i_angle + 1] == 0.0 and x[i_angle + 2] == 0.0:
        return v0, v1, v2
    R = misalignment_matrix(x[i_angle], x[i_angle + 1], x[i_angle + 2])
    return (R[0, 0] * v0 + R[1, 0] * v1 + R[2, 0] * v2, R[0, 1] * v0 + R[1, 1] * v1 + R[2, 1] * v2,
            R[0, 2] * v0 + R[1, 2] * v1 + R[2, 2] * v2)


@njit(cache=True, inline="always")
def body_rates(x, uin):
    """p, q, r in body axes: the measured rates in ``uin`` with the gyro biases and misalignment
    in ``x`` taken out."""
    return _unturned(x, uin, 3, I_MG)


@njit(cache=True)
def rhs(x, uin):
    """Time derivative of the state (kinematic part; the parameters are constant)."""
    ax, ay, az = _unturned(x, uin, 0, I_MA)
    p, q, r = body_rates(x, uin)
    u, v, ww, phi, th = x[0], x[1], x[2], x[3], x[4]
    sf, cf, st, ct = math.sin(phi), math.cos(phi), math.sin(th), math.cos(th)
    dx = np.zeros(NX)
    g = uin[6]
    dx[0] = r * v - q * ww - g * st + ax
    dx[1] = p * ww - r * u + g * ct * sf + ay
    dx[2] = q * u - p * v + g * ct * cf + az
    dx[3] = p + (q * sf + r * cf) * st / ct
    dx[4] = q * cf - r * sf
    dx[5] = (q * sf + r * cf) / ct
    dx[6] = u * st - v * sf * ct - ww * cf * ct
    return dx


@njit(cache=True)
def step(x, u0, u1, dt):
    """One RK4 step from x with the inputs linear between the samples u0 and u1."""
    um = np.empty(u0.shape[0])
    for i in range(u0.shape[0]):
        um[i] = 0.5 * (u0[i] + u1[i])
    k1 = rhs(x, u0)
    k2 = rhs(axpy(x, 0.5 * dt, k1), um)
    k3 = rhs(axpy(x, 0.5 * dt, k2), um)
    k4 = rhs(axpy(x, dt, k3), u1)
    out = np.empty(NX)
    for i in range(NX):
        out[i] = x[i] + (dt / 6.0) * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
    return out


@njit(cache=True)
def _jacobian_columns(act):
    """The state columns the transition's Jacobian needs: the kinematic states, the six input
    biases and the active misalignment angles."""
    cols = np.empty(NK + 6 + act.shape[0], dtype=np.int64)
    nc = 0
    for j in range(NK + 6):
        cols[nc] = j
        nc += 1
    for c in range(act.shape[0]):
        if act[c] >= I_MA:
            cols[nc] = act[c]
            nc += 1
    return cols[:nc]


@njit(cache=True)
def transition(x, u0, u1, dt, in_var, state_var, act):
    """Prediction (one RK4 step), its Jacobian F and the process noise Q for one step, both
    over the ``act`` states (the kinematic states first).

    F = I + A dt + (A dt)^2 / 2 with A the Jacobian of the kinematics (finite differences at
    the mid-step inputs; the flow-sensor parameters do not enter the dynamics). Input noise
    acts through the same columns as the input biases: Q = F_b diag(in_var) F_b^T (F_b: the
    columns of the six input biases, whether they are estimated or not), plus additive
    process noise of the kinematic states ``state_var * dt``."""
    x1 = step(x, u0, u1, dt)
    um = np.empty(u0.shape[0])
    for i in range(u0.shape[0]):
        um[i] = 0.5 * (u0[i] + u1[i])
    f0 = rhs(x, um)
    na = act.shape[0]
    cols = _jacobian_columns(act)
    nc = cols.shape[0]
    Adt = np.zeros((NK, nc))
    xp = x.copy()
    for c in range(nc):
        j = cols[c]
        h = 1e-6 * max(1.0, abs(x[j]))
        xp[j] = x[j] + h
        f1 = rhs(xp, um)
        xp[j] = x[j]
        for i in range(NK):
            Adt[i, c] = (f1[i] - f0[i]) * (dt / h)
    G = np.empty((NK, nc))  # the kinematic rows of F in the columns ``cols``
    for i in range(NK):
        for c in range(nc):
            s = 0.0
            for k in range(NK):
                s += Adt[i, k] * Adt[k, c]
            G[i, c] = 0.5 * s + Adt[i, c]
        G[i, i] += 1.0
    F = np.zeros((na, na))
    for i in range(NK, na):
        F[i, i] = 1.0
    for c in range(nc):
        j = cols[c]
        for a in range(na):
            if act[a] == j:
                for i in range(NK):
                    F[i, a] = G[i, c]
    Q = np.zeros((na, na))
    for a in range(NK):
        for b in range(NK):
            s = 0.0
            for m in range(6):
                s += G[a, NK + m] * in_var[m] * G[b, NK + m]
            Q[a, b] = s
        Q[a, a] += state_var[a] * dt
    return x1, F, Q


@njit(cache=True)
def observe(x, uin, rf):
    """V, alpha, beta at the flow sensors and phi, theta, psi, h, as the instruments read them."""
    p, q, r = body_rates(x, uin)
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
def observe_jacobian(x, uin, rf, act):
    """The observation and its Jacobian (NZ x len(act)) in the ``act`` states, by differences."""
    z0 = observe(x, uin, rf)
    H = np.zeros((NZ, act.shape[0]))
    xp = x.copy()
    for c in range(act.shape[0]):
        j = act[c]
        h = 1e-6 * max(1.0, abs(x[j]))
        xp[j] = x[j] + h
        z1 = observe(xp, uin, rf)
        xp[j] = x[j]
        for i in range(NZ):
            H[i, c] = (z1[i] - z0[i]) / h
    return z0, H


@njit(cache=True)
def wrap(a):
    """An angle difference in [-pi, pi)."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi
