"""An independent lateral-directional simulator that writes records in the data contract.

It shares no code with the rest of ``flightid`` (only numpy, scipy, pandas and json; the record
container ``flightid.records.FlightRecord`` is its one import), so that a record it writes tests
the contract and the estimators, not flightid's own simulator. The model is the
rigid-body lateral-directional motion with the longitudinal speeds u, w held constant:

    vdot = -r u + p w + g cos(theta) sin(phi) + Y/m
    Ix pdot - Ixz rdot = L_cg + Ixz p q - (Iz - Iy) q r
    Iz rdot - Ixz pdot = N_cg - Ixz q r - (Iy - Ix) p q
    phidot = p + tan(theta) (q sin(phi) + r cos(phi)),   thetadot = q cos(phi) - r sin(phi)

with an optional prescribed pitch rate q(t) = q_amp sin(2 pi f t) (exercises the q terms of
the moment equations), integrated by ``scipy.integrate.solve_ivp`` (DOP853, rtol 1e-10).
Aerodynamics: Y = qbar S Cy, L_P = qbar S s Cl, N_P = qbar S s Cn, each coefficient linear
in (1, beta, p s/V, r s/V, da, dr) with the given derivatives, **about the moment reference
point P** (the CG when ``moment_reference`` is None, and then the sidecar has no
``moment_reference``). Moments about the CG: M_cg = M_P + r_P x F, F = m * specific force.

The record starts in trim: beta = p = r = 0 and (da0, dr0, phi0) solved so that vdot = pdot
= rdot = 0, so non-zero Cy_0, Cl_0, Cn_0 are balanced by trim deflections; ``da``/``dr`` in
the record are the absolute deflections (trim + ``inputs``). ``ay`` (and ``ax``, ``az``) are
the specific force at ``accel_position`` (the CG when None):
a_sensor = a_cg + omega_dot x r + omega x (omega x r). ``beta`` is the sideslip at the
CG, or with ``flow_position`` the exact sideslip a vane there sees, asin(v_f / |V_f|) of the
local velocity V_f = V_cg + omega x r_f (V stays the CG airspeed).

Gusts: with ``gust`` (a callable ``t -> v_g`` in m/s), the air moves sideways relative to the
ground, and everything aerodynamic sees the air-relative side velocity ``v + v_g`` (so beta_air
~ beta + v_g/V): the forces and moments, the recorded airspeed V and the recorded sideslip
(the vane's, air-relative, at ``flow_position``). The inertial v, p, r, phi integrate as
before; the accelerometers see the specific force the air-relative flow makes. The gust at
the sample times is in the sidecar's ``truth_gusts`` (``{"v_g": [...]}``, m/s).

API
---
``independent_record(aircraft, derivatives, inputs, duration=15.0, dt=0.04,
accel_position=None, moment_reference=None, V=110.0, rho=0.9, alpha=0.06,
pitch_rate_amplitude=0.0, pitch_rate_hz=0.25, include_accelerations=True, flow_position=None,
name="independent", gust=None)
-> flightid.records.FlightRecord``

- ``aircraft``: dict with name, mass, Ix, Iy, Iz, Ixz, S, s (half span) [, cbar] in SI.
- ``derivatives``: the 18 names ``C{y,l,n}_{0,beta,p,r,da,dr}`` (missing ones are 0).
- ``inputs``: callable ``t -> (da, dr)`` in radians about trim (scalar t).
- The record is noiseless: the noise is the test condition, not the system, so a caller adds it
  (``flightid.noise.add_noise``).
- ``include_accelerations=False`` leaves pdot and rdot out of the record (so that the
  toolkit must differentiate p and r).
- The sidecar holds ``aircraft`` (with ``moment_reference`` only when given), ``sensors``
  (``accel_position`` and ``flow_position`` only when given), ``source``, ``truth`` (the 18 derivatives, about P)
  and ``trim``.

``write_record(record, stem)`` writes STEM.csv + STEM.json with plain pandas/json (not
flightid's writer). ``multistep(pattern, unit, amplitude, start, rise)`` and
``gaussian_pulse(t0, width, amplitude)`` are small input builders (scalar t -> value);
``dryden_gust(sigma, length, V, seed)`` a smooth lateral gust (scalar t -> v_g, zero at
t = 0) with the first-order Dryden spectrum of scale ``length`` and std ``sigma``.
``default_aircraft()`` and ``default_derivatives()`` give a business-jet-like aircraft,
different from the ATTAS, with non-zero Cy_0, Cl_0, Cn_0 and Cn_da.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pandas as pd
from scipy.integrate import solve_ivp
from scipy.optimize import fsolve

from ...records import FlightRecord  # the container only; no flightid computation

G = 9.80665


def _cross(a, b):
    """a x b for 3-vectors (np.cross is slow on single vectors)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])
