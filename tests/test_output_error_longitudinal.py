"""Output error and least squares on the longitudinal axis, against the JSBSim ATTAS's truth
(the sidecar's CL, CD, Cm derivatives, which the estimators never read)."""

from __future__ import annotations

import numpy as np
import pytest

from flightid.errors import FlightIDError
from flightid.estimators.least_squares import LeastSquares
from flightid.estimators.output_error import OutputError, simulate_outputs
from flightid.manoeuvres import preset
from flightid.records import LATERAL_PARAMETERS, LONGITUDINAL_PARAMETERS, Estimate, FlightRecord
from flightid.noise import LONGITUDINAL_NOISE_CHANNELS, NOISE_CHANNELS, add_noise
from flightid.simulation import simulate


@pytest.fixture(scope="module")
def elv3211():
    return {kts: simulate(preset("elv3211"), model="jsbsim", speed_kts=kts) for kts in (160, 220)}


def errors_pct(est, record) -> dict:
    truth = record.meta["truth"]
    return {p: 100.0 * (est.value(p) - truth[p]) / abs(truth[p]) for p in LONGITUDINAL_PARAMETERS}


#: Noiseless 25 Hz records, measured |error| % at 160 / 220 kn: CL_q 3.37 / 0.42, CL_de 1.03 /
#: 0.45, every other derivative 0.63 or less. What is left is the model's elevator, linearly
#: interpolated between the 25 Hz samples where JSBSim's actuator moved it along a curve: at
#: 125 Hz every error is below 0.13 % (next test).
WEAK = {"CL_q": 4.5, "CL_de": 1.5}


@pytest.mark.parametrize("kts", [160, 220])
def test_oem_recovers_the_longitudinal_truth_noiseless(elv3211, kts):
    rec = elv3211[kts]
    est = OutputError().fit(rec)
    d = est.diagnostics
    assert d["axes"] == ["longitudinal"] and "elv3211: longitudinal" in d["axis_selection"]
    assert d["converged"] and d["model"]["axis"] == "longitudinal"
    for p, e in errors_pct(est, rec).items():
        assert abs(e) < WEAK.get(p, 1.0), (p, e)
    assert set(est.parameters) == set(LONGITUDINAL_PARAMETERS)
    assert set(est.fit) == {"CL", "CD", "Cm"} and min(f["R2"] for f in est.fit.values()) > 0.9999
    assert set(d["outputs_fit"]) == {"V", "alpha", "q", "theta", "ax", "az", "qdot", "h"}
    assert set(d["model"]["biases_estimated"]) == {"ax", "az", "qdot"}
    # the estimate's model flown again over the record reproduces what it fitted
    sim = simulate_outputs(est, rec)
    assert list(sim.columns) == ["t", "V", "alpha", "q", "theta", "ax", "az", "qdot", "h"]
    assert np.sqrt(np.mean((sim["alpha"] - rec["alpha"]) ** 2)) < 1e-3 * np.ptp(rec["alpha"])


@pytest.mark.slow
def test_oem_error_vanishes_with_the_input_sampling():
    """At 125 Hz (every JSBSim step recorded) the elevator between samples is no longer
    guessed: every derivative within 0.3 % (measured 0.13 % at most, CL_q)."""
    rec = simulate(preset("elv3211"), model="jsbsim", speed_kts=220, rate_hz=125, integration_hz=125)
    for p, e in errors_pct(OutputError().fit(rec), rec).items():
        assert abs(e) < 0.3, (p, e)


@pytest.mark.parametrize("kts", [160, 220])
def test_oem_at_two_percent_noise_within_three_std(elv3211, kts):
    """2 % noise on V, alpha, q, theta, ax, az, qdot, h (seed 3): measured largest
    |estimate - truth| / std 2.1 at 160 kn, 1.5 at 220 kn."""
    noisy = add_noise(elv3211[kts], 2.0, seed=3)
    est = OutputError().fit(noisy)
    truth = noisy.meta["truth"]
    for p in LONGITUDINAL_PARAMETERS:
        assert est.std(p) is not None and est.std(p) > 0, p
        assert abs(est.value(p) - truth[p]) < 3.0 * est.std(p), (p, est.value(p), truth[p], est.std(p))
    # the bounds are the noise's, not the model error's: Cm_alpha's well under 1 %
    assert est.std("Cm_alpha") < 0.01 * abs(truth["Cm_alpha"])


def test_least_squares_longitudinal_noiseless(elv3211):
    """Equation error on the JSBSim coefficients: exact to 2e-5 (measured 1.5e-5, Cm_q)."""
    for rec in elv3211.values():
        est = LeastSquares().fit(rec)
        assert est.diagnostics["axes"] == ["longitudinal"]
        for p, e in errors_pct(est, rec).items():
            assert abs(e) < 2e-3, (p, e)


