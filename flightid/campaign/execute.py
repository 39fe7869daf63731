"""One campaign run as a pure function of its spec: simulate (or read) -> sensors -> estimate by
each method -> result rows. It runs on any Dask worker (or in-process) and gives the same
numbers everywhere: all randomness comes from the spec's seed.

A failure is part of the result, not an exception: a simulation or record that cannot be
produced fails every method of the run; an estimator that raises fails only its own rows.
"""

from __future__ import annotations

import json
import os
import socket
import time

from ..errors import FlightIDError
from ..records import PARAMETERS
from .config import MethodSpec, RunSpec

#: Keys of a method's diagnostics that vary from one execution to the next and so stay out
#: of the (reproducible) diagnostics column.
_VOLATILE = ("time", "timing", "elapsed", "worker", "host", "pid")


def _message(exc: BaseException) -> str:
    if isinstance(exc, FlightIDError):
        return str(exc)
    text = " ".join(str(exc).split())
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


def worker_name() -> str:
    """The Dask worker address, or host:pid outside a worker."""
    try:
        from distributed import get_worker

        return str(get_worker().address)
    except (ImportError, ValueError):
        return f"{socket.gethostname()}:{os.getpid()}"


def make_record(spec: RunSpec):
    """The run's flight record: simulated (with noise and sensor errors) or read and windowed."""
    f = spec.fields
    if spec.kind == "record":
        from ..records import FlightRecord

        record = FlightRecord.read(f["path"])
        if f.get("window"):
            record = record.window(*f["window"])
        return record
    from ..manoeuvres import preset
    from ..simulation import simulate

    manoeuvre = preset(f["case"])
    opts = dict(speed_kts=f["speed_kts"], altitude_ft=f["altitude_ft"], rate_hz=f["rate_hz"],
                duration=f["duration"], noise_pct=f["noise_pct"], seed=spec.seed)
    if f["noise_pct"] is None:
        opts["noise_pct"] = manoeuvre.noise_pct
    if f.get("nonlinear"):
        opts["nonlinear"] = dict(f["nonlinear"])
    record = simulate(manoeuvre, f["model"], **opts)
    if f.get("sensors"):
        from ..sensors import apply_sensors

        record = apply_sensors(record, f["sensors"], seed=spec.seed)
    return record


def _scalar_diagnostics(diag: dict) -> str:
    keep = {k: v for k, v in sorted(diag.items())
            if isinstance(v, (bool, int, float, str)) and not any(w in k.lower() for w in _VOLATILE)}
    return json.dumps(keep, sort_keys=True, default=str)


def estimate_rows(estimate, truth: dict) -> list[dict]:
    """One row per parameter of an estimate: value, std, truth, error, identifiable, fit summary."""
    diag = estimate.diagnostics or {}
    fits = estimate.fit if isinstance(estimate.fit, dict) else {}
    warnings = "; ".join(str(w) for w in estimate.warnings or [])
    summary = _scalar_diagnostics(diag)
    names = [p for p in PARAMETERS if p in estimate.parameters]
    names += sorted(set(estimate.parameters) - set(names))
    rows = []
    for p in names:
        e = estimate.parameters[p]
        value = e.get("value")
        std = e.get("std")
        t = truth.get(p) if truth else None
        fit = fits.get(p.split("_", 1)[0], {}) if isinstance(fits, dict) else {}
        rows.append({
            "parameter": p,
            "estimate": None if value is None else float(value),
            "std": None if std is None else float(std),
            "truth": None if t is None else float(t),
            "error": None if (t is None or value is None) else float(value) - float(t),
            "identifiable": bool(e.get("identifiable", True)),
            "fit_R2": fit.get("R2") if isinstance(fit, dict) else None,
            "fit_residual_std": fit.get("residual_std") if isinstance(fit, dict) else None,
            "warnings": warnings,
            "diagnostics": summary,
        })
    return rows


def execute_run(run_id: str, spec_dict: dict, method_dicts: list[dict]) -> dict:
    """Run one campaign run; returns a JSON-ready dict (spec, status, rows, timings, worker)."""
    from ..estimators import make_estimator

    t_start = time.perf_counter()
    spec = RunSpec(spec_dict["kind"], {k: v for k, v in spec_dict.items() if k != "kind"})
    methods = [MethodSpec(m["method"], m["label"], m.get("options", {})) for m in method_dicts]
    result = {"run_id": run_id, "spec": spec_dict, "methods": method_dicts, "status": "ok",
              "stage": "", "message": "", "estimates": [], "worker": worker_name()}
    try:
        t0 = time.perf_counter()
        record = make_record(spec)
        sim_time = time.perf_counter() - t0
    except Exception as exc:  # the run's own failure, recorded in the table
        result.update(status="failed", stage="simulation" if spec.kind == "simulation" else "record",
                      message=_message(exc), timing={"sim_time_s": time.perf_counter() - t0,
                                                      "run_time_s": time.perf_counter() - t_start})
        return result
    # The truth is for the error columns only; the estimators get the record, and never read it.
    truth = dict(record.meta.get("truth") or {})
    failed = 0
    for m in methods:
        entry = {"method": m.label, "estimator": m.method, "options": json.dumps(m.options_for(spec.seed), sort_keys=True),
                 "status": "ok", "message": "", "rows": []}
        t0 = time.perf_counter()
        try:
            estimate = make_estimator(m.method, **m.options_for(spec.seed)).fit(record)
            entry["rows"] = estimate_rows(estimate, truth)
        except Exception as exc:
            entry.update(status="failed", message=_message(exc))
            failed += 1
        entry["fit_time_s"] = time.perf_counter() - t0
        result["estimates"].append(entry)
    if failed:
        result.update(status="failed" if failed == len(methods) else "partial", stage="estimate",
                      message="; ".join(f"{e['method']}: {e['message']}" for e in result["estimates"] if e["message"]))
    result["timing"] = {"sim_time_s": sim_time, "run_time_s": time.perf_counter() - t_start}
    return result
