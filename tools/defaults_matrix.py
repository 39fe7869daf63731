"""The defaults matrix: every method with its defaults, and each "auto" choice forced each way,
on every generator and real record, so that a default is kept only where it is no worse than
its alternative on every row (the project's rule for defaults).

Rows (generators and records):

- ``indep-lat``, ``indep-lon``: the independent lateral and longitudinal generators (2 % noise);
- ``jsbsim-lat-calm``, ``jsbsim-lat-light``: the JSBSim ATTAS, case 5 (aileron then rudder
  3-2-1-1), 1 % noise, calm air and MIL-F-8785C light turbulence; ``jsbsim-lon-calm``,
  ``jsbsim-lon-light``: the elevator 3-2-1-1, likewise;
- ``transport-lat``, ``transport-lon``: the transport of
  :mod:`flightid.simulation.independent.transport` (actuators with rate limits, a nose-boom
  vane with its own dynamics, 2 % coloured noise, unmodelled Cm alpha^2 and Cl beta alpha), the
  lateral one with interpolated inputs, the longitudinal one with held inputs;
  ``transport-lat-held``, ``transport-lon-interp``: the other input mode of each;
  ``transport-lon-clean-h``: transport-lon with a noiseless height; ``transport-plain-lon``,
  ``transport-plain-lon-clean-h``: the same two without the vane dynamics, upwash and
  unmodelled terms (a nearly right model);
- ``attas-ailrud1`` (both manoeuvres together), ``attas-ailrud1-m1``, ``attas-ailrud1-m2`` (each
  alone), ``attas-elv1``: the real ATTAS records, windows and reconstruction of
  tools/configs/attas_ailrud1.toml and attas_elv1.toml; ``...-misalign``: the same with the
  reconstruction's misalignment of both triads estimated.

Columns, per method variant x row (over the row's strong derivatives :data:`STRONG`, a control's
derivatives only where that control moves, :func:`judged`): ``err/CRB`` RMS over the derivatives (and seeds)
of the error divided by the output-error Cramer-Rao bound of the same record (oem's default std;
where oem fails, the variant's own std); ``rel err`` RMS(error / |truth|), which does not rest
on oem's bound (a clean height can make that bound meaningless); ``honesty`` RMS(error / the variant's own std);
``conv`` the fraction of fits that converged (or did not fail); ``time_s`` wall and ``cpu_s``
CPU seconds (this process and its threads) per fit. Real records
(no truth): ``dev`` RMS over the strong derivatives of the relative deviation from the median of
the default methods (relative to that median on the whole flight: a derivative near zero on one
manoeuvre alone does not blow it up), and for the two manoeuvres of fAttasAilRud1 ``d12``
RMS((m1 - m2) / median)
and ``z12`` RMS((m1 - m2) / sqrt(std1^2 + std2^2)), a flight-to-flight-like z.

The rule table compares, per option and row, the default against each alternative: "worse"
where its err/CRB (real rows: dev + d12) exceeds the alternative's by more than ``--tolerance``
(relative), where more of its fits failed, or, within the tolerance, fewer converged. Options
that move only the std (the bootstrap's blocks) are judged by |ln honesty| (real rows: |ln z12|).

Not a :mod:`flightid.campaign`: most of its rows are the independent generators of
:mod:`flightid.simulation.independent`, not one of a campaign's record sources (flightid's own
simulators, ``lateral`` and ``jsbsim``, and record files), and a fit's score needs oem's
Cramer-Rao bound on the same record, which a campaign's table (each method's derivatives
against the truth) does not carry.

    python3 tools/defaults_matrix.py [-o DIR] [--rows a,b] [--variants x,y] [--seeds 3]
                                     [--jobs 1] [--cache FILE] [--smoke]

Writes DIR/matrix.md, DIR/matrix.csv (one line per fit) and DIR/summary.csv. ``--cache``: a
JSON-lines file of finished fits, read back so an interrupted run continues.
"""

from __future__ import annotations

import argparse
import json
import math
import multiprocessing
import os
import sys
import time
import warnings
from functools import lru_cache
from pathlib import Path

import numpy as np
import pandas as pd

from flightid.errors import FlightIDError
from flightid.estimators import REGISTRY, make_estimator
from flightid.noise import add_noise

ROOT = Path(__file__).resolve().parents[1]

