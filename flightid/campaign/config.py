"""Campaign descriptions: the TOML file, its validation and its expansion into run specs.

A campaign is a list of runs and a list of methods. Every run is estimated by every method.
A run is either a simulation (model, case, speed, altitude, noise, sensor preset, seed, ...)
or a window of a real record (path, window, seed for seeded methods). The TOML file::

    [campaign]                 # optional: name, description
    name = "paper robustness"

    [defaults]                 # optional: values every simulation run starts from
    model = "lateral"

    [grid]                     # a grid: every list is an axis, the runs are their product
    case = ["case5", "case7"]
    noise_pct = [0, 1, 5]
    seed = {start = 0, stop = 50}   # a range (stop exclusive), a list or one integer

    [[runs]]                   # more grids / single runs, same keys as [grid]
    case = "case5"
    speed_kts = 250

    [[records]]                # real (or previously written) records; path may be a glob
    path = "flights/*.csv"     # relative to the TOML file
    windows = [[5, 25], [40, 60]]   # or window = [t0, t1]; none: the whole record
    group = "160 kn"           # optional label the summary groups by

    [[methods]]
    method = "delta"
    label = "delta-paper"      # optional (default: method, or method-mode)
    options = {mode = "paper", seed = "$seed"}   # "$seed": the run's seed

``methods = ["ls", "oem"]`` is the short form. The whole file is validated before anything
runs: unknown keys, unknown methods or cases, options a method does not take, missing
records, all give one-line :class:`~flightid.errors.FlightIDError`. Values that only the
run can judge (e.g. a trim speed the model cannot fly) are left to the run, which records
its failure.
"""

from __future__ import annotations

import glob
import hashlib
import importlib.util
import itertools
import json
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from ..errors import FlightIDError

#: Simulation run fields, in grid-expansion order (the seed varies fastest), with defaults.
SIMULATION_DEFAULTS = {
    "model": "lateral",
    "case": None,
    "speed_kts": 160.0,
    "altitude_ft": 16000.0,
    "noise_pct": None,  # None: the case's own (case 7: 5 %)
    "sensors": None,    # sensor preset name or JSON file for flightid.sensors.apply_sensors
    "rate_hz": 25.0,
    "duration": None,   # None: the case's own
    "nonlinear": None,  # 3-DOF cubic terms, e.g. {Cn_beta3 = 2.0}
    "seed": 0,
}
RECORD_FIELDS = ("path", "window", "windows", "group", "seed")
METHOD_FIELDS = ("method", "label", "options")
TOP_LEVEL = ("campaign", "defaults", "grid", "runs", "records", "methods")
CAMPAIGN_FIELDS = ("name", "description")
SEED_PLACEHOLDER = "$seed"
NUMBER_FIELDS = ("speed_kts", "altitude_ft", "noise_pct", "rate_hz", "duration")


@dataclass(frozen=True)
class MethodSpec:
    """One estimator of the campaign: registry name, table label and constructor options."""

    method: str
    label: str
    options: dict = field(default_factory=dict)

    def options_for(self, seed: int) -> dict:
        """The constructor options with ``"$seed"`` replaced by the run's seed."""
        return {k: (int(seed) if v == SEED_PLACEHOLDER else v) for k, v in self.options.items()}

    def to_dict(self) -> dict:
        return {"method": self.method, "label": self.label, "options": dict(sorted(self.options.items()))}


@dataclass(frozen=True)
class RunSpec:
    """One run: a simulation (``kind='simulation'``) or a record window (``kind='record'``).

    ``fields`` holds the simulation fields of :data:`SIMULATION_DEFAULTS`, or for a record
    ``path`` (absolute), ``window`` ([t0, t1] or None), ``group`` and ``seed``.
    """

    kind: str
    fields: dict

    @property
    def seed(self) -> int:
        return int(self.fields.get("seed") or 0)

    def to_dict(self) -> dict:
        return {"kind": self.kind, **dict(sorted(self.fields.items()))}

    def label(self) -> str:
        """A short readable name (the run id adds a hash of the whole spec)."""
        f = self.fields
        if self.kind == "record":
            w = f.get("window")
            win = f"_{w[0]:g}-{w[1]:g}s" if w else ""
            return f"{Path(f['path']).stem}{win}_s{self.seed}"
        noise = "case" if f.get("noise_pct") is None else f"{f['noise_pct']:g}"
        return f"{f['model']}_{f['case']}_{f['speed_kts']:g}kt_n{noise}_s{self.seed}"


