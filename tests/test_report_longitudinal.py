"""Reports of the longitudinal axis, beside the lateral one: estimates written by hand from the
JSBSim ATTAS truth (perturbed by known amounts, with stds) on an elevator 3-2-1-1 and on the
combined elevator-aileron-rudder record; the tables' errors against the known perturbations,
the model coefficients' fit, the CL-alpha line against CL_alpha, longitudinal-only records,
the output-error section's guard and the Delta method's histograms."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from flightid.coefficients import coefficient_table, regressor_table
from flightid.errors import FlightIDError
from flightid.manoeuvres import preset
from flightid.records import LATERAL_PARAMETERS, LONGITUDINAL_MODELS, LONGITUDINAL_PARAMETERS, Estimate, FlightRecord
from flightid.report import compare, load_reference
from flightid.report import figures as F
from flightid.report import sections as S
from flightid.report.axes import LATERAL, LONGITUDINAL, record_axes
from flightid.simulation.jsbsim import simulate_jsbsim
from flightid.units import DEG

#: Channels of a record that has only the longitudinal ones (no beta, p, r, ay, da, dr).
LONGITUDINAL_ONLY = ["t", "V", "alpha", "q", "theta", "ax", "az", "de", "rho", "qbar", "h", "thrust"]


@pytest.fixture(scope="module")
def elv3211():
    return simulate_jsbsim(preset("elv3211"), 160.0)


@pytest.fixture(scope="module")
def combined():
    return simulate_jsbsim(preset("combined"), 160.0)


def perturbation(name: str, truth: dict) -> float:
    """A known error per parameter: +3 % on even table positions, -2 % on odd ones, and an
    absolute 1e-3 on the offsets (whose truth may be 0)."""
    if name.endswith("_0"):
        return 1e-3
    k = (LATERAL_PARAMETERS + LONGITUDINAL_PARAMETERS).index(name)
    return (0.03 if k % 2 == 0 else -0.02) * truth[name]


def hand_estimate(method: str, record: FlightRecord, names, perturbed: bool = True, **kw) -> Estimate:
    truth = record.meta["truth"]
    params = {n: {"value": truth[n] + (perturbation(n, truth) if perturbed else 0.0),
                  "std": 0.01 * abs(truth[n]) + 1e-4} for n in names}
    return Estimate(method, params, record=record.name, **kw)


@pytest.mark.usefixtures("no_pixels")
def test_longitudinal_table_errors_are_the_known_perturbations(elv3211, tmp_path):
    rec, truth = elv3211, elv3211.meta["truth"]
    est = hand_estimate("ls", rec, LONGITUDINAL_PARAMETERS)
    res = compare({"ls": est}, truth=rec, records=[rec], output_dir=tmp_path / "rep", figures=False)
    assert list(res.table.index) == list(LONGITUDINAL_PARAMETERS)  # no lateral rows: none estimated
    for n in LONGITUDINAL_PARAMETERS:
        assert res.table.loc[n, "ls error"] == pytest.approx(perturbation(n, truth), rel=1e-9, abs=1e-15), n
        if not n.endswith("_0"):
            assert res.table.loc[n, "ls error %"] == pytest.approx(100 * perturbation(n, truth) / abs(truth[n]))
    md = res.markdown.read_text()
    derivs = md[md.index("Longitudinal derivatives (CL, CD, Cm)."):md.index("Longitudinal offsets C_0")]
    offsets = md[md.index("Longitudinal offsets C_0"):md.index("parameters.csv holds")]
    assert "| CL_alpha | +5.1000 | +4.9980 ± 0.0511 | -0.1020 (-2.0 %) |" in derivs  # CL_alpha: -2 %
    assert all(f"| {n} |" in offsets for n in ("CL_0", "CD_0", "Cm_0")) and "| CL_alpha |" not in offsets
    assert "Lateral derivatives" not in md
    # the offsets judged apart: |error| 1e-3 against 2 std (2 * (0.01 |truth| + 1e-4))
    within = sum(1e-3 <= 2 * (0.01 * abs(truth[n]) + 1e-4) for n in ("CL_0", "CD_0", "Cm_0"))
    assert res.summary.loc["ls", "offsets within 2 std"] == f"{within}/3"
    derivs_n = [n for n in LONGITUDINAL_PARAMETERS if not n.endswith("_0")]
    assert res.summary.loc["ls", "within 2 std"] == f"{sum(abs(perturbation(n, truth)) <= 2 * (0.01 * abs(truth[n]) + 1e-4) for n in derivs_n)}/9"
    assert res.summary.loc["ls", "median |error| %"] == pytest.approx(
        np.median([abs(100 * perturbation(n, truth) / truth[n]) for n in derivs_n]))


@pytest.mark.usefixtures("no_pixels")
def test_true_model_fits_the_noiseless_coefficients(combined, tmp_path):
    """The truth's own derivatives on the JSBSim record: R² of CL, CD, Cm and of Cy, Cl, Cn
    near 1 (the tables are the model), and the summary's R² the one recomputed here."""
    rec = combined
    est = hand_estimate("ls", rec, LATERAL_PARAMETERS + LONGITUDINAL_PARAMETERS, perturbed=False)
    res = compare({"truth model": est}, records=[rec], output_dir=tmp_path / "rep", figures=False)
    row = res.summary.loc["truth model"]
    for c in ("CL", "CD", "Cm"):
        assert row[f"R2 {c}"] > 1 - 1e-7, c  # measured 1 - 5e-13 (CL), 1 - 2e-15 (CD), 1 - 2e-9 (Cm)
    for c in ("Cy", "Cl", "Cn"):
        assert row[f"R2 {c}"] > 1 - 1e-6, c  # measured 1 - 3e-8
    Y, X = coefficient_table(rec, "longitudinal"), regressor_table(rec, axis="longitudinal")
    tr = rec.meta["truth"]
    model = tr["Cm_0"] + sum(tr[f"Cm_{x}"] * X[x] for x in LONGITUDINAL_MODELS["Cm"])
    r2 = 1 - np.sum((Y["Cm"] - model) ** 2) / np.sum((Y["Cm"] - Y["Cm"].mean()) ** 2)
    assert row["R2 Cm"] == pytest.approx(r2, rel=1e-12)
    md = res.markdown.read_text()
    assert "| R² Cy | R² Cl | R² Cn | R² CL | R² CD | R² Cm |" in md
    assert "Lateral derivatives (Cy, Cl, Cn)." in md and "Longitudinal derivatives (CL, CD, Cm)." in md


