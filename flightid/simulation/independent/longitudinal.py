"""An independent longitudinal simulator that writes records in the data contract.

Like :mod:`.lateral` (its lateral twin) it shares no code with the rest of ``flightid``: numpy,
scipy and pandas only (and the record container), so that a record it writes tests the contract's longitudinal section
and the estimators, not flightid's own models. The model is the rigid-body longitudinal
motion of another aircraft (a light business jet, not the ATTAS), wings level, no sideslip:

    udot = -q w - g sin(theta) + (X + Tx)/m
    wdot =  q u + g cos(theta) + (Z + Tz)/m
    qdot = (M_P + (r_P x F)_y + zT Tx - xT Tz) / Iy,   thetadot = q,   hdot = u sin(theta) - w cos(theta)

integrated by ``scipy.integrate.solve_ivp`` (DOP853, rtol 1e-10) at constant density.
Aerodynamics (CONVENTIONS.md, "Longitudinal"): CL, CD in stability axes and Cm about the
moment reference P, linear in alpha, q cbar/(2V) and de (CD also in alpha^2), with the given
derivatives; X = qbar S (CL sin(alpha) - CD cos(alpha)), Z = -qbar S (CL cos(alpha) + CD sin(alpha)).
Thrust: a constant T (the trim value) along body x tilted up by ``thrust_inclination``, through
``thrust_position``. The record starts in level trim (alpha = theta, de and T solved for).

The record's V and alpha are those a sensor at ``flow_position`` sees (the CG's when None),
ax, az the specific force at ``accel_position``: a = a_cg + qdot x r + q x (q x r).

API
---
``independent_longitudinal_record(derivatives=None, inputs=None, duration=15.0, dt=0.04,
accel_position=None, flow_position=None, moment_reference=None,
thrust_position=(0.0, 0.0, 0.4), thrust_inclination=0.035, V=120.0, rho=0.8, h=6000.0,
name="independent_longitudinal", stall=None, nonlinear=None, stabiliser=None) -> flightid.records.FlightRecord``

- ``derivatives``: the 12 names ``CL_{0,alpha,q,de}``, ``CD_{0,alpha,alpha2,de}``,
  ``Cm_{0,alpha,q,de}`` (:func:`default_derivatives` when None; missing ones are 0).
- ``inputs``: callable ``t -> de`` in radians about trim (scalar t); :func:`elevator_3211` by default.
- ``stabiliser``: {"CL_ih": ..., "Cm_ih": ..., "ih": callable ``t -> ih`` (rad, trailing edge
  down positive)} adds ``CL_ih ih`` and ``Cm_ih ih`` to CL and Cm (the trim at ih(0)) and the
  record's ``ih`` channel; their truth under ``truth``.
- The record is noiseless; a caller adds noise (``flightid.noise.add_noise``).
The record carries only longitudinal channels (no beta, p, r, phi, ay, da, dr).
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
from scipy.integrate import solve_ivp
from scipy.optimize import fsolve

from ...records import FlightRecord  # the container only; no flightid computation

G = 9.80665
NAMES = ("CL_0", "CL_alpha", "CL_q", "CL_de", "CD_0", "CD_alpha", "CD_alpha2", "CD_de",
         "Cm_0", "Cm_alpha", "Cm_q", "Cm_de")


def default_aircraft() -> dict:
    """A light business jet (not the ATTAS)."""
    return {"name": "independent jet", "mass": 8200.0, "Ix": 38000.0, "Iy": 61000.0, "Iz": 92000.0,
            "Ixz": 2100.0, "S": 32.0, "s": 8.2, "cbar": 2.25}


def default_derivatives() -> dict:
    return {"CL_0": 0.18, "CL_alpha": 5.4, "CL_q": 9.5, "CL_de": 0.42,
            "CD_0": 0.024, "CD_alpha": 0.12, "CD_alpha2": 0.9, "CD_de": 0.03,
            "Cm_0": 0.035, "Cm_alpha": -0.85, "Cm_q": -19.0, "Cm_de": -1.35}


def elevator_3211(unit=0.6, amplitude=-0.025, start=1.0, rise=0.12):
    """A 3-2-1-1 of the elevator with linear edges of ``rise`` s (trailing edge up first)."""
    # Python floats: the integrator calls f thousands of times, numpy scalars' arithmetic is slower
    edges = [float(e) for e in np.cumsum([start, 3 * unit, 2 * unit, unit, unit])]
    levels = [amplitude, -amplitude, amplitude, -amplitude, 0.0]

    def f(t):
        u, prev = 0.0, 0.0
        for t0, lvl in zip(edges, levels):
            u += (lvl - prev) * min(max((t - t0) / rise, 0.0), 1.0)
            prev = lvl
        return u

    return f


#: The stall's parameters (``stall=``): Kirchhoff's separation point x with
#: tau1 xdot + x = (1 - tanh(a1 (alpha - tau2 alphadot - alpha_star)))/2, the lift slope times
#: ((1 + sqrt(x))/2)^2, CD and Cm plus CD_sep, Cm_sep times (1 - x).
STALL_NAMES = ("a1", "alpha_star", "tau1", "tau2", "CD_sep", "Cm_sep")
#: ``stall["hysteresis"]``: "both" (default, tau2 always) or "falling" (tau2 only while alphadot < 0).


def power_terms(nonlinear) -> list:
    """(coefficient, variable, power, K) of the extra terms ``{"Cm_alpha2": K}`` (C += K x^N,
    x alpha, q (q cbar/(2V)) or de, N 2 or 3; CD_alpha2 is a derivative of the model itself)."""
    out = []
    for name, k in (nonlinear or {}).items():
        coef, _, x = str(name).partition("_")
        if coef not in ("CL", "CD", "Cm") or x[:-1] not in ("alpha", "q", "de") or x[-1:] not in ("2", "3") \
                or name == "CD_alpha2":
            raise ValueError(f"nonlinear term '{name}' must look like Cm_alpha2 or CL_alpha3 (not CD_alpha2)")
        out.append((coef, x[:-1], int(x[-1]), float(k)))
    return out


class _Model:
    def __init__(self, ac, der, rho, r_ref, r_thrust, inclination, stall=None, nonlinear=None, stabiliser=None):
        self.ac, self.rho = ac, rho
        st = stabiliser or {}
        self.ih_gain = (float(st.get("CL_ih", 0.0)), float(st.get("Cm_ih", 0.0)))
        self.ih = st.get("ih", lambda t: 0.0)
        self.d = {k: float(der.get(k, 0.0)) for k in NAMES}
        self.terms = power_terms(nonlinear)
        self.stall = None if stall is None else {k: float(stall[k]) for k in STALL_NAMES}
        self.falling = stall is not None and stall.get("hysteresis", "both") == "falling"
        self.r_ref = np.zeros(3) if r_ref is None else np.asarray(r_ref, float)
        self.r_thrust = np.asarray(r_thrust, float)
        self.ci, self.si = math.cos(inclination), math.sin(inclination)

    def forces(self, u, w, q, de, T, sep=1.0, ih=0.0):
        """(X, Z, M_cg, qbar, V, alpha): aerodynamic forces and the total moment about the CG
        (``sep``: the stall's separation point x, 1 without a stall; ``ih``: the stabiliser)."""
        ac, d = self.ac, self.d
        V = math.hypot(u, w)
        alpha = math.atan2(w, u)
        qbar = 0.5 * self.rho * V * V
        qhat = q * ac["cbar"] / (2.0 * V)
        lift = (0.5 * (1.0 + math.sqrt(min(max(sep, 0.0), 1.0)))) ** 2
        CL = d["CL_0"] + d["CL_alpha"] * lift * alpha + d["CL_q"] * qhat + d["CL_de"] * de
        CD = d["CD_0"] + d["CD_alpha"] * alpha + d["CD_alpha2"] * alpha ** 2 + d["CD_de"] * de
        Cm = d["Cm_0"] + d["Cm_alpha"] * alpha + d["Cm_q"] * qhat + d["Cm_de"] * de
        CL, Cm = CL + self.ih_gain[0] * ih, Cm + self.ih_gain[1] * ih
        if self.terms:
            extra = {"CL": 0.0, "CD": 0.0, "Cm": 0.0}
            for coef, x, power, k in self.terms:
                extra[coef] += k * {"alpha": alpha, "q": qhat, "de": de}[x] ** power
            CL, CD, Cm = CL + extra["CL"], CD + extra["CD"], Cm + extra["Cm"]
        if self.stall is not None:
            CD += self.stall["CD_sep"] * (1.0 - sep)
            Cm += self.stall["Cm_sep"] * (1.0 - sep)
        X = qbar * ac["S"] * (CL * math.sin(alpha) - CD * math.cos(alpha))
        Z = -qbar * ac["S"] * (CL * math.cos(alpha) + CD * math.sin(alpha))
        Tx, Tz = T * self.ci, -T * self.si
        xP, _, zP = self.r_ref
        xT, _, zT = self.r_thrust
        M = qbar * ac["S"] * ac["cbar"] * Cm + (zP * X - xP * Z) + (zT * Tx - xT * Tz)
        return X + Tx, Z + Tz, M, qbar, V, alpha

    def rates(self, x, de, T, ih=0.0):
        u, w, q, theta = x[0], x[1], x[2], x[3]
        sep = x[5] if len(x) > 5 else 1.0
        Fx, Fz, M, *_ = self.forces(u, w, q, de, T, sep, ih)
        m = self.ac["mass"]
        udot, wdot = -q * w - G * math.sin(theta) + Fx / m, q * u + G * math.cos(theta) + Fz / m
        out = [udot, wdot, M / self.ac["Iy"], q, u * math.sin(theta) - w * math.cos(theta)]
        if len(x) > 5:
            st = self.stall
            alphadot = (u * wdot - w * udot) / (u * u + w * w)
            lag = 0.0 if self.falling and alphadot > 0.0 else st["tau2"] * alphadot
            x0 = 0.5 * (1.0 - math.tanh(st["a1"] * (math.atan2(w, u) - lag - st["alpha_star"])))
            out.append((x0 - sep) / st["tau1"])
        return np.array(out)

    def static_separation(self, alpha):
        st = self.stall
        return 0.5 * (1.0 - math.tanh(st["a1"] * (alpha - st["alpha_star"])))

    def trim(self, V):
        """(alpha, de, T) of level flight at V."""
        def residual(z):
            alpha, de, T = z
            r = self.rates([V * math.cos(alpha), V * math.sin(alpha), 0.0, alpha, 0.0], de, T, self.ih(0.0))
            return [r[0], r[1], r[2]]

        sol, _, ok, msg = fsolve(residual, [0.05, 0.0, 5000.0], full_output=True, xtol=1e-13)
        if ok != 1:
            raise RuntimeError(f"independent longitudinal simulator: no trim ({msg})")
        return sol


def _sensed(model, x, de, T, flow_position, accel_position, ih=0.0):
    """The row of the record at state x."""
    u, w, q, theta, h = x[:5]
    Fx, Fz, M, qbar, V, alpha = model.forces(u, w, q, de, T, x[5] if len(x) > 5 else 1.0, ih)
    qdot = M / model.ac["Iy"]
    xf, _, zf = (0.0, 0.0, 0.0) if flow_position is None else flow_position
    uf, wf = u + q * zf, w - q * xf
    xa, _, za = (0.0, 0.0, 0.0) if accel_position is None else accel_position
    m = model.ac["mass"]
    ax = Fx / m + qdot * za - q * q * xa
    az = Fz / m - qdot * xa - q * q * za
    return {"V": math.hypot(uf, wf), "alpha": math.atan2(wf, uf), "q": q, "theta": theta, "qdot": qdot,
            "ax": ax, "az": az, "de": de, "thrust": T, "rho": model.rho, "qbar": qbar, "h": h}


def independent_longitudinal_record(derivatives=None, inputs=None, duration: float = 15.0, dt: float = 0.04,
                                    accel_position=None,
                                    flow_position=None, moment_reference=None, thrust_position=(0.0, 0.0, 0.4),
                                    thrust_inclination: float = 0.035, V: float = 120.0, rho: float = 0.8,
                                    h: float = 6000.0, aircraft=None, name: str = "independent_longitudinal",
                                    stall=None, nonlinear=None, stabiliser=None):
    """Simulate and return a ``flightid.records.FlightRecord`` (see the module docstring);
    ``stall``: {:data:`STALL_NAMES`} adds Kirchhoff's flow separation (trim with the flow
    attached: alpha* well above the trim alpha), its truth under ``truth`` as ``CD_sep``,
    ``Cm_sep``, ``x_a1``, ... and the separation point as the record's column ``x``.
    ``nonlinear``: {"Cm_alpha2": K, ...} adds K x^N to a coefficient (:func:`power_terms`; alpha
    the absolute angle of attack), a known extra term for structure determination, named in the
    sidecar's ``truth_nonlinear``."""
    ac = dict(aircraft or default_aircraft())
    der = default_derivatives() if derivatives is None else derivatives
    inputs = inputs or elevator_3211()
    model = _Model(ac, der, rho, moment_reference, thrust_position, thrust_inclination, stall, nonlinear, stabiliser)
    alpha0, de0, T0 = model.trim(V)
    n = int(round(duration / dt)) + 1
    t = np.arange(n) * dt
    x0 = [V * math.cos(alpha0), V * math.sin(alpha0), 0.0, alpha0, h]
    if stall is not None:
        x0.append(model.static_separation(alpha0))
    sol = solve_ivp(lambda tt, x: model.rates(x, de0 + inputs(tt), T0, model.ih(tt)), (0.0, t[-1]), x0,
                    method="DOP853", t_eval=t, rtol=1e-10, atol=1e-12, max_step=dt / 4)
    if not sol.success:
        raise RuntimeError(f"independent longitudinal simulator: integration failed ({sol.message})")
    rows = [dict(t=t[k], **_sensed(model, sol.y[:, k], de0 + inputs(t[k]), T0, flow_position, accel_position,
                                   model.ih(t[k]))) for k in range(n)]
    if stabiliser is not None:
        for k, row in enumerate(rows):
            row["ih"] = float(model.ih(t[k]))
    if stall is not None:
        for k, row in enumerate(rows):
            row["x"] = float(sol.y[5, k])
    if moment_reference is not None:
        ac["moment_reference"] = [float(c) for c in moment_reference]
    meta = {"aircraft": ac,
            "source": f"flightid.simulation.independent.longitudinal (scipy solve_ivp DOP853), V={V:g} m/s, rho={rho:g} kg/m^3",
            "engines": {"thrust_position": [float(c) for c in thrust_position],
                        "thrust_inclination": float(thrust_inclination)},
            "truth": {**{k: float(der.get(k, 0.0)) for k in NAMES},
                      **({} if stall is None else {(k if k.startswith("C") else f"x_{k}"): float(stall[k])
                                                   for k in STALL_NAMES}),
                      **({} if stabiliser is None else {"CL_ih": model.ih_gain[0], "Cm_ih": model.ih_gain[1]})},
            "trim": {"alpha": float(alpha0), "de": float(de0), "thrust": float(T0)}}
    if nonlinear:
        meta["truth_nonlinear"] = {k: float(v) for k, v in nonlinear.items()}
    sensors = {key: [float(c) for c in pos] for key, pos in
               (("accel_position", accel_position), ("flow_position", flow_position)) if pos is not None}
    if sensors:
        meta["sensors"] = sensors
    return FlightRecord(pd.DataFrame(rows), meta, name)
