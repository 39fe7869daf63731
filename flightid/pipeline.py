"""End-to-end data-reduction runs: records -> reconstruction -> estimators -> comparison report.

A run is described by a :class:`RunConfig` (from a TOML file, ``flightid run CONFIG.toml``, or
from a dict; the embedded demo is one too, :data:`DEMO_CONFIG`). The whole configuration is
checked before any work: unknown keys, bad paths, unknown methods or options, and then, once
the records are imported or simulated (cheap), windows outside a record. Only then do the
reconstruction and the estimators run. Outputs go into one folder::

    OUT/records/NAME.csv + .json        records the estimators saw (corrected, if reconstructed)
    OUT/records/NAME_measured.csv       the same before the reconstruction
    OUT/estimates/LABEL.json            one estimate per method
    OUT/report.md, report.html, *.png, parameters.csv, summary.csv   (flightid.report.compare)
    OUT/run.json                        the resolved configuration and the stage timings

Relative paths in a config file (records, sensor files, reference files) are relative to the
config file's folder; the output folder is relative to the current directory.
"""

from __future__ import annotations

import copy
import sys
import time
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from .errors import FlightIDError, construct
from .records import Estimate, FlightRecord, atomic_write, check_writable, record_paths, to_json

#: The embedded demo: JSBSim ATTAS at 160 kn, the paper's case 5 inputs, the default sensor
#: errors and noise, reconstruction, every method, compared against the simulation's truth.
DEMO_CONFIG = {
    "title": "flightid demo: JSBSim ATTAS, 160 kn, case 5 inputs, default sensor errors",
    "description": [
        "The embedded default run: the JSBSim 6-DOF ATTAS flies the paper's case 5 (aileron 3-2-1-1, "
        "then the rudder 3-2-1-1 one second after it) at 160 kn and 16,000 ft; the default sensor "
        "model adds biases, scale factors, a delay, sensor positions away from the CG and noise; the "
        "flight-path reconstruction estimates and removes those errors; least squares, output error "
        "and the Delta method (paper and refined modes) estimate the derivatives from the corrected "
        "record, and are compared against the model's true derivatives."],
    "output": "flightid-demo",
    "truth": True,
    "records": [{"name": "case5", "model": "jsbsim", "case": 5, "speed_kts": 160.0, "altitude_ft": 16000.0,
                 "noise_pct": 0.0, "sensors": "default", "seed": 1}],
    "reconstruction": {"enabled": True},
    "methods": [{"method": "ls"}, {"method": "oem", "start": "ls"},
                {"method": "delta", "mode": "paper", "label": "delta-paper"},
                {"method": "delta", "mode": "refined", "label": "delta-refined"}],
}

TOP_KEYS = {"title", "description", "output", "truth", "records", "reconstruction", "methods", "reference"}
SIM_KEYS = {"name", "model", "case", "speed_kts", "altitude_ft", "rate_hz", "duration", "noise_pct",
            "sensors", "seed", "estimate"}
REAL_KEYS = {"name", "path", "format", "column_map", "start", "end", "windows", "sensors", "seed", "estimate"}
REFERENCE_KEYS = {"file", "builtin", "values", "label"}
FORMATS = ("attas", "csv")


@dataclass
class RecordSpec:
    """One record of a run: simulated (``model``) or imported (``path``), with its time windows."""

    name: str
    model: str | None = None
    options: dict = field(default_factory=dict)   # simulator options
    path: Path | None = None
    format: str | None = None
    column_map: str | None = None
    windows: list = field(default_factory=list)   # [(start, end)], start/end may be None
    sensors: str | None = None
    seed: int = 0
    estimate: bool = True


@dataclass
class MethodSpec:
    method: str
    label: str
    options: dict = field(default_factory=dict)


