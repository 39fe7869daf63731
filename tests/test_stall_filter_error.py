"""Filter error with Kirchhoff's stall model (the separation point a state of the filter): without
process noise it is output error's fit; on the independent simulator's stall flown through an
elevator disturbance the record does not show (process noise: no estimator's model knows it)
it recovers the independent truth, separation and lift slope included, where output error's
rule holds the separation at the coefficient form's values; the command line runs it."""

from __future__ import annotations

import functools
from pathlib import Path

import numpy as np
import pytest

from flightid.estimators.filter_error import FilterError
from flightid.estimators.output_error import OutputError
from flightid.models import kirchhoff as K
from flightid.noise import add_noise
from flightid.records import Estimate
from flightid.simulation.independent import longitudinal as L
from flightid.simulation.independent.lateral import dryden_gust

STALL = {"a1": 25.0, "alpha_star": 0.20, "tau1": 0.3, "tau2": 0.4, "CD_sep": 0.05, "Cm_sep": -0.06}
CHANNELS = ("V", "alpha", "q", "theta", "ax", "az", "qdot", "h")
QST01 = Path(__file__).resolve().parents[1].parent / "shared" / "reference" / "attas" / "fAttas_qst01.asc"


def _pull(t):
    """test_stall.py's pull: a 3-2-1-1, a slow pull through the stall with another 3-2-1-1, the release."""
    a = L.elevator_3211(unit=0.6, amplitude=-0.03, start=0.5)
    b = L.elevator_3211(unit=0.6, amplitude=-0.02, start=9.0)
    return -0.08 * min(max((t - 4) / 4, 0), 1) + 0.08 * min(max((t - 14) / 2, 0), 1) + a(t) + b(t)


@functools.lru_cache
def _disturbed_stall():
    """The independent simulator's stall (20 s, 90 m/s) flown with the pull plus a smooth elevator
    disturbance (a Dryden-spectrum sum of sinusoids, 0.003 rad std) that the record's de leaves
    out: the pitching moment and lift no recorded input explains; 1 % noise on the outputs.
    Simulated once for the tests here, which only read it."""
    gust = dryden_gust(0.003, length=50.0, V=90.0, seed=1)
    rec = L.independent_longitudinal_record(inputs=lambda t: _pull(t) + gust(t), duration=20.0, V=90.0,
                                            stall=STALL, name="disturbed")
    rec.data["de"] = rec["de"] - np.array([gust(t) for t in rec.t])
    return rec, add_noise(rec, 1.0, seed=1, channels=CHANNELS)


@functools.lru_cache
def _fits():
    rec, noisy = _disturbed_stall()
    return (OutputError(model="kirchhoff", axis="longitudinal").fit(noisy),
            FilterError(model="kirchhoff", axis="longitudinal", process_noise="zero", tolerance=1e-6).fit(noisy))


def test_fem_without_process_noise_is_output_errors_stall_fit():
    """``process_noise="zero"`` (and output error's tolerance): no gain, the filter is the
    simulation: the two stages hold the same separation parameters and give output error's values
    and stds (analytic sensitivities there, differences of the whole filter here)."""
    oem, fem = _fits()
    assert fem.diagnostics["stall_stages"]["held"].keys() == oem.diagnostics["stall_stages"]["held"].keys()
    assert "filter_rule" not in fem.diagnostics["stall_stages"] and fem.diagnostics["converged"]
    for p, v in oem.parameters.items():
        assert fem.parameters[p]["value"] == pytest.approx(v["value"], rel=1e-4, abs=1e-3 * v["std"]), p
        assert fem.parameters[p]["std"] == pytest.approx(v["std"], rel=1e-2), p


def test_fem_recovers_the_stall_through_process_noise():
    """Default filter error on the disturbed stall: process noise kept by its test, the gain
    correcting the separation point; the filter's bounds free the separation's shape that output
    error's rule holds (measured: x_a1, x_tau1, x_tau2 held, 3.1-3.7 std from the truth), and every
    one of the 18 parameters is within 3 std of the independent truth (measured: 1.37 std at most,
    CL_alpha), CL_alpha's std a tenth of output error's."""
    rec, noisy = _disturbed_stall()
    oem = _fits()[0]
    fem = FilterError(model="kirchhoff", axis="longitudinal").fit(noisy)
    d, truth = fem.diagnostics, rec.meta["truth"]
    assert d["converged"] and d["process_noise"]["test"]["significant"] and d["process_noise"]["F"]["q"] > 0
    gain = d["kalman_gain"]
    assert gain["states"][-1] == "x" and np.max(np.abs(gain["matrix"][-1])) > 0
    assert set(oem.diagnostics["stall_stages"]["held"]) == {"x_a1", "x_tau1", "x_tau2"}
    rule = d["stall_stages"]["filter_rule"]
    assert d["stall_stages"]["held"] == {} and sorted(rule["freed"]) == ["x_a1", "x_tau1", "x_tau2"]
    assert rule["kept"] == "the fit with the freed ones" and set(rule["bounds"]) >= set(K.KIRCHHOFF_PARAMETERS)
    for p in K.KIRCHHOFF_PARAMETERS:
        v = fem.parameters[p]
        assert "held" not in v and abs(v["value"] - truth[p]) < 3.0 * v["std"], (p, v, truth[p])
    assert fem.parameters["CL_alpha"]["std"] < 0.2 * oem.parameters["CL_alpha"]["std"]


def test_fem_stall_on_the_command_line(tmp_path, cli):
    """``flightid estimate REC.csv --method fem --model kirchhoff``: written, the 18 parameters, the
    separation point among the filter's states; ``--process-noise`` may name it."""
    noisy = _disturbed_stall()[1]
    noisy.write(tmp_path / "stall.csv")
    r = cli("estimate", tmp_path / "stall.csv", "--method", "fem", "--model", "kirchhoff", "--axis", "longitudinal",
            "--process-noise", "q,x", "-o", tmp_path / "fem.json")
    assert r.returncode == 0, r.stderr
    est = Estimate.read(tmp_path / "fem.json")
    assert est.method == "fem" and set(K.KIRCHHOFF_PARAMETERS) <= set(est.parameters)
    assert est.diagnostics["process_noise"]["estimated"] == ["q", "x"]
    assert est.diagnostics["process_noise"]["F"]["q"] > 0


@pytest.mark.slow
@pytest.mark.skipif(not QST01.exists(), reason=f"ATTAS record not found at {QST01}")
def test_fem_flies_the_stall_of_fattas_qst01(tmp_path):
    """fAttas_qst01 (through its CSV, as the command line reads it) in 23.5-s segments with the
    pitch-rate bias: filter error runs to an estimate (its values flown without the filter may
    diverge: the filter's rule probes with the filter), keeps process noise, and holds the
    separation's shape and CL_ih as output error does on this flight, which reaches the stall's
    onset only."""
    from flightid.importers import import_file
    from flightid.records import FlightRecord

    import_file(QST01)[0].write(tmp_path / "qst01")
    rec = FlightRecord.read(tmp_path / "qst01.csv")
    fem = FilterError(model="kirchhoff", axis="longitudinal", segments=23.5, biases=["ax", "az", "qdot", "q"]).fit(rec)
    d = fem.diagnostics
    assert d["process_noise"]["test"]["significant"] and "filter_rule" in d["stall_stages"]
    assert set(d["stall_stages"]["held"]) == {"x_a1", "x_alpha_star", "x_tau1", "x_tau2", "CL_ih"}
    assert all(np.isfinite(fem.parameters[p]["value"]) for p in K.KIRCHHOFF_PARAMETERS)
