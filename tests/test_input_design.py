"""Multisine input design: orthogonal harmonic sets, minimum peak factor, at rest at both
ends; the msine presets flown by both simulators; every method separates aileron and rudder
on them where it cannot on case 4."""

from __future__ import annotations

import json

import numpy as np
import pytest

from flightid.errors import FlightIDError
from flightid.estimators import make_estimator
from flightid.input_design import (_multisine, band_harmonics, design_multisines, relative_peak_factor,
                                   schroeder_phases)
from flightid.manoeuvres import MULTISINE_PRESETS, preset
from flightid.runs.config import case_name
from flightid.simulation.lateral import simulate_lateral
from flightid.units import DEG

BAND, SECONDS = (0.1, 1.5), 20.0


@pytest.fixture(scope="module")
def three():
    return design_multisines(("da", "dr", "de"), BAND, SECONDS, {"da": 2 * DEG, "dr": 2 * DEG, "de": 1.5 * DEG})


def sampled(design, rate_hz=200.0):
    """The design's inputs on their own sample grid over one period (not the design's grid)."""
    t = np.arange(int(SECONDS * rate_hz)) / rate_hz
    return t, np.array([design.evaluate(t, s) for s in design.surfaces])


def test_three_inputs_orthogonal_with_low_peak_factor(three):
    t, u = sampled(three)
    c = np.corrcoef(u)
    assert np.max(np.abs(c - np.eye(3))) < 1e-3          # the target
    assert np.max(np.abs(np.array(three.report()["correlation"]) - np.eye(3))) < 1e-3
    for s, row in zip(three.surfaces, u):
        rpf = (row.max() - row.min()) / (2 * np.sqrt(2) * np.sqrt(np.mean(row ** 2)))
        assert rpf < 1.2, (s, rpf)                        # the target for 3 inputs
        assert three.relative_peak_factors()[s] == pytest.approx(rpf, abs=0.01)
    # peak deflections as asked, at rest at both ends of the period
    for s, peak in (("da", 2.0), ("dr", 2.0), ("de", 1.5)):
        assert np.max(np.abs(three.evaluate(np.linspace(0, SECONDS, 40001), s))) == pytest.approx(peak * DEG, rel=1e-3)
        assert np.abs(three.evaluate(np.array([0.0, SECONDS]), s)).max() < 1e-9 * DEG


def test_harmonics_dealt_out_disjoint_across_the_band(three):
    sets = [set(three.harmonics[s].tolist()) for s in three.surfaces]
    assert set().union(*sets) == set(range(2, 31))       # 0.1-1.5 Hz over 20 s: k = 2..30
    assert all(not (a & b) for i, a in enumerate(sets) for b in sets[i + 1:])
    for s in three.surfaces:                             # each spread over the band, not a sub-band
        f = three.frequencies(s)
        assert f.min() <= 0.2 and f.max() >= 1.4 and len(f) >= 9
    # the spectrum of the sampled inputs: each surface's power only at its own harmonics
    t, u = sampled(three, 25.0)
    spectrum = np.abs(np.fft.rfft(u, axis=1)) * 2 / len(t)
    for row, s in zip(spectrum, three.surfaces):
        k = three.harmonics[s]
        np.testing.assert_allclose(row[k], three.amplitudes[s], rtol=1e-9)
        others = np.setdiff1d(np.arange(len(row)), k)
        assert np.max(row[others]) < 1e-12


def test_optimised_phases_beat_schroeder_and_power_shaping():
    k = band_harmonics(BAND, SECONDS)[0::3]
    a = np.ones(len(k))
    t = np.arange(4096) * SECONDS / 4096
    schroeder = relative_peak_factor(_multisine(k, a, schroeder_phases(a ** 2), SECONDS, t))
    design = design_multisines(("da", "dr", "de"), BAND, SECONDS, 2 * DEG)
    assert design.relative_peak_factors()["da"] < schroeder - 0.1  # measured: 1.15 against 1.34
    shaped = design_multisines(("da", "dr"), BAND, SECONDS, 2 * DEG, power=lambda f: f ** -2.0)
    f, amp = shaped.frequencies("dr"), shaped.amplitudes["dr"]
    np.testing.assert_allclose(amp * f, amp[0] * f[0], rtol=1e-12)   # amplitude ~ sqrt(power) = 1/f
    weights = {"da": np.arange(1, 16), "dr": np.ones(14)}
    by_weight = design_multisines(("da", "dr"), BAND, SECONDS, 2 * DEG, power=weights)
    np.testing.assert_allclose(by_weight.amplitudes["da"] ** 2 / by_weight.amplitudes["da"][0] ** 2,
                               np.arange(1, 16), rtol=1e-12)


