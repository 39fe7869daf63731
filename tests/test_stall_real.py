"""The stall model on the real ATTAS quasi-steady stall and its options: the one-sided
hysteresis (tau2 only while alpha falls, FVSysID test case 27) against a hand-computed separation
point, output error with the coefficients as outputs (test case 27's form) against least squares
with the same model, output error flown in segments, ``flightid simulate --stall`` and the
truth column x, and fAttas_qst01 (skipped without ../shared)."""

from __future__ import annotations

import functools
import math
from pathlib import Path

import numpy as np
import pytest

from flightid.errors import FlightIDError
from flightid.estimators.filter_error import FilterError
from flightid.estimators.least_squares import LeastSquares
from flightid.estimators.output_error import OutputError, segmented
from flightid.models import kirchhoff as K
from flightid.models.axis import axis_model
from flightid.noise import add_noise
from flightid.simulation.independent import longitudinal as L
from flightid.validation import validate

QST01 = Path(__file__).resolve().parents[1].parent / "shared" / "reference" / "attas" / "fAttas_qst01.asc"
STALL = {"a1": 25.0, "alpha_star": 0.20, "tau1": 0.3, "tau2": 0.4, "CD_sep": 0.05, "Cm_sep": -0.06}


def _hand_separation(alpha, alphadot, h, a1, astar, tau1, tau2, falling):
    """The lag integrated sample by sample as the model's docstring states it, written out."""
    arg = [a - (0.0 if (falling and ad > 0) else tau2 * ad) for a, ad in zip(alpha, alphadot)]
    xs = [0.5 * (1.0 - math.tanh(a1 * (a - astar))) for a in arg]
    f = math.exp(-h / tau1)
    g = tau1 / h * (1.0 - f)
    x = [xs[0]]
    for i in range(1, len(xs)):
        x.append(f * x[-1] + (1.0 - g) * xs[i] + (g - f) * xs[i - 1])
    return np.array(x)


