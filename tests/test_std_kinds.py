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
