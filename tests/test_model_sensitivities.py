"""The analytic sensitivities of a model file's extra terms (both axes) and of Kirchhoff's stall
model are the derivative of their discrete simulations: they match central differences of the
compiled simulation; output error's estimates with them are those of the differences."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import central_differences
from test_stall import _stall_record

from flightid.aircraft import attas_derivatives
from flightid.estimators.output_error import OutputError
from flightid.models.axis import LateralAxis, LongitudinalAxis, axis_model
from flightid.models.longitudinal import derivative_matrix
from flightid.models.model_file import ModelSpec
from flightid.simulation.independent import longitudinal as lon_sim

LATERAL = ["beta", "p", "r", "da", "dr"]
LONGITUDINAL = {"CL": ["alpha", "q", "de"], "CD": ["alpha", "alpha2", "q", "de"], "Cm": ["alpha", "q", "de"]}
#: every longitudinal column nonzero, as tests/test_longitudinal_sensitivities.py has them
DERIVATIVES = {"CL_0": 0.25, "CL_alpha": 5.0, "CL_alpha2": 1.0, "CL_q": 8.0, "CL_de": 0.4,
               "CD_0": 0.03, "CD_alpha": 0.1, "CD_alpha2": 1.2, "CD_q": 0.5, "CD_de": 0.02,
               "Cm_0": 0.05, "Cm_alpha": -1.2, "Cm_alpha2": -0.3, "Cm_q": -20.0, "Cm_de": -1.5, "Cm_alphadot": -6.0}


def worst_error(model, D, state, substeps, step, richardson: bool) -> np.ndarray:
    """Per column: the largest |analytic - differences| relative to the column's largest value
    (Richardson's extrapolation of steps ``step`` and ``step``/2 for smooth terms; plain central
    differences of a small step across abs()'s kink, where the extrapolation does not hold)."""
    S = model.sensitivities(D, state, substeps)
    F = central_differences(model, D, state, substeps, step / 2 if richardson else step)
    if richardson:
        F = (4.0 * F - central_differences(model, D, state, substeps, step)) / 3.0
    assert S.shape == F.shape and S.shape[2] == D.size + len(state)
    scale = np.max(np.abs(F), axis=(0, 1))
    return np.max(np.abs(S - F), axis=(0, 1)) / np.where(scale > 0, scale, 1.0), scale


def lateral_model(rec, terms):
    cls = axis_model("lateral", ModelSpec("lateral", {c: LATERAL + terms for c in ("Cy", "Cl", "Cn")}))
    D = np.zeros((3, len(cls.columns)))
    D[:, :6] = LateralAxis.derivative_matrix(attas_derivatives())
    D[:, 6:] = np.random.default_rng(1).uniform(-0.5, 0.5, (3, len(terms)))
    return cls(rec, "euler", "previous"), D


def test_lateral_terms_match_differences(case5_record):
    """Products of states and of exogenous variables, a weak cube, the Mach number; abs() and its kink at beta = 0."""
    rec = case5_record.window(0.0, 8.0)
    state = LateralAxis.measured_initial_state(rec) + np.array([0.01, 0.02, -0.01, 0.05])
    for terms, step, richardson in ((["p**3", "alpha*beta", "beta*r", "da*dr", "beta*mach"], 1e-2, True),
                                    (["abs(beta)", "beta*abs(beta)"], 1e-5, False)):
        model, D = lateral_model(rec, terms)
        assert model.has_sensitivities() and D.shape == (3, 6 + len(terms))
        worst, scale = worst_error(model, D, state, 2, step, richardson)
        assert np.all(worst < 1e-6), (terms, worst)
        # every term's column moves the outputs, except da*dr (case 5 moves one control at a time)
        moved = [t != "da*dr" for t in terms]
        assert np.all((scale[6:D.shape[1]] > 0) == moved)


def test_longitudinal_terms_match_differences():
    """Terms of alpha, qhat and the Mach number (their derivatives by u, w and q) and of the elevator; abs()."""
    rec = lon_sim.independent_longitudinal_record(duration=8.0, flow_position=(6.0, 0.0, 0.3),
                                                  accel_position=(0.5, 0.0, 0.2), moment_reference=(0.15, 0.0, 0.0))
    state = LongitudinalAxis.measured_initial_state(rec) + np.array([0.5, 0.01, 0.02, -0.01, 3.0])
    for terms, step, richardson in ((["alpha**3", "alpha*q", "de**2", "mach**2", "alpha*mach"], 1e-2, True),
                                    (["alpha*abs(alpha)", "abs(de)"], 1e-4, False)):
        cls = axis_model("longitudinal", ModelSpec("longitudinal", {c: x + terms for c, x in LONGITUDINAL.items()}))
        D = np.zeros((3, len(cls.columns)))
        D[:, :6] = derivative_matrix(DERIVATIVES)
        # terms' parameters of size 1-3: the differences' steps (relative) large against their round-off
        D[:, 6:] = np.random.default_rng(2).choice([-1.0, 1.0], (3, len(terms))) * np.random.default_rng(3).uniform(
            1.0, 3.0, (3, len(terms))) * np.array([0.05 if "mach" in t else 1.0 for t in terms])  # Mach ~ 0.35: small
        model = cls(rec, "auto", "previous")
        worst, scale = worst_error(model, D, state, 2, step, richardson)
        w = D.shape[1]
        # across the kink: the terms' own columns (the contract's weak ones need the extrapolation)
        judged = worst if richardson else worst[[k * w + 6 + t for k in range(3) for t in range(len(terms))]]
        assert np.all(judged < 1e-6), (terms, np.argmax(judged), judged.max())
        assert np.all(scale[[k * w + 6 + t for k in range(3) for t in range(len(terms))]] > 0)


@pytest.mark.parametrize("model,stabiliser", [("kirchhoff", False), ("kirchhoff-falling", False),
                                              ("kirchhoff", True)])
def test_kirchhoff_matches_differences(model, stabiliser):
    """Through the stall (x down to 0.13): the separation's parameters, CD_sep, Cm_sep, Cm's
    alphadot and the initial state, x's initial value following alpha0, a1 and alpha*; with
    tau2 acting both ways and only while alpha falls; with the stabiliser an input, CL_ih and Cm_ih."""
    rec = _stall_record()[0].window(0.0, 12.0)
    assert rec["x"].min() < 0.2
    cls = axis_model("longitudinal", model)
    if stabiliser:
        rec.data["ih"] = -0.01 * np.clip((rec.t - 3.0) / 2.0, 0.0, 1.0)  # a trim step
        cls = cls.with_stabiliser()
    model_name, model = model, cls(rec, "auto", "linear")
    D = cls.derivative_matrix({p: rec.meta["truth"].get(p, {"CL_ih": 0.3, "Cm_ih": -2.0}.get(p, 0.0))
                               for p in cls.parameters})
    D[2, 5] = -4.0  # Cm_alphadot
    state = cls.measured_initial_state(rec) + np.array([0.5, 0.01, 0.02, -0.01, 3.0])
    falling = model_name == "kirchhoff-falling"
    # tau2 only while alpha falls: a kink where alphadot changes sign, across which Richardson's
    # extrapolation does not hold; plain differences then, whose round-off leaves ~4e-6 in the weak CD_q
    worst, scale = worst_error(model, D, state, 1, 1e-4 if falling else 2e-3, not falling)
    assert model.sensitivities(D, state, 1).shape == (len(rec), 9, D.size + 5)
    weak = cls.index("CD_q")[0] * D.shape[1] + cls.index("CD_q")[1]
    assert np.all(np.delete(worst, weak) < 1e-6) and worst[weak] < (1e-5 if falling else 1e-6), worst
    used = [cls.index(p)[0] * D.shape[1] + cls.index(p)[1] for p in cls.parameters]
    assert np.all(scale[used] > 0) and np.all(scale[D.size:D.size + 4] > 0)


def test_oem_estimates_with_terms_are_those_of_differences(case5_record):
    """Analytic and central-difference sensitivities reach the same estimates (a model file's term)."""
    rec = case5_record.window(0.0, 16.0)
    spec = ModelSpec("lateral", {"Cn": LATERAL + ["beta*abs(beta)"], "Cl": LATERAL + ["beta*r"]})
    fits = {s: OutputError(axis="lateral", model=spec, sensitivities=s, start="ls").fit(rec)
            for s in ("auto", "central")}
    assert fits["auto"].diagnostics["model"]["sensitivities"] == "analytic"
    a, c = fits["auto"], fits["central"]
    for p in c.parameters:
        assert abs(a.value(p) - c.value(p)) < 1e-3 * c.std(p) + 1e-9 * abs(c.value(p)), p


@pytest.mark.slow
def test_oem_estimates_of_the_stall_are_those_of_differences():
    """The same on the independent generator's stall (1 % noise): the 18 parameters and their stds."""
    noisy = _stall_record()[1]
    fits = {s: OutputError(axis="longitudinal", model="kirchhoff", sensitivities=s).fit(noisy)
            for s in ("auto", "central")}
    a, c = fits["auto"], fits["central"]
    assert a.diagnostics["model"]["sensitivities"] == "analytic" and a.diagnostics["converged"]
    assert a.diagnostics["iterations"] == c.diagnostics["iterations"]
    for p in c.parameters:
        assert abs(a.value(p) - c.value(p)) < 1e-3 * c.std(p), p
        assert abs(a.std(p) - c.std(p)) < 1e-3 * c.std(p), p