#: Well-determined derivatives by axis, the ones the matrix judges.
STRONG = {"lateral": ("Cy_beta", "Cy_dr", "Cl_beta", "Cl_p", "Cl_r", "Cl_da", "Cn_beta", "Cn_r", "Cn_dr"),
          "longitudinal": ("CL_0", "CL_alpha", "CL_de", "CD_0", "Cm_0", "Cm_alpha", "Cm_q", "Cm_de")}
DEG = math.pi / 180.0
REAL = ROOT.parent / "shared" / "reference" / "attas"


# ---------------------------------------------------------------------------------------------
# Rows
# ---------------------------------------------------------------------------------------------
def _indep_lat(seed: int):
    from flightid.simulation.independent import lateral as g

    da, dr = g.multistep(unit=0.6, amplitude=0.035), g.multistep(unit=0.6, amplitude=0.035, start=8.0)
    rec = g.independent_record(g.default_aircraft(), g.default_derivatives(), lambda t: (da(t), dr(t)),
                               duration=18.0, name=f"indep_lat_s{seed}")
    return add_noise(rec, 2.0, seed)


def _indep_lon(seed: int):
    from flightid.simulation.independent import longitudinal as g

    return add_noise(g.independent_longitudinal_record(name=f"indep_lon_s{seed}"), 2.0, seed)


def _jsbsim(case: str, turbulence):
    def build(seed: int):
        from flightid.manoeuvres import preset
        from flightid.simulation.jsbsim import simulate_jsbsim

        return simulate_jsbsim(preset(case), noise_pct=1.0, seed=seed, turbulence=turbulence)
    return build


def _transport(manoeuvre: str, inputs: str):
    def build(seed: int):
        from flightid.simulation.independent.transport import transport_record

        return transport_record(manoeuvre, noise_pct=2.0, seed=seed, inputs=inputs,
                                name=f"transport_{manoeuvre}_{inputs}_s{seed}")
    return build


def _clean_h(noisy, options: dict, name: str):
    """``noisy`` (a longitudinal transport record with held inputs) with its height left
    noiseless: a good altimeter beside a model a little off."""
    from flightid.records import FlightRecord
    from flightid.simulation.independent.transport import transport_record

    data = noisy.data.copy()
    data["h"] = transport_record("longitudinal", inputs="held", **options)["h"]
    return FlightRecord(data, noisy.meta, name)


def _transport_clean_h(seed: int):
    """transport-lon with its height left noiseless."""
    return _clean_h(_transport("longitudinal", "held")(seed), {}, f"transport_longitudinal_clean_h_s{seed}")


#: The transport without its vane dynamics, upwash, boom bending and unmodelled terms: the
#: model output error fits is then very nearly the one flown.
PLAIN_TRANSPORT = dict(upwash=0.0, sidewash=0.0, boom_bending=0.0, vane_hz=25.0, vane_damping=0.7, nonlinear={})


def _transport_plain(seed: int):
    """The plain transport (:data:`PLAIN_TRANSPORT`), longitudinal, held inputs, 2 % noise."""
    from flightid.simulation.independent.transport import transport_record

    return transport_record("longitudinal", noise_pct=2.0, seed=seed, inputs="held", name=f"transport_plain_s{seed}",
                            **PLAIN_TRANSPORT)


def _transport_plain_clean_h(seed: int):
    """The plain transport with its height left noiseless (a nearly right model)."""
    return _clean_h(_transport_plain(seed), PLAIN_TRANSPORT, f"transport_plain_clean_h_s{seed}")


#: Where the reconstructed real records are kept between processes (set by main).
RECORDS_DIR = [None]


def _real(config: str, pick, misalignment: bool):
    def build(seed: int):
        from flightid.records import read_records

        folder = Path(RECORDS_DIR[0]) / f"{Path(config).stem}{'_misalign' if misalignment else ''}"
        folder.mkdir(parents=True, exist_ok=True)
        if not (folder / "done").exists():
            _reconstruct_once(config, misalignment, folder)
        count = int((folder / "done").read_text())
        recs = read_records([folder / f"r{i}.csv" for i in range(count)])
        picked = recs[pick]
        return picked if not isinstance(picked, list) or len(picked) > 1 else picked[0]
    return build