@dataclass
class RunConfig:
    """A validated run description. Build it with :meth:`from_toml` or :meth:`from_dict`."""

    records: list[RecordSpec]
    methods: list[MethodSpec]
    output: Path
    reconstruction: dict | None = None          # FlightPathReconstruction options, None = off
    reference: dict | None = None               # {"values": {...}, "label": str}
    truth: bool = True
    title: str | None = None
    description: list[str] = field(default_factory=list)
    source: str = "configuration"

    # ---- construction and validation -------------------------------------------------
    @classmethod
    def from_toml(cls, path: str | Path, output: str | Path | None = None) -> "RunConfig":
        path = Path(path)
        if not path.exists():
            raise FlightIDError(f"config file not found: {path}")
        try:
            data = tomllib.loads(path.read_text(encoding="utf-8"))
        except tomllib.TOMLDecodeError as exc:
            raise FlightIDError(f"{path}: not valid TOML ({exc})") from None
        except OSError as exc:
            raise FlightIDError(f"cannot read config {path}: {exc.strerror}") from None
        return cls.from_dict(data, base_dir=path.resolve().parent, source=str(path), output=output)

    @classmethod
    def from_dict(cls, data: dict, base_dir: str | Path = ".", source: str = "configuration",
                  output: str | Path | None = None) -> "RunConfig":
        """Check every key and value; raise a one-line FlightIDError naming the first problem."""
        base = Path(base_dir)
        where = source
        _known(data, TOP_KEYS, where)
        recs_in = data.get("records")
        if not isinstance(recs_in, list) or not recs_in:
            raise FlightIDError(f"{where}: no [[records]]: a run needs at least one record")
        records = [_record_spec(r, i, base, where) for i, r in enumerate(recs_in)]
        names = [r.name for r in records]
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise FlightIDError(f"{where}: record name '{dup[0]}' used twice; give each [[records]] its own name")
        if not any(r.estimate for r in records):
            raise FlightIDError(f"{where}: every record has estimate = false: nothing to estimate from")

        methods_in = data.get("methods")
        if not isinstance(methods_in, list) or not methods_in:
            raise FlightIDError(f"{where}: no [[methods]]: give at least one, e.g. [[methods]] method = \"ls\"")
        methods = [_method_spec(m, i, base, where) for i, m in enumerate(methods_in)]
        labels = [m.label for m in methods]
        dup = sorted({n for n in labels if labels.count(n) > 1})
        if dup:
            raise FlightIDError(f"{where}: method label '{dup[0]}' used twice; set label = \"...\" to tell them apart")

        recon = _reconstruction_spec(data.get("reconstruction"), where)
        reference = _reference_spec(data.get("reference"), base, where)
        truth = data.get("truth", True)
        if not isinstance(truth, bool):
            raise FlightIDError(f"{where}: truth must be true or false")
        out = output if output is not None else data.get("output")
        if out is None:
            out = "flightid-run"
        if not isinstance(out, (str, Path)) or not str(out).strip():
            raise FlightIDError(f"{where}: output must be a folder name")
        desc = data.get("description", [])
        desc = [desc] if isinstance(desc, str) else list(desc)
        title = data.get("title")
        if title is not None and not isinstance(title, str):
            raise FlightIDError(f"{where}: title must be a string")
        return cls(records, methods, Path(out), recon, reference, truth, title, [str(d) for d in desc], source)

    def output_files(self) -> list[Path]:
        """The files a run writes whose names are known before it starts."""
        out = self.output
        files = [out / "report.md", out / "report.html", out / "parameters.csv", out / "summary.csv",
                 out / "run.json"]
        for r in self.records:
            for name in _window_names(r):
                files += list(record_paths(out / "records" / name))
                if self.reconstruction is not None:
                    files += list(record_paths(out / "records" / f"{name}_measured"))
        files += [out / "estimates" / f"{m.label}.json" for m in self.methods]
        return files

    def to_dict(self) -> dict:
        """The resolved configuration (paths absolute), for the run's provenance file."""
        return {
            "title": self.title, "output": str(self.output), "truth": self.truth,
            "records": [{k: (str(v) if isinstance(v, Path) else v) for k, v in r.__dict__.items()} for r in self.records],
            "reconstruction": self.reconstruction,
            "methods": [m.__dict__ for m in self.methods],
            "reference": self.reference,
        }


