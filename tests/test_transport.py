"""The third independent generator (flightid.simulation.independent.transport): its truth is
the linear part of its aerodynamics in the contract's normalisation, exactly, and each effect it
adds (actuator rate limit, vane dynamics, coloured noise, held inputs) is there."""

from __future__ import annotations

import numpy as np
import pytest

from flightid.estimators import make_estimator
from flightid.simulation.independent.transport import DEG, OPTIONS, transport_record

#: The sensor effects and the unmodelled terms switched off: only the linear model remains.
CLEAN = dict(upwash=0.0, sidewash=0.0, boom_bending=0.0, vane_hz=25.0, vane_damping=0.7, nonlinear={})


def test_output_error_recovers_the_truth_of_a_clean_held_lateral_record():
    rec = transport_record("lateral", inputs="held", **CLEAN)
    est = make_estimator("oem", axis="lateral").fit(rec)
    assert est.diagnostics["input_hold"]["chosen"] == "previous"
    for k in ("Cy_beta", "Cy_dr", "Cl_beta", "Cl_p", "Cl_r", "Cl_da", "Cn_beta", "Cn_r", "Cn_dr"):
        truth = rec.meta["truth"][k]
        assert est.value(k) == pytest.approx(truth, rel=2e-3), k


def test_surfaces_are_rate_limited_and_held_between_samples():
    held = transport_record("longitudinal", inputs="held", duration=6.0)
    smooth = transport_record("longitudinal", inputs="interpolated", duration=6.0)
    for rec in (held, smooth):
        rate = np.abs(np.diff(rec["de"])) / rec.dt
        assert rate.max() <= OPTIONS["rate_limit"]["de"] * (1 + 1e-9)
        assert rate.max() > 0.9 * OPTIONS["rate_limit"]["de"]  # the 3-2-1-1's steps reach the limit
    assert rec.meta["sensor_truth"]["actuators"]["inputs"] == "interpolated"


def test_vane_lags_the_flow_and_noise_is_coloured():
    slow = transport_record("longitudinal", duration=6.0, vane_hz=2.0, **{k: 0.0 for k in ("upwash", "boom_bending")})
    fast = transport_record("longitudinal", duration=6.0, vane_hz=20.0, **{k: 0.0 for k in ("upwash", "boom_bending")})
    lag = np.argmax(np.correlate(slow["alpha"] - slow["alpha"][0], fast["alpha"] - fast["alpha"][0], "full"))
    assert lag - (len(slow) - 1) >= 2  # the 2 Hz vane trails the 20 Hz one by samples
    clean, noisy = transport_record("lateral", duration=10.0), transport_record("lateral", duration=10.0, noise_pct=2.0, seed=3)
    e = noisy["p"] - clean["p"]
    lag1 = np.corrcoef(e[1:], e[:-1])[0, 1]
    a = np.exp(-clean.dt / OPTIONS["noise_correlation_s"])
    assert lag1 == pytest.approx(OPTIONS["colored_fraction"] * a, abs=0.08)
    assert np.std(e) == pytest.approx(noisy.meta["sensor_truth"]["noise_std"]["p"], rel=0.25)
    assert np.array_equal(noisy["da"], clean["da"])  # the surfaces stay noiseless


def test_truth_in_the_sidecar_and_unknown_options_refused():
    rec = transport_record("lateral", duration=2.0)
    assert rec.meta["truth"]["Cl_p"] == -0.85 and rec.meta["truth"]["Cm_q"] == -22.0
    assert rec.meta["sensors"]["flow_position"][0] > 5.0
    assert abs(rec["da"]).max() > 2.4 * DEG
    with pytest.raises(ValueError, match="unknown transport option"):
        transport_record("lateral", duration=2.0, vane=3)
    with pytest.raises(ValueError, match="inputs must be"):
        transport_record("lateral", duration=2.0, inputs="linear")


def test_a_written_record_reads_back_with_its_truth(tmp_path):
    from flightid.records import read_records

    rec = transport_record("combined", duration=3.0, noise_pct=1.0)
    rec.write(tmp_path / "transport")
    back = read_records([tmp_path / "transport.csv"])[0]
    assert back.meta["truth"] == rec.meta["truth"] and back.meta["sensors"]["flow_position"] == [9.5, 0.0, 0.4]
    assert np.allclose(back["alpha"], rec["alpha"]) and back.has("thrust")


STRONG_LONGITUDINAL = ("CL_0", "CL_alpha", "CL_de", "CD_0", "Cm_0", "Cm_alpha", "Cm_q", "Cm_de")


def test_refined_delta_default_on_the_transport_longitudinal():
    """Refined Delta's default (equation-error training) on the foreign transport, linear model,
    held inputs. At 2 % coloured noise every strong derivative within 3 std (measured: 2.4 at
    most). Noiseless, every one within 1 % but Cm_q and CL_de: equation error takes the vane's
    alpha, which lags the flow by 2 zeta / omega (9 ms at 25 Hz), so Cm_q takes up
    Cm_alpha tau 2V/cbar (-0.87, 4 %); output error models the vane and has no such bias."""
    for noise in (0.0, 2.0):
        rec = transport_record("longitudinal", noise_pct=noise, seed=0, inputs="held", **CLEAN)
        truth = rec.meta["truth"]
        est = make_estimator("delta-refined", axis="longitudinal").fit(rec)
        if noise:
            z = {k: (est.value(k) - truth[k]) / est.std(k) for k in STRONG_LONGITUDINAL}
            assert max(abs(v) for v in z.values()) < 3.0, z
            continue
        rel = {k: est.value(k) / truth[k] - 1.0 for k in STRONG_LONGITUDINAL}
        assert all(abs(rel[k]) < 0.01 for k in rel if k not in ("Cm_q", "CL_de")), rel
        tau = 2 * CLEAN["vane_damping"] / (2 * np.pi * CLEAN["vane_hz"])
        lag = truth["Cm_alpha"] * tau * 2 * OPTIONS["V"] / rec.meta["aircraft"]["cbar"]
        assert est.value("Cm_q") - truth["Cm_q"] == pytest.approx(lag, rel=0.1)
