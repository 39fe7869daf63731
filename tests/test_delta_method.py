"""The Delta method against known truths: flightid's 3-DOF cases and an independent simulator."""

from __future__ import annotations

import numpy as np
import pytest

from flightid.errors import FlightIDError
from flightid.estimators.delta_method import DeltaMethod, local_curve, trimmed_statistics, white_noise_std
from flightid.manoeuvres import preset
from flightid.records import FlightRecord, PARAMETERS
from flightid.simulation.lateral import simulate_lateral

STRONG = ("Cl_p", "Cl_beta", "Cl_da", "Cn_r", "Cn_beta", "Cn_dr", "Cy_beta")
SLOPES = [p for p in PARAMETERS if not p.endswith("_0")]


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
    return DeltaMethod(mode="paper", seed=0).fit(case5_record)


def test_paper_mode_case5_in_the_papers_class(paper_case5, case5_record):
    truth = case5_record.meta["truth"]
    for p in SLOPES:
        v = paper_case5.value(p)
        if p in STRONG:
            assert abs(v / truth[p] - 1) < 0.20, (p, v, truth[p])
        else:
            # measured: Cy_p +0.064, Cy_r +0.067 (the weak side-force derivatives), others < 0.02
            assert abs(v - truth[p]) < 0.08, (p, v, truth[p])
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
        assert 0 < d["fit"][c]["iterations"] <= 5000 and d["fit"][c]["mse"] < 1e-5


def test_paper_mode_same_seed_same_numbers(case5_record):
    short = case5_record.window(0, 12)
    a = DeltaMethod(seed=3, iterations=300).fit(short)
    b = DeltaMethod(seed=3, iterations=300).fit(short)
    c = DeltaMethod(seed=4, iterations=300).fit(short)
    assert a.parameters == b.parameters
    assert a.parameters != c.parameters


def test_refined_mode_noiseless_case5_within_one_percent(case5_record):
    est = DeltaMethod(mode="refined", ensemble=3).fit(case5_record)
    truth = case5_record.meta["truth"]
    for p in PARAMETERS:
        assert abs(est.value(p) - truth[p]) <= max(0.01 * abs(truth[p]), 0.002), (p, est.value(p), truth[p])
    assert est.diagnostics["regressor_smoothing"][0]["p"]["smoothed"] is False  # clean data untouched


def test_refined_mode_independent_simulator_record(independent_files):
    """A record from a simulator sharing no code with flightid, of an aircraft flightid has never
    seen (non-zero C_0, offset accelerometer and moment reference), read from its own files."""
    rec = FlightRecord.read(str(independent_files) + ".csv")
    est = DeltaMethod(mode="refined", ensemble=3).fit(rec)
    truth = rec.meta["truth"]
    for p in PARAMETERS:
        assert abs(est.value(p) - truth[p]) <= max(0.01 * abs(truth[p]), 0.002), (p, est.value(p), truth[p])
    assert est.value("Cl_0") == pytest.approx(truth["Cl_0"], abs=2e-4)


def test_case4_controls_flagged_and_sums_reported():
    rec = simulate_lateral(preset("case4"))
    truth = rec.meta["truth"]
    est = DeltaMethod(mode="refined", ensemble=2).fit(rec)
    for c in ("Cy", "Cl", "Cn"):
        assert est.parameters[f"{c}_da"]["identifiable"] is False
        assert est.parameters[f"{c}_dr"]["identifiable"] is False
        assert est.parameters[f"{c}_da"]["std"] is None
        assert "identifiable" not in est.parameters[f"{c}_beta"]
    combos = est.diagnostics["combinations"]
    assert combos["Cl_da + Cl_dr"]["value"] == pytest.approx(truth["Cl_da"] + truth["Cl_dr"], abs=0.003)
    assert combos["Cn_da + Cn_dr"]["value"] == pytest.approx(truth["Cn_da"] + truth["Cn_dr"], abs=0.003)
    assert "Cl_da" in est.diagnostics["unidentifiable"]
    assert any("cannot be told apart" in w for w in est.diagnostics["warnings"])


def test_local_derivatives_follow_a_cubic_yaw_term():
    k = 300.0  # Cn += k beta^3: local dCn/dbeta = Cn_beta + 3 k beta^2
    rec = simulate_lateral(preset("case5"), nonlinear={"Cn_beta3": k})
    est = DeltaMethod(mode="refined", ensemble=2, local_by="beta", local_bins=6).fit(rec)
    curve = est.diagnostics["local"]["Cn_beta"]
    assert curve["by"] == "beta" and sum(curve["counts"]) == len(rec)
    beta = rec["beta"]
    order = np.argsort(beta, kind="stable")
    truth_bins = [np.mean(0.281 + 3 * k * beta[g] ** 2) for g in np.array_split(order, 6)]
    values = np.array(curve["values"])
    # the outer bins (large |beta|) must show the steeper slope, the centre the linear one
    assert values[0] > values[2] + 0.1 and values[-1] > values[3] + 0.1
    # measured: within 0.09 of the bin-averaged truth in every bin (truth spans 0.28-0.59)
    assert np.max(np.abs(values - np.array(truth_bins))) < 0.12
    # the average alone would hide it: the curve spans far more than the reported std
    assert np.ptp(values) > 5 * est.std("Cn_beta")


def test_extra_inputs_reported_in_diagnostics(case5_record):
    est = DeltaMethod(mode="refined", ensemble=1, extra_inputs={"Cn": ("betadot",)}).fit(case5_record)
    assert "Cn_betadot" in est.diagnostics["extra_parameters"]
    assert "Cl_betadot" not in est.diagnostics["extra_parameters"]
    assert set(est.parameters) == set(PARAMETERS)


def test_bad_options_and_records(case5_record):
    with pytest.raises(FlightIDError, match="mode"):
        DeltaMethod(mode="magic")
    with pytest.raises(FlightIDError, match="fraction"):
        DeltaMethod(delta=2.0)
    with pytest.raises(FlightIDError):
        DeltaMethod(neurons=0)
    with pytest.raises(FlightIDError, match="alpha"):
        DeltaMethod(mode="refined", ensemble=1, local_by="alpha").fit(
            FlightRecord(case5_record.data.drop(columns=["alpha"]), case5_record.meta, "noalpha"))
    broken = case5_record.data.copy()
    broken.loc[10, "beta"] = np.nan
    with pytest.raises(FlightIDError, match="NaN"):
        DeltaMethod().fit(FlightRecord(broken, case5_record.meta, "nan"))


def test_identifiability_extensions_on_case4_and_case5():
    from flightid.coefficients import regressor_table
    from flightid.estimators.identifiability import diagnose

    d4 = diagnose(regressor_table(simulate_lateral(preset("case4"))))
    assert d4.variance_inflation["da"] == float("inf") and d4.variance_inflation["dr"] == float("inf")
    assert d4.groups and set(d4.groups[0]["members"]) == {"da", "dr"}
    dep = d4.near_dependencies[0]["direction"]
    assert abs(dep["da"]) == pytest.approx(1.0) and dep["da"] * dep["dr"] < 0  # da - dr is invisible
    assert d4.to_dict()["variance_inflation"]["da"] == float("inf")
    d5 = diagnose(regressor_table(simulate_lateral(preset("case5"))))
    assert max(d5.variance_inflation.values()) < 3 and not d5.near_dependencies and not d5.groups
