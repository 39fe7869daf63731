"""Output-error maximum likelihood: recovery, Cramer-Rao consistency, identifiability, real data.

The noisy checks use a record from an independent simulator written here (scipy solve_ivp of
the lateral equations with Euler kinematics, a time-varying longitudinal motion and sensors
away from the CG) for an aircraft the project has never seen.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from scipy.integrate import solve_ivp

from flightid.aircraft import AircraftConstants
from flightid.errors import FlightIDError
from flightid.estimators import make_estimator
from flightid.estimators.output_error import OutputError, simulate_outputs
from flightid.manoeuvres import DEG, Manoeuvre, combination, multistep
from flightid.records import LATERAL_PARAMETERS, FlightRecord
from flightid.noise import add_noise
from flightid.simulation.lateral import simulate_lateral

SHARED = Path(__file__).resolve().parents[1].parent / "shared"
ATTAS_MAT = SHARED / "reference" / "attas" / "fAttasAilRud1.mat"

# ---------------------------------------------------------------------------------------------
# An independent simulator: a light business jet, never seen by the project
# ---------------------------------------------------------------------------------------------
JET = AircraftConstants(name="test-jet", mass=9200.0, Ix=42000.0, Iy=81000.0, Iz=115000.0, Ixz=2600.0,
                        S=34.0, s=7.9, cbar=2.4, moment_reference=(0.15, 0.02, -0.25))
JET_TRUTH = {
    "Cy_0": 0.006, "Cy_beta": -0.88, "Cy_p": 0.12, "Cy_r": 0.62, "Cy_da": 0.03, "Cy_dr": 0.17,
    "Cl_0": -0.003, "Cl_beta": -0.095, "Cl_p": -0.82, "Cl_r": 0.28, "Cl_da": -0.21, "Cl_dr": 0.028,
    "Cn_0": 0.002, "Cn_beta": 0.19, "Cn_p": -0.07, "Cn_r": -0.38, "Cn_da": -0.012, "Cn_dr": -0.125,
}
JET_ACCEL = np.array([0.9, -0.35, 0.25])
JET_FLOW = np.array([6.8, 0.1, -0.3])
STRONG = ("Cy_beta", "Cy_dr", "Cl_beta", "Cl_p", "Cl_r", "Cl_da", "Cn_beta", "Cn_r", "Cn_dr")


def _longitudinal(t):
    """Prescribed longitudinal motion (slow deceleration, a gentle pitch oscillation):
    u, w, q, theta and the rates udot, wdot."""
    Vl, Vd = 128.0 - 0.06 * t, -0.06
    alpha, ad = 0.055 + 0.004 * math.sin(0.35 * t), 0.004 * 0.35 * math.cos(0.35 * t)
    theta = 0.065 + 0.012 * math.sin(0.25 * t)
    q = 0.012 * 0.25 * math.cos(0.25 * t)
    ca, sa = math.cos(alpha), math.sin(alpha)
    return Vl * ca, Vl * sa, q, theta, Vd * ca - Vl * sa * ad, Vd * sa + Vl * ca * ad


def jet_record(manoeuvre: Manoeuvre, truth=JET_TRUTH, rate_hz=25.0, duration=30.0, noise_pct=0.0, seed=0):
    """Fly the jet with solve_ivp; write every channel the contract knows, sensors where they are."""
    ac, g, rho = JET, 9.80665, 0.905
    C = np.array([[truth[f"{c}_{k}"] for k in ("0", "beta", "p", "r", "da", "dr")] for c in ("Cy", "Cl", "Cn")])
    xP, yP, zP = ac.moment_reference
    det = ac.Ix * ac.Iz - ac.Ixz ** 2
    # the inputs are piecewise linear with corners on a 100 Hz grid: interpolation there is exact
    fine = 0.01
    grid = np.arange(int(round(duration / fine)) + 2) * fine
    ctl = manoeuvre.evaluate(grid)
    DA, DR = ctl["da"], ctl["dr"]

    def inputs(t):
        i = min(int(t / fine), len(grid) - 2)
        f = t / fine - i
        return DA[i] + f * (DA[i + 1] - DA[i]), DR[i] + f * (DR[i + 1] - DR[i])

    def forces(t, x):
        v, p, r, phi = x
        u, w, q, theta, ud, wd = _longitudinal(t)
        da, dr = inputs(t)
        V = math.sqrt(u * u + v * v + w * w)
        beta = math.asin(v / V)
        qS = 0.5 * rho * V * V * ac.S
        Cy, Cl, Cn = C @ np.array([1.0, beta, p * ac.s / V, r * ac.s / V, da, dr])
        # longitudinal specific forces that keep u, w on their prescribed paths
        fx = ud - r * v + q * w + g * math.sin(theta)
        fz = wd - q * u + p * v - g * math.cos(theta) * math.cos(phi)
        Y = qS * Cy
        # moments about the CG from those about the reference point: M_cg = M_ref + r_ref x F
        L = qS * ac.s * Cl + yP * ac.mass * fz - zP * Y
        N = qS * ac.s * Cn + xP * Y - yP * ac.mass * fx
        Lg = L + (ac.Iy - ac.Iz) * q * r + ac.Ixz * p * q
        Ng = N + (ac.Ix - ac.Iy) * p * q - ac.Ixz * q * r
        pdot = (ac.Iz * Lg + ac.Ixz * Ng) / det
        rdot = (ac.Ix * Ng + ac.Ixz * Lg) / det
        vdot = p * w - r * u + g * math.cos(theta) * math.sin(phi) + Y / ac.mass
        phidot = p + math.tan(theta) * (q * math.sin(phi) + r * math.cos(phi))
        return (vdot, pdot, rdot, phidot), dict(fx=fx, fy=Y / ac.mass, fz=fz, u=u, w=w, q=q, theta=theta, V=V,
                                                da=da, dr=dr, pdot=pdot, rdot=rdot)

    t = np.arange(int(round(duration * rate_hz)) + 1) / rate_hz
    x0 = [0.4, 0.002, -0.001, 0.01]
    sol = solve_ivp(lambda tt, x: forces(tt, x)[0], (0, t[-1]), x0, t_eval=t, method="DOP853", rtol=1e-11,
                    atol=1e-13)
    rows = []
    for k, tk in enumerate(t):
        x = sol.y[:, k]
        f = forces(tk, x)[1]
        v, p, r, phi = x
        om = np.array([p, f["q"], r])
        omd = np.array([f["pdot"], 0.0, f["rdot"]])
        a_s = np.array([f["fx"], f["fy"], f["fz"]]) + np.cross(omd, JET_ACCEL) + np.cross(om, np.cross(om, JET_ACCEL))
        vel_s = np.array([f["u"], v, f["w"]]) + np.cross(om, JET_FLOW)
        # V, alpha and beta as the nose-boom sensors see them (CONVENTIONS: flow_position)
        rows.append({"t": tk, "V": float(np.linalg.norm(vel_s)), "alpha": math.atan2(vel_s[2], vel_s[0]),
                     "beta": math.asin(vel_s[1] / np.linalg.norm(vel_s)), "p": p, "q": f["q"], "r": r,
                     "pdot": f["pdot"], "rdot": f["rdot"], "phi": phi, "theta": f["theta"],
                     "ax": a_s[0], "ay": a_s[1], "az": a_s[2], "da": f["da"], "dr": f["dr"], "rho": rho})
    meta = {"aircraft": ac.to_dict(), "sensors": {"accel_position": JET_ACCEL.tolist(), "flow_position": JET_FLOW.tolist()},
            "source": "test_output_error independent solve_ivp simulator", "truth": dict(truth)}
    rec = FlightRecord(pd.DataFrame(rows), meta, "jet")
    return add_noise(rec, noise_pct, seed) if noise_pct else rec


def jet_manoeuvre() -> Manoeuvre:
    """Aileron 3-2-1-1, rudder 3-2-1-1, aileron doublet; ramps whose corners fall on the samples."""
    da = multistep("3-2-1-1", 0.8, 3 * DEG, 1.0, rise_time=0.2) + multistep((1, 1), 1.2, 2 * DEG, 19.0, rise_time=0.2)
    dr = multistep("3-2-1-1", 0.8, 3 * DEG, 10.0, rise_time=0.2)
    return combination(da=da, dr=dr, duration=30.0, name="jet-ail-rud")


@pytest.fixture(scope="module")
def jet_noisy():
    rec = jet_record(jet_manoeuvre(), noise_pct=2.0, seed=3)
    return rec, OutputError().fit(rec)


def _rel_errors(est, truth):
    return {p: abs(est.value(p) - truth[p]) / max(abs(truth[p]), 1e-2) for p in LATERAL_PARAMETERS}


# ---------------------------------------------------------------------------------------------
def test_model_rates_are_the_simulators_physics():
    from flightid.models.lateral import NO_TERMS, model_rates
    from flightid.simulation.lateral import derivative_matrix, lateral_rates

    rng = np.random.default_rng(0)
    D = derivative_matrix({p: rng.normal(0, 0.3) for p in LATERAL_PARAMETERS})
    ac = JET
    c = np.array([ac.mass, ac.Ix, ac.Iy, ac.Iz, ac.Ixz, ac.S, ac.s] + [0.0] * 9)
    for _ in range(5):
        v, p, r, phi, da, dr = rng.normal(0, [3, 0.1, 0.1, 0.3, 0.03, 0.03])
        u, w, theta, rho = 110.0, 7.0, 0.07, 0.8
        ref = lateral_rates(v, p, r, phi, da, dr, 0.0, u, w, theta, rho, D, np.zeros((3, 5)), ac.mass, ac.Ix, ac.Iz,
                            ac.Ixz, ac.S, ac.s)
        got = model_rates(v, p, r, phi, da, dr, u, w, 0.0, math.cos(theta), math.tan(theta), rho, 0.0, -9.8, D, c, False,
                          NO_TERMS)
        np.testing.assert_allclose(got[:3], ref[:3], rtol=1e-12, atol=1e-14)
        assert got[3] == p


def test_noiseless_3dof_recovered_to_1e4():
    # ramped 3-2-1-1 inputs with corners on the 25 Hz samples: the record's samples describe
    # the input exactly, so the model class contains the simulator
    a = multistep("3-2-1-1", 0.72, 2 * DEG, 1.0, rise_time=0.2)
    m = combination(da=a, dr=multistep("3-2-1-1", 0.72, 2 * DEG, 7.04, rise_time=0.2), duration=20.0, name="ramped")
    rec = simulate_lateral(m)
    est = OutputError().fit(rec)
    assert est.diagnostics["converged"]
    err = _rel_errors(est, rec.meta["truth"])
    assert max(err.values()) < 1e-4, err
    assert all(est.identifiable(p) for p in LATERAL_PARAMETERS)


def test_independent_simulator_noiseless_recovered(  ):
    rec = jet_record(jet_manoeuvre())
    est = OutputError().fit(rec)
    err = _rel_errors(est, JET_TRUTH)
    assert max(err.values()) < 1e-3, err


def test_independent_simulator_2pct_noise_within_3_cramer_rao(jet_noisy):
    rec, est = jet_noisy
    assert est.diagnostics["converged"]
    for p in LATERAL_PARAMETERS:
        std = est.std(p)
        assert std is not None and std > 0, p
        assert abs(est.value(p) - JET_TRUTH[p]) < 3 * std, (p, est.value(p), JET_TRUTH[p], std)
    for p in STRONG:
        assert est.std(p) < 0.05 * abs(JET_TRUTH[p]), (p, est.std(p))
    fit = est.diagnostics["outputs_fit"]
    assert set(fit) == {"beta", "p", "r", "phi", "ay", "pdot", "rdot"}
    assert fit["p"]["R2"] > 0.99 and fit["p"]["theil_u"] < 0.05
    # the noise estimate is the noise that was added
    for ch, s in rec.meta["sensor_truth"]["noise_std"].items():
        assert est.diagnostics["noise_covariance"]["std"][ch] == pytest.approx(s, rel=0.1), ch


def test_simulate_outputs_reproduces_the_fit(jet_noisy):
    rec, est = jet_noisy
    sim = simulate_outputs(est, rec)
    assert list(sim.columns) == ["t", "beta", "p", "r", "phi", "ay", "pdot", "rdot"]
    noise = rec.meta["sensor_truth"]["noise_std"]
    for ch in ("beta", "p", "r", "phi", "ay"):
        res = rec[ch] - sim[ch].to_numpy()
        assert np.std(res) == pytest.approx(noise[ch], rel=0.1), ch
        # residual_std is the rms residual (flightid.statistics)
        assert np.sqrt(np.mean(res ** 2)) == pytest.approx(est.diagnostics["outputs_fit"][ch]["residual_std"], rel=1e-6)


@pytest.mark.slow
def test_monte_carlo_spread_matches_cramer_rao():
    """A few runs; the full study is tools/montecarlo_oem.py."""
    clean = jet_record(jet_manoeuvre())
    runs = [OutputError().fit(add_noise(clean, 2.0, seed)) for seed in range(100, 108)]
    values = np.array([[e.value(p) for p in LATERAL_PARAMETERS] for e in runs])
    crb = np.array([[e.diagnostics["cramer_rao_std"][p] for p in LATERAL_PARAMETERS] for e in runs]).mean(axis=0)
    ratio = values.std(axis=0, ddof=1) / crb
    pooled = math.sqrt(np.mean(ratio ** 2))
    assert 0.5 < pooled < 2.0, dict(zip(LATERAL_PARAMETERS, ratio.round(2)))
    assert np.all((ratio > 0.33) & (ratio < 3.0)), dict(zip(LATERAL_PARAMETERS, ratio.round(2)))
    z = (values - np.array([JET_TRUTH[p] for p in LATERAL_PARAMETERS])) / crb
    assert 0.5 < math.sqrt(np.mean(z ** 2)) < 2.0


def test_no_excitation_is_diagnosed_not_estimated():
    rec = simulate_lateral(Manoeuvre(duration=10.0, name="no-input"))
    est = OutputError().fit(rec)
    unident = est.diagnostics["unidentifiable"]
    for c in ("Cy", "Cl", "Cn"):
        for x in ("beta", "p", "r", "da", "dr"):
            name = f"{c}_{x}"
            assert name in unident and not est.identifiable(name) and est.std(name) is None
    assert any("not excited" in w for w in est.warnings)


def test_identical_aileron_and_rudder_give_the_combination():
    # the paper's case 4 (identical 3-2-1-1 on both), with ramps on the samples
    s = multistep("3-2-1-1", 0.72, 2 * DEG, 1.0, rise_time=0.2)
    rec = simulate_lateral(combination(da=s, dr=s, duration=15.0, name="case4-ramped"), noise_pct=1.0, seed=2)
    truth = rec.meta["truth"]
    est = OutputError().fit(rec)
    for c in ("Cy", "Cl", "Cn"):
        for x in ("da", "dr"):
            assert not est.identifiable(f"{c}_{x}")
            assert f"{c}_{x}" in est.diagnostics["unidentifiable"]
        combo = est.diagnostics["combinations"][f"{c}_da + {c}_dr"]
        assert combo["value"] == pytest.approx(truth[f"{c}_da"] + truth[f"{c}_dr"], abs=4 * combo["std"] + 1e-4)
    assert est.identifiable("Cl_p") and est.std("Cl_p") < 0.05 * abs(truth["Cl_p"])


def test_fixed_parameters_and_start_options(tmp_path):
    rec = jet_record(jet_manoeuvre(), noise_pct=1.0, seed=5)
    est = OutputError(fix={"Cn_da": -0.012, "Cy_p": 0.12}, start={"Cl_p": -0.5}).fit(rec)
    assert est.value("Cn_da") == -0.012 and est.parameters["Cn_da"]["fixed"] and est.std("Cn_da") is None
    assert abs(est.value("Cl_p") - JET_TRUTH["Cl_p"]) < 3 * est.std("Cl_p")
    path = est.write(tmp_path / "start.json")
    again = OutputError(start=str(path)).fit(rec)
    assert again.value("Cl_p") == pytest.approx(est.value("Cl_p"), abs=3 * est.std("Cl_p"))
    with pytest.raises(FlightIDError, match="cannot fix 'Cl_q'"):
        OutputError(fix={"Cl_q": 0.0}).fit(rec)
    with pytest.raises(FlightIDError, match="start"):
        OutputError(start=42).fit(rec)
    with pytest.raises(FlightIDError, match="cannot fix 'Cl_q'"):  # before any fit
        make_estimator("oem", fix={"Cl_q": 0.0})
    for bad, words in (({"max_iterations": 0}, "max_iterations"), ({"tolerance": -1.0}, "tolerance"),
                       ({"kinematics": "exact"}, "kinematics"), ({"outputs": ["beta", "qq"]}, "unknown output 'qq'"),
                       ({"noise_covariance": "block"}, "noise_covariance")):
        with pytest.raises(FlightIDError, match=words):
            make_estimator("oem", **bad)


# ---------------------------------------------------------------------------------------------
def attas_records():
    """Aileron and rudder parts of fAttasAilRud1 through the project's importer."""
    from flightid.importers import import_file

    return import_file(ATTAS_MAT, format="attas")


@pytest.mark.slow
@pytest.mark.skipif(not ATTAS_MAT.exists(), reason=f"ATTAS reference data not found at {ATTAS_MAT}")
def test_attas_real_data_converges_from_least_squares():
    recs = attas_records()
    est = OutputError().fit(recs)
    assert est.diagnostics["converged"], est.diagnostics["divergence"]
    fit = est.diagnostics["outputs_fit"]
    for ch in ("p", "r", "phi", "beta"):
        assert fit[ch]["R2"] > 0.9, (ch, fit[ch])
    for p, lo, hi in (("Cl_p", -1.3, -0.6), ("Cl_da", -0.35, -0.15), ("Cn_beta", 0.1, 0.4), ("Cn_dr", -0.25, -0.1)):
        assert lo < est.value(p) < hi, (p, est.value(p))
