"""One campaign run as a pure function of its task: the data reduction of :mod:`flightid.runs`
(make or load the records, reconstruct them, estimate by each method) turned into result rows.
It runs on any Dask worker (or in-process) and gives the same numbers everywhere: all
randomness comes from the specs' seeds.

A failure is part of the result, not an exception: records that cannot be made, or a
reconstruction that fails, fail every method of the run; an estimator that raises fails only
its own rows.
"""

from __future__ import annotations

import hashlib
import json
import os
import socket
import time

from ..errors import FlightIDError
from ..records import LATERAL_PARAMETERS
from ..runs.config import MethodSpec, Reduction
from ..runs.reduce import MethodFailure, estimate_each, reconstruct, reduction_records

#: Keys of a method's diagnostics that vary from one execution to the next and so stay out
#: of the (reproducible) diagnostics column.
_VOLATILE = ("time", "timing", "elapsed", "worker", "host", "pid")


def task(reduction: Reduction, methods: list[MethodSpec], reconstruction: dict | None, truth: bool = True,
         reference: dict | None = None) -> dict:
    """The JSON-ready description a worker needs to carry out one reduction (``reference``:
    the [reference] values, for the table's reference column)."""
    return {"reduction": reduction.to_dict(), "methods": [m.to_dict() for m in methods],
            "reconstruction": reconstruction, "truth": truth, "reference": reference}


def run_id(reduction: Reduction, methods: list[MethodSpec], reconstruction: dict | None = None,
           reference: dict | None = None) -> str:
    """Stable id of a run: readable label + hash of the reduction, the methods, the
    reconstruction and the reference, so that a changed run never reuses an old result."""
    what = {"run": reduction.to_dict(), "methods": [m.to_dict() for m in methods]}
    if reconstruction is not None:
        what["reconstruction"] = reconstruction
    if reference is not None:
        what["reference"] = reference
    digest = hashlib.sha1(json.dumps(what, sort_keys=True, separators=(",", ":")).encode()).hexdigest()[:10]
    safe = "".join(c if c.isalnum() or c in "._-" else "-" for c in reduction.label())
    return f"{safe}-{digest}"


def condition(reduction: Reduction) -> dict:
    """The flat run fields of the results table: the first record's simulation fields, the
    record files, the window (where there is exactly one), the group and the seed."""
    first = reduction.records[0]
    paths = [r.source["path"] for r in reduction.records if not r.simulated]
    windows = [w for r in reduction.records for w in r.windows]
    out = {"kind": "simulation" if first.simulated else "record", "sensors": first.sensors,
           "path": "; ".join(paths) or None, "window": list(windows[0]) if len(windows) == 1 else None,
           "group": reduction.group, "seed": reduction.seed}
    if first.simulated:
        out.update(first.source)
    return out


def _message(exc: BaseException) -> str:
    if isinstance(exc, FlightIDError):
        return str(exc)
    text = " ".join(str(exc).split())
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


def worker_name() -> str:
    """The Dask worker address, or host:pid outside a worker."""
    try:
        from distributed import get_worker  # deferred: dask.distributed is heavy; outside a worker it is not needed

        return str(get_worker().address)
    except (ImportError, ValueError):
        return f"{socket.gethostname()}:{os.getpid()}"


def _scalar_diagnostics(diag: dict) -> str:
    keep = {k: v for k, v in sorted(diag.items())
            if isinstance(v, (bool, int, float, str)) and not any(w in k.lower() for w in _VOLATILE)}
    return json.dumps(keep, sort_keys=True, default=str)