def _reconstruct_once(config: str, misalignment: bool, folder: Path) -> None:
    """Reconstruct into ``folder`` unless another process is at it (then wait for it)."""
    try:
        os.close(os.open(folder / "lock", os.O_CREAT | os.O_EXCL))
    except FileExistsError:
        while not (folder / "done").exists():
            time.sleep(2)
        return
    t0 = time.perf_counter()
    recs = _reconstructed(config, misalignment)
    for i, rec in enumerate(recs):
        rec.write(folder / f"r{i}", force=True)
    (folder / "seconds").write_text(f"{time.perf_counter() - t0:.1f}")
    (folder / "done").write_text(str(len(recs)))


@lru_cache(maxsize=None)
def _reconstructed(config: str, misalignment: bool) -> tuple:
    """The estimated records of a tools/configs run, reconstructed as it says (and with the
    misalignment of both triads estimated, where asked)."""
    from flightid.runs.config import read_config
    from flightid.runs.reduce import reconstruct, reduction_records

    cfg = read_config(ROOT / "tools" / "configs" / config)
    records, use = reduction_records(cfg.single())
    options = dict(cfg.reconstruction or {})
    if misalignment:
        options["misalignment"] = ("accel", "gyro")
    _, corrected = reconstruct(records, options)
    return tuple(r for r, u in zip(corrected, use) if u)


#: name -> (axis, builder(seed), simulated)
ROWS = {
    "indep-lat": ("lateral", _indep_lat, True),
    "indep-lon": ("longitudinal", _indep_lon, True),
    "jsbsim-lat-calm": ("lateral", _jsbsim("case5", None), True),
    "jsbsim-lat-light": ("lateral", _jsbsim("case5", "light"), True),
    "jsbsim-lon-calm": ("longitudinal", _jsbsim("elv3211", None), True),
    "jsbsim-lon-light": ("longitudinal", _jsbsim("elv3211", "light"), True),
    "transport-lat": ("lateral", _transport("lateral", "interpolated"), True),
    "transport-lon": ("longitudinal", _transport("longitudinal", "held"), True),
    "transport-lat-held": ("lateral", _transport("lateral", "held"), True),
    "transport-lon-interp": ("longitudinal", _transport("longitudinal", "interpolated"), True),
    "transport-lon-clean-h": ("longitudinal", _transport_clean_h, True),
    "transport-plain-lon": ("longitudinal", _transport_plain, True),
    "transport-plain-lon-clean-h": ("longitudinal", _transport_plain_clean_h, True),
    "attas-ailrud1": ("lateral", _real("attas_ailrud1.toml", slice(None), False), False),
    "attas-ailrud1-m1": ("lateral", _real("attas_ailrud1.toml", 0, False), False),
    "attas-ailrud1-m2": ("lateral", _real("attas_ailrud1.toml", 1, False), False),
    "attas-elv1": ("longitudinal", _real("attas_elv1.toml", 0, False), False),
    "attas-ailrud1-misalign": ("lateral", _real("attas_ailrud1.toml", slice(None), True), False),
    "attas-ailrud1-m1-misalign": ("lateral", _real("attas_ailrud1.toml", 0, True), False),
    "attas-ailrud1-m2-misalign": ("lateral", _real("attas_ailrud1.toml", 1, True), False),
    "attas-elv1-misalign": ("longitudinal", _real("attas_elv1.toml", 0, True), False),
}
#: The rows run unless --rows says otherwise (the "-held"/"-interp" twins and the misalignment
#: rows are opt-in: see the notes of the study).
DEFAULT_ROWS = ("indep-lat", "indep-lon", "jsbsim-lat-calm", "jsbsim-lat-light", "jsbsim-lon-calm",
                "jsbsim-lon-light", "transport-lat", "transport-lon", "attas-ailrud1", "attas-ailrud1-m1",
                "attas-ailrud1-m2", "attas-elv1")


# ---------------------------------------------------------------------------------------------
# Variants: (label, baseline, method, options, axes): a default is its own baseline; an
# alternative is judged against its baseline (the method's defaults)
# ---------------------------------------------------------------------------------------------
def _delta(mode: str) -> tuple:
    """(registry name, base options) of a Delta mode, whichever way the registry spells it."""
    name = f"delta-{mode}"
    return (name, {}) if name in REGISTRY else ("delta", {"mode": mode})


