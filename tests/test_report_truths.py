"""A report that says only what is true: the console's reference is the report's, the
disagreement causes name only terms of the parameter's own model, a comparison of estimates
without records leaves the record-based evidence out and says so, wide tables scroll and print."""

from __future__ import annotations

import contextlib
import io
import json
from types import SimpleNamespace

import pytest

from flightid.aircraft import ATTAS_REFERENCE_DERIVATIVES
from flightid.estimators import make_estimator
from flightid.manoeuvres import preset
from flightid.records import Estimate
from flightid.report import compare


@pytest.fixture(scope="module")
def elevator():
    """The JSBSim ATTAS's elevator 3-2-1-1 at 160 kn (alpha and alpha² correlate 0.99) and its
    least-squares estimate."""
    from flightid.simulation.jsbsim import simulate_jsbsim

    rec = simulate_jsbsim(preset("elv3211"), 160.0)
    return rec, make_estimator("ls").fit(rec)


def _shifted(est, name, stds):
    out = Estimate.from_dict(est.to_dict())
    out.method = "shifted"
    out.parameters[name]["value"] += stds * est.std(name)
    return out


def test_console_reference_is_the_reports(tmp_path):
    """A record flown at 197 kn against the built-in 160 kn table: the console prints the table
    interpolated to 197 kn, as the report does."""
    from flightid.runs.run import RunResult, print_result
    from flightid.simulation.lateral import simulate_lateral

    rec = simulate_lateral(preset("case5"), speed_kts=197.0)
    est = make_estimator("ls").fit(rec)
    table = ATTAS_REFERENCE_DERIVATIVES[160.0]
    report = compare({"ls": est}, reference=table, records=[rec], output_dir=tmp_path / "r", figures=False)
    config = SimpleNamespace(reference={"values": table, "label": "attas-160"})
    result = RunResult(config, tmp_path, [rec], [rec], [est], ["ls"], report)
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        print_result(result)
    row = next(line for line in out.getvalue().splitlines() if line.startswith("Cy_r "))
    printed = float(row.split()[1])
    assert printed == pytest.approx(report.table.loc["Cy_r", "reference"], abs=1e-4)
    assert printed != pytest.approx(table["Cy_r"], abs=1e-3)
    assert "(reference: ATTAS tables at 197 kn)" in out.getvalue()


def test_disagreement_causes_use_the_parameters_own_model(elevator, tmp_path):
    """Cm has no alpha² term: a Cm_alpha disagreement is not explained by alpha's correlation
    with alpha² (which only CD's model holds)."""
    rec, ls = elevator
    rep = compare({"ls": ls, "shifted": _shifted(ls, "Cm_alpha", 10.0)}, records=[rec],
                  output_dir=tmp_path / "r", figures=False)
    md = rep.markdown.read_text()
    causes = md[md.index("What the data say about the causes"):md.index("## Warnings")]
    assert "Cm_alpha" in causes and "alpha2" not in causes and "Cm_alpha 1." in causes


@pytest.mark.usefixtures("no_pixels")
def test_compare_of_estimates_alone_leaves_out_the_record_evidence(cli, tmp_path):
    """Two hand-written estimates that disagree beyond their stds, no record: the report is
    written and says that the collinearity evidence needs the records."""
    a = {"method": "ls", "parameters": {"Cm_alpha": {"value": -0.991, "std": 0.007}}}
    b = {"method": "oem", "parameters": {"Cm_alpha": {"value": -0.938, "std": 0.005}}}
    for name, est in (("a", a), ("b", b)):
        (tmp_path / f"{name}.json").write_text(json.dumps(est))
    r = cli("compare", tmp_path / "a.json", tmp_path / "b.json", "-o", tmp_path / "rep")
    assert r.returncode == 0, r.stderr
    md = (tmp_path / "rep" / "report.md").read_text()
    section = md[md.index("## Method disagreement"):md.index("## Warnings")]
    assert "| Cm_alpha |" in section
    assert "regressor collinearity not examined: no record of these estimates is available" in section


def test_wide_tables_scroll_wrap_and_print():
    from flightid.report.html import STYLE

    assert ".scroll { overflow-x: auto; max-width: 100%; }" in STYLE
    assert "th { white-space: normal;" in STYLE
    css_print = STYLE[STYLE.index("@media print"):]
    for rule in ("size: A4 landscape", "max-width: none", "overflow: visible", "white-space: normal",
                 "display: table-header-group", "break-inside: avoid"):
        assert rule in css_print, rule


