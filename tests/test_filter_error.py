"""The filter-error method against a generator outside the project with known gusts, its
reduction to output error without process noise, and its option errors.

The records come from ``flightid.simulation.independent.lateral`` (scipy's solve_ivp, no flightid dynamics):
a business jet the project has never seen, aileron and rudder 3-2-1-1s, 2 % noise, and a
Dryden lateral gust that the vane and the aerodynamics see (air-relative sideslip) but no
model of the estimators knows.
"""

from __future__ import annotations

import numpy as np
import pytest

from flightid import FilterError
from flightid.errors import FlightIDError
from flightid.estimators import make_estimator
from flightid.estimators.output_error import OutputError
from flightid.records import LATERAL_PARAMETERS, LONGITUDINAL_PARAMETERS
from flightid.noise import add_noise
from flightid.report.tables import std_kind
from flightid.simulation.independent.lateral import default_aircraft, default_derivatives, dryden_gust, independent_record, multistep

AILERON = multistep((3, -2, 1, -1), 0.6, 0.035, 1.0)
RUDDER = multistep((3, -2, 1, -1), 0.6, 0.035, 7.0)


def jet_record(gust=None, duration=20.0, seed=1):
    return add_noise(independent_record(default_aircraft(), default_derivatives(), lambda t: (AILERON(t), RUDDER(t)),
                                        duration=duration, gust=gust), 2.0, seed)


def error_in_std(est, truth) -> dict:
    return {p: (est.value(p) - truth[p]) / est.std(p) for p in LATERAL_PARAMETERS}


@pytest.fixture(scope="module")
def gusty_clean():
    """20 s through a lateral gust of 1.5 m/s std (scale 300 m: beta_air = beta + v_g/V, about
    0.8 deg), noiseless: simulated once for the tests below (the generator's time is theirs)."""
    return independent_record(default_aircraft(), default_derivatives(), lambda t: (AILERON(t), RUDDER(t)),
                              duration=20.0, gust=dryden_gust(1.5, 300.0, 110.0, seed=0))


@pytest.fixture(scope="module")
def gusty(gusty_clean):
    """The gusty record with 2 % noise (:func:`jet_record`'s), with the two estimates."""
    rec = add_noise(gusty_clean, 2.0, 1)
    return rec, OutputError().fit(rec), FilterError().fit(rec)


@pytest.fixture(scope="module")
def calm():
    """15 s of calm air with 2 % noise (seed 2) and output error's estimate, which the two tests
    of fem's reduction to oem compare with."""
    rec = jet_record(None, duration=15.0, seed=2)
    return rec, OutputError().fit(rec)


def test_the_gust_is_in_the_record_and_the_vane_sees_the_air(gusty, gusty_clean):
    rec, _, _ = gusty
    vg = np.array(rec.meta["truth_gusts"]["v_g"])
    assert len(vg) == len(rec) and vg[0] == 0.0 and 1.0 < np.std(vg[50:]) < 2.2
    # noiseless: the side force is the truth's Cy of the recorded (air-relative) sideslip,
    # not of the inertial one beta - v_g/V
    clean = gusty_clean
    ac, tr, V = default_aircraft(), clean.meta["truth"], clean["V"]
    cy = clean["ay"] * ac["mass"] / (clean["qbar"] * ac["S"])

    def cy_model(beta):
        return (tr["Cy_0"] + tr["Cy_beta"] * beta + tr["Cy_p"] * clean["p"] * ac["s"] / V
                + tr["Cy_r"] * clean["r"] * ac["s"] / V + tr["Cy_da"] * clean["da"] + tr["Cy_dr"] * clean["dr"])

    air = np.max(np.abs(cy - cy_model(clean["beta"])))
    inertial = np.max(np.abs(cy - cy_model(clean["beta"] - vg / V)))
    assert air < 1e-6 < 1e-3 < inertial