def estimate_rows(estimate, truth: dict, extra_warnings=(), reference: dict | None = None) -> list[dict]:
    """One row per parameter of an estimate: value, std, truth, error, reference value,
    identifiable, fit summary."""
    fits = estimate.fit if isinstance(estimate.fit, dict) else {}  # keyed by coefficient (the contract)
    warnings = "; ".join(str(w) for w in list(extra_warnings) + list(estimate.warnings or []))
    summary = _scalar_diagnostics(estimate.diagnostics or {})
    names = [p for p in LATERAL_PARAMETERS if p in estimate.parameters]
    names += sorted(set(estimate.parameters) - set(names))
    rows = []
    for p in names:
        e = estimate.parameters[p]
        value, std = e.get("value"), e.get("std")
        t = truth.get(p) if truth else None
        fit = fits.get(p.split("_", 1)[0])
        fit = fit if isinstance(fit, dict) else {}
        rows.append({
            "parameter": p,
            "estimate": None if value is None else float(value),
            "std": None if std is None else float(std),
            "truth": None if t is None else float(t),
            "error": None if (t is None or value is None) else float(value) - float(t),
            "reference": (reference or {}).get(p),
            "identifiable": bool(e.get("identifiable", True)),
            "fit_R2": fit.get("R2"),
            "fit_residual_std": fit.get("residual_std"),
            "warnings": warnings,
            "diagnostics": summary,
        })
    return rows


def _method_entries(estimates: dict, methods: list[MethodSpec], seed: int, truth: dict, notes: list,
                    reference: dict | None) -> list[dict]:
    entries = []
    for m in methods:
        got = estimates[m.label]
        entry = {"method": m.label, "estimator": m.method, "options": json.dumps(m.options_for(seed), sort_keys=True),
                 "status": "ok", "message": "", "rows": []}
        if isinstance(got, MethodFailure):
            entry.update(status="failed", message=_message(got.error), fit_time_s=got.timing_s)
        else:
            entry.update(rows=estimate_rows(got, truth, notes, reference), fit_time_s=float(got.timing_s))
        entries.append(entry)
    return entries


def _stage(result: dict, stage: str, func, timing: dict, key: str):
    """Run a stage of the reduction; on failure mark the whole run failed in that stage."""
    t0 = time.perf_counter()
    try:
        return func()
    except Exception as exc:  # the run's own failure, recorded in the table
        result.update(status="failed", stage=stage, message=_message(exc))
        return None
    finally:
        timing[key] = time.perf_counter() - t0


def execute_run(rid: str, spec: dict) -> dict:
    """Carry out one campaign run (a :func:`task`); returns a JSON-ready dict (conditions,
    status, rows, timings, worker)."""
    t_start, cpu_start = time.perf_counter(), time.process_time()
    reduction = Reduction.from_dict(spec["reduction"])
    methods = [MethodSpec.from_dict(m) for m in spec["methods"]]
    result = {"run_id": rid, "spec": condition(reduction), "methods": spec["methods"], "status": "ok",
              "stage": "", "message": "", "estimates": [], "worker": worker_name()}
    timing = result["timing"] = {}
    first_stage = "simulation" if reduction.records[0].simulated else "record"
    made = _stage(result, first_stage, lambda: reduction_records(reduction), timing, "sim_time_s")
    notes = []
    if made is not None and spec.get("reconstruction") is not None:
        fitted = _stage(result, "reconstruction", lambda: reconstruct(made[0], spec["reconstruction"]), timing,
                        "reconstruction_time_s")
        made = None if fitted is None else (fitted[1], made[1])
        notes = [] if fitted is None else [f"[reconstruction] {w}" for w in fitted[0].warnings]
    if made is not None:
        records, use = made
        used = [r for r, u in zip(records, use) if u]
        # The truth is for the error columns only; the estimators get the records and never read it.
        truth = dict(used[0].meta.get("truth") or {}) if spec.get("truth", True) else {}
        estimates = estimate_each(used, methods, reduction.seed, keep_failures=True)
        result["estimates"] = _method_entries(estimates, methods, reduction.seed, truth, notes, spec.get("reference"))
        failed = [e for e in result["estimates"] if e["status"] != "ok"]
        if failed:
            result.update(status="failed" if len(failed) == len(methods) else "partial", stage="estimate",
                          message="; ".join(f"{e['method']}: {e['message']}" for e in failed))
    timing["run_time_s"] = time.perf_counter() - t_start
    timing["run_cpu_s"] = time.process_time() - cpu_start  # the worker process's CPU time: a load-free cost
    return result
