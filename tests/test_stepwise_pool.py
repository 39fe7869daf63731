"""The stepwise pool's Mach terms and the generators' known longitudinal terms (issue 22)."""

import numpy as np
import pandas as pd
import pytest

from flightid.atmosphere import isa_density
from flightid.cli import main
from flightid.coefficients import mach_of
from flightid.estimators.structure import structure
from flightid.models.terms import mach_at_density, parse_term, term_columns
from flightid.noise import add_noise
from flightid.records import FlightRecord
from flightid.simulation.independent.longitudinal import default_aircraft, independent_longitudinal_record
from flightid.simulation.jsbsim_nonlinear import nonlinear_xml


#: user terms that, with the 25 default lateral candidates a 3-DOF record excites, make 50 searched
FIFTY_SEARCHED = ["beta*abs(p)", "beta*abs(r)", "p*abs(beta)", "r*abs(beta)", "da*abs(beta)", "beta**2*p", "beta**2*r",
                  "beta**2*da", "beta**2*dr", "p**2*beta", "r**2*beta", "p**2*r", "r**2*p", "beta*p*r", "beta*p*da",
                  "beta*r*dr", "p**2*da", "r**2*dr", "beta**4", "p**4", "r**4", "p*r*da", "beta*abs(da)", "p*abs(r)",
                  "r*abs(p)"]


def _coefficient_record(v_amplitude: float, seed: int = 0) -> FlightRecord:
    """Measured CL, CD, Cm given as columns (taken as they are), Cm with a Mach term +0.4 mach;
    the airspeed swings by ``v_amplitude`` m/s about 100 m/s at 3000 m."""
    rng = np.random.default_rng(seed)
    n = 1500
    t = np.arange(n) * 0.04
    alpha = 0.05 + 0.02 * np.sin(0.9 * t) + 0.01 * np.sin(2.3 * t + 1.0)
    q, de = 0.03 * np.cos(1.7 * t), 0.02 * np.sin(1.3 * t + 0.4)
    V = 100.0 + v_amplitude * np.sin(0.11 * t + 0.3)
    h = np.full(n, 3000.0)
    mach = V / np.sqrt(1.4 * 287.053 * (288.15 - 0.0065 * 3000.0))
    qh = q * default_aircraft()["cbar"] / (2 * V)
    noise = 0.002 * rng.standard_normal((3, n))
    frame = pd.DataFrame({"t": t, "V": V, "h": h, "rho": isa_density(h), "alpha": alpha, "q": q, "de": de,
                          "CL": 0.2 + 5.0 * alpha + 8.0 * qh + 0.4 * de + noise[0],
                          "CD": 0.03 + 0.1 * alpha + 0.8 * alpha ** 2 + 0.02 * de + noise[1],
                          "Cm": 0.01 - 0.8 * alpha - 20.0 * qh - 1.3 * de + 0.4 * mach + noise[2]})
    return FlightRecord(frame, {"aircraft": default_aircraft()}, f"mach{v_amplitude:g}")


def test_mach_is_the_isa_value_of_airspeed_and_altitude():
    """100 m/s at 3000 m: T = 288.15 - 0.0065 * 3000 = 268.65 K, a = sqrt(1.4 * 287.053 * 268.65)
    = 328.578 m/s, Mach 0.304341; the compiled models' value from the ISA density is the same."""
    rec = _coefficient_record(0.0)
    assert mach_of(rec)[0] == pytest.approx(0.304341, abs=2e-6)
    assert mach_at_density(100.0, float(isa_density(3000.0))) == pytest.approx(0.304341, abs=2e-6)
    cols = term_columns(rec, "longitudinal", ["alpha*mach", "mach"])
    assert list(cols.columns) == ["alpha*mach", "mach"]
    assert np.allclose(cols["alpha*mach"], rec["alpha"] * 0.304341, rtol=1e-5)
    assert parse_term("mach*beta", "lateral").name == "beta*mach"


def test_an_excited_mach_term_is_found_and_refitted():
    """The airspeed swings 100 +- 20 m/s: stepwise regression keeps Cm's Mach term (truth +0.4) and no other."""
    result = structure(_coefficient_record(20.0), "longitudinal")
    assert result.coefficients["Cm"].terms == ("alpha", "q", "de", "mach")
    assert result.coefficients["CL"].terms == ("alpha", "q", "de")
    p = result.coefficients["Cm"].parameters["Cm_mach"]
    assert abs(p["value"] - 0.4) < 3 * p["std"] and p["std"] < 0.01


def test_a_mach_number_that_barely_varies_is_not_excited_and_not_entered():
    """The airspeed swings by +-0.3 m/s (0.2 %): every Mach term is listed as not excited (the
    same as the constant) and none enters, though Cm carries one."""
    result = structure(_coefficient_record(0.3), "longitudinal")
    for s in result.coefficients.values():
        assert not any("mach" in t for t in s.terms)
        for t in ("mach", "alpha*mach", "q*mach", "de*mach"):
            assert s.excluded[t].startswith("not excited: the Mach number varies by 0.21 % of its mean")