def run_id(spec: RunSpec, methods: list[MethodSpec]) -> str:
    """Stable id of a run: readable label + hash of the spec and the methods it is estimated by,
    so that a changed run or method list never reuses an old result."""
    canon = json.dumps({"run": spec.to_dict(), "methods": [m.to_dict() for m in methods]},
                       sort_keys=True, separators=(",", ":"))
    digest = hashlib.sha1(canon.encode()).hexdigest()[:10]
    safe = "".join(c if c.isalnum() or c in "._-" else "-" for c in spec.label())
    return f"{safe}-{digest}"


# ---- validation helpers ------------------------------------------------------------------
def _check_keys(table: dict, known, where: str) -> None:
    if not isinstance(table, dict):
        raise FlightIDError(f"{where} must be a table")
    for k in table:
        if k not in known:
            raise FlightIDError(f"unknown key '{k}' in {where} (known: {', '.join(known)})")


def _seeds(value, where: str) -> list[int]:
    """An integer, a list of integers or a range table {start, stop[, step]}."""
    if isinstance(value, bool):
        raise FlightIDError(f"{where}: seed must be an integer, a list or {{start, stop}}")
    if isinstance(value, int):
        return [value]
    if isinstance(value, list):
        if not value or not all(isinstance(v, int) and not isinstance(v, bool) for v in value):
            raise FlightIDError(f"{where}: seed list must hold integers")
        return list(value)
    if isinstance(value, dict):
        _check_keys(value, ("start", "stop", "step"), f"{where} seed range")
        try:
            start, stop, step = int(value.get("start", 0)), int(value["stop"]), int(value.get("step", 1))
        except (KeyError, TypeError, ValueError):
            raise FlightIDError(f"{where}: seed range needs integer 'stop' (and optional 'start', 'step')") from None
        seeds = list(range(start, stop, step)) if step else []
        if not seeds:
            raise FlightIDError(f"{where}: seed range {start}..{stop} step {step} is empty")
        return seeds
    raise FlightIDError(f"{where}: seed must be an integer, a list or {{start, stop}}")


def _values(key: str, value, where: str) -> list:
    """The axis values of one grid key (a scalar is a one-value axis)."""
    if key == "seed":
        return _seeds(value, where)
    if key == "nonlinear":
        vals = value if isinstance(value, list) else [value]
        for v in vals:
            if v is not None and not (isinstance(v, dict) and all(isinstance(x, (int, float)) for x in v.values())):
                raise FlightIDError(f"{where}: nonlinear must be a table of cubic terms, e.g. {{Cn_beta3 = 2.0}}")
        return vals
    vals = value if isinstance(value, list) else [value]
    if not vals:
        raise FlightIDError(f"{where}: '{key}' has an empty list")
    out = []
    for v in vals:
        if key in NUMBER_FIELDS:
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise FlightIDError(f"{where}: '{key}' must be a number, got {v!r}")
            v = float(v)
        elif key in ("model", "case", "sensors"):
            if not isinstance(v, str):
                raise FlightIDError(f"{where}: '{key}' must be a string, got {v!r}")
        out.append(v)
    return out