@pytest.mark.parametrize("kwargs, words", [
    ({"rate_hz": 2.0}, "Nyquist"),
    ({"band_hz": (0.1, 0.2), "duration": 10.0}, "too few for 3 surfaces"),
    ({"band_hz": (1.5, 0.1)}, "0 <= f0 < f1"),
    ({"duration": 0.0}, "duration must be positive"),
    ({"surfaces": ("da", "dx")}, "distinct names among da, dr, de"),
    ({"amplitude": {"da": 1.0}}, "no amplitude for dr, de"),
    ({"power": {"da": [1.0, 2.0]}}, "one positive weight for each of its 10 harmonics"),
    ({"band_hz": (0.0, 10.0), "duration": 100.0}, "more than 200"),
])
def test_bad_designs_are_refused_in_one_line(kwargs, words):
    args = {"surfaces": ("da", "dr", "de"), "band_hz": BAND, "duration": SECONDS, "amplitude": 0.03, **kwargs}
    with pytest.raises(FlightIDError, match=words):
        design_multisines(**args)


def test_multisine_presets_are_manoeuvres_and_config_cases():
    from flightid.input_design import cached_design

    cached_design.cache_clear()
    for name, surfaces in MULTISINE_PRESETS.items():
        m = preset(name)
        assert cached_design.cache_info().currsize == 0  # built for its duration: nothing designed yet
        assert m.name == name and m.duration == 20.0 and case_name(name, "here") == name
        t = np.arange(0.0, 20.0, 0.04)
        u = m.evaluate(t)
        moving = [s for s in ("da", "dr", "de") if np.ptp(u[s]) > 0]
        assert tuple(moving) == surfaces
        quiet = (t < 1.0) | (t > 19.0)                    # the 18 s multisines from 1 s, at rest outside
        assert all(np.max(np.abs(u[s][quiet])) < 1e-9 for s in surfaces)
        assert max(abs(np.corrcoef(u[a], u[b])[0, 1]) for a in surfaces for b in surfaces if a < b) < 1e-3
        assert "multisine 0.1-1.5 Hz" in m.describe() and cached_design.cache_info().currsize == 1
        cached_design.cache_clear()


def test_design_inputs_cli(cli, tmp_path):
    r = cli("design-inputs", "--surfaces", "da,dr,de", "--band", "0.1,1.5", "--duration", "20",
            "--amplitude-deg", "2,2,1.5", "-o", tmp_path / "ms")
    assert r.returncode == 0, r.stderr
    report = json.loads((tmp_path / "ms.json").read_text())
    rows = np.loadtxt(tmp_path / "ms.csv", delimiter=",", skiprows=1)
    assert (tmp_path / "ms.csv").read_text().splitlines()[0] == "t,da,dr,de"
    assert rows.shape == (501, 4) and rows[-1, 0] == pytest.approx(20.0)
    c = np.corrcoef(rows[:-1, 1:].T)                     # one period of samples
    assert np.max(np.abs(c - np.eye(3))) < 1e-3 and report["sampled"]["max_abs_correlation"] < 1e-3
    assert np.max(np.abs(rows[:, 3])) == pytest.approx(1.5 * DEG, rel=0.01)
    for s in ("da", "dr", "de"):
        rpf = report["inputs"][s]["relative_peak_factor"]
        assert rpf < 1.2 and f"{s}: " in r.stdout and f"relative peak factor {rpf:.3f}" in r.stdout
    assert report["inputs"]["de"]["frequencies_hz"][0] == pytest.approx(0.2)
    again = cli("design-inputs", "-o", tmp_path / "ms")
    assert again.returncode == 2 and "exists" in again.stderr
    for args, words in ((("--band", "0.1,20"), "Nyquist"), (("--band", "0.1"), "two frequencies"),
                        (("--amplitude-deg", "2,2,2"), "3 amplitudes for 2 surfaces"),
                        (("--surfaces", "da,xx"), "distinct names")):
        bad = cli("design-inputs", *args, "-o", tmp_path / "bad")
        assert bad.returncode == 2 and words in bad.stderr and len(bad.stderr.strip().splitlines()) == 1


@pytest.fixture(scope="module")
def flown():
    """The 3-DOF ATTAS flying the aileron-rudder multisine, and case 4, at 2 % noise."""
    return {case: simulate_lateral(preset(case), noise_pct=2.0, seed=3) for case in ("msine_ar", "case4")}