def _known(d, keys: set, where: str) -> None:
    if not isinstance(d, dict):
        raise FlightIDError(f"{where}: expected a table of settings")
    bad = sorted(set(d) - keys)
    if bad:
        raise FlightIDError(f"{where}: unknown key '{bad[0]}' (known: {', '.join(sorted(keys))})")


def _number(d: dict, key: str, where: str, default=None, integer=False):
    v = d.get(key, default)
    if v is None:
        return None
    if isinstance(v, bool) or not isinstance(v, (int, float)) or (integer and not isinstance(v, int)):
        raise FlightIDError(f"{where}: {key} must be {'an integer' if integer else 'a number'}, got {v!r}")
    return v


def _resolve(base: Path, p) -> Path:
    p = Path(str(p)).expanduser()
    return p if p.is_absolute() else base / p


def _record_spec(r, i: int, base: Path, where: str) -> RecordSpec:
    w = f"{where}: [[records]] #{i + 1}"
    if not isinstance(r, dict):
        raise FlightIDError(f"{w}: expected a table")
    if ("model" in r) == ("path" in r):
        raise FlightIDError(f"{w}: give either model = \"jsbsim\"|\"lateral\" (simulated) or path = \"FILE\" (real)")
    name = r.get("name")
    if name is not None and (not isinstance(name, str) or not name.strip() or "/" in name):
        raise FlightIDError(f"{w}: name must be a plain string (used as the file name)")
    estimate = r.get("estimate", True)
    if not isinstance(estimate, bool):
        raise FlightIDError(f"{w}: estimate must be true or false")
    seed = _number(r, "seed", w, 0, integer=True)
    sensors = r.get("sensors")
    if sensors is not None:
        sensors = _sensor_spec(sensors, base, w)
    if "model" in r:
        _known(r, SIM_KEYS, w)
        from .simulation import MODELS

        model = r["model"]
        if model not in MODELS:
            raise FlightIDError(f"{w}: unknown model '{model}' (known: {', '.join(MODELS)})")
        _simulator(model, w)  # importable?
        if "case" not in r:
            raise FlightIDError(f"{w}: simulated record needs case = 1..7 (the paper's manoeuvres)")
        from .manoeuvres import preset

        try:
            preset(str(r["case"]))
        except FlightIDError as exc:
            raise FlightIDError(f"{w}: {exc}") from None
        opts = {}
        for k in ("speed_kts", "altitude_ft", "rate_hz", "duration", "noise_pct"):
            v = _number(r, k, w)
            if v is not None:
                opts[k] = float(v)
        if opts.get("rate_hz", 1.0) <= 0 or opts.get("duration", 1.0) <= 0:
            raise FlightIDError(f"{w}: rate_hz and duration must be positive")
        return RecordSpec(name or f"case{r['case']}", model=model, options={"case": r["case"], **opts},
                          sensors=sensors, seed=seed, estimate=estimate)
    _known(r, REAL_KEYS, w)
    path = _resolve(base, r["path"])
    if not path.exists():
        raise FlightIDError(f"{w}: record file not found: {path}")
    fmt = r.get("format")
    if fmt is None:
        fmt = "attas" if path.suffix.lower() == ".mat" else "csv"
    if fmt not in FORMATS:
        raise FlightIDError(f"{w}: unknown format '{fmt}' (known: {', '.join(FORMATS)})")
    column_map = r.get("column_map")
    if column_map is not None:
        column_map = _resolve(base, column_map)
        if not column_map.exists():
            raise FlightIDError(f"{w}: column map not found: {column_map}")
        column_map = str(column_map)
    if "windows" in r and ("start" in r or "end" in r):
        raise FlightIDError(f"{w}: give either windows = [[t0, t1], ...] or start/end, not both")
    if "windows" in r:
        wins = r["windows"]
        if not isinstance(wins, list) or not wins or not all(
                isinstance(x, list) and len(x) == 2 and all(isinstance(v, (int, float)) and not isinstance(v, bool)
                                                            for v in x) for x in wins):
            raise FlightIDError(f"{w}: windows must be a list of [start, end] pairs in seconds")
        windows = [(float(a), float(b)) for a, b in wins]
    else:
        windows = [(_number(r, "start", w), _number(r, "end", w))]
    for a, b in windows:
        if a is not None and b is not None and b <= a:
            raise FlightIDError(f"{w}: window {a:g}-{b:g} s ends before it starts")
    return RecordSpec(name or path.stem, path=path, format=fmt, column_map=column_map, windows=windows,
                      sensors=sensors, seed=seed, estimate=estimate)


