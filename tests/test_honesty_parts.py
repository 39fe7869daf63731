"""Honesty RMS(error/std) split into its bias and scatter parts (flightid.statistics.honesty_split),
the verdict chosen from them (flightid.campaign.split_verdict) and the campaign report's table."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from flightid.campaign import Campaign, build_table, execute_run, honesty_parts, split_verdict
from flightid.campaign.table import ALL_PARAMETERS
from flightid.campaign.report import campaign_report
from flightid.statistics import error_split, honesty_split


def test_split_recovers_a_known_bias_and_scatter():
    """Errors b + s N(0, 1) against a std sigma: the bias part is b / sigma and the scatter part
    s / sigma within their sampling errors (s / sigma / sqrt(n), s / sigma / sqrt(2 (n - 1)))."""
    rng = np.random.default_rng(3)
    n = 4000
    cases = {"Cl_p": (0.02, 0.01, 0.01), "Cn_r": (-0.003, 0.004, 0.002), "Cy_beta": (0.0, 0.05, 0.05)}
    errors = {k: b + s * rng.standard_normal(n) for k, (b, s, _) in cases.items()}
    stds = {k: np.full(n, sigma) for k, (_, _, sigma) in cases.items()}
    stds["Cn_r"][::2] *= 1.2  # the parts divide by the median std: 1.1 x 0.002 here
    split = honesty_split(errors, stds)
    for k, (b, s, sigma) in cases.items():
        med = sigma * (1.1 if k == "Cn_r" else 1.0)
        d = split["derivatives"][k]
        assert d["runs"] == n
        assert d["bias_part"] == pytest.approx(b / med, abs=4 * s / med / math.sqrt(n)), k
        assert d["scatter_part"] == pytest.approx(s / med, rel=4 / math.sqrt(2 * (n - 1))), k
        assert d["bias_floor"] == pytest.approx(d["scatter_part"] / math.sqrt(n))
    # Cl_p: 2 std of bias and 1 of scatter; Cn_r: 1.36 and 1.82; Cy_beta: none and 1
    b_parts = [2.0, -0.003 / 0.0022, 0.0]
    s_parts = [1.0, 0.004 / 0.0022, 1.0]
    assert split["bias_part"] == pytest.approx(math.sqrt(np.mean(np.square(b_parts))), rel=0.02)
    assert split["scatter_part"] == pytest.approx(math.sqrt(np.mean(np.square(s_parts))), rel=0.03)
    z = np.concatenate([errors[k] / stds[k] for k in cases])
    assert split["honesty"] == pytest.approx(math.sqrt(np.mean(z ** 2)), rel=1e-12)
    assert [k for k, _ in split["largest_bias"]] == ["Cl_p", "Cn_r", "Cy_beta"]


def test_split_leaves_out_runs_without_a_std():
    d = error_split([0.1, 0.3, np.nan, 0.2], [0.1, 0.1, 0.1, 0.0])
    assert d["runs"] == 2 and d["bias_part"] == pytest.approx(2.0)
    assert d["scatter_part"] == pytest.approx(np.std([0.1, 0.3], ddof=1) / 0.1)
    assert math.isnan(error_split([0.1], [0.1])["scatter_part"]) and error_split([], [])["runs"] == 0


def _split(h, b, s, floor=0.05, worst=(("Cm_q", -3.0),)):
    return {"honesty": h, "bias_part": b, "scatter_part": s, "bias_floor": floor, "largest_bias": list(worst)}


@pytest.mark.parametrize("split, words", [
    (_split(3.2, 3.0, 1.1), ["the error is mostly bias, which every run repeats: a larger std would not cover it",
                             "the model structure or the data is the cause", "bias part 3.00, scatter part 1.10",
                             "largest mean error / std: Cm_q -3.0"]),
    (_split(1.8, 0.3, 1.7), ["the std is too small (scatter 1.7x the std"]),
    (_split(2.2, 1.4, 1.7), ["the std is too small (scatter 1.7x the std", "a bias besides"]),
    (_split(1.0, 0.2, 1.0), ["the std covers the errors (RMS(error/std) 1.00"]),
    (_split(1.2, 1.0, 0.6), ["the std covers the errors", "most of the error is bias, which more data would not"]),
    (_split(0.5, 0.1, 0.5), ["the std is larger than the errors"]),
    # a bias part within twice the floor (a mean of few runs) is not called bias
    (_split(2.0, 1.6, 1.5, floor=0.85), ["the std is too small (scatter 1.5x"]),
    (_split(math.nan, math.nan, math.nan), ["nothing to judge"]),
])
def test_verdict_follows_the_rule(split, words):
    text = split_verdict("oem", split)
    assert text.startswith("oem: ")
    for w in words:
        assert w in text, (w, text)
    if "bias" not in " ".join(words):
        assert "mostly bias" not in text and "a bias besides" not in text


def _run(i, rows, noise=1.0):
    """A campaign result of one ls run with ``rows`` {parameter: (error, std)} against truth -1."""
    return {"run_id": f"r{i}", "spec": {"kind": "simulation", "model": "lateral", "case": "case5", "noise_pct": noise,
                                        "seed": i},
            "methods": [{"method": "ls", "label": "ls", "options": {}}], "status": "ok", "stage": "", "message": "",
            "estimates": [{"method": "ls", "estimator": "ls", "options": "{}", "status": "ok", "message": "",
                           "rows": [{"parameter": p, "estimate": -1.0 + e, "std": s, "truth": -1.0, "error": e,
                                     "identifiable": True, "fit_R2": None, "fit_residual_std": None, "warnings": "",
                                     "diagnostics": "{}"} for p, (e, s) in rows.items()]}],
            "timing": {}, "worker": "w"}


@pytest.mark.usefixtures("no_pixels")
def test_campaign_report_tells_bias_from_scatter(tmp_path):
    """The smallest campaign of the tests (case 5, 1 % noise, ls), four seeds: the report's table
    of the parts is the split of the table's own errors and stds, with a verdict per method."""
    c = Campaign.from_dict({"runs": [{"case": 5, "noise_pct": 1.0, "seed": [0, 1, 2, 3]}], "methods": ["ls"]})
    table = build_table([execute_run(rid, c.task(k)) for k, rid in enumerate(c.ids)])
    paths = campaign_report(table, tmp_path)
    assert tmp_path / "honesty_parts.csv" in paths
    md = (tmp_path / "summary.md").read_text()
    assert "### Bias or scatter: what the remaining error is" in md and "| ls | all parameters | 4 |" in md
    parts = pd.read_csv(tmp_path / "honesty_parts.csv").set_index("parameter")
    z = table["error"] / table["std"]
    assert parts.loc[ALL_PARAMETERS, "rms_z"] == pytest.approx(float(np.sqrt(np.mean(z ** 2))), rel=1e-9)
    cl_p = table[table["parameter"] == "Cl_p"]
    assert parts.loc["Cl_p", "bias_part"] == pytest.approx(cl_p["error"].mean() / cl_p["std"].median(), rel=1e-9)
    assert parts.loc["Cl_p", "scatter_part"] == pytest.approx(cl_p["error"].std() / cl_p["std"].median(), rel=1e-9)
    verdict = parts.loc[ALL_PARAMETERS, "verdict"]
    assert f"- {verdict}" in md and verdict.startswith("ls: ")


@pytest.mark.usefixtures("no_pixels")
def test_campaign_report_names_a_bias_and_a_too_small_std(tmp_path):
    """Hand-made runs: at 1 % noise Cl_p is 5 std off in every run (bias); at 5 % the errors
    scatter 3x the std about 0: the report tells them apart, per condition."""
    rng = np.random.default_rng(0)
    runs = [_run(i, {"Cl_p": (0.05 + 0.01 * rng.standard_normal(), 0.01)}) for i in range(6)]
    runs += [_run(10 + i, {"Cl_p": (0.03 * rng.standard_normal(), 0.01)}, noise=5.0) for i in range(6)]
    table = build_table(runs)
    parts = honesty_parts(table)
    summary = parts[parts["parameter"] == ALL_PARAMETERS].set_index("noise_pct")
    assert "mostly bias" in summary.loc[1.0, "verdict"] and "Cl_p +" in summary.loc[1.0, "verdict"]
    assert "the std is too small (scatter" in summary.loc[5.0, "verdict"]
    campaign_report(table, tmp_path)
    md = (tmp_path / "summary.md").read_text()
    assert md.count("### Bias or scatter") == 2
    assert md.index("mostly bias") < md.index("## noise 5 %") < md.index("ls: the std is too small (scatter")
