"""Carrying out one data reduction: make or load its records, reconstruct them, estimate by
each method. ``flightid run``, every campaign run and the demo go through these functions.

All randomness comes from the specs' seeds, so a reduction gives the same numbers in any
process. The steps are separate functions so that a caller can time them, show progress,
or (a campaign) record a failure as a result of the stage it happened in.
"""

from __future__ import annotations

import contextlib
import time
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from ..errors import FlightIDError, FlightIDWarning, construct
from ..records import Estimate, FlightRecord
from .config import MethodSpec, RecordSpec, Reduction

# The simulators, importers, sensors, the reconstruction and the estimators are imported inside
# the steps that use them (deferred: a reduction loads only the layers its records and methods
# need; each brings numba kernels or JSBSim).


def record_from_spec(spec: RecordSpec) -> FlightRecord:
    """Fly a simulated record's preset in its model (noise: the case's own unless given)."""
    from ..manoeuvres import preset
    from ..simulation import simulate

    s = spec.source
    opts = dict(speed_kts=s["speed_kts"], altitude_ft=s["altitude_ft"], rate_hz=s["rate_hz"],
                duration=s["duration"], noise_pct=s["noise_pct"], seed=spec.seed)
    if s.get("nonlinear"):
        opts["nonlinear"] = dict(s["nonlinear"])
    if s.get("turbulence") is not None:
        opts.update(turbulence=s["turbulence"], turbulence_scale=s["turbulence_scale"],
                    turbulence_seed=s["turbulence_seed"])
    return simulate(preset(s["case"]), s["model"], **opts)


def load_file(spec: RecordSpec) -> list[FlightRecord]:
    """A record file's manoeuvres: a contract record (one), or an imported file (one per
    manoeuvre where the file joins several)."""
    s = spec.source
    if s["format"] == "record":
        return [FlightRecord.read(s["path"])]
    from ..importers import import_file

    return import_file(s["path"], format=s["format"], column_map=s.get("column_map"))


def cut_windows(whole: list[FlightRecord], spec: RecordSpec) -> list[FlightRecord]:
    """The spec's windows, each from the manoeuvre that holds it (none: the one manoeuvre)."""
    path = spec.source.get("path", spec.name)
    names = spec.names()
    if not spec.windows:
        if len(whole) > 1:
            raise FlightIDError(f"{path} holds {len(whole)} manoeuvres: give windows = [[t0, t1], ...]")
        rec = whole[0].copy()
        rec.name = names[0]
        return [rec]
    out = []
    for (a, b), name in zip(spec.windows, names):
        rec = None
        for cand in whole:
            t, tol = cand.t, 0.5 * cand.dt
            lo, hi = (t[0] if a is None else a), (t[-1] if b is None else b)
            if lo >= t[0] - tol and hi <= t[-1] + tol:
                rec = cand.window(lo, hi)
                break
        if rec is None:
            spans = ", ".join(f"{c.t[0]:g}-{c.t[-1]:g} s" for c in whole)
            lo, hi = ("start" if a is None else f"{a:g}"), ("end" if b is None else f"{b:g}")
            raise FlightIDError(f"record {name}: window {lo}-{hi} s is outside {_file_name(path)} (t = {spans})")
        rec.name = name
        out.append(rec)
    return out


def _file_name(path) -> str:
    return Path(str(path)).name


def make_records(spec: RecordSpec) -> list[FlightRecord]:
    """The one "make or load a record" path: simulate or load, cut the windows, apply the
    sensor model (seeded by the spec's seed)."""
    if spec.simulated:
        rec = record_from_spec(spec)
        rec.name = spec.name
        records = cut_windows([rec], spec) if spec.windows else [rec]
    else:
        records = cut_windows(load_file(spec), spec)
    if spec.sensors is not None:
        from ..sensors import apply_sensors

        records = [apply_sensors(r, spec.sensors, seed=spec.seed) for r in records]
    for rec in records:
        rec.meta["flight"] = spec.flight_name()
    return records


def flight_of(record: FlightRecord) -> str:
    """A record's flight: its sidecar's ``flight``, else the file it was imported from, else
    its own name."""
    given = record.meta.get("flight")
    if isinstance(given, str) and given:
        return given
    imported = record.meta.get("import")
    if isinstance(imported, dict) and imported.get("file"):
        return Path(str(imported["file"])).name
    return record.name


def manoeuvre_kind(record: FlightRecord) -> str:
    """The kind of a record's manoeuvre: the controls it moves (as the axis selection sees
    them) whose peak-to-peak is at least half the largest's, joined by "+" ("da", "dr",
    "da+dr", "de"); "none" where it moves none. Repeatability compares manoeuvres of one kind."""
    from ..excitation import control_movement

    moved = control_movement(record)
    top = max(moved.values(), default=0.0)
    kinds = [c for c, v in moved.items() if top > 0 and v >= 0.5 * top]
    return "+".join(kinds) or "none"


def _annotate(est: Estimate, records: list[FlightRecord]) -> None:
    """The estimate's records' flights and manoeuvre kinds (what repeatability pairs by)."""
    est.diagnostics.setdefault("flights", {r.name: flight_of(r) for r in records})
    est.diagnostics.setdefault("manoeuvres", {r.name: manoeuvre_kind(r) for r in records})


def reduction_records(reduction: Reduction) -> tuple[list[FlightRecord], list[bool]]:
    """Every record of a reduction, and whether each is estimated from (else: reconstruction only)."""
    records, use = [], []
    for spec in reduction.records:
        got = make_records(spec)
        records += got
        use += [spec.estimate] * len(got)
    return records, use


@contextlib.contextmanager
def collected_warnings():
    """The fits of a reduction keep their warnings in their results (and the report, the
    campaign table, the CLI's lines list them from there) instead of raising them too."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FlightIDWarning)
        yield


def reconstruct(records: list[FlightRecord], options: dict):
    """The flight-path reconstruction of a reduction's records: (result, corrected records)."""
    from ..reconstruction import FlightPathReconstruction

    with collected_warnings():
        result = FlightPathReconstruction(**options).fit(records)
    return result, list(result.records)


def plain_stage(name: str, func: Callable):
    return func()


@dataclass
class MethodFailure:
    """An estimator that raised (kept, with its time, where the others go on)."""

    error: Exception
    timing_s: float


def estimate_each(records: list[FlightRecord], methods: list[MethodSpec], seed: int,
                  stage: Callable = plain_stage, keep_failures: bool = False) -> dict:
    """The one "estimate by each method" loop: {label: Estimate}, the records reduced together.

    ``stage(name, func)`` runs each fit (a progress bar, a timer). With ``keep_failures`` an
    estimator that raises gets a :class:`MethodFailure` and the others go on.
    """
    from ..estimators import estimator_class

    data = records if len(records) > 1 else records[0]
    out: dict[str, Estimate | MethodFailure] = {}
    for m in methods:
        def fit(m=m):  # the spec was checked when it was read; fit() checks as the estimators do
            with collected_warnings():
                return construct(estimator_class(m.method), m.options_for(seed), m.method).fit(data)
        t0 = time.perf_counter()
        try:
            out[m.label] = stage(f"estimate: {m.label}", fit)
            if isinstance(out[m.label], Estimate):
                _annotate(out[m.label], records)
        except Exception as exc:
            if not keep_failures:
                raise
            out[m.label] = MethodFailure(exc, time.perf_counter() - t0)
    return out
