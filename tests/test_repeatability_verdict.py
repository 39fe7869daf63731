"""The repeatability verdict names a common factor between two flights where one explains the
differences (issue 19): hand-written estimate pairs whose split is known exactly, and
``flightid repeatability``'s repeatability_split.csv.

Four derivatives, v = (-0.9, -0.3, 0.2, -0.4), every std 0.01 (s = 0.01 sqrt 2 per pair); flight A's
value v (1 + c / 2) + e / 2, B's v (1 - c / 2) - e / 2, so mean(a, b) = v and d = c v + e, with
e = k s (+1, -1, +1, -1), orthogonal to v (sum e v / s² = 0). Then the fitted common relative
difference is c, its std 1 / sqrt(info) with info = sum v² / s² = 1.10 / 2e-4 = 5500, its part of
sum z² c² info, the spread's 4 k² on 3 degrees of freedom."""

from __future__ import annotations

import math

import pandas as pd
import pytest

from flightid.cli import main
from flightid.records import Estimate, to_json
from flightid.report.repeatability import difference_split, repeatability, summary

V = {"Cl_p": -0.9, "Cn_r": -0.3, "Cl_r": 0.2, "Cl_da": -0.4}
SIGN = {"Cl_p": 1, "Cn_r": -1, "Cl_r": 1, "Cl_da": -1}
STD = 0.01
S = STD * math.sqrt(2)
INFO = 1.10 / S ** 2


def _pair(c: float, k: float) -> dict:
    a = {p: {"value": v * (1 + c / 2) + k * S * SIGN[p] / 2, "std": STD} for p, v in V.items()}
    b = {p: {"value": v * (1 - c / 2) - k * S * SIGN[p] / 2, "std": STD} for p, v in V.items()}
    return {"A": Estimate(method="ls", parameters=a, record="A"), "B": Estimate(method="ls", parameters=b, record="B")}


@pytest.mark.parametrize("c, k, says", [
    (0.05, 1.0, "the flights differ by a common factor, A's derivatives 5.0 % (± 1.3 %) larger in magnitude "
                "than B's (77 % of sum z²)"),   # one factor, honest stds about it (spread 2 / sqrt 3)
    (0.20, 2.5, "the stds are too small by about 7.8x"),   # the factor takes 90 %, but the spread is 2.9x
    (0.10, 0.0, "the stds are too small by about 3.7x"),   # all the factor: no spread for the stds to hold
    (0.0, 3.0, "the stds are too small by about 3.0x"),    # no factor, stds 3x too small
    (0.0, 1.0, "the stds are consistent"),                 # honest: z = ±1
])
def test_the_verdict_names_a_common_factor_only_where_it_explains_the_differences(c, k, says):
    table = repeatability(_pair(c, k))
    split = difference_split(table).iloc[0]
    common, spread = c * c * INFO, 4 * k * k
    assert split["common"] == pytest.approx(c, abs=1e-12)
    assert split["common_std"] == pytest.approx(1 / math.sqrt(INFO))
    assert split["common_chi2"] == pytest.approx(common, abs=1e-9)
    assert split["spread_rms_z"] == pytest.approx(math.sqrt(spread / 3), abs=1e-6)
    assert split["rms_z"] == pytest.approx(math.sqrt((common + spread) / 4))
    verdict = summary(table).iloc[0]["verdict"]
    assert says in verdict, verdict
    assert "bias" not in verdict.lower()
    if c == 0.05 and k == 1.0:
        assert "airspeed, mass, CG position" in verdict and "about it the stds hold (RMS(z) 1.15 about it, 2.11 " \
            "without it)" in verdict and "too small" not in verdict


def test_cli_writes_the_split_beside_the_others(tmp_path, capsys):
    paths = []
    for name, est in _pair(0.05, 1.0).items():
        p = tmp_path / f"ls@{name}.json"
        p.write_text(to_json(est.to_dict()))
        paths.append(str(p))
    out = tmp_path / "r"
    assert main(["repeatability", *paths, "-o", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "ls: the flights differ by a common factor, A's derivatives 5.0 %" in printed
    assert "repeatability_split.csv" in printed
    split = pd.read_csv(out / "repeatability_split.csv").iloc[0]
    assert (split["method"], split["flight_a"], split["flight_b"], split["derivatives"]) == ("ls", "A", "B", 4)
    hand = {"common": 0.05, "common_std": 1 / math.sqrt(5500), "common_chi2": 13.75,
            "common_share": 13.75 / 17.75, "spread_rms_z": 2 / math.sqrt(3), "rms_z": math.sqrt(17.75 / 4),
            "covered": 4 / 17.75}
    for col, value in hand.items():
        assert split[col] == pytest.approx(value, rel=1e-5), col  # the CSV's 6 significant digits
    assert "common factor" in pd.read_csv(out / "repeatability_summary.csv").iloc[0]["verdict"]
    for name in ("repeatability.md", "repeatability.csv", "repeatability_summary.csv"):
        (out / name).unlink()  # the split alone still refuses to be replaced without --force
    assert main(["repeatability", *paths, "-o", str(out)]) == 2
    assert "repeatability_split.csv exists; use --force" in capsys.readouterr().err
    assert main(["repeatability", *paths, "-o", str(out), "--force"]) == 0
