"""The records as the reconstruction sees them: inputs, observations, gravity, noise levels."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import FlightIDError
from ..kinematics import angular_accelerations, transfer_to_cg
from ..records import FlightRecord
from ..records.gravity import gravity_of
from ..statistics import white_noise_std
from .model import INPUTS, NZ, OBSERVATIONS

MIN_RECONSTRUCTION_SAMPLES = 50
#: Lower limits of the noise levels (sensor resolution), per channel, SI units.
NOISE_FLOOR = {"ax": 2e-3, "ay": 2e-3, "az": 2e-3, "p": 2e-5, "q": 2e-5, "r": 2e-5,
               "V": 0.02, "alpha": 5e-5, "beta": 5e-5, "phi": 5e-5, "theta": 5e-5, "psi": 5e-5, "h": 0.1}
#: Observations a record may lack (or carry as a constant placeholder) without a warning.
OPTIONAL_OBSERVATIONS = ("psi", "h")
#: The channels of each axis (psi and h, optional, are on neither).
AXIS_CHANNELS = {"longitudinal": ("ax", "az", "q", "V", "alpha", "theta"), "lateral": ("ay", "p", "r", "beta", "phi")}


def shift(t: np.ndarray, x: np.ndarray, delay: float) -> np.ndarray:
    """x(t + delay): a channel with its delay shifted out, interpolated between its samples
    (by sample index, with the record's mean interval, so that a whole-sample delay copies
    samples exactly whatever the rounding of ``t``); NaN beyond the record's ends, where the
    corrected record is trimmed (:func:`finite_span`)."""
    if delay == 0:
        return x.copy()
    n = len(t)
    steps = delay / ((t[-1] - t[0]) / (n - 1))
    if abs(steps - round(steps)) < 1e-6:
        steps = float(round(steps))
    k = np.arange(n, dtype=float)
    return np.interp(k + steps, k, x, left=np.nan, right=np.nan)


def finite_span(columns) -> tuple[int, int]:
    """The first row and one past the last row where every array of ``columns`` is finite,
    (0, 0) where no row is."""
    ok = np.logical_and.reduce([np.isfinite(np.asarray(c, dtype=float)) for c in columns])
    rows = np.flatnonzero(ok)
    return (int(rows[0]), int(rows[-1]) + 1) if rows.size else (0, 0)


@dataclass
class Segment:
    """One record prepared for the filter."""

    record: FlightRecord
    t: np.ndarray
    inputs: np.ndarray        # (n, 7): ax, ay, az at the CG, p, q, r (measured, errors in), g
    obs: np.ndarray           # (n, 7): measured observations (psi unwrapped), NaN where absent
    omega_dot: np.ndarray     # (n, 3)
    accel_position: np.ndarray
    flow_position: np.ndarray
    gravity: float            # m/s^2, the kinematics' g for this record
    gravity_source: str
    dead: tuple = ()          # observed channels left out because they are constant
    unexcited: tuple = ()     # axes whose every channel is constant (:func:`unexcited_axes`)


def unexcited_axes(rec: FlightRecord) -> tuple:
    """The axes the record does not excite. The rule: a constant channel is a dead sensor only
    where another channel of its axis moves; where every channel of an axis is constant (a
    longitudinal record with ay, p, r, beta and phi held at trim) the axis was not excited, and
    its channels are taken as recorded."""
    return tuple(axis for axis, chans in AXIS_CHANNELS.items()
                 if all(np.ptp(rec[ch]) == 0 for ch in chans if rec.has(ch)))


def _check_input(rec: FlightRecord, ch: str) -> None:
    """Refuse a dead input. Unlike an observation it cannot be left out: it drives the
    kinematics, and taking it as zero would feed the whole true signal into the model as an
    error (sensible only if the aircraft truly did not move on that axis, which the data cannot
    tell)."""
    x = rec[ch]
    if np.ptp(x) == 0:
        raise FlightIDError(f"{rec.name}: channel '{ch}' is constant ({x[0]:g} in every sample): a dead sensor; "
                            f"{ch} drives the kinematics (an input, not an observation), so the flight-path "
                            "reconstruction cannot run without it: repair the channel or leave the record out")


def _observations(rec: FlightRecord, observe, held=()) -> tuple[np.ndarray, tuple]:
    """The observation matrix (NaN columns for the channels not observed) and the observed
    channels left out because they are constant (a dead sensor). A channel of ``held`` (of an
    unexcited axis) is not observed either, but it is no dead sensor: its constant values
    tell the filter nothing the exact, constant inputs of that axis do not, and as observations
    their zero innovations would dilute the consistency test."""
    obs = np.full((len(rec), NZ), np.nan)
    dead = []
    for i, ch in enumerate(OBSERVATIONS):
        if ch not in observe or not rec.has(ch) or ch in held:
            continue
        if np.ptp(rec[ch]) == 0:
            if ch not in OPTIONAL_OBSERVATIONS:
                dead.append(ch)
            continue
        obs[:, i] = np.unwrap(rec[ch]) if ch == "psi" else rec[ch]
    return obs, tuple(dead)


def segment(rec: FlightRecord, observe, sensor_positions: str, gravity) -> Segment:
    """``rec`` checked and prepared: accelerations transferred to the CG, observations chosen."""
    rec.check("reconstruct")
    if len(rec) < MIN_RECONSTRUCTION_SAMPLES:
        raise FlightIDError(f"{rec.name}: too few samples ({len(rec)}) for a flight-path reconstruction; "
                            f"at least {MIN_RECONSTRUCTION_SAMPLES} are needed")
    unexcited = unexcited_axes(rec)
    held = [ch for axis in unexcited for ch in AXIS_CHANNELS[axis]]
    for ch in INPUTS:
        if ch not in held:
            _check_input(rec, ch)
    omega = np.column_stack([rec["p"], rec["q"], rec["r"]])
    omega_dot = np.column_stack(angular_accelerations(rec))
    if sensor_positions == "cg":
        pa, pf = np.zeros(3), np.zeros(3)
    else:
        pa, pf = rec.sensor_position("accel_position"), rec.sensor_position("flow_position")
    a_cg = transfer_to_cg(np.column_stack([rec["ax"], rec["ay"], rec["az"]]), omega, omega_dot, pa)
    g, g_source = gravity_of(rec, gravity)
    inputs = np.column_stack([a_cg, omega, np.full(len(rec), g)])
    obs, dead = _observations(rec, observe, held)
    return Segment(rec, rec.t, inputs, obs, omega_dot, pa, pf, g, g_source, dead, unexcited)


def segments(records, observe, sensor_positions: str, gravity, warnings: list) -> list[Segment]:
    """Every record prepared (one sample interval for all); a warning for each dead channel and
    each unexcited axis."""
    segs = []
    for rec in records:
        if segs and abs(rec.dt - segs[0].record.dt) > 1e-3 * segs[0].record.dt:
            raise FlightIDError(f"{rec.name}: sample interval {rec.dt:g} s differs from "
                                f"{segs[0].record.name}'s {segs[0].record.dt:g} s; resample first")
        s = segment(rec, observe, sensor_positions, gravity)
        for axis in s.unexcited:
            warnings.append(f"{rec.name}: every {axis} channel ({', '.join(AXIS_CHANNELS[axis])}) is constant: the "
                            f"{axis} axis is not excited; its channels are kept as recorded, not observed, and their "
                            "sensor errors and delays are not estimated")
        for ch in s.dead:
            warnings.append(f"{rec.name}: channel '{ch}' is constant ({rec[ch][0]:g} in every sample), a dead "
                            f"sensor: left out of the observations; its corrected values are the reconstructed "
                            f"{ch}_s")
        segs.append(s)
    if all(np.all(np.isnan(s.obs)) for s in segs):
        raise FlightIDError("reconstruction: no channel left to observe")
    return segs


def noise_levels(segs, given: dict, output_error_noise: dict | None) -> tuple[np.ndarray, np.ndarray]:
    """Input and observation noise std (``given``, or estimated from the second differences,
    :func:`~flightid.statistics.white_noise_std`, with a floor; the inputs'
    ``output_error_noise`` where the inputs are taken as exact)."""
    def level(ch, arrays):
        if ch in given:
            return float(given[ch])
        vals = [white_noise_std(a[np.isfinite(a)], order=2) for a in arrays if np.sum(np.isfinite(a)) > 10]
        return max(float(np.median(vals)) if vals else 0.0, NOISE_FLOOR[ch])

    if output_error_noise is not None:
        sig_in = np.array([output_error_noise[ch] for ch in INPUTS])
    else:
        sig_in = np.array([level(ch, [s.inputs[:, i] for s in segs]) for i, ch in enumerate(INPUTS)])
    sig_z = np.array([level(ch, [s.obs[:, i] for s in segs]) for i, ch in enumerate(OBSERVATIONS)])
    return sig_in, sig_z