LAT, LON, BOTH = ("lateral",), ("longitudinal",), ("lateral", "longitudinal")
NO_H = ("V", "alpha", "q", "theta", "ax", "az", "qdot")
VARIANTS = [
    ("ls", "ls", "ls", {}, BOTH),
    ("oem", "oem", "oem", {}, BOTH),
    ("oem outputs=no-h", "oem", "oem", {"outputs": NO_H}, LON),
    ("oem input_hold=linear", "oem", "oem", {"input_hold": "linear"}, BOTH),
    ("oem kinematics=decoupled", "oem", "oem", {"kinematics": "decoupled"}, LAT),
    ("fem", "fem", "fem", {}, BOTH),
    ("fem outputs=no-h", "fem", "fem", {"outputs": NO_H}, LON),
    ("fem test=off (always fem)", "fem", "fem-always", {}, BOTH),
    ("fem process_noise=zero", "fem", "fem", {"process_noise": "zero"}, BOTH),
    ("delta-paper", "delta-paper", "delta-paper", {}, BOTH),
    ("delta-refined", "delta-refined", "delta-refined", {}, BOTH),
    ("delta-oe", "delta-oe", "delta-oe", {}, LON),
    ("delta-oe outputs=+h", "delta-oe", "delta-oe", {"outputs": NO_H + ("h",)}, LON),
    ("delta-oe jackknife_blocks=0", "delta-oe", "delta-oe", {"jackknife_blocks": 0}, LON),
    ("refined sideslip=auto", "delta-refined", "delta-refined", {"sideslip": "auto"}, LAT),
    ("refined sideslip=measured", "delta-refined", "delta-refined", {"sideslip": "measured"}, LAT),
    ("refined rate_integral=auto", "delta-refined", "delta-refined", {"rate_integral": "auto"}, LON),
    ("refined block_seconds=auto", "delta-refined", "delta-refined", {"block_seconds": "auto"}, BOTH),
    ("refined kinematics=decoupled", "delta-refined", "delta-refined", {"kinematics": "decoupled"}, LAT),
    ("fdee", "fdee", "fdee", {}, BOTH),
    ("fdoe", "fdoe", "fdoe", {}, LAT),
    ("fdoe kinematics=decoupled", "fdoe", "fdoe", {"kinematics": "decoupled"}, LAT),
]
#: Methods of one axis, without an ``axis`` option.
AXISLESS = ("fdoe", "delta-oe")
SMOKE_VARIANTS = ("ls", "oem", "oem input_hold=linear", "fdee")
#: The variants run on the reconstruction-misalignment rows (the defaults only).
DEFAULT_LABELS = ("ls", "oem", "fem", "delta-paper", "delta-refined", "fdee", "fdoe")


def _always_filter(**options):
    """fem with the likelihood-ratio test switched off: the process-noise fit kept whatever the
    test says (the tool's way to force that choice; fem has no option for it)."""
    from flightid.estimators.filter_error import FilterError
    from flightid.estimators.output_error import OutputError

    class AlwaysFilter(FilterError):
        def _fit_model(self, axis, recs):
            return OutputError._fit_model(self, axis, recs)

    return AlwaysFilter(**options)


def estimator(method: str, options: dict):
    if method == "fem-always":
        return _always_filter(**options)
    name, base = _delta(method.split("-", 1)[1]) if method.startswith("delta-") else (method, {})
    return make_estimator(name, **base, **options)


# ---------------------------------------------------------------------------------------------
# One fit
# ---------------------------------------------------------------------------------------------
@lru_cache(maxsize=64)
def record(row: str, seed: int):
    return ROWS[row][1](seed)


def _converged(diag) -> bool | None:
    """All "converged" flags anywhere in the diagnostics (None: none found)."""
    found = []

    def walk(d):
        if isinstance(d, dict):
            for k, v in d.items():
                if k == "converged" and isinstance(v, (bool, np.bool_)):
                    found.append(bool(v))
                else:
                    walk(v)
        elif isinstance(d, list):
            for v in d:
                walk(v)
    walk(diag)
    return all(found) if found else None


#: A control's derivatives are judged where its excursion is at least this fraction of the
#: largest control excursion of the record (a manoeuvre of the other surface alone does not
#: determine them).
EXCITED_FRACTION = 0.25


def judged(rec, axis: str) -> list[str]:
    """The strong derivatives of the axis that the record's control inputs determine."""
    recs = rec if isinstance(rec, (list, tuple)) else [rec]
    span = {c: max(float(np.ptp(r[c])) if r.has(c) else 0.0 for r in recs) for c in ("da", "dr", "de")}
    top = max(span.values())
    return [k for k in STRONG[axis] if k.rsplit("_", 1)[1] not in span
            or span[k.rsplit("_", 1)[1]] >= EXCITED_FRACTION * top]


