"""The 3-DOF lateral simulator against an independent integration and against flight mechanics."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.linalg import logm

from flightid.aircraft import ATTAS, AircraftConstants, attas_derivatives
from flightid.errors import FlightIDError
from flightid.manoeuvres import DEG, Manoeuvre, Signal, preset
from flightid.records import CHANNELS, LATERAL_PARAMETERS
from flightid.simulation.lateral import simulate_lateral

G = 9.80665


def smooth_manoeuvre(duration=12.0):
    """Gaussian aileron and rudder pulses: smooth, so the fixed-step RK4 error is tiny."""
    da = Signal(lambda t: 2 * DEG * np.exp(-((t - 2.0) / 0.6) ** 2), 5.0, "gauss da")
    dr = Signal(lambda t: -1.5 * DEG * np.exp(-((t - 5.0) / 0.8) ** 2), 8.0, "gauss dr")
    return Manoeuvre(da, dr, duration=duration, name="smooth")


def rhs_independent(t, x, c, der, u, w, theta, rho, da_f, dr_f):
    """Paper eqs. 1a-1d and 2a-2c, written here from the paper, not from flightid."""
    v, p, r, phi, psi = x
    V = math.sqrt(u * u + v * v + w * w)
    beta = math.asin(v / V)
    qbar = 0.5 * rho * V * V
    da, dr = float(da_f(t)), float(dr_f(t))
    ps, rs = p * c.s / V, r * c.s / V

    def coef(C):
        return (der[f"{C}_0"] + der[f"{C}_beta"] * beta + der[f"{C}_p"] * ps + der[f"{C}_r"] * rs
                + der[f"{C}_da"] * da + der[f"{C}_dr"] * dr)

    Cy, Cl, Cn = coef("Cy"), coef("Cl"), coef("Cn")
    vdot = -r * u + p * w + G * math.cos(theta) * math.sin(phi) + qbar * c.S * Cy / c.mass
    det = c.Ix * c.Iz - c.Ixz ** 2
    pdot = qbar * c.S * c.s * (c.Iz * Cl + c.Ixz * Cn) / det
    rdot = qbar * c.S * c.s * (c.Ix * Cn + c.Ixz * Cl) / det
    return [vdot, pdot, rdot, p, r * math.cos(phi) / math.cos(theta)], (Cy, Cl, Cn, qbar)


def isa_rho(h):
    return 1.225 * (1 - 0.0065 * h / 288.15) ** 4.2559


def test_simulator_matches_independent_solve_ivp():
    man = smooth_manoeuvre()
    der = attas_derivatives(160.0)
    rec = simulate_lateral(man, speed_kts=160.0, altitude_ft=16000.0, rate_hz=25.0, integration_hz=100.0,
                           input_hold="exact")
    # Flight condition: ISA density and TAS from EAS, computed independently.
    rho = isa_rho(16000 * 0.3048)
    assert rec["rho"][0] == pytest.approx(rho, rel=2e-4)
    assert rec["V"][0] == pytest.approx(160 * 0.514444 * math.sqrt(1.225 / rho), rel=2e-4)
    V0, alpha, theta, rho = rec["V"][0], rec["alpha"][0], rec["theta"][0], rec["rho"][0]
    u, w = V0 * math.cos(alpha), V0 * math.sin(alpha)
    args = (ATTAS, der, u, w, theta, rho, man.da, man.dr)
    t = rec.t
    sol = solve_ivp(lambda tt, x: rhs_independent(tt, x, *args)[0], (0, t[-1]), np.zeros(5),
                    method="DOP853", t_eval=t, rtol=1e-10, atol=1e-13)
    assert sol.success
    v, p, r, phi, psi = sol.y
    V = np.sqrt(u * u + v * v + w * w)
    ref = {"beta": np.arcsin(v / V), "p": p, "r": r, "phi": phi, "psi": psi, "V": V}
    # Metric: max over the record of |sim - independent|, relative to the channel's peak.
    for ch, x in ref.items():
        scale = np.max(np.abs(x)) if ch != "V" else V0
        err = np.max(np.abs(rec[ch] - x)) / scale
        assert err < 1e-8, (ch, err)  # measured <= 1.3e-9 (RK4 at 100 Hz)
    # Recorded accelerations and specific force equal the model's right-hand side at the states.
    outs = [rhs_independent(tk, sol.y[:, k], *args) for k, tk in enumerate(t)]
    pdot = np.array([o[0][1] for o in outs])
    rdot = np.array([o[0][2] for o in outs])
    ay = np.array([o[1][3] * ATTAS.S * o[1][0] / ATTAS.mass for o in outs])
    for ch, x in (("pdot", pdot), ("rdot", rdot), ("ay", ay)):
        err = np.max(np.abs(rec[ch] - x)) / np.max(np.abs(x))
        assert err < 1e-6, (ch, err)
    np.testing.assert_allclose(rec["da"], man.da(t), atol=1e-12)
    np.testing.assert_allclose(rec["dr"], man.dr(t), atol=1e-12)
    # ay is specific force: ay = vdot + r u - p w - g cos(theta) sin(phi)
    vdot = np.array([o[0][0] for o in outs])
    np.testing.assert_allclose(rec["ay"], vdot + r * u - p * w - G * math.cos(theta) * np.sin(phi),
                               atol=1e-6 * np.max(np.abs(ay)))


def test_step_inputs_match_piecewise_solve_ivp():
    """Case 5's 3-2-1-1 steps: solve_ivp restarted at every input edge (no integration across
    a jump) against the fixed-step RK4, whose edges fall on its 100 Hz grid."""
    man = preset("case5")
    der = attas_derivatives(160.0)
    rec = simulate_lateral(man, input_hold="exact")
    V0, alpha, theta, rho = rec["V"][0], rec["alpha"][0], rec["theta"][0], rec["rho"][0]
    u, w = V0 * math.cos(alpha), V0 * math.sin(alpha)
    t = rec.t
    unit, start = 0.7, 1.0
    a_edges = start + unit * np.cumsum([0, 3, 2, 1, 1])
    r_edges = a_edges + a_edges[-1]  # the rudder starts 1 s after the aileron ends
    edges = sorted(set(np.round(np.concatenate([a_edges, r_edges]), 9)) | {0.0, t[-1]})
    levels = np.array([1, -1, 1, -1, 0]) * 2 * DEG

    def piecewise(edges_):
        return lambda tt: 0.0 if tt < edges_[0] else float(levels[min(np.searchsorted(edges_, tt, "right") - 1, 4)])

    da_f, dr_f = piecewise(a_edges), piecewise(r_edges)
    x = np.zeros(5)
    states = []
    for lo, hi in zip(edges[:-1], edges[1:]):
        mid = 0.5 * (lo + hi)
        da_c, dr_c = da_f(mid), dr_f(mid)  # constant on (lo, hi)
        sel = (t >= lo - 1e-9) & (t <= hi + 1e-9)
        sol = solve_ivp(lambda tt, xx: rhs_independent(tt, xx, ATTAS, der, u, w, theta, rho,
                                                       lambda _: da_c, lambda _: dr_c)[0],
                        (lo, hi), x, method="DOP853", t_eval=t[sel], rtol=1e-10, atol=1e-13, dense_output=True)
        states.append((sel, sol.y))
        x = sol.sol(hi)
    for k, ch in ((1, "p"), (2, "r"), (3, "phi")):
        ref = np.empty(len(t))
        for sel, y in states:
            ref[sel] = y[k]
        err = np.max(np.abs(rec[ch] - ref)) / np.max(np.abs(ref))
        assert err < 1e-8, (ch, err)  # measured ~2e-9; a jump sampled into the wrong step gives ~8e-3
    np.testing.assert_allclose(rec["da"], [da_f(tt + 1e-9) for tt in t], atol=1e-15)


def test_roll_subsidence_after_aileron_step():
    """Roll decoupled (Ixz = 0, only Cl_p and Cl_da): p -> -Cl_da da V/(Cl_p s), time constant
    tau = -Ix V / (qbar S s^2 Cl_p). Over 4 s (8.5 tau) the airspeed, which grows with the
    sideslip the bank angle builds, changes by < 0.1 %: hence the 1e-3 tolerance."""
    ac = AircraftConstants("roll-only", mass=17631.0, Ix=1.33367e5, Iy=2.5e5, Iz=3.6e5, Ixz=0.0, S=64.0, s=10.75)
    der = {k: 0.0 for k in LATERAL_PARAMETERS}
    der.update(Cl_p=-0.978, Cl_da=-0.247)
    step_t, amp = 1.0, 1.0 * DEG
    man = Manoeuvre(Signal(lambda t: amp * (t >= step_t), np.inf, "step"), duration=5.0, name="roll step")
    rec = simulate_lateral(man, derivatives=der, aircraft=ac, rate_hz=50.0, integration_hz=100.0, input_hold="exact")
    V, qbar = rec["V"][0], rec["qbar"][0]
    p_ss = -der["Cl_da"] * amp * V / (der["Cl_p"] * ac.s)
    tau = -ac.Ix * V / (qbar * ac.S * ac.s ** 2 * der["Cl_p"])
    t = rec.t
    analytic = np.where(t >= step_t, p_ss * (1 - np.exp(-(t - step_t) / tau)), 0.0)
    assert p_ss < 0  # positive da rolls left
    assert rec["p"][np.searchsorted(t, step_t)] == 0.0  # the step acts from step_t on, not before
    assert np.max(np.abs(rec["p"] - analytic)) < 1e-3 * abs(p_ss)
    assert rec["p"][-1] == pytest.approx(p_ss, rel=1e-3)
    assert np.interp(step_t + tau, t, rec["p"]) == pytest.approx((1 - math.exp(-1)) * p_ss, rel=1e-3)
    assert abs(rec["V"][-1] / V - 1) < 1e-3
    assert np.max(np.abs(rec["r"])) < 1e-12  # no yaw coupling without Ixz and Cn


def linear_lateral_matrix(ac, der, V, alpha, theta, rho):
    """4x4 state matrix of the linearised model, states (v, p, r, phi)."""
    u, w = V * math.cos(alpha), V * math.sin(alpha)
    qS = 0.5 * rho * V * V * ac.S
    row = {C: np.array([der[f"{C}_beta"] / V, der[f"{C}_p"] * ac.s / V, der[f"{C}_r"] * ac.s / V])
           for C in ("Cy", "Cl", "Cn")}
    det = ac.Ix * ac.Iz - ac.Ixz ** 2
    L, N = qS * ac.s * row["Cl"], qS * ac.s * row["Cn"]
    A = np.zeros((4, 4))
    A[0, :3] = qS * row["Cy"] / ac.mass + np.array([0.0, w, -u])
    A[0, 3] = G * math.cos(theta)
    A[1, :3] = (ac.Iz * L + ac.Ixz * N) / det
    A[2, :3] = (ac.Ix * N + ac.Ixz * L) / det
    A[3, 1] = 1.0
    return A


def test_dutch_roll_and_roll_modes_match_linear_eigenvalues():
    der = attas_derivatives(160.0)
    dr = Signal(lambda t: 0.3 * DEG * np.exp(-((t - 1.5) / 0.3) ** 2), 3.0, "gauss")
    da = Signal(lambda t: 0.2 * DEG * np.exp(-((t - 1.0) / 0.25) ** 2), 3.0, "gauss")
    rec = simulate_lateral(Manoeuvre(da, dr, duration=14.0, name="free"), rate_hz=25.0)
    A = linear_lateral_matrix(ATTAS, der, rec["V"][0], rec["alpha"][0], rec["theta"][0], rec["rho"][0])
    lam = np.linalg.eigvals(A)
    dutch = lam[np.argmax(lam.imag)]
    # Fit x_{k+1} = Phi x_k to the free response (t > 3.5 s) and take its continuous eigenvalues.
    keep = rec.t > 3.5
    X = np.column_stack([rec["V"] * np.sin(rec["beta"]), rec["p"], rec["r"], rec["phi"]])[keep]
    scale = np.max(np.abs(X), axis=0)
    Z = X / scale
    Phi_T, *_ = np.linalg.lstsq(Z[:-1], Z[1:], rcond=None)
    lam_fit = np.linalg.eigvals(logm(Phi_T.T).real / rec.dt)
    dutch_fit = lam_fit[np.argmax(lam_fit.imag)]
    wn, wn_fit = abs(dutch), abs(dutch_fit)
    zeta, zeta_fit = -dutch.real / wn, -dutch_fit.real / wn_fit
    assert 1.0 < wn < 3.0 and 0.05 < zeta < 0.5  # a plausible Dutch roll
    assert wn_fit == pytest.approx(wn, rel=1e-4)
    assert zeta_fit == pytest.approx(zeta, rel=1e-3)
    roll = min(lam.real)
    assert min(lam_fit.real) == pytest.approx(roll, rel=1e-3)


def test_record_has_every_lateral_channel_and_truth(case5_record):
    rec = case5_record
    for ch in ("t", "V", "alpha", "beta", "p", "q", "r", "pdot", "rdot", "phi", "theta", "psi", "ax", "ay",
               "az", "da", "dr", "de", "rho", "qbar", "h"):
        assert ch in rec.data, ch
    assert set(rec.data.columns) <= set(CHANNELS)
    assert set(rec.meta["truth"]) == set(LATERAL_PARAMETERS)
    assert rec.meta["truth"]["Cl_p"] == -0.978
    assert rec.dt == pytest.approx(0.04)
    assert rec.t[-1] == pytest.approx(20.0)
    np.testing.assert_allclose(rec["qbar"], 0.5 * rec["rho"] * rec["V"] ** 2, rtol=1e-12)
    rec.check("ls")
    assert rec.aircraft == ATTAS


def test_noise_is_the_papers_definition_and_seeded():
    man = preset("case5")
    clean = simulate_lateral(man)
    noisy = simulate_lateral(man, noise_pct=5.0, seed=3)
    again = simulate_lateral(man, noise_pct=5.0, seed=3)
    other = simulate_lateral(man, noise_pct=5.0, seed=4)
    for ch in ("beta", "p", "r", "ay", "pdot", "rdot"):
        e = noisy[ch] - clean[ch]
        target = 0.05 * np.max(np.abs(clean[ch]))
        assert np.std(e) == pytest.approx(target, rel=0.1), ch
        assert abs(np.mean(e)) < 4 * target / np.sqrt(len(e)), ch
        assert abs(np.corrcoef(e[1:], e[:-1])[0, 1]) < 0.15, ch  # uncorrelated in time
        np.testing.assert_array_equal(noisy[ch], again[ch])
        assert not np.array_equal(noisy[ch], other[ch])
    np.testing.assert_array_equal(noisy["da"], clean["da"])  # inputs are not measured with noise here
    assert noisy.meta["sensor_truth"]["noise_pct"] == 5.0
    case7 = simulate_lateral(preset("case7"), seed=3)
    assert case7.meta["sensor_truth"]["noise_pct"] == 5.0


def test_bad_flight_condition_is_refused():
    with pytest.raises(FlightIDError, match="speed"):
        simulate_lateral(preset("case1"), speed_kts=5.0)
    with pytest.raises(FlightIDError, match="altitude"):
        simulate_lateral(preset("case1"), altitude_ft=60000.0)


def test_linear_input_hold_flies_the_recorded_inputs():
    """Default input_hold='linear': the simulator flies the sampled inputs, linearly
    interpolated, so an independent integration driven by the record's own da, dr agrees."""
    man = preset("case5")
    der = attas_derivatives(160.0)
    rec = simulate_lateral(man)
    assert rec.meta["input_hold"] == "linear"
    t = rec.t
    np.testing.assert_allclose(rec["da"], man.da(t + 1e-9), atol=1e-15)  # steps show from their sample on
    V0, alpha, theta, rho = rec["V"][0], rec["alpha"][0], rec["theta"][0], rec["rho"][0]
    u, w = V0 * math.cos(alpha), V0 * math.sin(alpha)
    da_rec, dr_rec = rec["da"], rec["dr"]
    x = np.zeros(5)
    ref = np.empty((len(t), 5))
    ref[0] = x
    for k in range(len(t) - 1):  # restart at every sample: the interpolated input has kinks there
        sol = solve_ivp(lambda tt, xx: rhs_independent(
            tt, xx, ATTAS, der, u, w, theta, rho,
            lambda s: np.interp(s, t[k:k + 2], da_rec[k:k + 2]),
            lambda s: np.interp(s, t[k:k + 2], dr_rec[k:k + 2]))[0],
            (t[k], t[k + 1]), x, method="DOP853", rtol=1e-11, atol=1e-14)
        x = sol.y[:, -1]
        ref[k + 1] = x
    for j, ch in ((1, "p"), (2, "r"), (3, "phi")):
        err = np.max(np.abs(rec[ch] - ref[:, j])) / np.max(np.abs(ref[:, j]))
        assert err < 1e-8, (ch, err)