def test_footnotes_count_the_derivatives_the_base_gives(elevator, tmp_path):
    """Both axes estimated (24 derivatives), a reference of three: the summary's footnote counts
    the reference's derivatives, not the table's rows."""
    from flightid.simulation.jsbsim import simulate_jsbsim

    rec = simulate_jsbsim(preset("combined"), 180.0)
    est = make_estimator("ls").fit(rec)
    assert len([p for p in est.parameters if not p.endswith("_0")]) == 24
    rep = compare({"ls": est}, reference={"Cl_p": -0.8, "Cn_r": -0.2, "Cm_q": -25.0}, records=[rec],
                  output_dir=tmp_path / "r", figures=False)
    md = rep.markdown.read_text()
    assert "median |error| % over the 3 derivatives whose |reference| ≥" in md
    assert "(of the 3 reference gives; 21 without a reference value are not judged)" in md
    assert "over the 24 derivatives" not in md


def test_the_eas_schedule_is_said_only_of_the_attas(tmp_path):
    from flightid.simulation.independent.longitudinal import independent_longitudinal_record

    rec = independent_longitudinal_record(duration=6.0, name="jet")
    est = make_estimator("ls").fit(rec)
    md = compare({"ls": est}, records=[rec], output_dir=tmp_path / "r", figures=False).markdown.read_text()
    assert "ATTAS tables are scheduled" not in md and "EAS = TAS" in md
    from flightid.simulation.lateral import simulate_lateral

    attas = simulate_lateral(preset("case5"), duration=6.0)
    md = compare({"ls": make_estimator("ls").fit(attas)}, records=[attas], output_dir=tmp_path / "a",
                 figures=False).markdown.read_text()
    assert "The ATTAS tables are scheduled on equivalent airspeed" in md


def test_no_claim_that_no_regressors_move_together_above_the_threshold():
    import pandas as pd

    from flightid.report.axes import LONGITUDINAL
    from flightid.report.sections import diagnosis_lines

    corr = pd.DataFrame([[1.0, 0.2, 0.999], [0.2, 1.0, 0.1], [0.999, 0.1, 1.0]], index=["alpha", "q", "de"],
                        columns=["alpha", "q", "de"])
    lines = diagnosis_lines(SimpleNamespace(correlation=corr, condition_number=40.0, warnings=[]), LONGITUDINAL)
    assert not any("no two regressors" in line for line in lines)
    assert lines[-1].startswith("no identifiability warning, yet the most correlated regressors move together")
    corr.loc["alpha", "de"] = corr.loc["de", "alpha"] = 0.3
    lines = diagnosis_lines(SimpleNamespace(correlation=corr, condition_number=2.0, warnings=[]), LONGITUDINAL)
    assert lines[-1] == ("no identifiability warning: every input is excited and no two regressors correlate "
                         "beyond ±0.9")


def test_an_implausible_hand_written_estimate_is_warned_in_the_report(tmp_path):
    est = Estimate.from_dict({"method": "ls", "parameters": {"CL_q": {"value": 97.0, "std": 2.0},
                                                             "CL_de": {"value": 1.1, "std": 0.1}}})
    md = compare({"hfb": est}, output_dir=tmp_path / "r", figures=False).markdown.read_text()
    warnings = md[md.index("## Warnings"):]
    assert "CL_q = 97 is implausible" in warnings and "CL_de = 1.1 is implausible" in warnings


def test_no_claim_of_every_regressor_where_alpha_squared_moves_with_alpha(tmp_path):
    """A short elevator record of the independent jet: q and de correlate -0.73 at most, alpha²
    and alpha +0.96. The closing identifiability line does not say that no two regressors
    correlate beyond 0.9 above the line that gives alpha² against alpha at 0.96."""
    from flightid.simulation.independent.longitudinal import independent_longitudinal_record

    rec = independent_longitudinal_record(duration=6.0, name="jet")
    with pytest.warns(Warning):
        est = make_estimator("ls").fit(rec)
    md = compare({"ls": est}, records=[rec], output_dir=tmp_path / "r", figures=False).markdown.read_text()
    lines = md.splitlines()
    rho = next(line for line in lines if line.startswith("- correlation of α² and α over the record: "))
    assert float(rho.split(": ")[1].split()[0]) == pytest.approx(0.957, abs=0.002)
    assert not any("no two regressors correlate" in line for line in lines)
    assert ("- no identifiability warning: every input is excited and no two independent regressors correlate "
            "beyond ±0.9; α², a function of α, does (below)") in lines
