"""Flight-path reconstruction: an independent 6-DOF simulator with known sensor errors, the
filterpy and numba filters against each other, broken input, multi-record analysis, the CLI,
and (when ../shared is present) the real ATTAS records against the published biases."""

from __future__ import annotations

import copy
import math
import sys
from pathlib import Path

import numpy as np
import pytest

from flightid.errors import FlightIDError
from flightid.records import FlightRecord
from flightid.simulation.independent.sixdof import CHECK_SENSORS, default_inputs, multistep, sixdof_record

SHARED = Path(__file__).resolve().parents[1].parent / "shared"
ATTAS_DIR = SHARED / "reference" / "attas"


@pytest.fixture(scope="module")
def true_record():
    return sixdof_record()


@pytest.fixture(scope="module")
def measured_record(true_record):
    from flightid.sensors import apply_sensors

    return apply_sensors(true_record, CHECK_SENSORS, seed=3)


@pytest.fixture(scope="module")
def reconstruction(measured_record):
    """The default reconstruction with the delay search narrowed to the channels these tests
    judge, alpha (no delay) and beta (0.12 s), over -0.1..0.2 s: every channel over the whole
    default range is the demo flight's (defaults throughout), leads and lags of the others
    ``test_lag_and_lead_found_and_v_held``."""
    from flightid.reconstruction import FlightPathReconstruction

    return FlightPathReconstruction(delay_channels=("alpha", "beta"), max_delay=0.2).fit(measured_record)


# ---- tests ----------------------------------------------------------------------------------
def test_simulator_is_kinematically_consistent(true_record):
    """The test simulator itself: its clean record passes through the filter with tiny
    innovations and no biases (else every other test here would be testing the simulator)."""
    from flightid.reconstruction import FlightPathReconstruction

    res = FlightPathReconstruction(estimate_delays=False, passes=1, engine="numba").fit(true_record)
    for ch in ("p", "q", "r"):
        assert abs(res.bias[ch]) < 2e-5
    for ch in ("ax", "ay", "az"):
        assert abs(res.bias[ch]) < 2e-3
    assert abs(res.scale["beta"] - 1) < 5e-3
    assert res.innovation["channels"]["beta"]["rms"] < 1e-4


def test_biases_and_delay_recovered(reconstruction):
    truth = CHECK_SENSORS["channels"]
    for ch in ("p", "r", "ay", "beta"):
        b, s = reconstruction.bias[ch], reconstruction.std["bias"][ch]
        true = truth[ch]["bias"]
        assert abs(b - true) <= max(0.1 * abs(true), 2 * s), (ch, b, true, s)
    # the channels without bias come out near zero (within 3 std or a small absolute amount)
    for ch, tol in (("q", 3e-4), ("ax", 0.02), ("az", 0.03), ("alpha", 2e-3)):
        assert abs(reconstruction.bias[ch]) < max(tol, 3 * reconstruction.std["bias"][ch]), ch
    assert abs(reconstruction.delay["beta"] - 0.12) < 0.04
    assert abs(reconstruction.delay["alpha"]) < 0.04
    curve = reconstruction.delay_cost["beta"]
    assert curve["cost"][int(np.argmin(curve["cost"]))] == 0.0 and len(curve["cost"]) == len(curve["delay"])
    assert curve["cost"][int(np.argmin(np.abs(curve["delay"])))] > 20  # zero delay is clearly worse
    assert curve["adopted"] and abs(reconstruction.delay["beta"] - curve["minimum"]) <= 0.02
    assert reconstruction.innovation["consistent"], reconstruction.innovation


def test_corrected_record_contract(reconstruction, measured_record):
    rec = reconstruction.records[0]
    meta = rec.meta["reconstruction"]
    assert set(meta) >= {"bias", "scale", "delay", "std", "innovations"}
    assert rec.meta["sensors"]["accel_position"] == [0.0, 0.0, 0.0]
    assert rec.meta["sensors"]["flow_position"] == [0.0, 0.0, 0.0]
    assert meta["original_sensors"]["flow_position"] == CHECK_SENSORS["flow_position"]
    assert "sensor_truth" not in meta  # the estimator did not copy the truth
    for ch in ("beta_s", "alpha_s", "V_s", "phi_s"):
        assert rec.has(ch)
    assert len(rec) == len(measured_record) - meta["trimmed_samples"] - meta["trimmed_leading_samples"]
    rec.check("ls")


def test_corrected_channels_match_truth(reconstruction, true_record, measured_record):
    """What is left in the corrected channels is the sensor noise, no offset."""
    rec = reconstruction.records[0]
    lead = rec.meta["reconstruction"]["trimmed_leading_samples"]
    rows = slice(lead, lead + len(rec))  # the true samples at the corrected record's times
    assert np.allclose(rec.t, true_record.t[rows])
    noise = measured_record.meta["sensor_truth"]["noise_std"]
    for ch in ("beta", "p", "r", "ay", "alpha"):
        err = rec[ch] - true_record[ch][rows]
        assert abs(np.mean(err)) < max(0.2 * noise[ch], 2.5 * reconstruction.std["bias"][ch]), ch
        assert np.std(err) < 1.2 * noise[ch], ch
    # the smoothed sideslip is closer to the truth than the corrected measurement
    assert np.std(rec["beta_s"] - true_record["beta"][rows]) < 0.5 * np.std(rec["beta"] - true_record["beta"][rows])


def test_least_squares_on_corrected_record(reconstruction, measured_record, true_record):
    from flightid.estimators.least_squares import LeastSquares

    truth = true_record.meta["truth"]
    raw = LeastSquares().fit(measured_record)
    corr = LeastSquares().fit(reconstruction.records[0])
    strong = ("Cy_beta", "Cl_beta", "Cl_p", "Cl_r", "Cl_da", "Cn_beta", "Cn_r", "Cn_dr")
    err_raw = {k: abs(raw.value(k) / truth[k] - 1) for k in strong}
    err_corr = {k: abs(corr.value(k) / truth[k] - 1) for k in strong}
    for k in strong:
        assert err_corr[k] < 0.05, (k, corr.value(k), truth[k])
    assert max(err_raw.values()) > 3 * max(err_corr.values()), (err_raw, err_corr)