def test_alpha_lines_have_the_estimates_slopes(elv3211):
    """The CL and Cm lines drawn against alpha rise by the estimate's C_alpha per radian, CD's
    follows CD_alpha + 2 CD_alpha2 alpha; the truth's line runs through the truth's partial
    residuals (measured less the q and de terms' deviations from their means)."""
    rec, truth = elv3211, elv3211.meta["truth"]
    est = hand_estimate("ls", rec, LONGITUDINAL_PARAMETERS)
    X, Y = regressor_table(rec, axis="longitudinal"), coefficient_table(rec, "longitudinal")
    curves = {cv.coefficient: cv for cv in S.alpha_curves(X, Y, [("ls", est)], truth, "truth")}
    assert list(curves) == ["CL", "CD", "Cm"]
    for c in ("CL", "Cm"):
        cv = curves[c]
        slope = np.diff(cv.lines["ls"]) / np.diff(cv.grid)
        np.testing.assert_allclose(slope, est.value(f"{c}_alpha"), rtol=1e-9)
        assert set(cv.held) == {"q", "de"}
        assert cv.held["de"] == pytest.approx(np.mean(rec["de"]))
    cd = curves["CD"]
    mid = 0.5 * (cd.grid[1:] + cd.grid[:-1])
    np.testing.assert_allclose(np.diff(cd.lines["ls"]) / np.diff(cd.grid),
                               est.value("CD_alpha") + 2 * est.value("CD_alpha2") * mid, rtol=1e-9)
    for c, cv in curves.items():
        on_line = np.interp(cv.alpha, cv.grid, cv.base_line) if c != "CD" else (
            truth["CD_0"] + truth["CD_alpha"] * cv.alpha + truth["CD_alpha2"] * cv.alpha ** 2
            + truth["CD_de"] * np.mean(rec["de"]))
        span = np.ptp(cv.measured)
        truth_partial = cv.measured - sum(truth[f"{c}_{x}"] * (X[x] - X[x].mean()) for x in cv.held).to_numpy()
        assert np.max(np.abs(truth_partial - on_line)) < 1e-3 * span, c  # measured 1e-5 (Cm) of the span
    # the figure draws those lines: its CL panel's ls line, in degrees, has CL_alpha per radian
    fig = F.alpha_figure(list(curves.values()), F.colours(["ls"]), "truth", "t")
    line = next(ln for ln in fig.axes[0].get_lines() if ln.get_label().startswith("ls:"))
    x, y = line.get_data()
    assert (y[-1] - y[0]) / ((x[-1] - x[0]) * DEG) == pytest.approx(est.value("CL_alpha"), rel=1e-9)
    assert "α" in fig.axes[0].get_xlabel() and "[deg]" in fig.axes[0].get_xlabel()
    assert fig.axes[0].get_ylabel() == "CL [-]"
    F.png_bytes(fig)
    renderer = fig.canvas.get_renderer()
    for ax in fig.axes:  # legends beside the points, never over them
        assert ax.get_legend().get_window_extent(renderer).x0 >= ax.get_window_extent(renderer).x1 - 1


