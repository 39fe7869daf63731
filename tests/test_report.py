"""Comparison reports: tables against independently computed errors, the files written, hand-written
estimates, warnings, overwrite protection, and the model curves against the simulator's own."""

from __future__ import annotations

import base64
import json
import re

import numpy as np
import pandas as pd
import pytest

from flightid.coefficients import coefficient_table, regressor_table
from flightid.errors import FlightIDError
from flightid.estimators import make_estimator
from flightid.manoeuvres import preset
from flightid.records import LATERAL_PARAMETERS, Estimate, method_labels
from flightid.report import compare, load_reference, load_truth, model_coefficients
from flightid.report.tables import format_table, parameter_table
from flightid.simulation.lateral import simulate_lateral

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def case5_files(tmp_path_factory):
    """A noisy 3-DOF case-5 record on disk and its least-squares estimate (record path set)."""
    d = tmp_path_factory.mktemp("case5")
    rec = simulate_lateral(preset("case5"), noise_pct=1.0, seed=3)
    rec.write(d / "case5")
    est = make_estimator("ls").fit(rec)
    est.record = str(d / "case5.csv")
    est.write(d / "ls.json")
    return d, rec, est


def _png_ok(path):
    data = path.read_bytes()
    return data[:8] == PNG_MAGIC and len(data) > 5000


@pytest.mark.usefixtures("no_pixels")
def test_parameter_table_errors_match_independent_arithmetic(case5_files):
    _, rec, est = case5_files
    truth = rec.meta["truth"]
    df = parameter_table([est], truth=truth)
    assert list(df.index) == list(LATERAL_PARAMETERS)
    for p in LATERAL_PARAMETERS:
        v = est.parameters[p]["value"]
        assert df.loc[p, "ls"] == pytest.approx(v)
        assert df.loc[p, "ls error"] == pytest.approx(v - truth[p], abs=1e-15)
        if abs(truth[p]) >= 1e-3:
            assert df.loc[p, "ls error %"] == pytest.approx(100 * (v - truth[p]) / abs(truth[p]))
        else:
            assert pd.isna(df.loc[p, "ls error %"])


@pytest.mark.usefixtures("no_pixels")
def test_labels_are_unique_and_format_table_lists_every_parameter():
    a = Estimate("delta-paper", {"Cl_p": {"value": -0.9, "std": 0.01}}, diagnostics={"mode": "paper"})
    b = Estimate("delta-paper", {"Cl_p": {"value": -0.95, "std": None}}, diagnostics={"mode": "paper"})
    c = Estimate("ls", {"Cl_p": {"value": -0.97, "std": 0.002}})
    assert method_labels([a, b, c]) == ["delta-paper", "delta-paper#2", "ls"]
    text = format_table([a, b, c], truth={"Cl_p": -0.978})
    for p in LATERAL_PARAMETERS:
        assert re.search(rf"^{p}\s", text, re.M), p
    assert "-0.9000 (0.0100)" in text


@pytest.mark.usefixtures("no_pixels")
def test_model_coefficients_with_true_parameters_reproduce_the_simulation():
    """On a noiseless 3-DOF record, the linear model with the true derivatives must equal the
    coefficients computed from the accelerations (eq. 3): two independent routes."""
    rec = simulate_lateral(preset("case6"))
    model, missing = model_coefficients(rec.meta["truth"], regressor_table(rec))
    measured = coefficient_table(rec)
    assert missing == []
    for c in ("Cy", "Cl", "Cn"):
        scale = np.max(np.abs(measured[c]))
        assert np.max(np.abs(model[c] - measured[c])) < 2e-3 * scale, c


@pytest.mark.usefixtures("no_pixels")
def test_model_coefficients_of_a_partial_estimate():
    X = pd.DataFrame({"beta": [0.1, 0.0], "p": [0.0, 0.2], "r": [0.0, 0.0], "da": [0.0, 0.0], "dr": [0.0, 0.01]})
    model, missing = model_coefficients({"Cl_p": -1.0, "Cl_0": 0.5, "Cl_dr": {"value": 2.0}}, X)
    assert list(model.columns) == ["Cl"]  # nothing about Cy or Cn: no curve for them
    assert model["Cl"].tolist() == pytest.approx([0.5, 0.5 - 0.2 + 0.02])
    assert set(missing) == {"Cl_beta", "Cl_r", "Cl_da"}