def _window_names(r: RecordSpec) -> list[str]:
    if r.model is not None or len(r.windows) <= 1:
        return [r.name]
    return [f"{r.name}_{i + 1}" for i in range(len(r.windows))]


def _sensor_spec(spec, base: Path, where: str):
    from . import sensors as S

    if not isinstance(spec, str):
        raise FlightIDError(f"{where}: sensors must be a preset name or a JSON file")
    if not hasattr(S, "apply_sensors"):
        raise FlightIDError(f"{where}: the sensor model is not available in this installation")
    presets = getattr(S, "PRESETS", {})
    if spec.lower() not in presets:
        p = _resolve(base, spec)
        if not p.exists():
            raise FlightIDError(f"{where}: sensors '{spec}' is neither a preset ({', '.join(sorted(presets))}) "
                                "nor an existing JSON file")
        spec = str(p)
    S.load_spec(spec)  # raises on a malformed file
    return spec


def _simulator(model: str, where: str):
    try:
        if model == "jsbsim":
            from .simulation.jsbsim import simulate_jsbsim as f
        else:
            from .simulation.lateral import simulate_lateral as f
    except ImportError as exc:
        raise FlightIDError(f"{where}: simulator '{model}' is not available in this installation ({exc})") from None
    return f


def _method_spec(m, i: int, base: Path, where: str) -> MethodSpec:
    from .estimators import REGISTRY, make_estimator

    w = f"{where}: [[methods]] #{i + 1}"
    if not isinstance(m, dict) or "method" not in m:
        raise FlightIDError(f"{w}: needs method = \"ls\"|\"oem\"|\"delta\"")
    method = m["method"]
    if method not in REGISTRY:
        raise FlightIDError(f"{w}: unknown method '{method}' (known: {', '.join(REGISTRY)})")
    options = {k: v for k, v in m.items() if k not in ("method", "label")}
    if method == "oem" and isinstance(options.get("start"), str) and options["start"].endswith(".json"):
        p = _resolve(base, options["start"])
        if not p.exists():
            raise FlightIDError(f"{w}: start-value file not found: {p}")
        options["start"] = str(p)
    try:
        make_estimator(method, **options)  # checks the option names and values
    except FlightIDError as exc:
        raise FlightIDError(f"{w}: {exc}") from None
    label = m.get("label")
    if label is None:
        mode = options.get("mode")
        label = f"{method}-{mode}" if mode else method
    if not isinstance(label, str) or not label.strip() or "/" in label:
        raise FlightIDError(f"{w}: label must be a plain string (used as the file name)")
    return MethodSpec(method, label, options)


def _reconstruction_spec(r, where: str) -> dict | None:
    if r is None:
        return None
    w = f"{where}: [reconstruction]"
    if not isinstance(r, dict):
        raise FlightIDError(f"{w}: expected a table")
    enabled = r.get("enabled", True)
    if not isinstance(enabled, bool):
        raise FlightIDError(f"{w}: enabled must be true or false")
    options = {k: v for k, v in r.items() if k != "enabled"}
    try:
        from .reconstruction import FlightPathReconstruction
    except ImportError as exc:
        if enabled:
            raise FlightIDError(f"{w}: the flight-path reconstruction is not available in this installation ({exc})") from None
        return None
    try:
        construct(FlightPathReconstruction, options, "reconstruction")
    except FlightIDError as exc:
        raise FlightIDError(f"{w}: {exc}") from None
    return options if enabled else None


