"""The Delta-method networks: compiled sequential back-propagation against a plain numpy
reference, and the refined network's exact gradients against finite differences."""

from __future__ import annotations

import numpy as np
import pytest

from flightid.errors import FlightIDError
from flightid.estimators.network import (PaperNetwork, RefinedNetwork, forward_logistic, gradient_logistic,
                                         initial_weights, train_sequential)


def reference_sequential_backprop(X, y, W1, b1, W2, b2, learning_rate, momentum, gain, epochs):
    """Textbook pattern-by-pattern back-propagation with momentum, written independently in
    numpy: logistic hidden and output neurons with gain, E = (y - o)^2 / 2 per pattern."""
    W1, b1, W2 = W1.copy(), b1.copy(), W2.copy()
    vW1, vb1, vW2, vb2 = np.zeros_like(W1), np.zeros_like(b1), np.zeros_like(W2), 0.0

    def sig(z):
        return 1.0 / (1.0 + np.exp(-z))

    for _ in range(epochs):
        for x, t in zip(X, y):
            h = sig(gain * (W1 @ x + b1))
            o = sig(gain * (W2 @ h + b2))
            # gradients of E with respect to the weights (before this pattern's update)
            g_out = -(t - o) * gain * o * (1 - o)
            g_hid = g_out * W2 * gain * h * (1 - h)
            vW2 = -learning_rate * g_out * h + momentum * vW2
            vb2 = -learning_rate * g_out + momentum * vb2
            vW1 = -learning_rate * np.outer(g_hid, x) + momentum * vW1
            vb1 = -learning_rate * g_hid + momentum * vb1
            W2, b2, W1, b1 = W2 + vW2, b2 + vb2, W1 + vW1, b1 + vb1
    return W1, b1, W2, b2


@pytest.fixture(scope="module")
def patterns():
    rng = np.random.default_rng(7)
    X = rng.uniform(-1, 1, (60, 5))
    y = 0.5 + 0.15 * np.tanh(X @ np.array([0.8, -0.5, 0.3, 0.2, -0.1]))  # targets in (0.3, 0.7)
    return X, y


def test_compiled_backprop_matches_numpy_reference(patterns):
    X, y = patterns
    W1, b1, W2, b2 = initial_weights(5, 6, seed=3)
    ref = reference_sequential_backprop(X, y, W1, b1, W2, b2, 0.3, 0.5, 0.85, epochs=4)
    W1c, b1c, W2c = W1.copy(), b1.copy(), W2.copy()
    b2c, history = train_sequential(X, y, W1c, b1c, W2c, b2, 0.3, 0.5, 0.85, 4, 0.0)
    assert len(history) == 4
    np.testing.assert_allclose(W1c, ref[0], rtol=0, atol=1e-12)
    np.testing.assert_allclose(b1c, ref[1], rtol=0, atol=1e-12)
    np.testing.assert_allclose(W2c, ref[2], rtol=0, atol=1e-12)
    assert abs(b2c - ref[3]) < 1e-12
    # the weights did move, and the error went down
    assert np.max(np.abs(W1c - W1)) > 1e-3
    assert history[-1] < history[0]


def test_training_stops_on_tolerance(patterns):
    X, y = patterns
    W1, b1, W2, b2 = initial_weights(5, 6, seed=1)
    _, history = train_sequential(X, y, W1, b1, W2, b2, 0.3, 0.5, 0.85, 5000, 1e-6)
    assert 1 < len(history) < 5000
    assert abs(history[-1] - history[-2]) < 1e-6


def test_paper_network_is_deterministic_and_gradient_is_exact(patterns):
    X, y = patterns
    Xp = X * np.array([0.05, 0.02, 0.01, 0.03, 0.03])  # physical-looking ranges
    yp = 0.01 * y
    a = PaperNetwork(max_iterations=200, seed=5).fit(Xp, yp)
    b = PaperNetwork(max_iterations=200, seed=5).fit(Xp, yp)
    c = PaperNetwork(max_iterations=200, seed=6).fit(Xp, yp)
    np.testing.assert_array_equal(a.predict(Xp), b.predict(Xp))
    assert np.max(np.abs(a.predict(Xp) - c.predict(Xp))) > 0
    G = a.gradient(Xp)
    for j in range(5):
        h = 1e-6 * (Xp[:, j].max() - Xp[:, j].min())
        Xh, Xl = Xp.copy(), Xp.copy()
        Xh[:, j] += h
        Xl[:, j] -= h
        np.testing.assert_allclose(G[:, j], (a.predict(Xh) - a.predict(Xl)) / (2 * h), rtol=1e-5, atol=1e-9)


