"""Equation-error least squares: exact recovery, independent re-fits, standard errors,
identifiability, and the issue's acceptance checks through the command line."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

from flightid.simulation.independent import lateral as independent_sim
from conftest import ACCEL_POSITION, MOMENT_REFERENCE, independent_inputs
from flightid.estimators import make_estimator
from flightid.estimators.least_squares import LeastSquares
from flightid.manoeuvres import preset
from flightid.records import LATERAL_PARAMETERS, Estimate
from flightid.noise import add_noise
from flightid.simulation.lateral import simulate_lateral

TERMS = ("0", "beta", "p", "r", "da", "dr")


def numpy_equation_error_fit(data: pd.DataFrame, ac: dict) -> dict:
    """The paper's eq. 3 and an OLS fit with intercept, in plain numpy (q = 0, sensors at the CG)."""
    qS = data["qbar"] * ac["S"] if "qbar" in data else 0.5 * data["rho"] * data["V"] ** 2 * ac["S"]
    Cy = ac["mass"] * data["ay"] / qS
    L = ac["Ix"] * data["pdot"] - ac["Ixz"] * data["rdot"]
    N = ac["Iz"] * data["rdot"] - ac["Ixz"] * data["pdot"]
    Y = {"Cy": Cy, "Cl": L / (qS * ac["s"]), "Cn": N / (qS * ac["s"])}
    V = data["V"]
    A = np.column_stack([np.ones(len(data)), data["beta"], data["p"] * ac["s"] / V, data["r"] * ac["s"] / V,
                         data["da"], data["dr"]])
    out = {}
    for c, y in Y.items():
        theta, *_ = np.linalg.lstsq(A, y.to_numpy(), rcond=None)
        out.update({f"{c}_{x}": float(v) for x, v in zip(TERMS, theta)})
    return out


def assert_close_to_truth(values: dict, truth: dict, rel: float):
    """|estimate - truth| <= rel * |truth|; a zero truth is held to rel times the largest
    derivative of its coefficient."""
    for k in LATERAL_PARAMETERS:
        scale = abs(truth[k]) or max(abs(truth[f"{k[:2]}_{x}"]) for x in TERMS)
        assert abs(values[k] - truth[k]) <= rel * scale, (k, values[k], truth[k])


def test_noiseless_case5_recovers_all_18_exactly(case5_record):
    est = LeastSquares().fit(case5_record)
    truth = case5_record.meta["truth"]
    assert set(est.parameters) == set(LATERAL_PARAMETERS)
    for k in LATERAL_PARAMETERS:
        assert est.value(k) == pytest.approx(truth[k], abs=1e-6), k
        assert est.identifiable(k)
    for c in ("Cy", "Cl", "Cn"):
        assert est.fit[c]["R2"] > 1 - 1e-12
    assert est.method == "ls" and est.record == "case5"


def test_standard_errors_are_the_ols_ones():
    """At 3 % noise: values, standard errors and R^2 against an OLS written out here; the
    default (coloured-residual corrected) stds on these white residuals are the plain ones
    within a few per cent, never below them, and the plain ones are in the diagnostics."""
    rec = simulate_lateral(preset("case5"), noise_pct=3.0, seed=11)
    est = make_estimator("ls", colored_residual_correction=False, jackknife_blocks=0).fit(rec)
    corrected = make_estimator("ls", jackknife_blocks=0).fit(rec)
    from flightid.coefficients import coefficient_table, regressor_table

    X, Y = regressor_table(rec), coefficient_table(rec)
    A = np.column_stack([np.ones(len(X)), X.to_numpy()])
    n, k = A.shape
    for c in ("Cy", "Cl", "Cn"):
        y = Y[c].to_numpy()
        theta = np.linalg.solve(A.T @ A, A.T @ y)
        res = y - A @ theta
        se = np.sqrt(np.diag(res @ res / (n - k) * np.linalg.inv(A.T @ A)))
        for j, x in enumerate(TERMS):
            assert est.value(f"{c}_{x}") == pytest.approx(theta[j], rel=1e-9, abs=1e-12)
            assert est.std(f"{c}_{x}") == pytest.approx(se[j], rel=1e-6)
            assert corrected.diagnostics["standard_errors"]["plain"][f"{c}_{x}"] == pytest.approx(se[j], rel=1e-6)
            assert se[j] * (1 - 1e-9) <= corrected.std(f"{c}_{x}") <= 1.1 * se[j]
        fit = est.fit[c]
        assert fit["R2"] == pytest.approx(1 - res @ res / np.sum((y - y.mean()) ** 2), rel=1e-9)
        assert fit["n"] == n
        assert abs(fit["lag1_autocorrelation"]) < 0.2  # white measurement noise