CONTROLS = [f"{c}_{x}" for c in ("Cy", "Cl", "Cn") for x in ("da", "dr")]


@pytest.mark.parametrize("method, options", [("ls", {}), ("oem", {}), ("delta-refined", {})])
def test_every_method_separates_aileron_and_rudder_on_the_multisine(flown, method, options):
    rec = flown["msine_ar"]
    truth = rec.meta["truth"]
    est = make_estimator(method, **options).fit(rec)
    assert "unidentifiable" not in est.diagnostics or not est.diagnostics["unidentifiable"]
    for name in CONTROLS:
        assert est.identifiable(name), name
        # within 4 std of truth, and the std small beside the derivative (Cn_da is 0: an absolute floor)
        assert abs(est.value(name) - truth[name]) < 4 * est.std(name), (name, est.value(name), est.std(name))
        assert est.std(name) < max(0.1 * abs(truth[name]), 0.002), (name, est.std(name))
    same = make_estimator(method, **options).fit(flown["case4"])
    for name in CONTROLS:
        assert not same.identifiable(name) and name in same.diagnostics["unidentifiable"]


def test_jsbsim_flies_the_three_surface_multisine_for_both_axes():
    from flightid.simulation import simulate

    m = preset("msine_aer")
    rec = simulate(m, "jsbsim", noise_pct=2.0, seed=1)
    flown = np.array([rec[s] for s in ("da", "dr", "de")])
    designed = m.evaluate(rec.t - rec.t[0])
    for row, s in zip(flown, ("da", "dr", "de")):  # through first-order actuators (25 deg lag at 1.5 Hz)
        assert np.corrcoef(row, designed[s])[0, 1] > 0.95, s  # measured 0.964-0.967
    assert np.max(np.abs(np.corrcoef(flown) - np.eye(3))) < 0.02
    truth = rec.meta["truth"]
    est = make_estimator("ls", axis="both").fit(rec)
    for name in CONTROLS + ["CL_de", "CD_de", "Cm_de"]:
        assert est.identifiable(name) and abs(est.value(name) - truth[name]) < 4 * est.std(name), name


@pytest.mark.slow
def test_a_generator_outside_the_project_flying_the_multisines():
    """flightid.simulation.independent.lateral (its own equations, solve_ivp, a business jet) flying the designed
    aileron and rudder multisines together at 2 % noise: every method identifies every control
    derivative, within 3 reported std of the generator's truth."""
    from flightid.noise import add_noise
    from flightid.simulation.independent.lateral import default_aircraft, default_derivatives, independent_record

    design = design_multisines(("da", "dr"), BAND, 18.0, 1.5 * DEG)
    inputs = lambda t: (float(design.evaluate(t - 1.0, "da")), float(design.evaluate(t - 1.0, "dr")))  # noqa: E731
    rec = add_noise(independent_record(default_aircraft(), default_derivatives(), inputs, duration=20.0), 2.0, 4)
    truth = rec.meta["truth"]
    for method, options in (("ls", {}), ("oem", {}), ("delta-refined", {})):
        est = make_estimator(method, **options).fit(rec)
        assert all(est.identifiable(k) for k in truth), method
        for name in CONTROLS:  # measured: largest |error|/std 1.7 (ls Cn_dr)
            assert abs(est.value(name) - truth[name]) < 3 * est.std(name), (method, name)


def test_shipped_multisine_campaign_parses_to_what_it_says():
    from pathlib import Path

    from flightid.campaign import Campaign

    campaign = Campaign.from_toml(Path(__file__).resolve().parents[1] / "tools" / "campaign_multisine.toml")
    assert len(campaign.ids) == 2 * 2 * 100
    assert [(m.label, m.method) for m in campaign.methods] == [("ls", "ls"), ("oem", "oem"),
                                                               ("delta-refined", "delta-refined"), ("fdee", "fdee")]
    recs = [r.records[0] for r in campaign.reductions]
    assert {(r.source["model"], r.source["case"]) for r in recs} == {
        (m, c) for m in ("lateral", "jsbsim") for c in ("case5", "msine_ar")}
    assert {r.source["noise_pct"] for r in recs} == {0.0} and all(r.sensors.endswith("sensors_equal_noise.json")
                                                                 for r in recs)
    assert {preset(c).duration for c in ("case5", "msine_ar")} == {20.0}   # equal flight time


def test_the_3dof_model_says_it_does_not_fly_an_elevator_multisine():
    with pytest.warns(UserWarning, match="no elevator"):
        simulate_lateral(preset("msine_aer"), duration=2.0)
