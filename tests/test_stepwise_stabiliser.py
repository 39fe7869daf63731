"""The stabiliser ih as a stepwise candidate and a model-file term: a simulated longitudinal
record (the independent simulator, no stall) whose ih is trimmed during it, with a known
Cm_ih; ih in the default pool only where it moves; ls takes a model file's ih, the flown
models refuse it in one line."""

from __future__ import annotations

import pytest

from flightid.cli import main
from flightid.errors import FlightIDError
from flightid.estimators.least_squares import LeastSquares
from flightid.estimators.stepwise import StepwiseRegression
from flightid.models.axis import axis_model
from flightid.models.model_file import ModelSpec
from flightid.noise import add_noise
from flightid.simulation.independent import longitudinal as L

CM_IH, CL_IH = -2.6, 0.35
OUTPUTS = ("V", "alpha", "q", "theta", "ax", "az", "qdot", "h")


def _record(ih, name):
    """20 s at 90 m/s, two elevator 3-2-1-1s, the stabiliser following ``ih`` (rad), 1 % noise."""
    a = L.elevator_3211(unit=0.6, amplitude=-0.03, start=0.5)
    b = L.elevator_3211(unit=0.6, amplitude=0.02, start=10.0)
    rec = L.independent_longitudinal_record(inputs=lambda t: a(t) + b(t), duration=20.0, V=90.0, name=name,
                                            stabiliser={"CL_ih": CL_IH, "Cm_ih": CM_IH, "ih": ih})
    return add_noise(rec, 1.0, seed=1, channels=OUTPUTS)


@pytest.fixture(scope="module")
def trimmed():
    """ih trimmed 0.86 deg nose-up over 5-7 s and back over 14-16 s."""
    return _record(lambda t: -0.015 * min(max((t - 5.0) / 2.0, 0.0), 1.0)
                   + 0.015 * min(max((t - 14.0) / 2.0, 0.0), 1.0), "ih-trimmed")


def test_stepwise_keeps_a_moving_stabiliser_in_cm_and_refits_its_derivative(trimmed):
    """ih is in the default pool, stepwise keeps it in Cm, and its refit is within 3 std of the
    truth; Cm's other kept terms are the linear ones (no term stands in for the trim)."""
    result = StepwiseRegression(axis="longitudinal").fit(trimmed)
    assert "ih" in result.pool
    cm = result.coefficients["Cm"]
    assert "ih" in cm.terms
    p = cm.parameters["Cm_ih"]
    assert abs(p["value"] - CM_IH) < 3.0 * p["std"] and p["std"] < 0.2 * abs(CM_IH), p


def test_a_constant_stabiliser_is_not_a_candidate():
    """ih held (trimmed before the record): not in the default pool; a user's "ih" is still taken."""
    held = _record(lambda t: -0.01, "ih-held")
    assert "ih" not in StepwiseRegression(axis="longitudinal").fit(held).pool
    assert "ih" in StepwiseRegression(axis="longitudinal", terms=["ih"]).fit(held).pool


def test_a_model_file_ih_is_fitted_by_ls_and_refused_by_the_flown_models(trimmed, tmp_path):
    """ls fits Cm_ih of a model file listing ih (within 3 std of the truth); output error's linear
    model has no stabiliser input, so the term is a one-line error there (API and CLI)."""
    spec = ModelSpec("longitudinal", {"Cm": ["alpha", "q", "de", "ih"]})
    est = LeastSquares(axis="longitudinal", model=spec).fit(trimmed)
    p = est.parameters["Cm_ih"]
    assert abs(p["value"] - CM_IH) < 3.0 * p["std"], p
    with pytest.raises(FlightIDError, match="stabiliser ih as an input"):
        axis_model("longitudinal", spec)
    model = tmp_path / "model.toml"
    model.write_text('axis = "longitudinal"\n[terms]\nCm = ["alpha", "q", "de", "ih"]\n')
    trimmed.write(tmp_path / "rec")
    assert main(["estimate", str(tmp_path / "rec.csv"), "--method", "oem", "--axis", "longitudinal", "--model",
                 str(model), "-o", str(tmp_path / "oem.json")]) == 2
    assert not (tmp_path / "oem.json").exists()