def _reference_spec(r, base: Path, where: str) -> dict | None:
    if r is None:
        return None
    w = f"{where}: [reference]"
    if isinstance(r, str):
        r = {"file": r}
    _known(r, REFERENCE_KEYS, w)
    given = [k for k in ("file", "builtin", "values") if k in r]
    if len(given) != 1:
        raise FlightIDError(f"{w}: give exactly one of file, builtin or values")
    label = r.get("label")
    if "file" in r:
        from .report import load_reference

        p = _resolve(base, r["file"])
        values, lab = load_reference(p)
        return {"values": values, "label": label or lab, "source": str(p)}
    if "builtin" in r:
        from .aircraft import ATTAS_REFERENCE_DERIVATIVES

        key = str(r["builtin"]).lower().replace(" ", "")
        table = {f"attas-{int(k)}": v for k, v in ATTAS_REFERENCE_DERIVATIVES.items()}
        if key not in table:
            raise FlightIDError(f"{w}: unknown builtin reference '{r['builtin']}' (known: {', '.join(table)})")
        return {"values": dict(table[key]), "label": label or f"ATTAS {key.split('-')[1]} kn (paper Ref. 9)",
                "source": f"builtin {key}"}
    vals = r["values"]
    from .records import PARAMETERS

    if not isinstance(vals, dict) or not all(isinstance(v, (int, float)) and not isinstance(v, bool)
                                             for v in vals.values()):
        raise FlightIDError(f"{w}: values must be a table of parameter = number")
    bad = [k for k in vals if k not in PARAMETERS]
    if bad:
        raise FlightIDError(f"{w}: unknown parameter '{bad[0]}' (known: Cy_0 ... Cn_dr)")
    return {"values": {k: float(v) for k, v in vals.items()}, "label": label or "reference", "source": "inline"}


# ---- running -------------------------------------------------------------------------------
@dataclass
class RunResult:
    """Everything a run produced (the files are in ``config.output``)."""

    config: RunConfig
    records: list[FlightRecord]                 # what the estimators saw
    measured: list[FlightRecord]                # before the reconstruction (all records)
    estimates: list[Estimate]
    labels: list[str]
    report: object                              # flightid.report.ReportResult
    reconstruction: object | None = None        # flightid.reconstruction.ReconstructionResult
    truth: dict | None = None
    warnings: list[str] = field(default_factory=list)
    timings: dict = field(default_factory=dict)


class _Stages:
    """A tqdm bar over the run's stages (stderr), with each stage's wall time."""

    def __init__(self, names: list[str], enabled: bool):
        self.timings: dict[str, float] = {}
        self.bar = None
        if enabled:
            from tqdm import tqdm

            self.bar = tqdm(total=len(names), unit="stage", file=sys.stderr, dynamic_ncols=True,
                            bar_format="{desc:<34}{bar}| {n_fmt}/{total_fmt} [{elapsed}]")

    def run(self, name: str, func):
        if self.bar is not None:
            self.bar.set_description_str(name)
        t0 = time.perf_counter()
        try:
            return func()
        finally:
            self.timings[name] = time.perf_counter() - t0
            if self.bar is not None:
                self.bar.update(1)

    def close(self, finished: bool = True):
        if self.bar is not None:
            if finished:
                self.bar.set_description_str("done")
            self.bar.close()


def acquire_records(config: RunConfig) -> tuple[list[FlightRecord], list[bool], list[str]]:
    """Simulate or import every record, cut its windows (checked against the record) and apply
    its sensor model: the records, whether each is for estimation, and the warnings."""
    records, use, warnings = [], [], []
    for spec in config.records:
        if spec.model is not None:
            from .manoeuvres import preset

            opts = dict(spec.options)
            man = preset(str(opts.pop("case")))
            rec = _simulator(spec.model, spec.name)(man, seed=spec.seed, **opts)
            rec.name = spec.name
            got = [rec]
        else:
            got = _import_windows(spec)
        for rec in got:
            if spec.sensors is not None:
                from .sensors import apply_sensors

                rec = apply_sensors(rec, spec.sensors, seed=spec.seed)
            records.append(rec)
            use.append(spec.estimate)
    return records, use, warnings


