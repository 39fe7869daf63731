"""What a comparison report reads beside its estimates (:mod:`flightid.records.estimates`): truth
and reference values, and the records the estimates name."""

from __future__ import annotations

from pathlib import Path

from ..errors import FlightIDError
from ..records import Estimate, FlightRecord
from ..records.estimates import check_estimate, check_parameters, estimate_from, is_number, read_input
from .tables import reference_values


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
    path, data = read_input(path, "truth")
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
            est = estimate_from(reference, "reference")
            return reference_values(est), est.method
        return _checked_values(reference, "reference"), "reference"
    path, data = read_input(reference, "reference")
    if isinstance(data, dict) and "parameters" in data:
        est = estimate_from(data, str(path))
        return reference_values(est), est.method if est.method != "unknown" else path.stem
    if isinstance(data, dict) and all(is_number(v) for v in data.values()):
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