def test_report_files_and_self_contained_html(case5_files, tmp_path):
    d, rec, est = case5_files
    res = compare([d / "ls.json"], truth=d / "case5.json", output_dir=tmp_path / "rep")
    out = tmp_path / "rep"
    for name in ("report.md", "report.html", "parameters.csv", "summary.csv", "parameters.png",
                 "inputs_case5.png", "coefficients_case5.png"):
        assert (out / name).exists(), name
    for f in res.figures:
        assert _png_ok(f), f
    html = (out / "report.html").read_text()
    # every figure embedded, nothing linked from outside
    assert html.count("data:image/png;base64,") == len(res.figures)
    assert not re.search(r'src="(?!data:)', html)
    first = re.search(r"data:image/png;base64,([A-Za-z0-9+/=]+)", html).group(1)
    assert base64.b64decode(first)[:8] == PNG_MAGIC
    csv = pd.read_csv(out / "parameters.csv", index_col=0)
    assert list(csv.index) == list(LATERAL_PARAMETERS)
    assert csv.loc["Cl_p", "ls"] == pytest.approx(est.value("Cl_p"), rel=1e-5)
    md = (out / "report.md").read_text()
    for p in LATERAL_PARAMETERS:
        assert f"| {p} |" in md
    assert "![" in md and "(parameters.png)" in md
    # R^2 of the model coefficients, recomputed here
    Y, M = coefficient_table(rec), model_coefficients(est.parameters, regressor_table(rec))[0]
    r2 = 1 - np.sum((Y["Cl"] - M["Cl"]) ** 2) / np.sum((Y["Cl"] - Y["Cl"].mean()) ** 2)
    assert res.summary.loc["ls", "R2 Cl"] == pytest.approx(r2)
    assert r2 > 0.99


@pytest.mark.usefixtures("no_pixels")
def test_refuses_to_overwrite_without_force(case5_files, tmp_path):
    d, _, _ = case5_files
    compare([d / "ls.json"], output_dir=tmp_path / "rep", figures=False)
    before = (tmp_path / "rep" / "report.md").stat().st_mtime_ns
    with pytest.raises(FlightIDError, match="exists; use --force"):
        compare([d / "ls.json"], output_dir=tmp_path / "rep", figures=False)
    assert (tmp_path / "rep" / "report.md").stat().st_mtime_ns == before
    res = compare([d / "ls.json"], output_dir=tmp_path / "rep", force=True, figures=False)
    assert res.figures == [] and "R² Cl" in res.markdown.read_text()


@pytest.mark.usefixtures("no_pixels")
def test_hand_written_estimates_through_the_cli(case5_files, tmp_path, capsys):
    """Estimates written by hand in the contract (method, parameters, values; no diagnostics)."""
    d, rec, _ = case5_files
    hand = {"method": "oem", "parameters": {"Cl_p": {"value": -0.95, "std": 0.01}, "Cn_r": -0.5,
                                            "Cn_beta": {"value": 0.28, "std": None}}}
    (tmp_path / "hand.json").write_text(json.dumps(hand))
    linked = {"method": "delta-paper", "record": str(d / "case5.csv"),
              "parameters": {p: {"value": v} for p, v in rec.meta["truth"].items()}}
    (tmp_path / "linked.json").write_text(json.dumps(linked))
    (tmp_path / "ref.json").write_text(json.dumps({"Cl_p": -0.978, "Cn_r": -0.495}))
    from flightid.cli import main

    code = main(["compare", str(tmp_path / "hand.json"), str(tmp_path / "linked.json"), "--reference",
                 str(tmp_path / "ref.json"), "-o", str(tmp_path / "rep")])
    out = capsys.readouterr()
    assert code == 0, out.err
    assert "Cl_p" in out.out and "reference" in out.out and "internal error" not in out.err
    assert re.search(r"^Cl_p\s+-0\.9780\s+-0\.9500 \(0\.0100\)", out.out, re.M)
    out = tmp_path / "rep"
    md = (out / "report.md").read_text()
    assert (out / "report.html").exists()
    assert "not estimated" in md                      # oem has 3 of 18
    assert "no per-point estimates" in md             # delta without diagnostics: histograms skipped
    assert (out / "coefficients_case5.png").exists()  # the linked record was found
    csv = pd.read_csv(out / "parameters.csv", index_col=0)
    assert csv.loc["Cl_p", "oem error"] == pytest.approx(-0.95 + 0.978)
    assert csv.loc["Cn_r", "oem"] == pytest.approx(-0.5)