def _import_windows(spec: RecordSpec) -> list[FlightRecord]:
    from .importers import import_file

    whole = import_file(spec.path, format=spec.format, **({"column_map": spec.column_map} if spec.column_map else {}))
    if not whole:
        raise FlightIDError(f"{spec.path}: no record found in the file")
    out = []
    names = _window_names(spec)
    for (a, b), name in zip(spec.windows, names):
        if a is None and b is None:
            if len(whole) > 1:
                raise FlightIDError(f"{spec.path} holds {len(whole)} manoeuvres: give windows = [[t0, t1], ...]")
            rec = whole[0].copy()
        else:
            rec = None
            for cand in whole:
                t = cand.t
                tol = 0.5 * cand.dt
                lo, hi = (t[0] if a is None else a), (t[-1] if b is None else b)
                if lo >= t[0] - tol and hi <= t[-1] + tol:
                    rec = cand.window(lo, hi)
                    break
            if rec is None:
                spans = ", ".join(f"{c.t[0]:g}-{c.t[-1]:g} s" for c in whole)
                lo = "start" if a is None else f"{a:g}"
                hi = "end" if b is None else f"{b:g}"
                raise FlightIDError(f"record {name}: window {lo}-{hi} s is outside {spec.path.name} (t = {spans})")
        rec.name = name
        out.append(rec)
    return out


def run(config: RunConfig, force: bool = False, progress: bool = True, notes: list[str] | None = None) -> RunResult:
    """Carry out a validated run: records, reconstruction, estimation, report.

    ``notes``: warnings from before the run (e.g. the demo's fallbacks), listed in the report.
    Progress bars go to stderr when ``progress``.
    """
    _refuse_existing(config.output, config.output_files(), force)  # refuse before any work, create nothing yet
    warnings: list[str] = list(notes or [])

    # Importing and simulating are cheap: done before the progress bar, so that a window outside
    # a record or an impossible flight condition fails in one line before any real work.
    t0 = time.perf_counter()
    measured, use, w = acquire_records(config)
    warnings += w
    t_records = time.perf_counter() - t0
    stages = (["reconstruction"] if config.reconstruction is not None else [])
    stages += [f"estimate: {m.label}" for m in config.methods] + ["report"]
    bar = _Stages(stages, progress)
    bar.timings["records"] = t_records
    ok = False
    try:
        recon = None
        corrected = measured
        if config.reconstruction is not None:
            from .reconstruction import FlightPathReconstruction

            recon = bar.run("reconstruction",
                            lambda: FlightPathReconstruction(**config.reconstruction).fit(measured))
            corrected = list(recon.records)
            warnings += [f"[reconstruction] {x}" for x in recon.warnings]
        est_records = [r for r, u in zip(corrected, use) if u]

        from .estimators import make_estimator

        estimates = []
        for m in config.methods:
            data = est_records if len(est_records) > 1 else est_records[0]
            est = bar.run(f"estimate: {m.label}", lambda m=m, data=data: make_estimator(m.method, **m.options).fit(data))
            estimates.append(est)

        truth = None
        if config.truth:
            truths = [r.meta.get("truth") for r in est_records]
            if all(isinstance(t, dict) for t in truths):
                truth = truths[0]
                if any(t != truth for t in truths[1:]):
                    warnings.append("the records' true derivatives differ; the report compares against "
                                    f"those of {est_records[0].name}")

        # Files: records, estimates, then the report (which checks its own files again).
        out = config.output
        files = {}
        rec_paths = {}
        for rec, raw in zip(corrected, measured):
            csv_path, json_path = record_paths(out / "records" / rec.name)
            files.update(_record_files(rec, csv_path, json_path))
            rec_paths[rec.name] = str(csv_path)
            if recon is not None:
                files.update(_record_files(raw, *record_paths(out / "records" / f"{raw.name}_measured")))
        for m, est in zip(config.methods, estimates):
            est.record = [rec_paths[r.name] for r in est_records] if len(est_records) > 1 else rec_paths[est_records[0].name]
            files[out / "estimates" / f"{m.label}.json"] = to_json(est.to_dict())
        check_writable(list(files), force)
        atomic_write(files)

        from .report import compare

        ref = config.reference
        description = list(config.description)
        report = bar.run("report", lambda: compare(
            {m.label: est for m, est in zip(config.methods, estimates)}, truth=truth,
            reference=(ref or {}).get("values"), reconstruction=recon, measured=measured, records=est_records,
            output_dir=out, force=force, title=config.title, notes=warnings, description=description,
            reference_label=(ref or {}).get("label")))
        ok = True
    finally:
        bar.close(ok)
    timings = dict(bar.timings)
    run_info = {"config": config.to_dict(), "source": config.source, "timings_s": timings,
                "warnings": warnings, "reference_label": (config.reference or {}).get("label")}
    run_json = out / "run.json"
    check_writable([run_json], force)
    atomic_write({run_json: to_json(run_info)})
    return RunResult(config, est_records, measured, estimates, [m.label for m in config.methods], report,
                     recon, truth, warnings, timings)


