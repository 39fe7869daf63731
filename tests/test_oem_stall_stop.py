"""Output error's stopping test: a stop because the cost no longer falls is convergence only
where the Gauss-Newton step did not promise a larger fall; sensitivities that do not describe
the cost (exploding along a diverging simulation, as on the one-stage whole-record stall fit of
fAttas_qst01) stall the fit and must be reported as not converged, with the reason."""
from __future__ import annotations

import numpy as np
import pytest

from flightid.estimators.filter_error import FilterError
from flightid.estimators.output_error import OutputError, _Problem
from flightid.manoeuvres import DEG, combination, multistep
from flightid.simulation.lateral import simulate_lateral


class _Line:
    """One output y = a * x(t) measured as z = 2 x(t) + noise; ``scale`` multiplies (or flips)
    the sensitivity dy/da it reports, the true one being x(t)."""

    def __init__(self, scale: float):
        t = np.linspace(0.0, 10.0, 400)
        self.x = np.sin(t)
        self.z = 2.0 * self.x + 0.01 * np.random.default_rng(0).standard_normal(t.size)
        self.scale = scale
        self.mask = np.ones((t.size, 1), dtype=bool)
        self.out_names = ["y"]
        self.data = [type("Rec", (), {"z": self.z[:, None], "outputs": ["y"]})()]

    def residuals(self, theta):
        y = theta[0] * self.x
        return (self.z - y)[:, None], y[:, None]

    def jacobian(self, theta, free):
        return (self.scale * self.x)[:, None, None]

    def prior_precision(self, free):
        return 0.0

    def prior_gradient(self, theta, free):
        return 0.0

    def prior_cost(self, theta):
        return 0.0


def _run(scale: float, estimator=None) -> dict:
    return (estimator or OutputError())._iterate(_Line(scale), np.array([0.0]), np.array([True]))


def test_right_sensitivities_converge_to_the_slope():
    run = _run(1.0)
    assert run["converged"] and run["divergence"]["reason"] is None
    assert run["theta"][0] == pytest.approx(2.0, abs=1e-3)


def test_exploded_sensitivities_are_a_stall_not_convergence():
    # the step is 1e8 times too short: the cost barely changes (below the tolerance) while
    # the step promised to remove nearly all of it; the old test called this converged
    run = _run(1e8)
    assert run["iterations"] == 1 and abs(run["theta"][0]) < 1e-6
    assert not run["converged"]
    assert "promised a fall" in run["divergence"]["reason"]


def test_no_step_lowering_the_cost_is_stuck_not_converged():
    run = _run(-1.0)  # the sensitivity's sign is wrong: no halving or damping lowers the cost
    assert not run["converged"] and run["iterations"] == 1
    assert "no step reduces the cost" in run["divergence"]["reason"]
    assert run["divergence"]["step_halvings"] == 10 and run["divergence"]["levenberg_marquardt_steps"] == 7


def test_filter_error_keeps_its_stopping_test():
    # its R is revised with relaxation, so the promise need not vanish at its minimum
    assert FilterError.checks_stall is False and OutputError.checks_stall is True
    unchecked = OutputError()
    unchecked.checks_stall = False
    assert _run(1e8, unchecked)["converged"]  # what the test without the check concluded


def test_a_fit_with_exploding_sensitivities_warns_that_it_did_not_converge(monkeypatch):
    a = multistep("3-2-1-1", 0.72, 2 * DEG, 1.0, rise_time=0.2)
    m = combination(da=a, dr=multistep("3-2-1-1", 0.72, 2 * DEG, 7.04, rise_time=0.2), duration=12.0, name="ramped")
    rec = simulate_lateral(m)
    jacobian = _Problem.jacobian
    monkeypatch.setattr(_Problem, "jacobian", lambda self, theta, free: 1e8 * jacobian(self, theta, free))
    est = OutputError(start="ls", input_hold="linear").fit(rec)
    assert not est.diagnostics["converged"]
    assert any("did not converge: the cost stopped falling" in w for w in est.warnings)