def test_logistic_helpers_agree(patterns):
    X, _ = patterns
    W1, b1, W2, b2 = initial_weights(5, 4, seed=2)
    out = forward_logistic(X, W1, b1, W2, b2, 0.85)
    h = 1 / (1 + np.exp(-0.85 * (X @ W1.T + b1)))
    np.testing.assert_allclose(out, 1 / (1 + np.exp(-0.85 * (h @ W2 + b2))), rtol=1e-13)
    assert gradient_logistic(X, W1, b1, W2, b2, 0.85).shape == X.shape


def test_refined_network_loss_gradient_and_input_gradient():
    rng = np.random.default_rng(0)
    X = rng.normal(size=(80, 4))
    y = X @ np.array([1.0, -2.0, 0.5, 0.0]) + 0.3 * np.sin(2 * X[:, 0]) + 0.01 * rng.normal(size=80)
    net = RefinedNetwork(neurons=5, decay=0.1, seed=1).fit(X, y)
    # analytic loss gradient against central differences
    Xs = (X - net.x_mean) / net.x_std
    ys = (y - net.y_mean) / net.y_std
    w = np.full(80, 1 / 80)
    theta = net.theta + 0.01 * rng.normal(size=net.theta.size)
    _, g = net._loss(theta, Xs, ys, w)
    num = np.empty_like(theta)
    for i in range(theta.size):
        e = np.zeros_like(theta)
        e[i] = 1e-6
        num[i] = (net._loss(theta + e, Xs, ys, w)[0] - net._loss(theta - e, Xs, ys, w)[0]) / 2e-6
    np.testing.assert_allclose(g, num, rtol=1e-5, atol=1e-8)
    # input gradient against finite differences of predict
    G = net.gradient(X)
    for j in range(4):
        Xh, Xl = X.copy(), X.copy()
        Xh[:, j] += 1e-6
        Xl[:, j] -= 1e-6
        np.testing.assert_allclose(G[:, j], (net.predict(Xh) - net.predict(Xl)) / 2e-6, rtol=1e-5, atol=1e-7)
    # and it follows the curvature it was given: d/dx0 of 0.3 sin(2 x0) is 0.6 cos(2 x0)
    assert np.corrcoef(G[:, 0], 1.0 + 0.6 * np.cos(2 * X[:, 0]))[0, 1] > 0.9


def test_refined_network_recovers_linear_map_exactly():
    rng = np.random.default_rng(4)
    X = rng.normal(size=(200, 5)) * np.array([0.02, 0.03, 0.01, 0.04, 0.04])
    slopes = np.array([-0.126, -0.978, 0.418, -0.247, 0.046])
    y = 0.001 + X @ slopes
    net = RefinedNetwork(seed=2).fit(X, y)
    np.testing.assert_allclose(np.median(net.gradient(X), axis=0), slopes, rtol=1e-4, atol=1e-6)


def test_bad_network_settings():
    with pytest.raises(FlightIDError):
        PaperNetwork(neurons=0)
    with pytest.raises(FlightIDError):
        PaperNetwork(momentum=1.5)
    with pytest.raises(FlightIDError):
        RefinedNetwork(decay=-1)


def test_compiled_lbfgs_reaches_scipys_minimum():
    """The compiled L-BFGS against scipy's L-BFGS-B on the same loss, from the same start."""
    from scipy.optimize import minimize

    from flightid.estimators.network import _refined_loss, minimize_lbfgs

    rng = np.random.default_rng(3)
    n, d, H = 150, 4, 5
    Xs = rng.normal(size=(n, d))
    ys = np.tanh(Xs @ rng.normal(size=d)) + 0.3 * Xs[:, 0] + 0.05 * rng.normal(size=n)
    ys = (ys - ys.mean()) / ys.std()
    w = np.full(n, 1.0 / n)
    theta0 = 0.3 * rng.normal(size=H * d + 2 * H + d + 1)
    none = np.zeros((0, 5))
    theta, loss, iterations, converged = minimize_lbfgs(theta0, Xs, ys, w, H, 1e-3, 5000, 1e-13, 1e-10, 10, none)
    ref = minimize(_refined_loss, theta0, args=(Xs, ys, w, H, 1e-3, none), jac=True, method="L-BFGS-B",
                   options={"maxiter": 5000, "ftol": 1e-13, "gtol": 1e-10})
    assert converged and 10 < iterations < 5000
    assert loss == pytest.approx(_refined_loss(theta, Xs, ys, w, H, 1e-3, none)[0])
    # the same minimum (measured: losses equal to 1e-9 relative, 270-480 iterations vs 250-550)
    assert loss == pytest.approx(ref.fun, rel=1e-6)
    assert np.max(np.abs(_refined_loss(theta, Xs, ys, w, H, 1e-3, none)[1])) < 1e-5