def fit_one(task: tuple) -> dict:
    """One variant on one record: values and stds of the strong derivatives, convergence, time."""
    row, seed, label = task
    _, _, method, options, _ = next(v for v in VARIANTS if v[0] == label)
    axis = ROWS[row][0]
    out = {"row": row, "seed": seed, "variant": label}
    try:
        rec = record(row, seed)
        t0, c0 = time.perf_counter(), time.process_time()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            est = estimator(method, options if method in AXISLESS else {"axis": axis, **options}).fit(rec)
        out["time_s"], out["cpu_s"] = time.perf_counter() - t0, time.process_time() - c0
        out["converged"] = _converged(est.diagnostics)
        for k in judged(rec, axis):
            if k in est.parameters:
                out[f"v_{k}"] = est.value(k)
                out[f"s_{k}"] = est.std(k)
                out[f"b_{k}"] = std_before(est, k)
        out["warnings"] = len(est.warnings)
    except (FlightIDError, ValueError, RuntimeError, np.linalg.LinAlgError, FloatingPointError) as exc:
        out["failed"] = f"{type(exc).__name__}: {' '.join(str(exc).split())[:200]}"
    return out


def std_before(est, p: str) -> float | None:
    """The std of ``p`` without the block jackknife (the widest of the plain and the coloured-
    residual bound in the diagnostics; refined Delta's bootstrap spread); the reported std where
    the estimate has no jackknife."""
    d = est.diagnostics or {}
    se = d.get("standard_errors") or {}
    if (d.get("bootstrap_std") or {}).get(p) is not None:   # refined Delta: its bootstrap's
        return d["bootstrap_std"][p]
    if not (d.get("jackknife_std") or se.get("jackknife")):
        return est.std(p)
    kinds = [se.get("plain", {}).get(p), se.get("colored", {}).get(p),
             (d.get("cramer_rao_std") or {}).get(p), (d.get("colored_residual_std") or {}).get(p)]
    kinds = [k for k in kinds if k is not None and np.isfinite(k)]
    return max(kinds) if kinds else est.std(p)


def tasks(rows, variants, seeds: int) -> list[tuple]:
    """(row, seed, variant) to run, seed by seed (an interrupted run has every row at fewer seeds),
    with the fits the metrics need whatever ``variants`` says: oem on a simulated row (its std is
    the Cramer-Rao bound), the default methods on a real one (their median is the consensus)."""
    out = []
    for row in rows:
        axis, _, simulated = ROWS[row]
        plain = not row.endswith("-misalign")
        wanted = set(variants) | ({"oem"} if simulated else set(DEFAULT_LABELS))
        for s in range(seeds if simulated else 1):
            out += [(row, s, v[0]) for v in VARIANTS if v[0] in wanted and axis in v[4]
                    and (plain or v[0] in DEFAULT_LABELS)]
    # the first seed of every simulated row, then the real records, then the other seeds
    return sorted(out, key=lambda t: (t[0].endswith("-misalign"), t[1] + (0.5 if not ROWS[t[0]][2] else 0)))


def _init_worker(records_dir: str) -> None:
    RECORDS_DIR[0] = records_dir


def run_tasks(todo: list[tuple], jobs: int, cache: Path | None, records_dir: Path) -> list[dict]:
    """Every task's fit (those already in ``cache`` read back), in a pool of ``jobs`` processes;
    the real records reconstructed first, once."""
    done = {}
    if cache is not None and cache.exists():
        for line in cache.read_text().splitlines():
            d = json.loads(line)
            done[(d["row"], d["seed"], d["variant"])] = d
    left = [t for t in todo if t not in done]
    print(f"{len(todo)} fits, {len(todo) - len(left)} cached, {len(left)} to run on {jobs} process(es)", flush=True)
    sink = cache.open("a") if cache is not None else None
    started = time.perf_counter()
    _init_worker(str(records_dir))
    pool = multiprocessing.get_context("spawn").Pool(jobs, _init_worker, (str(records_dir),)) if jobs > 1 else None
    results = pool.imap(fit_one, left) if pool else map(fit_one, left)
    for i, res in enumerate(results, 1):
        done[(res["row"], res["seed"], res["variant"])] = res
        if sink:
            sink.write(json.dumps(res) + "\n")
            sink.flush()
        print(f"[{i}/{len(left)} {time.perf_counter() - started:.0f}s] {res['row']} s{res['seed']} {res['variant']}: "
              f"{res.get('failed') or format(res.get('time_s', float('nan')), '.1f') + ' s'}", flush=True)
    if pool:
        pool.close()
    return [done[t] for t in todo]