def test_filterpy_and_numba_engines_agree(measured_record):
    from flightid.reconstruction import FlightPathReconstruction

    rec = measured_record.window(0, 6)
    a = FlightPathReconstruction(estimate_delays=False, passes=1, engine="numba").fit(rec)
    b = FlightPathReconstruction(estimate_delays=False, passes=1, engine="filterpy").fit(rec)
    for ch in a.bias:
        assert abs(a.bias[ch] - b.bias[ch]) <= 1e-9 + 1e-6 * abs(a.bias[ch])
    assert np.allclose(a.records[0]["beta_s"], b.records[0]["beta_s"], atol=1e-8)
    assert a.innovation["cost"] == pytest.approx(b.innovation["cost"], rel=1e-8)


def test_engines_agree_with_augmented_parameters_and_misalignment(measured_record):
    """The compiled twin pinned to filterpy's filter where the kernels do the most: the sensor
    errors as augmented states (misalignment angles among them, at non-zero values), the
    smoother over the stored passes of each."""
    from flightid.reconstruction import FlightPathReconstruction
    from flightid.reconstruction.data import noise_levels, segments
    from flightid.reconstruction.estimator import _requested
    from flightid.reconstruction.likelihood import Fit
    from flightid.reconstruction.model import SENSOR_PARAMETER_NAMES

    opts = FlightPathReconstruction(misalignment=("accel", "gyro"))._checked_options()
    segs = segments([measured_record.window(0, 6)], opts.observe, opts.sensor_positions, opts.gravity, [])
    fit = Fit(opts, segs, *noise_levels(segs, {}, None), _requested(opts), {})
    params = fit.start()
    params[SENSOR_PARAMETER_NAMES.index("misalignment_gyro_psi")] = 0.004
    params[SENSOR_PARAMETER_NAMES.index("misalignment_accel_phi")] = -0.003
    a = fit.run({"beta": 0.08}, params, engine="numba", smooth=True)
    b = fit.run({"beta": 0.08}, params, engine="filterpy", smooth=True)
    assert a["act"].size == 7 + 16  # every parameter a filter state
    assert a["cost"] == pytest.approx(b["cost"], rel=1e-9)
    # They differ by rounding only (filterpy forms S^-1, the twin solves with a Cholesky factor):
    # states a millionth of their std apart, covariances and whitened innovations alike.
    sd_f = np.sqrt(np.diagonal(a["Pf"], axis1=1, axis2=2))
    assert np.max(np.abs(a["xf"][:, a["act"]] - b["xf"][:, a["act"]]) / sd_f) < 1e-5
    sd_s = np.sqrt(np.diagonal(a["Ps"], axis1=1, axis2=2))
    assert np.max(np.abs(a["xs"][:, a["act"]] - b["xs"][:, a["act"]]) / sd_s) < 1e-5
    assert np.max(np.abs(a["Pf"] - b["Pf"]) / (sd_f[:, :, None] * sd_f[:, None, :])) < 1e-5
    assert np.nanmax(np.abs(a["wnu"] - b["wnu"])) < 1e-5


def test_one_estimator_two_fits(measured_record):
    """The per-fit state (held scales, process-noise levels, noise) lives in the fit: a second fit
    with the same estimator gives what a fresh estimator gives."""
    from flightid.reconstruction import FlightPathReconstruction

    opts = {"estimate_delays": False, "passes": 1, "engine": "numba"}
    lateral, longitudinal = measured_record.window(0, 8), measured_record.window(22, 30)
    est = FlightPathReconstruction(**opts)
    first = est.fit(lateral)
    second = est.fit(longitudinal)
    fresh = FlightPathReconstruction(**opts).fit(longitudinal)
    assert "scale_alpha" in first.held and "scale_alpha" not in second.held and second.held == fresh.held
    assert second.parameters == fresh.parameters and second.noise == fresh.noise
    assert est.get_params()["passes"] == 1 and est.fix is None


def test_several_records_common_biases(true_record):
    """Two manoeuvres analysed together: each its own initial state, common biases."""
    from flightid.reconstruction import FlightPathReconstruction
    from flightid.sensors import apply_sensors

    spec = {"channels": {"p": {"bias": 0.004, "noise_std": 2e-4}, "q": {"bias": -0.002, "noise_std": 2e-4},
                         "r": {"noise_std": 2e-4}, "beta": {"noise_std": 3e-4}, "alpha": {"noise_std": 3e-4}}}
    first = apply_sensors(true_record.window(0, 20), spec, seed=1)
    second = apply_sensors(true_record.window(20.04, 40), spec, seed=2)
    second.data["t"] += 100.0  # later in the flight
    res = FlightPathReconstruction(estimate_delays=False, passes=2, engine="numba").fit([first, second])
    assert len(res.records) == 2
    assert abs(res.bias["p"] - 0.004) < 3e-4 and abs(res.bias["q"] + 0.002) < 3e-4
    assert res.records[1]["t"][0] == pytest.approx(120.04)
    assert np.std(res.records[1]["beta_s"] - second["beta"]) < 1e-3


def test_inconsistent_noise_is_reported(measured_record):
    from flightid.reconstruction import FlightPathReconstruction

    rec = measured_record.window(0, 15)
    res = FlightPathReconstruction(estimate_delays=False, passes=1, engine="numba",
                                   noise={"beta": 3e-4, "alpha": 2.5e-4, "phi": 1.5e-3}).fit(rec)  # 3x too small
    assert not res.innovation["consistent"]
    assert any("inconsistent" in w for w in res.warnings)