def _rate_integral_problem(n=240, seed=5):
    """A moment coefficient C = 0.4 - 1.1 x1 + 0.3 x2 whose acceleration C/a - b/a integrates to
    a rate; C measured with noise 0.02, the rate with 0.002; two segments."""
    from flightid.estimators.network import RateIntegral

    rng = np.random.default_rng(seed)
    dt = 0.05
    t = np.arange(n) * dt
    X = np.column_stack([np.sin(1.3 * t) + 0.2 * np.sin(4.1 * t), np.sign(np.sin(0.7 * t))])
    C = 0.4 - 1.1 * X[:, 0] + 0.3 * X[:, 1]
    slope = 0.8 + 0.1 * np.cos(t)
    offset = 0.05 * np.sin(2 * t)
    step = np.full(n, dt)
    step[[0, n // 2]] = 0.0
    rate = np.empty(n)
    for i, j in ((0, n // 2), (n // 2, n)):
        from scipy.integrate import cumulative_trapezoid

        rate[i:j] = 0.3 + cumulative_trapezoid((C[i:j] - offset[i:j]) / slope[i:j], t[i:j], initial=0)
    y = C + rng.normal(0, 0.02, n)
    rate_meas = rate + rng.normal(0, 0.002, n)
    ri = RateIntegral(slope, offset, rate_meas, np.full(n, 0.02 / 0.8), np.full(n, 0.002), step)
    return X, y, C, ri


def test_rate_integral_loss_gradient_is_exact():
    """The rate-integral loss's gradient (the trapezoid's adjoint, the profiled segment starts)
    against central differences."""
    from flightid.estimators.network import _refined_loss

    X, y, _, ri = _rate_integral_problem(60)
    Xs = (X - X.mean(0)) / X.std(0)
    ys = (y - y.mean()) / y.std()
    cols = ri.columns(y.mean(), y.std())
    w = np.random.default_rng(1).exponential(1.0, len(y))
    w /= w.sum()
    H = 3
    theta = 0.4 * np.random.default_rng(2).normal(size=H * 2 + 2 * H + 2 + 1)
    f, g = _refined_loss(theta, Xs, ys, w, H, 1e-3, cols)
    num = np.array([(_refined_loss(theta + e, Xs, ys, w, H, 1e-3, cols)[0]
                     - _refined_loss(theta - e, Xs, ys, w, H, 1e-3, cols)[0]) / 2e-6 for e in np.eye(len(theta)) * 1e-6])
    assert np.max(np.abs(g - num)) < 1e-6 * max(1.0, np.max(np.abs(num)))


def test_rate_integral_straight_line_recovers_the_coefficients_and_beats_equation_error():
    """Without hidden neurons the network is the straight line: with the rate integral its
    slopes are the generalised least-squares fit of both measurements, closer to the truth than
    equation error on the noisy coefficient alone (the rate is 10x more precise here)."""
    from flightid.estimators.network import RefinedNetwork

    errors = {"plain": [], "rate": []}
    for seed in range(8):
        X, y, C, ri = _rate_integral_problem(seed=seed)
        for kind in errors:
            net = RefinedNetwork(neurons=0, seed=seed).fit(X, y, rate=ri if kind == "rate" else None)
            g = net.gradient(X[:1])[0]
            errors[kind].append(np.abs(g - [-1.1, 0.3]))
    plain, rate = np.sqrt(np.mean(np.square(errors["plain"]), axis=0)), np.sqrt(np.mean(np.square(errors["rate"]), axis=0))
    assert np.all(rate < 0.01)
    assert np.all(rate < 0.5 * plain)
