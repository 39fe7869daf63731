"""Plausibility checks of a channel table: sample count, finiteness, uniform time, the
magnitudes of angles and rates, and units by kinematic consistency (:mod:`.kinematic_units`).

A table that passed is remembered by its content (the channel names and a hash of the values):
the estimators, their axis selection and their coefficient fits each check the record they
are given, and the kinematic check of the units costs as much as a small fit.
"""

from __future__ import annotations

import hashlib
import threading
from collections import OrderedDict

import numpy as np
import pandas as pd

from ..errors import FlightIDError
from .channels import MIN_SAMPLES, PLAUSIBLE_DEGREES, PLAUSIBLE_RADIANS
from .kinematic_units import check_units_by_kinematics

#: How many tables that passed :func:`check_frame` are remembered (the oldest forgotten first).
PASSED_TABLES = 64
_passed: OrderedDict = OrderedDict()
_passed_lock = threading.Lock()  # a campaign's thread workers check at once


def _content_key(data: pd.DataFrame, values: np.ndarray) -> tuple:
    """The channel names, the shape and a hash of the values of a table: equal for equal content."""
    digest = hashlib.blake2b(np.ascontiguousarray(values).tobytes(), digest_size=16).digest()
    return tuple(map(str, data.columns)), values.shape, digest


def check_frame(data: pd.DataFrame, name: str = "record") -> None:
    """Sample count, finiteness, uniform time and radian plausibility of a channel table; a
    table of the same content as one that passed is not checked again (the name only words
    the errors)."""
    n = len(data)
    if n < MIN_SAMPLES:
        raise FlightIDError(f"{name}: too few samples ({n}); at least {MIN_SAMPLES} are needed")
    values = data.to_numpy(dtype=float)
    key = _content_key(data, values)
    with _passed_lock:
        if key in _passed:
            _passed.move_to_end(key)
            return
    _check_frame(data, values, name)
    with _passed_lock:
        _passed[key] = True
        while len(_passed) > PASSED_TABLES:
            _passed.popitem(last=False)


def _check_frame(data: pd.DataFrame, values: np.ndarray, name: str) -> None:
    """The checks of :func:`check_frame` (``values``: the table as floats); raises on the first problem."""
    n = len(data)
    bad_rows = np.where(~np.all(np.isfinite(values), axis=1))[0]
    if bad_rows.size:
        cols = [c for c in data.columns if not np.all(np.isfinite(data[c].to_numpy(dtype=float)))]
        raise FlightIDError(
            f"{name}: NaN or inf values in {len(bad_rows)} row(s) ({_ranges(bad_rows)}) of channel(s) {', '.join(cols)}"
        )
    t = data["t"].to_numpy(dtype=float)
    dt = np.diff(t)
    if np.any(dt <= 0):
        i = int(np.argmax(dt <= 0))
        raise FlightIDError(f"{name}: time not increasing at row {i + 1} (t = {t[i + 1]:g} s)")
    mean_dt = (t[-1] - t[0]) / (n - 1)
    if np.max(np.abs(dt - mean_dt)) > 0.01 * mean_dt:
        i = int(np.argmax(np.abs(dt - mean_dt)))
        raise FlightIDError(
            f"{name}: time not uniformly sampled (step {dt[i]:g} s at row {i + 1}, mean {mean_dt:g} s); "
            "resample or split the record"
        )
    check_magnitudes(data, name)
    if "V" in data and np.any(data["V"].to_numpy(dtype=float) <= 0):
        raise FlightIDError(f"{name}: channel 'V' (true airspeed) must be positive")
    check_units_by_kinematics(data, name)


def check_magnitudes(data: pd.DataFrame, name: str = "record") -> None:
    """Angles and rates beyond their radian limit: degrees where they fit the degree range of
    the channel, otherwise an implausible value (a unit or logging error of another kind)."""
    for ch, limit in PLAUSIBLE_RADIANS.items():
        if ch not in data:
            continue
        values = np.abs(data[ch].to_numpy(dtype=float))
        i = int(np.argmax(values))
        peak = float(values[i])
        if peak <= limit:
            continue
        rate = ch in ("p", "q", "r")
        unit = "rad/s" if rate else "rad"
        if peak <= PLAUSIBLE_DEGREES[ch]:
            raise FlightIDError(
                f"{name}: channel '{ch}' reaches {peak:.3g}, implausible in {unit}: degrees where radians are expected?")
        raise FlightIDError(
            f"{name}: channel '{ch}' reaches {peak:.3g} at row {i + 1}, an implausible value in {unit} "
            f"(and in {'deg/s' if rate else 'deg'}: beyond {PLAUSIBLE_DEGREES[ch]:g})")


def _ranges(rows: np.ndarray, most: int = 4) -> str:
    """Rows as 1-based data-row ranges, e.g. 'rows 12-40, 77'."""
    parts, start, prev = [], rows[0], rows[0]
    for r in list(rows[1:]) + [None]:
        if r is not None and r == prev + 1:
            prev = r
            continue
        parts.append(f"{start + 1}" if start == prev else f"{start + 1}-{prev + 1}")
        if r is not None:
            start = prev = r
    more = f", ... ({len(parts) - most} more)" if len(parts) > most else ""
    return "rows " + ", ".join(parts[:most]) + more
