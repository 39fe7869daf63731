"""What a comparison report reads: estimates (checked entry by entry), truth and reference values,
and the records the estimates name."""

from __future__ import annotations

import difflib
import math
import os
from pathlib import Path

from ..errors import FlightIDError
from ..records import Estimate, FlightRecord, read_json
from .axes import KNOWN_PARAMETERS, REPORT_AXES
from .tables import method_labels, reference_values


def _is_number(x) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool)


def _unknown_name(source: str, name: str) -> FlightIDError:
    close = difflib.get_close_matches(str(name), KNOWN_PARAMETERS, n=1)
    hint = f"; did you mean '{close[0]}'?" if close else ""
    known = ", ".join(f"{a.name} {a.known[0]} ... {a.known[-1]}" for a in REPORT_AXES)
    return FlightIDError(f"{source}: unknown parameter '{name}' (known: the contract's {known}){hint}")


def check_parameters(parameters: dict, source: str) -> None:
    """Refuse, in one line naming the entry, a parameter the contract does not know or a value,
    std or identifiable flag of the wrong type (hand-written estimates). ``parameters``: an
    estimate's, as objects {"value", "std", "identifiable"} or bare numbers."""
    for name, entry in parameters.items():
        if name not in KNOWN_PARAMETERS:
            raise _unknown_name(source, name)
        if not isinstance(entry, dict):
            entry = {"value": entry}
        v, s = entry.get("value"), entry.get("std")
        if v is not None and not (_is_number(v) and math.isfinite(v)):
            raise FlightIDError(f"{source}: parameter '{name}': value {v!r} is not a number")
        if s is not None and not (_is_number(s) and (s >= 0 or math.isnan(s))):
            raise FlightIDError(f"{source}: parameter '{name}': std {s!r} is not a non-negative number or null")
        if not isinstance(entry.get("identifiable", True), bool):
            raise FlightIDError(f"{source}: parameter '{name}': identifiable {entry['identifiable']!r} "
                                "is not true or false")


def check_estimate(est: Estimate, source: str) -> Estimate:
    """``est``, once :func:`check_parameters` found nothing wrong with its parameters."""
    check_parameters(est.parameters, source)
    return est


def _read(path, what: str):
    path = Path(path)
    if not path.exists():
        raise FlightIDError(f"{what} file not found: {path}")
    return path, read_json(path, what)


def _estimate_from(data, source: str) -> Estimate:
    """An estimate from its JSON object, every parameter entry checked before it is used."""
    if isinstance(data, dict) and isinstance(data.get("parameters"), dict):
        check_parameters(data["parameters"], source)
    return Estimate.from_dict(data, source)


def read_estimate(path) -> Estimate:
    """An EST.json file, every parameter entry checked."""
    path, data = _read(path, "estimate")
    return _estimate_from(data, str(path))


def load_estimates(results, labels: list[str] | None = None) -> tuple[list[str], list[Estimate], list[Path | None]]:
    """Labels, estimates and each estimate file's folder (None for objects) from ``{label: result}``,
    a list of results or one result; a result is an Estimate or an EST.json path."""
    if isinstance(results, (Estimate, str, os.PathLike)):
        results = [results]
    if isinstance(results, dict):
        labels, results = list(results), list(results.values())
    ests, bases = [], []
    for r in results:
        if isinstance(r, Estimate):
            ests.append(check_estimate(r, f"estimate {r.method}"))
            bases.append(None)
        else:
            ests.append(read_estimate(r))
            bases.append(Path(r).resolve().parent)
    if not ests:
        raise FlightIDError("no estimates to compare")
    return method_labels(ests, labels), ests, bases


def load_truth(truth) -> dict[str, float] | None:
    """True values from a dict, a FlightRecord, or a record sidecar / csv path (its ``truth``)."""
    if truth is None:
        return None
    if isinstance(truth, FlightRecord):
        if "truth" not in truth.meta:
            raise FlightIDError(f"record {truth.name} has no 'truth' section (only simulations have one)")
        return reference_values(truth.meta["truth"])
    if isinstance(truth, dict):
        return reference_values(truth)
    path = Path(truth)
    if path.suffix.lower() == ".csv" or path.suffix == "":
        path = path.with_suffix(".json")
    path, data = _read(path, "truth")
    if isinstance(data, dict) and isinstance(data.get("truth"), dict):
        return reference_values(data["truth"])
    raise FlightIDError(f"{path}: no 'truth' section (give the sidecar STEM.json of a simulated record)")


