"""Kirchhoff's flow-separation stall model (flightid.models.kirchhoff): its steady lift curve
against the analytic formula, output error recovering the stall on a record of the independent
longitudinal simulator (its own equations), and the option's error paths."""

from __future__ import annotations

import functools

import numpy as np
import pytest

from flightid.estimators.output_error import OutputError
from flightid.models import kirchhoff as K
from flightid.noise import add_noise
from flightid.simulation.independent import longitudinal as L

STALL = {"a1": 25.0, "alpha_star": 0.20, "tau1": 0.3, "tau2": 0.4, "CD_sep": 0.05, "Cm_sep": -0.06}
VALUES = {**{p: 0.0 for p in K.KIRCHHOFF_PARAMETERS}, "CL_0": 0.2, "CL_alpha": 5.0, "x_a1": 25.0, "x_alpha_star": 0.2,
          "x_tau1": 0.3, "x_tau2": 0.4}


def test_steady_lift_curve_is_the_analytic_one():
    """A slow alpha sweep (0.1 deg/s): the lift follows the static formula CL_0 + CL_alpha
    ((1 + sqrt(x0))/2)^2 alpha, x0 = (1 - tanh(a1 (alpha - alpha*)))/2, with x0 taken
    (tau1 + tau2) times the sweep rate earlier (a ramp through a first-order lag, and the
    alpha-dot delay); its slope is the analytic one."""
    h, rate = 0.04, np.radians(0.1)
    alpha = np.radians(2.0) + rate * h * np.arange(int(np.radians(20.0) / rate / h))
    x = K.separation_along(alpha, np.full_like(alpha, rate), h, 25.0, 0.2, 0.3, 0.4, False)
    cl = K.kirchhoff_coefficients(VALUES, alpha, 0.0, 0.0, x)["CL"]
    x0 = 0.5 * (1.0 - np.tanh(25.0 * (alpha - 0.2)))
    analytic = 0.2 + 5.0 * ((1.0 + np.sqrt(x0)) / 2.0) ** 2 * alpha
    lagged = 0.5 * (1.0 - np.tanh(25.0 * (alpha - (0.3 + 0.4) * rate - 0.2)))
    assert np.max(np.abs(cl[100:] - (0.2 + 5.0 * ((1.0 + np.sqrt(lagged[100:])) / 2.0) ** 2 * alpha[100:]))) < 2e-4
    assert 5e-3 < np.max(np.abs(cl - analytic)) < 2e-2  # without the lag's delay: visibly off
    assert x[0] == pytest.approx(0.5 * (1.0 - np.tanh(25.0 * (alpha[0] - 0.4 * rate - 0.2)))) and x[-1] < 0.01 and x[np.argmin(np.abs(alpha - 0.1))] > 0.99
    slope = np.gradient(analytic, alpha)
    assert np.allclose(K.steady_lift_slope(VALUES, alpha)[1:-1], slope[1:-1], atol=2e-3 * 5.0 * 25)
    # attached flow (x0 = 0.9994 at 2.9 deg): the contract's linear lift slope
    assert K.steady_lift_slope(VALUES, 0.05) == pytest.approx(5.0, rel=2e-3)


@functools.lru_cache
def _stall_record(seed=1):
    """The independent simulator's stall (20 s) and its copy with 1 % noise, simulated once per
    seed for the tests here and in test_model_sensitivities.py, which only read, window or copy them."""
    a = L.elevator_3211(unit=0.6, amplitude=-0.03, start=0.5)
    b = L.elevator_3211(unit=0.6, amplitude=-0.02, start=9.0)

    def pull(t):  # a 3-2-1-1, a slow pull through the stall with another 3-2-1-1, the release
        return -0.08 * min(max((t - 4) / 4, 0), 1) + 0.08 * min(max((t - 14) / 2, 0), 1) + a(t) + b(t)

    rec = L.independent_longitudinal_record(inputs=pull, duration=20.0, V=90.0, stall=STALL, name="stall")
    return rec, add_noise(rec, 1.0, seed=seed, channels=("V", "alpha", "q", "theta", "ax", "az", "qdot", "h"))


