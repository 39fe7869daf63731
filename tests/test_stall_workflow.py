"""The stall workflow of a second flight: the steady-stabiliser window, the two stages of the
flown stall fit (the coefficient form's separation held where the flown record does not
determine it, with its std), and a simulated pair of stall flights of the independent
longitudinal simulator (identified on one, validated on the other against the truth's own
validation); on the ATTAS records (skipped without ../shared) the whole command-line workflow
on fAttas_qst01 and a second flight cut from it."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from flightid.errors import FlightIDError
from flightid.estimators.output_error import OutputError
from flightid.estimators.stall_stages import DETERMINED, held_by_rule
from flightid.models import kirchhoff as K
from flightid.noise import add_noise
from flightid.records import Estimate
from flightid.records.steady import STABILISER_BAND, steady_span, steady_stabiliser
from flightid.report import compare, format_table
from flightid.simulation.independent import longitudinal as L
from flightid.validation import validate

QST01 = Path(__file__).resolve().parents[2] / "shared" / "reference" / "attas" / "fAttas_qst01.asc"
STALL = {"a1": 25.0, "alpha_star": 0.20, "tau1": 0.3, "tau2": 0.4, "CD_sep": 0.05, "Cm_sep": -0.06}
OUTPUTS = ("V", "alpha", "q", "theta", "ax", "az", "qdot", "h")


def _flight(V: float, pull: float, top: float, seed: int, name: str, ih=None):
    """A stall flight: a 3-2-1-1, a pull of ``pull`` rad from 4 s held until ``top`` s with a
    second 3-2-1-1, the release; 1 % noise (``seed``). ``ih``: a stabiliser channel added."""
    a = L.elevator_3211(unit=0.6, amplitude=-0.03, start=0.5)
    b = L.elevator_3211(unit=0.6, amplitude=-0.02, start=top - 5.0)

    def inputs(t):
        return -pull * min(max((t - 4) / 4, 0), 1) + pull * min(max((t - top) / 2, 0), 1) + a(t) + b(t)

    rec = L.independent_longitudinal_record(inputs=inputs, duration=top + 6.0, V=V, stall=STALL, name=name)
    if ih is not None:
        rec.data["ih"] = ih(rec.t)
    return rec, add_noise(rec, 1.0, seed=seed, channels=OUTPUTS)


def test_steady_span_is_the_longest_run_within_the_band():
    """A trim step (1 deg over 2 s) between two held stretches: the longer held one; a band wide
    enough for everything, or no stabiliser channel: the record as it is."""
    t = np.arange(0.0, 60.0, 0.04)
    ih = np.radians(np.where(t < 10, -1.3, np.where(t < 12, -1.3 - 0.5 * (t - 10), -2.3)))
    ih += np.radians(0.05) * np.sin(3.0 * t)  # jitter within the band
    a, b = steady_span(ih, STABILISER_BAND)
    assert 11.5 < t[a] < 12.1 and b == len(t) - 1
    assert steady_span(ih, 1.0) == (0, len(t) - 1)
    assert steady_span(np.zeros(5), 0.0) == (0, 4)
    rec, _ = _flight(90.0, 0.04, 10.0, 1, "calm")
    same, note = steady_stabiliser(rec)
    assert same is rec and note is None
    rec.data["ih"] = np.where(rec.t < 3.0, 0.0, -0.02)
    cut, note = steady_stabiliser(rec)
    assert cut.t[0] == pytest.approx(3.0) and note["window"] == [pytest.approx(3.0), pytest.approx(rec.t[-1])]
    assert "1.15 deg" in note["why"]


def test_the_rule_holds_what_the_flown_record_does_not_determine():
    """Freed at a flown bound of 10 % of the value or less, else held (with why); "held" holds
    all four; a parameter the user fixed is not the rule's."""
    first = {"x_a1": {"value": 22.4, "std": 7.2}, "x_alpha_star": {"value": 0.38, "std": 0.036},
             "x_tau1": {"value": 0.3, "std": 0.01}, "x_tau2": {"value": 1.0, "std": None, "fixed": True}}
    bounds = {"x_a1": 23.9, "x_alpha_star": DETERMINED * 0.38 * 0.99, "x_tau1": float("nan")}
    held = held_by_rule("auto", first, bounds)
    assert set(held) == {"x_a1", "x_tau1"} and "107%" in held["x_a1"] and "no finite bound" in held["x_tau1"]
    assert set(held_by_rule("held", first, bounds)) == {"x_a1", "x_alpha_star", "x_tau1"}
    with pytest.raises(FlightIDError, match="separation"):
        OutputError(separation="sometimes").fit(_flight(90.0, 0.04, 10.0, 1, "x")[1])