def test_fem_recovers_the_derivatives_where_oem_is_biased(gusty):
    rec, oem, fem = gusty
    truth = rec.meta["truth"]
    oem_err, fem_err = error_in_std(oem, truth), error_in_std(fem, truth)
    plain = oem.diagnostics["cramer_rao_std"]
    oem_plain = {p: (oem.value(p) - truth[p]) / plain[p] for p in LATERAL_PARAMETERS}
    # oem's errors are far beyond its plain Cramer-Rao bounds; its coloured-residual correction
    # (the residuals' auto- and cross-covariances) widens them towards honesty, not all the way
    assert max(abs(v) for v in oem_plain.values()) > 3.0, oem_plain
    assert max(abs(v) for v in oem_err.values()) < max(abs(v) for v in oem_plain.values())
    assert max(abs(v) for v in oem_err.values()) > 2.0, oem_err
    assert max(abs(v) for v in fem_err.values()) < 3.0, fem_err
    assert np.sqrt(np.mean([v * v for v in fem_err.values()])) < 1.2
    d = fem.diagnostics
    assert d["converged"] and fem.method == "fem"
    assert d["process_noise"]["test"]["significant"]  # the gusts are in the likelihood
    # the process noise found is on the side velocity, where the gust enters (0.55 m/s/sqrt(s))
    F = d["process_noise"]["F"]
    assert 0.3 < F["v"] < 1.0 and F["v"] > 50 * max(F["p"], F["r"], F["phi"])
    # R - C P C' is the measurement noise left: positive, and smaller than the innovations'
    meas = d["measurement_noise"]["variance"]
    assert all(0 < meas[o] < d["noise_covariance"]["diagonal"][o] for o in meas)
    # with the process noise kept, no block jackknife (it does not follow the gain): the report's
    # std-kinds line says the correction fem applied, and no other
    assert d["std_source"] == "max(cramer_rao, colored_residual)" and d["jackknife_std"] is None
    kind = std_kind(fem)[0]
    assert "of the innovations, coloured-residual corrected" in kind and "jackknife" not in kind


def test_fem_estimates_an_output_bias_with_the_filter_in_the_loop(gusty):
    """A constant pdot bias (0.01 rad/s^2) on the gusty record: with the gain on, the bias is in
    the model of the measured output (y + bias), not only in the state correction; the
    derivatives stay within 3 std and the bias is found within 3 std of 0.01."""
    rec = gusty[0].copy()
    rec.data["pdot"] = rec.data["pdot"] + 0.01
    fem = FilterError().fit(rec)
    assert fem.diagnostics["process_noise"]["test"]["significant"]
    info = fem.diagnostics["model"]["records"]["independent"]
    assert abs(info["biases"]["pdot"] - 0.01) < 3 * info["biases_std"]["pdot"] < 0.003
    err = error_in_std(fem, rec.meta["truth"])
    assert max(abs(v) for v in err.values()) < 3.0, err


def test_zero_process_noise_is_output_error(calm):
    rec, oem = calm
    fem = FilterError(process_noise="zero").fit(rec)
    for p in LATERAL_PARAMETERS:
        assert fem.value(p) == pytest.approx(oem.value(p), rel=1e-3, abs=1e-9), p
        assert fem.std(p) == pytest.approx(oem.std(p), rel=1e-3), p
    assert fem.diagnostics["process_noise"]["F"] == {"v": 0.0, "p": 0.0, "r": 0.0, "phi": 0.0}
    assert fem.diagnostics["process_noise"]["estimated"] == []


@pytest.mark.parametrize("cl_beta", [pytest.param(-0.2, marks=pytest.mark.slow), None])
def test_calm_air_fem_with_estimated_noise_is_output_error(cl_beta, request):
    """On calm data the likelihood ratio of the estimated process noise is not significant and
    fem gives oem's numbers: for a jet with a stable spiral mode (Cl_beta -0.2: eigenvalues
    -2.2, -0.21 +/- 1.63j, -0.004 1/s), where every F falls to zero anyway, and for the default
    jet, whose unstable spiral (+0.013 1/s) keeps a steady-state gain however small F is (the
    offsets C_0 of that filter differed from oem's by up to 0.55 std)."""
    if cl_beta is None:  # the default jet: the calm record (2 % noise, seed 2) and its oem estimate
        rec, oem = request.getfixturevalue("calm")
    else:
        der = dict(default_derivatives(), Cl_beta=cl_beta)
        rec = add_noise(independent_record(default_aircraft(), der, lambda t: (AILERON(t), RUDDER(t)), duration=15.0),
                        2.0, 2)
        oem = OutputError().fit(rec)
    fem = FilterError().fit(rec)
    for p in LATERAL_PARAMETERS:
        assert fem.value(p) == pytest.approx(oem.value(p), rel=1e-3), p
        assert fem.std(p) == pytest.approx(oem.std(p), rel=1e-3), p
    test = fem.diagnostics["process_noise"]["test"]
    assert not test["significant"] and test["likelihood_ratio"] < test["critical"] and test["dof"] == 4
    assert any("process noise is not supported by the data" in w for w in fem.warnings)
    assert "jackknife" in fem.diagnostics["std_source"] and "jackknife" in std_kind(fem)[0]  # no process noise: oem's