@pytest.mark.parametrize("breakage, message", [
    ("zeros", "channel 'r' is constant.*drives the kinematics"), ("nan", "NaN"), ("short", "too few samples"),
])
def test_broken_input_is_refused(measured_record, breakage, message):
    """A dead input (r drives the kinematics: the filter cannot do without it) is refused with
    one line naming it."""
    from flightid.reconstruction import FlightPathReconstruction

    rec = measured_record.window(0, 10)
    if breakage == "zeros":
        rec.data["r"] = 0.0
    elif breakage == "nan":
        rec.data.loc[100:140, "beta"] = np.nan
    else:
        rec = FlightRecord(rec.data.iloc[:10].copy(), rec.meta, "short")
    with pytest.raises(FlightIDError, match=message) as exc:
        FlightPathReconstruction(engine="numba").fit(rec)
    assert "\n" not in str(exc.value)


def test_dead_observed_channel_is_left_out(measured_record, true_record):
    """A constant sideslip vane: the reconstruction goes on without it, says so, estimates
    nothing for beta, and the corrected record's beta is the reconstructed one, close to the
    truth (the kinematics and the other observations carry it)."""
    from flightid.reconstruction import FlightPathReconstruction

    rec = measured_record.window(0, 15)
    rec.data["beta"] = 0.0
    res = FlightPathReconstruction(estimate_delays=False, passes=1, engine="numba").fit(rec)
    assert any("'beta' is constant" in w and "left out of the observations" in w for w in res.warnings)
    assert "beta" not in res.fit and "beta" not in res.bias and "beta" not in res.scale
    assert res.diagnostics["dead_channels"] == {rec.name: ["beta"]}
    assert abs(res.bias["p"] - 0.004) < 5e-4 and abs(res.bias["r"] + 0.003) < 5e-4
    out = res.records[0]
    n = len(out)
    assert np.array_equal(out["beta"], out["beta_s"])
    assert np.std(out["beta"] - true_record["beta"][:n]) < 2e-3  # against a sideslip of +-0.05 rad


def test_options_observe_fix_and_unknown_names(measured_record):
    """Channels to observe and values held fixed (a bias known from a calibration): the fixed
    value is removed from the corrected record as given, with no std; a misspelt channel is a
    one-line error that lists the known ones."""
    from flightid.reconstruction import FlightPathReconstruction

    rec = measured_record.window(0, 12)
    res = FlightPathReconstruction(estimate_delays=False, passes=1, engine="numba", observe="V,alpha,beta,phi,theta",
                                   biases=("p", "q", "r", "ay", "beta"), scales="none",
                                   fix={"bias_p": 0.0038, "scale_beta": 1.0}).fit(rec)
    p = res.parameters["bias_p"]
    assert p["value"] == 0.0038 and p["std"] is None and p["fixed"]
    assert np.allclose(res.records[0]["p"], rec["p"][:len(res.records[0])] - 0.0038)
    assert set(res.fit) == {"V", "alpha", "beta", "phi", "theta"}  # psi and h not observed
    assert "bias_ax" not in res.parameters and "scale_alpha" not in res.parameters
    for ch, true in (("r", -0.003), ("beta", 0.01)):
        assert abs(res.bias[ch] - true) < 3 * res.std["bias"][ch], (ch, res.bias[ch], res.std["bias"][ch])
    assert isinstance(res.timing_s, float) and res.method == "reconstruction" and res.options["scales"] == "none"
    for bad, message in (({"biases": ("ax", "pp")}, "biases: unknown name.*pp.*known: ax, ay"),
                         ({"fix": {"bias_pp": 1.0}}, "fix: unknown name.*bias_pp.*known: bias_ax"),
                         ({"misalignment": ("accelerometer",)}, "misalignment: unknown.*known: accel, gyro")):
        with pytest.raises(FlightIDError, match=message) as exc:
            FlightPathReconstruction(**bad).fit(rec)
        assert "\n" not in str(exc.value)


def test_wrong_sign_is_not_presented_as_a_result(measured_record):
    """A flipped rate channel makes the filter fail loudly (diverged or inconsistent)."""
    from flightid.reconstruction import FlightPathReconstruction

    rec = measured_record.window(0, 15)
    rec.data["p"] = -rec.data["p"]
    try:
        res = FlightPathReconstruction(estimate_delays=False, passes=1, engine="numba").fit(rec)
    except FlightIDError as exc:  # refused outright (a clear one-line error) is fine too
        assert "\n" not in str(exc)
    else:
        assert not res.innovation["consistent"] and res.warnings


def test_cli_reconstruct_options(measured_record, tmp_path, capsys):
    """In-process: the options of the [reconstruction] table on the command line, and a
    misspelt channel refused in one line before any work."""
    from flightid.cli import main

    stem = tmp_path / "m"
    measured_record.window(0, 12).write(stem)
    code = main(["reconstruct", f"{stem}.csv", "-o", str(tmp_path / "c"), "--no-estimate-delays", "--observe",
                 "V,alpha,beta,phi,theta", "--scales", "none", "--fix", "bias_ax=0.01", "--fix", "bias_p=0.004"])
    out = capsys.readouterr()
    assert code == 0, out.err
    meta = FlightRecord.read(tmp_path / "c.csv").meta["reconstruction"]
    assert meta["bias"]["p"] == 0.004 and meta["fixed"] == {"bias_ax": 0.01, "bias_p": 0.004}
    assert "(fixed)" in out.out and "scale alpha" not in out.out and "psi " not in out.out
    code = main(["reconstruct", f"{stem}.csv", "-o", str(tmp_path / "d"), "--biases", "ax,pp"])
    err = capsys.readouterr().err
    assert code == 2 and "unknown name(s) pp (known: ax, ay, az, p, q, r, alpha, beta)" in err
    assert len(err.strip().splitlines()) == 1 and not (tmp_path / "d.csv").exists()


def test_cli_reconstruct(measured_record, tmp_path, cli):
    stem = tmp_path / "m"
    measured_record.window(0, 12).write(stem)
    out = tmp_path / "c"
    quick = ("--no-estimate-delays", "--passes", "1", "--engine", "numba")  # the options reach it; the fits are above
    r = cli("reconstruct", f"{stem}.csv", "-o", out, *quick)
    assert r.returncode == 0, r.stderr
    assert "bias p" in r.stdout and "innovations" in r.stdout
    rec = FlightRecord.read(f"{out}.csv")
    assert abs(rec.meta["reconstruction"]["bias"]["p"] - 0.004) < 1e-3
    r = cli("reconstruct", f"{stem}.csv", "-o", out, *quick)
    assert r.returncode == 2 and "exists" in r.stderr
    two = cli("reconstruct", f"{stem}.csv", f"{stem}.csv", "-o", tmp_path / "two", *quick)
    assert two.returncode == 0, two.stderr
    assert (tmp_path / "two_1.csv").exists() and (tmp_path / "two_2.json").exists()