NAMES = [f"{c}_{x}" for c in ("Cy", "Cl", "Cn") for x in ("0", "beta", "p", "r", "da", "dr")]


def default_aircraft() -> dict:
    return {"name": "TestJet", "mass": 9200.0, "Ix": 52000.0, "Iy": 98000.0, "Iz": 141000.0,
            "Ixz": 4100.0, "S": 38.0, "s": 8.2, "cbar": 2.4}


def default_derivatives() -> dict:
    return {"Cy_0": 0.012, "Cy_beta": -0.85, "Cy_p": 0.12, "Cy_r": 0.55, "Cy_da": 0.025, "Cy_dr": 0.21,
            "Cl_0": 0.0025, "Cl_beta": -0.095, "Cl_p": -0.88, "Cl_r": 0.27, "Cl_da": -0.21, "Cl_dr": 0.035,
            "Cn_0": -0.0018, "Cn_beta": 0.19, "Cn_p": -0.07, "Cn_r": -0.36, "Cn_da": 0.018, "Cn_dr": -0.13}


def multistep(pattern=(3, -2, 1, -1), unit=0.6, amplitude=0.03, start=1.0, rise=0.1):
    """Scalar multistep input with linear ramps of ``rise`` seconds at each edge."""
    edges = [start]
    for n in pattern:
        edges.append(edges[-1] + abs(n) * unit)
    levels = [math.copysign(amplitude, n) for n in pattern] + [0.0]

    def f(t):
        u, prev = 0.0, 0.0
        for t0, lvl in zip(edges, levels):
            frac = min(max((t - t0) / rise, 0.0), 1.0) if rise > 0 else float(t >= t0)
            u += (lvl - prev) * frac
            prev = lvl
        return u

    return f


def gaussian_pulse(t0=2.0, width=0.6, amplitude=0.02):
    return lambda t: amplitude * math.exp(-(((t - t0) / width) ** 2))


def dryden_gust(sigma=1.0, length=300.0, V=110.0, seed=0, components=60, w_max=15.0):
    """Lateral gust v_g(t) (m/s), smooth so that the integrator needs no small steps: a sum of
    ``components`` sinusoids with random phases, log-spaced in 0.05-``w_max`` rad/s, amplitudes
    from the first-order Dryden spectrum Phi(w) = sigma^2 (2 L / (pi V)) / (1 + (L w / V)^2)
    (std ``sigma`` over that band), faded in over the first 2 s from v_g(0) = 0."""
    rng = np.random.default_rng(seed)
    edges = np.geomspace(0.05, w_max, components + 1)
    w = np.sqrt(edges[1:] * edges[:-1])
    phi = sigma ** 2 * (2 * length / (math.pi * V)) / (1 + (length * w / V) ** 2)
    amp = np.sqrt(2 * phi * np.diff(edges))
    amp *= sigma / math.sqrt(np.sum(amp ** 2) / 2)
    phase = rng.uniform(0, 2 * math.pi, components)

    def f(t):
        fade = min(t / 2.0, 1.0)
        return float(fade * fade * (3 - 2 * fade) * np.sum(amp * np.sin(w * t + phase)))

    return f


