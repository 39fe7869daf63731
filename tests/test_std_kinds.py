"""The report's std-kinds line (flightid.report.tables.std_kind): the corrections it names are
those the estimate's diagnostics say were applied, axis by axis."""

from __future__ import annotations

import pytest

from flightid.records import Estimate
from flightid.report.tables import std_kind

WITH_JACKKNIFE = "max(cramer_rao, colored_residual, block_jackknife)"
WITHOUT = "max(cramer_rao, colored_residual)"


def _estimate(method: str, diagnostics: dict) -> Estimate:
    return Estimate(method=method, parameters={"Cl_p": {"value": -0.9, "std": 0.01}}, record="r",
                    diagnostics=diagnostics)


@pytest.mark.parametrize("method, diagnostics, named, not_named", [
    # fem on both axes, process noise kept on the longitudinal one: the jackknife on the lateral only
    ("fem", {"axes": ["lateral", "longitudinal"], "lateral": {"std_source": WITH_JACKKNIFE},
             "longitudinal": {"std_source": WITHOUT}},
     ["of the innovations, coloured-residual corrected", "jackknife where that is wider (model-structure error), "
                                                          "on the lateral axis only"], ["longitudinal axis"]),
    ("fem", {"std_source": WITHOUT}, ["coloured-residual corrected"], ["jackknife", "axis only"]),
    ("oem", {"axes": ["lateral", "longitudinal"], "lateral": {"std_source": WITH_JACKKNIFE},
             "longitudinal": {"std_source": WITH_JACKKNIFE}}, ["Cramér-Rao bound, coloured", "jackknife"], ["axis only"]),
    # refined Delta: its readouts' jackknife where it ran (not with the pitch-rate integral)
    ("delta-refined", {"axes": ["lateral", "longitudinal"],
                       "lateral": {"std_source": "max(block bootstrap, block jackknife)"}, "longitudinal": {}},
     ["block-bootstrap networks", "jackknife", "on the lateral axis only"], []),
    ("delta-refined", {}, ["block-bootstrap networks"], ["jackknife"]),
    ("ls", {"standard_errors": {"kind": "plain s^2 (X'X)^-1"}}, ["standard error"], ["corrected", "jackknife"]),
    ("delta-paper", {"std_source": WITH_JACKKNIFE}, ["trimmed per-point"], ["jackknife", "corrected"]),
])
def test_std_kinds_name_what_was_applied(method, diagnostics, named, not_named):
    kind = std_kind(_estimate(method, diagnostics))[0]
    for words in named:
        assert words in kind, (words, kind)
    for words in not_named:
        assert words not in kind, (words, kind)


def test_the_report_says_what_corrected_means(tmp_path):
    """Hand-written estimates against a reference: the summary's std line names each method's
    kind and says once that a correction is the wider of the two figures; none where none is named."""
    from flightid.report import compare

    colored = {"standard_errors": {"kind": "the wider of plain s^2 (X'X)^-1 and coloured-residual corrected"}}
    ls = Estimate(method="ls", parameters={"Cl_p": {"value": -0.9, "std": 0.01}}, record="r", diagnostics=colored)
    paper = Estimate(method="delta-paper", parameters={"Cl_p": {"value": -0.85, "std": 0.05}}, record="r")
    md = compare({"ls": ls, "paper": paper}, reference={"Cl_p": -0.8}, output_dir=tmp_path / "a",
                 figures=False).markdown.read_text()
    line = next(x for x in md.splitlines() if x.startswith("std: each method's own accuracy figure"))
    assert "ls: standard error, coloured-residual corrected" in line and "paper: trimmed per-point" in line
    assert line.count("(corrected: the wider of the plain figure and the corrected one)") == 1
    md = compare({"paper": paper}, reference={"Cl_p": -0.8}, output_dir=tmp_path / "b", figures=False).markdown.read_text()
    assert "corrected" not in next(x for x in md.splitlines() if x.startswith("std: each method"))