def test_fem_on_the_longitudinal_axis_reduces_to_oem():
    from flightid.manoeuvres import preset
    from flightid.simulation import simulate

    rec = add_noise(simulate(preset("elv3211"), model="jsbsim", speed_kts=160), 2.0, 3)
    oem, fem = OutputError().fit(rec), FilterError(process_noise="zero").fit(rec)
    assert fem.diagnostics["axes"] == ["longitudinal"]
    for p in LONGITUDINAL_PARAMETERS:
        assert fem.value(p) == pytest.approx(oem.value(p), rel=1e-3, abs=1e-9), p
    assert list(fem.diagnostics["process_noise"]["F"]) == ["u", "w", "q", "theta"]


@pytest.mark.parametrize("value, message", [
    ("lots", "process_noise: unknown state 'lots'"),  # a word other than estimate or zero: one state
    (["v", "beta"], "process_noise: unknown state 'beta'"),
    (3, "process_noise must be 'estimate', 'zero' or a list of states"),
])
def test_a_bad_option_is_one_line(value, message):
    with pytest.raises(FlightIDError, match=message) as exc:
        make_estimator("fem", process_noise=value)
    assert "\n" not in str(exc.value)
    with pytest.raises(FlightIDError, match="unknown fem option 'mode'"):
        make_estimator("fem", mode="paper")


def test_cli_estimate_fem(cli, tmp_path):
    rec = jet_record(None, duration=10.0)
    csv, _ = rec.write(tmp_path / "jet")
    # two iterations: this checks the command line's options reach the estimator; the fits above check fem's numbers
    r = cli("estimate", csv, "--method", "fem", "--process-noise", "v", "--max-iterations", "2",
            "-o", tmp_path / "fem.json")
    assert r.returncode == 0, r.stderr
    from flightid.records import Estimate

    est = Estimate.read(tmp_path / "fem.json")
    assert est.method == "fem" and est.options["process_noise"] == "v" and est.options["max_iterations"] == 2
    assert set(est.diagnostics["process_noise"]["estimated"]) <= {"v"}  # one state by its name: that state alone
    bad = cli("estimate", csv, "--method", "fem", "--process-noise", "v,beta", "-o", tmp_path / "bad.json")
    assert bad.returncode == 2 and bad.stderr.count("\n") == 1 and "unknown state 'beta'" in bad.stderr
    wrong = cli("estimate", csv, "--method", "oem", "--process-noise", "v", "-o", tmp_path / "bad.json")
    assert wrong.returncode == 2 and "--process-noise" in wrong.stderr


def test_fem_in_a_run_config(tmp_path):
    from flightid.runs.config import parse_methods

    spec = parse_methods([{"method": "fem", "process_noise": ["v"], "start": "ls"}], tmp_path)[0]
    assert spec.method == "fem" and spec.label == "fem" and spec.options["process_noise"] == ["v"]
    with pytest.raises(FlightIDError, match=r"\[\[methods\]\] #1: process_noise: unknown state 'y'"):
        parse_methods([{"method": "fem", "process_noise": ["y"]}], tmp_path)
    # x, the stall model's separation point, is a state process noise may drive
    assert parse_methods([{"method": "fem", "process_noise": ["x"]}], tmp_path)[0].options["process_noise"] == ["x"]
    with pytest.raises(FlightIDError, match="start-value file not found"):
        parse_methods([{"method": "fem", "start": "missing.json"}], tmp_path)


def test_fem_outputs_default_keeps_the_height_and_the_command_line_drops_it(tmp_path):
    """fem's default outputs on the longitudinal axis are every output the record has, the height
    included (the defaults matrix kept it: without it fem is further from the truth where the
    altimeter is clean); ``--outputs`` reaches fem and leaves it out."""
    from flightid.cli import main
    from flightid.records import Estimate
    from flightid.simulation.independent.longitudinal import independent_longitudinal_record

    csv, _ = add_noise(independent_longitudinal_record(duration=8.0), 2.0, 0).write(tmp_path / "lon")
    no_h = ["V", "alpha", "q", "theta", "ax", "az", "qdot"]
    for name, extra, expected in (("all", [], no_h + ["h"]), ("no_h", ["--outputs", ",".join(no_h)], no_h)):
        out = tmp_path / f"{name}.json"
        # one iteration: the output set is fixed before the fit; the matrix checks fem's numbers
        assert main(["estimate", str(csv), "--method", "fem", "--max-iterations", "1", *extra, "-o", str(out)]) == 0
        assert list(Estimate.read(out).diagnostics["outputs_fit"]) == expected, name
