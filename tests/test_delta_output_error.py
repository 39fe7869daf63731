"""The refined Delta method's networks trained by output error (``delta-oe``), on records of the
independent light-jet simulator (:mod:`flightid.simulation.independent.longitudinal`, no shared code)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from flightid import OutputError, OutputErrorDelta, RefinedDelta
from flightid.errors import FlightIDError
from flightid.records import LONGITUDINAL_PARAMETERS
from flightid.report.tables import std_kind
from flightid.noise import add_noise

NO_HEIGHT = ("V", "alpha", "q", "theta", "ax", "az", "qdot")


@pytest.fixture(scope="module")
def jet(independent_longitudinal):
    return independent_longitudinal


def network_oe(neurons: int, **options) -> OutputErrorDelta:
    return OutputErrorDelta(neurons=neurons, **options)


def test_noiseless_recovery(jet):
    """Every derivative within 0.5 % of the simulator's truth (measured: 0.002 % at most). On
    noiseless data the hidden layer goes on following the two models' integration differences
    (det R falls by a few % per iteration at 1e-117), so six iterations it is."""
    est = network_oe(1, max_iterations=6).fit(jet)
    truth = jet.meta["truth"]
    errors = {p: 100 * (est.value(p) - truth[p]) / abs(truth[p]) for p in LONGITUDINAL_PARAMETERS}
    assert max(map(abs, errors.values())) < 0.5, errors
    assert est.method == "delta-oe" and est.diagnostics["training"] == "output error"
    assert std_kind(est)[1] == "Laplace std"  # the report says what the std is: no bootstrap
    assert set(est.diagnostics["per_point"]) == {p for p in LONGITUDINAL_PARAMETERS if not p.endswith("_0")}


def test_without_neurons_it_is_output_error(jet):
    """No hidden layer: the linear path is output error's model, so values and stds are oem's
    on the same outputs (all but the height, delta-oe's default)."""
    noisy = add_noise(jet, 2.0, seed=5)
    oem = OutputError(axis="longitudinal", outputs=NO_HEIGHT).fit(noisy)
    net = network_oe(0).fit(noisy)
    assert net.diagnostics["model"]["outputs"] == list(NO_HEIGHT)
    assert "jackknife" in std_kind(net)[0]  # output error's block jackknife, propagated to the readouts
    for p in LONGITUDINAL_PARAMETERS:
        assert net.value(p) == pytest.approx(oem.value(p), rel=1e-6, abs=1e-12), p
        assert net.std(p) == pytest.approx(oem.std(p), rel=1e-6), p


@pytest.mark.slow
def test_cm_closer_than_equation_error(jet):
    """A small Monte Carlo at 2 % noise: the RMS error of each Cm derivative below the
    equation-error refined networks' (those train on qdot alone; measured on 30 seeds: RMS / CRB
    2.1-2.9 against about 1), and the Laplace std within a factor of 2 of the spread."""
    errors = {"oe": [], "ee": [], "z": []}
    truth = jet.meta["truth"]
    cm = [p for p in LONGITUDINAL_PARAMETERS if p.startswith("Cm")]
    for seed in range(5):
        noisy = add_noise(jet, 2.0, seed=100 + seed)
        oe = network_oe(1).fit(noisy)
        ee = RefinedDelta(axis="longitudinal", ensemble=1).fit(noisy)
        errors["oe"].append([oe.value(p) - truth[p] for p in cm])
        errors["ee"].append([ee.value(p) - truth[p] for p in cm])
        errors["z"].append([(oe.value(p) - truth[p]) / oe.std(p) for p in cm])
    rms = {k: np.sqrt(np.mean(np.square(v), axis=0)) for k, v in errors.items()}
    assert np.all(rms["oe"] < rms["ee"]), rms
    assert np.all(rms["z"] < 2.0) and math.sqrt(np.mean(np.square(errors["z"]))) > 0.4, rms


def _richardson(problem, theta, free, step):
    """Central differences of the model outputs by every free parameter but the biases (steps
    ``step`` and 2 ``step`` relative), extrapolated to a zero step (Richardson)."""
    def central(rel):
        out = []
        for j in np.where(free)[0]:
            h = rel * max(abs(theta[j]), 0.05)
            tp, tm = theta.copy(), theta.copy()
            tp[j] += h
            tm[j] -= h
            out.append((problem.residuals(tm)[0] - problem.residuals(tp)[0]) / (2 * h))
        return np.stack(out, axis=-1)
    return (4.0 * central(step) - central(2 * step)) / 3.0


def test_hidden_layer_sensitivities_are_analytic(jet):
    """The hidden weights' columns (backpropagation through the tanh, the neurons taken less their
    value and tangent at the means as the problem unpacks them, then the standardisation) and
    the derivatives' under a bent network match differences of the simulation to 1e-6."""
    from flightid.estimators.network_output_error import NetworkOutputError
    from flightid.models.axis import LongitudinalAxis

    rec = add_noise(jet, 2.0, seed=3).window(0.0, 6.0)
    oe = NetworkOutputError(neurons=2, seed=1)
    oe._checked_options()
    setup = oe._prepare(LongitudinalAxis, [rec])
    problem = setup.problem
    assert problem.sensitivities == "analytic"
    theta = setup.theta.copy()
    hidden = np.array([k[0] == "hidden" for k in problem.kinds])
    theta[hidden] = np.random.default_rng(3).normal(0.0, 0.5, hidden.sum())  # well bent, not the small start
    free = setup.free & np.array([k[0] != "bias" for k in problem.kinds])
    S = problem.jacobian(theta, free)
    # two steps: the weak CD columns are round-off limited at the small one, the bent ones
    # truncation limited at the large one; each column must match the better
    worst, scale = np.inf, None
    for step in (5e-3, 2e-2):
        F = _richardson(problem, theta, free, step)
        scale = np.max(np.abs(F), axis=(0, 1))
        worst = np.fmin(worst, np.max(np.abs(S - F), axis=(0, 1)) / scale)
    names = [n for n, f in zip(setup.names, free) if f]
    assert np.all(scale > 0) and sum(n.count("hidden") for n in names) == 30
    assert np.all(worst < 1e-6), {n: w for n, w in zip(names, worst) if w >= 1e-6}


@pytest.mark.slow
def test_clean_altimeter_does_not_outweigh_the_other_outputs():
    """The transport at 2 % noise with its height left clean (a good altimeter beside a model a
    little off: the height's residual is nearly constant from sample to sample). Taken as an
    output, the height outweighed the rest: five strong derivatives "not identifiable", Cm_q
    1171-5724 stds off. delta-oe leaves it out by default: every strong derivative
    identifiable and within 3 std."""
    from flightid.records import FlightRecord
    from flightid.simulation.independent.transport import transport_record

    clean = dict(upwash=0.0, sidewash=0.0, boom_bending=0.0, vane_hz=25.0, vane_damping=0.7, nonlinear={})
    noisy = transport_record("longitudinal", noise_pct=2.0, inputs="held", **clean)
    data = noisy.data.copy()
    data["h"] = transport_record("longitudinal", inputs="held", **clean)["h"]
    rec = FlightRecord(data, noisy.meta, "clean altimeter")
    est = OutputErrorDelta().fit(rec)
    truth = rec.meta["truth"]
    assert "h" not in est.diagnostics["model"]["outputs"]
    strong = ("CL_0", "CL_alpha", "CL_de", "CD_0", "Cm_0", "Cm_alpha", "Cm_q", "Cm_de")
    z = {p: (est.value(p) - truth[p]) / est.std(p) for p in strong}
    assert all(est.parameters[p].get("identifiable", True) for p in strong)
    assert max(map(abs, z.values())) < 3.0, z


def test_refused_where_not_available(jet, case5_record):
    """The longitudinal model only: a record without its channels is a one-line error naming them."""
    with pytest.raises(FlightIDError, match="missing, needed for"):
        OutputErrorDelta().fit(type(case5_record)(case5_record.data.drop(columns=["alpha", "q"], errors="ignore"),
                                                  case5_record.meta, "lateral only"))
    with pytest.raises(FlightIDError, match="max_iterations"):
        OutputErrorDelta(max_iterations=0).fit(jet)
    for outputs, message in ((["CL"], "not an output of delta-oe"), (["p", "q"], "not an output of delta-oe"),
                             ("q", "must be a list")):
        with pytest.raises(FlightIDError, match=message):
            OutputErrorDelta(outputs=outputs).fit(jet)


def test_hidden_layer_adds_each_neuron_to_its_coefficient(jet):
    """One neuron per coefficient in the compiled model equals the linear model with that
    neuron's value v tanh(w . x + b) (x: alpha, q cbar/(2V), de; CD: alpha, alpha^2, de)
    added to the coefficient's C_0, at a state off trim."""
    from flightid.models import longitudinal as lm

    ex, _ = lm.exogenous_table(jet)
    c = lm.constants_vector(jet)
    e = ex[40]
    u, w, q, theta = 60.0, 5.0, 0.07, 0.05
    alpha, V = math.atan2(w, u), math.hypot(u, w)
    qh = q * c[6] / (2 * V)
    D = lm.derivative_matrix(jet.meta["truth"])
    NW = np.array([[[3.0, -2.0, 1.5, 0.1, 0.02]], [[-1.0, 4.0, 2.0, -0.3, 0.01]], [[2.5, 1.0, -3.0, 0.2, -0.015]]])
    inputs = [(alpha, qh, e[0]), (alpha, alpha * alpha, e[0]), (alpha, qh, e[0])]
    shifted = D.copy()
    for row, x in enumerate(inputs):
        shifted[row, 0] += NW[row, 0, 4] * math.tanh(NW[row, 0, :3] @ np.array(x) + NW[row, 0, 3])
    state = (u, w, q, theta, *e[:6], e[8])
    with_neurons = lm.model_rates(*state, D, c, NW, lm.NO_TERMS)
    # Cm's alphadot term depends on udot, wdot only, which the shifted CL, CD reproduce
    assert np.allclose(with_neurons, lm.model_rates(*state, shifted, c, lm.NO_HIDDEN, lm.NO_TERMS), rtol=1e-12, atol=1e-12)
    assert not np.allclose(with_neurons, lm.model_rates(*state, D, c, lm.NO_HIDDEN, lm.NO_TERMS), rtol=1e-6)