@pytest.mark.slow
def test_oem_recovers_the_stall_of_the_independent_simulator(tmp_path, cli):
    """1 % noise, ``flightid estimate --method oem --model kirchhoff``: every one of the 18
    parameters within 3 std of the independent truth (measured: 1.04 std at most, seed 1); the
    flow separates to x = 0.13 in the record."""
    from flightid.records import Estimate

    rec, noisy = _stall_record()
    assert rec["x"].min() < 0.2 and np.degrees(rec["alpha"].max()) > 13.0
    noisy.write(tmp_path / "stall.csv")
    r = cli("estimate", tmp_path / "stall.csv", "--method", "oem", "--model", "kirchhoff", "--axis", "longitudinal",
            "-o", tmp_path / "est.json")
    assert r.returncode == 0, r.stderr
    est = Estimate.read(tmp_path / "est.json")
    assert est.diagnostics["converged"]
    truth = rec.meta["truth"]
    assert set(est.parameters) == set(K.KIRCHHOFF_PARAMETERS)
    for p in K.KIRCHHOFF_PARAMETERS:
        v = est.parameters[p]
        assert v["std"] is not None and abs(v["value"] - truth[p]) < 3.0 * v["std"], (p, v, truth[p])
    # the estimate names its model: validate flies it on another flight (measured Theil's U 0.006)
    _, other = _stall_record(seed=2)
    other.write(tmp_path / "other.csv")
    r = cli("validate", tmp_path / "est.json", tmp_path / "other.csv", "-o", tmp_path / "val")
    assert r.returncode == 0, r.stderr
    import pandas as pd

    summary = pd.read_csv(tmp_path / "val" / "validation_summary.csv")
    assert float(summary["theil_u"].iloc[0]) < 0.02


# slow: the CLI end to end on one and two records; the fit itself is test_stall_real.py's
# test_oem_with_the_coefficients_as_outputs_is_test_case_27s_form, the command line's --model
# kirchhoff test_ls_stall_option_errors
@pytest.mark.slow
def test_ls_fits_the_stall_to_the_coefficients_through_the_cli(tmp_path, cli, no_pixels):
    """``flightid estimate --method ls --model kirchhoff``: the stall model fitted to the
    measured coefficients (FVSysID TC27's form) on the independent simulator's stall, 1 % noise
    on the accelerations and the pitch acceleration (the coefficients' measurements; equation
    error takes alpha, q, de as exact): the 18 parameters within 3 std of the truth (measured:
    2.44 std at most, CD_de; 1 % noise on every channel biases a1, tau1, tau2 by 3.4-5.1 std,
    docs/guide.md), on one record and on two; validate flies the estimate on another flight and
    compare reads it."""
    from flightid.records import Estimate

    rec, _ = _stall_record()
    truth = rec.meta["truth"]
    for seed in (1, 2):
        add_noise(rec, 1.0, seed=seed, channels=("ax", "az", "qdot")).write(tmp_path / f"s{seed}.csv")
    add_noise(rec, 1.0, seed=3, channels=("V", "alpha", "q", "theta", "ax", "az", "qdot", "h")).write(
        tmp_path / "other.csv")
    for files, out in (([tmp_path / "s1.csv"], "one.json"), ([tmp_path / "s1.csv", tmp_path / "s2.csv"], "two.json")):
        r = cli("estimate", *files, "--method", "ls", "--model", "kirchhoff", "-o", tmp_path / out)
        assert r.returncode == 0, r.stderr
        est = Estimate.read(tmp_path / out)
        assert est.diagnostics["converged"] and set(est.parameters) == set(K.KIRCHHOFF_PARAMETERS)
        assert est.diagnostics["samples"] == 501 * len(files) and est.fit["CL"]["theil_u"] < 0.01
        for p in K.KIRCHHOFF_PARAMETERS:
            v = est.parameters[p]
            assert v["colored_residual_std"] > 0 and abs(v["value"] - truth[p]) < 3.0 * v["std"], (out, p, v, truth[p])
    r = cli("validate", tmp_path / "one.json", tmp_path / "other.csv", "-o", tmp_path / "val")
    assert r.returncode == 0, r.stderr
    import pandas as pd

    assert float(pd.read_csv(tmp_path / "val" / "validation_summary.csv")["theil_u"].iloc[0]) < 0.02
    r = cli("compare", tmp_path / "one.json", tmp_path / "two.json", "--truth", tmp_path / "s1.json",
            "-o", tmp_path / "cmp")
    assert r.returncode == 0 and "x_alpha_star" in r.stdout, r.stderr


def test_ls_stall_option_errors(tmp_path, cli):
    rec = L.independent_longitudinal_record(duration=4.0, name="short")
    rec.write(tmp_path / "short.csv")
    r = cli("estimate", tmp_path / "short.csv", "--method", "ls", "--model", "kirchhoff", "--alphadot",
            "-o", tmp_path / "e.json")
    assert r.returncode == 2 and "alphadot" in r.stderr and len(r.stderr.strip().splitlines()) == 1
    path = tmp_path / "stall.toml"
    path.write_text('axis = "longitudinal"\n[terms]\nCL = ["alpha", "q"]\n[state.x]\nkind = "kirchhoff"\n')
    r = cli("estimate", tmp_path / "short.csv", "--method", "ls", "--model", path, "-o", tmp_path / "e.json")
    assert r.returncode == 2 and "contract's terms only" in r.stderr and len(r.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "e.json").exists()