# ---- the real ATTAS records -----------------------------------------------------------------
PUBLISHED = {"ax": 6.76e-3, "ay": -1.51e-3, "az": 8.40e-2, "p": 1.03e-3, "q": 3.41e-3, "r": 9.96e-4}


@pytest.mark.slow
@pytest.mark.skipif(not ATTAS_DIR.exists(), reason=f"ATTAS reference data not found at {ATTAS_DIR}")
def test_attas_biases_match_published():
    """fAttasElv1 with the aileron and rudder parts of fAttasAilRud1, analysed together.

    The default filter (input and additive process noise, the process-noise level chosen by the likelihood:
    these real data want much more than a simulation) finds ax, az, p, q, r in sign and within
    a factor 1.5 of the published values; ay it cannot determine to that level (its std is
    about 0.02 m/s^2): it is only required to agree within 2.5 std. The output-error variant,
    the source's own kind of reconstruction (inputs exact, each manoeuvre's initial state
    estimated, WGS84 gravity at the latitude of the flight), finds all six, ay at 1.49 times the
    published value (see tools/reconstruct_attas.py for the table)."""
    from flightid.importers import import_file
    from flightid.reconstruction import FlightPathReconstruction

    records = import_file(ATTAS_DIR / "fAttasElv1.mat") + import_file(ATTAS_DIR / "fAttasAilRud1.mat")
    assert len(records) == 3
    res = FlightPathReconstruction(estimate_delays=False, engine="numba").fit(records)
    assert all(9.795 < g["g"] < 9.800 and "WGS84" in g["source"] for g in res.gravity.values())  # 53 deg N
    for ch, pub in PUBLISHED.items():
        est = res.bias[ch]
        if ch == "ay":
            assert abs(est - pub) < 2.5 * res.std["bias"][ch], (ch, est, pub)
        else:
            assert np.sign(est) == np.sign(pub) and 1 / 1.5 <= est / pub <= 1.5, (ch, est, pub)
    oe = FlightPathReconstruction(estimate_delays=False, engine="numba", output_error=True).fit(records)
    for ch, pub in PUBLISHED.items():
        ratio = oe.bias[ch] / pub
        assert 1 / 1.5 <= ratio <= (1.6 if ch == "ay" else 1.5), (ch, oe.bias[ch], pub)
    assert oe.innovation["cost"] > res.innovation["cost"] + 1000  # the filter is the far better model
    # every record goes on through the chain: the corrected records are valid contract records
    from flightid.estimators.least_squares import LeastSquares

    est = LeastSquares().fit(res.records[1:])
    assert est.value("Cl_da") < 0 and est.value("Cn_dr") < 0 and est.value("Cl_p") < 0


# ---- gravity ------------------------------------------------------------------------------
def test_normal_gravity_is_wgs84():
    """Against the WGS84 defining values (NIMA TR8350.2): normal gravity on the ellipsoid at the
    equator and the pole, and the free-air gradient -3.086e-6 s^-2 near the surface."""
    from flightid.reconstruction import normal_gravity

    assert normal_gravity(0.0) == pytest.approx(9.7803253359, abs=1e-9)
    assert normal_gravity(90.0) == pytest.approx(9.8321849378, abs=1e-9)
    assert normal_gravity(-90.0) == normal_gravity(90.0)
    assert (normal_gravity(45.0, 1000.0) - normal_gravity(45.0)) / 1000.0 == pytest.approx(-3.086e-6, rel=3e-3)


# ---- the demo's flight: JSBSim ATTAS, case 5, default sensors -----------------------------------
@pytest.fixture(scope="module")
def demo_flight():
    """The ``flightid demo`` record: JSBSim ATTAS at 160 kn flying case 5 (a lateral manoeuvre:
    alpha hardly moves), measured through the default sensor preset, seed 1, reconstructed."""
    from flightid.manoeuvres import preset
    from flightid.reconstruction import FlightPathReconstruction
    from flightid.sensors import apply_sensors
    from flightid.simulation import simulate

    true = simulate(preset("case5"), "jsbsim", speed_kts=160.0, altitude_ft=16000.0, noise_pct=0.0)
    measured = apply_sensors(true, "default", seed=1)
    return true, measured, FlightPathReconstruction().fit(measured)


# slow (both demo_flight tests): the demo's reconstruction with every default, the whole delay
# search of every channel; its parts are fast above and below: test_biases_and_delay_recovered
# (biases, beta's delay), test_one_estimator_two_fits (alpha's scale held on a lateral
# manoeuvre), test_lag_and_lead_found_and_v_held (the delays of the other channels),
# test_normal_gravity_is_wgs84, test_corrected_channels_match_truth (no offset left)
@pytest.mark.slow
def test_demo_sensor_errors_recovered(demo_flight):
    """Every bias within 10 % or 2 std of the truth; alpha's scale (not identifiable from a
    lateral manoeuvre) held at 1 and said so; beta's scale and delay right. With alpha's scale
    held, alpha's bias is the measurement's offset at the mean alpha: bias + (scale - 1) * mean."""
    true, measured, res = demo_flight
    st = measured.meta["sensor_truth"]
    assert "scale_alpha" in res.held and "not identifiable: held at 1" in res.held["scale_alpha"]
    assert res.scale["alpha"] == 1.0 and res.std["scale"]["alpha"] is None
    assert not res.identifiable["scale_alpha"]
    assert any("held at 1" in w for w in res.warnings)
    for ch in ("ax", "ay", "az", "p", "q", "r", "alpha", "beta"):
        b, sd = res.bias[ch], res.std["bias"][ch]
        tv = st["bias"].get(ch, 0.0)
        if ch == "alpha":
            tv += (st["scale"]["alpha"] - 1.0) * float(np.mean(true["alpha"]))
        assert abs(b - tv) <= max(0.1 * abs(tv), 2 * sd), (ch, b, tv, sd)
    assert abs(res.bias["beta"] - st["bias"]["beta"]) < 0.006  # not the old +0.011 for a true -0.004
    k, sd = res.scale["beta"], res.std["scale"]["beta"]
    assert abs(k - st["scale"]["beta"]) <= max(2 * sd, 0.1 * abs(st["scale"]["beta"] - 1)), (k, sd)
    assert abs(res.delay["beta"] - st["delay"]["beta"]) < 0.02
    # g of the equator at the record's altitude (the JSBSim Earth), not standard gravity
    g = res.gravity[measured.name]
    assert g["g"] == pytest.approx(9.7653, abs=2e-4) and "WGS84" in g["source"]
    # the sidecar of the corrected record says the same
    meta = res.records[0].meta["reconstruction"]
    assert "not identifiable: held at 1" in meta["held"]["scale_alpha"]
    assert meta["scale"]["alpha"] == 1.0 and meta["gravity"][measured.name]["g"] == g["g"]
    assert meta["estimation"]["method"] == "ml" and meta["estimation"]["ml_converged"]


