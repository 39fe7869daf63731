"""Sensor model: lever arms, nose-boom flow angles, delays, scale factors, biases, noise,
presets and specification files, against hand-computed values."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

from flightid.aircraft import ATTAS, ATTAS_GEOMETRY
from flightid.errors import FlightIDError
from flightid.records import FlightRecord
from flightid.sensors import PRESETS, apply_sensors, flow_at, load_spec


def steady_record(n=200, dt=0.04, p=0.0, q=0.0, r=0.0, V=100.0, alpha=0.05, beta=0.01):
    t = np.arange(n) * dt
    data = pd.DataFrame({
        "t": t, "V": np.full(n, V), "alpha": np.full(n, alpha), "beta": np.full(n, beta),
        "p": np.full(n, p), "q": np.full(n, q), "r": np.full(n, r),
        "pdot": np.zeros(n), "qdot": np.zeros(n), "rdot": np.zeros(n),
        "phi": np.zeros(n), "theta": np.full(n, alpha), "psi": np.zeros(n),
        "ax": np.zeros(n), "ay": np.zeros(n), "az": np.full(n, -9.80665),
        "da": np.zeros(n), "dr": np.zeros(n), "rho": np.full(n, 0.7), "h": np.full(n, 5000.0),
    })
    return FlightRecord(data, {"aircraft": ATTAS.to_dict(), "sensors": {"accel_position": [0.0, 0.0, 0.0]}}, "steady")


def test_accelerometer_lever_arm_centripetal():
    rec = steady_record(p=0.3)
    out = apply_sensors(rec, {"accel_position": [0.0, 1.0, 0.0]})
    # omega x (omega x r) for omega = (0.3, 0, 0), r = (0, 1, 0): (0, -0.09, 0)
    assert np.allclose(out["ay"], -0.09)
    assert np.allclose(out["az"], -9.80665)
    assert out.meta["sensors"]["accel_position"] == [0.0, 1.0, 0.0]


def test_accelerometer_lever_arm_angular_acceleration():
    rec = steady_record()
    rec.data["rdot"] = 0.2
    out = apply_sensors(rec, {"accel_position": [2.0, 0.0, 0.0]})
    # omega_dot x r = (0, 0, 0.2) x (2, 0, 0) = (0, 0.4, 0)
    assert np.allclose(out["ay"], 0.4) and np.allclose(out["ax"], 0.0)


def test_nose_boom_flow_angles():
    rec = steady_record(q=0.02, r=0.05, V=100.0, alpha=0.05, beta=0.01)
    out = apply_sensors(rec, {"flow_position": [10.0, 0.0, 0.0]})
    # first order: beta_f = beta + r x_f / V, alpha_f = alpha - q x_f / V
    assert out["beta"][0] == pytest.approx(0.01 + 0.05 * 10 / 100, abs=2e-4)
    assert out["alpha"][0] == pytest.approx(0.05 - 0.02 * 10 / 100, abs=2e-4)
    # exact: the inverse transfer brings the CG values back
    V, a, b = flow_at(out["V"], out["alpha"], out["beta"], np.column_stack([rec["p"], rec["q"], rec["r"]]),
                      [-10.0, 0.0, 0.0])
    assert np.allclose(a, 0.05, atol=1e-12) and np.allclose(b, 0.01, atol=1e-12) and np.allclose(V, 100.0)


def test_roll_rate_at_boom_below_cg():
    rec = steady_record(p=0.1, V=100.0)
    out = apply_sensors(rec, {"flow_position": [0.0, 0.0, 2.0]})
    # beta_f = beta - p z_f / V
    assert out["beta"][0] == pytest.approx(0.01 - 0.1 * 2 / 100, abs=1e-4)


def test_delay_scale_bias_order():
    rec = steady_record(n=100)
    rec.data["beta"] = np.sin(rec.t)
    out = apply_sensors(rec, {"channels": {"beta": {"delay": 0.08, "scale": 1.1, "bias": 0.01}}})
    t = rec.t
    expect = 1.1 * np.sin(t - 0.08) + 0.01
    assert np.allclose(out["beta"][2:], expect[2:], atol=1e-12 + 2e-4)  # linear interpolation
    assert np.allclose(out["beta"][2:], 1.1 * rec["beta"][:-2] + 0.01)  # two samples exactly
    st = out.meta["sensor_truth"]
    assert st["bias"] == {"beta": 0.01} and st["scale"] == {"beta": 1.1} and st["delay"] == {"beta": 0.08}


def test_fractional_delay_interpolates():
    rec = steady_record(n=100)
    rec.data["p"] = rec.t * 0.01  # a ramp: linear interpolation is exact
    out = apply_sensors(rec, {"channels": {"p": {"delay": 0.05}}})
    assert np.allclose(out["p"][5:], (rec.t[5:] - 0.05) * 0.01)


def test_noise_levels_and_seed():
    rec = steady_record(n=4000)
    rec.data["beta"] = 0.05 * np.sin(rec.t)
    spec = {"noise_pct": 2.0, "noise_channels": ["beta"], "channels": {"V": {"noise_std": 0.3}}}
    a, b = apply_sensors(rec, spec, seed=5), apply_sensors(rec, spec, seed=5)
    c = apply_sensors(rec, spec, seed=6)
    assert np.array_equal(a["beta"], b["beta"]) and not np.array_equal(a["beta"], c["beta"])
    assert np.std(a["beta"] - rec["beta"]) == pytest.approx(0.02 * 0.05, rel=0.05)
    assert np.std(a["V"] - rec["V"]) == pytest.approx(0.3, rel=0.05)
    assert a.meta["sensor_truth"]["noise_std"]["beta"] == pytest.approx(0.001, rel=1e-3)


def test_experimental_axis_reference_point():
    rec = steady_record(p=0.3)
    out = apply_sensors(rec, {"reference_point": [0.0, 0.5, 0.0], "accel_position": [0.0, 0.5, 0.0]})
    assert out.meta["sensors"]["accel_position"] == [0.0, 1.0, 0.0]  # from the CG
    assert np.allclose(out["ay"], -0.09)


def test_presets():
    assert set(PRESETS) >= {"default", "attas", "clean"}
    d = load_spec("default")
    for ch in ("p", "q", "r", "ax", "ay", "az", "beta", "alpha"):
        assert d["channels"][ch]["bias"] != 0
    assert d["channels"]["beta"]["delay"] == 0.12 and d["noise_pct"] == 1.0
    a = load_spec("attas")
    assert a["accel_position"] == list(ATTAS_GEOMETRY["accel_position"])
    assert a["flow_position"] == list(ATTAS_GEOMETRY["flow_position"])
    clean = apply_sensors(steady_record(), "clean")
    assert np.array_equal(clean["beta"], steady_record()["beta"])


def test_spec_file_and_errors(tmp_path):
    f = tmp_path / "s.json"
    f.write_text(json.dumps({"channels": {"p": {"bias": 0.01}}}))
    out = apply_sensors(steady_record(), str(f))
    assert np.allclose(out["p"], 0.01)
    for bad, msg in (({"channels": {"zz": {"bias": 1}}}, "unknown channel"),
                     ({"channels": {"p": {"offset": 1}}}, "unknown error"),
                     ({"channels": {"p": {"delay": -1}}}, "negative"),
                     ({"colour": 1}, "unknown key"),
                     ({"accel_position": [1, 2]}, r"\[x, y, z\]")):
        with pytest.raises(FlightIDError, match=msg):
            apply_sensors(steady_record(), bad)
    with pytest.raises(FlightIDError, match="neither a preset"):
        apply_sensors(steady_record(), "no-such-preset")


def test_cli_simulate_with_sensors(tmp_path, cli):
    r = cli("simulate", "--model", "lateral", "--case", "5", "--noise-pct", "0", "--sensors", "default", "-o", tmp_path / "c5")
    assert r.returncode == 0, r.stderr
    rec = FlightRecord.read(tmp_path / "c5.csv")
    assert rec.meta["sensor_truth"]["delay"]["beta"] == 0.12
    assert rec.meta["sensors"]["flow_position"] == list(ATTAS_GEOMETRY["flow_position"])


def test_simulate_measures_with_the_sensor_errors(tmp_path, capsys):
    """``flightid simulate --sensors`` is the simulator's record measured by apply_sensors with
    the same seed; a bad specification is one line, before the flight, and nothing is written."""
    from flightid.cli import main
    from flightid.manoeuvres import preset
    from flightid.simulation import simulate

    args = ["simulate", "--model", "lateral", "--case", "5", "--noise-pct", "1", "--seed", "4", "--duration", "6"]
    assert main(args + ["--sensors", "default", "-o", str(tmp_path / "m")]) == 0
    measured = FlightRecord.read(tmp_path / "m.csv")
    true = simulate(preset("case5"), "lateral", noise_pct=1.0, seed=4, duration=6.0)
    by_hand = apply_sensors(true, "default", seed=4)
    assert np.allclose(measured.data.to_numpy(), by_hand.data[measured.data.columns].to_numpy(), rtol=1e-9, atol=1e-12)
    assert measured.meta["sensor_truth"]["delay"]["beta"] == 0.12
    assert not np.allclose(measured.data["beta"], true.data["beta"])
    capsys.readouterr()
    assert main(args + ["--sensors", "no-such-preset", "-o", str(tmp_path / "bad")]) != 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "neither a preset" in err[0] and not list(tmp_path.glob("bad*"))
