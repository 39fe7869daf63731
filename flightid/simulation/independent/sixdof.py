"""An independent 6-DOF simulator for the flight-path reconstruction's tests and studies.

Rigid body, flat earth, no wind, linear aerodynamics: the ATTAS lateral derivatives (half-span
normalisation, about the CG) and a simple longitudinal model; classical RK4, ``sub`` steps per sample
(two by default). It shares no code with flightid's reconstruction (which integrates only kinematics
driven by measured signals); from flightid it takes the ATTAS constants and the record container.
The record is the truth at the CG (no sensor errors, no noise); :data:`CHECK_SENSORS` is a
sensor specification with errors of every kind the reconstruction estimates.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

from ...aircraft import ATTAS, attas_derivatives
from ...records import FlightRecord

G = 9.80665

#: The longitudinal model's coefficients (the lateral ones are the ATTAS derivatives).
LONGITUDINAL = {"CL_0": 0.25, "CL_alpha": 5.1, "CL_q": 8.0, "CL_de": 0.40, "CD_0": 0.025, "CD_k": 0.045,
                "Cm_0": 0.06, "Cm_alpha": -1.2, "Cm_q": -18.0, "Cm_de": -1.5}


def _ramp(t, t0, rise=0.1):
    return np.clip((t - t0) / rise, 0.0, 1.0)


def multistep(t, pattern, unit, amplitude, start, rise=0.1):
    """A multistep with ramped edges at the times ``t`` (array)."""
    u, edge = np.zeros_like(t), start
    levels = [float(np.sign(n)) for n in pattern] + [0.0]
    prev = 0.0
    for n, lvl in zip([0] + list(pattern), levels):
        edge += abs(n) * unit
        u += (lvl - prev) * amplitude * _ramp(t, edge, rise)
        prev = lvl
    return u


def default_inputs(t):
    """Aileron 3-2-1-1 (2 s), rudder 2-1-1-2 (12 s), elevator 3-2-1-1 (24 s), radians about trim,
    at the times ``t`` (array)."""
    d2r = math.pi / 180
    da = multistep(t, (3, -2, 1, -1), 0.8, 3.0 * d2r, 2.0)
    dr = multistep(t, (2, -1, -1, 2), 0.9, 2.5 * d2r, 12.0)
    de = multistep(t, (3, -2, 1, -1), 0.6, 0.5 * d2r, 24.0)
    return da, dr, de


class SixDof:
    """The rigid-body equations, the trim and the RK4 flight (see the module docstring)."""

    def __init__(self, lateral, rho=0.73):
        self.ac = ATTAS
        self.lat = lateral
        self.lat_rows = [[lateral.get(f"{c}_{k}", 0.0) for k in ("0", "beta", "p", "r", "da", "dr")]
                         for c in ("Cy", "Cl", "Cn")]
        self.lon = LONGITUDINAL
        self.rho = rho

    def forces(self, x, da, dr, de, thrust):
        u, v, w, p, q, r = x[:6]
        ac, D = self.ac, self.lon
        V = math.sqrt(u * u + v * v + w * w)
        alpha, beta = math.atan2(w, u), math.asin(v / V)
        qS = 0.5 * self.rho * V * V * ac.S
        reg = (1.0, beta, p * ac.s / V, r * ac.s / V, da, dr)
        Cy, Cl, Cn = (sum(c * x_ for c, x_ in zip(row, reg)) for row in self.lat_rows)
        qc = q * ac.cbar / (2 * V)
        CL = D["CL_0"] + D["CL_alpha"] * alpha + D["CL_q"] * qc + D["CL_de"] * de
        CD = D["CD_0"] + D["CD_k"] * CL * CL
        Cm = D["Cm_0"] + D["Cm_alpha"] * alpha + D["Cm_q"] * qc + D["Cm_de"] * de
        ca, sa = math.cos(alpha), math.sin(alpha)
        F = (qS * (-CD * ca + CL * sa) + thrust, qS * Cy, qS * (-CD * sa - CL * ca))
        return F, (qS * ac.s * Cl, qS * ac.cbar * Cm, qS * ac.s * Cn)

    def rates(self, x, ctl):
        u, v, w, p, q, r, phi, th, psi, h = x
        ac = self.ac
        F, M = self.forces(x, *ctl)
        a = (F[0] / ac.mass, F[1] / ac.mass, F[2] / ac.mass)
        sf, cf, st, ct = math.sin(phi), math.cos(phi), math.sin(th), math.cos(th)
        udot = r * v - q * w - G * st + a[0]
        vdot = p * w - r * u + G * ct * sf + a[1]
        wdot = q * u - p * v + G * ct * cf + a[2]
        Lm = M[0] + ac.Ixz * p * q - (ac.Iz - ac.Iy) * q * r
        Nm = M[2] - ac.Ixz * q * r - (ac.Iy - ac.Ix) * p * q
        D = ac.Ix * ac.Iz - ac.Ixz ** 2
        pdot = (ac.Iz * Lm + ac.Ixz * Nm) / D
        rdot = (ac.Ix * Nm + ac.Ixz * Lm) / D
        qdot = (M[1] - (ac.Ix - ac.Iz) * p * r - ac.Ixz * (p * p - r * r)) / ac.Iy
        phidot = p + (q * sf + r * cf) * st / ct
        thdot = q * cf - r * sf
        psidot = (q * sf + r * cf) / ct
        hdot = u * st - v * sf * ct - w * cf * ct
        return np.array([udot, vdot, wdot, pdot, qdot, rdot, phidot, thdot, psidot, hdot]), a

    def trim(self, V, h):
        from scipy.optimize import fsolve  # deferred: scipy.optimize is slow to import; only a trim needs it

        def res(z):
            alpha, de, T = z
            x = np.array([V * math.cos(alpha), 0, V * math.sin(alpha), 0, 0, 0, 0, alpha, 0, h])
            d, _ = self.rates(x, (0.0, 0.0, float(de), float(T)))
            return [d[0], d[2], d[4]]

        alpha, de, T = fsolve(res, [0.05, 0.0, 20000.0], xtol=1e-12)
        return alpha, de, T

    def fly(self, inputs, duration=40.0, dt=0.04, sub=2, V=131.0, h=4877.0):
        alpha, de0, T = self.trim(V, h)
        x = np.array([V * math.cos(alpha), 0, V * math.sin(alpha), 0, 0, 0, 0, alpha, 0.2, h])
        hh = dt / sub
        n = int(round(duration / dt)) + 1
        rows = []
        # controls at every half integration step
        da, dr, de = inputs(np.arange(2 * sub * (n - 1) + 2) * (hh / 2))
        controls = [(a, b, de0 + c, T) for a, b, c in zip(da, dr, de)]

        def ctl(i, j, half=0):
            return controls[2 * (i * sub + j) + half]

        for i in range(n):
            t = i * dt
            c = ctl(i, 0)
            d, a = self.rates(x, c)
            u, v, w = x[:3]
            Vt = math.sqrt(u * u + v * v + w * w)
            rows.append([t, Vt, math.atan2(w, u), math.asin(v / Vt), *x[3:6], *d[3:6], *x[6:9], *a, c[0], c[1],
                         c[2], self.rho, x[9]])
            if i == n - 1:
                break
            for j in range(sub):
                k1, _ = self.rates(x, ctl(i, j))
                k2, _ = self.rates(x + 0.5 * hh * k1, ctl(i, j, 1))
                k3, _ = self.rates(x + 0.5 * hh * k2, ctl(i, j, 1))
                k4, _ = self.rates(x + hh * k3, ctl(i, j, 2))
                x = x + hh / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        cols = ["t", "V", "alpha", "beta", "p", "q", "r", "pdot", "qdot", "rdot", "phi", "theta", "psi",
                "ax", "ay", "az", "da", "dr", "de", "rho", "h"]
        data = pd.DataFrame(rows, columns=cols)
        meta = {"aircraft": ATTAS.to_dict(), "sensors": {"accel_position": [0.0, 0.0, 0.0]},
                "source": "independent 6-DOF simulator (flightid.simulation.independent.sixdof)",
                "truth": {k: float(v) for k, v in self.lat.items()}}
        return FlightRecord(data, meta, "sixdof")


def sixdof_record(duration=40.0, inputs=default_inputs):
    """The ATTAS (160 kn lateral derivatives) flying ``inputs`` for ``duration`` s at 25 Hz."""
    lat = dict(attas_derivatives(160.0))
    return SixDof(lat).fly(inputs, duration=duration)


#: The sensor errors of the issue's check: biases on p, r, ay and beta, a 0.12 s delay on beta,
#: 1.5 % noise, the ATTAS accelerometer and nose-boom positions.
CHECK_SENSORS = {
    "name": "issue-4 check",
    "accel_position": [-1.010, 0.886, 0.103],
    "flow_position": [13.080, -0.010, -0.027],
    "noise_pct": 1.5,
    "noise_channels": ["beta", "p", "r", "phi", "ay", "pdot", "rdot", "alpha", "q", "theta", "ax", "az"],
    "channels": {"p": {"bias": 0.004}, "r": {"bias": -0.003}, "ay": {"bias": 0.06},
                 "beta": {"bias": 0.01, "delay": 0.12},
                 "V": {"noise_std": 0.2}, "psi": {"noise_std": 0.002}, "h": {"noise_std": 1.0}},
}