def _check_simulation(f: dict, where: str) -> None:
    """What can be judged before running: model, case, noise range, sensor preset."""
    from ..manoeuvres import preset
    from ..simulation import MODELS

    if f["model"] not in MODELS:
        raise FlightIDError(f"{where}: unknown model '{f['model']}' (known: {', '.join(MODELS)})")
    if f["case"] is None:
        raise FlightIDError(f"{where}: every simulation run needs a 'case' (case1 .. case7)")
    preset(f["case"])  # raises on an unknown case
    if f["noise_pct"] is not None and not 0.0 <= f["noise_pct"] <= 100.0:
        raise FlightIDError(f"{where}: noise_pct must be between 0 and 100 %, got {f['noise_pct']:g}")
    if f["rate_hz"] <= 0:
        raise FlightIDError(f"{where}: rate_hz must be positive")
    if f["duration"] is not None and f["duration"] <= 0:
        raise FlightIDError(f"{where}: duration must be positive")
    if f["nonlinear"] and f["model"] != "lateral":
        raise FlightIDError(f"{where}: nonlinear terms are for the 3-DOF model (model = 'lateral')")
    if importlib.util.find_spec(f"flightid.simulation.{f['model']}") is None:
        raise FlightIDError(f"{where}: model '{f['model']}' is not available in this installation")
    if f["sensors"] is not None:
        from .. import sensors

        if not hasattr(sensors, "apply_sensors"):
            raise FlightIDError(f"{where}: sensor presets are not available in this installation")
        known = getattr(sensors, "SENSOR_PRESETS", None) or getattr(sensors, "PRESETS", None)
        name = f["sensors"]
        if known is not None and name not in known and not Path(name).exists():
            raise FlightIDError(f"{where}: unknown sensor preset '{name}' (known: {', '.join(known)}, or a JSON file)")


def _expand(entry: dict, defaults: dict, where: str) -> list[RunSpec]:
    _check_keys(entry, tuple(SIMULATION_DEFAULTS), where)
    base = dict(SIMULATION_DEFAULTS)
    base.update(defaults)
    base.update(entry)
    axes = [(k, _values(k, base[k], where) if base[k] is not None else [None]) for k in SIMULATION_DEFAULTS]
    runs = []
    for combo in itertools.product(*(vals for _, vals in axes)):
        f = dict(zip((k for k, _ in axes), combo))
        _check_simulation(f, where)
        runs.append(RunSpec("simulation", f))
    return runs


def _window(value, where: str) -> list[float]:
    if (not isinstance(value, list) or len(value) != 2
            or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value)
            or not value[1] > value[0]):
        raise FlightIDError(f"{where}: a window is [t0, t1] in seconds with t1 > t0, got {value!r}")
    return [float(value[0]), float(value[1])]


def _expand_records(entry: dict, base_dir: Path, where: str) -> list[RunSpec]:
    _check_keys(entry, RECORD_FIELDS, where)
    if "path" not in entry or not isinstance(entry["path"], str):
        raise FlightIDError(f"{where}: needs 'path' (a record STEM.csv, or a glob)")
    if "window" in entry and "windows" in entry:
        raise FlightIDError(f"{where}: give 'window' or 'windows', not both")
    pattern = entry["path"]
    full = pattern if Path(pattern).is_absolute() else str(base_dir / pattern)
    paths = sorted(glob.glob(full)) if any(c in pattern for c in "*?[") else [full]
    paths = [p for p in paths if not p.endswith(".json")]
    if not paths:
        raise FlightIDError(f"{where}: no record matches '{pattern}'")
    if "windows" in entry:
        if not isinstance(entry["windows"], list) or not entry["windows"]:
            raise FlightIDError(f"{where}: 'windows' must be a list of [t0, t1]")
        windows = [_window(w, where) for w in entry["windows"]]
    else:
        windows = [_window(entry["window"], where)] if "window" in entry else [None]
    group = entry.get("group")
    if group is not None and not isinstance(group, str):
        raise FlightIDError(f"{where}: 'group' must be a string")
    seeds = _seeds(entry.get("seed", 0), where)
    runs = []
    for p in paths:
        from ..records import record_paths

        csv_path, json_path = record_paths(p)
        for f in (csv_path, json_path):
            if not f.exists():
                raise FlightIDError(f"{where}: record file not found: {f}")
        for w in windows:
            for s in seeds:
                runs.append(RunSpec("record", {"path": str(csv_path.resolve()), "window": w, "group": group,
                                               "seed": s}))
    return runs