def test_least_squares_longitudinal_at_two_percent_noise_within_three_std(elv3211):
    """Measured largest |estimate - truth| / std 1.5 (160 kn) and 1.6 (220 kn), seed 3."""
    for rec in elv3211.values():
        est = LeastSquares().fit(add_noise(rec, 2.0, seed=3))
        for p in LONGITUDINAL_PARAMETERS:
            assert abs(est.value(p) - rec.meta["truth"][p]) < 3.0 * est.std(p), p


def test_noise_on_an_elevator_record_goes_on_the_longitudinal_channels(elv3211):
    rec = elv3211[160]
    noisy = add_noise(rec, 2.0, seed=1)
    std = noisy.meta["sensor_truth"]["noise_std"]
    assert set(std) == {c for c in NOISE_CHANNELS + LONGITUDINAL_NOISE_CHANNELS if rec.has(c)}
    # about the trim: the airspeed's excursion, not its 105 m/s
    assert std["V"] == pytest.approx(0.02 * np.max(np.abs(rec["V"] - rec["V"][0])))
    assert 0.01 < std["V"] < 0.05 and np.all(noisy["de"] == rec["de"])
    lateral = simulate(preset("case1"), model="jsbsim", speed_kts=160, duration=4.0)
    assert set(add_noise(lateral, 2.0).meta["sensor_truth"]["noise_std"]) == set(NOISE_CHANNELS)


@pytest.fixture(scope="module")
def combined():
    return simulate(preset("combined"), model="jsbsim", speed_kts=160)


def test_both_axes_from_one_run(combined):
    """Elevator, aileron and rudder 3-2-1-1s in one record: auto fits both axes, each with the
    other's motion from the record; the lateral and longitudinal tables in one estimate."""
    ls = LeastSquares().fit(combined)
    est = OutputError(start={p: ls.value(p) for p in LATERAL_PARAMETERS + LONGITUDINAL_PARAMETERS}).fit(combined)
    d = est.diagnostics
    assert d["axes"] == ["lateral", "longitudinal"] and "combined: lateral and longitudinal" in d["axis_selection"]
    assert d["lateral"]["model"]["axis"] == "lateral" and d["longitudinal"]["model"]["axis"] == "longitudinal"
    assert set(est.parameters) == set(LATERAL_PARAMETERS + LONGITUDINAL_PARAMETERS)
    assert set(est.fit) == {"Cy", "Cl", "Cn", "CL", "CD", "Cm"}
    truth = combined.meta["truth"]
    for p in ("CL_alpha", "Cm_alpha", "Cm_q", "Cm_de", "Cl_p", "Cl_da", "Cn_beta", "Cn_dr"):
        assert abs(est.value(p) - truth[p]) < 0.02 * abs(truth[p]), (p, est.value(p), truth[p])
    sim = simulate_outputs(est, combined)
    assert {"beta", "p", "ay", "V", "alpha", "az"} <= set(sim.columns)
    assert np.sqrt(np.mean((sim["alpha"] - combined["alpha"]) ** 2)) < 2e-3 * np.ptp(combined["alpha"])


def test_axis_option_errors(elv3211, combined):
    rec = elv3211[160]
    only = FlightRecord(rec.data.drop(columns=["beta", "p", "r", "phi", "da", "dr", "ay", "pdot", "rdot"]), rec.meta,
                        "longitudinal only")
    with pytest.raises(FlightIDError, match="longitudinal only: channels 'beta', 'p', 'r', 'phi', 'da', 'dr' missing"):
        OutputError(axis="lateral").fit(only)
    with pytest.raises(FlightIDError, match="axis must be one of auto, lateral, longitudinal, both"):
        OutputError(axis="pitch").fit(rec)
    with pytest.raises(FlightIDError, match="axis must be one of"):
        LeastSquares(axis="roll").fit(rec)
    # a longitudinal-only record is valid for the longitudinal stages, and auto finds them
    assert LeastSquares().fit(only).diagnostics["axes"] == ["longitudinal"]


def test_cli_estimate_axis(cli, elv3211, tmp_path):
    elv3211[160].write(tmp_path / "elv")
    res = cli("estimate", "elv.csv", "--axis", "longitudinal", "-o", "elv_ls.json", cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    est = Estimate.read(tmp_path / "elv_ls.json")
    assert est.diagnostics["axes"] == ["longitudinal"] and abs(est.value("Cm_alpha") + 1.1) < 1e-4
    assert "Cm_alpha" in res.stdout
    res = cli("estimate", "elv.csv", "--method", "oem", "--axis", "pitch", "-o", "elv_oem.json", cwd=tmp_path)
    assert res.returncode == 2 and res.stderr.strip().splitlines() == [
        "flightid: error: axis must be one of auto, lateral, longitudinal, both; got 'pitch'"]