def _refuse_existing(out: Path, paths, force: bool) -> None:
    """check_writable without creating folders: a run that fails its checks leaves nothing behind."""
    if out.exists() and not out.is_dir():
        raise FlightIDError(f"output {out} exists and is not a folder")
    if not force:
        for p in paths:
            if Path(p).exists():
                raise FlightIDError(f"output {p} exists; use --force to replace it")


def _record_files(rec: FlightRecord, csv_path: Path, json_path: Path) -> dict:
    cols = ["t"] + [c for c in rec.data.columns if c != "t"]
    return {csv_path: rec.data[cols].to_csv(index=False, float_format="%.12g", lineterminator="\n"),
            json_path: to_json(rec.meta)}


from .report.reconstruction import reconstruction_section  # noqa: E402,F401 - moved to the report, kept importable


# ---- entry points ----------------------------------------------------------------------------
def _print_result(result: RunResult) -> None:
    from .report.tables import format_table

    print(format_table(result.estimates, truth=result.truth, reference=(result.config.reference or {}).get("values"),
                       labels=result.labels))
    if result.truth is not None:
        print("(truth: the simulation's true derivatives)")
    elif result.config.reference:
        print(f"(reference: {result.config.reference['label']})")
    s = result.report.summary
    cols = [c for c in ("R2 Cy", "R2 Cl", "R2 Cn", "median |error| %", "within 2 std", "time s") if c in s]
    print("")
    print(s[cols].to_string(float_format=lambda x: f"{x:.4g}"))
    for w in result.report.warnings:
        print(f"warning: {w}", file=sys.stderr)
    total = sum(result.timings.values())
    print(f"\nreport: {result.report.html} (and report.md, {len(result.report.figures)} figures) — {total:.0f} s")


def run_config(path: str | Path, force: bool = False, progress: bool = True, output: str | Path | None = None) -> RunResult:
    """``flightid run CONFIG.toml``: validate the whole file, then run it and print the summary.
    ``output`` replaces the file's output folder."""
    config = RunConfig.from_toml(path, output=output)
    result = run(config, force=force, progress=progress)
    _print_result(result)
    return result


def run_demo(output: str | Path = "flightid-demo", force: bool = False, progress: bool = True) -> RunResult:
    """``flightid demo``: the whole chain on the embedded default (:data:`DEMO_CONFIG`)."""
    config = RunConfig.from_dict(copy.deepcopy(DEMO_CONFIG), source="demo", output=output)
    result = run(config, force=force, progress=progress)
    _print_result(result)
    return result
