"""The Delta-method paper's decoupled 3-DOF lateral-directional model (eqs. 1a-1d, 2a-2c), RK4.

States v, p, r, phi (and psi, for the record); the longitudinal motion is frozen at trim
(u, w, theta constant). The side-force equation keeps the ``p*w`` and
``g*cos(theta)*sin(phi)`` terms. Derivatives use the half span ``s`` (CONVENTIONS.md).
The compiled right-hand side :func:`lateral_rates` is this simulator's alone. The output-error
model has its own (:func:`flightid.models.lateral.model_rates`, extended for real
data: time-varying longitudinal motion, Euler kinematics, moment reference and sensors away from
the CG); with q = 0, CG sensors and ``phidot = p`` it reduces to these equations, which
``tests/test_output_error.py`` checks.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pandas as pd
from numba import njit

from ..aircraft import ATTAS, AircraftConstants, attas_derivatives
from ..atmosphere import isa_density, true_airspeed
from ..units import FT, G0
from ..errors import FlightIDError
from ..manoeuvres import Manoeuvre
from ..records import LATERAL_COEFFICIENTS, LATERAL_PARAMETERS, LATERAL_REGRESSORS, FlightRecord
from ..noise import add_noise
from .turbulence import dryden_gusts, gust_truth, parse_turbulence

#: Nominal lift curve of the ATTAS at 1 deg landing flap, used only to set the frozen trim alpha.
CL_0_NOMINAL, CL_ALPHA_NOMINAL = 0.25, 5.1


def derivative_matrix(derivatives: dict) -> np.ndarray:
    """(3, 6) matrix: rows Cy, Cl, Cn; columns 0, beta, p, r, da, dr (missing entries 0)."""
    mat = np.zeros((3, 6))
    for i, c in enumerate(LATERAL_COEFFICIENTS):
        for j, x in enumerate(("0",) + LATERAL_REGRESSORS):
            mat[i, j] = float(derivatives.get(f"{c}_{x}", 0.0))
    return mat


def cubic_matrix(nonlinear: dict | None) -> np.ndarray:
    """(3, 5) cubic coefficients from names like 'Cn_beta3' (C += k * x**3)."""
    mat = np.zeros((3, 5))
    for name, k in (nonlinear or {}).items():
        try:
            c, x = name.split("_", 1)
            i, j = LATERAL_COEFFICIENTS.index(c), LATERAL_REGRESSORS.index(x.rstrip("3"))
            assert x.endswith("3")
        except (ValueError, AssertionError):
            raise FlightIDError(f"nonlinear term '{name}' must look like Cn_beta3 (a cubic in one regressor)") from None
        mat[i, j] = float(k)
    return mat


@njit(cache=True)
def lateral_rates(v, p, r, phi, da, dr, vg, u, w, theta, rho, derivs, cubic, mass, Ix, Iz, Ixz, S, s):
    """vdot, pdot, rdot and the coefficients Cy, Cl, Cn of the decoupled lateral model; ``vg``
    is the lateral gust velocity (m/s): the aerodynamics see the air-relative v - vg, the
    side-force equation integrates the inertial v."""
    va = v - vg
    V = math.sqrt(u * u + va * va + w * w)
    beta = math.asin(va / V)
    qbar = 0.5 * rho * V * V
    x1 = beta
    x2 = p * s / V
    x3 = r * s / V
    C = np.empty(3)
    for k in range(3):
        C[k] = (derivs[k, 0] + derivs[k, 1] * x1 + derivs[k, 2] * x2 + derivs[k, 3] * x3
                + derivs[k, 4] * da + derivs[k, 5] * dr
                + cubic[k, 0] * x1 ** 3 + cubic[k, 1] * x2 ** 3 + cubic[k, 2] * x3 ** 3
                + cubic[k, 3] * da ** 3 + cubic[k, 4] * dr ** 3)
    Y = qbar * S * C[0]
    L = qbar * S * s * C[1]
    N = qbar * S * s * C[2]
    vdot = -r * u + p * w + G0 * math.cos(theta) * math.sin(phi) + Y / mass
    D = Ix * Iz - Ixz * Ixz
    pdot = (Iz * L + Ixz * N) / D
    rdot = (Ix * N + Ixz * L) / D
    return vdot, pdot, rdot, C


@njit(cache=True)
def _state_rates(x, da, dr, vg, u, w, theta, rho, derivs, cubic, mass, Ix, Iz, Ixz, S, s):
    vdot, pdot, rdot, _ = lateral_rates(x[0], x[1], x[2], x[3], da, dr, vg, u, w, theta, rho,
                                        derivs, cubic, mass, Ix, Iz, Ixz, S, s)
    out = np.empty(5)
    out[0] = vdot
    out[1] = pdot
    out[2] = rdot
    out[3] = x[1]                                      # eq. 1d: phidot = p
    out[4] = x[2] * math.cos(x[3]) / math.cos(theta)   # heading, for the record only
    return out


@njit(cache=True)
def integrate_rk4_stages(x0, h, start, mid, end, u, w, theta, rho, derivs, cubic, mass, Ix, Iz, Ixz, S, s):
    """Fixed-step RK4 with the inputs of each step given per stage: ``start`` (n, 3) just after
    the step's start, ``mid`` (n, 3) at its middle, ``end`` (n, 3) just before its end; the
    columns are da, dr and the lateral gust velocity.

    One-sided values at the step ends make a piecewise-smooth input (a multistep whose edges
    fall on the integration grid) integrate to RK4 accuracy; sampling a jump exactly at a grid
    point would put it into the previous step's last stage, an O(h) error. Returns (n+1, 5).
    """
    n = start.shape[0]
    X = np.empty((n + 1, 5))
    X[0] = x0
    x = x0.copy()
    for i in range(n):
        k1 = _state_rates(x, start[i, 0], start[i, 1], start[i, 2], u, w, theta, rho, derivs, cubic, mass, Ix, Iz,
                          Ixz, S, s)
        k2 = _state_rates(x + 0.5 * h * k1, mid[i, 0], mid[i, 1], mid[i, 2], u, w, theta, rho, derivs, cubic, mass,
                          Ix, Iz, Ixz, S, s)
        k3 = _state_rates(x + 0.5 * h * k2, mid[i, 0], mid[i, 1], mid[i, 2], u, w, theta, rho, derivs, cubic, mass,
                          Ix, Iz, Ixz, S, s)
        k4 = _state_rates(x + h * k3, end[i, 0], end[i, 1], end[i, 2], u, w, theta, rho, derivs, cubic, mass, Ix, Iz,
                          Ixz, S, s)
        x = x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        X[i + 1] = x
    return X


def trim_condition(speed_kts: float, altitude_ft: float, aircraft: AircraftConstants) -> dict:
    """The frozen longitudinal trim of the 3-DOF model: level flight at the given equivalent airspeed."""
    if not 40.0 <= speed_kts <= 600.0:
        raise FlightIDError(f"speed {speed_kts:g} kn is outside the 3-DOF model's range (40-600 kn)")
    if not 0.0 <= altitude_ft <= 36000.0:
        raise FlightIDError(f"altitude {altitude_ft:g} ft is outside the standard troposphere (0-36,000 ft)")
    h = altitude_ft * FT
    rho = float(isa_density(h))
    V = true_airspeed(speed_kts, altitude_ft)
    CL = aircraft.mass * G0 / (0.5 * rho * V * V * aircraft.S)
    alpha = (CL - CL_0_NOMINAL) / CL_ALPHA_NOMINAL
    return {"speed_kts": speed_kts, "speed_type": "equivalent airspeed (EAS, knots)", "altitude_ft": altitude_ft,
            "h": h, "rho": rho, "V": V,
            "alpha": alpha, "theta": alpha, "CL": CL}


def simulate_lateral(manoeuvre: Manoeuvre, speed_kts: float = 160.0, altitude_ft: float = 16000.0,
                     derivatives: dict | None = None, aircraft: AircraftConstants = ATTAS,
                     rate_hz: float = 25.0, integration_hz: float = 100.0, duration: float | None = None,
                     noise_pct: float | None = None, seed: int = 0, nonlinear: dict | None = None,
                     input_hold: str = "linear", turbulence=None, turbulence_scale: float | None = None,
                     turbulence_seed: int | None = None) -> FlightRecord:
    """Fly ``manoeuvre`` in the 3-DOF lateral model and return a record of every lateral channel.

    ``derivatives`` defaults to the ATTAS reference values at ``speed_kts``; ``noise_pct``
    (default: the manoeuvre's own, e.g. 5 % for case 7) adds the paper's measurement noise.
    ``input_hold="linear"`` flies the inputs as the record samples them, linearly interpolated
    between samples (what any model of the record, e.g. output error, can know of them: an
    ideal step between two samples would otherwise be a model error of its own);
    ``"exact"`` flies the continuous manoeuvre, steps at their exact times.

    ``turbulence`` (:func:`flightid.simulation.turbulence.parse_turbulence`: a level or a rms
    gust velocity in m/s; ``turbulence_seed`` defaults to ``seed``) adds a Dryden lateral gust
    v_g: the aerodynamics, the vane ``beta``, ``V``, ``qbar`` and ``ay`` see the air-relative
    flow, the states integrate the inertial motion. The gust history is the sidecar's
    ``truth_gusts``. Without turbulence the record is that of the calm-air model exactly.
    """
    if input_hold not in ("linear", "exact"):
        raise FlightIDError(f"input_hold must be 'linear' or 'exact', not '{input_hold}'")
    derivatives = dict(attas_derivatives(speed_kts) if derivatives is None else derivatives)
    duration = float(manoeuvre.duration if duration is None else duration)
    if rate_hz <= 0 or integration_hz < rate_hz or duration <= 0:
        raise FlightIDError("need rate_hz > 0, integration_hz >= rate_hz and a positive duration")
    sub = max(1, int(round(integration_hz / rate_hz)))
    dt = 1.0 / rate_hz
    h = dt / sub
    t = np.arange(int(round(duration * rate_hz)) + 1) * dt
    trim = trim_condition(speed_kts, altitude_ft, aircraft)
    turb = parse_turbulence(turbulence, altitude_ft, turbulence_scale,
                            seed if turbulence_seed is None else turbulence_seed)
    V0, alpha, theta, rho = trim["V"], trim["alpha"], trim["theta"], trim["rho"]
    u, w = V0 * math.cos(alpha), V0 * math.sin(alpha)
    U, stages, gust = _stage_inputs(manoeuvre, t, h, sub, input_hold, turb, V0)
    D, K = derivative_matrix(derivatives), cubic_matrix(nonlinear)
    ac = aircraft
    args = (u, w, theta, rho, D, K, ac.mass, ac.Ix, ac.Iz, ac.Ixz, ac.S, ac.s)
    X = integrate_rk4_stages(np.zeros(5), h, *stages, *args)[::sub]
    vg = gust[::2 * sub]
    data = _record_channels(X, U, vg, t, trim, args)
    meta = _sidecar(manoeuvre, trim, ac, derivatives, nonlinear, input_hold)
    if turb is not None:
        meta["source"] += f", {turb.describe()}"
        beta_kin = np.arcsin(X[:, 0] / np.sqrt(u * u + X[:, 0] ** 2 + w * w))
        meta["truth_gusts"] = gust_truth(turb, "flightid Dryden lateral gust (v only)", t,
                                         {"v_g": vg}, {"beta_g": data["beta"].to_numpy() - beta_kin})
    record = FlightRecord(data, meta, manoeuvre.name)
    pct = manoeuvre.noise_pct if noise_pct is None else noise_pct
    if pct:
        record = add_noise(record, pct, seed)
    return record


def _stage_inputs(manoeuvre: Manoeuvre, t: np.ndarray, h: float, sub: int, input_hold: str, turb,
                  V0: float) -> tuple[np.ndarray, list, np.ndarray]:
    """The inputs of the flight at the samples ``t`` and at the RK4 stages of steps of ``h``
    (``sub`` per sample): (U (n, 2): da, dr as recorded, the stages' start, middle and end
    inputs (da, dr, lateral gust) of :func:`integrate_rk4_stages`, the gust at every half step)."""
    n_steps = (len(t) - 1) * sub
    eps = 1e-6 * h  # one-sided limits at the step ends (see integrate_rk4_stages)

    def flown(times):
        ctl = manoeuvre.evaluate(times)
        return np.column_stack([ctl["da"], ctl["dr"]])

    U = flown(t + eps)  # the inputs as recorded: their values from each sample on
    if np.any(manoeuvre.de(t) != 0.0):
        warnings.warn(f"{manoeuvre.name}: the 3-DOF lateral model has no elevator; its elevator input is not flown "
                      "(use the jsbsim model for both axes)")
    if input_hold == "exact":
        controls = flown
    else:
        def controls(times):
            return np.column_stack([np.interp(times, t, U[:, 0]), np.interp(times, t, U[:, 1])])

    # the gust at every half step: the stages' start, middle and end values
    gust = np.zeros(2 * n_steps + 1) if turb is None else _lateral_gust(turb, V0, h / 2, 2 * n_steps + 1)
    grid = np.arange(n_steps + 1) * h
    stages = [np.column_stack([controls(times), g]) for times, g in
              ((grid[:-1] + eps, gust[0:-1:2]), (grid[:-1] + h / 2, gust[1::2]), (grid[1:] - eps, gust[2::2]))]
    return U, stages, gust


def _sidecar(manoeuvre: Manoeuvre, trim: dict, ac: AircraftConstants, derivatives: dict, nonlinear: dict | None,
             input_hold: str) -> dict:
    """The record's sidecar in calm air: aircraft, source, condition, truth."""
    meta = {
        "aircraft": ac.to_dict(),
        "sensors": {"accel_position": [0.0, 0.0, 0.0]},
        "source": f"flightid 3-DOF lateral model, {manoeuvre.describe()}, {trim['speed_kts']:g} kn, "
                  f"{trim['altitude_ft']:g} ft",
        "condition": trim,
        "manoeuvre": manoeuvre.name,
        "kinematics": "decoupled (phidot = p)",
        "input_hold": input_hold,
        "truth": {k: float(derivatives.get(k, 0.0)) for k in LATERAL_PARAMETERS},
    }
    if nonlinear:
        meta["truth_nonlinear"] = {k: float(v) for k, v in nonlinear.items()}
    return meta


def _lateral_gust(turb, V: float, dt: float, n: int) -> np.ndarray:
    return dryden_gusts(turb, V, dt, n, components=("v",))["v_g"]


def _record_channels(X: np.ndarray, U: np.ndarray, vg: np.ndarray, t: np.ndarray, trim: dict, args: tuple):
    """The record's channels at the samples: states X (n, 5), inputs U (n, 2), gust vg (n,)."""
    u, w, theta, rho = args[:4]
    mass, S = args[6], args[10]
    n_out = len(t)
    v, p, r, phi, psi = X.T
    out = [lateral_rates(*X[i, :4], U[i, 0], U[i, 1], vg[i], *args) for i in range(n_out)]
    vdot, pdot, rdot = (np.array([o[k] for o in out]) for k in range(3))
    va = v - vg  # air-relative: what the vane, the pitot and the aerodynamics see
    V = np.sqrt(u * u + va * va + w * w)
    qbar = 0.5 * rho * V * V
    ay = qbar * S * np.array([o[3][0] for o in out]) / mass
    # Specific force along x and z for the frozen longitudinal motion (udot = wdot = 0).
    ax = -r * v + G0 * math.sin(theta)
    az = p * v - G0 * math.cos(theta) * np.cos(phi)
    return pd.DataFrame({
        "t": t, "V": V, "alpha": np.full(n_out, math.atan2(w, u)), "beta": np.arcsin(va / V),
        "p": p, "q": np.zeros(n_out), "r": r, "pdot": pdot, "qdot": np.zeros(n_out), "rdot": rdot,
        "phi": phi, "theta": np.full(n_out, theta), "psi": psi, "ax": ax, "ay": ay, "az": az,
        "da": U[:, 0], "dr": U[:, 1], "de": np.zeros(n_out), "rho": np.full(n_out, rho), "qbar": qbar,
        "h": np.full(n_out, trim["h"]),
    })