@pytest.mark.slow
def test_demo_corrected_record_has_no_offsets(demo_flight):
    """Least squares on the corrected record: the zero-offset coefficients (0 in the model) are
    zero within 3 std or 0.002, where the std includes what the reconstruction's beta-bias
    uncertainty does to them (C_0 moves by C_beta * d_beta); the sideslip starts at the truth."""
    from flightid.estimators.least_squares import LeastSquares

    true, measured, res = demo_flight
    rec = res.records[0]
    est = LeastSquares().fit(rec)
    sd_beta = res.std["bias"]["beta"]
    for c in ("Cy", "Cl", "Cn"):
        c0 = est.value(f"{c}_0")
        sd = math.hypot(est.std(f"{c}_0"), est.value(f"{c}_beta") * sd_beta)
        assert abs(c0) < max(3 * sd, 0.002), (c, c0, sd)
    n = len(rec)
    err = rec["beta"][:10] - true["beta"][:10]
    assert abs(np.mean(err)) < 2 * sd_beta + 1e-3  # was -0.8 deg = -0.014 rad
    assert abs(np.mean(rec["alpha"] - true["alpha"][:n])) < 2 * res.std["bias"]["alpha"] + 1e-4


def test_scale_of_a_moving_flow_angle_is_estimated(true_record):
    """The counterpart of holding alpha's scale in the demo: where alpha moves (this record has
    an elevator 3-2-1-1), a 5 % vane scale error is estimated, not held."""
    from flightid.reconstruction import FlightPathReconstruction
    from flightid.sensors import apply_sensors

    spec = {"channels": {"alpha": {"scale": 1.05, "noise_std": 3e-4}, "beta": {"noise_std": 3e-4},
                         "p": {"noise_std": 2e-4}, "q": {"noise_std": 2e-4}, "r": {"noise_std": 2e-4}}}
    rec = apply_sensors(true_record.window(20, 36), spec, seed=4)
    res = FlightPathReconstruction(estimate_delays=False, engine="numba", passes=1).fit(rec)
    assert "scale_alpha" not in res.held
    assert abs(res.scale["alpha"] - 1.05) < max(2 * res.std["scale"]["alpha"], 0.005), res.scale


# ---- instrument misalignment ------------------------------------------------------------------
#: Noise only, no biases: what is left to find is the misalignment.
QUIET_SENSORS = {"channels": {"p": {"noise_std": 2e-4}, "q": {"noise_std": 2e-4}, "r": {"noise_std": 2e-4},
                              "alpha": {"noise_std": 3e-4}, "beta": {"noise_std": 3e-4}, "phi": {"noise_std": 3e-4},
                              "theta": {"noise_std": 3e-4}, "psi": {"noise_std": 3e-4}, "ax": {"noise_std": 0.01},
                              "ay": {"noise_std": 0.01}, "az": {"noise_std": 0.02}, "V": {"noise_std": 0.1},
                              "h": {"noise_std": 0.5}}}
HALF_DEG = 0.5 * math.pi / 180
MISALIGNED = dict(QUIET_SENSORS, accel_misalignment=[HALF_DEG, -HALF_DEG, HALF_DEG],
                  gyro_misalignment=[-HALF_DEG, HALF_DEG, HALF_DEG])


def pullup_inputs(t):
    """The default inputs with a 4 deg elevator 3-2-1-1: the normal load swings by 2.7 g, enough
    change in the direction of the specific force to show an accelerometer roll misalignment."""
    da, dr, _ = default_inputs(t)
    return da, dr, multistep(t, (3, -2, 1, -1), 0.6, 4.0 * math.pi / 180, 24.0)


def test_sensor_model_misalignment_convention(true_record):
    """measured = R(phi, theta, psi) @ true, to first order ax_m = ax + psi ay - theta az,
    ay_m = ay - psi ax + phi az (and the same for the rates); recorded in sensor_truth."""
    from flightid.sensors import apply_sensors

    rec = true_record.window(0, 10)
    a = apply_sensors(rec, {"accel_misalignment": [0.002, -0.003, 0.004], "gyro_misalignment": [0.0, 0.0, 0.001]})
    assert a.meta["sensor_truth"]["accel_misalignment"] == [0.002, -0.003, 0.004]
    assert np.allclose(a["ax"], rec["ax"] + 0.004 * rec["ay"] + 0.003 * rec["az"], atol=2e-5)
    assert np.allclose(a["ay"], rec["ay"] - 0.004 * rec["ax"] + 0.002 * rec["az"], atol=2e-5)
    assert np.allclose(a["p"], rec["p"] + 0.001 * rec["q"], atol=1e-8)
    assert np.allclose(a["q"], rec["q"] - 0.001 * rec["p"], atol=1e-8)
    assert np.allclose(a["rdot"], rec["rdot"]) and not np.allclose(a["pdot"], rec["pdot"], rtol=0, atol=1e-9)
    with pytest.raises(FlightIDError, match="degrees where radians"):
        apply_sensors(rec, {"gyro_misalignment": [0.0, 0.0, 0.5]})