def test_one_sided_hysteresis_against_a_hand_computed_separation():
    """alpha up at 2 deg/s through alpha* and down again: with ``falling`` the rising half is the
    undelayed lag (tau2 ignored), the falling half the delayed one; both sides match the
    hand computation to 1e-12, and the two forms differ only while alpha rises."""
    h, rate = 0.04, math.radians(2.0)
    n = 300
    alphadot = np.where(np.arange(n) < n // 2, rate, -rate)
    alpha = math.radians(5.0) + np.concatenate([[0.0], np.cumsum(alphadot[:-1]) * h])
    both = K.separation_along(alpha, alphadot, h, 25.0, 0.2, 0.3, 0.4, False)
    falling = K.separation_along(alpha, alphadot, h, 25.0, 0.2, 0.3, 0.4, True)
    assert np.max(np.abs(falling - _hand_separation(alpha, alphadot, h, 25.0, 0.2, 0.3, 0.4, True))) < 1e-12
    assert np.max(np.abs(both - _hand_separation(alpha, alphadot, h, 25.0, 0.2, 0.3, 0.4, False))) < 1e-12
    rising = slice(1, n // 2)
    assert np.max(np.abs(both[rising] - falling[rising])) > 0.1  # tau2 0.4 s at 2 deg/s: 0.8 deg later
    assert K.delayed_alpha(0.2, 0.1, 0.4, True) == 0.2 and K.delayed_alpha(0.2, -0.1, 0.4, True) == pytest.approx(0.24)
    assert K.delayed_alpha(0.2, 0.1, 0.4, False) == pytest.approx(0.16)


def test_hysteresis_keyword_of_the_model_file(tmp_path):
    """``hysteresis = "falling"`` in the state's table (and the built-in "kirchhoff-falling"): the
    axis model flies it; a bad value is one line naming the choices."""
    path = tmp_path / "stall.toml"
    path.write_text('axis = "longitudinal"\n[state.x]\nkind = "kirchhoff"\nhysteresis = "falling"\ntau1 = 0.1\n')
    assert axis_model("longitudinal", str(path)).hysteresis == "falling"
    assert axis_model("longitudinal", "kirchhoff-falling").hysteresis == "falling"
    assert axis_model("longitudinal", "kirchhoff").hysteresis == "both"
    path.write_text('axis = "longitudinal"\n[state.x]\nkind = "kirchhoff"\nhysteresis = "up"\n')
    with pytest.raises(FlightIDError, match="hysteresis must be one of both, falling"):
        axis_model("longitudinal", str(path))


@functools.lru_cache
def _stall_record(hysteresis=None, seed=1):
    """The independent simulator's stall (``STALL``, its ``hysteresis`` if given) and its copy
    with 1 % noise on ax, az and qdot, simulated once for the tests here, which only read or
    window them."""
    stall = STALL if hysteresis is None else {**STALL, "hysteresis": hysteresis}
    a = L.elevator_3211(unit=0.6, amplitude=-0.03, start=0.5)

    def pull(t):
        return -0.08 * min(max((t - 4) / 4, 0), 1) + 0.08 * min(max((t - 14) / 2, 0), 1) + a(t)

    rec = L.independent_longitudinal_record(inputs=pull, duration=20.0, V=90.0, stall=stall, name="stall")
    return rec, add_noise(rec, 1.0, seed=seed, channels=("ax", "az", "qdot"))


def test_oem_with_the_coefficients_as_outputs_is_test_case_27s_form():
    """``OutputError(model="kirchhoff", outputs=["CL", "CD", "Cm"])`` on the independent stall
    (noise on ax, az, qdot): the same fit as least squares with the model, every parameter
    within 3 std of the independent truth; fixing one holds it; misuse is one line."""
    rec, noisy = _stall_record()
    est = OutputError(model="kirchhoff", outputs=["CL", "CD", "Cm"], axis="longitudinal").fit(noisy)
    ls = LeastSquares(model="kirchhoff", axis="longitudinal").fit(noisy)
    truth = rec.meta["truth"]
    for p in K.KIRCHHOFF_PARAMETERS:
        v = est.parameters[p]
        assert v["value"] == pytest.approx(ls.parameters[p]["value"], rel=1e-9, abs=1e-12)
        assert abs(v["value"] - truth[p]) < 3.0 * v["std"], (p, v, truth[p])
    assert est.diagnostics["converged"] and est.fit["CL"]["R2"] > 0.99
    fixed = OutputError(model="kirchhoff", outputs=["CL", "CD", "Cm"], axis="longitudinal",
                        fix={"x_tau1": 0.3}).fit(noisy)
    assert fixed.parameters["x_tau1"]["value"] == 0.3 and fixed.parameters["x_tau1"]["std"] is None
    with pytest.raises(FlightIDError, match="test case 27"):
        OutputError(outputs=["CL", "CD", "Cm"], axis="longitudinal").fit(noisy)
    with pytest.raises(FlightIDError, match="test case 27"):
        OutputError(model="kirchhoff", outputs=["CL", "V"], axis="longitudinal").fit(noisy)
    with pytest.raises(FlightIDError, match="unknown output 'Cx'"):
        OutputError(model="kirchhoff", outputs=["Cx"]).fit(noisy)


def test_one_sided_stall_recovered_by_the_coefficient_form():
    """The independent simulator with tau2 only while alpha falls (its own equations): the
    coefficient form with ``kirchhoff-falling`` recovers all 18 parameters within 3 std, the
    two-sided model misses tau2 by more."""
    rec, noisy = _stall_record("falling")
    truth = rec.meta["truth"]
    est = OutputError(model="kirchhoff-falling", outputs=["CL", "CD", "Cm"], axis="longitudinal").fit(noisy)
    z = {p: abs(est.parameters[p]["value"] - truth[p]) / est.parameters[p]["std"] for p in K.KIRCHHOFF_PARAMETERS}
    assert max(z.values()) < 3.0, z
    both = OutputError(model="kirchhoff", outputs=["CL", "CD", "Cm"], axis="longitudinal").fit(noisy)
    tau2 = both.parameters["x_tau2"]
    assert abs(tau2["value"] - truth["x_tau2"]) > 3.0 * tau2["std"]
    # validated without a model file, the estimate flies with the hysteresis it was fitted with
    other = add_noise(rec, 1.0, 7)
    own = validate(est, other).table.set_index("output")["theil_u"]
    assert own.equals(validate(est, other, model="kirchhoff-falling").table.set_index("output")["theil_u"])
    assert not own.equals(validate(est, other, model="kirchhoff").table.set_index("output")["theil_u"])


def test_segments_cut_a_record_into_equal_pieces():
    """``segments``: about that many seconds a piece, each named by its start, none lost; oem
    flown in two pieces of the independent simulator's 3-2-1-1 (1 % noise) recovers its 12
    derivatives within 3 std (measured: 1.58 std at most), each piece with its own initial state."""
    rec, _ = _stall_record()
    pieces = segmented([rec], 6.0)
    assert [p.name for p in pieces] == ["stall@0s", "stall@6.68s", "stall@13.36s"]
    assert sum(len(p) for p in pieces) == len(rec) and segmented([rec], 15.0) == [rec]
    with pytest.raises(FlightIDError, match="segments"):
        OutputError(segments=-1.0).fit(rec)
    plain = L.independent_longitudinal_record(duration=20.0)
    noisy = add_noise(plain, 1.0, seed=1, channels=("V", "alpha", "q", "theta", "ax", "az", "qdot", "h"))
    est = OutputError(axis="longitudinal", segments=10.0).fit(noisy)
    assert list(est.diagnostics["model"]["records"]) == ["independent_longitudinal@0s", "independent_longitudinal@10s"]
    for p, v in est.parameters.items():
        assert abs(v["value"] - plain.meta["truth"][p]) < 3.0 * v["std"], (p, v)
    # fem takes the same pieces: calm air, no process noise, so it is output error's answer
    fem = FilterError(axis="longitudinal", segments=10.0, process_noise="zero").fit(noisy)
    assert list(fem.diagnostics["model"]["records"]) == list(est.diagnostics["model"]["records"])
    for p, v in est.parameters.items():
        assert fem.parameters[p]["value"] == pytest.approx(v["value"], rel=1e-3, abs=1e-3 * v["std"]), p


def test_simulate_stall_writes_the_separation_point(tmp_path, cli):
    """``flightid simulate --case qstall --stall``: the record's truth column x leaves 1 as the
    flow separates, the truth has the stall's parameters, and oem on the record (1 % noise, the
    column x there and never read) recovers the XML's 18 parameters within 3 std; --stall on the
    lateral model is one line."""
    from flightid.records import FlightRecord

    res = cli("simulate", "--model", "lateral", "--case", "5", "--stall", "-o", tmp_path / "lat")
    assert res.returncode == 2 and "--stall needs --model jsbsim" in res.stderr
    assert not (tmp_path / "lat.csv").exists()
    res = cli("simulate", "--case", "qstall", "--stall", "--noise-pct", "0", "-o", tmp_path / "qs")
    assert res.returncode == 0, res.stderr
    rec = FlightRecord.read(tmp_path / "qs.csv")
    assert rec["x"][0] > 0.999 and rec["x"].min() < 0.5 and rec.meta["truth"]["x_tau2"] == pytest.approx(0.3)
    noisy = add_noise(rec, 1.0, seed=1, channels=("V", "alpha", "q", "theta", "ax", "az", "qdot", "h"))
    est = OutputError(model="kirchhoff", axis="longitudinal").fit(noisy)
    for p in K.KIRCHHOFF_PARAMETERS:
        v, truth = est.parameters[p], rec.meta["truth"][p]
        assert abs(v["value"] - truth) < 3.0 * v["std"], (p, v, truth)


@pytest.mark.slow
@pytest.mark.skipif(not QST01.exists(), reason=f"ATTAS record not found at {QST01}")
def test_oem_identifies_the_stall_on_fattas_qst01():
    """fAttas_qst01: the coefficient form (test case 27) converges with CL_alpha 4.89 +- 0.09
    (measured) and CL explained to R2 0.98; the flown model from 26 s (after the stabiliser's
    trim), in 23.5-s segments with the pitch-rate bias and the separation held at the
    coefficient form's values, converges with a physical lift slope."""
    from flightid.importers import import_file

    rec = import_file(QST01)[0]
    coef = OutputError(model="kirchhoff", outputs=["CL", "CD", "Cm"], axis="longitudinal").fit(rec)
    assert coef.diagnostics["converged"] and coef.fit["CL"]["R2"] > 0.98
    assert 4.5 < coef.value("CL_alpha") < 5.3 and coef.std("x_tau2") < 0.2
    fix = {p: coef.value(p) for p in ("x_a1", "x_alpha_star", "x_tau1", "x_tau2")}
    flown = OutputError(model="kirchhoff", axis="longitudinal", input_hold="linear", segments=23.5,
                        biases=["ax", "az", "qdot", "q"], fix=fix, jackknife_blocks=0).fit(rec.window(26.0, 120.0))
    assert flown.diagnostics["converged"]
    assert 3.5 < flown.value("CL_alpha") < 6.0
    assert flown.diagnostics["outputs_fit"]["alpha"]["theil_u"] < 0.05


def test_export_carries_the_one_sided_hysteresis(tmp_path):
    """A stall estimate fitted with tau2 only while alpha falls (its diagnostics say so) exports
    as ``tau2 min(alphadot, 0)``; flown in JSBSim through the qstall preset its separation point
    is on average below the two-sided export's while alpha rises (the separation not delayed)
    and apart from it by more than 0.1 somewhere; the flight before the pull is the same."""
    import flightid
    from flightid.manoeuvres import preset
    from flightid.records import Estimate
    from flightid.simulation.jsbsim import simulate_jsbsim, truth_derivatives

    rec = simulate_jsbsim(preset("qstall"), 160.0, stall=True)
    truth = rec.meta["truth"]
    params = {k: {"value": v, "std": 0.001} for k, v in truth_derivatives(160.0).items() if k[:2] in ("CL", "CD", "Cm")}
    params.update({k: {"value": truth[k], "std": 0.01} for k in ("CD_sep", "Cm_sep", "x_a1", "x_alpha_star",
                                                                   "x_tau1", "x_tau2")})
    flights = {}
    for hysteresis in ("both", "falling"):
        est = Estimate("oem", params, rec.name, diagnostics={"stall_fit": {"hysteresis": hysteresis}})
        model = flightid.export([est], tmp_path / hysteresis, records=[rec], base="ATTAS")
        assert ("<min> <property>aero/alphadot-rad_sec</property>" in model.xml.read_text()) == (hysteresis == "falling")
        flights[hysteresis] = simulate_jsbsim(preset("qstall"), 160.0, stall=True, model=model.root)
    both, falling = flights["both"]["x"], flights["falling"]["x"]
    rising = np.gradient(flights["both"]["alpha"]) > 0
    # measured: identical to 3e-10 before the pull, x apart by up to 0.16, the one-sided 0.016
    # less attached on average while alpha rises (its separation not delayed)
    assert np.max(np.abs(both[:50] - falling[:50])) < 1e-8 and np.max(np.abs(both - falling)) > 0.1
    assert np.mean((both - falling)[rising]) > 0.005


@pytest.mark.skipif(not QST01.exists(), reason=f"{QST01} not found")
def test_an_axis_diverging_at_its_start_is_named_with_the_way_out(cli, tmp_path):
    """fAttas_qst01 moves the ailerons too, so `estimate --method oem` fits both axes; the lateral
    model's equation-error start diverges on that stall flight. The one line names the axis and
    --axis; with --axis longitudinal the same command estimates."""
    assert cli("import", QST01, "-o", tmp_path / "qst01").returncode == 0
    out = tmp_path / "e.json"
    res = cli("estimate", tmp_path / "qst01.csv", "--method", "oem", "--max-iterations", "2", "-o", out)
    lines = res.stderr.strip().splitlines()
    assert res.returncode == 2 and len(lines) == 1 and "lateral axis: the model diverges at the start values" in lines[0], res.stderr
    assert "--axis" in lines[0] and not out.exists()
    ok = cli("estimate", tmp_path / "qst01.csv", "--method", "oem", "--axis", "longitudinal", "--max-iterations", "2",
             "-o", out)
    assert ok.returncode == 0 and out.exists(), ok.stderr
