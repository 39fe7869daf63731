"""Frequency-domain output error (``fdoe``) of the lateral model.

The lateral equations of :mod:`~flightid.models.lateral` linearised about each record's mean flight
condition (V, dynamic pressure, alpha, theta; u = V cos(alpha), w = V sin(alpha) held), states
x = (beta, p, r, phi), inputs u = (da, dr):

    beta' = (w p - u r + g cos(theta) phi) / V + qbar S Cy / (m V)
    Ix p' - Ixz r' = qbar S (s Cl - z_P Cy),   Iz r' - Ixz p' = qbar S (s Cn + x_P Cy)
    phi' = p + tan(theta) r  (Euler kinematics; ``phi' = p`` for the decoupled 3-DOF model)

with the derivative model of CONVENTIONS.md about the moment reference point P, and outputs
at the sensors: beta at the flow-angle sensor (beta + (x_f r - z_f p) / V), p, r, phi, and ay
at the accelerometer (Y/m + x_a r' - z_a p'). The outputs' finite Fourier transforms (means
removed, :func:`.frequency_domain.fourier_transform`) are fitted by the transfer functions
Z(f) = C (i w I - A)^-1 (B U(f) + Delta(f)) + D U(f) at the frequency grid, Delta(f) the
finite record's end terms from the states' deviations at its first and last sample (estimated
with the derivatives, per record). The bias terms drop out (not estimated). The fit is
maximum likelihood: weighted least squares (``scipy.optimize.least_squares``) with each
output's residual variance re-estimated between rounds; the std is the wider of the
frequency-domain Cramer-Rao bound (J'J)^-1 and the bound corrected for residuals correlated
across frequency (:func:`.frequency_domain.colored_covariance`). Start values: fdee.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from ..coefficients import stacked_tables
from ..errors import FlightIDError
from ..records import LATERAL_COEFFICIENTS, LATERAL_REGRESSORS, FlightRecord
from ..units import G0
from . import identifiability as ident
from ..base import check_choice
from .axis_fit import AxisFit
from .frequency_domain import (FREQUENCY_BAND, FREQUENCY_STEP, NOT_ESTIMATED, FrequencyDomain, FrequencyEquationError,
                               centred_fit, colored_covariance, correlated_lags, fourier_transform)
from ..models.lateral import KINEMATICS, uses_euler_kinematics

#: Outputs the model can fit, and the states.
OUTPUTS = ("beta", "p", "r", "phi", "ay")
STATES = ("beta", "p", "r", "phi")
DERIVATIVES = tuple(f"{c}_{x}" for c in LATERAL_COEFFICIENTS for x in LATERAL_REGRESSORS)
#: Rounds of (re-weight, fit): the output variances settle within a few.
WEIGHT_ROUNDS = 4


class _Flight:
    """One record linearised: the transforms of its outputs and inputs, and the model's
    transfer functions at the grid for a derivative matrix."""

    def __init__(self, rec: FlightRecord, grid: np.ndarray, outputs: tuple, euler: bool):
        ac = rec.aircraft
        self.V = float(np.mean(rec["V"]))
        alpha = float(np.mean(rec["alpha"])) if rec.has("alpha") else 0.0
        theta = float(np.mean(rec["theta"])) if rec.has("theta") else alpha
        self.u0, self.w0 = self.V * np.cos(alpha), self.V * np.sin(alpha)
        self.gc, self.tan = G0 * np.cos(theta), (np.tan(theta) if euler else 0.0)
        self.qS, self.m, self.s = float(np.mean(rec["qbar"])) * ac.S, ac.mass, ac.s
        self.inertia = (ac.Ix, ac.Iz, ac.Ixz)
        self.ref = np.asarray(ac.moment_reference, dtype=float)
        self.acc, self.flow = rec.sensor_position("accel_position"), rec.sensor_position("flow_position")
        self.rows = [OUTPUTS.index(o) for o in outputs]
        rec.require(outputs, "fdoe outputs")
        self.Z = fourier_transform(rec.t, np.column_stack([rec[o] for o in outputs]), grid)
        self.U = fourier_transform(rec.t, np.column_stack([rec["da"], rec["dr"]]), grid)
        states = np.column_stack([rec[x] for x in STATES])
        self.ends0 = np.concatenate([states[0] - states.mean(0), states[-1] - states.mean(0)])
        span = rec.t[-1] - rec.t[0]
        w = 2 * np.pi * grid
        ones = rec.dt * np.exp(np.outer(-1j * w, rec.t - rec.t[0])).sum(axis=1)  # transform of 1
        self.end_weights = np.stack([-(1 - ones / span), np.exp(-1j * w * span) - ones / span], axis=1)
        self.iw = 1j * w
        self.lags = correlated_lags(len(rec) * rec.dt, grid)

    def matrices(self, D: np.ndarray) -> tuple[np.ndarray, ...]:
        """A (4, 4), B (4, 2), C (n_out, 4), Dm (n_out, 2) for the (3, 5) derivative matrix D."""
        V, s, qS, m = self.V, self.s, self.qS, self.m
        Ix, Iz, Ixz = self.inertia
        scale = np.array([1.0, s / V, s / V])
        cx = [np.append(D[i, :3] * scale, 0.0) for i in range(3)]  # over beta, p, r, phi
        cu = [D[i, 3:] for i in range(3)]
        L = [qS * (s * cx[1] - self.ref[2] * cx[0]), qS * (s * cu[1] - self.ref[2] * cu[0])]
        N = [qS * (s * cx[2] + self.ref[0] * cx[0]), qS * (s * cu[2] + self.ref[0] * cu[0])]
        det = Ix * Iz - Ixz * Ixz
        pdot = [(Iz * L[i] + Ixz * N[i]) / det for i in range(2)]
        rdot = [(Ix * N[i] + Ixz * L[i]) / det for i in range(2)]
        kin = np.array([0.0, self.w0, -self.u0, self.gc]) / V
        A = np.array([kin + qS / (m * V) * cx[0], pdot[0], rdot[0], [0.0, 1.0, self.tan, 0.0]])
        B = np.array([qS / (m * V) * cu[0], pdot[1], rdot[1], [0.0, 0.0]])
        xa, za, xf, zf = self.acc[0], self.acc[2], self.flow[0], self.flow[2]
        C = np.array([[1.0, -zf / V, xf / V, 0.0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1],
                      qS / m * cx[0] + xa * rdot[0] - za * pdot[0]])
        Dm = np.array([[0.0, 0.0], [0, 0], [0, 0], [0, 0], qS / m * cu[0] + xa * rdot[1] - za * pdot[1]])
        return A, B, C[self.rows], Dm[self.rows]

    def model(self, D: np.ndarray, ends: np.ndarray) -> np.ndarray:
        """The outputs' transforms (n_freq, n_out) by the transfer functions."""
        A, B, C, Dm = self.matrices(D)
        forcing = self.U @ B.T + self.end_weights @ ends.reshape(2, 4)        # (n_f, 4)
        resolvent = self.iw[:, None, None] * np.eye(4) - A                   # (n_f, 4, 4)
        X = np.linalg.solve(resolvent, forcing[:, :, None])[:, :, 0]
        return X @ C.T + self.U @ Dm.T