@pytest.fixture(scope="module")
def pullup_misaligned():
    from flightid.sensors import apply_sensors

    true = sixdof_record(inputs=pullup_inputs)
    return true, apply_sensors(true, MISALIGNED, seed=5)


@pytest.mark.slow
def test_misalignment_estimated_where_identifiable(pullup_misaligned):
    """Half a degree on every axis of both triads. The rate gyros' three angles are estimated
    (each rate couples into the others, and all three move); so is the accelerometer's roll
    angle (ay_m = ay + phi az, az swinging by 2.7 g, ay seen sharply through the sideslip). Its
    pitch and yaw angles are held at 0 and said not identifiable: theta enters as theta az in
    ax, seen only through the airspeed, and psi as psi ay / psi ax, too small against the noise;
    the ax bias takes up theta times the mean az. The corrected rates are the true ones to the
    sensor noise, and least squares on the corrected record beats the uncorrected one."""
    from flightid.estimators.least_squares import LeastSquares
    from flightid.reconstruction import FlightPathReconstruction

    true, measured = pullup_misaligned
    opts = {"estimate_delays": False, "passes": 1, "engine": "numba"}
    res = FlightPathReconstruction(misalignment=("accel", "gyro"), **opts).fit(measured)
    mis = res.misalignment
    for name, tv in zip(("gyro_phi", "gyro_theta", "gyro_psi", "accel_phi"), (-HALF_DEG, HALF_DEG, HALF_DEG, HALF_DEG)):
        sd = res.std["misalignment"][name]
        assert abs(mis[name] - tv) < 3 * sd and sd < 0.2 * HALF_DEG, (name, mis[name], tv, sd)
        assert res.identifiable[f"misalignment_{name}"]
    for name in ("accel_theta", "accel_psi"):
        assert mis[name] == 0.0 and not res.identifiable[f"misalignment_{name}"]
        assert "held at 0" in res.held[f"misalignment_{name}"]
        assert any(w.startswith(f"accel {name[6:]} misalignment not identifiable") for w in res.warnings)
    mean_az = float(np.mean(true["az"]))
    assert abs(res.bias["ax"] - HALF_DEG * mean_az) < 3 * res.std["bias"]["ax"] + 2e-3  # -theta * az
    plain = FlightPathReconstruction(**opts).fit(measured)
    n = len(res.records[0])
    for ch in ("p", "q", "r"):
        err, err_plain = (np.std(r.records[0][ch] - true[ch][:n]) for r in (res, plain))
        assert err < 1.2 * 2e-4 and err_plain > 2 * err, (ch, err, err_plain)
    truth = true.meta["truth"]
    strong = ("Cy_beta", "Cl_beta", "Cl_p", "Cl_r", "Cl_da", "Cn_beta", "Cn_r", "Cn_dr")
    worst = [max(abs(LeastSquares().fit(r.records[0]).value(k) / truth[k] - 1) for k in strong) for r in (res, plain)]
    assert worst[0] < 0.005 and worst[1] > 3 * worst[0], worst


def test_no_misalignment_estimated_as_zero(true_record):
    """The same estimation on aligned instruments: every angle within 3 of its stds of 0."""
    from flightid.reconstruction import FlightPathReconstruction
    from flightid.sensors import apply_sensors

    rec = apply_sensors(true_record.window(0, 20), QUIET_SENSORS, seed=6)
    res = FlightPathReconstruction(misalignment=("accel", "gyro"), estimate_delays=False, passes=1,
                                   engine="numba").fit(rec)
    estimated = [n for n, sd in res.std["misalignment"].items() if sd is not None]
    assert {"gyro_phi", "gyro_theta", "gyro_psi"} <= set(estimated)
    for name, v in res.misalignment.items():
        sd = res.std["misalignment"][name]
        assert v == 0.0 if sd is None else abs(v) < 3 * sd, (name, v, sd)


@pytest.mark.slow
def test_a_leading_channel_is_found_with_min_delay(true_record):
    """beta that leads the inertial channels by 0.06 s (their filters' lag, as on the ATTAS):
    a negative delay, found where the search may go below zero and not otherwise."""
    from flightid.reconstruction import FlightPathReconstruction
    from flightid.reconstruction.data import shift
    from flightid.sensors import apply_sensors

    sensors = copy.deepcopy(CHECK_SENSORS)
    sensors["channels"]["beta"] = {"bias": 0.01}
    rec = apply_sensors(true_record, sensors, seed=3)
    lead = rec.copy()
    lead.data["beta"] = shift(rec.t, rec["beta"], 0.06)  # beta(t + 0.06)
    lead.data = lead.data.iloc[:-3].reset_index(drop=True)
    opts = {"passes": 1, "engine": "numba", "delay_channels": ("beta",), "max_delay": 0.1}
    res = FlightPathReconstruction(min_delay=-0.12, **opts).fit(lead)
    assert abs(res.delay["beta"] + 0.06) < 0.02
    assert res.delay_cost["beta"]["delay"][0] == pytest.approx(-0.12)
    assert len(res.records[0]) < len(lead)  # the samples before the shifted beta starts are cut
    assert np.all(np.isfinite(res.records[0]["beta"]))
    assert FlightPathReconstruction(min_delay=0, **opts).fit(lead).delay["beta"] == 0.0  # the search starts at 0


def test_min_delay_is_checked():
    from flightid.reconstruction import FlightPathReconstruction

    with pytest.raises(FlightIDError, match="min_delay must be between -2 and 0"):
        FlightPathReconstruction(min_delay=0.1)._checked_options()


