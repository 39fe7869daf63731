"""The JSBSim ATTAS model and its driver: constants and truth from the XML, sign conventions
and moment scaling, records, cross-checks against the 3-DOF model and least squares."""

from __future__ import annotations

import math
import shutil
import time

import numpy as np
import pytest

from flightid.aircraft import ATTAS, ATTAS_REFERENCE_DERIVATIVES, attas_derivatives
from flightid.atmosphere import true_airspeed
from flightid.errors import FlightIDError
from flightid.manoeuvres import preset, replay
from flightid.records import CHANNELS, LATERAL_PARAMETERS, LONGITUDINAL_MODELS, LONGITUDINAL_PARAMETERS, FlightRecord
from flightid.simulation import jsbsim as J, jsbsim_model
from flightid.units import KT

STRONG = ("Cl_p", "Cl_beta", "Cl_da", "Cn_r", "Cn_beta", "Cn_dr", "Cy_beta", "Cy_dr")
RECORD_CHANNELS = ("t", "V", "alpha", "beta", "p", "q", "r", "pdot", "qdot", "rdot", "phi", "theta", "psi",
                   "ax", "ay", "az", "da", "dr", "de", "rho", "qbar", "h", "thrust")
#: The longitudinal design values the generator writes (tools/make_attas_xml.py), at every speed.
LONGITUDINAL_160 = {"CL_0": 0.25, "CL_alpha": 5.1, "CL_q": 6.0, "CL_de": 0.36, "CD_0": 0.038, "CD_alpha": 0.16,
                    "CD_alpha2": 1.75, "CD_de": 0.05, "Cm_0": 0.10, "Cm_alpha": -1.10, "Cm_q": -26.0, "Cm_de": -1.50}
#: The engines' thrust line: the ATTAS engine position with the two engines' y cancelling.
ENGINES = {"thrust_position": [-1.343, 0.0, -0.652], "thrust_inclination": 0.0}


def lateral(truth: dict) -> dict:
    return {k: truth[k] for k in LATERAL_PARAMETERS}


@pytest.fixture(scope="module")
def case5():
    return {kts: J.simulate_jsbsim(preset("case5"), kts) for kts in (160.0, 250.0)}


def trimmed_fdm(kts=160.0):
    fdm = J.new_fdm(1.0 / 125.0, [])
    J.trim_level_flight(fdm, kts, 16000.0)
    return fdm


# ---- the model and its one source of truth ---------------------------------------------------
def test_constants_from_xml_are_the_attas_and_what_jsbsim_flies():
    ac = J.aircraft_constants()
    for k in ("mass", "Ix", "Iy", "Iz", "Ixz", "S", "s", "cbar"):
        assert getattr(ac, k) == pytest.approx(getattr(ATTAS, k), rel=1e-9), k
    assert ac.moment_reference == (0.0, 0.0, 0.0)
    fdm = trimmed_fdm()
    assert fdm["inertia/mass-slugs"] * J.SLUG == pytest.approx(ac.mass, rel=1e-9)
    k = J.SLUG * J.FT**2
    assert fdm["inertia/ixx-slugs_ft2"] * k == pytest.approx(ac.Ix, rel=1e-7)
    assert fdm["inertia/izz-slugs_ft2"] * k == pytest.approx(ac.Iz, rel=1e-7)
    # JSBSim reports the tensor element, -Ixz
    assert -fdm["inertia/ixz-slugs_ft2"] * k == pytest.approx(ac.Ixz, rel=1e-7)
    assert fdm["metrics/bw-ft"] * J.FT == pytest.approx(2 * ac.s, rel=1e-8)