# ---------------------------------------------------------------------------------------------
# Metrics
# ---------------------------------------------------------------------------------------------
def truths(rows, seeds: int) -> dict:
    """{(row, seed): truth} of the simulated rows (the sidecar's meta, read here only)."""
    return {(r, s): record(r, s).meta.get("truth", {}) for r in rows if ROWS[r][2] for s in range(seeds)}


def _rms(x) -> float:
    x = np.asarray([v for v in x if np.isfinite(v)], float)
    return float(np.sqrt(np.mean(x ** 2))) if len(x) else float("nan")


def simulated_cell(fits: list[dict], crb: dict, truth: dict, axis: str) -> dict:
    """err/CRB, the relative error and honesty over a variant's seeds on one row."""
    ratio, rel, z, zb = [], [], [], []
    for f in fits:
        for k in STRONG[axis]:
            if f"v_{k}" not in f or k not in truth[(f["row"], f["seed"])]:
                continue
            err = f[f"v_{k}"] - truth[(f["row"], f["seed"])][k]
            bound = crb.get((f["row"], f["seed"], k)) or f.get(f"s_{k}")
            ratio.append(err / bound if bound else np.nan)
            rel.append(err / abs(truth[(f["row"], f["seed"])][k]) if truth[(f["row"], f["seed"])][k] else np.nan)
            z.append(err / f[f"s_{k}"] if f.get(f"s_{k}") else np.nan)
            zb.append(err / f[f"b_{k}"] if f.get(f"b_{k}") else np.nan)
    return {"err/CRB": _rms(ratio), "rel err": _rms(rel), "honesty": _rms(z), "honesty without jackknife": _rms(zb)}


def real_cell(fits: list[dict], consensus: dict, scale: dict, pair: dict | None, axis: str) -> dict:
    """Deviation from the default methods' median relative to ``scale`` (the consensus of the
    record's whole flight), and the two manoeuvres' difference and z."""
    f = fits[0]
    dev = [(f[f"v_{k}"] - consensus[k]) / abs(scale[k]) for k in STRONG[axis]
           if f"v_{k}" in f and k in consensus and scale.get(k)]
    out = {"dev": _rms(dev)}
    if pair is not None:
        a, b = pair
        both = [k for k in STRONG[axis] if f"v_{k}" in a and f"v_{k}" in b]
        out["d12"] = _rms([(a[f"v_{k}"] - b[f"v_{k}"]) / abs(scale[k]) for k in both if scale.get(k)])
        out["z12"] = _rms([(a[f"v_{k}"] - b[f"v_{k}"]) / math.hypot(a[f"s_{k}"], b[f"s_{k}"])
                           for k in both if a.get(f"s_{k}") and b.get(f"s_{k}")])
    return out


def summarise(fits: list[dict], rows, seeds: int) -> pd.DataFrame:
    """One line per row x variant: the metrics of the module docstring."""
    by = {}
    for f in fits:
        by.setdefault((f["row"], f["variant"]), []).append(f)
    truth = truths(rows, seeds)
    crb = {(f["row"], f["seed"], k[2:]): f[k] for f in fits if f["variant"] == "oem" and "failed" not in f
           for k in f if k.startswith("s_") and f[k]}
    lines = []
    for (row, label), group in by.items():
        axis, _, simulated = ROWS[row]
        ok = [f for f in group if "failed" not in f]
        line = {"row": row, "variant": label, "fits": len(group), "failed": len(group) - len(ok),
                "conv": float(np.mean([f.get("converged") is not False for f in ok])) if ok else 0.0,
                "time_s": float(np.mean([f["time_s"] for f in ok])) if ok else float("nan"),
                "cpu_s": float(np.mean([f.get("cpu_s", np.nan) for f in ok])) if ok else float("nan")}
        if ok and simulated:
            line.update(simulated_cell(ok, crb, truth, axis))
        elif ok:
            whole = _whole_flight(row)
            scale = _consensus(by, whole, axis) if any(r == whole for r, _ in by) else {}
            line.update(real_cell(ok, _consensus(by, row, axis), scale or _consensus(by, row, axis),
                                  _pair(by, row, label), axis))
        lines.append(line)
    return pd.DataFrame(lines)


