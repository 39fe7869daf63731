"""Frequency-domain equation error (fdee, batch and recursive) and output error (fdoe):
the transform against its closed form, recovery of the independent simulators' derivatives
(lateral: simultaneous aileron and rudder sums of sines; longitudinal: another aircraft's
elevator 3-2-1-1; noiseless and at the paper's 2 % noise), the JSBSim elevator 3-2-1-1,
recursive == batch, speed, and one-line errors."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest

from flightid.simulation.independent import lateral as independent_sim
from flightid.errors import FlightIDError
from flightid.estimators import make_estimator
from flightid.estimators.frequency_domain import (FourierAccumulator, FrequencyEquationError, fourier_transform,
                                                  frequency_grid, recursive_path)
from flightid.estimators.frequency_output_error import DERIVATIVES, FrequencyOutputError
from flightid.manoeuvres import preset
from flightid.records import Estimate
from flightid.noise import add_noise

#: Harmonics of the 20 s record each surface moves on: interleaved, so that the two inputs
#: are orthogonal over the record (a simple sum of sines; the multisine design lands apart).
AILERON_HARMONICS = (3, 7, 11, 15, 19, 23, 27)
RUDDER_HARMONICS = (4, 8, 12, 16, 20, 24, 28)


def sum_of_sines(harmonics, period: float, amplitude: float, phase: float):
    def f(t):
        return amplitude * sum(math.sin(2 * math.pi * k / period * t + phase * k * k) for k in harmonics) / 2.5
    return f


def multisine_inputs(period=20.0):
    da = sum_of_sines(AILERON_HARMONICS, period, 0.02, 0.3)
    dr = sum_of_sines(RUDDER_HARMONICS, period, 0.02, 0.5)
    return lambda t: (da(t), dr(t))


@pytest.fixture(scope="module")
def multisine():
    """The independent simulator flying simultaneous aileron and rudder sums of sines, 20 s at 25 Hz."""
    return independent_sim.independent_record(independent_sim.default_aircraft(), independent_sim.default_derivatives(),
                                              multisine_inputs(), duration=20.0, dt=0.04, name="multisine")


def derivatives(est: Estimate) -> list[str]:
    return [k for k in est.parameters if not k.endswith("_0")]


def test_transform_of_a_sine_is_its_closed_form():
    """dt sum sin(w t_k) exp(-i w t_k) over whole periods is -i T/2 at its own frequency and 0
    at another harmonic; an explicit loop agrees on an arbitrary frequency."""
    dt, n = 0.02, 1000  # 20 s
    t = np.arange(n) * dt
    x = np.column_stack([np.sin(2 * np.pi * 0.35 * t), np.cos(2 * np.pi * 0.35 * t) + 4.0])
    X = fourier_transform(t, x, np.array([0.35, 0.7, 0.4321]))
    assert X[0, 0] == pytest.approx(-0.5j * n * dt, abs=1e-9)
    assert X[0, 1] == pytest.approx(0.5 * n * dt, abs=1e-9)  # the constant 4 removed with the mean
    assert abs(X[1, 0]) < 1e-9
    xc = x[:, 0] - x[:, 0].mean()
    loop = dt * sum(xc[k] * complex(math.cos(2 * math.pi * 0.4321 * t[k]), -math.sin(2 * math.pi * 0.4321 * t[k]))
                    for k in range(n))
    assert X[2, 0] == pytest.approx(loop, rel=1e-10)


def test_sample_by_sample_transform_equals_the_batch_one():
    rng = np.random.default_rng(1)
    t, x = np.arange(600) * 0.04, rng.normal(size=(600, 3)) + 2.0
    grid = frequency_grid()
    acc = FourierAccumulator(grid, 3, 0.04, t[0])
    for k in range(len(t)):
        acc.update(t[k], x[k])
    np.testing.assert_allclose(acc.transforms(), fourier_transform(t, x, grid), rtol=1e-10, atol=1e-12)


def test_fdee_noiseless_multisine_is_exact_and_drops_the_biases(multisine):
    """The independent simulator's 15 lateral derivatives (its Cy_0, Cl_0, Cn_0 are not zero);
    measured: 3e-14 relative at most."""
    truth = multisine.meta["truth"]
    est = FrequencyEquationError().fit(multisine)
    assert est.method == "fdee" and set(est.fit) == {"Cy", "Cl", "Cn"}
    assert sorted(est.diagnostics["not_estimated"]) == ["Cl_0", "Cn_0", "Cy_0"]
    assert not any(k.endswith("_0") for k in est.parameters)
    for k in derivatives(est):
        assert est.value(k) == pytest.approx(truth[k], rel=1e-9), k
        assert est.identifiable(k)
    # the default grid: 0.1 Hz in steps of 0.04 Hz up to 2 Hz (1.98 the last step within it)
    assert est.diagnostics["frequencies_hz"] == pytest.approx(0.1 + 0.04 * np.arange(48))
    assert est.fit["Cl"]["R2"] > 1 - 1e-12  # the bias removed with the mean, not modelled


def test_fdee_2pct_noise_within_3_reported_std(multisine):
    """The paper's 2 % noise, 5 seeds: every derivative within 3 reported std of the truth and
    the stds not inflated. Measured over 20 seeds: largest |error|/std 2.81, RMS 1.08."""
    truth = multisine.meta["truth"]
    z = []
    for seed in range(5):
        est = FrequencyEquationError().fit(add_noise(multisine, 2.0, seed))
        assert est.warnings == []
        z += [(est.value(k) - truth[k]) / est.std(k) for k in derivatives(est)]
    z = np.abs(z)
    assert z.max() < 3.0
    assert 0.6 < np.sqrt(np.mean(z ** 2)) < 1.5


@pytest.fixture(scope="module")
def elv3211():
    from flightid.simulation.jsbsim import simulate_jsbsim

    return simulate_jsbsim(preset("elv3211"), 160.0)


def test_fdee_longitudinal_jsbsim_elevator(elv3211):
    """The JSBSim ATTAS elevator 3-2-1-1 at 160 kn: CL, CD, Cm derivatives of the tables
    (measured noiseless: 1.3e-5 relative at most, CL_q and Cm_q), and at 2 % noise within 3
    reported std (measured over 10 seeds at 160 and 220 kn: largest 2.83, RMS 1.01)."""
    truth = elv3211.meta["truth"]
    est = FrequencyEquationError().fit(elv3211)
    assert est.diagnostics["axes"] == ["longitudinal"]
    assert sorted(est.diagnostics["not_estimated"]) == ["CD_0", "CL_0", "Cm_0"]
    assert set(est.parameters) == {"CL_alpha", "CL_q", "CL_de", "CD_alpha", "CD_alpha2", "CD_de",
                                   "Cm_alpha", "Cm_q", "Cm_de"}
    for k in est.parameters:
        assert est.value(k) == pytest.approx(truth[k], rel=5e-5), k
    z = []
    for seed in range(3):
        noisy = FrequencyEquationError(axis="longitudinal").fit(add_noise(elv3211, 2.0, seed))
        z += [(noisy.value(k) - truth[k]) / noisy.std(k) for k in noisy.parameters]
    assert np.max(np.abs(z)) < 3.0


def test_fdee_longitudinal_independent_generator(independent_longitudinal):
    """Another aircraft from the independent longitudinal simulator (offset flow and
    acceleration sensors, a moment reference, a thrust line), its elevator 3-2-1-1: noiseless
    within 0.5 % (measured: CL_q 0.27 %, the rest below 0.1 %, as ls); at 2 % noise, seeds 0-4,
    within 3 reported std (measured over 20 seeds: largest |error|/std 3.12, one of 180 above
    3, RMS 1.09)."""
    rec = independent_longitudinal  # its sensors and moment reference offset: conftest
    truth = rec.meta["truth"]
    est = FrequencyEquationError().fit(rec)
    assert len(est.parameters) == 9
    for k in est.parameters:
        assert est.value(k) == pytest.approx(truth[k], rel=5e-3), k
    z = []
    for seed in range(5):
        noisy = FrequencyEquationError().fit(add_noise(rec, 2.0, seed))
        z += [(noisy.value(k) - truth[k]) / noisy.std(k) for k in noisy.parameters]
    assert np.max(np.abs(z)) < 3.0
    assert 0.6 < np.sqrt(np.mean(np.square(z))) < 1.5


def test_recursive_final_estimate_is_the_batch_one(multisine):
    noisy = add_noise(multisine, 2.0, 7)
    batch = FrequencyEquationError().fit(noisy)
    rec = FrequencyEquationError(recursive=True, every=1.0).fit(noisy)
    h = rec.diagnostics["recursive"]
    assert h["t_s"][:3] == pytest.approx([1.0, 2.0, 3.0])
    assert h["t_s"][-1] == pytest.approx(len(noisy) * noisy.dt)
    for k in derivatives(batch):
        assert h["parameters"][k]["value"][-1] == pytest.approx(batch.value(k), rel=1e-9, abs=1e-12), k
        assert h["parameters"][k]["std"][-1] == pytest.approx(batch.std(k), rel=1e-6), k
        assert rec.value(k) == batch.value(k)
    # it converges: the std of Cl_p falls by more than 5 times from 4 s to the end
    s = h["parameters"]["Cl_p"]["std"]
    assert s[3] > 5 * s[-1]


def test_speed_batch_and_per_sample_update():
    """fdee on 1,500 samples under 0.1 s (best of 3), a sample's transform update under 1 ms: CPU
    seconds of this process, which a machine shared with other work does not inflate as it does
    the wall clock."""
    rec = independent_sim.independent_record(independent_sim.default_aircraft(), independent_sim.default_derivatives(),
                                             multisine_inputs(60.0), duration=59.96, dt=0.04)
    assert len(rec) == 1500

    def cpu_seconds(work):
        t0 = time.process_time()
        work()
        return time.process_time() - t0

    assert min(cpu_seconds(lambda: FrequencyEquationError().fit(rec)) for _ in range(3)) < 0.1
    grid = frequency_grid()
    acc = FourierAccumulator(grid, 8, 0.04)
    x = np.ones(8)
    assert cpu_seconds(lambda: [acc.update(k * 0.04, x) for k in range(1500)]) / 1500 < 1e-3


def test_fdoe_recovers_the_lateral_derivatives(multisine):
    """Transfer functions of the linearised model against the simulator's nonlinear motion:
    noiseless within 3 % (measured: Cy_p 1.9 %, the rest below 0.7 %); at 2 % noise within 3
    reported std (measured over 20 seeds: largest 2.89, RMS 1.09)."""
    truth = multisine.meta["truth"]
    est = FrequencyOutputError().fit(multisine)
    assert list(est.parameters) == list(DERIVATIVES)
    for k in DERIVATIVES:
        assert est.value(k) == pytest.approx(truth[k], rel=0.03), k
    assert min(est.diagnostics["outputs_fit"].values()) > 0.999
    for seed in (0, 1):
        noisy = FrequencyOutputError().fit(add_noise(multisine, 2.0, seed))
        z = [(noisy.value(k) - truth[k]) / noisy.std(k) for k in DERIVATIVES]
        assert np.max(np.abs(z)) < 3.0, seed


def test_identical_inputs_give_a_combination(multisine):
    """Aileron and rudder moved identically (the paper's case 4) through the shared diagnosis."""
    same = sum_of_sines(AILERON_HARMONICS, 20.0, 0.02, 0.3)
    rec = independent_sim.independent_record(independent_sim.default_aircraft(), independent_sim.default_derivatives(),
                                             lambda t: (same(t), same(t)), duration=20.0, dt=0.04)
    est = FrequencyEquationError().fit(rec)
    assert not est.identifiable("Cl_da") and not est.identifiable("Cl_dr")
    truth = rec.meta["truth"]
    combo = est.diagnostics["combinations"]["Cl_da + Cl_dr"]
    assert combo["value"] == pytest.approx(truth["Cl_da"] + truth["Cl_dr"], rel=1e-6)


def test_bad_grids_are_one_line_errors(multisine, cli, tmp_path):
    with pytest.raises(FlightIDError, match="above the Nyquist frequency 12.5 Hz"):
        FrequencyEquationError(band=(0.1, 13.0)).fit(multisine)
    with pytest.raises(FlightIDError, match=r"too few frequencies \(3\) for the 5 parameters of Cy"):
        FrequencyEquationError(frequencies=[0.3, 0.5, 0.7]).fit(multisine)
    with pytest.raises(FlightIDError, match=r"record too short \(20.04 s\) for the lowest frequency 0.04 Hz"):
        FrequencyOutputError(band=(0.04, 1.0)).fit(multisine)
    with pytest.raises(FlightIDError, match="above 0 Hz"):
        make_estimator("fdee", frequencies=[0.0, 0.5])
    no_phi, no_ay = multisine.copy(), multisine.copy()
    no_phi.data, no_ay.data = no_phi.data.drop(columns=["phi"]), no_ay.data.drop(columns=["ay"])
    with pytest.raises(FlightIDError, match="channel 'phi' missing, needed for the lateral axis"):
        FrequencyOutputError().fit(no_phi)  # checked as oem's records
    with pytest.raises(FlightIDError, match="channel 'ay' missing, needed for the lateral axis"):
        FrequencyEquationError().fit(no_ay)  # checked as ls's records
    independent_sim.write_record(multisine, tmp_path / "ms")
    r = cli("estimate", tmp_path / "ms.csv", "--method", "fdee", "--band", "0.1,20", "-o", tmp_path / "e.json")
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "Nyquist" in r.stderr
    r = cli("estimate", tmp_path / "ms.csv", "--method", "fdoe", "--recursive", "-o", tmp_path / "e.json")
    assert r.returncode == 2 and "--recursive does not apply to --method fdoe" in r.stderr


@pytest.mark.usefixtures("no_pixels")
def test_cli_recursive_writes_the_history_and_the_report_plots_it(multisine, cli, tmp_path):
    independent_sim.write_record(add_noise(multisine, 2.0, 3), tmp_path / "ms")
    out = tmp_path / "fdee.json"
    r = cli("estimate", tmp_path / "ms.csv", "--method", "fdee", "--recursive", "--every", "2", "-o", out)
    assert r.returncode == 0, r.stderr
    est = Estimate.read(out)
    csv = recursive_path(out)
    assert csv.name == "fdee.recursive.csv"
    import pandas as pd

    table = pd.read_csv(csv)
    assert list(table.columns) == ["axis", "t_s", "parameter", "value", "std"]
    last = table[table.t_s == table.t_s.max()].set_index("parameter")
    for k in derivatives(est):
        assert last.loc[k, "value"] == pytest.approx(est.value(k), rel=1e-8)
    assert sorted(set(table.t_s))[:2] == [2.0, 4.0]
    r = cli("compare", out, "--truth", tmp_path / "ms.json", "-o", tmp_path / "report")
    assert r.returncode == 0, r.stderr
    md = (tmp_path / "report" / "report.md").read_text()
    assert "## Recursive estimation: convergence" in md
    for c in ("Cy", "Cl", "Cn"):
        assert (tmp_path / "report" / f"recursive_fdee_{c}.png").exists()


def test_config_methods_take_the_frequency_options():
    from flightid.runs.config import parse_methods

    (m,) = parse_methods([{"method": "fdee", "band": [0.2, 1.5], "step": 0.05, "recursive": True}])
    assert make_estimator(m.method, **m.options_for(0))._grid()[[0, -1]] == pytest.approx([0.2, 1.5])
    with pytest.raises(FlightIDError, match=r"\[\[methods\]\] #1: step \(Hz\) must be a number"):
        parse_methods([{"method": "fdoe", "step": -1}])