def test_truth_tables_are_the_papers_values():
    for kts, ref in ATTAS_REFERENCE_DERIVATIVES.items():
        assert lateral(J.truth_derivatives(kts)) == ref
    assert list(J.truth_derivatives(160.0)) == list(LATERAL_PARAMETERS + LONGITUDINAL_PARAMETERS)
    for kts in (120.0, 160.0, 205.0, 300.0):  # the longitudinal design does not change with speed
        assert {k: J.truth_derivatives(kts)[k] for k in LONGITUDINAL_PARAMETERS} == LONGITUDINAL_160
    # between and beyond the table points: linear, then constant, as the 3-DOF model's
    for kts in (130.0, 205.0, 300.0):
        t = J.truth_derivatives(kts)
        ref = attas_derivatives(kts)
        assert all(t[k] == pytest.approx(ref[k], abs=1e-12) for k in LATERAL_PARAMETERS)
    # and the running model evaluates exactly those tables
    fdm = trimmed_fdm(205.0)
    t = J.truth_derivatives(205.0)
    for k in LATERAL_PARAMETERS + LONGITUDINAL_PARAMETERS:
        assert fdm[f"aero/derivatives/{k}"] == pytest.approx(t[k], abs=1e-12), k


def test_generated_xml_is_up_to_date():
    import importlib.util

    spec = importlib.util.spec_from_file_location("make_attas_xml", J.aircraft_root().parent / "tools" / "make_attas_xml.py")
    if spec is None or not (J.aircraft_root().parent / "tools" / "make_attas_xml.py").exists():
        pytest.skip("generator not in this installation")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    assert mod.main(["--check"]) == 0


def test_moments_signs_and_half_span_scaling():
    """JSBSim's aerodynamic forces and moments equal qbar S (Cy ...), qbar S s (Cl ...), with the
    contract's signs: +da rolls left, +dr yaws the nose left and pushes the tail right."""
    fdm = trimmed_fdm()
    ref = ATTAS_REFERENCE_DERIVATIVES[160.0]
    s, S = ATTAS.s, ATTAS.S
    checked = 0
    for step in range(300):
        t = (step + 1) / 125.0
        fdm["fcs/aileron-cmd-rad"] = 0.03 if 0.1 < t < 1.0 else 0.0
        fdm["fcs/rudder-cmd-rad"] = 0.03 if 0.6 < t < 2.0 else 0.0
        fdm.run()
        if step == 20:  # aileron only so far: rolling left
            assert fdm["fcs/da-rad"] > 0.02 and fdm["velocities/p-rad_sec"] < 0
            assert fdm["moments/l-aero-lbsft"] < 0
        if step == 100:  # rudder deflected: yawing left, side force to the right
            assert fdm["fcs/dr-rad"] > 0.02 and fdm["moments/n-aero-lbsft"] < 0
            assert fdm["forces/fby-aero-lbs"] > 0
        if step % 25 == 0:
            V = fdm["velocities/vt-fps"] * J.FT
            qS = fdm["aero/qbar-psf"] * J.PSF * S
            x = {"beta": fdm["aero/beta-rad"], "p": fdm["velocities/p-rad_sec"] * s / V,
                 "r": fdm["velocities/r-rad_sec"] * s / V, "da": fdm["fcs/da-rad"], "dr": fdm["fcs/dr-rad"]}
            # the tables at this instant's equivalent airspeed (it drifts a little from 160 kn)
            d = J.truth_derivatives(fdm["velocities/ve-kts"])
            C = {c: sum(d[f"{c}_{k}"] * v for k, v in x.items()) for c in ("Cy", "Cl", "Cn")}
            assert fdm["forces/fby-aero-lbs"] * J.LBF == pytest.approx(qS * C["Cy"], rel=1e-6, abs=1e-6)
            assert fdm["moments/l-aero-lbsft"] * J.LBF * J.FT == pytest.approx(qS * s * C["Cl"], rel=1e-6, abs=1e-5)
            assert fdm["moments/n-aero-lbsft"] * J.LBF * J.FT == pytest.approx(qS * s * C["Cn"], rel=1e-6, abs=1e-5)
            checked += 1
    assert checked == 12 and abs(ref["Cl_da"]) > 0