def _consensus(by: dict, row: str, axis: str) -> dict:
    vals = {k: [f[0][f"v_{k}"] for (r, lab), f in by.items() if r == row and lab in DEFAULT_LABELS
                and "failed" not in f[0] and f"v_{k}" in f[0]] for k in STRONG[axis]}
    return {k: float(np.median(v)) for k, v in vals.items() if v}


def _whole_flight(row: str) -> str:
    """The row of both manoeuvres of a one-manoeuvre row (itself otherwise)."""
    return row.replace("-m1", "").replace("-m2", "")


def _pair(by: dict, row: str, label: str):
    """The fits of the two AilRud1 manoeuvres alone, for the row of both together."""
    if not row.startswith("attas-ailrud1") or "-m1" in row or "-m2" in row:
        return None
    suffix = row[len("attas-ailrud1"):]
    a, b = by.get((f"attas-ailrud1-m1{suffix}", label)), by.get((f"attas-ailrud1-m2{suffix}", label))
    if not a or not b or "failed" in a[0] or "failed" in b[0]:
        return None
    return a[0], b[0]


# ---------------------------------------------------------------------------------------------
# The rule
# ---------------------------------------------------------------------------------------------
#: Alternatives that change only the std (not the values): judged by honesty, not accuracy.
STD_ONLY = ("refined block_seconds=auto",)


def _score(line, std_only: bool = False) -> float:
    """Lower is better. Simulated rows: err/CRB (``std_only``: |ln honesty|); real rows: the
    deviation from the default methods' median, plus the two manoeuvres' relative difference
    d12 where there is one (``std_only``: |ln z12|)."""
    def log_dist(v):
        return abs(math.log(v)) if np.isfinite(v) and v > 0 else float("nan")

    if "err/CRB" in line and np.isfinite(line.get("err/CRB", np.nan)):
        return log_dist(line["honesty"]) if std_only else float(line["err/CRB"])
    if std_only:
        return log_dist(line.get("z12", np.nan))
    dev, d12 = float(line.get("dev", np.nan)), float(line.get("d12", np.nan))
    return dev + d12 if np.isfinite(d12) else dev


def _worse(d, a, tolerance: float, std_only: bool = False) -> bool:
    """Whether the default line ``d`` is worse than the alternative line ``a``: more failed fits,
    a score above the alternative's by more than ``tolerance`` (relative), or, within it, fewer
    converged fits."""
    if d["failed"] > a["failed"]:
        return True
    sd, sa = _score(d, std_only), _score(a, std_only)
    if not np.isfinite(sd):
        return bool(np.isfinite(sa))
    if not np.isfinite(sa):
        return False
    if sd > sa * (1 + tolerance) + 1e-12:
        return True
    return bool(sd >= sa * (1 - tolerance) and d["conv"] < a["conv"] - 1e-9)


def _compare(summary: pd.DataFrame, group, alternative, d_row, d_label, a_row, a_label, tolerance) -> dict | None:
    d = summary[(summary["row"] == d_row) & (summary["variant"] == d_label)]
    a = summary[(summary["row"] == a_row) & (summary["variant"] == a_label)]
    if d.empty or a.empty:
        return None
    d, a = d.iloc[0], a.iloc[0]
    std_only = alternative in STD_ONLY
    return {"group": group, "alternative": alternative, "row": d_row, "judged_by": "honesty" if std_only else "accuracy",
            "default": round(_score(d, std_only), 3), "alternative_score": round(_score(a, std_only), 3),
            "default_worse": _worse(d, a, tolerance, std_only),
            "alternative_worse": _worse(a, d, tolerance, std_only)}


def rule_table(summary: pd.DataFrame, tolerance: float) -> pd.DataFrame:
    """Per option, alternative and row: whether the default (the baseline) is worse there; the
    reconstruction's misalignment compared row against row, per default method."""
    out = []
    for row in summary["row"].unique():
        for label, baseline, _, _, _ in VARIANTS:
            if label != baseline:
                out.append(_compare(summary, baseline, label, row, baseline, row, label, tolerance))
        if row.endswith("-misalign"):
            plain = row[: -len("-misalign")]
            for label in DEFAULT_LABELS:
                out.append(_compare(summary, f"reconstruction misalignment ({label})", "misalignment=accel,gyro",
                                    plain, label, row, label, tolerance))
    return pd.DataFrame([o for o in out if o is not None])