# ---- delays: what the cost curve singles out, leads and lags, clean edges --------------------
def test_lag_and_lead_found_and_v_held(true_record):
    """The issue's check: beta lagging by 0.12 s, phi leading by 0.04 s (the attitudes ahead of
    the rates), no V delay; the default search range (leads to half of max_delay) finds the lag
    and the lead within one sample, V is 0 (held, or its curve's least at 0), and every
    reported delay sits where its own cost table has its least."""
    from flightid.reconstruction import FlightPathReconstruction
    from flightid.reconstruction.data import shift
    from flightid.sensors import apply_sensors

    rec = apply_sensors(true_record, CHECK_SENSORS, seed=3)  # beta delayed by 0.12 s
    rec.data["phi"] = shift(rec.t, rec["phi"], 0.04)          # phi(t + 0.04): a lead
    rec = rec.window(0, 20)                                   # the lateral manoeuvre: beta and phi move
    res = FlightPathReconstruction(estimation="ekf", passes=1, engine="numba", max_delay=0.2,
                                   delay_channels=("beta", "phi", "V")).fit(rec)
    dt = rec.dt
    assert res.delay_cost["beta"]["delay"][0] == pytest.approx(-0.08)  # the lead side of the range is searched
    assert abs(res.delay["beta"] - 0.12) < dt and abs(res.delay["phi"] + 0.04) < dt
    assert res.delay["V"] == 0.0
    v = res.parameters["delay_V"]
    assert ("held" in v and "held at 0" in v["held"] and v["held"] in res.warnings) or \
        res.delay_cost["V"]["minimum"] == 0.0
    for ch in ("beta", "phi"):
        curve = res.delay_cost[ch]
        least = curve["delay"][int(np.argmin(curve["cost"]))]
        assert curve["minimum"] == pytest.approx(least) and abs(res.delay[ch] - least) <= dt / 2 + 1e-12
        assert curve["adopted"] and "held" not in curve


def test_judge_delay_holds_what_the_curve_does_not_single_out():
    """The rule on made-up cost curves (grid -0.08..0.2 s, 0 at index 2): a clear minimum inside
    is adopted and refined by the parabola; a least cost at an end of the range, a curve whose
    rise at 0 or at the far end stays within the threshold are held at 0 with the reason; the
    threshold grows with the innovations' autocorrelation."""
    from flightid.reconstruction.delays import autocorrelation_factor, judge_delay

    grid = np.arange(-2, 6) * 0.04
    clear = 400.0 * (grid - 0.1) ** 2 / 0.04 ** 2
    d, sd, why = judge_delay("beta", clear, grid, 2, 25.0)
    assert why is None and d == pytest.approx(0.1) and sd == pytest.approx(0.04 / math.sqrt(400.0))
    at_end = -100.0 * grid
    assert judge_delay("V", at_end, grid, 2, 25.0)[2].startswith("delay of V held at 0: the least cost is at the end")
    flat = np.array([3.0, 2.0, 1.5, 1.0, 0.5, 0.0, 0.2, 0.4]) * 10  # rise at 0 is 15 < 25
    d, sd, why = judge_delay("V", flat, grid, 2, 25.0)
    assert d == 0.0 and "cost at 0 s is only 15" in why
    shallow = np.array([300.0, 200.0, 100.0, 30.0, 0.0, 5.0, 10.0, 20.0])  # rises only 20 to the far end
    assert "out to the end of the search range (+0.2 s)" in judge_delay("alpha", shallow, grid, 2, 25.0)[2]
    assert judge_delay("beta", clear, grid, 2, 25.0, autocorrelation_factor(0.9))[0] == pytest.approx(0.1)
    assert autocorrelation_factor(0.9) == pytest.approx(19.0) and autocorrelation_factor(-0.3) == 1.0
    assert judge_delay("beta", 0.1 * clear, grid, 2, 25.0, 19.0)[2] is not None  # a rise of 240 < 25 * 19


def test_corrected_records_finite_with_a_lead_on_the_bound(true_record):
    """Two records reconstructed together, the first with times whose rounding made a
    whole-sample shift reach one ulp past the other's start (t0 = 110.16 s): V at the search
    bound -0.2 s (as the grid gives it: -5 times the first record's interval) and alpha lagging
    0.08 s leave no non-finite sample; the edges are trimmed and said so."""
    from flightid.reconstruction import FlightPathReconstruction

    first, second = true_record.copy(), true_record.copy()
    first.data["t"] = first.t + 110.16
    fix = {"delay_V": -5 * first.dt, "delay_alpha": 0.08}
    res = FlightPathReconstruction(estimate_delays=False, passes=1, engine="numba", estimation="ekf",
                                   fix=fix).fit([first, second])
    for rec in res.records:
        assert np.all(np.isfinite(rec.data.to_numpy(dtype=float)))
        meta = rec.meta["reconstruction"]
        assert (meta["trimmed_leading_samples"], meta["trimmed_samples"]) == (5, 2)
        assert len(rec) == len(true_record) - 7 and "not extrapolated" in meta["edges"]


@pytest.mark.skipif(not ATTAS_DIR.exists(), reason=f"ATTAS reference data not found at {ATTAS_DIR}")
def test_attas_windows_shifted_to_the_bound_stay_finite():
    """The issue's NaN, on the ATTAS config windows: ailrud1's aileron part and fAttasElv1
    together (the grid's interval from the first), V shifted by the search bound -0.2 s, and
    the rudder part with V lagging 0.08 s: every corrected V, alpha, beta finite (they were NaN
    in row 0 and in the last row)."""
    from types import SimpleNamespace

    from flightid.importers import import_file
    from flightid.reconstruction.data import segments
    from flightid.reconstruction.result import corrected_records

    elv1 = import_file(ATTAS_DIR / "fAttasElv1.mat")[0]
    ailrud = import_file(ATTAS_DIR / "fAttasAilRud1.mat")
    parts = [ailrud[0].window(50.08, 80.04), elv1, ailrud[-1].window(110.16, 140.16)]
    segs = segments(parts, ("V", "alpha", "beta", "phi", "theta"), "sidecar", "wgs84", [])
    dt = segs[0].record.dt
    for delay in (-5 * dt, 2 * dt):
        res = SimpleNamespace(bias={}, scale={}, delay={"V": delay}, misalignment={}, std={}, innovation={},
                              identifiable={}, held={}, gravity={}, estimation={}, noise={}, delay_cost={},
                              warnings=[], timings={})
        xs = np.tile([130.0, 0.0, 5.0, 0.0, 0.04, 0.0, 4800.0], (sum(len(s.t) for s in segs), 1))
        for rec in corrected_records(segs, xs, res, {}):
            assert all(np.all(np.isfinite(rec[c])) for c in ("V", "alpha", "beta")), (rec.name, delay)