def longitudinal_model(d: dict, alpha, qhat, de) -> dict:
    """CL, CD, Cm of the contract's longitudinal models with derivatives ``d``."""
    x = {"alpha": alpha, "alpha2": alpha * alpha, "q": qhat, "de": de}
    return {c: d[f"{c}_0"] + sum(d[f"{c}_{k}"] * x[k] for k in xs) for c, xs in LONGITUDINAL_MODELS.items()}


def test_lift_drag_and_pitching_moment_are_the_stability_axis_tables():
    """During an elevator 3-2-1-1 at 200 kn (between the table speeds), JSBSim's body-axis
    aerodynamic forces are exactly qbar S (CL sin(alpha) - CD cos(alpha), -(CL cos(alpha) +
    CD sin(alpha))) and its pitching moment qbar S cbar Cm, with CL, CD, Cm the contract's
    models of the truth tables at the instant's equivalent airspeed; the thrust acts along
    body x through the engines' line, above the CG: a nose-down moment -0.652 m x T."""
    fdm = J.new_fdm(1.0 / 125.0, [])
    J.trim_level_flight(fdm, 200.0, 16000.0)
    de_cmd = preset("elv3211").de
    c, S = ATTAS.cbar, ATTAS.S
    checked, de_seen = 0, []
    for step in range(1000):
        fdm["fcs/elevator-cmd-rad"] = float(de_cmd(np.array([(step + 1) / 125.0]))[0])
        fdm.run()
        de_seen.append(fdm["fcs/de-rad"])
        if step % 50:
            continue
        V, alpha = fdm["velocities/vt-fps"] * J.FT, fdm["aero/alpha-rad"]
        qS = fdm["aero/qbar-psf"] * J.PSF * S
        C = longitudinal_model(J.truth_derivatives(fdm["velocities/ve-kts"]), alpha,
                               fdm["velocities/q-aero-rad_sec"] * c / (2 * V), fdm["fcs/de-rad"])
        X = qS * (C["CL"] * math.sin(alpha) - C["CD"] * math.cos(alpha))
        Z = -qS * (C["CL"] * math.cos(alpha) + C["CD"] * math.sin(alpha))
        assert fdm["forces/fbx-aero-lbs"] * J.LBF == pytest.approx(X, rel=1e-6)
        assert fdm["forces/fbz-aero-lbs"] * J.LBF == pytest.approx(Z, rel=1e-6)
        assert fdm["moments/m-aero-lbsft"] * J.LBF * J.FT == pytest.approx(qS * c * C["Cm"], abs=1e-6 * qS * c)
        T = (fdm["propulsion/engine[0]/thrust-lbs"] + fdm["propulsion/engine[1]/thrust-lbs"]) * J.LBF
        assert fdm["forces/fbx-prop-lbs"] * J.LBF == pytest.approx(T, rel=1e-12)
        assert fdm["moments/m-prop-lbsft"] * J.LBF * J.FT == pytest.approx(-0.652 * T, rel=1e-8)
        checked += 1
    assert checked == 20 and np.ptp(de_seen) > math.radians(2.9)  # the 3-2-1-1 went through


