"""Aerodynamic coefficients and regressors from measured data (the paper's eq. 3).

``coefficient_table`` gives Cy, Cl, Cn and CL, CD, Cm (CONVENTIONS.md "Longitudinal") from
the accelerations, rates and angular accelerations: one computation of the aerodynamic force
and moment, the accelerometer transferred to the CG (lever-arm terms), the thrust's force and
moment removed (the ``thrust`` channel along the sidecar's ``engines`` thrust line) and the
moments transferred to the sidecar's moment reference point. ``regressor_table`` gives the
normalised motion and control variables the estimators regress on. Angular accelerations
missing from the record come from a smoothing (Savitzky-Golay) differentiator.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from .units import G0
from .errors import FlightIDError
from .records import COEFFICIENTS, LONGITUDINAL_COEFFICIENTS, STAGE_CHANNELS, FlightRecord

#: Regressor columns: the contract's derivative names (p means p s/V, r means r s/V) and the
#: optional extras the paper adds for real data.
REGRESSOR_COLUMNS = ("beta", "p", "r", "da", "dr")
EXTRA_REGRESSORS = {"q": "q cbar/V", "betadot": "beta_dot s/V", "alphadot": "alpha_dot cbar/(2V)"}
#: The longitudinal regressor columns: q means q cbar/(2V), alpha2 alpha^2 (CONVENTIONS.md).
LONGITUDINAL_REGRESSOR_COLUMNS = ("alpha", "alpha2", "q", "de")

AXES = ("lateral", "longitudinal")
#: Channels each axis's coefficients need (qbar, or rho, besides).
COEFFICIENT_CHANNELS = {"lateral": ("V", "p", "r", "ay"), "longitudinal": STAGE_CHANNELS["longitudinal coefficients"][1:]}
AXIS_COEFFICIENTS = {"lateral": COEFFICIENTS, "longitudinal": LONGITUDINAL_COEFFICIENTS}


#: Longest Savitzky-Golay window of :func:`smooth_derivative` (s): short beside the short period
#: and the Dutch roll, long enough to hold the derivative noise of 1-5 % channel noise at 25 Hz.
DERIVATIVE_WINDOW_S = 0.28
#: :func:`smooth_derivative` takes the shortest window whose noise gain leaves the derivative's
#: white noise below this fraction of its amplitude.
DERIVATIVE_NOISE_FRACTION = 0.005


def smooth_derivative(t: np.ndarray, x: np.ndarray, window_s: float | None = None, order: int = 3,
                      max_window: int | None = None) -> np.ndarray:
    """Time derivative by a cubic Savitzky-Golay filter over about ``window_s`` seconds; None:
    the shortest window (5 samples up to DERIVATIVE_WINDOW_S) whose noise gain on the channel's
    measured white noise (:func:`~.statistics.white_noise_std`) keeps the derivative's noise below
    DERIVATIVE_NOISE_FRACTION of its amplitude. A longer window than the noise asks for only
    rounds the kinks that a control step puts into the rate (its acceleration steps).
    ``max_window`` (samples) caps the window (a short stretch of :func:`piecewise_derivative`)."""
    from scipy.signal import savgol_coeffs, savgol_filter  # imported here: scipy.signal costs ~1 s at start-up

    from .statistics import white_noise_std

    dt = float((t[-1] - t[0]) / (len(t) - 1))

    def window(seconds):
        return max(int(round(seconds / dt)), order + 2) | 1  # odd, long enough for the polynomial

    longest = window(DERIVATIVE_WINDOW_S if window_s is None else window_s)
    if max_window is not None:
        longest = min(longest, (max_window - 1) | 1)
    if longest > len(x):
        raise FlightIDError(f"record too short ({len(x)} samples) to differentiate over {longest * dt:g} s")
    win = longest
    if window_s is None:
        sigma = white_noise_std(x)
        amplitude = float(np.max(np.abs(savgol_filter(x, longest, order, deriv=1, delta=dt, mode="interp"))))
        for w in range(order + 2 | 1, longest, 2):
            if sigma * float(np.linalg.norm(savgol_coeffs(w, order, deriv=1, delta=dt))) <= DERIVATIVE_NOISE_FRACTION * amplitude:
                win = w
                break
    return savgol_filter(x, win, order, deriv=1, delta=dt, mode="interp")


#: The control inputs whose steps :func:`angular_accelerations` differentiates across.
CONTROL_CHANNELS = ("da", "dr", "de")


def piecewise_constant(x: np.ndarray) -> bool:
    """Whether a control input moves in steps: it changes, and holds its value exactly over
    most sample intervals (a simulator's held inputs)."""
    d = np.abs(np.diff(np.asarray(x, dtype=float)))
    span = float(np.ptp(x)) if len(x) else 0.0
    return span > 0 and float(np.mean(d <= 1e-12 * span)) >= 0.5


def control_steps(record: FlightRecord) -> np.ndarray:
    """Sample indices k where a piecewise-constant control input (:func:`piecewise_constant`)
    jumps between samples k - 1 and k and holds its value for two samples on either side: the
    rates have a kink there, their accelerations a step. (A surface that ramps over several
    samples, as through an actuator, has no such jump: its kinks are rounded already.)"""
    steps = []
    for c in CONTROL_CHANNELS:
        if record.has(c) and piecewise_constant(record[c]):
            held = np.diff(record[c]) == 0  # held[k]: equal at k and k + 1
            k = np.flatnonzero(~held) + 1
            k = k[(k >= 2) & (k <= len(held) - 1)]
            steps.append(k[held[k - 2] & held[k]])
    return np.unique(np.concatenate(steps)) if steps else np.zeros(0, dtype=int)


def piecewise_derivative(t: np.ndarray, x: np.ndarray, breaks) -> np.ndarray:
    """:func:`smooth_derivative` of each stretch between ``breaks`` (sample indices starting a
    stretch) on its own, so that no window straddles a kink; a stretch too short for the
    cubic filter is differentiated by second-order differences (a 2-sample one by its slope;
    :func:`control_steps` leaves none shorter)."""
    out = np.empty(len(x))
    edges = [0] + [int(b) for b in breaks if 0 < b < len(x)] + [len(x)]
    for i, j in zip(edges[:-1], edges[1:]):
        if j - i >= 7:
            out[i:j] = smooth_derivative(t[i:j], x[i:j], max_window=j - i)
        else:
            out[i:j] = np.gradient(x[i:j], t[i:j])
    return out


def angular_accelerations(record: FlightRecord) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """pdot, qdot, rdot: the record's own, or differentiated from p, q, r (across the steps of
    piecewise-constant control inputs stretch by stretch: :func:`piecewise_derivative`)."""
    t = record.t
    out = []
    breaks = None
    for rate in ("p", "q", "r"):
        if record.has(rate + "dot"):
            out.append(record[rate + "dot"])
        elif record.has(rate):
            breaks = control_steps(record) if breaks is None else breaks
            out.append(piecewise_derivative(t, record[rate], breaks) if len(breaks) else smooth_derivative(t, record[rate]))
        else:
            out.append(np.zeros(len(t)))
    return tuple(out)


def rates(record: FlightRecord) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """p, q, r; a rate the record lacks is taken as zero (q of a lateral record, p and r of a
    longitudinal one)."""
    return tuple(record[c] if record.has(c) else np.zeros(len(record)) for c in ("p", "q", "r"))


def accel_at(a: np.ndarray, omega: np.ndarray, omega_dot: np.ndarray, displacement) -> np.ndarray:
    """Specific force at a point displaced by ``displacement`` (m) from where ``a`` is given,
    on a rigid body: a + omega_dot x d + omega x (omega x d). Arrays of shape (n, 3)."""
    d = np.broadcast_to(np.asarray(displacement, dtype=float), a.shape)
    return a + np.cross(omega_dot, d) + np.cross(omega, np.cross(omega, d))


def transfer_to_cg(a_sensor: np.ndarray, omega: np.ndarray, omega_dot: np.ndarray, position) -> np.ndarray:
    """Specific force at the CG from an accelerometer at ``position`` (m from the CG):
    a_cg = a_sensor - omega_dot x r - omega x (omega x r). Arrays of shape (n, 3)."""
    return accel_at(a_sensor, omega, omega_dot, -np.asarray(position, dtype=float))


def coefficient_axes(record: FlightRecord, axis: str | None = None) -> tuple[str, ...]:
    """The axes whose coefficients to compute: ``axis`` ('lateral', 'longitudinal' or 'both'),
    or for None every axis the record carries the coefficients or the channels of (the
    longitudinal one also needs the mean chord)."""
    if axis == "both":
        return AXES
    if axis in AXES:
        return (axis,)
    if axis is not None:
        raise FlightIDError(f"axis must be lateral, longitudinal or both, got {axis!r}")
    chord = np.isfinite(record.aircraft.cbar)
    axes = tuple(a for a in AXES if all(record.has(c) for c in AXIS_COEFFICIENTS[a])
                 or (record.has(*COEFFICIENT_CHANNELS[a]) and (a == "lateral" or chord)))
    if not axes:
        raise FlightIDError(f"{record.name}: neither the lateral channels (V, p, r, ay) nor the longitudinal ones "
                            "(V, alpha, q, ax, az) are there for aerodynamic coefficients")
    return axes


def thrust_line(record: FlightRecord) -> tuple[np.ndarray, float]:
    """``engines.thrust_position`` (m from the CG, body axes; the CG if absent) and
    ``engines.thrust_inclination`` (rad above body x; 0 if absent) of the sidecar."""
    engines = record.meta.get("engines") or {}
    if not isinstance(engines, dict):
        raise FlightIDError(f"{record.name}: sidecar 'engines' must be an object with thrust_position, thrust_inclination")
    try:
        pos = np.asarray(engines.get("thrust_position", (0.0, 0.0, 0.0)), dtype=float)
        inclination = float(engines.get("thrust_inclination", 0.0))
    except (TypeError, ValueError):
        pos, inclination = np.full(1, np.nan), np.nan
    if pos.shape != (3,) or not np.all(np.isfinite(pos)) or not np.isfinite(inclination):
        raise FlightIDError(f"{record.name}: sidecar engines.thrust_position must be [x, y, z] in metres "
                            "and engines.thrust_inclination a number of radians")
    return pos, inclination


def aerodynamic_loads(record: FlightRecord) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """Aerodynamic force (N, body axes) and moment (N m, about the moment reference point)
    of each sample, both (n, 3), and notes on what was assumed.

    The force is the mass times the specific force at the CG (the accelerometer transferred
    with the lever-arm terms) less the thrust ``T (cos i, 0, -sin i)``; the moment is the
    Euler equations' less the thrust's moment about the CG, then transferred to the reference
    point P: M_P = M_cg - r_P x F. Absent a ``thrust`` channel the thrust is taken as zero.
    """
    ac = record.aircraft
    p, q, r = rates(record)
    pdot, qdot, rdot = angular_accelerations(record)
    n = len(p)
    omega = np.column_stack([p, q, r])
    omega_dot = np.column_stack([pdot, qdot, rdot])
    a = np.column_stack([record[c] if record.has(c) else np.full(n, g) for c, g in (("ax", 0.0), ("ay", 0.0), ("az", -G0))])
    force = ac.mass * transfer_to_cg(a, omega, omega_dot, record.sensor_position("accel_position"))
    L = pdot * ac.Ix - rdot * ac.Ixz - p * q * ac.Ixz + q * r * (ac.Iz - ac.Iy)
    M = qdot * ac.Iy + p * r * (ac.Ix - ac.Iz) + (p * p - r * r) * ac.Ixz
    N = rdot * ac.Iz - pdot * ac.Ixz + q * r * ac.Ixz - p * q * (ac.Ix - ac.Iy)
    moment = np.column_stack([L, M, N])
    notes = []
    if record.has("thrust"):
        pos, inclination = thrust_line(record)
        T = record["thrust"]
        thrust = np.column_stack([T * np.cos(inclination), np.zeros(n), -T * np.sin(inclination)])
        force = force - thrust
        moment = moment - np.cross(np.broadcast_to(pos, thrust.shape), thrust)
        if "engines" not in record.meta:
            notes.append("no sidecar 'engines': thrust taken through the CG along body x")
    else:
        notes.append("no 'thrust' channel: thrust taken as zero")
    ref = np.asarray(ac.moment_reference, dtype=float)
    if np.any(ref != 0):
        moment = moment - np.cross(np.broadcast_to(ref, force.shape), force)
    return force, moment, notes


def coefficient_table(record: FlightRecord, axis: str | None = None) -> pd.DataFrame:
    """Cy, Cl, Cn (eq. 3) and CL, CD, Cm (stability axes, CONVENTIONS.md) of the record, about
    the moment reference point, for ``axis`` (see :func:`coefficient_axes`; None: what the
    record has). ``attrs["notes"]`` says what was assumed (thrust absent, ...).

    An axis whose coefficients the record already carries is taken as it is.
    """
    axes = coefficient_axes(record, axis)
    computed = [a for a in axes if not all(record.has(c) for c in AXIS_COEFFICIENTS[a])]
    for a in computed:
        record.require(COEFFICIENT_CHANNELS[a] + ("qbar",), f"{a} aerodynamic coefficients")
    out, notes = {}, []
    if computed:
        ac = record.aircraft
        force, moment, notes = aerodynamic_loads(record)
        qS = record["qbar"] * ac.S
    for a in axes:
        if a not in computed:
            out.update({c: record[c] for c in AXIS_COEFFICIENTS[a]})
        elif a == "lateral":
            out.update({"Cy": force[:, 1] / qS, "Cl": moment[:, 0] / (qS * ac.s), "Cn": moment[:, 2] / (qS * ac.s)})
        else:
            chord = _chord(ac, f"{record.name}: Cm")
            alpha = alpha_at_cg(record)
            CX, CZ = force[:, 0] / qS, force[:, 2] / qS
            out.update({"CL": CX * np.sin(alpha) - CZ * np.cos(alpha), "CD": -CX * np.cos(alpha) - CZ * np.sin(alpha),
                        "Cm": moment[:, 1] / (qS * chord)})
    table = pd.DataFrame(out)
    table.attrs["notes"] = notes if "longitudinal" in computed else []  # the thrust matters to CL, CD, Cm
    return table


def acceleration_dependence(record: FlightRecord, coefficient: str, channel: str) -> tuple[np.ndarray, np.ndarray]:
    """(slope, offset) with ``coefficient = slope * record[channel] + offset`` at every sample:
    how a computed coefficient (Cm, ...) depends on a measured angular acceleration (qdot, ...)
    it is computed from. Exact, as every coefficient is linear in the accelerations."""
    axis = "lateral" if coefficient in AXIS_COEFFICIENTS["lateral"] else "longitudinal"
    zero, one = np.zeros(len(record)), np.ones(len(record))
    offset = coefficient_table(record.with_channels(**{channel: zero}), axis)[coefficient].to_numpy()
    slope = coefficient_table(record.with_channels(**{channel: one}), axis)[coefficient].to_numpy() - offset
    return slope, offset


def flow_angle_at_cg(record: FlightRecord, angle: str) -> np.ndarray:
    """``alpha`` or ``beta`` at the CG from vanes at the sidecar's ``flow_position``: the
    rotation adds omega x r_f to the local flow, so to first order
    alpha_vane = alpha_cg + (p y_f - q x_f) / V and beta_vane = beta_cg + (r x_f - p z_f) / V."""
    pos = record.sensor_position("flow_position")
    measured = record[angle]
    if not np.any(pos):
        return measured
    p, q, r = rates(record)
    local = p * pos[1] - q * pos[0] if angle == "alpha" else r * pos[0] - p * pos[2]
    return measured - local / record["V"]


def alpha_at_cg(record: FlightRecord) -> np.ndarray:
    return flow_angle_at_cg(record, "alpha")


def sideslip_at_cg(record: FlightRecord) -> np.ndarray:
    return flow_angle_at_cg(record, "beta")


def regressor_table(record: FlightRecord, extra=(), axis: str | None = "lateral") -> pd.DataFrame:
    """The regressors of ``axis`` ('lateral' by default, 'longitudinal', 'both', or None: what
    the record has, as :func:`coefficient_axes`):

    - lateral: beta (at the CG), p s/V, r s/V, da, dr (columns beta, p, r, da, dr);
    - longitudinal: alpha (at the CG), alpha^2, q cbar/(2V), de (columns alpha, alpha2, q, de);

    and any of the extras ``q`` (q cbar/V, lateral only: the longitudinal q is q cbar/(2V)),
    ``betadot`` (beta_dot s/V) and ``alphadot`` (alpha_dot cbar/(2V))."""
    axes = coefficient_axes(record, axis)
    if "lateral" in axes:
        record.require(("V", "beta", "p", "r", "da", "dr"), "regressors")
    if "longitudinal" in axes:
        record.require(STAGE_CHANNELS["longitudinal regressors"], "longitudinal regressors")
    ac = record.aircraft
    V = record["V"]
    table = {}
    if "lateral" in axes:
        table.update({"beta": sideslip_at_cg(record), "p": record["p"] * ac.s / V, "r": record["r"] * ac.s / V,
                      "da": record["da"], "dr": record["dr"]})
    if "longitudinal" in axes:
        chord = _chord(ac, "the longitudinal regressors")
        alpha = alpha_at_cg(record)
        table.update({"alpha": alpha, "alpha2": alpha * alpha, "q": record["q"] * chord / (2 * V), "de": record["de"]})
    for name in extra:
        if name == "q":
            if "longitudinal" in axes:
                raise FlightIDError("extra regressor q (q cbar/V) clashes with the longitudinal q (q cbar/(2V))")
            record.require(("q",), "regressor q cbar/V")
            table["q"] = record["q"] * _chord(ac, "regressor q cbar/V") / V
        elif name == "betadot":
            table["betadot"] = smooth_derivative(record.t, table["beta"] if "beta" in table else sideslip_at_cg(record)) * ac.s / V
        elif name == "alphadot":
            alpha = table["alpha"] if "alpha" in table else alpha_at_cg(record)
            table["alphadot"] = smooth_derivative(record.t, alpha) * _chord(ac, "regressor alphadot") / (2 * V)
        else:
            raise FlightIDError(f"unknown extra regressor '{name}' (known: {', '.join(EXTRA_REGRESSORS)})")
    return pd.DataFrame(table)


def _chord(ac, what: str) -> float:
    if not np.isfinite(ac.cbar):
        raise FlightIDError(f"{what} needs the mean chord 'cbar' in the sidecar")
    return ac.cbar


def stacked_tables(records, extra=(), axis: str = "lateral") -> tuple[pd.DataFrame, pd.DataFrame]:
    """Regressors and coefficients of ``axis`` of several records, one after the other."""
    recs = records if isinstance(records, (list, tuple)) else [records]
    X = pd.concat([regressor_table(r, extra, axis) for r in recs], ignore_index=True)
    Y = pd.concat([coefficient_table(r, axis) for r in recs], ignore_index=True)
    return X, Y