@pytest.mark.usefixtures("no_pixels")
def test_warnings_and_unidentifiable_parameters_reach_the_report(tmp_path):
    rec = simulate_lateral(preset("case4"), noise_pct=1.0, seed=1)  # identical aileron and rudder
    rec.meta["warnings"] = ["test warning from the record"]
    est = make_estimator("ls").fit(rec)
    assert est.warnings
    res = compare([est], truth=rec, records=[rec], output_dir=tmp_path / "rep",
                  notes=["[reconstruction] a stage warning"])
    md = (tmp_path / "rep" / "report.md").read_text()
    for w in est.warnings:
        assert w in md
    assert "test warning from the record" in md and "a stage warning" in md
    assert " * |" in md and "not identifiable" in md
    text = format_table([est], truth=rec.meta["truth"])
    assert re.search(r"^Cl_da .*\*$", text, re.M) and re.search(r"^Cl_p .* $", text, re.M)
    assert "cannot be told apart" in md
    assert any(w.startswith("[reconstruction]") for w in res.warnings)
    # the inputs figure's diagnosis states the aileron-rudder correlation
    assert re.search(r"correlation of aileron and rudder: \+1\.000", md)


def test_delta_histograms_from_per_point_diagnostics(tmp_path):
    rng = np.random.default_rng(0)
    per_point = {p: (-0.98 + 0.02 * rng.standard_normal(300)).tolist() for p in ("Cl_p", "Cl_r", "Cl_beta")}
    per_point["Cl_r"] = (0.41 + 0.01 * rng.standard_normal(300)).tolist()
    band = {p: [float(np.percentile(v, 25)), float(np.percentile(v, 75))] for p, v in per_point.items()}
    est = Estimate("delta-paper", {p: {"value": float(np.mean(v)), "std": 0.01} for p, v in per_point.items()},
                   diagnostics={"mode": "paper", "per_point": per_point, "trimmed_band": band})
    res = compare([est], truth={"Cl_p": -0.978, "Cl_r": 0.418}, output_dir=tmp_path / "rep")
    f = tmp_path / "rep" / "delta_delta-paper_Cl.png"
    assert f in res.figures and _png_ok(f)
    assert not any("Cy" in str(p.name) for p in res.figures if "delta" in p.name)


@pytest.mark.usefixtures("no_pixels")
def test_truth_and_reference_loading(case5_files, tmp_path):
    d, rec, est = case5_files
    assert load_truth(d / "case5.json") == pytest.approx(rec.meta["truth"])
    assert load_truth(d / "case5.csv") == pytest.approx(rec.meta["truth"])
    with pytest.raises(FlightIDError, match="no 'truth'"):
        load_truth(d / "ls.json")
    vals, label = load_reference(d / "ls.json")
    assert label == "ls" and vals["Cl_p"] == pytest.approx(est.value("Cl_p"))
    (tmp_path / "bad.json").write_text(json.dumps({"Cl_p": "x"}))
    with pytest.raises(FlightIDError, match="not a reference"):
        load_reference(tmp_path / "bad.json")


@pytest.mark.usefixtures("no_pixels")
def test_missing_record_is_a_note_not_a_failure(tmp_path):
    est = Estimate("ls", {"Cl_p": {"value": -0.9, "std": 0.01}}, record="nowhere/gone.csv")
    res = compare([est], output_dir=tmp_path / "rep")
    assert any("not found" in n for n in res.skipped)
    assert (tmp_path / "rep" / "report.html").exists()


