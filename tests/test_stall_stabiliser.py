"""The stabiliser as an input of the flown stall model: a simulated stall of the independent
longitudinal simulator with a known Cm_ih flown whole and recovered, the stabiliser's sign and
unit checked against the contract (positive ih trailing edge down, in rad), and the option's
reach from the command line and the run file."""

from __future__ import annotations

import numpy as np
import pytest

from flightid.cli import parse_args
from flightid.errors import FlightIDError
from flightid.estimators.output_error import OutputError
from flightid.models import kirchhoff as K
from flightid.models.axis import estimate_axis_model
from flightid.noise import add_noise
from flightid.runs.config import Config, read_method
from flightid.runs.options import given_options
from flightid.simulation.independent import longitudinal as L
from flightid.validation import validate

STALL = {"a1": 25.0, "alpha_star": 0.20, "tau1": 0.3, "tau2": 0.4, "CD_sep": 0.05, "Cm_sep": -0.06}
STABILISER = {"CL_ih": 0.35, "Cm_ih": -2.6}
OUTPUTS = ("V", "alpha", "q", "theta", "ax", "az", "qdot", "h")


@pytest.fixture(scope="module")
def trimmed_stall():
    """A stall flight (90 m/s, a slow pull through the stall from 4 s, released at 14 s, two
    3-2-1-1s) whose stabiliser is trimmed 0.86 deg nose-up over 5-7 s and back at 14-16 s (the
    simulator's CL_ih, Cm_ih act on it): the noiseless record and one with 1 % noise."""
    a = L.elevator_3211(unit=0.6, amplitude=-0.03, start=0.5)
    b = L.elevator_3211(unit=0.6, amplitude=-0.02, start=9.0)

    def de(t):
        return -0.06 * min(max((t - 4) / 4, 0), 1) + 0.06 * min(max((t - 14) / 2, 0), 1) + a(t) + b(t)

    def ih(t):
        return -0.015 * min(max((t - 5.0) / 2.0, 0.0), 1.0) + 0.015 * min(max((t - 14.0) / 2.0, 0.0), 1.0)

    rec = L.independent_longitudinal_record(inputs=de, duration=20.0, V=90.0, stall=STALL, name="ih-stall",
                                            stabiliser={**STABILISER, "ih": ih})
    return rec, add_noise(rec, 1.0, seed=1, channels=OUTPUTS)


def _spoiled(noisy, factor: float):
    """The noisy record with its recorded ih times ``factor`` (the flight itself unchanged)."""
    out = noisy.copy()
    out.data["ih"] = noisy["ih"] * factor
    return out


def test_a_known_cm_ih_is_recovered_flying_the_whole_record(trimmed_stall):
    """The defaults fly the whole record with ih an input: Cm_ih within 3 std of the truth (-2.6;
    measured -2.603 +- 0.007), every other estimated parameter too (measured: 1.6 std at most);
    CL_ih, which the flown record does not determine to 10 %, held at the coefficient form's value.
    Cut to its steady stabiliser instead (``stabiliser="cut"``, the model without ih: 7 of the 20 s),
    the same flight misses the truth by more than 3 std. An estimate with Cm_ih flies with ih when
    validated: flown whole on the record itself, its U is near the fit's."""
    rec, noisy = trimmed_stall
    assert rec["x"].min() < 0.2
    est = OutputError(model="kirchhoff", axis="longitudinal").fit(noisy)
    stages = est.diagnostics["stall_stages"]
    assert stages["windows"] == [] and "input" in stages["stabiliser"]
    assert est.diagnostics["samples"] == len(noisy)
    truth = rec.meta["truth"]
    cm = est.parameters["Cm_ih"]
    assert abs(cm["value"] - truth["Cm_ih"]) < 3.0 * cm["std"] and cm["std"] < 0.02 * abs(truth["Cm_ih"])
    for p, v in est.parameters.items():
        if p in truth and not v.get("held"):
            assert abs(v["value"] - truth[p]) < 3.0 * v["std"], (p, v, truth[p])
    assert est.parameters["CL_ih"]["held"] == "stage 1" and "CL_ih" in stages["held"]
    assert not any("sign of the record's ih" in w for w in est.warnings)
    cut = OutputError(model="kirchhoff", axis="longitudinal", stabiliser="cut").fit(noisy)
    assert "Cm_ih" not in cut.parameters and cut.diagnostics["stall_stages"]["windows"]
    assert max(abs(v["value"] - truth[p]) / v["std"] for p, v in cut.parameters.items()
               if p in truth and v.get("std")) > 3.0
    assert estimate_axis_model("longitudinal", est.parameters).stabiliser
    table = validate({"oem": est}, [noisy]).table.set_index("output")["theil_u"]
    for o in OUTPUTS:  # from the measured first state, not the fitted one: near the fit's (measured: 1.17 x)
        assert table[o] <= 1.3 * est.diagnostics["outputs_fit"][o]["theil_u"] + 0.001, o


def test_an_ih_of_the_wrong_sign_or_unit_is_named(trimmed_stall):
    """ih with its sign flipped: the fit's Cm_ih comes out positive (measured +2.60) and a warning
    names the stabiliser's sign and the contract; ih in degrees (up to 0.86 'rad'): refused in
    one line before any fit. A record whose ih stays within the band gets no ih input."""
    flipped = _spoiled(trimmed_stall[1], -1.0)
    est = OutputError(model="kirchhoff", axis="longitudinal", separation="free").fit(flipped)
    assert est.parameters["Cm_ih"]["value"] == pytest.approx(2.6, rel=0.02)
    assert any("Cm_ih" in w and "sign of the record's ih" in w for w in est.warnings)
    degrees = _spoiled(trimmed_stall[1], np.degrees(1.0))
    with pytest.raises(FlightIDError, match="degrees imported as rad"):
        OutputError(model="kirchhoff", axis="longitudinal").fit(degrees)
    degrees.data["ih"] = np.full(len(degrees), 0.01)  # held: no ih input, the model as it was
    model = OutputError(model="kirchhoff")._flown_model(K.KirchhoffAxis, [degrees])
    assert model is K.KirchhoffAxis and not model.stabiliser


def test_the_stabiliser_option_reaches_the_command_line_and_the_run_file():
    """``--stabiliser cut`` and ``stabiliser = "cut"`` give the same checked option; a bad value is
    refused in one line naming it, before any record is read."""
    args = parse_args(["estimate", "r.csv", "--method", "oem", "--stabiliser", "cut", "-o", "e.json"])
    assert read_method({"method": "oem", **given_options(args, args.option_names)}).options == {"stabiliser": "cut"}
    run = Config.from_dict({"records": [{"model": "lateral", "case": 5}],
                            "methods": [{"method": "oem", "stabiliser": "cut"}]})
    assert run.methods[0].options == {"stabiliser": "cut"}
    with pytest.raises(FlightIDError, match="stabiliser"):
        read_method({"method": "oem", "stabiliser": "sometimes"})
