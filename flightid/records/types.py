"""The two types of the data contract: flight records and estimates.

A :class:`FlightRecord` is a uniformly sampled time history (a pandas DataFrame whose
columns are the channel names of ``CONVENTIONS.md``) plus its sidecar metadata; it is
stored as ``NAME.csv`` + ``NAME.json``. An :class:`Estimate` is a parameter table with
accuracy figures and diagnostics, stored as one JSON file. Every stage of the toolkit
reads and writes these two types and nothing else.
"""

from __future__ import annotations

import copy
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterable

import numpy as np
import pandas as pd

from ..aircraft import AircraftConstants
from ..errors import FlightIDError
from .channels import LATERAL_COEFFICIENTS, LONGITUDINAL_COEFFICIENTS, LONGITUDINAL_STAGES, STAGE_CHANNELS
from .checks import check_frame
from .files import atomic_write, check_writable, note_input
from .io import read_channels, read_json, record_paths, to_json

#: the suffixes of flight data in other formats, read by :mod:`flightid.importers`, not as records
FOREIGN_SUFFIXES = (".mat", ".asc", ".parquet", ".pq")


@dataclass
class FlightRecord:
    """One manoeuvre's time history and its sidecar.

    ``data`` holds the channels (SI units, radians), ``meta`` the sidecar: ``aircraft``
    (required), ``sensors``, ``source``, and for simulations ``truth`` and
    ``sensor_truth``, which no estimator may read.
    """

    data: pd.DataFrame
    meta: dict = field(default_factory=dict)
    name: str = "record"
    path: Path | None = None  # the CSV file it was read from, where it came from a file

    # ---- access -------------------------------------------------------------------
    def __getitem__(self, channel: str) -> np.ndarray:
        if channel == "qbar" and "qbar" not in self.data:
            self.require(["rho"], "dynamic pressure (qbar or rho)")
            return 0.5 * self["rho"] * self["V"] ** 2
        if channel == "rho" and "rho" not in self.data and "qbar" in self.data:
            return 2.0 * self["qbar"] / self["V"] ** 2  # the density from the dynamic pressure
        if channel not in self.data:
            raise FlightIDError(f"{self.name}: channel '{channel}' missing")
        return self.data[channel].to_numpy(dtype=float)

    def __len__(self) -> int:
        return len(self.data)

    def has(self, *channels: str) -> bool:
        return all(c in self.data or (c == "qbar" and "rho" in self.data) for c in channels)

    @property
    def t(self) -> np.ndarray:
        return self["t"]

    @property
    def dt(self) -> float:
        t = self.t
        return float((t[-1] - t[0]) / (len(t) - 1))

    @property
    def aircraft(self) -> AircraftConstants:
        if "aircraft" not in self.meta:
            raise FlightIDError(f"{self.name}: sidecar has no 'aircraft' section")
        return AircraftConstants.from_dict(self.meta["aircraft"])

    def sensor_position(self, key: str) -> np.ndarray:
        """Position of a sensor (``accel_position``, ``flow_position``) from the CG; CG if absent."""
        pos = (self.meta.get("sensors") or {}).get(key)
        if pos is None:
            return np.zeros(3)
        arr = np.asarray(pos, dtype=float)
        if arr.shape != (3,) or not np.all(np.isfinite(arr)):
            raise FlightIDError(f"{self.name}: sidecar sensors.{key} must be [x, y, z] in metres")
        return arr

    # ---- derived records -------------------------------------------------------
    def copy(self) -> "FlightRecord":
        return FlightRecord(self.data.copy(), copy.deepcopy(self.meta), self.name, self.path)

    def with_channels(self, **channels) -> "FlightRecord":
        """A copy with channels added or replaced (arrays of the record's length)."""
        out = self.copy()
        for k, v in channels.items():
            out.data[k] = np.asarray(v, dtype=float)
        return out

    def window(self, start: float | None = None, end: float | None = None) -> "FlightRecord":
        """The samples with start <= t <= end (seconds, record time)."""
        t = self.t
        lo = t[0] if start is None else start
        hi = t[-1] if end is None else end
        if lo > t[-1] + 1e-9 or hi < t[0] - 1e-9 or hi <= lo:
            raise FlightIDError(
                f"{self.name}: window {lo:g}-{hi:g} s is outside the record ({t[0]:g}-{t[-1]:g} s)"
            )
        keep = (t >= lo - 1e-9) & (t <= hi + 1e-9)
        out = FlightRecord(self.data.loc[keep].reset_index(drop=True), copy.deepcopy(self.meta), self.name, self.path)
        out.meta.setdefault("window", [float(lo), float(hi)])
        return out

    # ---- checks -----------------------------------------------------------------
    def require(self, channels: Iterable[str], stage: str) -> None:
        missing = [c for c in channels if not self.has(c)]
        if missing:
            s = "s" if len(missing) > 1 else ""
            raise FlightIDError(f"{self.name}: channel{s} {', '.join(repr(m) for m in missing)} missing, needed for {stage}")

    def check(self, stage: str | None = None, extra: Iterable[str] = ()) -> "FlightRecord":
        """Check the record for ``stage`` and raise a one-line FlightIDError on the first problem."""
        need = list(STAGE_CHANNELS.get(stage, ("t",))) + list(extra)
        method, _, axis = (stage or "").partition(" ")
        if method in ("ls", "delta", "oem", "coefficients") and not self.has("qbar"):
            need.append("rho")
        if stage == "longitudinal coefficients" and not self.has("qbar"):
            need.append("rho")
        self.require(need, stage or "any stage")
        longitudinal = axis == "longitudinal"
        coefficients = LONGITUDINAL_COEFFICIENTS if longitudinal else LATERAL_COEFFICIENTS
        if method in ("ls", "delta") and not all(c in self.data for c in coefficients):
            which = "longitudinal coefficients" if longitudinal else "coefficients"
            self.require(STAGE_CHANNELS[which], f"{stage} (aerodynamic coefficients)")
        check_frame(self.data, self.name)
        aircraft = self.aircraft  # raises on missing or malformed constants
        if stage in LONGITUDINAL_STAGES and not math.isfinite(aircraft.cbar):
            raise FlightIDError(f"{self.name}: the sidecar's aircraft has no mean chord 'cbar', needed for {stage}")
        return self

    # ---- files --------------------------------------------------------------------
    @classmethod
    def read(cls, path: str | os.PathLike) -> "FlightRecord":
        if Path(path).suffix.lower() in FOREIGN_SUFFIXES and Path(path).is_file():
            raise FlightIDError(f"{path} is not a contract record (STEM.csv with STEM.json): "
                                f"convert it with 'flightid import {path} -o STEM' first")
        csv_path, json_path = record_paths(path)
        note_input(csv_path, f"record {csv_path}")
        note_input(json_path, f"the sidecar {json_path} of record {csv_path}")
        if not csv_path.exists():
            raise FlightIDError(f"record file not found: {csv_path}")
        if not json_path.exists():
            raise FlightIDError(f"sidecar missing: {json_path} (every record needs NAME.json beside NAME.csv)")
        meta = read_json(json_path, "sidecar")
        if not isinstance(meta, dict):
            raise FlightIDError(f"malformed sidecar {json_path}: expected a JSON object")
        data = read_channels(csv_path)
        rec = cls(data, meta, csv_path.stem, csv_path)
        if "aircraft" not in meta:
            raise FlightIDError(f"malformed sidecar {json_path}: no 'aircraft' section")
        rec.aircraft  # noqa: B018
        return rec

    def write(self, stem: str | os.PathLike, force: bool = False) -> tuple[Path, Path]:
        """Write STEM.csv + STEM.json; existing files are replaced only with ``force``."""
        return write_records([(self, stem)], force)[0]

    def file_texts(self) -> tuple[str, str]:
        """(CSV text with time first, sidecar JSON text) as :meth:`write` stores them."""
        cols = ["t"] + [c for c in self.data.columns if c != "t"]
        return self.data[cols].to_csv(index=False, float_format="%.12g", lineterminator="\n"), to_json(self.meta)