def test_model_option_errors(tmp_path, cli):
    rec = L.independent_longitudinal_record(duration=4.0, name="short")
    rec.write(tmp_path / "short.csv")
    r = cli("estimate", tmp_path / "short.csv", "--method", "oem", "--model", "stall", "-o", tmp_path / "e.json")
    assert r.returncode == 2 and "model" in r.stderr and "kirchhoff" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
    r = cli("estimate", tmp_path / "short.csv", "--method", "fem", "--model", "kirchhoff", "--process-noise", "y",
            "-o", tmp_path / "f.json")
    assert r.returncode == 2 and "unknown state 'y'" in r.stderr and "x" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and not (tmp_path / "f.json").exists()


def test_jsbsim_stall_switch_leaves_the_attached_flight():
    """The JSBSim ATTAS's Kirchhoff stall at 4-6 deg angle of attack: the flow stays attached
    (1 - x about 1e-4 at 4.4 deg), the elevator 3-2-1-1 flies as without it (measured: alpha
    within 4.5e-5 rad); the truth gains the stall's parameters."""
    from flightid.manoeuvres import preset
    from flightid.simulation.jsbsim import simulate_jsbsim

    off, on = (simulate_jsbsim(preset("elv3211"), 160.0, stall=s) for s in (False, True))
    assert np.max(np.abs(on["alpha"] - off["alpha"])) < 1e-4 and np.max(np.abs(on["q"] - off["q"])) < 1e-4
    assert on.meta["truth"]["x_alpha_star"] == pytest.approx(0.24) and "x_a1" not in off.meta["truth"]


@pytest.mark.slow
def test_oem_recovers_the_jsbsim_stall():
    """The qstall preset in the JSBSim ATTAS with its stall on (alpha to 15.4 deg), 1 % noise:
    the 18 parameters within 3 std of the XML's (measured: 1.72 std at most, CL_q)."""
    from flightid.manoeuvres import preset
    from flightid.simulation.jsbsim import simulate_jsbsim

    rec = simulate_jsbsim(preset("qstall"), 160.0, stall=True)
    assert np.degrees(rec["alpha"].max()) > 15.0
    noisy = add_noise(rec, 1.0, seed=1, channels=("V", "alpha", "q", "theta", "ax", "az", "qdot", "h"))
    est = OutputError(model="kirchhoff", axis="longitudinal").fit(noisy)
    truth = rec.meta["truth"]
    for p in K.KIRCHHOFF_PARAMETERS:
        v = est.parameters[p]
        assert abs(v["value"] - truth[p]) < 3.0 * v["std"], (p, v, truth[p])


def test_model_file_declares_the_kirchhoff_state(tmp_path):
    """``[state.x] kind = "kirchhoff"``: the longitudinal axis with the separation state, the
    table's start values kept; the built-in name gives the same parameters; misuse is one line."""
    from flightid.errors import FlightIDError
    from flightid.models.axis import axis_model

    path = tmp_path / "stall.toml"
    path.write_text('axis = "longitudinal"\n\n[state.x]\nkind = "kirchhoff"\nalpha_star = 0.25\ntau1 = 0.1\n')
    cls = axis_model("longitudinal", str(path))
    assert issubclass(cls, K.KirchhoffAxis) and set(cls.parameters) == set(K.KIRCHHOFF_PARAMETERS)
    assert cls.index("x_tau2") == (0, K.COLUMNS.index("tau2")) and cls.index("Cm_sep") == (2, K.SEP)
    assert set(axis_model("longitudinal", "kirchhoff").parameters) == set(K.KIRCHHOFF_PARAMETERS)
    assert axis_model("lateral", "kirchhoff").name == "lateral"
    path.write_text('axis = "longitudinal"\n[state.sep]\nkind = "kirchhoff"\n')
    with pytest.raises(FlightIDError, match=r"declare the separation point as \[state.x\]"):
        axis_model("longitudinal", str(path))
    path.write_text('axis = "longitudinal"\n[terms]\nCL = ["alpha", "alpha*de"]\n[state.x]\nkind = "kirchhoff"\n')
    with pytest.raises(FlightIDError, match="contract's terms only"):
        axis_model("longitudinal", str(path))