@pytest.mark.usefixtures("no_pixels")
def test_output_error_fit_with_true_parameters(tmp_path):
    """The output-error model with the true derivatives must reproduce the 3-DOF simulation's
    outputs (a different implementation of the same equations)."""
    pytest.importorskip("flightid.estimators.output_error", reason="output-error module not available")
    rec = simulate_lateral(preset("case5"))
    est = Estimate("oem", {p: {"value": v, "std": None} for p, v in rec.meta["truth"].items()})
    res = compare([est], records=[rec], output_dir=tmp_path / "rep")
    assert (tmp_path / "rep" / "output_fit_case5.png").exists()
    md = (tmp_path / "rep" / "report.md").read_text()
    fit = md[md.index("## Output-error fit"):]
    r2 = {o: float(x) for o, x in re.findall(r"\| oem \| (\w+) \| [^|]+ \| [^|]+ \| ([0-9.]+) \|", fit)}
    assert set(r2) >= {"beta", "p", "r", "phi", "ay"}
    assert min(r2.values()) > 0.99, r2
    assert not res.skipped


# ---- the report says what is true ---------------------------------------------------------------
from types import SimpleNamespace  # noqa: E402

from flightid.aircraft import ATTAS_REFERENCE_DERIVATIVES  # noqa: E402
from flightid.cli import main  # noqa: E402
from flightid.report import figures as F  # noqa: E402
from flightid.report.comparison import collect  # noqa: E402
from flightid.records import unique_labels  # noqa: E402
from flightid.report.formatting import fmt_std  # noqa: E402
from flightid.report.sections import record_description  # noqa: E402


@pytest.mark.usefixtures("no_pixels")
def test_tiny_stds_print_in_scientific_notation_everywhere(tmp_path):
    assert fmt_std(3.93e-05) == "3.9e-05" and fmt_std(0.0037) == "0.0037" and fmt_std(0.0) == "0"
    est = Estimate("ls", {"Cy_0": {"value": -0.0023, "std": 3.93e-05}, "Cl_p": {"value": -0.97, "std": 0.0035}})
    text = format_table([est])
    assert "(3.9e-05)" in text and "(0.0000)" not in text and "(0.0035)" in text
    compare({"ls": est}, output_dir=tmp_path / "rep", figures=False)
    md = (tmp_path / "rep" / "report.md").read_text()
    assert "± 3.9e-05" in md and "± 0.0000" not in md


@pytest.mark.usefixtures("no_pixels")
def test_one_label_deduplication():
    assert unique_labels(["a", "b", "a", "a"]) == ["a", "b", "a#2", "a#3"]


@pytest.mark.usefixtures("no_pixels")
def test_method_colours_do_not_depend_on_the_column_order():
    one = F.colours(["ls", "oem", "delta-paper", "delta-refined"])
    two = F.colours(["delta-refined", "oem", "ls", "delta-paper"])
    assert one == two
    assert len(set(one.values())) == 4
    # a method shown under the user's label keeps its method's colour
    a = Estimate("ls", {"Cl_p": {"value": -0.9, "std": 0.01}})
    b = Estimate("delta-refined", {"Cl_p": {"value": -0.9, "std": 0.01}}, diagnostics={"mode": "refined"})
    c1 = collect({"least squares": a, "Delta": b}).colour
    c2 = collect({"Delta": b, "least squares": a}).colour
    assert c1 == c2 and c1["least squares"] == one["ls"] and c1["Delta"] == one["delta-refined"]
    # two estimates of one method still get two colours, the same ones in either order
    d = F.colours(["ls", "ls again"], ["ls", "ls"])
    assert d["ls"] != d["ls again"] and F.colours(["ls again", "ls"], ["ls", "ls"])["ls again"] != one["ls"]


@pytest.mark.parametrize("entry, named", [({"Cl_pp": {"value": -0.9}}, "'Cl_pp'"),
                                          ({"Cl_p": {"value": "-0.9"}}, "'Cl_p'"),
                                          ({"Cl_p": "abc"}, "'Cl_p'"),
                                          ({"Cl_p": {"value": -0.9, "std": "small"}}, "'Cl_p'")])