def write_records(records_and_stems: Iterable[tuple[FlightRecord, str | os.PathLike]],
                  force: bool = False) -> list[tuple[Path, Path]]:
    """Write several records as one set: without ``force`` all of their files are created, or
    none (one exists, or another writer claims one first). Returns their (csv, json) paths."""
    files, paths = {}, []
    for record, stem in records_and_stems:
        csv_path, json_path = record_paths(stem)
        check_writable([csv_path, json_path], force)
        files[csv_path], files[json_path] = record.file_texts()
        paths.append((csv_path, json_path))
    atomic_write(files, force=force)
    return paths


@dataclass
class Estimate:
    """The one result type of every estimator and of the reconstruction.

    ``parameters[name] = {"value", "std", ["identifiable"]}``; ``warnings``: one-line notes a
    user must read; ``timing_s``: wall time of the fit; ``fit``: fit statistics keyed by
    coefficient (``{"Cl": {"R2": ..., "residual_std": ...}}``) for every method; ``record``:
    the record name (a list for several records); ``record_path``: their paths where known;
    ``options``: the estimator's constructor options as given; ``diagnostics``: the rest,
    method-specific. ``records``: records the fit produced (the reconstruction's corrected
    records), not written to the JSON file.
    """

    method: str
    parameters: dict
    record: str | list = ""
    diagnostics: dict = field(default_factory=dict)
    warnings: list = field(default_factory=list)
    timing_s: float = float("nan")
    fit: dict = field(default_factory=dict)
    record_path: str | list | None = None
    options: dict = field(default_factory=dict)
    records: list = field(default_factory=list, repr=False)

    def value(self, name: str) -> float:
        return float(self.parameters[name]["value"])

    def std(self, name: str) -> float | None:
        s = self.parameters[name].get("std")
        return None if s is None else float(s)

    def identifiable(self, name: str) -> bool:
        return bool(self.parameters[name].get("identifiable", True))

    def values(self) -> dict:
        return {k: self.value(k) for k in self.parameters}

    def to_frame(self) -> pd.DataFrame:
        rows = [
            {"parameter": k, "value": v.get("value"), "std": v.get("std"), "identifiable": v.get("identifiable", True)}
            for k, v in self.parameters.items()
        ]
        return pd.DataFrame(rows).set_index("parameter")

    def to_dict(self) -> dict:
        return {"method": self.method, "record": self.record, "record_path": self.record_path,
                "parameters": self.parameters, "fit": self.fit, "warnings": list(self.warnings),
                "timing_s": self.timing_s, "options": self.options, "diagnostics": self.diagnostics}

    @classmethod
    def from_dict(cls, d: dict, source: str = "estimate") -> "Estimate":
        if not isinstance(d, dict) or "parameters" not in d or not isinstance(d["parameters"], dict):
            raise FlightIDError(f"{source}: not an estimate (expected an object with 'parameters')")
        params = {}
        for k, v in d["parameters"].items():
            if isinstance(v, (int, float)):
                v = {"value": v, "std": None}
            if not isinstance(v, dict) or "value" not in v:
                raise FlightIDError(f"{source}: parameter '{k}' has no 'value'")
            params[k] = dict(v)
        diagnostics = dict(d.get("diagnostics") or {})
        # Files written before the shared result contract kept these inside the diagnostics.
        warnings = d.get("warnings", diagnostics.get("warnings", []))
        fit = d.get("fit", diagnostics.get("fit", {}))
        timing = d.get("timing_s", diagnostics.get("timing_s"))
        return cls(str(d.get("method", "unknown")), params, d.get("record", ""), diagnostics,
                   warnings=list(warnings or []), fit=dict(fit or {}) if isinstance(fit, dict) else {},
                   timing_s=float(timing) if isinstance(timing, (int, float)) else float("nan"),
                   record_path=d.get("record_path"), options=dict(d.get("options") or {}))

    @classmethod
    def read(cls, path: str | os.PathLike) -> "Estimate":
        path = Path(path)
        if not path.exists():
            raise FlightIDError(f"estimate file not found: {path}")
        return cls.from_dict(read_json(path, "estimate"), str(path))

    def write(self, path: str | os.PathLike, force: bool = False) -> Path:
        path = Path(path)
        check_writable([path], force)
        atomic_write({path: to_json(self.to_dict())}, force=force)
        return path


def record_list(data, what: str) -> list[FlightRecord]:
    """What a fit is given, as a list of records: a FlightRecord, the path of a record
    (``STEM.csv``, read with its sidecar) or a list of either; anything else is a one-line
    error saying what ``what`` takes."""
    items = list(data) if isinstance(data, (list, tuple)) else [data]
    if not items:
        raise FlightIDError(f"no records given for {what}")
    out = []
    for item in items:
        if isinstance(item, (str, os.PathLike)):
            item = FlightRecord.read(item)
        elif not isinstance(item, FlightRecord):
            raise FlightIDError(f"{what} takes a FlightRecord, the path of a record (STEM.csv) or a list of "
                                f"them; got {type(item).__name__}")
        out.append(item)
    return out


def as_records(records, stage: str) -> list[FlightRecord]:
    """:func:`record_list`, each record checked for ``stage`` (an estimator's input check)."""
    recs = record_list(records, stage)
    for r in recs:
        r.check(stage)
    return recs


def read_records(paths: Iterable[str | os.PathLike]) -> list[FlightRecord]:
    return [FlightRecord.read(p) for p in paths]