class FrequencyOutputError(FrequencyDomain):
    """Frequency-domain output error of the lateral model (see the module docstring).

    Parameters
    ----------
    frequencies, band, step : the frequency grid, as fdee.
    outputs : the outputs fitted (default beta, p, r, phi, ay).
    kinematics : "auto" (Euler kinematics, except for records of the project's decoupled 3-DOF
        model), "euler" or "decoupled" (phidot = p): :data:`~flightid.models.lateral.KINEMATICS`.

    Std of an estimate: the wider of the frequency-domain Cramer-Rao bound and the one
    corrected for residuals correlated across frequency.
    """

    method = "fdoe"
    axis = "lateral"  # the lateral model only

    def __init__(self, frequencies: list[float] | None = None, band=FREQUENCY_BAND, step=FREQUENCY_STEP, outputs=OUTPUTS,
                 kinematics="auto"):
        super().__init__(frequencies, band, step)
        self.outputs = outputs
        self.kinematics = kinematics

    def _checked_options(self) -> None:
        super()._checked_options()
        check_choice("kinematics", self.kinematics, KINEMATICS)
        outs = self.outputs
        if isinstance(outs, str) or not isinstance(outs, (list, tuple)) or not outs:
            raise FlightIDError(f"outputs must be a list of {', '.join(OUTPUTS)}; got {outs!r}")
        for o in outs:
            check_choice("each output", o, OUTPUTS)

    def _fit_axis(self, recs: list[FlightRecord], axis: str) -> AxisFit:
        from scipy.optimize import least_squares  # deferred: scipy.optimize is slow to import; only a fit needs it

        grid = self._grid()
        self._checked_records(recs, grid)
        start = FrequencyEquationError(self.frequencies, self.band, self.step, axis="lateral").fit(recs)
        flights = [_Flight(r, grid, tuple(self.outputs), uses_euler_kinematics(r, self.kinematics)) for r in recs]
        theta = np.concatenate([[start.value(n) for n in DERIVATIVES]] + [f.ends0 for f in flights])
        weights, evaluations = np.ones(len(self.outputs)), 0
        for _ in range(WEIGHT_ROUNDS):
            weights = _output_weights(flights, theta, weights)
            sol = least_squares(lambda th: _residuals(flights, th, weights), theta, method="lm", x_scale="jac")
            theta, evaluations = sol.x, evaluations + int(sol.nfev)
        std, source = _bounds(flights, sol)
        params = {n: {"value": float(theta[i]), "std": float(std[i])} for i, n in enumerate(DERIVATIVES)}
        tables = _tables(recs)
        regressors = pd.concat([X for X, _ in tables], ignore_index=True)
        diagnoses = ident.diagnose_models(regressors, {c: LATERAL_REGRESSORS for c in LATERAL_COEFFICIENTS})
        diagnosis = diagnoses["Cy"]
        ident.mark_unidentifiable(params, diagnosis)
        fit = centred_fit(tables, params)
        diagnostics = {"identifiability": diagnosis.to_dict(), "samples": int(sum(len(r) for r in recs)),
                       "frequencies_hz": [float(f) for f in grid], "outputs": list(self.outputs),
                       "outputs_fit": _outputs_fit(flights, theta, self.outputs), "std_source": source,
                       "residual_evaluations": evaluations, "start": "fdee",
                       "not_estimated": {f"{c}_0": NOT_ESTIMATED for c in LATERAL_COEFFICIENTS}}
        return AxisFit(params, fit, ident.diagnosis_warnings(diagnoses), diagnostics)


