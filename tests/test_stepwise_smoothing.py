"""Stepwise regression on noisy flow angles (the phugoid) and the JSBSim product terms (issue 22)."""

import pytest

from flightid.cli import main
from flightid.estimators.structure import structure
from flightid.manoeuvres import preset
from flightid.models.model_file import contract_terms
from flightid.simulation import simulate
from flightid.simulation.jsbsim_nonlinear import nonlinear_xml


def _extra(result) -> dict:
    lin = contract_terms(result.axis)
    return {c: [t for t in s.terms if t not in lin[c]] for c, s in result.coefficients.items()}


@pytest.fixture(scope="module")
def phugoid():
    """The JSBSim ATTAS as it is (linear longitudinal tables): a 2 s elevator pulse and a minute
    of phugoid, 1 % noise."""
    return simulate(preset("elvpulse"), "jsbsim", noise_pct=1.0, seed=1)


def test_the_phugoid_has_no_extra_term_with_the_angles_smoothed(phugoid):
    result = structure(phugoid, "longitudinal", smoothing="angles")
    assert result.smoothed == {phugoid.name: ["alpha", "beta"]}
    assert _extra(result) == {"CL": [], "CD": [], "Cm": []}


def test_the_noisy_alpha_unsmoothed_lets_proxies_into_cm(phugoid):
    """The equation-error bias the smoothing removes: the airspeed and sideslip carry the true
    alpha better than the noisy alpha does, so terms in them explain the bias."""
    result = structure(phugoid, "longitudinal")  # the default: the channels as measured
    found = _extra(result)
    assert result.smoothed == {} and found["CL"] == [] and found["CD"] == [] and len(found["Cm"]) >= 3


def test_a_clean_record_is_not_smoothed():
    clean = simulate(preset("elv3211"), "jsbsim", noise_pct=0.0, nonlinear={"Cm_alpha2": -20.0})
    result = structure(clean, "longitudinal", smoothing="angles")
    assert result.smoothed == {}
    assert _extra(result) == {"CL": [], "CD": [], "Cm": ["alpha2"]}


def test_a_jsbsim_control_product_in_cl_is_found_and_no_other():
    """Cl += -1 da dr flown on the aileron-rudder multisine (both surfaces at once)."""
    rec = simulate(preset("msine_ar"), "jsbsim", noise_pct=1.0, seed=2, nonlinear={"Cl_da*dr": -1.0})
    result = structure(rec, "lateral", smoothing="angles")
    assert _extra(result) == {"Cy": [], "Cl": ["da*dr"], "Cn": []}
    p = result.coefficients["Cl"].parameters["Cl_da*dr"]
    assert abs(p["value"] + 1.0) < 3 * p["std"] and p["std"] < 0.05
    # the smoothing chose the terms; the kept model is refitted on the measured channels
    assert result.smoothed == {rec.name: ["beta"]}
    plain = structure(rec, "lateral")
    assert plain.coefficients["Cl"].terms == result.coefficients["Cl"].terms
    assert plain.coefficients["Cl"].parameters == result.coefficients["Cl"].parameters


def test_a_product_term_goes_into_the_coefficient_sum():
    text = '<function name="aero/attas/Cl">\n    <sum>\n      <property>aero/derivatives/Cl_0</property>\n    </sum>\n</function>'
    out = nonlinear_xml(text, {"Cl_da*dr": -1.0})
    assert "<product> <value> -1.0 </value> <property>fcs/da-rad</property> <property>fcs/dr-rad</property> </product>" in out


@pytest.mark.parametrize("term", ["Cl_da*da=1", "Cl_da*alpha=1", "Cm_alpha*q*de=1"])
def test_bad_product_terms_are_one_line_errors(term, tmp_path, capsys):
    assert main(["simulate", "--case", "case5", "--model", "jsbsim", "--nonlinear", term, "-o", str(tmp_path / "x")]) != 0
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and term.split("=")[0] in err


def test_an_unknown_smoothing_is_a_one_line_error(tmp_path, capsys):
    rec = simulate(preset("elv3211"), "jsbsim", noise_pct=1.0, seed=1)
    stem = tmp_path / "r"
    rec.write(stem)
    assert main(["structure", str(stem) + ".csv", "--axis", "longitudinal", "--smoothing", "kalman",
                 "-o", str(tmp_path / "out")]) != 0
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "smoothing" in err


def test_a_mach_product_goes_into_the_coefficient_sum():
    text = '<function name="aero/attas/Cm">\n    <sum>\n      <property>aero/derivatives/Cm_0</property>\n    </sum>\n</function>'
    out = nonlinear_xml(text, {"Cm_alpha*mach": -3.0})
    assert "<product> <value> -3.0 </value> <property>aero/alpha-rad</property> <property>velocities/mach</property> </product>" in out


@pytest.mark.slow
def test_the_reconstructed_phugoid_has_no_extra_term(phugoid):
    """The data-compatibility check's corrected record: the noise in alpha taken out at its
    source, so the default search (the channels as given) keeps no proxy term."""
    from flightid import FlightPathReconstruction

    corrected = FlightPathReconstruction().fit(phugoid).records[0]
    assert _extra(structure(corrected, "longitudinal")) == {"CL": [], "CD": [], "Cm": []}
