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
from flightid.records import PARAMETERS, Estimate
from flightid.report import compare, load_reference, load_truth, model_coefficients
from flightid.report.tables import format_table, method_labels, parameter_table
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


def test_parameter_table_errors_match_independent_arithmetic(case5_files):
    _, rec, est = case5_files
    truth = rec.meta["truth"]
    df = parameter_table([est], truth=truth)
    assert list(df.index) == list(PARAMETERS)
    for p in PARAMETERS:
        v = est.parameters[p]["value"]
        assert df.loc[p, "ls"] == pytest.approx(v)
        assert df.loc[p, "ls error"] == pytest.approx(v - truth[p], abs=1e-15)
        if abs(truth[p]) >= 1e-3:
            assert df.loc[p, "ls error %"] == pytest.approx(100 * (v - truth[p]) / abs(truth[p]))
        else:
            assert pd.isna(df.loc[p, "ls error %"])


def test_labels_are_unique_and_format_table_lists_every_parameter():
    a = Estimate("delta", {"Cl_p": {"value": -0.9, "std": 0.01}}, diagnostics={"mode": "paper"})
    b = Estimate("delta", {"Cl_p": {"value": -0.95, "std": None}}, diagnostics={"mode": "paper"})
    c = Estimate("ls", {"Cl_p": {"value": -0.97, "std": 0.002}})
    assert method_labels([a, b, c]) == ["delta-paper", "delta-paper#2", "ls"]
    text = format_table([a, b, c], truth={"Cl_p": -0.978})
    for p in PARAMETERS:
        assert re.search(rf"^{p}\s", text, re.M), p
    assert "-0.9000 (0.0100)" in text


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
    assert list(csv.index) == list(PARAMETERS)
    assert csv.loc["Cl_p", "ls"] == pytest.approx(est.value("Cl_p"), rel=1e-5)
    md = (out / "report.md").read_text()
    for p in PARAMETERS:
        assert f"| {p} |" in md
    assert "![" in md and "(parameters.png)" in md
    # R^2 of the model coefficients, recomputed here
    Y, M = coefficient_table(rec), model_coefficients(est.parameters, regressor_table(rec))[0]
    r2 = 1 - np.sum((Y["Cl"] - M["Cl"]) ** 2) / np.sum((Y["Cl"] - Y["Cl"].mean()) ** 2)
    assert res.summary.loc["ls", "R2 Cl"] == pytest.approx(r2)
    assert r2 > 0.99


def test_refuses_to_overwrite_without_force(case5_files, tmp_path):
    d, _, _ = case5_files
    compare([d / "ls.json"], output_dir=tmp_path / "rep", figures=False)
    before = (tmp_path / "rep" / "report.md").stat().st_mtime_ns
    with pytest.raises(FlightIDError, match="exists; use --force"):
        compare([d / "ls.json"], output_dir=tmp_path / "rep", figures=False)
    assert (tmp_path / "rep" / "report.md").stat().st_mtime_ns == before
    res = compare([d / "ls.json"], output_dir=tmp_path / "rep", force=True, figures=False)
    assert res.figures == [] and "R² Cl" in res.markdown.read_text()


def test_hand_written_estimates_through_the_cli(case5_files, tmp_path, cli):
    """Estimates written by hand in the contract (method, parameters, values; no diagnostics)."""
    d, rec, _ = case5_files
    hand = {"method": "oem", "parameters": {"Cl_p": {"value": -0.95, "std": 0.01}, "Cn_r": -0.5,
                                            "Cn_beta": {"value": 0.28, "std": None}}}
    (tmp_path / "hand.json").write_text(json.dumps(hand))
    linked = {"method": "delta", "record": str(d / "case5.csv"),
              "parameters": {p: {"value": v} for p, v in rec.meta["truth"].items()}}
    (tmp_path / "linked.json").write_text(json.dumps(linked))
    (tmp_path / "ref.json").write_text(json.dumps({"Cl_p": -0.978, "Cn_r": -0.495}))
    r = cli("compare", tmp_path / "hand.json", tmp_path / "linked.json", "--reference", tmp_path / "ref.json",
            "-o", tmp_path / "rep")
    assert r.returncode == 0, r.stderr
    assert "Cl_p" in r.stdout and "reference" in r.stdout
    out = tmp_path / "rep"
    md = (out / "report.md").read_text()
    assert (out / "report.html").exists()
    assert "not estimated" in md                      # oem has 3 of 18
    assert "no per-point estimates" in md             # delta without diagnostics: histograms skipped
    assert (out / "coefficients_case5.png").exists()  # the linked record was found
    csv = pd.read_csv(out / "parameters.csv", index_col=0)
    assert csv.loc["Cl_p", "oem error"] == pytest.approx(-0.95 + 0.978)
    assert csv.loc["Cn_r", "oem"] == pytest.approx(-0.5)


def test_warnings_and_unidentifiable_parameters_reach_the_report(tmp_path):
    rec = simulate_lateral(preset("case4"), noise_pct=1.0, seed=1)  # identical aileron and rudder
    rec.meta["warnings"] = ["test warning from the record"]
    est = make_estimator("ls").fit(rec)
    assert est.diagnostics["warnings"]
    res = compare([est], truth=rec, records=[rec], output_dir=tmp_path / "rep",
                  notes=["[reconstruction] a stage warning"])
    md = (tmp_path / "rep" / "report.md").read_text()
    for w in est.diagnostics["warnings"]:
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
    est = Estimate("delta", {p: {"value": float(np.mean(v)), "std": 0.01} for p, v in per_point.items()},
                   diagnostics={"mode": "paper", "per_point": per_point, "trimmed_band": band})
    res = compare([est], truth={"Cl_p": -0.978, "Cl_r": 0.418}, output_dir=tmp_path / "rep")
    f = tmp_path / "rep" / "delta_delta-paper_Cl.png"
    assert f in res.figures and _png_ok(f)
    assert not any("Cy" in str(p.name) for p in res.figures if "delta" in p.name)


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


def test_missing_record_is_a_note_not_a_failure(tmp_path):
    est = Estimate("ls", {"Cl_p": {"value": -0.9, "std": 0.01}}, record="nowhere/gone.csv")
    res = compare([est], output_dir=tmp_path / "rep")
    assert any("not found" in n for n in res.skipped)
    assert (tmp_path / "rep" / "report.html").exists()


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