def test_negative_fixed_delay_is_accepted():
    from flightid.reconstruction import FlightPathReconstruction

    assert FlightPathReconstruction(fix={"delay_beta": -0.04})._checked_options().fix == {"delay_beta": -0.04}
    assert FlightPathReconstruction()._checked_options().min_delay == pytest.approx(-0.2)  # auto: -max_delay / 2
    with pytest.raises(FlightIDError, match="beyond -2..2 s"):
        FlightPathReconstruction(fix={"delay_beta": -3.0})._checked_options()


def test_noiseless_longitudinal_record_with_held_lateral_channels(tmp_path, capsys):
    """A noiseless longitudinal record (the transport's) has ay, p, r, beta and phi exactly at
    trim: the lateral axis was not excited, no sensor died. The reconstruction runs, says so
    in one line, keeps the lateral channels as recorded (their states stay at trim) and
    reports the alpha delay; nothing lateral is estimated."""
    from flightid.cli import main
    from flightid.records import read_records
    from flightid.simulation.independent.transport import transport_record

    rec = transport_record("longitudinal", noise_pct=0.0, inputs="held")
    rec.write(tmp_path / "lon")
    assert main(["reconstruct", tmp_path / "lon.csv", "-o", tmp_path / "rec"]) == 0
    out, err = capsys.readouterr()
    said = [line for line in err.splitlines() if "lateral axis is not excited" in line]
    assert len(said) == 1 and "(ay, p, r, beta, phi)" in said[0]
    assert "dead sensor" not in err and "delay alpha" in out
    back = read_records([tmp_path / "rec.csv"])[0]
    recon = back.meta["reconstruction"]
    assert "alpha" in recon["delay"] and not any(k in recon["bias"] for k in ("ay", "p", "r", "beta"))
    for ch in ("ay", "p", "r", "beta", "phi"):
        assert np.all(back[ch] == 0.0), ch
    assert np.max(np.abs(back["beta_s"])) < 1e-5 and np.max(np.abs(back["phi_s"])) < 1e-5  # rad: at trim
    n = len(back)
    assert np.max(np.abs(back["theta_s"] - rec["theta"][:n])) < 1e-3  # pitch attitude moves 0.1 rad


def test_dead_rate_on_an_excited_lateral_axis_is_refused(tmp_path, capsys):
    """A dead p on a lateral record (beta, r, ay, phi move) is a dead sensor, not an unexcited
    axis: refused in one line, non-zero exit, no output written."""
    from flightid.cli import main
    from flightid.simulation.independent.transport import transport_record

    rec = transport_record("lateral", noise_pct=1.0, duration=8.0)
    rec.data["p"] = 0.0
    rec.write(tmp_path / "lat")
    assert main(["reconstruct", tmp_path / "lat.csv", "-o", tmp_path / "rec"]) != 0
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "channel 'p' is constant" in err and "dead sensor" in err
    assert not (tmp_path / "rec.csv").exists()


def test_alpha_cost_curve_of_the_noiseless_transport_points_at_the_vane_lag():
    """The transport's linear model with its 25 Hz, zeta 0.7 alpha vane (a lag of 2 zeta / omega,
    8.9 ms, under a quarter of the 40 ms sample), noiseless, lateral channels at trim: the
    reconstruction runs, and the parabola through the alpha cost curve's least three points lies
    at the vane's lag. The delay itself is reported (its value is the delay rule's verdict)."""
    from flightid.reconstruction import FlightPathReconstruction
    from flightid.simulation.independent.transport import transport_record

    clean = dict(upwash=0.0, sidewash=0.0, boom_bending=0.0, vane_hz=25.0, vane_damping=0.7, nonlinear={})
    rec = transport_record("longitudinal", noise_pct=0.0, inputs="held", **clean)
    res = FlightPathReconstruction().fit(rec)
    assert res.diagnostics["unexcited_axes"] == {rec.name: ["lateral"]} and "delay_alpha" in res.parameters
    c = res.diagnostics["delay_cost"]["alpha"]
    d, k = np.array(c["delay"]), np.array(c["cost"])
    j = int(np.argmin(k))
    vertex = d[j] + 0.5 * (d[1] - d[0]) * (k[j - 1] - k[j + 1]) / (k[j - 1] - 2 * k[j] + k[j + 1])
    assert vertex == pytest.approx(2 * 0.7 / (2 * np.pi * 25.0), rel=0.05)


def test_alphas_scale_is_held_where_alpha_barely_moves_and_beta_keeps_no_bias():
    """A lateral manoeuvre of 40 s (JSBSim ATTAS, case 5, Cn += -60 beta^3, 1 % noise, no sensor
    error): alpha moves by hundredths of a degree, its recorded noise is near the floor, so the
    noise test alone would free its scale; freed, the fit drags it to a fraction of 1 and puts a
    sideslip bias of some tenths of a degree beside it. The motion floor holds it, and beta's
    bias stays within 3 of its stds of zero."""
    from flightid.manoeuvres import preset
    from flightid.reconstruction import FlightPathReconstruction
    from flightid.simulation import simulate

    rec = simulate(preset("case5"), "jsbsim", noise_pct=1.0, seed=1, nonlinear={"Cn_beta3": -60.0}, duration=40.0)
    assert np.std(rec["alpha"]) < np.radians(0.05)  # hundredths of a degree
    res = FlightPathReconstruction().fit([rec])
    assert "scale_alpha" in res.held and "less than" in res.held["scale_alpha"], res.held
    assert res.scale["alpha"] == 1.0
    assert abs(res.bias["beta"]) < 3.0 * res.std["bias"]["beta"], (res.bias["beta"], res.std["bias"]["beta"])