@pytest.mark.parametrize("altitude_ft", [16000.0, 10000.0])
def test_trim_over_the_speed_range_and_the_thrust_balances_the_drag(altitude_ft):
    """Level trim from 140 to 260 kn: alpha within the linear range, the elevator within its
    travel, and the recorded thrust (positive) is the drag of the tables along the flight
    path, T cos(alpha + i) = D, and with the lift carries the weight. Measured at 16,000 ft:
    140 kn alpha 6.72 deg, de -1.74 deg, throttle 0.605, thrust 16.2 kN; 260 kn alpha -0.31 deg,
    de 3.73 deg, throttle 0.844, thrust 28.4 kN; T cos(alpha)/D = 1 to 1.4e-5."""
    seen = {}
    for kts in (140.0, 200.0, 260.0):
        rec = J.simulate_jsbsim(preset("elv3211"), kts, altitude_ft, duration=1.0)
        c, tr, eng = rec.meta["condition"], rec.meta["truth"], rec.meta["engines"]
        alpha, de, T = rec["alpha"][0], rec["de"][0], rec["thrust"][0]
        assert T > 5000.0 and T == pytest.approx(c["trim_thrust_N"], rel=1e-12)
        assert -0.05 < alpha < 0.15 and -0.2 < de < 0.2 and 0.3 < c["trim_throttle"] < 0.95
        qS = rec["qbar"][0] * ATTAS.S
        C = longitudinal_model(tr, alpha, 0.0, de)
        drag, lift = qS * C["CD"], qS * C["CL"]
        i = eng["thrust_inclination"]
        g = math.hypot(rec["ax"][0], rec["az"][0])  # level flight: the specific force is gravity's
        assert T * math.cos(alpha + i) == pytest.approx(drag, rel=1e-4)  # measured 1.4e-5 at most
        assert lift + T * math.sin(alpha + i) == pytest.approx(ATTAS.mass * g, rel=1e-6)  # measured 3e-9
        assert 9.75 < g < 9.78
        seen[kts] = (alpha, T)
    # slower flies at a higher angle of attack; faster needs more thrust
    assert seen[140.0][0] > seen[200.0][0] > seen[260.0][0] and seen[260.0][1] > seen[200.0][1]


# ---- records ---------------------------------------------------------------------------------
def test_record_channels_and_sidecar(case5):
    rec = case5[160.0]
    assert tuple(rec.data.columns) == RECORD_CHANNELS and set(RECORD_CHANNELS) <= set(CHANNELS)
    rec.check("ls")
    rec.check("reconstruct")
    assert rec.dt == pytest.approx(0.04) and rec.t[-1] == pytest.approx(20.0)
    m = rec.meta
    assert lateral(m["truth_at_trim"]) == ATTAS_REFERENCE_DERIVATIVES[160.0]
    # truth: the tables along the record's own EAS, which rises from 160.0 to 160.6 kn as the
    # banked aircraft sinks; the spread's ends are the tables at the ends of that range
    lo, hi = m["condition"]["speed_range_kts"]
    assert 159.99 < lo <= 160.0 and 160.3 < hi < 161.0
    for k in LATERAL_PARAMETERS:
        a, b = sorted((attas_derivatives(lo)[k], attas_derivatives(hi)[k]))
        assert m["truth_spread"][k] == [pytest.approx(a, abs=1e-12), pytest.approx(b, abs=1e-12)], k
        assert a - 1e-12 <= m["truth"][k] <= b + 1e-12, k
        assert m["truth"][k] == pytest.approx(ATTAS_REFERENCE_DERIVATIVES[160.0][k], rel=3e-3, abs=1e-5), k
    for k in LONGITUDINAL_160:  # constant in speed: the same all along
        assert m["truth"][k] == m["truth_at_trim"][k] and m["truth_spread"][k] == [m["truth"][k]] * 2, k
    assert m["aircraft"] == J.aircraft_constants().to_dict() and m["aircraft"]["cbar"] == 3.159
    assert m["engines"] == ENGINES
    assert m["sensors"] == {"accel_position": [0.0, 0.0, 0.0]}
    c = m["condition"]
    # EAS 160 kn: TAS = EAS sqrt(rho0/rho) with JSBSim's own density (its atmosphere differs
    # from flightid's ISA by about 2e-4 at 16,000 ft)
    assert c["V"] == pytest.approx(160.0 * KT * math.sqrt(1.225 / rec["rho"][0]), rel=1e-5)
    assert c["V"] == pytest.approx(true_airspeed(160.0, 16000.0), rel=5e-4)
    assert c["speed_kts"] == 160.0 and c["flap_deg"] == 1.0
    assert 0.06 < c["alpha"] < 0.1 and c["theta"] == pytest.approx(c["alpha"], abs=1e-6)
    assert m["simulation"]["integration_hz"] == 125.0
    # specific force at the CG in level flight: az ~ -g cos(theta), ax ~ g sin(theta)
    g = 9.76
    assert rec["az"][0] == pytest.approx(-g * math.cos(c["theta"]), abs=0.03)
    assert rec["ax"][0] == pytest.approx(g * math.sin(c["theta"]), abs=0.01)
    # surfaces: trim plus the manoeuvre through the actuators
    assert rec["de"][0] == pytest.approx(c["trim_de"]) and abs(rec["da"][0]) < 1e-12
    assert np.max(rec["da"]) == pytest.approx(2 * math.pi / 180, rel=1e-3)
    ex = m["excursion"]
    assert ex["left_linear_range"] is False and ex["reasons"] == []
    assert 1.0 < ex["peak_abs_beta_deg"] < 5.0 and ex["peak_abs_p"] == pytest.approx(np.max(np.abs(rec["p"])))