def test_a_simulated_stall_pair_identified_on_one_predicts_the_other():
    """Identified on one flight (90 m/s, seed 1; the stabiliser trimmed in its first 1.5 s, so
    flown from there with ``stabiliser="cut"``), the two-stage fit frees all four separation
    parameters (the flow separates to x = 0.13) and every parameter is within 3 std of the truth; flown through a
    second flight (86 m/s, a smaller pull held 1 s longer, seed 2), each output's Theil's U is at
    most 1.2 times that of the truth's own model plus 0.003 (the truth's U: the noise's share;
    measured: the estimate's U within 1.12 times the truth's, the parameters within 1.98 std)."""
    trim = lambda t: np.where(t < 1.5, 0.01, 0.0)  # noqa: E731 - a stabiliser trimmed at the start
    rec, one = _flight(90.0, 0.08, 14.0, 1, "one", ih=trim)
    truth_rec, two = _flight(86.0, 0.075, 15.0, 2, "two")
    assert rec["x"].min() < 0.2 and truth_rec["x"].min() < 0.3
    est = OutputError(model="kirchhoff", axis="longitudinal", stabiliser="cut").fit(one)
    stages = est.diagnostics["stall_stages"]
    assert stages["held"] == {} and stages["windows"][0]["window"][0] == pytest.approx(1.52)
    truth = rec.meta["truth"]
    for p in K.KIRCHHOFF_PARAMETERS:
        v = est.parameters[p]
        assert "held" not in v and abs(v["value"] - truth[p]) < 3.0 * v["std"], (p, v, truth[p])
    ideal = Estimate(method="truth", parameters={p: {"value": truth[p], "std": None} for p in K.KIRCHHOFF_PARAMETERS})
    got = validate({"oem": est, "truth": ideal}, [two]).table.set_index(["method", "output"])["theil_u"]
    for o in OUTPUTS:
        assert got["oem", o] <= 1.2 * got["truth", o] + 0.003, (o, got["oem", o], got["truth", o])


def test_a_stall_the_flight_does_not_reach_is_held_from_stage_one(tmp_path):
    """A flight to the stall's onset only (105 m/s, x stays above 0.95): the flown record does not
    determine the separation's shape; the four are held at the coefficient form's values and
    reported with its stds, marked held, named in a warning and in the diagnostics."""
    rec, noisy = _flight(105.0, 0.01, 14.0, 3, "onset")
    assert rec["x"].min() > 0.95
    est = OutputError(model="kirchhoff", axis="longitudinal").fit(noisy)
    stages = est.diagnostics["stall_stages"]
    first = stages["stage1"]["parameters"]
    assert set(stages["held"]) == {f"x_{p}" for p in K.SEPARATION_PARAMETERS}
    for p in stages["held"]:
        v = est.parameters[p]
        assert v["held"] == "stage 1" and v["value"] == first[p]["value"] and v["std"] == first[p]["std"] > 0
        assert stages["flown_bounds"][p] > DETERMINED * abs(v["value"])
    assert any("held at the coefficient form's values" in w for w in est.warnings)
    assert "fixed" not in est.diagnostics or not set(stages["held"]) & set(est.diagnostics["fixed"])
    # the tables mark them, and the comparison report shows the stall's parameters with them
    assert "^ held at the coefficient form's value" in format_table([est])
    report = compare({"onset": est}, truth=rec, output_dir=tmp_path / "rep", figures=False)
    text = Path(report.markdown).read_text(encoding="utf-8")
    assert "The models' other parameters" in text and "| x_tau2 |" in text and " ^ |" in text