def _ar1(rng, rho, n):
    from scipy.signal import lfilter

    return lfilter([1.0], [1.0, -rho], rng.standard_normal(n)) * np.sqrt(1 - rho ** 2)


@pytest.mark.parametrize("rho", [0.0, 0.8, 0.95])
def test_colored_residual_std_matches_the_monte_carlo_spread(rho):
    """A regression with known truth, smooth regressors and AR(1) residuals: over 300 noise
    draws the corrected standard error is within 20 % of the estimates' spread; the plain one
    is not where the residuals are coloured, and with white residuals the two agree."""
    from flightid.estimators.least_squares import colored_covariance

    rng = np.random.default_rng(3)
    n = 600
    A = np.column_stack([np.ones(n), _ar1(rng, 0.95, n), _ar1(rng, 0.9, n)])
    P = np.linalg.inv(A.T @ A)
    values, plain, corrected = [], [], []
    for _ in range(300):
        y = A @ np.array([1.0, 2.0, -1.0]) + 0.1 * _ar1(rng, rho, n)
        theta = P @ A.T @ y
        res = y - A @ theta
        values.append(theta[1:])
        plain.append(np.sqrt(np.diag(res @ res / (n - 3) * P))[1:])
        corrected.append(np.sqrt(np.diag(colored_covariance(A, res, P)))[1:])
    spread = np.std(values, axis=0, ddof=1)
    ratio_corrected = np.mean(corrected, axis=0) / spread
    ratio_plain = np.mean(plain, axis=0) / spread
    assert np.all(np.abs(ratio_corrected - 1) < 0.2), ratio_corrected
    if rho:
        assert np.all(ratio_plain < 0.6), ratio_plain
    else:
        np.testing.assert_allclose(np.mean(corrected, axis=0), np.mean(plain, axis=0), rtol=0.03)


def test_colored_residual_correction_on_a_record_widens_the_stds():
    """AR(1) errors on a record's measured angular accelerations: the default ls stds of the
    moment derivatives widen beyond the plain ones; each record's residual is its own."""
    rec = simulate_lateral(preset("case5"), noise_pct=0.0)
    rng = np.random.default_rng(5)
    noisy = rec.copy()
    for ch in ("pdot", "rdot"):
        scale = 0.03 * float(np.std(rec.data[ch]))
        noisy.data[ch] = rec.data[ch] + scale * _ar1(rng, 0.95, len(rec))
    est = make_estimator("ls").fit(noisy)
    plain = est.diagnostics["standard_errors"]["plain"]
    assert all(est.std(p) > 2 * plain[p] for p in ("Cl_p", "Cl_da", "Cn_r", "Cn_dr"))
    assert est.std("Cy_beta") == pytest.approx(plain["Cy_beta"], rel=0.05)  # ay has no coloured error
    with pytest.raises(Exception, match="colored_residual_correction must be true or false"):
        make_estimator("ls", colored_residual_correction="yes")
    from flightid.report.tables import std_kind

    assert "coloured-residual corrected" in std_kind(est)[0]  # the report's std-kinds table says so
    assert "corrected" not in std_kind(make_estimator("ls", colored_residual_correction=False).fit(noisy))[0]