def test_record_round_trip_and_no_console_output(tmp_path, capfd):
    rec = J.simulate_jsbsim(preset("case1"), 160.0, duration=3.0, rate_hz=50.0)
    with pytest.raises(FlightIDError):
        J.simulate_jsbsim(preset("case1"), 60.0)
    out, err = capfd.readouterr()
    assert out == "" and err == ""
    assert rec.dt == pytest.approx(0.02) and rec.meta["simulation"]["integration_hz"] == 150.0
    rec.write(tmp_path / "j")
    back = FlightRecord.read(tmp_path / "j")
    assert np.allclose(back["p"], rec["p"], rtol=1e-10, atol=1e-14)
    assert back.meta["truth"] == rec.meta["truth"]


def test_noise_goes_through_the_sensor_model():
    rec = J.simulate_jsbsim(preset("case1"), 160.0, duration=5.0, noise_pct=1.0, seed=3)
    assert rec.meta["sensor_truth"]["noise_pct"] == 1.0
    clean = J.simulate_jsbsim(preset("case1"), 160.0, duration=5.0)
    assert not np.allclose(rec["p"], clean["p"]) and np.allclose(rec["q"], clean["q"])


# ---- equation-error recovery ------------------------------------------------------------------
def independent_fit(rec: FlightRecord) -> dict:
    """Equation error from the record's own channels, without the toolkit's coefficient code."""
    ac = rec.aircraft
    p, q, r, pd, rd = (rec[c] for c in ("p", "q", "r", "pdot", "rdot"))
    qS = rec["qbar"] * ac.S
    Y = {"Cy": ac.mass * rec["ay"] / qS,
         "Cl": (ac.Ix * pd - ac.Ixz * (rd + p * q) + (ac.Iz - ac.Iy) * q * r) / (qS * ac.s),
         "Cn": (ac.Iz * rd - ac.Ixz * (pd - q * r) + (ac.Iy - ac.Ix) * p * q) / (qS * ac.s)}
    X = np.column_stack([np.ones(len(p)), rec["beta"], p * ac.s / rec["V"], r * ac.s / rec["V"], rec["da"], rec["dr"]])
    out = {}
    for c, y in Y.items():
        theta = np.linalg.lstsq(X, y, rcond=None)[0]
        out.update({f"{c}_{x}": float(v) for x, v in zip(("0", "beta", "p", "r", "da", "dr"), theta)})
    return out


def assert_recovers(est: dict, truth: dict, strong_rel: float, weak_abs: float):
    for k in LATERAL_PARAMETERS:
        if k in STRONG:
            assert est[k] == pytest.approx(truth[k], rel=strong_rel), k
        else:
            assert est[k] == pytest.approx(truth[k], abs=weak_abs), k


@pytest.mark.parametrize("kts", [160.0, 250.0])
def test_equation_error_recovers_the_tables(case5, kts, tmp_path):
    """Noiseless case 5: measured errors are below 0.1 % (strong) and 5e-4 (others); the issue
    asks for 3 % and 0.01; asserted here with margin at 1 % and 0.003."""
    rec = case5[kts]
    truth = ATTAS_REFERENCE_DERIVATIVES[kts]
    rec.write(tmp_path / "j")
    assert_recovers(independent_fit(FlightRecord.read(tmp_path / "j")), truth, 0.01, 0.003)
    from flightid.estimators.least_squares import LeastSquares

    est = LeastSquares().fit(rec)
    assert_recovers(est.values(), truth, 0.01, 0.003)


