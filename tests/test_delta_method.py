"""The Delta method against known truths: flightid's 3-DOF cases and an independent simulator."""

from __future__ import annotations

import numpy as np
import pytest

from flightid.errors import FlightIDError
from flightid.estimators import make_estimator
from flightid.estimators.delta_paper import PaperDelta
from flightid.estimators.delta_readout import local_curve, trimmed_statistics
from flightid.estimators.delta_refined import RefinedDelta
from flightid.report.tables import std_kind
from flightid.statistics import white_noise_std, with_structure_error
from flightid.manoeuvres import preset
from flightid.records import LATERAL_PARAMETERS, FlightRecord
from flightid.simulation.lateral import simulate_lateral

STRONG = ("Cl_p", "Cl_beta", "Cl_da", "Cn_r", "Cn_beta", "Cn_dr", "Cy_beta")
SLOPES = [p for p in LATERAL_PARAMETERS if not p.endswith("_0")]


def test_trimmed_statistics_drop_a_quarter_at_each_end():
    values = np.r_[np.arange(1.0, 9.0), 1000.0, -1000.0, 3.0, 4.0]  # 12 values, 3 dropped each end
    mean, std, lo, hi = trimmed_statistics(values)
    kept = np.sort(values)[3:9]
    assert mean == pytest.approx(kept.mean())
    assert std == pytest.approx(np.std(kept, ddof=1))
    assert (lo, hi) == (kept[0], kept[-1])


def test_local_curve_bins_by_equal_counts():
    by = np.linspace(-1, 1, 100)
    curve = local_curve(by, 3 * by ** 2, 4)
    assert curve["counts"] == [25, 25, 25, 25]
    assert curve["values"][0] > curve["values"][1] and curve["values"][3] > curve["values"][2]
    assert curve["centres"] == sorted(curve["centres"])


def test_white_noise_std_estimate():
    t = np.linspace(0, 15, 376)
    rng = np.random.default_rng(0)
    x = 0.02 * np.sin(2 * np.pi * 0.3 * t) + rng.normal(0, 0.001, t.size)
    assert white_noise_std(x) == pytest.approx(0.001, rel=0.2)
    assert white_noise_std(0.02 * np.sin(2 * np.pi * 0.3 * t)) < 1e-5


@pytest.fixture(scope="module")
def paper_case5(case5_record):
    return PaperDelta(seed=0).fit(case5_record)


def test_paper_mode_case5_in_the_papers_class(paper_case5, case5_record):
    truth = case5_record.meta["truth"]
    for p in SLOPES:
        v = paper_case5.value(p)
        if p in STRONG:
            # the bar is 20 %; measured at most 7.2 % (Cl_p)
            assert abs(v / truth[p] - 1) < 0.10, (p, v, truth[p])
        else:
            # measured (seed 0, 5000 epochs, output scaled to [0.4, 0.6]): Cy_r +0.041,
            # Cy_p +0.027, the others < 0.02; the paper's own case 5 had Cy_p -0.05, Cy_r -0.27
            assert abs(v - truth[p]) < 0.05, (p, v, truth[p])
    d = paper_case5.diagnostics
    assert d["mode"] == "paper" and d["settings"]["learning_rate"] == 0.3
    n = len(case5_record)
    assert len(d["per_point"]["Cl_p"]) == n
    lo, hi = d["trimmed_band"]["Cl_p"]
    pts = np.array(d["per_point"]["Cl_p"])
    assert np.mean((pts >= lo) & (pts <= hi)) == pytest.approx(0.5, abs=0.02)
    # the paper's std: the trimmed sample std of the per-point estimates
    assert paper_case5.std("Cl_p") == pytest.approx(trimmed_statistics(pts)[1])
    for c in ("Cy", "Cl", "Cn"):
        assert d["training"][c]["iterations"] == 5000 and d["training"][c]["mse"] < 1e-5  # the paper's 5000 epochs


def test_paper_mode_same_seed_same_numbers(case5_record):
    short = case5_record.window(0, 12)
    a = PaperDelta(seed=3, max_iterations=300).fit(short)
    b = PaperDelta(seed=3, max_iterations=300).fit(short)
    c = PaperDelta(seed=4, max_iterations=300).fit(short)
    assert a.parameters == b.parameters
    assert a.parameters != c.parameters


