"""Aerodynamic coefficients and regressors from measured data (the paper's eq. 3).

``coefficient_table`` gives Cy, Cl, Cn from the accelerations, rates and angular
accelerations, the accelerometer transferred to the CG (lever-arm terms) and the moments
transferred to the sidecar's moment reference point. ``regressor_table`` gives the
normalised motion and control variables the estimators regress on. Angular accelerations
missing from the record come from a smoothing (Savitzky-Golay) differentiator.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from .units import G0
from .errors import FlightIDError
from .records import COEFFICIENTS, FlightRecord

#: Regressor columns: the contract's derivative names (p means p s/V, r means r s/V) and the
#: optional extras the paper adds for real data.
REGRESSOR_COLUMNS = ("beta", "p", "r", "da", "dr")
EXTRA_REGRESSORS = {"q": "q cbar/V", "betadot": "beta_dot s/V"}


def smooth_derivative(t: np.ndarray, x: np.ndarray, window_s: float = 0.28, order: int = 3) -> np.ndarray:
    """Time derivative by a Savitzky-Golay filter over about ``window_s`` seconds."""
    from scipy.signal import savgol_filter  # imported here: scipy.signal costs ~1 s at start-up

    dt = float((t[-1] - t[0]) / (len(t) - 1))
    win = max(int(round(window_s / dt)), order + 2) | 1  # odd, long enough for the polynomial
    if win > len(x):
        raise FlightIDError(f"record too short ({len(x)} samples) to differentiate over {window_s:g} s")
    return savgol_filter(x, win, order, deriv=1, delta=dt, mode="interp")


def angular_accelerations(record: FlightRecord) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """pdot, qdot, rdot: the record's own, or differentiated from p, q, r."""
    t = record.t
    out = []
    for rate in ("p", "q", "r"):
        if record.has(rate + "dot"):
            out.append(record[rate + "dot"])
        elif record.has(rate):
            out.append(smooth_derivative(t, record[rate]))
        else:
            out.append(np.zeros(len(t)))
    return tuple(out)


def rates(record: FlightRecord) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """p, q, r; q taken as zero where a lateral record has no pitch rate."""
    return record["p"], (record["q"] if record.has("q") else np.zeros(len(record))), record["r"]


def accel_at(a: np.ndarray, omega: np.ndarray, omega_dot: np.ndarray, displacement) -> np.ndarray:
    """Specific force at a point displaced by ``displacement`` (m) from where ``a`` is given,
    on a rigid body: a + omega_dot x d + omega x (omega x d). Arrays of shape (n, 3)."""
    d = np.broadcast_to(np.asarray(displacement, dtype=float), a.shape)
    return a + np.cross(omega_dot, d) + np.cross(omega, np.cross(omega, d))


def transfer_to_cg(a_sensor: np.ndarray, omega: np.ndarray, omega_dot: np.ndarray, position) -> np.ndarray:
    """Specific force at the CG from an accelerometer at ``position`` (m from the CG):
    a_cg = a_sensor - omega_dot x r - omega x (omega x r). Arrays of shape (n, 3)."""
    return accel_at(a_sensor, omega, omega_dot, -np.asarray(position, dtype=float))


def coefficient_table(record: FlightRecord) -> pd.DataFrame:
    """Cy, Cl, Cn of the record (eq. 3), about the moment reference point.

    A record that already carries all three coefficients is taken as it is.
    """
    if all(record.has(c) for c in COEFFICIENTS):
        return pd.DataFrame({c: record[c] for c in COEFFICIENTS})
    record.require(("V", "p", "r", "ay", "qbar"), "aerodynamic coefficients")
    ac = record.aircraft
    p, q, r = rates(record)
    pdot, qdot, rdot = angular_accelerations(record)
    qbar = record["qbar"]
    n = len(p)
    omega = np.column_stack([p, q, r])
    omega_dot = np.column_stack([pdot, qdot, rdot])
    pos = record.sensor_position("accel_position")
    ax = record["ax"] if record.has("ax") else np.zeros(n)
    az = record["az"] if record.has("az") else np.full(n, -G0)
    a_cg = transfer_to_cg(np.column_stack([ax, record["ay"], az]), omega, omega_dot, pos)
    qS = qbar * ac.S
    Cy = ac.mass * a_cg[:, 1] / qS
    L = pdot * ac.Ix - rdot * ac.Ixz - p * q * ac.Ixz + q * r * (ac.Iz - ac.Iy)
    N = rdot * ac.Iz - pdot * ac.Ixz + q * r * ac.Ixz - p * q * (ac.Ix - ac.Iy)
    ref = np.asarray(ac.moment_reference, dtype=float)
    if np.any(ref != 0):
        # Moments about the reference point P: M_P = M_cg - r_P x F, F the external force
        # without gravity (thrust included, which is small in the lateral axes).
        F = ac.mass * a_cg
        M = np.column_stack([L, np.zeros(n), N]) - np.cross(np.broadcast_to(ref, F.shape), F)
        L, N = M[:, 0], M[:, 2]
    return pd.DataFrame({"Cy": Cy, "Cl": L / (qS * ac.s), "Cn": N / (qS * ac.s)})


def sideslip_at_cg(record: FlightRecord) -> np.ndarray:
    """beta at the CG from a vane at the sidecar's ``flow_position``: the rotation adds
    omega x r_f to the local flow, so beta_vane = beta_cg + (r x_f - p z_f) / V."""
    pos = record.sensor_position("flow_position")
    beta = record["beta"]
    if not np.any(pos):
        return beta
    return beta - (record["r"] * pos[0] - record["p"] * pos[2]) / record["V"]


def regressor_table(record: FlightRecord, extra=()) -> pd.DataFrame:
    """beta (at the CG), p s/V, r s/V, da, dr (columns beta, p, r, da, dr) and any of the
    extras ``q`` (q cbar/V) and ``betadot`` (beta_dot s/V)."""
    record.require(("V", "beta", "p", "r", "da", "dr"), "regressors")
    ac = record.aircraft
    V = record["V"]
    table = {"beta": sideslip_at_cg(record), "p": record["p"] * ac.s / V, "r": record["r"] * ac.s / V,
             "da": record["da"], "dr": record["dr"]}
    for name in extra:
        if name == "q":
            record.require(("q",), "regressor q cbar/V")
            if not np.isfinite(ac.cbar):
                raise FlightIDError("regressor q cbar/V needs the mean chord 'cbar' in the sidecar")
            table["q"] = record["q"] * ac.cbar / V
        elif name == "betadot":
            table["betadot"] = smooth_derivative(record.t, table["beta"]) * ac.s / V
        else:
            raise FlightIDError(f"unknown extra regressor '{name}' (known: {', '.join(EXTRA_REGRESSORS)})")
    return pd.DataFrame(table)


def stacked_tables(records, extra=()) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Regressors and coefficients of several records, one after the other."""
    recs = records if isinstance(records, (list, tuple)) else [records]
    X = pd.concat([regressor_table(r, extra) for r in recs], ignore_index=True)
    Y = pd.concat([coefficient_table(r) for r in recs], ignore_index=True)
    return X, Y