def independent_longitudinal_fit(rec: FlightRecord) -> dict:
    """Equation error on the longitudinal axis from the record's own channels and sidecar,
    without the toolkit's coefficient code: thrust along its line removed, stability axes."""
    ac, eng = rec.aircraft, rec.meta["engines"]
    x, _, z = eng["thrust_position"]
    i = eng["thrust_inclination"]
    T = rec["thrust"]
    Tx, Tz = T * np.cos(i), -T * np.sin(i)
    alpha, V, qS = rec["alpha"], rec["V"], rec["qbar"] * ac.S
    CX, CZ = (ac.mass * rec["ax"] - Tx) / qS, (ac.mass * rec["az"] - Tz) / qS
    p, q, r = rec["p"], rec["q"], rec["r"]
    M = ac.Iy * rec["qdot"] + (ac.Ix - ac.Iz) * p * r + ac.Ixz * (p * p - r * r) - (z * Tx - x * Tz)
    Y = {"CL": CX * np.sin(alpha) - CZ * np.cos(alpha), "CD": -CX * np.cos(alpha) - CZ * np.sin(alpha),
         "Cm": M / (qS * ac.cbar)}
    x_of = {"alpha": alpha, "alpha2": alpha**2, "q": q * ac.cbar / (2 * V), "de": rec["de"]}
    out = {}
    for c, xs in LONGITUDINAL_MODELS.items():
        X = np.column_stack([np.ones(len(alpha))] + [x_of[k] for k in xs])
        theta = np.linalg.lstsq(X, Y[c], rcond=None)[0]
        out.update({f"{c}_{k}": float(v) for k, v in zip(("0",) + xs, theta)})
    return out


@pytest.mark.parametrize("kts", [160.0, 220.0])
def test_equation_error_recovers_the_longitudinal_tables(kts, tmp_path):
    """Noiseless elevator 3-2-1-1, fitted from the CSV and sidecar alone. Measured errors at
    both speeds: CL_q and Cm_q 0.0014 %, the others below 0.0003 %, the drag's below 1e-6 %.
    The issue asks for 3 % on the strong ones; asserted at 0.01 % (all)."""
    rec = J.simulate_jsbsim(preset("elv3211"), kts)
    rec.write(tmp_path / "elv")
    back = FlightRecord.read(tmp_path / "elv")
    truth = back.meta["truth"]
    est = independent_longitudinal_fit(back)
    assert set(est) == set(LONGITUDINAL_PARAMETERS)
    for k in LONGITUDINAL_PARAMETERS:
        assert est[k] == pytest.approx(truth[k], rel=1e-4), (k, est[k], truth[k])
    assert back.meta["excursion"]["left_linear_range"] is False
    # the thrust matters: ignoring it is far off in CD_0 (measured 0.061 at 160 kn) and its
    # moment in Cm_0 (0.013: 0.652 m x 16 kN over qbar S cbar)
    wrong = independent_longitudinal_fit(back.with_channels(thrust=np.zeros(len(back))))
    assert abs(wrong["CD_0"] - truth["CD_0"]) > 0.5 * truth["CD_0"] and abs(wrong["Cm_0"] - truth["Cm_0"]) > 0.005


def test_the_3dof_model_ignores_the_elevator():
    """The 3-DOF lateral model freezes the longitudinal motion: an elevator manoeuvre flies
    as no input at all, says so (a warning), and its record shows it (de 0, no motion)."""
    from flightid.simulation.lateral import simulate_lateral

    with pytest.warns(UserWarning, match="no elevator"):
        rec = simulate_lateral(preset("elv3211"), 160.0)
    assert np.all(rec["de"] == 0.0) and np.all(rec["p"] == 0.0) and np.all(rec["q"] == 0.0)