def test_an_estimate_without_offsets_is_drawn_through_its_points(elv3211):
    rec = elv3211
    est = hand_estimate("delta", rec, [n for n in LONGITUDINAL_PARAMETERS if not n.endswith("_0")], perturbed=False)
    X, Y = regressor_table(rec, axis="longitudinal"), coefficient_table(rec, "longitudinal")
    cv = S.alpha_curves(X, Y, [("d", est)], None, "truth")[0]
    assert cv.coefficient == "CL" and "no CL_0" in cv.slopes["d"]
    # the line through the points: at the measured alpha, it equals the partial residuals on average
    assert np.mean(cv.partial["d"] - np.interp(cv.alpha, cv.grid, cv.lines["d"])) == pytest.approx(0.0, abs=1e-12)


@pytest.mark.usefixtures("no_pixels")
def test_both_axes_in_one_report(combined, tmp_path):
    """An estimate of both axes and a longitudinal-only one on the combined record: both
    tables, every figure of each axis, file names that differ in more than case."""
    rec = combined
    both = hand_estimate("oem", rec, LATERAL_PARAMETERS + LONGITUDINAL_PARAMETERS)
    lon = hand_estimate("ls", rec, LONGITUDINAL_PARAMETERS)
    res = compare({"oem": both, "ls": lon}, truth=rec, records=[rec], output_dir=tmp_path / "rep")
    names = {f.name for f in res.figures}
    for n in ("parameters.png", "inputs_combined.png", "inputs_combined_longitudinal.png", "coefficients_combined.png",
              "coefficients_combined_longitudinal.png", "alpha_combined_longitudinal.png"):
        assert n in names, n
    assert len({n.lower() for n in names}) == len(names)
    assert list(res.table.index) == list(LATERAL_PARAMETERS + LONGITUDINAL_PARAMETERS)
    assert res.table.loc["Cl_p", "ls"] is None or pd.isna(res.table.loc["Cl_p", "ls"])
    assert res.table.loc["Cm_q", "oem error"] == pytest.approx(perturbation("Cm_q", rec.meta["truth"]))
    assert res.summary.loc["ls", "missing"] == 0  # it estimates one axis, all of it
    md = res.markdown.read_text()
    for head in ("Lateral derivatives (Cy, Cl, Cn).", "Lateral offsets C_0", "Longitudinal derivatives (CL, CD, Cm).",
                 "Longitudinal offsets C_0", "## Lift, drag and pitching moment against angle of attack"):
        assert head in md, head
    # 15 lateral + 9 longitudinal have a truth; Cn_da's is 0, below the relative-error floor
    assert "over the 23 derivatives whose |truth| ≥ 0.001 (of the 24 truth gives)" in md
    # ls estimates the 9 longitudinal ones only: its median is over those, and the footnote says so
    assert "a method's over those of them it estimates and determines: ls 9" in md and res.summary.loc["ls", "median over"] == 9
    assert "correlation of α and q c̄/(2V)" in md and "correlation of aileron and rudder" in md
    # oem's outputs of both axes simulated by the output-error module, each drawn
    assert {"output_fit_combined.png", "output_fit_combined_longitudinal.png"} <= names
    assert "combined, longitudinal outputs:" in md and "not drawn" not in md and not res.skipped
    assert "internal error" not in md