def _tables(recs) -> list:
    """Each record's lateral regressor and coefficient tables."""
    return [stacked_tables([r], (), "lateral") for r in recs]


def _split(flights, theta) -> tuple[np.ndarray, list[np.ndarray]]:
    D = theta[:15].reshape(3, 5)
    return D, [theta[15 + 8 * i: 23 + 8 * i] for i in range(len(flights))]


def _errors(flights, theta) -> list[np.ndarray]:
    D, ends = _split(flights, theta)
    return [f.Z - f.model(D, e) for f, e in zip(flights, ends)]


def _stacked(E: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """(n_freq, 2 n_out) real rows of weighted complex residuals (n_freq, n_out)."""
    return np.concatenate([E.real * weights, E.imag * weights], axis=1)


def _residuals(flights, theta, weights) -> np.ndarray:
    return np.concatenate([_stacked(E, weights).ravel() for E in _errors(flights, theta)])


def _output_weights(flights, theta, previous) -> np.ndarray:
    """1 / the std of each output's real and imaginary residual parts, pooled over the records."""
    E = np.concatenate(_errors(flights, theta))
    var = np.mean(np.abs(E) ** 2, axis=0) / 2
    return np.where(var > 0, 1.0 / np.sqrt(np.where(var > 0, var, 1.0)), previous)


def _bounds(flights, sol) -> tuple[np.ndarray, str]:
    """Std of the 15 derivatives: the wider of the Cramer-Rao bound and the coloured one."""
    J = sol.jac
    M_inv = np.linalg.pinv(J.T @ J)
    blocks, start, r = [], 0, sol.fun
    for f in flights:
        n, width = len(f.Z), 2 * len(f.rows)
        stop = start + n * width
        blocks.append((J[start:stop].reshape(n, width, -1), r[start:stop].reshape(n, width), f.lags))
        start = stop
    plain = np.sqrt(np.clip(np.diag(M_inv), 0, None))[:15]
    colored = np.sqrt(np.clip(np.diag(colored_covariance(blocks, M_inv)), 0, None))[:15]
    wider = colored > plain
    return np.where(wider, colored, plain), ("residual-spectrum corrected" if wider.any() else "Cramer-Rao")


def _outputs_fit(flights, theta, outputs) -> dict:
    """{output: frequency-domain R^2} of the fitted transfer functions."""
    E = np.concatenate(_errors(flights, theta))
    Z = np.concatenate([f.Z for f in flights])
    return {o: float(1 - np.sum(np.abs(E[:, j]) ** 2) / np.sum(np.abs(Z[:, j]) ** 2)) for j, o in enumerate(outputs)}