def test_refined_mode_noiseless_case5_within_one_percent(case5_record):
    est = RefinedDelta(ensemble=3).fit(case5_record)
    truth = case5_record.meta["truth"]
    for p in LATERAL_PARAMETERS:
        assert abs(est.value(p) - truth[p]) <= max(0.01 * abs(truth[p]), 0.002), (p, est.value(p), truth[p])
    assert est.diagnostics["regressor_smoothing"][0]["p"]["smoothed"] is False  # clean data untouched


def test_refined_mode_independent_simulator_record(independent_files):
    """A record from a simulator sharing no code with flightid, of an aircraft flightid has never
    seen (non-zero C_0, offset accelerometer and moment reference), read from its own files."""
    rec = FlightRecord.read(str(independent_files) + ".csv")
    est = RefinedDelta(ensemble=3).fit(rec)
    truth = rec.meta["truth"]
    for p in LATERAL_PARAMETERS:
        assert abs(est.value(p) - truth[p]) <= max(0.01 * abs(truth[p]), 0.002), (p, est.value(p), truth[p])
    assert est.value("Cl_0") == pytest.approx(truth["Cl_0"], abs=2e-4)


def test_case4_controls_flagged_and_sums_reported():
    rec = simulate_lateral(preset("case4"))
    truth = rec.meta["truth"]
    est = RefinedDelta(ensemble=2).fit(rec)
    for c in ("Cy", "Cl", "Cn"):
        assert est.parameters[f"{c}_da"]["identifiable"] is False
        assert est.parameters[f"{c}_dr"]["identifiable"] is False
        assert est.parameters[f"{c}_da"]["std"] is None
        assert "identifiable" not in est.parameters[f"{c}_beta"]
    combos = est.diagnostics["combinations"]
    assert combos["Cl_da + Cl_dr"]["value"] == pytest.approx(truth["Cl_da"] + truth["Cl_dr"], abs=0.003)
    assert combos["Cn_da + Cn_dr"]["value"] == pytest.approx(truth["Cn_da"] + truth["Cn_dr"], abs=0.003)
    assert "Cl_da" in est.diagnostics["unidentifiable"]
    assert any("cannot be told apart" in w for w in est.warnings)


def test_local_derivatives_follow_a_cubic_yaw_term():
    k = 300.0  # Cn += k beta^3: local dCn/dbeta = Cn_beta + 3 k beta^2
    rec = simulate_lateral(preset("case5"), nonlinear={"Cn_beta3": k})
    est = RefinedDelta(ensemble=2, local_by="beta").fit(rec)
    curve = est.diagnostics["local"]["Cn_beta"]
    assert curve["by"] == "beta" and sum(curve["counts"]) == len(rec)
    beta = rec["beta"]
    order = np.argsort(beta, kind="stable")
    truth_bins = [np.mean(0.281 + 3 * k * beta[g] ** 2) for g in np.array_split(order, 8)]
    values = np.array(curve["values"])
    # the outer bins (large |beta|) must show the steeper slope, the centre the linear one
    assert values[0] > values[3] + 0.1 and values[-1] > values[4] + 0.1
    # LOCAL_BINS (8) equal-count bins: the truth spans 0.28-0.67; measured within 0.07 of the
    # bin-averaged truth in the six inner bins, 0.13 in the outer two (the steepest, fewest large |beta|)
    error = np.abs(values - np.array(truth_bins))
    assert np.max(error[1:-1]) < 0.09 and np.max(error) < 0.16, error
    # the average alone would hide it: the curve spans far more than the reported std
    assert np.ptp(values) > 5 * est.std("Cn_beta")


def test_extra_inputs_reported_in_diagnostics(case5_record):
    est = RefinedDelta(ensemble=1, extra_inputs={"Cn": ("betadot",)}).fit(case5_record)
    assert "Cn_betadot" in est.diagnostics["extra_parameters"]
    assert "Cl_betadot" not in est.diagnostics["extra_parameters"]
    assert set(est.parameters) == set(LATERAL_PARAMETERS)