class _Model:
    """The equations of motion above, for one aircraft, derivative set and flight condition."""

    def __init__(self, ac, der, V, rho, alpha, r_acc, r_ref, q_amp, q_hz):
        self.m, self.Ix, self.Iy, self.Iz, self.Ixz = (float(ac[k]) for k in ("mass", "Ix", "Iy", "Iz", "Ixz"))
        self.S, self.s = float(ac["S"]), float(ac["s"])
        self.D = np.array([[float(der.get(f"{c}_{x}", 0.0)) for x in ("0", "beta", "p", "r", "da", "dr")]
                           for c in ("Cy", "Cl", "Cn")])
        self.u, self.w = V * math.cos(alpha), V * math.sin(alpha)
        self.rho = rho
        self.r_acc = np.zeros(3) if r_acc is None else np.asarray(r_acc, float)
        self.r_ref = np.zeros(3) if r_ref is None else np.asarray(r_ref, float)
        self.q_amp, self.q_w = q_amp, 2 * math.pi * q_hz
        det = self.Ix * self.Iz - self.Ixz ** 2
        self.inv = np.array([[self.Iz, self.Ixz], [self.Ixz, self.Ix]]) / det

    def pitch(self, t):
        return self.q_amp * math.sin(self.q_w * t), self.q_amp * self.q_w * math.cos(self.q_w * t)

    def evaluate(self, t, x, da, dr, vg=0.0, rates_only=False):
        """All derived quantities at one instant: state rates, coefficients, specific force
        (aerodynamics on the air-relative side velocity v + vg); ``rates_only``: the state rates
        alone, what the integrator calls for (most of the simulation's time)."""
        v, p, r, phi, theta = x
        q, qdot = self.pitch(t)
        u, w = self.u, self.w
        va = v + vg
        V = math.sqrt(u * u + va * va + w * w)
        beta = math.asin(va / V)
        qbar = 0.5 * self.rho * V * V
        reg = np.array([1.0, beta, p * self.s / V, r * self.s / V, da, dr])
        Cy, Cl, Cn = self.D @ reg
        Y = qbar * self.S * Cy
        vdot = -r * u + p * w + G * math.cos(theta) * math.sin(phi) + Y / self.m
        # specific force at the CG (u, w held constant: udot = wdot = 0)
        a_cg = np.array([q * w - r * v + G * math.sin(theta), Y / self.m,
                         -q * u + p * v - G * math.cos(theta) * math.cos(phi)])
        F = self.m * a_cg
        M_ref = qbar * self.S * self.s * np.array([Cl, 0.0, Cn])
        M_cg = M_ref + _cross(self.r_ref, F)
        rhs_l = M_cg[0] + self.Ixz * p * q - (self.Iz - self.Iy) * q * r
        rhs_n = M_cg[2] - self.Ixz * q * r - (self.Iy - self.Ix) * p * q
        pdot, rdot = self.inv @ np.array([rhs_l, rhs_n])
        phidot = p + math.tan(theta) * (q * math.sin(phi) + r * math.cos(phi))
        thetadot = q * math.cos(phi) - r * math.sin(phi)
        rates = np.array([vdot, pdot, rdot, phidot, thetadot])
        if rates_only:
            return rates
        omega, omega_dot = np.array([p, q, r]), np.array([pdot, qdot, rdot])
        a_s = a_cg + _cross(omega_dot, self.r_acc) + _cross(omega, _cross(omega, self.r_acc))
        return {"rates": rates, "V": V, "beta": beta, "q": q,
                "qdot": qdot, "qbar": qbar, "pdot": pdot, "rdot": rdot, "a": a_s, "C": (Cy, Cl, Cn)}

    def trim(self, theta):
        """(da0, dr0, phi0) for steady straight flight with beta = p = r = 0 (q = 0 at t = 0)."""
        def resid(z):
            e = self.evaluate(0.0, np.array([0.0, 0.0, 0.0, z[2], theta]), z[0], z[1])
            vd, pd, rd = e["rates"][:3]
            return [vd, pd * 100.0, rd * 100.0]

        sol, _, _, msg = fsolve(resid, [0.0, 0.0, 0.0], full_output=True, xtol=1e-13)
        if np.max(np.abs(resid(sol))) > 1e-10:
            raise RuntimeError(f"independent simulator: trim failed ({msg})")
        return tuple(float(z) for z in sol)