# ---- against the 3-DOF model ---------------------------------------------------------------------
def nrms(a, b):
    return float(np.sqrt(np.mean((a - b) ** 2)) / np.sqrt(np.mean(b**2)))


@pytest.mark.parametrize("kts, limits", [(160.0, {"p": 0.015, "r": 0.05, "beta": 0.03}),
                                         (250.0, {"p": 0.008, "r": 0.02, "beta": 0.015})])
def test_small_inputs_agree_with_the_3dof_model(kts, limits):
    """p, r, beta of JSBSim and of the paper's 3-DOF model fed the same surface positions,
    derivatives, aircraft and condition: normalised RMS difference rms(x6 - x3)/rms(x3).
    Measured: 160 kn p 0.0055, r 0.033, beta 0.016 (mostly the 3-DOF's phidot = p, which drops
    r tan(theta) at theta = 4.5 deg); 250 kn p 0.0026, r 0.0094, beta 0.0074."""
    from flightid.simulation.lateral import simulate_lateral

    rate = 125.0  # one sample per integration step: the 3-DOF sees the surfaces JSBSim flew
    jrec = J.simulate_jsbsim(preset("case5"), kts, rate_hz=rate, integration_hz=rate)
    m = replay(jrec, "case5 surfaces")
    lrec = simulate_lateral(m, kts, 16000.0, derivatives=jrec.meta["truth_at_trim"], aircraft=J.aircraft_constants(),
                            rate_hz=rate, integration_hz=rate)
    n = min(len(lrec), len(jrec))
    got = {ch: nrms(jrec[ch][:n], lrec[ch][:n]) for ch in limits}
    assert all(got[ch] < limits[ch] for ch in limits), got
    # and the comparison can tell a wrong sign: flipping Cn_dr in the 3-DOF is far off
    wrong = dict(jrec.meta["truth_at_trim"], Cn_dr=-jrec.meta["truth_at_trim"]["Cn_dr"])
    lbad = simulate_lateral(m, kts, 16000.0, derivatives=wrong, aircraft=J.aircraft_constants(),
                            rate_hz=rate, integration_hz=rate)
    assert nrms(jrec["r"][:n], lbad["r"][:n]) > 0.5


# ---- the edges -------------------------------------------------------------------------------------
def test_large_inputs_fly_and_say_they_left_the_linear_range():
    m = preset("case5")
    m.da, m.dr = m.da * 5.0, m.dr * 5.0  # 10 deg 3-2-1-1s
    rec = J.simulate_jsbsim(m, 160.0)
    rec.check("ls")
    ex = rec.meta["excursion"]
    assert ex["left_linear_range"] is True
    assert ex["peak_abs_beta_deg"] > 10.0 and any("beta" in r for r in ex["reasons"])
    assert ex["peak_abs_beta"] == pytest.approx(np.max(np.abs(rec["beta"])))
    # beyond 5 deg the sideslip terms fall off: least squares now sees a weaker Cn_beta
    fit = independent_fit(rec)
    assert fit["Cn_beta"] < 0.97 * rec.meta["truth_at_trim"]["Cn_beta"]
    # and the flight sped up by 11 m/s (EAS 160 -> 178 kn): four tables vary by more than 5 %
    # over it and are withheld from the truth; Cn_beta's (0.281 -> 0.284) is not
    assert rec.meta["truth_withheld"] == ["Cy_p", "Cy_r", "Cy_da", "Cn_p"]
    assert "Cn_p" not in rec.meta["truth"] and rec.meta["truth"]["Cn_beta"] == pytest.approx(0.2825, abs=1e-3)