def test_bad_options_and_records(case5_record):
    # the constructor stores what it is given; fit and make_estimator check it, before any work
    assert PaperDelta(neurons=0).neurons == 0
    with pytest.raises(FlightIDError, match="neurons"):
        PaperDelta(neurons=0).fit(case5_record)
    with pytest.raises(FlightIDError, match="unknown delta-paper option 'mode'"):
        make_estimator("delta-paper", mode="paper")
    with pytest.raises(FlightIDError, match="fraction"):
        PaperDelta(delta=2.0).fit(case5_record)
    for method, bad, words in (("delta-paper", {"neurons": 0}, "neurons"), ("delta-refined", {"ensemble": 0}, "ensemble"),
                               ("delta-paper", {"trim": 0.5}, "trim"),
                               ("delta-refined", {"kinematics": "auto"}, "kinematics"),
                               ("delta-refined", {"extra_inputs": ("r",)}, "extra regressor"),
                               ("delta-paper", {"momentum": 1.5}, "momentum"), ("delta-oe", {"neurons": -1}, "neurons")):
        with pytest.raises(FlightIDError, match=words):
            make_estimator(method, **bad)
    with pytest.raises(FlightIDError, match="alpha"):
        RefinedDelta(ensemble=1, local_by="alpha").fit(
            FlightRecord(case5_record.data.drop(columns=["alpha"]), case5_record.meta, "noalpha"))
    broken = case5_record.data.copy()
    broken.loc[10, "beta"] = np.nan
    with pytest.raises(FlightIDError, match="NaN"):
        PaperDelta().fit(FlightRecord(broken, case5_record.meta, "nan"))


def test_identifiability_extensions_on_case4_and_case5():
    from flightid.coefficients import regressor_table
    from flightid.estimators.identifiability import diagnose

    d4 = diagnose(regressor_table(simulate_lateral(preset("case4"))))
    assert d4.variance_inflation["da"] == float("inf") and d4.variance_inflation["dr"] == float("inf")
    assert d4.groups and set(d4.groups[0]["members"]) == {"da", "dr"}
    dep = d4.near_dependencies[0]["direction"]
    assert abs(dep["da"]) == pytest.approx(1.0) and dep["da"] * dep["dr"] < 0  # da - dr is invisible
    assert d4.to_dict()["variance_inflation"]["da"] == float("inf")
    # conditioning of what is estimated (da + dr as one column), not of the singular raw set
    assert d4.condition_number_unmerged > 1e6 and d4.condition_number < 10  # measured 4.7
    assert not any("condition number" in w for w in d4.warnings)
    d5 = diagnose(regressor_table(simulate_lateral(preset("case5"))))
    assert max(d5.variance_inflation.values()) < 3 and not d5.near_dependencies and not d5.groups
    assert d5.condition_number == d5.condition_number_unmerged < 5  # measured 2.5


# ---- refined mode on noisy data: the kinematic smoother and the case-7 Monte Carlo ------------
def _smoother_inputs(rec):
    from flightid.coefficients import coefficient_table, regressor_table

    ac = rec.aircraft
    return regressor_table(rec)["beta"].to_numpy(), coefficient_table(rec)["Cy"].to_numpy() * rec["qbar"] * ac.S / ac.mass


def _low_band(x, dt, hz=1.0):
    """The part of x below ``hz`` (where the regressions' information lives)."""
    X = np.fft.rfft(x)
    X[np.fft.rfftfreq(len(x), dt) > hz] = 0.0
    return np.fft.irfft(X, len(x))