# ---------------------------------------------------------------------------------------------
# Output
# ---------------------------------------------------------------------------------------------
def _fmt(v) -> str:
    if isinstance(v, (float, np.floating)):
        return "" if not np.isfinite(v) else f"{v:.3g}"
    return str(v)


def markdown_table(df: pd.DataFrame) -> str:
    cols = list(df.columns)
    lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    lines += ["| " + " | ".join(_fmt(v) for v in row) + " |" for row in df.itertuples(index=False)]
    return "\n".join(lines)


def write_outputs(out: Path, fits: list[dict], summary: pd.DataFrame, rules: pd.DataFrame, args, seconds) -> None:
    out.mkdir(parents=True, exist_ok=True)
    pd.DataFrame(fits).to_csv(out / "matrix.csv", index=False)
    summary.to_csv(out / "summary.csv", index=False)
    parts = [f"# Defaults matrix\n\n`python3 tools/defaults_matrix.py {' '.join(sys.argv[1:])}`: "
             f"{len(fits)} fits, {seconds:.0f} s wall with {args.jobs} process(es), seeds {args.seeds}, "
             f"tolerance {args.tolerance:g}.\n"]
    for row in summary["row"].unique():
        parts.append(f"\n## {row}\n\n" + markdown_table(summary[summary["row"] == row].drop(columns="row")) + "\n")
    if not rules.empty:
        failing = rules[rules["default_worse"]]
        parts.append("\n## The rule: defaults worse than an alternative\n\n"
                     + (markdown_table(failing) if not failing.empty else "none") + "\n")
        parts.append("\n## Every comparison\n\n" + markdown_table(rules) + "\n")
    tmp = out / "matrix.md.tmp"
    tmp.write_text("".join(parts))
    tmp.replace(out / "matrix.md")


def parse_args(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("-o", "--output", default="defaults-matrix", help="output folder (default: defaults-matrix)")
    p.add_argument("--rows", help=f"comma-separated rows (default: {','.join(DEFAULT_ROWS)}; known: {','.join(ROWS)})")
    p.add_argument("--variants", help="comma-separated variant labels (default: all)")
    p.add_argument("--seeds", type=int, default=3, help="noise seeds per simulated row (default 3)")
    p.add_argument("--jobs", type=int, default=1, help="worker processes (default 1)")
    p.add_argument("--tolerance", type=float, default=0.1,
                   help="relative margin by which a default may trail its alternative (default 0.1)")
    p.add_argument("--cache", help="JSON-lines file of finished fits (read back, appended to)")
    p.add_argument("--records", help="folder of the reconstructed real records (default: OUTPUT/records)")
    p.add_argument("--smoke", action="store_true", help="the smallest case: two rows, one seed, four variants")
    args = p.parse_args(argv)
    rows = ("indep-lat", "indep-lon") if args.smoke else tuple((args.rows or ",".join(DEFAULT_ROWS)).split(","))
    variants = SMOKE_VARIANTS if args.smoke else tuple(args.variants.split(",")) if args.variants \
        else tuple(v[0] for v in VARIANTS)
    bad = [r for r in rows if r not in ROWS] + [v for v in variants if v not in {x[0] for x in VARIANTS}]
    if bad:
        p.error(f"unknown row or variant '{bad[0]}'")
    if args.smoke:
        args.seeds = 1
    if args.seeds < 1 or args.jobs < 1:
        p.error("--seeds and --jobs must be at least 1")
    return args, rows, variants


def main(argv=None) -> int:
    args, rows, variants = parse_args(argv)
    t0 = time.perf_counter()
    out = Path(args.output)
    fits = run_tasks(tasks(rows, variants, args.seeds), args.jobs, Path(args.cache) if args.cache else None,
                     Path(args.records) if args.records else out / "records")
    summary = summarise(fits, rows, args.seeds)
    rules = rule_table(summary, args.tolerance)
    write_outputs(out, fits, summary, rules, args, time.perf_counter() - t0)
    print(f"wrote {out / 'matrix.md'}")
    failing = rules[rules["default_worse"]] if not rules.empty else rules
    for r in failing.itertuples(index=False):
        print(f"default worse: {r.group} vs {r.alternative} on {r.row} ({r.default} > {r.alternative_score})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