@pytest.mark.usefixtures("no_pixels")
def test_bad_hand_written_estimate_is_refused_in_one_line(tmp_path, capsys, entry, named):
    (tmp_path / "bad.json").write_text(json.dumps({"method": "mine", "parameters": entry}))
    assert main(["compare", str(tmp_path / "bad.json"), "-o", str(tmp_path / "rep")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and named in err[0] and "internal error" not in err[0], err
    assert not (tmp_path / "rep").exists()
    if "Cl_pp" in named:
        assert "did you mean 'Cl_p'" in err[0]


@pytest.mark.usefixtures("no_pixels")
def test_misspelt_reference_name_is_refused(tmp_path):
    with pytest.raises(FlightIDError, match="unknown parameter 'Cn_rr'"):
        load_reference({"Cn_rr": -0.5})


def _linear_attas(kts):
    w = (kts - 160.0) / (250.0 - 160.0)
    lo, hi = ATTAS_REFERENCE_DERIVATIVES[160.0], ATTAS_REFERENCE_DERIVATIVES[250.0]
    return {k: lo[k] + w * (hi[k] - lo[k]) for k in lo}


@pytest.mark.usefixtures("no_pixels")
def test_builtin_reference_is_interpolated_to_the_records_speed(tmp_path):
    rec = simulate_lateral(preset("case5"), speed_kts=200.0)
    est = make_estimator("ls").fit(rec)
    res = compare({"ls": est}, reference=ATTAS_REFERENCE_DERIVATIVES[160.0], records=[rec],
                  output_dir=tmp_path / "rep", figures=False)
    csv = pd.read_csv(tmp_path / "rep" / "parameters.csv", index_col=0)
    eas = float(np.mean(rec["V"] * np.sqrt(rec["rho"] / 1.225))) / (1852.0 / 3600.0)
    assert eas == pytest.approx(200.0, abs=0.1)
    expected = _linear_attas(eas)
    for p in LATERAL_PARAMETERS:
        assert res.table.loc[p, "reference"] == pytest.approx(expected[p], abs=1e-9), p
        assert csv.loc[p, "reference"] == pytest.approx(expected[p], rel=1e-5, abs=1e-9), p
    assert csv.loc["Cl_r", "reference"] != pytest.approx(ATTAS_REFERENCE_DERIVATIVES[160.0]["Cl_r"], abs=1e-3)
    md = res.markdown.read_text()
    assert "interpolated linearly between the 160 and 250 kn tables" in md and "200.0 kn" in md
    # the estimates from a 200 kn record are close to the 200 kn reference, not to the 160 kn one
    assert abs(res.table.loc["Cl_r", "ls error"]) < 0.01


@pytest.mark.usefixtures("no_pixels")
def test_reference_outside_the_tables_says_the_conditions_differ(tmp_path):
    rec = simulate_lateral(preset("case5"), speed_kts=130.0)
    est = make_estimator("ls").fit(rec)
    res = compare({"ls": est}, reference=ATTAS_REFERENCE_DERIVATIVES[160.0], records=[rec],
                  output_dir=tmp_path / "rep", figures=False)
    md = res.markdown.read_text()
    assert "compares different flight conditions" in md and "130.0 kn EAS" in md
    assert res.table.loc["Cl_p", "reference"] == ATTAS_REFERENCE_DERIVATIVES[160.0]["Cl_p"]


@pytest.mark.usefixtures("no_pixels")
def test_flight_condition_of_record_and_truth_in_the_markdown(tmp_path):
    rec = simulate_lateral(preset("case5"), speed_kts=200.0, altitude_ft=10000.0)
    est = make_estimator("ls").fit(rec)
    compare({"ls": est}, truth=rec, records=[rec], output_dir=tmp_path / "rep", figures=False)
    md = (tmp_path / "rep" / "report.md").read_text()
    sec = md[md.index("## Flight condition"):md.index("## Parameter estimates")]
    row = next(line for line in sec.splitlines() if line.startswith("| record case5"))
    cells = [c.strip() for c in row.strip("|").split("|")]
    V = rec.meta["condition"]["V"]  # the simulator's trim TAS
    h = 10000.0 * 0.3048
    mach = V / np.sqrt(1.4 * 287.053 * (288.15 - 0.0065 * h))  # ISA speed of sound
    assert cells[1].startswith(f"{V:.1f} m/s")
    assert cells[2].startswith("200.0")
    assert cells[3] == "10,000" and cells[4] == f"{mach:.3f}" and cells[5] == "17,631"
    assert "| truth (case5: trim condition) |" in sec


@pytest.mark.usefixtures("no_pixels")
def test_offsets_are_judged_apart_in_summary_and_table(case5_files, tmp_path):
    d, rec, est = case5_files
    truth = rec.meta["truth"]
    res = compare({"ls": est}, truth=truth, output_dir=tmp_path / "rep", figures=False)

    def within(names):
        ok = [p for p in names if est.std(p)]
        return f"{sum(abs(est.value(p) - truth[p]) <= 2 * est.std(p) for p in ok)}/{len(ok)}"
    offsets = ["Cy_0", "Cl_0", "Cn_0"]
    derivs = [p for p in LATERAL_PARAMETERS if p not in offsets]
    assert res.summary.loc["ls", "within 2 std"] == within(derivs)
    assert res.summary.loc["ls", "offsets within 2 std"] == within(offsets)
    rel = [abs(100 * (est.value(p) - truth[p]) / truth[p]) for p in derivs if abs(truth[p]) >= 1e-3]
    assert res.summary.loc["ls", "median |error| %"] == pytest.approx(np.median(rel))
    md = res.markdown.read_text()
    offset_table = md[md.index("Lateral offsets C_0"):]
    assert all(f"| {p} |" in offset_table for p in offsets)
    assert "| Cl_p |" not in offset_table.split("\n\n")[1]
    csv = pd.read_csv(tmp_path / "rep" / "parameters.csv", index_col=0)
    assert "ls identifiable" in csv and not any(c.endswith(" ok") for c in csv.columns)


@pytest.mark.usefixtures("no_pixels")
def test_std_is_named_by_method_in_the_table(tmp_path):
    ests = {"ls": Estimate("ls", {"Cl_p": {"value": -0.9, "std": 0.01}}),
            "oem": Estimate("oem", {"Cl_p": {"value": -0.9, "std": 0.01}}),
            "dp": Estimate("delta-paper", {"Cl_p": {"value": -0.9, "std": 0.01}}, diagnostics={"mode": "paper"}),
            "dr": Estimate("delta-refined", {"Cl_p": {"value": -0.9, "std": 0.01}}, diagnostics={"mode": "refined"})}
    md = compare(ests, output_dir=tmp_path / "rep", figures=False).markdown.read_text()
    for head in ("ls value ± std error", "oem value ± CR bound", "dp value ± trimmed std", "dr value ± bootstrap std"):
        assert head in md, head
    assert "trimmed sample standard deviation" not in md


def _refined_delta(members: bool):
    rng = np.random.default_rng(1)
    # Refined mode: the gradients of a near-linear network agree to ~1e-10 over the points.
    per_point = {p: (v + 1e-11 * rng.standard_normal(200)).tolist()
                 for p, v in (("Cl_p", -0.977), ("Cl_r", 0.42), ("Cl_beta", -0.126))}
    boot = {p: (np.mean(v) + 0.002 * rng.standard_normal(8)).tolist() for p, v in per_point.items()}
    diag = {"mode": "refined", "per_point": per_point,
            "trimmed_band": {p: [min(v), max(v)] for p, v in per_point.items()}}
    if members:
        diag["bootstrap"] = boot
    params = {p: {"value": float(np.mean(v)), "std": float(np.std(boot[p], ddof=1))} for p, v in per_point.items()}
    return Estimate("delta-refined", params, diagnostics=diag)


def test_refined_delta_draws_no_histogram_of_rounding_noise():
    est = _refined_delta(members=False)
    d = est.diagnostics
    panels = {n: F.DeltaPanel(d["per_point"][n], d["trimmed_band"][n], est.value(n), est.std(n), None, "bootstrap std")
              for n in d["per_point"]}
    assert {F.panel_kind(p) for p in panels.values()} == {"line"}
    fig = F.delta_histograms(panels, {"Cl_p": -0.978}, "truth", "refined")
    F.png_bytes(fig)
    for ax in [a for a in fig.axes if a.get_visible()]:
        assert ax.xaxis.get_major_formatter().get_offset() == ""   # no offset printed over the label
        lo, hi = ax.get_xlim()
        assert hi - lo > 1e-4                                        # not a 1e-11 wide axis
        assert not [p for p in ax.patches if p.get_height() > 0 and p.get_width() < 1e-9]
    with_members = {n: F.DeltaPanel(p.points, p.band, p.value, p.std, _refined_delta(True).diagnostics["bootstrap"][n],
                                    "bootstrap std") for n, p in panels.items()}
    assert {F.panel_kind(p) for p in with_members.values()} == {"members"}
    paper = F.DeltaPanel((-0.98 + 0.02 * np.random.default_rng(0).standard_normal(300)).tolist(), [-0.99, -0.97],
                         -0.98, 0.01, None, "trimmed std")
    assert F.panel_kind(paper) == "points"


@pytest.mark.usefixtures("no_pixels")
def test_refined_delta_report_draws_the_bootstrap_members(tmp_path):
    res = compare({"delta-refined": _refined_delta(members=True)}, truth={"Cl_p": -0.978}, output_dir=tmp_path / "rep")
    assert (tmp_path / "rep" / "delta_delta-refined_Cl.png") in res.figures
    md = res.markdown.read_text()
    assert "the bootstrap networks' values, whose spread is the std" in md
    res = compare({"delta-refined": _refined_delta(members=False)}, output_dir=tmp_path / "rep2")
    assert "does not store the bootstrap networks' values" in res.markdown.read_text()


@pytest.mark.usefixtures("no_pixels")
def test_no_self_contradiction_in_the_warnings(tmp_path):
    a = simulate_lateral(preset("case5"), noise_pct=1.0, seed=1)
    b = simulate_lateral(preset("case6"), noise_pct=1.0, seed=2)
    b.name = "case6"
    for r in (a, b):
        r.meta["reconstruction"] = {"method": "ml"}  # these records went through a reconstruction
    advice = "case5: the measured channels disagree with the kinematics: errors remain; reconstruct the flight path first"
    est = make_estimator("ls").fit([a, b])
    est.warnings = list(est.warnings) + [advice]
    recon = SimpleNamespace(bias={"ay": 0.01}, scale={}, delay={}, std={"bias": {"ay": 0.001}},
                            warnings=["innovations inconsistent", "second recon warning"])
    res = compare({"ls": est}, records=[a, b], reconstruction=recon, output_dir=tmp_path / "rep", figures=False)
    md = res.markdown.read_text()
    assert "reconstruct the flight path first" not in md and "went through left them" in md
    assert "no warnings" not in md.lower()
    assert "3 warnings from the stages of this reduction" in md
    assert "[reconstruction] innovations inconsistent" in md
    assert "## Data-compatibility check (flight-path reconstruction)" in md and "| bias ay |" in md
    # without a reconstruction the advice stands
    c = simulate_lateral(preset("case5"), noise_pct=1.0, seed=1)
    est2 = make_estimator("ls").fit(c)
    est2.warnings = [advice]
    md = compare({"ls": est2}, records=[c], output_dir=tmp_path / "rep2", figures=False).markdown.read_text()
    assert "reconstruct the flight path first" in md


@pytest.mark.usefixtures("no_pixels")
def test_one_end_time_per_window():
    rec = simulate_lateral(preset("case5")).window(1.0, 9.0)
    rec.meta["source"] = "ATTAS flight record; part 1 of 2 (t = 0-19.84 s)"
    line = record_description(rec, "case5")
    assert f"t = 1–{rec.t[-1]:g} s" in line
    assert "of which this record is the window" in line
    whole = simulate_lateral(preset("case5"))
    whole.meta["source"] = f"part 1 of 1 (t = 0-{whole.t[-1]:g} s)"
    assert "window" not in record_description(whole, "case5")


def test_legends_sit_outside_the_curves(case5_files):
    _, rec, est = case5_files
    X, Y = regressor_table(rec), coefficient_table(rec)
    models = {"ls": model_coefficients(est.parameters, X)[0]}
    fig = F.coefficient_figure(rec.t, Y, models, F.colours(["ls"]), "t")
    F.png_bytes(fig)
    renderer = fig.canvas.get_renderer()
    for ax in fig.axes:
        leg = ax.get_legend()
        assert leg is not None
        lb, ab = leg.get_window_extent(renderer), ax.get_window_extent(renderer)
        assert lb.x0 >= ab.x1 - 1, "legend overlaps the axes"


@pytest.mark.usefixtures("no_pixels")
def test_compare_takes_label_result_dict_and_the_list_form(case5_files, tmp_path):
    d, _, est = case5_files
    res = compare({"least squares": est, "from file": d / "ls.json"}, output_dir=tmp_path / "rep", figures=False)
    assert res.labels == ["least squares", "from file"]
    assert res.table.loc["Cl_p", "from file"] == pytest.approx(res.table.loc["Cl_p", "least squares"])
    assert compare([est, est], output_dir=tmp_path / "rep2", figures=False).labels == ["ls", "ls#2"]


@pytest.mark.usefixtures("no_pixels")
def test_a_record_that_left_its_trim_condition_says_so(tmp_path):
    rec = simulate_lateral(preset("case5"))
    rec.meta["condition"] = dict(rec.meta["condition"], speed_kts=150.0)  # the truth's trim: 150 kn
    est = make_estimator("ls").fit(rec)
    md = compare({"ls": est}, truth=rec, records=[rec], output_dir=tmp_path / "rep", figures=False).markdown.read_text()
    assert "flew away from the trim condition its truth belongs to (160.0 kn EAS against 150.0 kn)" in md
    rec2 = simulate_lateral(preset("case5"))
    md = compare({"ls": make_estimator("ls").fit(rec2)}, truth=rec2, records=[rec2], output_dir=tmp_path / "rep2",
                 figures=False).markdown.read_text()
    assert "flew away" not in md
    # A sidecar whose truth is stated along the record's own condition (JSBSim's truth_spread):
    # no trim-condition note, only the derivatives withheld for varying too much.
    rec.meta.update(truth_spread={k: [v, v] for k, v in rec.meta["truth"].items()}, truth_withheld=["Cn_p"])
    md = compare({"ls": est}, truth=rec, records=[rec], output_dir=tmp_path / "rep3", figures=False).markdown.read_text()
    assert "flew away" not in md and "no single true value for Cn_p" in md


@pytest.mark.usefixtures("no_pixels")
def test_reconstruction_section_lists_misalignment_against_the_simulated_truth():
    from types import SimpleNamespace

    from flightid.report.reconstruction import reconstruction_section

    rec = simulate_lateral(preset("case5"))
    rec.meta["sensor_truth"] = {"bias": {"p": 0.001}, "gyro_misalignment": [0.0, 0.0, 0.0087]}
    recon = SimpleNamespace(bias={"p": 0.0011}, scale={}, delay={}, held={"misalignment_accel_phi": "not identifiable"},
                            misalignment={"gyro_psi": 0.0090, "accel_phi": 0.0},
                            std={"bias": {"p": 1e-4}, "misalignment": {"gyro_psi": 3e-4}}, estimation={})
    rows = {r[0]: r for r in reconstruction_section(recon, [rec]).blocks[-1].rows}
    assert rows["misalignment gyro_psi"][1] == "rad"
    assert float(rows["misalignment gyro_psi"][4]) == pytest.approx(0.0087)
    assert float(rows["misalignment gyro_psi"][5]) == pytest.approx(0.0003, abs=1e-9)
    assert rows["misalignment accel_phi"][2].endswith("(held)") and rows["misalignment accel_phi"][5] == "–"
    assert float(rows["bias p"][5]) == pytest.approx(1e-4, abs=1e-9)


@pytest.mark.usefixtures("no_pixels")
def test_the_report_knows_the_contract_names_in_table_order():
    """The report's axis tables give exactly the contract's parameter names (records.KNOWN_PARAMETERS)."""
    from flightid.records import KNOWN_PARAMETERS
    from flightid.report.axes import REPORT_AXES

    assert tuple(n for a in REPORT_AXES for n in a.known) == KNOWN_PARAMETERS
    assert KNOWN_PARAMETERS[-1] == "Cm_alphadot" and len(set(KNOWN_PARAMETERS)) == len(KNOWN_PARAMETERS)