def independent_record(aircraft: dict, derivatives: dict, inputs, duration: float = 15.0, dt: float = 0.04,
                       accel_position=None, moment_reference=None,
                       V: float = 110.0, rho: float = 0.9, alpha: float = 0.06, pitch_rate_amplitude: float = 0.0,
                       pitch_rate_hz: float = 0.25, include_accelerations: bool = True, flow_position=None,
                       name: str = "independent", gust=None):
    """Simulate and return a ``flightid.records.FlightRecord`` (see the module docstring)."""

    model = _Model(aircraft, derivatives, V, rho, alpha, accel_position, moment_reference,
                   pitch_rate_amplitude, pitch_rate_hz)
    theta0 = alpha
    da0, dr0, phi0 = model.trim(theta0)

    def controls(t):
        a, r = inputs(t)
        return da0 + a, dr0 + r

    def gust_at(t):
        return 0.0 if gust is None else float(gust(t))

    def rhs(t, x):
        return model.evaluate(t, x, *controls(t), gust_at(t), rates_only=True)

    n = int(round(duration / dt)) + 1
    t = np.arange(n) * dt
    sol = solve_ivp(rhs, (0.0, t[-1]), [0.0, 0.0, 0.0, phi0, theta0], method="DOP853", t_eval=t,
                    rtol=1e-10, atol=1e-12, max_step=dt)
    if not sol.success:
        raise RuntimeError(f"independent simulator: integration failed ({sol.message})")
    rows = []
    for k in range(n):
        x = sol.y[:, k]
        da, dr = controls(t[k])
        e = model.evaluate(t[k], x, da, dr, gust_at(t[k]))
        beta = e["beta"]
        if flow_position is not None:
            omega = np.array([x[1], e["q"], x[2]])
            vel = np.array([model.u, x[0] + gust_at(t[k]), model.w]) + _cross(omega, np.asarray(flow_position, float))
            beta = math.asin(vel[1] / math.sqrt(vel @ vel))
        row = {"t": t[k], "V": e["V"], "alpha": math.atan2(model.w, model.u), "beta": beta,
               "p": x[1], "q": e["q"], "r": x[2], "phi": x[3], "theta": x[4],
               "ax": e["a"][0], "ay": e["a"][1], "az": e["a"][2], "da": da, "dr": dr,
               "rho": rho, "qbar": e["qbar"]}
        if include_accelerations:
            row.update(pdot=e["pdot"], qdot=e["qdot"], rdot=e["rdot"])
        rows.append(row)
    data = pd.DataFrame(rows)
    ac = dict(aircraft)
    if moment_reference is not None:
        ac["moment_reference"] = [float(c) for c in moment_reference]
    meta = {"aircraft": ac,
            "source": f"flightid.simulation.independent.lateral (scipy solve_ivp DOP853), V={V:g} m/s, rho={rho:g} kg/m^3",
            "truth": {k: float(derivatives.get(k, 0.0)) for k in NAMES},
            "trim": {"da": da0, "dr": dr0, "phi": phi0, "theta": theta0}}
    if gust is not None:
        meta["truth_gusts"] = {"v_g": [gust_at(tk) for tk in t]}
    sensors = {key: [float(c) for c in pos] for key, pos in
               (("accel_position", accel_position), ("flow_position", flow_position)) if pos is not None}
    if sensors:
        meta["sensors"] = sensors
    return FlightRecord(data, meta, name)


def write_record(record, stem) -> tuple[Path, Path]:
    """STEM.csv + STEM.json, written with plain pandas and json (not flightid's writer)."""
    stem = Path(stem)
    csv_path, json_path = stem.with_name(stem.name + ".csv"), stem.with_name(stem.name + ".json")
    record.data.to_csv(csv_path, index=False, float_format="%.15g")
    json_path.write_text(json.dumps(record.meta, indent=1))
    return csv_path, json_path