def test_cli_case5_independent_numpy_fit_within_0p1_percent(cli, tmp_path):
    """Acceptance: `flightid simulate --model lateral --case 5 -o x`; an equation-error fit of
    x.csv done here from its ay, pdot, rdot recovers the sidecar's truth within 0.1 %."""
    res = cli("simulate", "--model", "lateral", "--case", "5", "-o", "x", cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    data = pd.read_csv(tmp_path / "x.csv")
    meta = json.loads((tmp_path / "x.json").read_text())
    fitted = numpy_equation_error_fit(data, meta["aircraft"])
    assert_close_to_truth(fitted, meta["truth"], rel=1e-3)
    # and the truth is the ATTAS reference at 160 kn
    assert meta["truth"]["Cl_p"] == -0.978 and meta["truth"]["Cn_dr"] == -0.166


def test_cli_estimate_independent_simulator_noiseless_within_0p5_percent(cli, independent_files, tmp_path):
    """Acceptance: a record of another simulator (TestJet, non-zero Cy_0, Cl_0, Cn_0,
    accelerometer away from the CG, moment reference off the CG): all 18 within 0.5 %."""
    out = tmp_path / "est.json"
    res = cli("estimate", f"{independent_files}.csv", "--method", "ls", "-o", out, "--truth")
    assert res.returncode == 0, res.stderr
    est = Estimate.read(out)
    truth = json.loads(independent_files.with_suffix(".json").read_text())["truth"]
    assert all(truth[k] != 0 for k in ("Cy_0", "Cl_0", "Cn_0"))
    assert_close_to_truth(est.values(), truth, rel=5e-3)
    assert max(abs(est.value(k) / truth[k] - 1) for k in LATERAL_PARAMETERS) < 1e-9  # measured ~1e-13
    assert "Cl_p" in res.stdout and "truth" in res.stdout


def test_cli_estimate_independent_simulator_2pct_noise_within_3_sigma(cli, independent_record, tmp_path):
    noisy = add_noise(independent_record, 2.0, seed=5)
    stem = tmp_path / "testjet_2pct"
    independent_sim.write_record(noisy, stem)
    out = tmp_path / "est.json"
    res = cli("estimate", f"{stem}.csv", "-o", out)
    assert res.returncode == 0, res.stderr
    est = Estimate.read(out)
    truth = noisy.meta["truth"]
    z = {k: (est.value(k) - truth[k]) / est.std(k) for k in LATERAL_PARAMETERS}
    assert max(abs(v) for v in z.values()) < 3.0, z
    assert all(est.std(k) > 0 for k in LATERAL_PARAMETERS)


def test_independent_simulator_without_recorded_angular_accelerations():
    """pdot, rdot absent: the toolkit differentiates p and r. On smooth inputs the strong
    derivatives stay within 1 %."""
    pulses = [independent_sim.gaussian_pulse(2.0, 0.5, 0.03), independent_sim.gaussian_pulse(6.0, 0.6, -0.03),
              independent_sim.gaussian_pulse(9.0, 0.4, 0.02)]
    rec = independent_sim.independent_record(
        independent_sim.default_aircraft(), independent_sim.default_derivatives(),
        lambda t: (pulses[0](t) + pulses[2](t), pulses[1](t)), duration=12.0, dt=0.04,
        accel_position=ACCEL_POSITION, moment_reference=MOMENT_REFERENCE, include_accelerations=False)
    assert "pdot" not in rec.data
    est = LeastSquares().fit(rec)
    truth = rec.meta["truth"]
    for k in ("Cy_beta", "Cl_beta", "Cl_p", "Cl_r", "Cl_da", "Cn_beta", "Cn_r", "Cn_dr", "Cy_dr"):
        assert est.value(k) == pytest.approx(truth[k], rel=0.01), k


def test_flow_vane_ahead_of_the_cg():
    """beta measured by a vane 7.5 m ahead of the CG (exact local-flow kinematics in the
    independent simulator); the toolkit's linearised vane-to-CG correction keeps LS within
    0.2 % (measured 0.08 %); ignoring the vane position would not."""
    rec = independent_sim.independent_record(
        independent_sim.default_aircraft(), independent_sim.default_derivatives(), independent_inputs,
        accel_position=ACCEL_POSITION, flow_position=[7.5, 0.0, -0.4], pitch_rate_amplitude=0.01)
    truth = rec.meta["truth"]
    est = LeastSquares().fit(rec)
    assert max(abs(est.value(k) / truth[k] - 1) for k in LATERAL_PARAMETERS) < 2e-3
    ignored = rec.copy()
    del ignored.meta["sensors"]["flow_position"]
    bad = LeastSquares().fit(ignored)
    assert max(abs(bad.value(k) / truth[k] - 1) for k in LATERAL_PARAMETERS) > 0.05


def test_case4_identical_inputs_give_combinations_not_estimates(cli):
    rec = simulate_lateral(preset("case4"))
    est = LeastSquares().fit(rec)
    truth = rec.meta["truth"]
    for c in ("Cy", "Cl", "Cn"):
        for x in ("da", "dr"):
            assert est.parameters[f"{c}_{x}"]["identifiable"] is False
            assert est.std(f"{c}_{x}") is None
        combo = est.diagnostics["combinations"][f"{c}_da + {c}_dr"]
        assert combo["value"] == pytest.approx(truth[f"{c}_da"] + truth[f"{c}_dr"], abs=1e-9)
        for x in ("0", "beta", "p", "r"):  # the rest is still estimated, exactly
            assert est.identifiable(f"{c}_{x}")
            assert est.value(f"{c}_{x}") == pytest.approx(truth[f"{c}_{x}"], abs=1e-9)
    assert "Cl_da" in est.diagnostics["unidentifiable"]
    assert any("cannot be told apart" in w for w in est.warnings)


def test_case1_no_rudder_flags_rudder_derivatives():
    rec = simulate_lateral(preset("case1"))
    est = LeastSquares().fit(rec)
    truth = rec.meta["truth"]
    for c in ("Cy", "Cl", "Cn"):
        assert est.parameters[f"{c}_dr"]["identifiable"] is False
        assert est.std(f"{c}_dr") is None
        for x in ("0", "beta", "p", "r", "da"):
            assert est.identifiable(f"{c}_{x}")
            assert est.value(f"{c}_{x}") == pytest.approx(truth[f"{c}_{x}"], abs=1e-9)
    assert "not excited" in est.diagnostics["unidentifiable"]["Cn_dr"]
    assert "combinations" not in est.diagnostics


def test_case6_correlated_inputs_are_separable_with_a_warning():
    rec = simulate_lateral(preset("case6"))
    est = LeastSquares().fit(rec)
    truth = rec.meta["truth"]
    assert all(est.identifiable(k) for k in LATERAL_PARAMETERS)
    assert all(est.value(k) == pytest.approx(truth[k], abs=1e-8) for k in LATERAL_PARAMETERS)
    assert any("highly correlated" in w and "da" in w for w in est.warnings)


def test_several_records_are_fitted_together():
    """Case 1 has no rudder and case 4 moves it with the aileron; together they separate."""
    r1, r4 = simulate_lateral(preset("case1")), simulate_lateral(preset("case4"))
    est = LeastSquares().fit([r1, r4])
    assert all(est.identifiable(k) for k in LATERAL_PARAMETERS)
    for k in LATERAL_PARAMETERS:
        assert est.value(k) == pytest.approx(r1.meta["truth"][k], abs=1e-9), k
    assert est.record == ["case1", "case4"]
    assert est.diagnostics["samples"] == len(r1) + len(r4)


def test_estimate_round_trip(case5_record, tmp_path):
    est = LeastSquares().fit(case5_record)
    path = est.write(tmp_path / "e.json")
    back = Estimate.read(path)
    assert back.values() == pytest.approx(est.values())
    assert back.method == "ls"
    assert list(back.to_frame().index) == list(LATERAL_PARAMETERS)


# ---- the longitudinal axis (CONVENTIONS.md "Longitudinal") ----------------------------------
@pytest.fixture(scope="module")
def elv3211():
    """The JSBSim ATTAS flying the elevator 3-2-1-1 at 160 and 220 kn, noiseless."""
    from flightid.simulation.jsbsim import simulate_jsbsim

    return {kn: simulate_jsbsim(preset("elv3211"), kn) for kn in (160.0, 220.0)}


@pytest.fixture(scope="module")
def combined():
    from flightid.simulation.jsbsim import simulate_jsbsim

    return simulate_jsbsim(preset("combined"), 180.0)


def test_longitudinal_jsbsim_elv3211_at_two_speeds(elv3211):
    """Every longitudinal derivative of the JSBSim tables (the sidecar truth) from the
    accelerometers, rates and thrust; the axis chosen by what the record excites."""
    from flightid.records import LONGITUDINAL_PARAMETERS

    for kn, rec in elv3211.items():
        truth = rec.meta["truth"]
        est = LeastSquares().fit(rec)
        assert est.diagnostics["axis_selection"] == ("axis auto, by the controls each record moves (peak to peak within 10 s, above 0.5 deg and at least 0.5 of the other axis's): "
                                                     "elv3211: longitudinal (da, dr did not move; de moved 3.0 deg)")
        assert est.diagnostics["axes"] == ["longitudinal"]
        assert set(est.parameters) == set(LONGITUDINAL_PARAMETERS)
        assert set(est.fit) == {"CL", "CD", "Cm"}
        for k in LONGITUDINAL_PARAMETERS:
            # measured at most 1.4e-5 relative (CL_q and Cm_q at both speeds)
            assert est.value(k) == pytest.approx(truth[k], rel=1e-4), (kn, k)
            assert 0 < est.std(k) < 1e-5 * max(1.0, abs(truth[k])), (kn, k)
        for c, f in est.fit.items():
            assert f["R2"] > 1 - 1e-9 and f["n"] == len(rec), (kn, c)


def test_both_axes_at_once_on_the_combined_manoeuvre(combined):
    """Elevator, aileron and rudder one after the other: lateral and longitudinal parameters in
    one Estimate. The lateral truth is the JSBSim tables' at the trim speed; the elevator part
    changes the speed a little, hence the looser lateral margins."""
    from flightid.records import LONGITUDINAL_PARAMETERS

    truth = combined.meta["truth"]
    est = LeastSquares().fit(combined)
    assert est.diagnostics["axis_selection"] == ("axis auto, by the controls each record moves (peak to peak within 10 s, above 0.5 deg and at least 0.5 of the other axis's): "
                                                 "combined: lateral and longitudinal (da moved 4.0 deg, dr moved 4.0 deg; "
                                                 "de moved 3.0 deg)")
    assert set(est.parameters) == set(LATERAL_PARAMETERS) | set(LONGITUDINAL_PARAMETERS)
    assert set(est.fit) == {"Cy", "Cl", "Cn", "CL", "CD", "Cm"}
    for k in LONGITUDINAL_PARAMETERS:
        assert est.value(k) == pytest.approx(truth[k], rel=2e-5), k  # measured 1.2e-5 (Cm_q)
    # measured: Cy_beta 0.04 %, Cl_beta 0.08 %, Cl_p 0.08 %, Cl_da 0.08 %, Cn_beta 0.14 %,
    # Cn_r 0.25 %, Cn_dr 0.06 %
    for k in ("Cy_beta", "Cl_beta", "Cl_p", "Cl_da", "Cn_beta", "Cn_r", "Cn_dr"):
        assert est.value(k) == pytest.approx(truth[k], rel=5e-3), k
    assert est.diagnostics["axes"] == ["lateral", "longitudinal"]
    assert est.diagnostics["lateral"]["identifiability"]["condition_number"] > 1
    assert set(est.diagnostics["longitudinal"]["identifiability"]) == {"CL, Cm", "CD"}


def test_longitudinal_2pct_noise_within_3_reported_std(elv3211):
    """flightid.noise.add_noise at 2 %, four seeds at each speed: every estimate within 3 of
    its reported std of the truth, and the stds not inflated (RMS of error/std above 0.5).
    Measured over 10 seeds (tools/longitudinal_estimators.py): largest |error|/std 2.42 (CL_de,
    160 kn), RMS per parameter 0.66-1.39."""
    z = []
    for kn, rec in elv3211.items():
        truth = rec.meta["truth"]
        for seed in range(4):
            est = LeastSquares(axis="longitudinal").fit(add_noise(rec, 2.0, seed))
            z += [(est.value(k) - truth[k]) / est.std(k) for k in est.parameters]
    z = np.array(z)
    assert np.max(np.abs(z)) < 3.0
    assert 0.5 < np.sqrt(np.mean(z ** 2)) < 1.5


def test_axis_auto_picks_what_the_record_excites(case5_record, elv3211, combined):
    from flightid.models.axes import select_axes

    assert select_axes([case5_record]).axes == ("lateral",)
    assert select_axes([case5_record]).statement == ("axis auto, by the controls each record moves (peak to peak within 10 s, above 0.5 deg and at least 0.5 of the other axis's): "
                                                     "case5: lateral (da moved 4.0 deg, dr moved 4.0 deg; de did not move)")
    assert select_axes([elv3211[160.0]]).axes == ("longitudinal",)
    assert select_axes([combined]).axes == ("lateral", "longitudinal")
    both = select_axes([case5_record, elv3211[160.0]])  # each record on its own axis
    assert both.records == {"lateral": [case5_record], "longitudinal": [elv3211[160.0]]}
    est = LeastSquares().fit(case5_record)
    assert set(est.parameters) == set(LATERAL_PARAMETERS) and "case5: lateral" in est.diagnostics["axis_selection"]


def test_a_requested_axis_without_its_channels_is_one_line(elv3211, case5_record):
    from flightid.errors import FlightIDError
    from flightid.records import FlightRecord

    rec = elv3211[160.0]
    lon = FlightRecord(rec.data[["t", "V", "alpha", "q", "theta", "ax", "az", "de", "rho", "qbar", "h", "thrust"]],
                       rec.meta, "lon")
    with pytest.raises(FlightIDError, match=r"^lon: channels 'beta', 'p', 'r', 'da', 'dr', 'ay' missing, needed for the lateral axis$"):
        LeastSquares(axis="lateral").fit(lon)
    est = LeastSquares().fit(lon)  # auto: the longitudinal axis, saying why not the lateral one
    assert est.diagnostics["axis_selection"] == ("axis auto, by the controls each record moves (peak to peak within 10 s, above 0.5 deg and at least 0.5 of the other axis's): lon: longitudinal (lateral channels "
                                                 "'beta', 'p', 'r', 'da', 'dr', 'ay' missing; de moved 3.0 deg)")
    no_alpha = FlightRecord(case5_record.data.drop(columns=["alpha"]), case5_record.meta, "c5")
    with pytest.raises(FlightIDError, match=r"^c5: channel 'alpha' missing, needed for the longitudinal axis$"):
        LeastSquares(axis="both").fit(no_alpha)
    with pytest.raises(FlightIDError, match="axis must be one of auto, lateral, longitudinal, both"):
        make_estimator("ls", axis="pitch")
    still = LeastSquares().fit(FlightRecord(rec.data.assign(de=rec["de"][0]), rec.meta, "still"))
    assert "still: lateral (da, dr did not move; de did not move)" in still.diagnostics["axis_selection"]
    assert "still: no control moves by more than 0.5 deg (peak to peak within 10 s): fitted as lateral, to be diagnosed" in still.warnings
    assert not still.identifiable("Cl_da") and any("input da is not excited" in w for w in still.warnings)
    bare = lon.data.drop(columns=["alpha"])
    with pytest.raises(FlightIDError, match=r"^bare: channel 'alpha' missing, needed for the longitudinal axis "
                                            r"\(de moved 3.0 deg\)$"):
        LeastSquares().fit(FlightRecord(bare, rec.meta, "bare"))
    with pytest.raises(FlightIDError, match=r"^bare: neither axis can be estimated \(lateral channels 'beta', .*"
                                            r"longitudinal channel 'alpha' missing\)$"):
        LeastSquares().fit(FlightRecord(bare.assign(de=0.0), rec.meta, "bare"))


def test_longitudinal_regressor_options(elv3211):
    """regressors per coefficient: CD without alpha^2 fits worse; a lateral list leaves the
    longitudinal models alone."""
    from flightid.errors import FlightIDError

    rec = elv3211[220.0]
    est = LeastSquares(regressors={"CD": ["alpha", "de"]}).fit(rec)
    assert "CD_alpha2" not in est.parameters and est.fit["CD"]["R2"] < 1 - 1e-4
    assert est.value("Cm_q") == pytest.approx(-26.0, rel=1e-4)
    assert LeastSquares(regressors=["beta", "p", "r", "da"]).fit(rec).value("CD_alpha2") == pytest.approx(1.75, rel=1e-6)
    with pytest.raises(FlightIDError, match="unknown regressor 'gamma'"):
        LeastSquares(regressors={"Cm": ["alpha", "gamma"]}).fit(rec)
    with pytest.raises(FlightIDError, match="unknown coefficient 'Cz'"):
        LeastSquares(regressors={"Cz": ["alpha"]}).fit(rec)


def test_cli_estimate_longitudinal_in_process(elv3211, tmp_path, capsys):
    from flightid.cli import main

    stem = tmp_path / "elv"
    elv3211[160.0].write(stem)
    out = tmp_path / "est.json"
    assert main(["estimate", str(stem) + ".csv", "--method", "ls", "--axis", "longitudinal", "-o", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "axis longitudinal: longitudinal, as asked" in printed
    est = Estimate.read(out)
    assert est.options["axis"] == "longitudinal"
    assert est.value("Cm_q") == pytest.approx(-26.0, rel=1e-4) and est.value("CD_alpha2") == pytest.approx(1.75, rel=1e-4)
    assert main(["estimate", str(stem) + ".csv", "--axis", "lateral", "-o", str(tmp_path / "e2.json")]) == 0
    assert main(["estimate", str(stem) + ".csv", "--method", "delta-refined", "--axis", "sideways", "-o",
                 str(tmp_path / "e3.json")]) == 2
    assert capsys.readouterr().err.strip().splitlines()[-1] == \
        "flightid: error: axis must be one of auto, lateral, longitudinal, both; got 'sideways'"


def test_rates_differentiated_across_ideal_steps():
    """A record without pdot, rdot whose inputs step at sample instants (a simulator's held
    inputs): differentiating p and r across the kinks the steps put into them biased Cl_p by
    9.5 % (noiseless); differentiated stretch by stretch between the steps, every derivative
    is within 0.01 % (measured)."""
    ac, der = independent_sim.default_aircraft(), independent_sim.default_derivatives()

    def steps(t):
        da = -0.05 if 1 <= t < 3 else (0.05 if 3 <= t < 5 else 0.0)
        dr = 0.04 if 7 <= t < 9 else (-0.04 if 9 <= t < 11 else 0.0)
        return da, dr

    rec = independent_sim.independent_record(ac, der, steps, include_accelerations=False)
    est = LeastSquares().fit(rec)
    for name in LATERAL_PARAMETERS:
        if der[name]:
            assert est.value(name) == pytest.approx(der[name], rel=2e-4), name