@pytest.mark.usefixtures("no_pixels")
def test_a_longitudinal_only_record(combined, tmp_path):
    """No beta, p, r, ay, da, dr: the report comes, with the longitudinal sections, the lateral
    ones omitted with a note naming what is missing."""
    full = combined.window(0.0, 7.5)  # the elevator part
    rec = FlightRecord(full.data[LONGITUDINAL_ONLY], full.meta, "lon")
    assert record_axes(rec)[0] == [LONGITUDINAL]
    both = hand_estimate("ls", rec, LATERAL_PARAMETERS + LONGITUDINAL_PARAMETERS, perturbed=False)
    res = compare({"ls": both}, truth=rec, records=[rec], output_dir=tmp_path / "rep")
    names = {f.name for f in res.figures}
    assert {"inputs_lon_longitudinal.png", "coefficients_lon_longitudinal.png", "alpha_lon_longitudinal.png"} <= names
    assert not {"inputs_lon.png", "coefficients_lon.png"} & names
    md = res.markdown.read_text()
    assert "Record lon has no beta, p, r, da, dr, ay: its lateral sections are omitted." in md
    assert res.summary.loc["ls", "R2 CL"] > 1 - 1e-6 and res.summary.loc["ls", "R2 CD"] > 1 - 1e-6
    assert res.summary.loc["ls", "R2 Cm"] > 0.99  # measured 0.9979: qdot differentiated from q, off at the steps
    assert pd.isna(res.summary.loc["ls", "R2 Cl"])
    assert not any("internal error" in n for n in res.skipped)


@pytest.mark.usefixtures("no_pixels")
def test_longitudinal_output_fit_table_from_the_simulation(elv3211, tmp_path, monkeypatch):
    """The section's numbers from a longitudinal simulation: a stand-in simulator that returns the
    measured outputs with known offsets gives those offsets as the rms residuals."""
    rec = elv3211
    offsets = {"V": 0.5, "alpha": 0.1 * DEG, "q": 0.2 * DEG, "theta": 0.3 * DEG, "ax": 0.05, "az": 0.1, "qdot": 1 * DEG}

    def stand_in(est, r):
        return pd.DataFrame({"t": r.t, **{c: r[c] + k for c, k in offsets.items()}})
    monkeypatch.setattr(S, "output_simulator", lambda axis: stand_in if axis is LONGITUDINAL else None)
    est = hand_estimate("oem", rec, LONGITUDINAL_PARAMETERS)
    res = compare({"oem": est}, records=[rec], output_dir=tmp_path / "rep")
    assert "output_fit_elv3211_longitudinal.png" in {f.name for f in res.figures}
    md = res.markdown.read_text()
    fit = md[md.index("## Output-error fit"):]
    rms = {o: float(x) for o, x in __import__("re").findall(r"\| oem \| (\w+) \| ([0-9.e+-]+) \|", fit)}
    shown = {c: k * F.CHANNEL_DISPLAY[c][2] for c, k in offsets.items()}
    assert rms == pytest.approx(shown, rel=1e-3)