def parse_methods(entries) -> list[MethodSpec]:
    """Method specs from strings or tables; each is constructed once to check its options."""
    from ..estimators import REGISTRY, make_estimator

    if not entries:
        raise FlightIDError("the campaign lists no methods (add [[methods]] or methods = [\"ls\"])")
    out, labels = [], set()
    for i, e in enumerate(entries if isinstance(entries, list) else [entries]):
        where = f"methods[{i + 1}]"
        if isinstance(e, MethodSpec):
            m = e
        else:
            if isinstance(e, str):
                e = {"method": e}
            _check_keys(e, METHOD_FIELDS, where)
            name = e.get("method")
            if name not in REGISTRY:
                raise FlightIDError(f"{where}: unknown method '{name}' (known: {', '.join(REGISTRY)})")
            options = e.get("options", {})
            if not isinstance(options, dict):
                raise FlightIDError(f"{where}: 'options' must be a table")
            label = e.get("label") or (f"{name}-{options['mode']}" if "mode" in options else name)
            if not isinstance(label, str):
                raise FlightIDError(f"{where}: 'label' must be a string")
            m = MethodSpec(name, label, dict(options))
        if m.label in labels:
            raise FlightIDError(f"{where}: method label '{m.label}' used twice; give each a distinct 'label'")
        labels.add(m.label)
        try:
            make_estimator(m.method, **m.options_for(0))  # checks the option names and values
        except FlightIDError as exc:
            raise FlightIDError(f"{where}: bad option for method '{m.method}': {exc}") from None
        out.append(m)
    return out


def parse_runs(runs) -> list[RunSpec]:
    """Run specs from RunSpec objects or dicts (simulation fields, or ``record``/``path`` entries)."""
    out = []
    for i, r in enumerate(runs):
        if isinstance(r, RunSpec):
            out.append(r)
        elif isinstance(r, dict) and "path" in r:
            out.extend(_expand_records(r, Path.cwd(), f"runs[{i + 1}]"))
        elif isinstance(r, dict):
            out.extend(_expand(r, {}, f"runs[{i + 1}]"))
        else:
            raise FlightIDError(f"runs[{i + 1}]: expected a table of run fields")
    return out


def check_unique(runs: list[RunSpec]) -> None:
    seen = {}
    for i, r in enumerate(runs):
        key = json.dumps(r.to_dict(), sort_keys=True)
        if key in seen:
            raise FlightIDError(f"run {r.label()} appears twice in the campaign (entries {seen[key] + 1} and {i + 1})")
        seen[key] = i


def read_config(path: str | Path) -> tuple[dict, list[RunSpec], list[MethodSpec]]:
    """Parse and validate a campaign TOML file: (campaign info, runs, methods)."""
    path = Path(path)
    if not path.exists():
        raise FlightIDError(f"campaign file not found: {path}")
    try:
        with open(path, "rb") as fh:
            cfg = tomllib.load(fh)
    except tomllib.TOMLDecodeError as exc:
        raise FlightIDError(f"malformed campaign file {path}: {exc}") from None
    _check_keys(cfg, TOP_LEVEL, f"{path.name}")
    info = cfg.get("campaign", {})
    _check_keys(info, CAMPAIGN_FIELDS, "[campaign]")
    defaults = cfg.get("defaults", {})
    _check_keys(defaults, tuple(k for k in SIMULATION_DEFAULTS if k != "seed") + ("seed",), "[defaults]")
    runs: list[RunSpec] = []
    if "grid" in cfg:
        runs += _expand(cfg["grid"], defaults, "[grid]")
    entries = cfg.get("runs", [])
    if not isinstance(entries, list):
        raise FlightIDError("'runs' must be an array of tables ([[runs]])")
    for i, e in enumerate(entries):
        runs += _expand(e, defaults, f"[[runs]] {i + 1}")
    recs = cfg.get("records", [])
    if not isinstance(recs, list):
        raise FlightIDError("'records' must be an array of tables ([[records]])")
    for i, e in enumerate(recs):
        runs += _expand_records(e, path.parent, f"[[records]] {i + 1}")
    if not runs:
        raise FlightIDError(f"{path.name}: no runs ([grid], [[runs]] or [[records]])")
    check_unique(runs)
    methods = parse_methods(cfg.get("methods"))
    return {"name": info.get("name", path.stem), "description": info.get("description", ""),
            "config": str(path)}, runs, methods