def test_kinematic_smoother_keeps_signals_and_removes_noise():
    from flightid.estimators.smoothers import kinematic_smoother

    clean = simulate_lateral(preset("case7"), noise_pct=0)
    noisy = simulate_lateral(preset("case7"), seed=1)
    sigma = {c: white_noise_std(noisy[c]) for c in ("beta", "p", "r", "phi", "psi", "pdot", "rdot", "ay")}
    beta, ay = _smoother_inputs(clean)
    out = kinematic_smoother(clean, beta, ay, sigma)
    # the 3-DOF model flies phi' = p: the likelihood picks that over the exact kinematics
    assert out["kinematics"]["chosen"] == "decoupled"
    assert set(out["relations"]) == {"p'", "r'", "phi'", "psi'", "beta'"}
    truth = {"beta": beta, **{c: clean[c] for c in ("p", "r", "pdot", "rdot")}}
    for c, x in truth.items():  # clean signals pass (measured: at most 0.25 % of the amplitude)
        assert np.max(np.abs(out["channels"][c] - x)) < 0.005 * np.max(np.abs(x)), c
    nb, nay = _smoother_inputs(noisy)
    out = kinematic_smoother(noisy, nb, nay, sigma)

    def ratio(c, band=False):
        raw = nb if c == "beta" else noisy[c]
        e, e_raw = out["channels"][c] - truth[c], raw - truth[c]
        if band:
            e, e_raw = _low_band(e, noisy.dt), _low_band(e_raw, noisy.dt)
        return np.std(e) / np.std(e_raw)

    # error std smoothed / raw, measured on seeds 1-3: beta 0.05-0.08, p 0.23-0.24, r 0.07;
    # rdot below 1 Hz 0.11-0.22 (heading and r); pdot 0.97-0.995 over the band (its gain lies
    # below the 0.5 Hz crossover with p, a small part of white noise)
    assert ratio("beta") < 0.15 and ratio("p") < 0.3 and ratio("r") < 0.12
    assert ratio("rdot", band=True) < 0.35 and ratio("pdot") < 1.0


def test_kinematic_smoother_exact_roll_kinematics_on_independent_record(independent_record):
    from flightid.estimators.smoothers import kinematic_smoother

    rec = independent_record  # phi' = p + tan(theta)(q sin(phi) + r cos(phi)), pitching
    beta, ay = _smoother_inputs(rec)
    sigma = {c: 0.01 * np.max(np.abs(x)) for c, x in (("beta", beta), ("ay", ay))}
    sigma.update({c: 0.01 * np.max(np.abs(rec[c])) for c in ("p", "r", "phi", "pdot", "rdot")})
    out = kinematic_smoother(rec, beta, ay, sigma)
    chi = out["kinematics"]["chi_square"]
    assert out["kinematics"]["chosen"] == "euler" and chi["decoupled"] > 10 * chi["euler"]
    for c in ("p", "r", "pdot", "rdot"):  # measured: < 0.12 % of the amplitude (rms)
        assert np.sqrt(np.mean((out["channels"][c] - rec[c]) ** 2)) < 0.003 * np.max(np.abs(rec[c])), c


def test_refined_mode_case7_removes_attenuation_with_honest_std():
    """8 noise seeds of case 7 (5 % noise): least squares on the raw regressors is pulled
    towards zero (Cl_p by ~0.09); refined mode is not, its bootstrap spread matches the values'
    spread, and its default std (the bootstrap widened to the block jackknife where significantly
    wider) is honest: RMS(error / std) measured 0.81 (the bootstrap's alone 1.31)."""
    from flightid.estimators.least_squares import LeastSquares

    names = ("Cl_p", "Cl_da", "Cn_r", "Cn_beta", "Cy_beta")
    vals, stds, ls, z = {p: [] for p in names}, {p: [] for p in names}, [], []
    truth = None
    for seed in range(8):
        rec = simulate_lateral(preset("case7"), seed=seed)
        truth = rec.meta["truth"]
        est = RefinedDelta(ensemble=6).fit(rec)
        for p in names:
            vals[p].append(est.value(p))
            stds[p].append(est.diagnostics["bootstrap_std"][p])
            z.append((est.value(p) - truth[p]) / est.std(p))
        ls.append(LeastSquares().fit(rec).value("Cl_p"))
    assert np.mean(ls) - truth["Cl_p"] > 0.06  # the attenuation (measured +0.09)
    for p in names:
        v = np.array(vals[p])
        spread = np.std(v, ddof=1)
        # measured (100 seeds): |bias| < 0.15 spread; mean std / spread 0.75-1.7
        assert abs(v.mean() - truth[p]) < 1.5 * spread, (p, v.mean() - truth[p], spread)
        assert 0.4 < np.mean(stds[p]) / spread < 2.5, (p, np.mean(stds[p]) / spread)
    assert abs(np.mean(vals["Cl_p"]) - truth["Cl_p"]) < 0.02
    assert 0.65 < np.sqrt(np.mean(np.square(z))) < 1.25