@pytest.mark.usefixtures("no_pixels")
def test_delta_histograms_of_longitudinal_parameters(tmp_path):
    rng = np.random.default_rng(1)
    means = {"CL_alpha": 5.1, "CL_q": 6.0, "Cm_alpha": -1.1, "Cm_de": -1.5}
    per_point = {n: (m * (1 + 0.05 * rng.standard_normal(300))).tolist() for n, m in means.items()}
    est = Estimate("delta-paper", {n: {"value": float(np.mean(v)), "std": float(np.std(v))} for n, v in per_point.items()},
                   diagnostics={"mode": "paper", "per_point": per_point})
    res = compare([est], truth=means, output_dir=tmp_path / "rep")
    names = sorted(f.name for f in res.figures if f.name.startswith("delta"))
    assert names == ["delta_delta-paper_CL_longitudinal.png", "delta_delta-paper_Cm_longitudinal.png"]
    fig = F.delta_histograms({n: F.DeltaPanel(per_point[n], None, est.value(n), est.std(n)) for n in ("Cm_alpha", "Cm_de")},
                             means, "truth", "t")
    assert [ax.get_xlabel() for ax in fig.axes[:2]] == ["Cm_alpha [-]", "Cm_de [-]"]


def test_longitudinal_names_are_known_and_misspellings_refused(tmp_path):
    vals, _ = load_reference({"CL_alpha": 5.0, "Cm_q": -20.0, "Cm_alphadot": -5.0})
    assert vals == {"CL_alpha": 5.0, "Cm_q": -20.0, "Cm_alphadot": -5.0}
    with pytest.raises(FlightIDError, match="unknown parameter 'CL_alfa'.*did you mean 'CL_alpha'"):
        load_reference({"CL_alfa": 5.0})


