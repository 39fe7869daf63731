"""Feed-forward networks that map regressors to one aerodynamic coefficient, and their training.

Two networks live here:

* :class:`PaperNetwork` — the Delta-method paper's network: one hidden layer of logistic
  neurons with a gain on the hidden and the output layer, weights drawn from a seed, trained by
  sequential (pattern) back-propagation with learning rate and momentum for the paper's 5000
  epochs (optionally stopping earlier when the epoch-to-epoch change of the mean square error
  falls below a tolerance; the paper does not publish its value, so the default is 0: all 5000).
  Inputs are scaled to [-1, 1] and the output to [0.4, 0.6] (:data:`OUTPUT_RANGE`). The paper
  tuned the input-output scaling but did not publish it; the output range decides how much of
  the output logistic's curvature the network has to undo (its slope o(1-o) falls 16 % from the
  middle to 0.3/0.7, 4 % to 0.4/0.6): the narrower range leaves the weak derivatives least
  distorted. The training loop is compiled with numba (:func:`train_sequential`).
* :class:`RefinedNetwork` — a linear path beside a tanh hidden layer,
  ``y = c + a.x + v.tanh(W x + b)``, on standardised inputs and output, with weight decay on
  the nonlinear part only and full-batch L-BFGS training (compiled, :func:`minimize_lbfgs`)
  with the exact gradient. The linear path carries what the data cannot tell apart from a straight line, so that between
  the few levels a multistep input visits the slope is not left to chance; the hidden layer
  takes up genuine curvature (local derivatives).

Both give predictions in physical units and the exact gradient of the output with respect
to the physical inputs.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
from numba import njit

from ..errors import FlightIDError


# ---------------------------------------------------------------------------------------------
# Paper mode: logistic network, sequential back-propagation (compiled)
# ---------------------------------------------------------------------------------------------
@njit(cache=True)
def _logistic(z):
    # Clipped so that exp never overflows; the clipped region has a derivative of ~1e-30 anyway.
    if z < -60.0:
        z = -60.0
    elif z > 60.0:
        z = 60.0
    return 1.0 / (1.0 + math.exp(-z))


@njit(cache=True, inline="always")
def _pattern_forward(X, i, W1, b1, W2, b2, gain, h):
    """Output of the network for pattern i of X; the hidden activations are left in h."""
    z = b2
    for j in range(W1.shape[0]):
        a = b1[j]
        for k in range(X.shape[1]):
            a += W1[j, k] * X[i, k]
        h[j] = _logistic(gain * a)
        z += W2[j] * h[j]
    return _logistic(gain * z)


@njit(cache=True)
def forward_logistic(X, W1, b1, W2, b2, gain):
    """Outputs (n,) of the logistic network for scaled inputs X (n, d)."""
    n = X.shape[0]
    out = np.empty(n)
    h = np.empty(W1.shape[0])
    for i in range(n):
        out[i] = _pattern_forward(X, i, W1, b1, W2, b2, gain, h)
    return out


@njit(cache=True)
def train_sequential(X, y, W1, b1, W2, b2, learning_rate, momentum, gain, max_iterations, tolerance):
    """Sequential (pattern) back-propagation with momentum, in place on W1, b1, W2 (b2 returned).

    Each pattern, in record order, updates every weight by
    ``dw = learning_rate * delta * activation + momentum * dw_previous``; the error is
    ``E = (y - o)^2 / 2`` per pattern. The epoch's mean square error is that of the patterns
    as they were presented (the usual pattern-mode error, no extra pass over the data);
    training stops when it changes by less than ``tolerance`` from one epoch to the next or
    after ``max_iterations`` epochs. Returns (b2, mse history of length epochs).
    """
    n, d = X.shape
    H = W1.shape[0]
    dW1 = np.zeros((H, d))
    db1 = np.zeros(H)
    dW2 = np.zeros(H)
    db2 = 0.0
    h = np.empty(H)
    dh = np.empty(H)
    history = np.empty(max_iterations)
    prev = np.inf
    epochs = 0
    for epoch in range(max_iterations):
        sse = 0.0
        for i in range(n):
            o = _pattern_forward(X, i, W1, b1, W2, b2, gain, h)
            err = y[i] - o
            sse += err * err
            # backward: local gradients with the weights before this pattern's update
            delta_o = err * gain * o * (1.0 - o)
            for j in range(H):
                dh[j] = delta_o * W2[j] * gain * h[j] * (1.0 - h[j])
            # updates
            for j in range(H):
                dW2[j] = learning_rate * delta_o * h[j] + momentum * dW2[j]
                W2[j] += dW2[j]
            db2 = learning_rate * delta_o + momentum * db2
            b2 += db2
            for j in range(H):
                for k in range(d):
                    dW1[j, k] = learning_rate * dh[j] * X[i, k] + momentum * dW1[j, k]
                    W1[j, k] += dW1[j, k]
                db1[j] = learning_rate * dh[j] + momentum * db1[j]
                b1[j] += db1[j]
        mse = sse / n
        history[epoch] = mse
        epochs = epoch + 1
        if abs(prev - mse) < tolerance:
            break
        prev = mse
    return b2, history[:epochs]


@njit(cache=True)
def gradient_logistic(X, W1, b1, W2, b2, gain):
    """d output / d scaled input (n, d) of the logistic network."""
    n, d = X.shape
    H = W1.shape[0]
    G = np.zeros((n, d))
    h = np.empty(H)
    for i in range(n):
        o = _pattern_forward(X, i, W1, b1, W2, b2, gain, h)
        go = gain * o * (1.0 - o)
        for j in range(H):
            gh = go * W2[j] * gain * h[j] * (1.0 - h[j])
            for k in range(d):
                G[i, k] += gh * W1[j, k]
    return G


def initial_weights(n_inputs: int, neurons: int, seed: int, spread: float = 0.5):
    """Weights and biases uniform in [-spread, spread] from ``numpy.random.default_rng(seed)``,
    drawn in the order W1, b1, W2, b2 (the reference implementation in the tests relies on it)."""
    rng = np.random.default_rng(seed)
    W1 = rng.uniform(-spread, spread, (neurons, n_inputs))
    b1 = rng.uniform(-spread, spread, neurons)
    W2 = rng.uniform(-spread, spread, neurons)
    b2 = float(rng.uniform(-spread, spread))
    return W1, b1, W2, b2


class MinMaxScaling:
    """Affine map of each column from its [min, max] to [lo, hi]; a constant column maps to the middle."""

    def __init__(self, data: np.ndarray, lo: float, hi: float):
        data = np.asarray(data, dtype=float)
        self.lo, self.hi = lo, hi
        self.min = data.min(axis=0)
        span = data.max(axis=0) - self.min
        self.constant = span <= 0
        self.span = np.where(self.constant, 1.0, span)
        self.offset = np.where(self.constant, 0.5, 0.0)  # constant columns land in the middle

    @property
    def factor(self) -> np.ndarray:
        """d scaled / d physical."""
        return (self.hi - self.lo) / self.span

    def forward(self, x):
        return self.lo + (self.hi - self.lo) * ((np.asarray(x, dtype=float) - self.min) / self.span + self.offset)

    def inverse(self, s):
        return ((np.asarray(s, dtype=float) - self.lo) / (self.hi - self.lo) - self.offset) * self.span + self.min


#: Range the paper network's target is scaled to (see the module docstring).
OUTPUT_RANGE = (0.4, 0.6)


class PaperNetwork:
    """The paper's network for one coefficient (see the module docstring).

    ``fit(X, y)`` takes physical inputs (n, d) and targets (n,); ``predict`` and
    ``gradient`` work in physical units. ``max_iterations`` caps the epochs. After fitting:
    ``mse_history`` (scaled units), ``iterations`` (epochs trained), ``mse`` (physical units),
    ``train_seconds``.
    """

    def __init__(self, neurons: int = 6, learning_rate: float = 0.3, momentum: float = 0.5,
                 gain: float = 0.85, max_iterations: int = 5000, tolerance: float = 0.0, seed: int = 0):
        if neurons < 1 or max_iterations < 1:
            raise FlightIDError("the network needs at least one hidden neuron and one iteration")
        if not (learning_rate > 0 and 0 <= momentum < 1 and gain > 0 and tolerance >= 0):
            raise FlightIDError("need learning rate > 0, 0 <= momentum < 1, gain > 0, tolerance >= 0")
        self.neurons, self.learning_rate, self.momentum = int(neurons), float(learning_rate), float(momentum)
        self.gain, self.max_iterations = float(gain), int(max_iterations)
        self.tolerance, self.seed = float(tolerance), int(seed)

    def fit(self, X: np.ndarray, y: np.ndarray) -> "PaperNetwork":
        X = np.ascontiguousarray(X, dtype=float)
        y = np.ascontiguousarray(y, dtype=float)
        self.x_scale = MinMaxScaling(X, -1.0, 1.0)
        self.y_scale = MinMaxScaling(y[:, None], *OUTPUT_RANGE)
        Xs = np.ascontiguousarray(self.x_scale.forward(X))
        ys = np.ascontiguousarray(self.y_scale.forward(y[:, None])[:, 0])
        self.W1, self.b1, self.W2, b2 = initial_weights(X.shape[1], self.neurons, self.seed)
        t0 = time.perf_counter()
        self.b2, self.mse_history = train_sequential(Xs, ys, self.W1, self.b1, self.W2, b2, self.learning_rate,
                                                     self.momentum, self.gain, self.max_iterations, self.tolerance)
        self.train_seconds = time.perf_counter() - t0
        self.iterations = len(self.mse_history)
        self.mse = float(np.mean((self.predict(X) - y) ** 2))
        return self

    def predict(self, X: np.ndarray) -> np.ndarray:
        Xs = np.ascontiguousarray(self.x_scale.forward(X))
        out = forward_logistic(Xs, self.W1, self.b1, self.W2, self.b2, self.gain)
        return self.y_scale.inverse(out[:, None])[:, 0]

    def gradient(self, X: np.ndarray) -> np.ndarray:
        """d prediction / d physical input, (n, d)."""
        Xs = np.ascontiguousarray(self.x_scale.forward(X))
        G = gradient_logistic(Xs, self.W1, self.b1, self.W2, self.b2, self.gain)
        dy_ds = self.y_scale.span[0] / (self.y_scale.hi - self.y_scale.lo)
        return G * self.x_scale.factor[None, :] * dy_ds


# ---------------------------------------------------------------------------------------------
# Refined mode: linear path + tanh layer, weight decay, full-batch L-BFGS
# ---------------------------------------------------------------------------------------------
@njit(cache=True)
def _refined_forward(theta, Xs, H, minus):
    """Outputs less ``minus``, u - minus (n), and the hidden activations T (n, H) of the refined
    network (layout W (H*d), b, v, a, c), standardised units. (The target is taken off first,
    as the plain loss always did: the same rounding, the same training path.)"""
    n, d = Xs.shape
    iW, ib, iv, ia = 0, H * d, H * d + H, H * d + 2 * H
    ic = ia + d
    u = np.empty(n)
    T = np.empty((n, H))
    for i in range(n):
        e = theta[ic] - minus[i]
        for k in range(d):
            e += theta[ia + k] * Xs[i, k]
        for j in range(H):
            z = theta[ib + j]
            for k in range(d):
                z += theta[iW + j * d + k] * Xs[i, k]
            T[i, j] = math.tanh(z)
            e += theta[iv + j] * T[i, j]
        u[i] = e
    return u, T


@njit(cache=True)
def _refined_backward(theta, Xs, T, du, H, decay):
    """Gradient of a loss with d loss / d u = ``du`` through the network, plus the weight decay
    on W and v; returns (decay penalty, gradient)."""
    n, d = Xs.shape
    iW, ib, iv, ia = 0, H * d, H * d + H, H * d + 2 * H
    ic = ia + d
    grad = np.zeros(theta.size)
    for i in range(n):
        ge = du[i]
        grad[ic] += ge
        for k in range(d):
            grad[ia + k] += ge * Xs[i, k]
        for j in range(H):
            grad[iv + j] += ge * T[i, j]
            gz = ge * theta[iv + j] * (1.0 - T[i, j] * T[i, j])
            grad[ib + j] += gz
            for k in range(d):
                grad[iW + j * d + k] += gz * Xs[i, k]
    penalty = 0.0
    for q in range(H * d):
        penalty += decay * theta[iW + q] * theta[iW + q]
        grad[iW + q] += 2.0 * decay * theta[iW + q]
    for j in range(H):
        penalty += decay * theta[iv + j] * theta[iv + j]
        grad[iv + j] += 2.0 * decay * theta[iv + j]
    return penalty, grad


@njit(cache=True)
def _rate_residuals(u, ys, w, rate):
    """The two residuals of :class:`RateIntegral` (standardised network output ``u``; the
    columns of ``rate``: g1, h0, h1, measured rate / its noise, step): the coefficient's
    equation error ``r1 = g1 (ys - u)`` (the measured angular acceleration's, in its noise),
    and the measured rate against the trapezoidal integral of the modelled acceleration
    ``h0 + h1 u`` (in the rate's noise) from each segment's weighted-best start, ``r2``. A
    step of 0 starts a segment."""
    n = u.size
    r1 = np.empty(n)
    r2 = np.empty(n)
    i = 0
    while i < n:
        j = i + 1
        while j < n and rate[j, 4] > 0.0:
            j += 1
        integral, acc_prev, wsum, start = 0.0, 0.0, 0.0, 0.0
        for k in range(i, j):
            acc = rate[k, 1] + rate[k, 2] * u[k]
            if k > i:
                integral += 0.5 * rate[k, 4] * (acc_prev + acc)
            acc_prev = acc
            r2[k] = rate[k, 3] - integral
            start += w[k] * r2[k]
            wsum += w[k]
        start = start / wsum if wsum > 0.0 else 0.0
        for k in range(i, j):
            r2[k] -= start
            r1[k] = rate[k, 0] * (ys[k] - u[k])
        i = j
    return r1, r2


@njit(cache=True)
def _refined_loss(theta, Xs, ys, w, H, decay, rate):
    """Loss and exact gradient of the refined network: ``sum_i w_i (u_i - ys_i)^2`` without a
    rate integral (``rate`` with no rows), ``sum_i w_i (r1_i^2 + r2_i^2)`` with one
    (:func:`_rate_residuals`; the segment starts are profiled out, so their gradient is 0),
    plus the weight decay.

    Compiled single-threaded loops: with matrices this small, multithreaded BLAS calls cost
    more in thread start-up than they compute."""
    n = Xs.shape[0]
    plain = rate.shape[0] == 0
    u, T = _refined_forward(theta, Xs, H, ys if plain else np.zeros(n))
    du = np.empty(n)
    loss = 0.0
    if plain:
        for i in range(n):
            e = u[i]
            loss += w[i] * e * e
            du[i] = 2.0 * w[i] * e
    else:
        r1, r2 = _rate_residuals(u, ys, w, rate)
        # adjoint of the trapezoidal integral: with R_k the sum over the segment's j >= k of
        # dL/d integral_j = -2 w_j r2_j, dL/d acc_k = step_(k+1)/2 R_(k+1) + step_k/2 R_k (the
        # two trapezoids that hold sample k)
        R_next = 0.0
        for k in range(n - 1, -1, -1):
            loss += w[k] * (r1[k] * r1[k] + r2[k] * r2[k])
            R_here = -2.0 * w[k] * r2[k] + (R_next if k + 1 < n and rate[k + 1, 4] > 0.0 else 0.0)
            d_acc = 0.0
            if k + 1 < n and rate[k + 1, 4] > 0.0:
                d_acc += 0.5 * rate[k + 1, 4] * R_next
            if rate[k, 4] > 0.0:
                d_acc += 0.5 * rate[k, 4] * R_here
            du[k] = -2.0 * w[k] * r1[k] * rate[k, 0] + d_acc * rate[k, 2]
            R_next = R_here
    penalty, grad = _refined_backward(theta, Xs, T, du, H, decay)
    return loss + penalty, grad


@njit(cache=True)
def _lbfgs_direction(g, S, Yd, rho, alpha, stored, newest, memory):
    """The search direction -H g by the two-loop recursion over the ``stored`` last pairs, and
    the pairs still stored (0 where it was no descent direction: steepest descent instead)."""
    q = g.copy()
    for k in range(stored):
        i = (newest - k) % memory
        alpha[i] = rho[i] * np.dot(S[i], q)
        q -= alpha[i] * Yd[i]
    if stored > 0:
        q *= np.dot(S[newest], Yd[newest]) / np.dot(Yd[newest], Yd[newest])
    else:
        q *= 1.0 / max(1.0, math.sqrt(np.dot(g, g)))
    for k in range(stored - 1, -1, -1):
        i = (newest - k) % memory
        b = rho[i] * np.dot(Yd[i], q)
        q += (alpha[i] - b) * S[i]
    d = -q
    if np.dot(g, d) >= 0.0:  # not a descent direction: restart from steepest descent
        return -g / max(1.0, math.sqrt(np.dot(g, g))), 0
    return d, stored


@njit(cache=True)
def _line_search(x, f, d, gd, Xs, ys, w, H, decay, rate):
    """Backtracking (Armijo) along ``d`` from step 1 with quadratic interpolation, at most 60
    trials: (new point, its loss and gradient, whether a step was accepted)."""
    step = 1.0
    for _ in range(60):
        xn = x + step * d
        fn, gn = _refined_loss(xn, Xs, ys, w, H, decay, rate)
        if fn <= f + 1e-4 * step * gd:
            return xn, fn, gn, True
        # minimiser of the quadratic through f, gd and fn, kept within [0.1, 0.5] of the step
        denom = 2.0 * (fn - f - step * gd)
        trial = -gd * step * step / denom if denom > 0 else 0.5 * step
        step = min(max(trial, 0.1 * step), 0.5 * step)
    return xn, fn, gn, False


@njit(cache=True)
def minimize_lbfgs(theta0, Xs, ys, w, H, decay, max_iterations, ftol, gtol, memory, rate):
    """Limited-memory BFGS on :func:`_refined_loss`, compiled, without BLAS.

    Two-loop recursion over the last ``memory`` steps (:func:`_lbfgs_direction`), backtracking
    (Armijo) line search with quadratic interpolation (:func:`_line_search`), a pair skipped
    where its curvature ``s.y`` is not positive. Stops when the largest gradient component is
    below ``gtol``, when the relative decrease of the loss is below ``ftol`` (scipy L-BFGS-B's
    tests), or after ``max_iterations``. (scipy's L-BFGS-B does the same work through BLAS
    calls on vectors this small, whose thread synchronisation costs more than the arithmetic.)
    Returns (theta, loss, iterations, converged).
    """
    P = theta0.size
    x = theta0.copy()
    f, g = _refined_loss(x, Xs, ys, w, H, decay, rate)
    S = np.zeros((memory, P))
    Yd = np.zeros((memory, P))
    rho = np.zeros(memory)
    alpha = np.zeros(memory)
    stored = np.int64(0)  # not the literals 0 and -1: numba would compile _lbfgs_direction for them too
    newest = np.int64(-1)
    converged = False
    it = 0
    while it < max_iterations:
        if np.max(np.abs(g)) <= gtol:
            converged = True
            break
        d, stored = _lbfgs_direction(g, S, Yd, rho, alpha, stored, newest, memory)
        xn, fn, gn, accepted = _line_search(x, f, d, np.dot(g, d), Xs, ys, w, H, decay, rate)
        it += 1
        if not accepted:
            converged = True  # no decrease possible along a descent direction: at the floor
            break
        s = xn - x
        yv = gn - g
        sy = np.dot(s, yv)
        if sy > 1e-12 * math.sqrt(np.dot(s, s) * np.dot(yv, yv)):
            newest = (newest + 1) % memory
            S[newest] = s
            Yd[newest] = yv
            rho[newest] = 1.0 / sy
            stored = min(stored + 1, memory)
        decrease = f - fn
        x, f, g = xn, fn, gn
        if decrease <= ftol * max(abs(f), abs(f + decrease), 1.0):
            converged = True
            break
    return x, f, it, converged


@dataclass
class RateIntegral:
    """What a measured angular rate says of a moment coefficient beside its own equation error.

    Where the coefficient is computed from a measured angular acceleration, ``C = slope *
    acceleration + offset`` sample by sample (``slope`` and ``offset`` from the inertia, the
    dynamic pressure and the other loads), the measured rate is the integral of that
    acceleration. The refined network's loss then adds to the acceleration's equation error
    (in the acceleration's noise) the measured rate against the trapezoidal integral of the
    modelled acceleration (in the rate's noise), each segment from its weighted-best start
    (:func:`_rate_residuals`): at low frequency the rate is the better measurement of the
    acceleration, and equation error on the acceleration alone leaves that information unused.
    ``step`` is each sample's time step from the one before, 0 where a segment (a record)
    starts. All arrays per sample, physical units.
    """

    slope: np.ndarray
    offset: np.ndarray
    rate: np.ndarray
    acceleration_noise: np.ndarray
    rate_noise: np.ndarray
    step: np.ndarray

    def columns(self, y_mean: float, y_std: float) -> np.ndarray:
        """The (n, 5) array :func:`_refined_loss` takes for a network standardised by
        ``y_mean``, ``y_std``."""
        a, s1, s2 = self.slope, self.acceleration_noise, self.rate_noise
        return np.ascontiguousarray(np.column_stack([y_std / (a * s1), (y_mean - self.offset) / (a * s2),
                                                     y_std / (a * s2), self.rate / s2, self.step]))

    def linear_start(self, Xs: np.ndarray, ys: np.ndarray, w: np.ndarray, columns: np.ndarray):
        """(c, a) of the weighted least-squares straight line ``u = c + a.x`` under the same
        two residuals, and its weighted residual sum of squares."""
        from scipy.integrate import cumulative_trapezoid  # deferred: scipy.integrate loads on use, the rate integral's only

        n = len(ys)
        g1, h0, h1, rate = columns[:, 0], columns[:, 1], columns[:, 2], columns[:, 3]
        base = np.column_stack([np.ones(n), Xs])
        starts = np.flatnonzero(self.step <= 0.0).tolist() + [n]
        integral_base, integral_h0 = np.zeros_like(base), np.zeros(n)
        segment = np.zeros((n, len(starts) - 1))
        for k, (i, j) in enumerate(zip(starts[:-1], starts[1:])):
            t = np.concatenate([[0.0], np.cumsum(self.step[i + 1:j])])
            integral_base[i:j] = cumulative_trapezoid(h1[i:j, None] * base[i:j], t, axis=0, initial=0)
            integral_h0[i:j] = cumulative_trapezoid(h0[i:j], t, initial=0)
            segment[i:j, k] = 1.0
        sw = np.sqrt(w)[:, None]
        A = np.vstack([np.column_stack([g1[:, None] * base, np.zeros_like(segment)]),
                       np.column_stack([integral_base, segment])]) * np.vstack([sw, sw])
        b = np.concatenate([g1 * ys, rate - integral_h0]) * np.concatenate([sw[:, 0], sw[:, 0]])
        solution = np.linalg.lstsq(A, b, rcond=None)[0]
        resid = b - A @ solution
        return solution[:base.shape[1]], float(resid @ resid)


class RefinedNetwork:
    """``y = c + a.x + v.tanh(W x + b)`` on standardised data (see the module docstring).

    The loss is ``sum_i w_i (y_i - t_i)^2 / sum_i w_i + lambda * (|W|^2 + |v|^2)`` in
    standardised units; sample weights ``w`` allow (block-)bootstrap ensembles. With
    ``relative_decay`` (default) ``lambda = decay * s2``, s2 the mean square residual of the
    weighted linear least-squares fit (standardised), else ``lambda = decay``. The linear path
    is started from the weighted least-squares solution, the hidden weights from the seed.
    """

    def __init__(self, neurons: int = 6, decay: float = 0.3, max_iterations: int = 3000,
                 tolerance: float = 1e-11, seed: int = 0, relative_decay: bool = True):
        if neurons < 0 or decay < 0 or max_iterations < 1:
            raise FlightIDError("refined network: need neurons >= 0, decay >= 0, max_iterations >= 1")
        self.neurons, self.decay, self.max_iterations = int(neurons), float(decay), int(max_iterations)
        self.tolerance, self.seed, self.relative_decay = float(tolerance), int(seed), bool(relative_decay)

    # parameter vector layout: W (H*d), b (H), v (H), a (d), c
    def _unpack(self, theta, d):
        H = self.neurons
        i = 0
        W = theta[i:i + H * d].reshape(H, d); i += H * d
        b = theta[i:i + H]; i += H
        v = theta[i:i + H]; i += H
        a = theta[i:i + d]; i += d
        return W, b, v, a, theta[i]

    def _loss(self, theta, Xs, ys, w, rate=None):
        return _refined_loss(theta, Xs, ys, w, self.neurons, self.decay_used,
                             np.zeros((0, 5)) if rate is None else rate)

    def fit(self, X: np.ndarray, y: np.ndarray, sample_weight: np.ndarray | None = None,
            rate: RateIntegral | None = None) -> "RefinedNetwork":
        """Train on inputs ``X`` (n, d) and coefficient ``y`` (n), optionally weighted per sample,
        optionally with the loss of a :class:`RateIntegral` instead of plain equation error."""
        X = np.asarray(X, dtype=float)
        y = np.asarray(y, dtype=float)
        n, d = X.shape
        w = np.ones(n) if sample_weight is None else np.asarray(sample_weight, dtype=float)
        w = w / w.sum()
        self.x_mean, self.x_std = X.mean(axis=0), X.std(axis=0)
        self.x_std = np.where(self.x_std > 0, self.x_std, 1.0)
        self.y_mean, self.y_std = float(y.mean()), float(y.std()) or 1.0
        Xs = np.ascontiguousarray((X - self.x_mean) / self.x_std)
        ys = np.ascontiguousarray((y - self.y_mean) / self.y_std)
        columns = np.zeros((0, 5)) if rate is None else rate.columns(self.y_mean, self.y_std)
        # Linear path from weighted least squares; hidden layer small and random from the seed.
        # Decay relative to what the straight line leaves unexplained: on clean data the hidden
        # layer is free to follow genuine curvature, on noisy data it is held to what the
        # noise cannot fake.
        lin, self.linear_residual = self._linear_start(Xs, ys, w, rate, columns)
        self.decay_used = self.decay * self.linear_residual if self.relative_decay else self.decay
        rng = np.random.default_rng(self.seed)
        H = self.neurons
        W0 = rng.normal(0.0, 1.0 / math.sqrt(d), (H, d))
        b0 = rng.normal(0.0, 0.5, H)
        v0 = rng.normal(0.0, 0.05, H)
        theta0 = np.concatenate([W0.ravel(), b0, v0, lin[1:], [lin[0]]])
        t0 = time.perf_counter()
        self.theta, loss, iterations, converged = minimize_lbfgs(
            theta0, Xs, ys, np.ascontiguousarray(w), H, self.decay_used, self.max_iterations, self.tolerance,
            1e-9, 10, columns)
        self.train_seconds = time.perf_counter() - t0
        self.iterations = int(iterations)
        self.converged = bool(converged)
        self.mse = float(np.mean((self.predict(X) - y) ** 2))
        return self

    @staticmethod
    def _linear_start(Xs, ys, w, rate, columns):
        if rate is not None:
            return rate.linear_start(Xs, ys, w, columns)
        A = np.column_stack([np.ones(len(ys)), Xs]) * np.sqrt(w)[:, None]
        lin = np.linalg.lstsq(A, ys * np.sqrt(w), rcond=None)[0]
        resid = ys * np.sqrt(w) - A @ lin
        return lin, float(resid @ resid)

    def predict(self, X: np.ndarray) -> np.ndarray:
        Xs = (np.asarray(X, dtype=float) - self.x_mean) / self.x_std
        W, b, v, a, c = self._unpack(self.theta, Xs.shape[1])
        return self.y_mean + self.y_std * (c + Xs @ a + np.tanh(Xs @ W.T + b) @ v)

    def gradient(self, X: np.ndarray) -> np.ndarray:
        """d prediction / d physical input, (n, d)."""
        Xs = (np.asarray(X, dtype=float) - self.x_mean) / self.x_std
        W, b, v, a, c = self._unpack(self.theta, Xs.shape[1])
        T = np.tanh(Xs @ W.T + b)
        G = a[None, :] + ((1.0 - T * T) * v[None, :]) @ W
        return G * (self.y_std / self.x_std)[None, :]