def _checked_values(values: dict, source: str) -> dict[str, float]:
    check_parameters(values, source)
    return reference_values(values)


def load_reference(reference) -> tuple[dict[str, float] | None, str]:
    """Reference values and their label from an Estimate, a dict, or a JSON file (estimate
    format, or a plain {name: value} object)."""
    if reference is None:
        return None, "reference"
    if isinstance(reference, Estimate):
        return reference_values(check_estimate(reference, "reference")), reference.method
    if isinstance(reference, dict):
        if "parameters" in reference:
            est = _estimate_from(reference, "reference")
            return reference_values(est), est.method
        return _checked_values(reference, "reference"), "reference"
    path, data = _read(reference, "reference")
    if isinstance(data, dict) and "parameters" in data:
        est = _estimate_from(data, str(path))
        return reference_values(est), est.method if est.method != "unknown" else path.stem
    if isinstance(data, dict) and all(_is_number(v) for v in data.values()):
        return _checked_values(data, str(path)), path.stem
    raise FlightIDError(f"{path}: not a reference (expected an estimate file or an object of name: value)")


def diagnostic_sections(diagnostics: dict | None) -> list[dict]:
    """An estimate's diagnostics, a part per axis fitted: the top level, then the section of each
    axis its ``axes`` names where it holds one per axis (an estimate of both axes)."""
    d = diagnostics or {}
    return [d] + [d[a] for a in d.get("axes") or () if isinstance(d.get(a), dict)]


def merged_diagnostic(diagnostics: dict | None, key: str) -> dict:
    """The dict ``key`` of the diagnostics (per_point, trimmed_band, ...) merged over the axis
    sections: one entry per parameter, whichever axis it came from."""
    out = {}
    for part in diagnostic_sections(diagnostics):
        if isinstance(part.get(key), dict):
            out.update(part[key])
    return out


def record_keys(est: Estimate) -> list[str]:
    """The records an estimate says it came from: each by its path where known
    (``record_path``), else by its name (``record``, which files written before may give as
    a path)."""
    def as_list(x):
        return list(x) if isinstance(x, (list, tuple)) else [x]

    names = as_list(est.record) if est.record else []
    paths = as_list(est.record_path) if est.record_path else []
    paths += [None] * (len(names) - len(paths))
    return [str(p or n) for n, p in zip(names, paths) if p or n]


class RecordFinder:
    """Finds the records estimates name: among those given, else as files (as written, or
    relative to the estimate file's folder)."""

    def __init__(self, records):
        if records is None:
            records = []
        if isinstance(records, FlightRecord):
            records = [records]
        self.given = dict(records) if isinstance(records, dict) else {r.name: r for r in records}
        self.cache: dict[str, FlightRecord] = {}
        self.notes: list[str] = []

    def _given(self, key: str) -> FlightRecord | None:
        stem = Path(key).with_suffix("").name if Path(key).suffix.lower() in (".csv", ".json") else Path(key).name
        for name, rec in self.given.items():
            if key == name or stem == name or Path(name).name == stem:
                return rec
        return None

    def find(self, key: str, base: Path | None) -> FlightRecord | None:
        rec = self._given(key)
        if rec is not None:
            return rec
        candidates = [Path(key)]
        if base is not None:
            if not Path(key).is_absolute():
                candidates.append(base / key)
            # a run folder moved or opened from elsewhere: beside the estimate, or OUT/records/
            candidates += [base / Path(key).name, base.parent / "records" / Path(key).name]
        for c in candidates:
            c = c if c.suffix.lower() == ".csv" else c.with_name(c.name + ".csv")
            if c.exists():
                ck = str(c.resolve())
                if ck not in self.cache:
                    try:
                        self.cache[ck] = FlightRecord.read(c)
                    except FlightIDError as exc:
                        self.notes.append(f"record {c} could not be read ({exc}): its figures are skipped")
                        return None
                return self.cache[ck]
        self.notes.append(f"record '{key}' not found: its time-history figures are skipped")
        return None

    def for_estimate(self, est: Estimate, base: Path | None) -> list[FlightRecord]:
        keys = record_keys(est)
        if not keys:
            return list(self.given.values())  # hand-written estimate: the records the caller gave
        found = [self.find(k, base) for k in keys]
        return [r for r in found if r is not None]
