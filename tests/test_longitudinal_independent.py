"""ls, oem and refined Delta on the longitudinal axis of records from another aircraft, written
by a simulator that shares no code with flightid (:mod:`flightid.simulation.independent.longitudinal`): the record
carries only longitudinal channels, a thrust line, and offset flow and acceleration sensors."""

from __future__ import annotations

import json

import numpy as np
import pytest

from flightid.simulation.independent import longitudinal as lon_sim
from flightid import LeastSquares, OutputError, RefinedDelta
from flightid.records import LONGITUDINAL_PARAMETERS, read_records
from flightid.noise import add_noise

SENSORS = dict(flow_position=(6.0, 0.0, 0.3), accel_position=(0.5, 0.0, 0.2), moment_reference=(0.15, 0.0, 0.0))


@pytest.fixture(scope="module")
def jet_record(tmp_path_factory, independent_longitudinal):
    """The record as another tool writes it: plain pandas CSV and json sidecar, read back by flightid."""
    rec = independent_longitudinal
    stem = tmp_path_factory.mktemp("jet") / "jet_elv"
    rec.data.to_csv(f"{stem}.csv", index=False, float_format="%.15g")
    with open(f"{stem}.json", "w") as f:
        json.dump(rec.meta, f)
    return read_records([f"{stem}.csv"])[0]


def errors_pct(est, truth) -> dict:
    return {p: 100.0 * (est.value(p) - truth[p]) / abs(truth[p]) for p in LONGITUDINAL_PARAMETERS}


@pytest.mark.parametrize("method", ["ls", "oem", "delta-refined"])
def test_noiseless_within_one_percent(jet_record, method):
    """Measured largest |error|: ls 0.26 % (CL_q), oem 0.00 %, refined Delta 0.48 % (CL_q)."""
    estimator = {"ls": LeastSquares(), "oem": OutputError(), "delta-refined": RefinedDelta()}[method]
    est = estimator.fit(jet_record)
    assert est.diagnostics.get("axes", ["longitudinal"]) == ["longitudinal"]
    errors = errors_pct(est, jet_record.meta["truth"])
    assert max(abs(e) for e in errors.values()) < 1.0, errors
    if method == "oem":
        assert max(abs(e) for e in errors.values()) < 0.05, errors


@pytest.mark.parametrize("method", ["ls", "oem"])
def test_two_percent_noise_within_three_std(jet_record, method):
    noisy = add_noise(jet_record, 2.0, seed=4)
    est = (LeastSquares() if method == "ls" else OutputError()).fit(noisy)
    truth = noisy.meta["truth"]
    z = {p: (est.value(p) - truth[p]) / est.std(p) for p in LONGITUDINAL_PARAMETERS}
    assert max(abs(v) for v in z.values()) < 3.0, z


def _doublet_at_samples(t):
    """An ideal elevator doublet whose steps fall on sample instants (t = 1, 2, 3 s at 25 Hz)."""
    return -0.03 if 1.0 <= t < 2.0 else (0.03 if 2.0 <= t < 3.0 else 0.0)


def test_output_error_holds_step_inputs_stepping_at_samples():
    """A simulator that holds its inputs between samples (steps at the sample instants, first
    read at the step's sample): linear interpolation between the samples leads every step by
    half a sample, which CL_q follows (measured 121 % off, noiseless); input_hold="auto" sees
    piecewise-constant inputs, fits the three holds and keeps "previous" (measured < 0.01 %)."""
    rec = lon_sim.independent_longitudinal_record(inputs=_doublet_at_samples)
    truth = rec.meta["truth"]
    held = OutputError().fit(rec)
    assert held.diagnostics["input_hold"]["chosen"] == "previous"
    assert max(abs(e) for e in errors_pct(held, truth).values()) < 0.05
    linear = OutputError(input_hold="linear").fit(rec)
    assert abs(errors_pct(linear, truth)["CL_q"]) > 20


def test_input_hold_tables():
    """The tables the RK4 interpolates between: the controls' columns held, the others linear."""
    from flightid.models.lateral import held_tables

    ex = np.column_stack([[0.0, 0.0, 1.0, 1.0], [0.0, 1.0, 2.0, 3.0]])
    same = held_tables(ex, (0,), "linear")
    assert same[0] is ex and same[1] is ex
    start, end = held_tables(ex, (0,), "previous")  # interval i runs from start[i] to end[i + 1]
    assert [(start[i, 0], end[i + 1, 0]) for i in range(3)] == [(0, 0), (0, 0), (1, 1)]
    start, end = held_tables(ex, (0,), "next")
    assert [(start[i, 0], end[i + 1, 0]) for i in range(3)] == [(0, 0), (1, 1), (1, 1)]
    assert np.array_equal(start[:, 1], ex[:, 1]) and np.array_equal(end[:, 1], ex[:, 1])