def test_refined_value_comes_from_the_unweighted_network(case5_record):
    short = case5_record.window(0, 12)
    one = RefinedDelta(ensemble=1).fit(short)
    four = RefinedDelta(ensemble=4).fit(short)
    for p in ("Cl_p", "Cn_beta", "Cl_0"):
        assert one.value(p) == four.value(p)  # same network, fitted to the data as they are
        assert one.std(p) == 0.0 and four.std(p) > 0.0  # spread of the bootstrap members


def test_refined_mode_reports_channels_inconsistent_with_the_kinematics():
    from flightid.sensors import apply_sensors

    base = simulate_lateral(preset("case7"), noise_pct=0)
    biased = apply_sensors(base, "default", seed=1)  # biases, scale errors, 0.12 s beta delay, 1 % noise
    est = RefinedDelta(ensemble=2).fit(biased)
    ks = est.diagnostics["regressor_smoothing"][0]["kinematic_smoother"]
    assert ks["chi_square_per_sample"] > 5  # measured 9.1
    assert any("disagree with the kinematics" in w for w in est.warnings)
    noisy = RefinedDelta(ensemble=2).fit(simulate_lateral(preset("case7"), seed=0))
    assert noisy.diagnostics["regressor_smoothing"][0]["kinematic_smoother"]["chi_square_per_sample"] < 1.5  # 0.78
    assert not any("kinematics" in w for w in noisy.warnings)


def test_one_estimator_per_delta_method_and_no_old_spellings():
    """The two Delta methods are two registry names; the former options (mode, training) and
    the old spellings (iterations, roll_kinematics) are one-line errors naming the known ones."""
    for method, bad in (("delta-paper", {"iterations": 300}), ("delta-refined", {"roll_kinematics": "euler"}),
                        ("delta-refined", {"training": "output-error"}), ("delta-paper", {"mode": "refined"})):
        with pytest.raises(FlightIDError, match=f"unknown {method} option '{next(iter(bad))}'"):
            make_estimator(method, **bad)
    with pytest.raises(FlightIDError, match="unknown method 'delta' .*delta-paper, delta-refined"):
        make_estimator("delta")


def test_cli_max_iterations(case5_record, tmp_path, capsys):
    from flightid.cli import main
    from flightid.records import Estimate

    csv, _ = case5_record.window(0, 6).write(tmp_path / "short")
    assert main(["estimate", str(csv), "--method", "delta-paper", "--max-iterations", "40", "-o",
                 str(tmp_path / "a.json")]) == 0
    new = Estimate.read(tmp_path / "a.json")
    assert new.method == "delta-paper"
    assert new.options["max_iterations"] == 40 and new.diagnostics["training"]["Cl"]["iterations"] == 40
    capsys.readouterr()
    assert main(["estimate", str(csv), "--method", "ls", "--max-iterations", "40", "-o", str(tmp_path / "c.json")]) == 2
    assert "--max-iterations does not apply to --method ls" in capsys.readouterr().err


def _bootstrap_only(est):
    """``est`` with its std the bootstrap's alone (no readout jackknife)."""
    est.jackknife_blocks = 0
    return est


def test_refined_std_is_the_spread_of_the_stored_bootstrap_members(case5_record):
    est = _bootstrap_only(RefinedDelta(ensemble=3)).fit(case5_record.window(0, 10))
    members = est.diagnostics["bootstrap"]["members"]
    assert set(members) == set(LATERAL_PARAMETERS)
    for p in LATERAL_PARAMETERS:
        assert len(members[p]) == 3 and est.std(p) == pytest.approx(np.std(members[p], ddof=1), rel=1e-12)
    assert "jackknife_std" not in est.diagnostics
    assert "bootstrap" not in RefinedDelta(ensemble=1).fit(case5_record.window(0, 10)).diagnostics