@pytest.mark.usefixtures("no_pixels")
def test_optional_cm_alphadot_in_table_and_model(elv3211, tmp_path):
    rec, truth = elv3211, elv3211.meta["truth"]
    est = hand_estimate("ls", rec, LONGITUDINAL_PARAMETERS, perturbed=False)
    est.parameters["Cm_alphadot"] = {"value": -4.0, "std": 0.5}
    res = compare({"ls": est}, truth=rec, records=[rec], output_dir=tmp_path / "rep", figures=False)
    assert list(res.table.index)[-1] == "Cm_alphadot" and pd.isna(res.table.loc["Cm_alphadot", "truth"])
    X = regressor_table(rec, ("alphadot",), axis="longitudinal")
    M, missing = S.model_coefficients(est.parameters, X)
    plain, _ = S.model_coefficients({n: truth[n] for n in LONGITUDINAL_PARAMETERS}, X)
    assert missing == [] and list(M.columns) == ["CL", "CD", "Cm"]
    np.testing.assert_allclose(M["Cm"] - plain["Cm"], -4.0 * X["alphadot"], rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(M["CL"], plain["CL"], rtol=0, atol=0)
    # a lateral table has no longitudinal coefficient to give, and no lateral one from these parameters
    assert S.model_coefficients(est.parameters, regressor_table(rec))[0].columns.tolist() == []


def test_axes_are_the_contract_tables():
    assert LATERAL.parameters == LATERAL_PARAMETERS and LONGITUDINAL.parameters == LONGITUDINAL_PARAMETERS
    assert LONGITUDINAL.offsets == ("CL_0", "CD_0", "Cm_0")
    assert LONGITUDINAL.names("CD") == ("CD_0", "CD_alpha", "CD_alpha2", "CD_de")
    assert LONGITUDINAL.names("Cm")[-1] == "Cm_alphadot"


def test_campaign_figures_have_a_row_per_coefficient_of_both_axes():
    """A campaign's error panels: a row per coefficient the results carry, each regressor in its
    own column; the box of each panel is that parameter's errors."""
    from flightid.campaign.report import error_figure

    rng = np.random.default_rng(2)
    rows = pd.DataFrame([dict(method=m, parameter=p, identifiable=True, error=rng.normal(0.0, 0.01 + 0.001 * i),
                              std=0.01) for m in ("ls", "oem") for i, p in enumerate(LONGITUDINAL_PARAMETERS + ("Cl_p",))
                         for _ in range(20)])
    fig = error_figure(rows, ["ls", "oem"], "test")
    titles = [ax.get_title() for ax in fig.axes if ax.get_visible()]
    assert titles == ["Cl_0", "Cl_β", "Cl_p", "Cl_r", "Cl_δa", "Cl_δr", "CL_0", "CL_α", "CL_q", "CL_δe",
                      "CD_0", "CD_α", "CD_α²", "CD_δe", "Cm_0", "Cm_α", "Cm_q", "Cm_δe"]
    panel = next(ax for ax in fig.axes if ax.get_title() == "Cm_q")
    err = rows[(rows["parameter"] == "Cm_q") & (rows["method"] == "ls")]["error"]
    box = panel.patches[0].get_path().get_extents()
    assert box.y0 == pytest.approx(np.percentile(err, 25)) and box.y1 == pytest.approx(np.percentile(err, 75))


@pytest.mark.usefixtures("no_pixels")
def test_an_estimate_of_both_axes_keeps_each_axis_diagnostics_apart(tmp_path):
    """Diagnostics of an estimate of both axes hold one section per axis (``axes`` names them):
    the per-point estimates and the identifiability warnings of each reach the report."""
    rng = np.random.default_rng(3)
    lat = {"Cl_p": (-0.98 + 0.02 * rng.standard_normal(200)).tolist()}
    lon = {"Cm_q": (-26.0 + 0.5 * rng.standard_normal(200)).tolist()}
    params = {n: {"value": float(np.mean(v)), "std": float(np.std(v))} for n, v in {**lat, **lon}.items()}
    diag = {"axes": ["lateral", "longitudinal"], "mode": "paper",
            "lateral": {"per_point": lat, "identifiability": {"warnings": ["lateral: a warning"]}},
            "longitudinal": {"per_point": lon, "identifiability": {"warnings": ["longitudinal: a warning"]}}}
    res = compare([Estimate("delta-paper", params, diagnostics=diag)], truth={"Cl_p": -0.978, "Cm_q": -26.0},
                  output_dir=tmp_path / "rep")
    names = sorted(f.name for f in res.figures if f.name.startswith("delta"))
    assert names == ["delta_delta-paper_Cl.png", "delta_delta-paper_Cm_longitudinal.png"]
    assert any(w.endswith("lateral: a warning") for w in res.warnings)
    assert any(w.endswith("longitudinal: a warning") for w in res.warnings)


def test_inputs_figures_draw_every_control_once():
    """A control is drawn in its axis's inputs figure; in a report of one axis, the other
    axis's controls join it (the elevator beside aileron and rudder, as reports drew before)."""
    assert S.figure_controls(LATERAL, [LATERAL]) == ("da", "dr", "de")
    assert S.figure_controls(LATERAL, [LATERAL, LONGITUDINAL]) == ("da", "dr")
    assert S.figure_controls(LONGITUDINAL, [LATERAL, LONGITUDINAL]) == ("de",)
    assert S.figure_controls(LONGITUDINAL, [LONGITUDINAL]) == ("de", "da", "dr")


@pytest.mark.usefixtures("no_pixels")
def test_each_axis_is_drawn_on_the_records_it_was_fitted_on(elv3211, tmp_path):
    """ls with axis auto over an elevator and an aileron-rudder record fits the longitudinal
    axis on the first, the lateral on the second (diagnostics["axis_records"]): the report draws
    each axis's fit there only, and its R² in the summary is over those records alone."""
    from flightid.estimators import LeastSquares

    lateral = simulate_jsbsim(preset("case5"), 160.0)
    est = LeastSquares().fit([elv3211, lateral])
    assert est.diagnostics["axis_records"] == {"lateral": ["case5"], "longitudinal": ["elv3211"]}
    res = compare({"ls": est}, records=[elv3211, lateral], output_dir=tmp_path / "rep")
    names = {f.name for f in res.figures}
    assert {"coefficients_elv3211_longitudinal.png", "coefficients_case5.png"} <= names
    assert not {"coefficients_elv3211.png", "coefficients_case5_longitudinal.png"} & names
    assert {"inputs_elv3211_longitudinal.png", "inputs_case5.png"} <= names
    assert not {"inputs_elv3211.png", "inputs_case5_longitudinal.png"} & names
    alone = {**LeastSquares(axis="lateral").fit(lateral).fit, **LeastSquares(axis="longitudinal").fit(elv3211).fit}
    for c in ("Cy", "Cl", "Cn", "CL", "CD", "Cm"):
        assert res.summary.loc["ls", f"R2 {c}"] == pytest.approx(alone[c]["R2"], abs=1e-9), c