def test_a_drifting_flight_says_it_left_its_trim_and_withholds_the_truth_that_drifted():
    """Case 5 flown for 480 s spirals down: measured 3,809 m lower, 37 m/s faster, 60 deg of
    bank, EAS 160 -> 248 kn. Ten lateral tables vary by more than 5 % over that range (Cn_p by
    88 %): the sidecar withholds them from 'truth' and gives their range and trim values."""
    rec = J.simulate_jsbsim(preset("case5"), 160.0, duration=480.0)
    ex, m = rec.meta["excursion"], rec.meta
    assert rec["h"][0] - np.min(rec["h"]) > 3500.0 and np.max(rec["V"]) - rec["V"][0] > 30.0
    assert ex["peak_abs_phi_deg"] > 55.0 and ex["peak_abs_beta_deg"] < J.LINEAR_BETA_DEG
    assert ex["left_linear_range"] is True
    said = " ".join(ex["reasons"])
    for word in ("true airspeed changes by", "altitude changes by", "|phi| reaches"):
        assert word in said, (word, said)
    assert lateral(m["truth_at_trim"]) == ATTAS_REFERENCE_DERIVATIVES[160.0]
    lo, hi = m["condition"]["speed_range_kts"]
    assert 240.0 < hi < 250.0
    assert m["truth_spread"]["Cn_p"] == [pytest.approx(attas_derivatives(lo)["Cn_p"]),
                                         pytest.approx(attas_derivatives(hi)["Cn_p"])]
    assert len(m["truth_withheld"]) == 10 and {"Cn_p", "Cy_da", "Cn_r", "Cl_r"} <= set(m["truth_withheld"])
    assert not set(m["truth_withheld"]) & set(m["truth"])
    for k in ("Cl_p", "Cl_da", "Cn_dr", "Cy_beta"):  # within 5 % over the record: still stated
        a, b = sorted(m["truth_spread"][k])
        assert a <= m["truth"][k] <= b and (b - a) / abs(m["truth"][k]) < J.TRUTH_SPREAD_TOLERANCE, k
    assert {k: m["truth"][k] for k in LONGITUDINAL_160} == LONGITUDINAL_160  # constant in speed


@pytest.mark.parametrize("kts, why", [(60.0, "angle of attack"), (400.0, "throttle")])
def test_impossible_condition_is_a_one_line_trim_error(kts, why):
    with pytest.raises(FlightIDError) as info:
        J.simulate_jsbsim(preset("case5"), kts, 16000.0)
    msg = str(info.value)
    assert msg.startswith(f"trim failed at {kts:g} kn, 16000 ft: ") and why in msg and "\n" not in msg


def test_bad_arguments():
    for kw in ({"rate_hz": 0.0}, {"integration_hz": 10.0}, {"duration": -1.0}, {"altitude_ft": 90000.0}):
        with pytest.raises(FlightIDError):
            J.simulate_jsbsim(preset("case1"), 160.0, **kw)


def test_loads_from_the_wheel_layout(tmp_path, monkeypatch):
    """In a wheel the model is flightid/_aircraft/ATTAS: aircraft_root finds it there and
    JSBSim flies from that copy alone."""
    pkg = tmp_path / "site" / "flightid"
    pkg.mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    shutil.copytree(J.aircraft_root() / "ATTAS", pkg / "_aircraft" / "ATTAS")
    monkeypatch.setattr(jsbsim_model, "PACKAGE_DIR", pkg)
    assert J.aircraft_root() == (pkg / "_aircraft").resolve()
    rec = J.simulate_jsbsim(preset("case1"), 160.0, duration=2.0)
    assert lateral(rec.meta["truth_at_trim"]) == ATTAS_REFERENCE_DERIVATIVES[160.0]
    shutil.rmtree(pkg / "_aircraft")
    with pytest.raises(FlightIDError, match="not found"):
        J.aircraft_root()


def test_thirty_seconds_in_well_under_two_seconds():
    m = preset("case5")
    J.simulate_jsbsim(m, 160.0, duration=2.0)  # warm the imports
    t0 = time.perf_counter()
    rec = J.simulate_jsbsim(m, 160.0, duration=30.0)
    elapsed = time.perf_counter() - t0
    assert len(rec) == 751 and elapsed < 1.0, elapsed  # measured 0.13 s alone on one core