def test_refined_std_by_default_widened_to_the_block_jackknife(case5_record):
    """The bootstrap spread, replaced by the networks' block jackknife where significantly wider
    (statistics.with_structure_error, 16 blocks); the values are those without it."""
    rec = case5_record.window(0, 10)
    est = RefinedDelta(ensemble=3).fit(rec)
    plain = _bootstrap_only(RefinedDelta(ensemble=3)).fit(rec)
    d = est.diagnostics
    assert d["std_source"] == "max(block bootstrap, block jackknife)" and "block jackknife" in std_kind(est)[0]
    for p in LATERAL_PARAMETERS:
        assert est.value(p) == plain.value(p)
        boot, jk = d["bootstrap_std"][p], d["jackknife_std"][p]
        assert boot == pytest.approx(plain.std(p), rel=1e-12)
        assert est.std(p) == pytest.approx(float(with_structure_error(boot, jk, 16)), rel=1e-12)
    assert any(d["jackknife_std"][p] > d["bootstrap_std"][p] for p in LATERAL_PARAMETERS)
    bad = RefinedDelta()
    bad.jackknife_blocks = -1
    with pytest.raises(FlightIDError, match="jackknife_blocks"):
        bad.fit(rec)


# ---- the longitudinal axis ------------------------------------------------------------------
@pytest.fixture(scope="module")
def elv3211():
    """The JSBSim ATTAS flying the elevator 3-2-1-1 at 160 and 220 kn, noiseless."""
    from flightid.simulation.jsbsim import simulate_jsbsim

    return {kn: simulate_jsbsim(preset("elv3211"), kn) for kn in (160.0, 220.0)}


#: Measured relative errors of refined mode on the noiseless elv3211 (160 kn, 220 kn), %:
#: CL_alpha 0.018, 0.004; CL_q 0.54, 0.12; CL_de 0.70, 0.07; CD_alpha 0.11, 0.013; CD_alpha2 0.070,
#: 0.074; CD_de 0.025, 0.038; Cm_alpha, Cm_q, Cm_de, every _0 below 0.02.
REFINED_MARGIN = {"CL_q": 1e-2, "CL_de": 1e-2, "CD_alpha": 3e-3, "CD_alpha2": 2e-3, "CD_de": 1e-3}


@pytest.mark.slow
def test_refined_mode_longitudinal_jsbsim_within_one_percent(elv3211):
    from flightid.records import LONGITUDINAL_PARAMETERS

    for kn, rec in elv3211.items():
        truth = rec.meta["truth"]
        est = RefinedDelta().fit(rec)
        assert est.diagnostics["axes"] == ["longitudinal"] and "elv3211: longitudinal" in est.diagnostics["axis_selection"]
        assert set(est.parameters) == set(LONGITUDINAL_PARAMETERS) and set(est.fit) == {"CL", "CD", "Cm"}
        for k in LONGITUDINAL_PARAMETERS:
            assert est.value(k) == pytest.approx(truth[k], rel=REFINED_MARGIN.get(k, 5e-4)), (kn, k)
            assert est.std(k) > 0
        assert "regressor_smoothing" not in est.diagnostics or not any(
            "kinematic_smoother" in log for log in est.diagnostics["regressor_smoothing"])  # clean data untouched
    # the networks trained by output error (delta-oe; measured: all 12 within 0.5 %; CL_q -0.45 %,
    # where output error's own linear model is +3.4 % off at 25 Hz)
    from flightid.estimators.delta_oe import OutputErrorDelta

    est = OutputErrorDelta().fit(elv3211[160.0])
    assert est.method == "delta-oe" and est.diagnostics["training"] == "output error"
    truth = elv3211[160.0].meta["truth"]
    for k in LONGITUDINAL_PARAMETERS:
        assert est.value(k) == pytest.approx(truth[k], rel=1e-2), k