def _asc(rows: np.ndarray, path: Path, t0: float) -> Path:
    """An ATTAS .asc file of ``rows`` with its time starting at ``t0``."""
    out = rows.copy()
    out[:, 0] += t0 - out[0, 0]
    np.savetxt(path, out, fmt="%.7g")
    return path


@pytest.mark.slow
@pytest.mark.skipif(not QST01.exists(), reason=f"ATTAS record not found at {QST01}")
def test_the_command_line_workflow_on_fattas_qst01_and_a_second_flight(tmp_path, cli):
    """import, estimate (the shipped options), validate on a second flight (qst01's 30-120 s,
    its clock restarted at 0: a different length, start and trim), estimate it and compare:
    nothing given by hand but the options every stall flight takes. qst01's stabiliser trim (at
    16-20 s) makes ih an input and qst01 is flown whole (Cm_ih negative, the contract's sense);
    the second flight (trimmed before it) has no ih input."""
    rows = np.loadtxt(QST01)
    _asc(rows[rows[:, 0] >= 30.0], tmp_path / "qst02.asc", 0.0)
    options = ["--method", "oem", "--model", "kirchhoff", "--axis", "longitudinal", "--segments", "23.5",
               "--biases", "ax,az,qdot,q"]
    for stem, source in (("qst01", QST01), ("qst02", tmp_path / "qst02.asc")):
        assert cli("import", source, "-o", tmp_path / stem).returncode == 0
        r = cli("estimate", tmp_path / f"{stem}.csv", *options, "-o", tmp_path / f"{stem}_est.json")
        assert r.returncode == 0, r.stderr
        assert "^ held at the coefficient form's value" in r.stdout
    one, two = (Estimate.read(tmp_path / f"{s}_est.json") for s in ("qst01", "qst02"))
    assert one.diagnostics["stall_stages"]["windows"] == [] == two.diagnostics["stall_stages"]["windows"]
    assert one.value("Cm_ih") < -2.0 * one.std("Cm_ih") and "Cm_ih" not in two.parameters
    assert 4.0 < one.value("CL_alpha") < 5.5 and 4.0 < two.value("CL_alpha") < 5.5
    r = cli("validate", tmp_path / "qst01_est.json", tmp_path / "qst02.csv", "-o", tmp_path / "val")
    assert r.returncode == 0, r.stderr
    u = pd.read_csv(tmp_path / "val" / "validation.csv").set_index("output")["theil_u"]
    assert u["V"] < 0.03 and u["alpha"] < 0.06 and u["az"] < 0.05
    r = cli("compare", tmp_path / "qst01_est.json", tmp_path / "qst02_est.json", "-o", tmp_path / "cmp")
    assert r.returncode == 0, r.stderr
    assert "| x_alpha_star |" in (tmp_path / "cmp" / "report.md").read_text(encoding="utf-8")


def test_a_flown_model_diverging_at_both_starts_is_one_line(monkeypatch):
    """Stage 2 diverging at stage 1's values and again with CD_sep, Cm_sep at zero: one error
    naming the stall fit's stage and what to suspect (the simulation's divergence is simulated)."""
    from flightid.estimators import output_error

    def diverges(self, axis, recs, hold="linear"):
        raise FlightIDError("output error: the model diverges at the start values (simulation overflows)")

    _, noisy = _flight(90.0, 0.08, 10.0, 1, "short")
    monkeypatch.setattr(output_error.OutputError, "_prepare", diverges)
    with pytest.raises(FlightIDError, match=r"^stall fit: .*again with CD_sep and Cm_sep at zero.*does not reach"):
        OutputError(model="kirchhoff", axis="longitudinal").fit(noisy)
