"""Plausibility warnings of estimated derivatives: ranges and the signs physics fixes
(flightid.records.plausibility); every generator's true derivatives pass, the issue's HFB-320 ones do not."""

from __future__ import annotations

import time

import pytest

from flightid.records.plausibility import RANGES, implausible
from flightid.simulation.independent import lateral as independent_sim
from flightid.simulation.independent import longitudinal as independent_longitudinal
from flightid.records import LATERAL_PARAMETERS, LONGITUDINAL_PARAMETERS


def test_every_contract_derivative_has_a_range():
    assert set(LATERAL_PARAMETERS) | set(LONGITUDINAL_PARAMETERS) <= set(RANGES)


def test_the_issue_hfb320_estimate_is_flagged():
    out = implausible({"CL_q": {"value": 97.0, "std": 3.0}, "CL_de": {"value": 1.1, "std": 0.1},
                       "CL_alpha": {"value": 4.9, "std": 0.1}})
    assert len(out) == 2
    assert out[0].startswith("CL_q = 97 is implausible: outside the plausible range -10 to 30")
    assert out[1].startswith("CL_de = 1.1 is implausible: outside the plausible range 0 to 1")


@pytest.mark.parametrize("name, value", [("Cm_q", 4.0), ("Cl_p", 0.2), ("Cn_r", 0.05), ("CL_alpha", -1.0),
                                         ("Cl_da", 0.1), ("Cn_dr", 0.08), ("Cy_beta", 0.3), ("CD_0", -0.01)])
def test_a_sign_physics_fixes(name, value):
    (w,) = implausible({name: value})
    assert w.startswith(f"{name} = {value:.4g} is implausible: its sign is wrong")


def test_declared_unidentifiable_and_unknown_names_are_left_alone():
    assert implausible({"CL_q": {"value": 97.0, "identifiable": False}, "bias_ax": 3.0, "w_1": 1e3}) == []


def test_every_generators_truth_is_plausible():
    """The JSBSim ATTAS's tables over its speed range, the 3-DOF cases' truths and both
    independent generators' derivatives: no warning."""
    from flightid.manoeuvres import preset
    from flightid.simulation.jsbsim import truth_derivatives
    from flightid.simulation.lateral import simulate_lateral

    truths = [truth_derivatives(kn) for kn in (120.0, 160.0, 200.0, 250.0, 300.0)]
    truths += [simulate_lateral(preset(c), duration=2.0).meta["truth"] for c in ("case1", "case5", "case7")]
    truths += [independent_sim.default_derivatives(), independent_longitudinal.default_derivatives()]
    for truth in truths:
        assert implausible(truth) == [], truth


def test_an_estimator_result_carries_the_warning():
    from flightid.estimators import make_estimator

    est = make_estimator("ls")
    result = est._result([], {"Cm_q": {"value": 3.0, "std": 0.1}}, time.perf_counter(), warnings=["earlier"])
    assert result.warnings[0] == "earlier" and result.warnings[1].startswith("Cm_q = 3 is implausible")