def test_paper_mode_longitudinal_jsbsim(elv3211):
    """The paper's network on the elevator 3-2-1-1 at 160 kn. Measured: CL_alpha +4.3 %, CL_q
    -12.6 %, CL_de -13.1 %, Cm_alpha +3.3 %, Cm_q +4.9 %, Cm_de +3.5 %, CD_0 +3.0 %, CD_de +2.8 %;
    CD_alpha (+60 %) and CD_alpha2 (-30 %) trade off along the nearly collinear alpha, alpha^2
    inputs, but the local slope they give, CD_alpha + 2 CD_alpha2 alpha at the mean alpha, is
    +3.3 % off."""
    from flightid.coefficients import regressor_table

    rec = elv3211[160.0]
    truth = rec.meta["truth"]
    est = PaperDelta().fit(rec)
    for k, rel in (("CL_alpha", 0.08), ("Cm_alpha", 0.06), ("Cm_q", 0.08), ("Cm_de", 0.06), ("CL_q", 0.2),
                   ("CL_de", 0.2), ("CD_0", 0.06), ("CD_de", 0.06)):
        assert est.value(k) == pytest.approx(truth[k], rel=rel), k
    alpha = regressor_table(rec, axis="longitudinal")["alpha"].mean()
    slope = est.value("CD_alpha") + 2 * est.value("CD_alpha2") * alpha
    assert slope == pytest.approx(truth["CD_alpha"] + 2 * truth["CD_alpha2"] * alpha, rel=0.06)
    assert est.value("CD_alpha2") == pytest.approx(truth["CD_alpha2"], rel=0.4)
    assert est.std("Cm_q") == pytest.approx(trimmed_statistics(est.diagnostics["per_point"]["Cm_q"])[1])


def test_refined_mode_both_axes_on_the_combined_manoeuvre():
    """Measured: longitudinal at most 0.03 % off; lateral Cy_beta 0.03 %, Cl_beta 0.11 %, Cl_p
    0.07 %, Cl_da 0.09 %, Cn_beta 0.12 %, Cn_r 0.23 %, Cn_dr 0.04 %."""
    from flightid.records import LONGITUDINAL_PARAMETERS
    from flightid.simulation.jsbsim import simulate_jsbsim

    rec = simulate_jsbsim(preset("combined"), 180.0)
    truth = rec.meta["truth"]
    est = RefinedDelta().fit(rec)
    assert set(est.parameters) == set(LATERAL_PARAMETERS) | set(LONGITUDINAL_PARAMETERS)
    assert set(est.fit) == {"Cy", "Cl", "Cn", "CL", "CD", "Cm"}
    for k in LONGITUDINAL_PARAMETERS:
        assert est.value(k) == pytest.approx(truth[k], rel=1e-3), k
    for k in STRONG:
        assert est.value(k) == pytest.approx(truth[k], rel=5e-3), k
    assert est.diagnostics["axes"] == ["lateral", "longitudinal"]
    assert "identifiability" in est.diagnostics["lateral"] and set(est.diagnostics["longitudinal"]["identifiability"]) == {"CL, Cm", "CD"}


def test_refined_mode_smooths_noisy_longitudinal_data(elv3211):
    """2 % noise (flightid.noise.add_noise, seed 0, 160 kn): the longitudinal smoother cuts
    the noise of the alpha and q regressors about fourfold (measured 4.6x, 4.0x) and with it
    the errors-in-variables bias: Cm_alpha -0.41 % (-1.02 % unsmoothed), Cm_q -0.18 % (-2.0 %),
    Cm_de -0.37 % (-0.63 %), CL_alpha +0.17 % (-0.32 %). Over 10 seeds (tools/
    longitudinal_estimators.py) the RMS error of Cm_alpha is 0.60 % against least squares' 0.80 %."""
    from flightid.coefficients import regressor_table
    from flightid.noise import add_noise

    clean = elv3211[160.0]
    rec = add_noise(clean, 2.0, 0)
    X0, Xn = regressor_table(clean, axis="longitudinal"), regressor_table(rec, axis="longitudinal")
    from flightid.estimators.smoothers import denoised_tables

    X, _, log = denoised_tables(rec, [], "longitudinal")
    assert log["kinematic_smoother"]["relations"] == ["alpha'", "q'", "theta'"]
    assert 0.8 < log["kinematic_smoother"]["chi_square_per_sample"] < 1.3  # white noise alone: measured 1.05
    for c in ("alpha", "q"):
        assert np.std(X[c] - X0[c]) < np.std(Xn[c] - X0[c]) / 3, c
    est = RefinedDelta().fit(rec)
    truth = clean.meta["truth"]
    for k, rel in (("Cm_alpha", 0.006), ("Cm_q", 0.004), ("Cm_de", 0.005), ("CL_alpha", 0.003)):
        assert est.value(k) == pytest.approx(truth[k], rel=rel), k
    unsmoothed = RefinedDelta(smoothing="none", ensemble=1).fit(rec)
    assert abs(unsmoothed.value("Cm_alpha") / truth["Cm_alpha"] - 1) > 0.008
    assert abs(unsmoothed.value("Cm_q") / truth["Cm_q"] - 1) > 0.015