def test_the_independent_generator_cm_alpha_squared_is_recovered():
    """Cm += -10 alpha^2 (alpha absolute) in the independent longitudinal generator, its 3-2-1-1,
    1 % noise, seed 1: stepwise regression keeps exactly Cm's alpha2 and no other term, and
    refits it within 3 std (the record has no beta: the pool's sideslip terms are left out)."""
    clean = independent_longitudinal_record(nonlinear={"Cm_alpha2": -10.0})
    assert clean.meta["truth_nonlinear"] == {"Cm_alpha2": -10.0}
    result = structure(add_noise(clean, 1.0, 1), "longitudinal")
    assert {c: s.terms for c, s in result.coefficients.items()} == {
        "CL": ("alpha", "q", "de"), "CD": ("alpha", "alpha2", "de"), "Cm": ("alpha", "q", "de", "alpha2")}
    p = result.coefficients["Cm"].parameters["Cm_alpha2"]
    assert abs(p["value"] + 10.0) < 3 * p["std"] and p["std"] < 1.0
    assert result.coefficients["Cm"].excluded["beta**2"].startswith("channel 'beta' missing")


def test_jsbsim_power_terms_go_into_the_coefficient_sums():
    text = ('<function name="aero/attas/Cm">\n    <sum>\n      <property>aero/derivatives/Cm_0</property>\n'
            '    </sum>\n</function>')
    out = nonlinear_xml(text, {"Cm_alpha2": -20.0})
    assert ("<product> <value> -20.0 </value> <property>aero/alpha-rad</property> "
            "<property>aero/alpha-rad</property> </product>") in out


@pytest.mark.parametrize("term", ["CD_alpha2=1", "Cm_beta2=1", "Cn_beta4=1"])
def test_bad_jsbsim_power_terms_are_one_line_errors(term, tmp_path, capsys):
    assert main(["simulate", "--case", "elv3211", "--model", "jsbsim", "--nonlinear", term, "-o", str(tmp_path / "x")]) != 0
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and term.split("=")[0] in err


def test_a_mach_term_exports_as_jsbsim_mach():
    from flightid.exporting.jsbsim_xml import coefficient_sum
    from types import SimpleNamespace

    term = parse_term("alpha*mach", "longitudinal")
    a = SimpleNamespace(prefix="aero/attas", beta_effective_deg=None, terms={"Cm": ((f"Cm_{term.name}", term.factors),)})
    out = coefficient_sum(a, "Cm", ("alpha",), "")
    assert ("<product> <property>aero/derivatives/Cm_alpha_x_mach</property> <property>aero/alpha-rad</property> "
            "<property>velocities/mach</property> </product>") in out


def test_a_mach_term_in_the_compiled_lateral_model_is_its_product_with_a_derivative():
    """beta*mach with weight k is Cn_beta larger by k * V / a(rho) at that state."""
    from flightid.models import lateral as lat
    from flightid.models.terms import term_table

    c = np.array([20000.0, 1e5, 3e5, 4e5, 1e4, 65.0, 14.0] + [0.0] * 9)
    D = np.zeros((3, 7))
    D[:, :6] = [[0, -1.1, 0.3, 0.7, 0.03, 0.19], [0, -0.12, -0.97, 0.42, -0.25, 0.05], [0, 0.28, -0.11, -0.5, 0, -0.17]]
    D[2, 6] = 0.5
    args = (3.0, 0.1, 0.05, 0.02, 0.01, 0.03, 100.0, 6.0, 0.01, 0.99, 0.05, 0.8, 0.0, -9.8)
    V = np.sqrt(100.0 ** 2 + 3.0 ** 2 + 6.0 ** 2)
    with_term = lat.model_rates(*args, D, c, True, term_table([parse_term("beta*mach", "lateral")], "lateral"))
    shifted = D[:, :6].copy()
    shifted[2, 1] += 0.5 * mach_at_density(V, 0.8)
    assert np.allclose(with_term, lat.model_rates(*args, shifted, c, True, lat.NO_TERMS), rtol=1e-12, atol=1e-14)


def test_the_whole_search_over_fifty_terms_on_3000_samples_is_under_two_seconds():
    """structure() itself (term columns, screening, the search and the refits of the three
    coefficients), not only the search, over at least 50 candidates that are searched: the 3-DOF
    record's constant alpha and Mach leave 18 of the 43 default lateral candidates out (not
    excited), so 25 user terms bring each coefficient's searched pool to 50."""
    import time

    from flightid.manoeuvres import preset
    from flightid.simulation import simulate

    rec = simulate(preset("case5"), "lateral", noise_pct=1.0, seed=1, duration=120.0, nonlinear={"Cn_beta3": -40.0})
    t0 = time.process_time()
    result = structure(rec, "lateral", terms=FIFTY_SEARCHED)
    assert time.process_time() - t0 < 2.0
    assert result.samples == 3001 and len(result.pool) == 68
    for s in result.coefficients.values():
        assert len(result.pool) - len(s.excluded) == 50, s.excluded
    assert result.coefficients["Cn"].terms[5:] == ("beta**3",)
    assert result.coefficients["Cy"].terms == result.coefficients["Cl"].terms == ("beta", "p", "r", "da", "dr")