def test_bootstrap_block_length_follows_the_residual_correlation():
    """Politis-White block length: about 2 samples for white noise, many for a strongly
    correlated residual, the longest allowed where the correlations cancel the long-run
    variance (a differenced white noise)."""
    from flightid.estimators.delta_refined import block_length

    rng = np.random.default_rng(3)
    white = rng.normal(size=2000)
    assert block_length(white, 25) <= 3
    ar = np.zeros(2000)
    for i in range(1, 2000):
        ar[i] = 0.9 * ar[i - 1] + white[i]
    # theory for AR(1) 0.9, circular bootstrap, n = 2000: 64 samples (estimated here: 47)
    assert 15 < block_length(ar, 100) < 100
    assert block_length(np.diff(white), 25) == 25


def test_auto_bootstrap_blocks_keep_the_value_and_give_a_std(case5_record):
    """With 1 % noise the residuals are nearly white, so block_seconds="auto" takes blocks of a
    few samples where the fixed blocks are 1 s: another spread, the same value. (On the noiseless
    record a residual's correlation can ask for the longest block, and the two then coincide.)"""
    from flightid.noise import add_noise

    short = add_noise(case5_record.window(0, 12), 1.0, 1)
    # the bootstrap's own std (the jackknife, the same for both, would cover the difference)
    fixed = _bootstrap_only(RefinedDelta(ensemble=3)).fit(short)
    auto = _bootstrap_only(RefinedDelta(ensemble=3, block_seconds="auto")).fit(short)
    for p in ("Cl_p", "Cn_beta"):
        assert auto.value(p) == fixed.value(p)  # the value network does not see the bootstrap
        assert auto.std(p) > 0 and auto.std(p) != fixed.std(p)
    with pytest.raises(FlightIDError, match="block_seconds"):
        RefinedDelta(block_seconds="long").fit(short)


def test_rate_integral_brings_cm_closer_to_the_truth_than_equation_error(independent_longitudinal):
    """Refined mode with rate_integral="auto" trains the Cm network on the measured pitch rate's
    integral beside the equation error on the measured qdot: on the independent light jet at 2 %
    noise its Cm derivatives are closer to the simulator's truth than equation error's.

    Tested on the networks' linear path (neurons=0), where either loss has one minimum: with a
    hidden layer the rate-integral loss has several, and which one a fit ends in follows the
    last bits of the data (a relative change of 1e-13 in q, qdot, alpha moved a seed's Cm_q by
    4 %), so a fixed set of seeds passed or failed with the floating-point rounding of the
    library build. Measured here (10 seeds): RMS error ratios rate integral / equation error
    0.61 (Cm_alpha), 0.82 (Cm_q), 0.79 (Cm_de), unchanged by that perturbation."""
    from flightid.noise import add_noise

    clean = independent_longitudinal
    truth = clean.meta["truth"]
    names = ("Cm_alpha", "Cm_q", "Cm_de")
    errors = {"off": [], "auto": []}
    for seed in range(10):
        rec = add_noise(clean, 2.0, seed)
        for choice in errors:
            est = RefinedDelta(axis="longitudinal", ensemble=1, neurons=0, rate_integral=choice).fit(rec)
            errors[choice].append([est.parameters[n]["value"] / truth[n] - 1 for n in names])
            assert ("rate_integral" in est.diagnostics) == (choice == "auto")
    rms = {k: np.sqrt(np.mean(np.square(v), axis=0)) for k, v in errors.items()}
    assert rms["auto"][0] < 0.7 * rms["off"][0], rms
    assert np.all(rms["auto"][1:] < 0.9 * rms["off"][1:]), rms
