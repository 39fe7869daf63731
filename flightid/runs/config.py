"""The one TOML schema of ``flightid run`` and ``flightid campaign``: parsing, defaults, paths.

See :mod:`flightid.runs` for the schema and its one rule ([[records]] are reduced together;
[grid] and [[runs]] make separate reductions). Everything here is checked before any work:
unknown keys (the error lists the known ones), bad values, missing files, methods and their
options, the reconstruction's options and the reference. Every path-valued option (record
paths, column maps, sensor files, reference files, start-value estimate files) is relative
to the config file's folder; the output folder is relative to the current directory.
"""

from __future__ import annotations

import glob
import itertools
import json
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from ..errors import FlightIDError, construct
from .options import normalise

# The layers a run file names (records, simulation, importers, sensors, estimators, reconstruction,
# report) are imported inside the functions that read their entries (deferred: reading a file, as
# `flightid estimate` does for its one method, loads only what it names, not every layer's numba
# kernels and scipy modules).

TOP_KEYS = ("title", "description", "output", "truth", "defaults", "grid", "runs", "records", "methods",
            "reconstruction", "reference", "validation", "repeatability", "proof_of_match", "structure")
#: Simulation fields with their defaults (the simulators' own defaults).
SIMULATION_DEFAULTS = {"model": "lateral", "case": None, "speed_kts": 160.0, "altitude_ft": 16000.0,
                       "rate_hz": 25.0, "duration": None, "noise_pct": None, "nonlinear": None}
#: Simulation fields of turbulence (flightid.simulation.turbulence): in a record's source only
#: where it flies in turbulence, so that calm-air runs keep their ids.
TURBULENCE_KEYS = ("turbulence", "turbulence_scale", "turbulence_seed")
FILE_KEYS = ("path", "format", "column_map")
COMMON_KEYS = ("name", "sensors", "seed")
RECORD_KEYS = (tuple(SIMULATION_DEFAULTS) + TURBULENCE_KEYS + FILE_KEYS + COMMON_KEYS
               + ("window", "windows", "estimate", "flight"))
POINT_KEYS = tuple(SIMULATION_DEFAULTS) + TURBULENCE_KEYS + FILE_KEYS + COMMON_KEYS + ("window", "group")
DEFAULT_KEYS = tuple(k for k in RECORD_KEYS
                     if k not in ("name", "window", "windows", "estimate", "path", "flight"))
NUMBER_KEYS = ("speed_kts", "altitude_ft", "rate_hz", "duration", "noise_pct")
REFERENCE_KEYS = ("file", "builtin", "values", "label")
VALIDATION_KEYS = ("records", "biases")
PROOF_KEYS = ("records", "segments", "base")
#: [structure]'s own keys; the others are the selection method's constructor options
STRUCTURE_KEYS = ("method", "use")
REPEATABILITY_KEYS = ("records",)
SEED_PLACEHOLDER = "$seed"

#: One-line hints for keys of the formats before the one schema.
OLD_KEYS = {
    "campaign": "[campaign] is gone: write title = \"...\" (and description = \"...\") at the top of the file",
}


@dataclass
class RecordSpec:
    """One record: simulated (``source`` holds the simulation fields, ``model`` among them) or
    from a file (``source`` = {path, format, column_map}); cut to ``windows`` ([start, end]
    pairs, either may be None; none: the whole record), then ``sensors`` applied."""

    name: str
    source: dict
    windows: list = field(default_factory=list)
    sensors: str | None = None
    seed: int = 0
    estimate: bool = True
    flight: str | None = None           # the flight it belongs to (default: its file, or its own name)

    @property
    def simulated(self) -> bool:
        return "model" in self.source

    def flight_name(self) -> str:
        """Its flight: the ``flight`` given, else its file's name, else its own name (a
        simulated record is a flight of its own; its windows are manoeuvres of that flight)."""
        if self.flight:
            return self.flight
        return Path(self.source["path"]).name if "path" in self.source else self.name

    def names(self) -> list[str]:
        """The names of the records it yields: NAME, or NAME_1, NAME_2, ... for several windows."""
        if len(self.windows) <= 1:
            return [self.name]
        return [f"{self.name}_{i + 1}" for i in range(len(self.windows))]

    def to_dict(self) -> dict:
        out = {"name": self.name, **dict(sorted(self.source.items())), "windows": [list(w) for w in self.windows],
               "sensors": self.sensors, "seed": self.seed, "estimate": self.estimate}
        return out | ({"flight": self.flight} if self.flight else {})  # absent: the run ids stay as they were

    @classmethod
    def from_dict(cls, d: dict) -> "RecordSpec":
        keys = (*SIMULATION_DEFAULTS, *(k for k in TURBULENCE_KEYS if k in d)) if "model" in d else FILE_KEYS
        return cls(d["name"], {k: d.get(k) for k in keys}, [tuple(w) for w in d.get("windows", [])],
                   d.get("sensors"), int(d.get("seed", 0)), bool(d.get("estimate", True)), d.get("flight"))


@dataclass
class Reduction:
    """One data reduction: records reduced together. ``seed`` is what ``"$seed"`` stands for
    (the grid point's seed; for [[records]], the first record's)."""

    records: list[RecordSpec]
    group: str | None = None

    @property
    def seed(self) -> int:
        return self.records[0].seed

    def record_names(self) -> list[str]:
        return [n for r in self.records for n in r.names()]

    def flights(self, names) -> dict[str, list[str]]:
        """{flight: its records among ``names``}, in the order of the records."""
        flight = {n: spec.flight_name() for spec in self.records for n in spec.names()}
        out: dict[str, list[str]] = {}
        for n in dict.fromkeys(names):
            out.setdefault(flight[n], []).append(n)
        return out

    def label(self) -> str:
        """A short readable name (a campaign's run id adds a hash of the whole spec)."""
        parts = []
        for r in self.records:
            s = r.source
            if r.simulated:
                noise = "case" if s["noise_pct"] is None else f"{s['noise_pct']:g}"
                turb = f"_t{s['turbulence']}" if s.get("turbulence") is not None else ""
                parts.append(f"{s['model']}_{s['case']}_{s['speed_kts']:g}kt_n{noise}{turb}")
            else:
                w = r.windows[0] if len(r.windows) == 1 else None
                win = f"_{w[0]:g}-{w[1]:g}s" if w and None not in w else ""
                parts.append(f"{Path(s['path']).stem}{win}")
        return "+".join(parts) + f"_s{self.seed}"

    def to_dict(self) -> dict:
        return {"records": [r.to_dict() for r in self.records], "group": self.group}

    @classmethod
    def from_dict(cls, d: dict) -> "Reduction":
        return cls([RecordSpec.from_dict(r) for r in d["records"]], d.get("group"))


@dataclass(frozen=True)
class MethodSpec:
    """One estimator: registry name, label (table column, estimate file name) and options."""

    method: str
    label: str
    options: dict = field(default_factory=dict)

    def options_for(self, seed: int) -> dict:
        """The constructor options with ``"$seed"`` replaced by the reduction's seed."""
        return {k: (int(seed) if v == SEED_PLACEHOLDER else v) for k, v in self.options.items()}

    def to_dict(self) -> dict:
        return {"method": self.method, "label": self.label, "options": dict(sorted(self.options.items()))}

    @classmethod
    def from_dict(cls, d: dict) -> "MethodSpec":
        return cls(d["method"], d["label"], dict(d.get("options", {})))


@dataclass
class Config:
    """A checked description of one or more data reductions (:func:`read_config`, :meth:`from_dict`)."""

    reductions: list[Reduction]
    methods: list[MethodSpec]
    reconstruction: dict | None = None   # FlightPathReconstruction options; None: no reconstruction
    reference: dict | None = None        # {"values", "label", "source"}
    truth: bool = True
    output: Path | None = None
    title: str | None = None
    description: list[str] = field(default_factory=list)
    source: str = "configuration"
    #: {"records": [names], "biases": ...}: records held back from the estimation, each model
    #: flown on them (flightid.validation); None: no validation
    validation: dict | None = None
    #: {"records": [names]}: records each method also estimates alone, their differences judged
    #: against the stds (flightid.report.repeatability); None: no repeatability check
    repeatability: dict | None = None
    #: {"records": [names], "segments", "base"}: records held back from the estimation, each
    #: method's estimate exported and flown on them (flightid.proof_of_match); None: none
    proof_of_match: dict | None = None
    #: {"method", "options", "use"}: the model structure selected on the estimation records
    #: (structure.md, model.toml), estimated by the methods that take a model file where
    #: ``use``; None: no selection
    structure: dict | None = None

    @classmethod
    def from_dict(cls, data: dict, base_dir: str | Path = ".", source: str = "configuration") -> "Config":
        """Check every key and value; raise a one-line FlightIDError naming the first problem."""
        return _parse(data, Path(base_dir), source)

    def single(self) -> Reduction:
        """The one reduction of a ``flightid run`` file."""
        if len(self.reductions) != 1:
            raise FlightIDError(f"{self.source}: describes {len(self.reductions)} separate data reductions "
                                "([grid]/[[runs]]); run it with `flightid campaign`, or list the records "
                                "to reduce together in [[records]]")
        return self.reductions[0]

    def to_dict(self) -> dict:
        """The resolved configuration (paths absolute), for provenance files."""
        return {"title": self.title, "output": None if self.output is None else str(self.output),
                "truth": self.truth, "reductions": [r.to_dict() for r in self.reductions],
                "methods": [m.to_dict() for m in self.methods], "reconstruction": self.reconstruction,
                "reference": self.reference, "validation": self.validation, "repeatability": self.repeatability,
                "proof_of_match": self.proof_of_match, "structure": self.structure}


def read_config(path: str | Path) -> Config:
    """Parse and check a TOML file of the one schema (the file and its records noted as the
    command's inputs)."""
    from ..records import note_input, record_paths

    path = Path(path)
    note_input(path, f"the run file {path}")
    if not path.exists():
        raise FlightIDError(f"config file not found: {path}")
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise FlightIDError(f"{path}: not valid TOML ({exc})") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise FlightIDError(f"cannot read config {path}: {exc}") from None
    config = Config.from_dict(data, path.resolve().parent, str(path))
    for spec in (s for r in config.reductions for s in r.records if "path" in s.source):
        for f in (record_paths(spec.source["path"]) if spec.source.get("format") == "record" else [spec.source["path"]]):
            note_input(f, f"record file {f} of {path}")  # before the run's early output checks
    return config


# ---- checking helpers --------------------------------------------------------------------------
def known_keys(table, keys, where: str, hints: dict | None = None) -> None:
    """A one-line error for a key not in ``keys`` (listing them), or its hint where ``hints`` has one."""
    if not isinstance(table, dict):
        raise FlightIDError(f"{where}: expected a table of settings")
    for k in table:
        if k not in keys:
            if hints and k in hints:
                raise FlightIDError(f"{where}: {hints[k]}")
            raise FlightIDError(f"{where}: unknown key '{k}' (known: {', '.join(keys)})")


def _number(v, key: str, where: str) -> float | None:
    if v is None:
        return None
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise FlightIDError(f"{where}: {key} must be a number, got {v!r}")
    return float(v)


def _resolve(base: Path, p) -> Path:
    p = Path(str(p)).expanduser()
    return p if p.is_absolute() else base / p


def case_name(value, where: str) -> str:
    """``5``, ``"5"`` and ``"case5"`` all name the preset ``case5`` (the elevator and multisine
    presets by name)."""
    from ..manoeuvres import ELEVATOR_PRESETS, MULTISINE_PRESETS, PRESETS, preset

    if isinstance(value, bool) or not isinstance(value, (int, str)):
        raise FlightIDError(f"{where}: case must be 1..7, \"case1\"..\"case7\", an elevator or a multisine preset "
                            f"({', '.join(ELEVATOR_PRESETS + tuple(MULTISINE_PRESETS))}), got {value!r}")
    # preset()'s own spelling rule; the preset is not built here: case 7's inputs are filtered
    # noise, and a grid would build them for every point in the process that only checks it
    key = str(value).lower().replace(" ", "")
    key = "case" + key if key.isdigit() else key
    if key in PRESETS or key in ELEVATOR_PRESETS or key in MULTISINE_PRESETS:
        return key
    try:
        return preset(str(value)).name
    except FlightIDError as exc:
        raise FlightIDError(f"{where}: {exc}") from None


def seeds(value, where: str) -> list[int]:
    """An integer, a list of integers or a range table {start, stop[, step]} (stop exclusive)."""
    if isinstance(value, int) and not isinstance(value, bool):
        return [value]
    if isinstance(value, list) and value and all(isinstance(v, int) and not isinstance(v, bool) for v in value):
        return list(value)
    if isinstance(value, dict):
        known_keys(value, ("start", "stop", "step"), f"{where} seed range")
        try:
            start, stop, step = int(value.get("start", 0)), int(value["stop"]), int(value.get("step", 1))
        except (KeyError, TypeError, ValueError):
            raise FlightIDError(f"{where}: seed range needs integer 'stop' (and optional 'start', 'step')") from None
        out = list(range(start, stop, step)) if step else []
        if not out:
            raise FlightIDError(f"{where}: seed range {start}..{stop} step {step} is empty")
        return out
    raise FlightIDError(f"{where}: seed must be an integer, a list of integers or {{start, stop}}")


def _window(value, where: str) -> tuple:
    if (not isinstance(value, list) or len(value) != 2
            or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value)
            or not value[1] > value[0]):
        raise FlightIDError(f"{where}: a window is [t0, t1] in seconds with t1 > t0, got {value!r}")
    return float(value[0]), float(value[1])


# ---- records ----------------------------------------------------------------------------------
def _simulation(e: dict, where: str) -> dict:
    """The checked simulation fields of a record entry (defaults filled in)."""
    from ..simulation import MODELS

    f = {k: e.get(k, d) for k, d in SIMULATION_DEFAULTS.items()}
    if f["model"] not in MODELS:
        raise FlightIDError(f"{where}: unknown model '{f['model']}' (known: {', '.join(MODELS)})")
    if f["case"] is None:
        raise FlightIDError(f"{where}: a simulated record needs case = 1..7 (the paper's manoeuvres), "
                            "an elevator preset (\"elv3211\", ...) or a multisine (\"msine_ar\", ...); "
                            "a record from a file needs path = \"FILE\"")
    f["case"] = case_name(f["case"], where)
    if f["model"] == "lateral" and f["case"].startswith("elv"):  # it would fly as no input at all
        raise FlightIDError(f"{where}: the 3-DOF lateral model has no elevator: case '{f['case']}' "
                            "needs model = \"jsbsim\"")
    for k in NUMBER_KEYS:
        f[k] = _number(f[k], k, where)
    if f["noise_pct"] is not None and not 0.0 <= f["noise_pct"] <= 100.0:
        raise FlightIDError(f"{where}: noise_pct must be between 0 and 100 %, got {f['noise_pct']:g}")
    if f["rate_hz"] is None or f["rate_hz"] <= 0 or (f["duration"] is not None and f["duration"] <= 0):
        raise FlightIDError(f"{where}: rate_hz and duration must be positive")
    nl = f["nonlinear"]
    if nl is not None:
        if not isinstance(nl, dict) or not all(isinstance(v, (int, float)) and not isinstance(v, bool)
                                               for v in nl.values()):
            raise FlightIDError(f"{where}: nonlinear must be a table of cubic terms, e.g. {{Cn_beta3 = 2.0}}")
        f["nonlinear"] = {k: float(v) for k, v in sorted(nl.items())} or None
    return f


def _turbulence(e: dict, source: dict, seed: int, where: str) -> dict:
    """The checked turbulence fields of a simulated record (none in calm air):
    ``turbulence_seed`` is an integer or ``"$seed"`` (the record's seed, also the default)."""
    from ..simulation.turbulence import parse_turbulence

    tseed = e.get("turbulence_seed", SEED_PLACEHOLDER)
    tseed = seed if tseed == SEED_PLACEHOLDER else tseed
    if isinstance(tseed, bool) or not isinstance(tseed, int):
        raise FlightIDError(f"{where}: turbulence_seed must be an integer or \"$seed\", got {tseed!r}")
    try:
        turb = parse_turbulence(e.get("turbulence"), source["altitude_ft"], e.get("turbulence_scale"), tseed)
    except FlightIDError as exc:
        raise FlightIDError(f"{where}: {exc}") from None
    if turb is None:  # "$seed" in calm air is what it always is: a grid may sweep turbulence = "none"
        if e.get("turbulence_seed", SEED_PLACEHOLDER) != SEED_PLACEHOLDER:
            raise FlightIDError(f"{where}: turbulence_seed given without turbulence")
        return {}
    return {"turbulence": turb.level or turb.sigma, "turbulence_scale": turb.scale, "turbulence_seed": turb.seed}


def _csv_columns(path: Path) -> list[str]:
    try:
        with open(path, encoding="utf-8", errors="replace") as fh:
            return [c.strip() for c in fh.readline().strip().split(",")]
    except OSError as exc:
        raise FlightIDError(f"cannot read {path}: {exc.strerror}") from None


def file_format(path: Path, fmt: str | None, column_map: Path | None, where: str) -> str:
    """How a record file is read: imported (an ATTAS ``.mat``; with ``column_map``, a CSV, ``.mat``
    or Parquet file through the map, its kind told by the importers) or "record" (a contract
    record: STEM.csv whose STEM.json sidecar exists and whose columns are contract channels),
    told apart by content unless ``format`` says."""
    from ..importers import FORMATS as IMPORTED
    from ..importers.sources import source_kind
    from ..records import CHANNELS, record_paths

    if fmt is not None:
        if fmt not in IMPORTED + ("record",):
            raise FlightIDError(f"{where}: unknown format '{fmt}' (known: {', '.join(IMPORTED + ('record',))})")
        return fmt
    if column_map is not None:
        kind = source_kind(path)
        if kind is None:
            raise FlightIDError(f"{where}: cannot tell the kind of {path.name}; give format = "
                                f"{' | '.join(repr(f) for f in IMPORTED)}")
        return kind
    if path.suffix.lower() == ".mat":
        return "attas"
    csv_path, json_path = record_paths(path)
    if not json_path.exists():
        raise FlightIDError(f"{where}: {csv_path.name} has no sidecar {json_path.name}, so it is no contract "
                            "record; to import a raw file give column_map = \"MAP.json\"")
    bad = [c for c in _csv_columns(csv_path) if c not in CHANNELS]
    if bad:
        raise FlightIDError(f"{where}: {csv_path.name} has a sidecar but column '{bad[0]}' is no contract channel; "
                            "to import it as a raw file give column_map = \"MAP.json\"")
    return "record"


def _file_source(e: dict, base: Path, where: str) -> dict:
    from ..records import record_paths

    if not isinstance(e["path"], str) or not e["path"].strip():
        raise FlightIDError(f"{where}: path must be a file name")
    path = _resolve(base, e["path"])
    if not path.suffix and record_paths(path)[0].exists():
        path = record_paths(path)[0]  # a record's stem
    if not path.exists():
        raise FlightIDError(f"{where}: record file not found: {path}")
    column_map = e.get("column_map")
    if column_map is not None:
        column_map = _resolve(base, column_map)
        if not column_map.exists():
            raise FlightIDError(f"{where}: column map not found: {column_map}")
    fmt = file_format(path, e.get("format"), column_map, where)
    if fmt == "attas" and column_map is not None:
        raise FlightIDError(f"{where}: column_map is for files read through a map; the ATTAS format has its "
                            "own columns")
    if fmt not in ("attas", "record") and column_map is None:
        raise FlightIDError(f"{where}: a {fmt} import needs column_map = \"MAP.json\" naming columns and units")
    if fmt == "record":
        path = record_paths(path)[0]
    return {"path": str(path.resolve()), "format": fmt, "column_map": None if column_map is None else str(column_map)}


def _sensors(spec, base: Path, where: str) -> str | None:
    if spec is None:
        return None
    from .. import sensors

    if not isinstance(spec, str):
        raise FlightIDError(f"{where}: sensors must be a preset name or a JSON file")
    if spec.lower() not in sensors.PRESETS:
        p = _resolve(base, spec)
        if not p.exists():
            raise FlightIDError(f"{where}: sensors '{spec}' is neither a preset "
                                f"({', '.join(sorted(sensors.PRESETS))}) nor an existing JSON file")
        spec = str(p)
    try:
        sensors.load_spec(spec)
    except FlightIDError as exc:
        raise FlightIDError(f"{where}: {exc}") from None
    return spec


def _windows(e: dict, where: str) -> list:
    if "window" in e and "windows" in e:
        raise FlightIDError(f"{where}: give one of window = [t0, t1] or windows = [[t0, t1], ...]")
    if "windows" in e:
        if not isinstance(e["windows"], list) or not e["windows"]:
            raise FlightIDError(f"{where}: windows must be a list of [t0, t1] pairs in seconds")
        return [_window(w, where) for w in e["windows"]]
    if "window" in e:
        return [_window(e["window"], where)]
    return []


def _record(e: dict, base: Path, where: str) -> RecordSpec:
    """One record entry (defaults already merged in)."""
    if "path" in e and ("case" in e or "model" in e):
        raise FlightIDError(f"{where}: give either model/case (a simulated record) or path (a record from a file)")
    if "path" in e and any(k in e for k in TURBULENCE_KEYS):
        raise FlightIDError(f"{where}: turbulence is for simulated records (model/case), not a record from a file")
    seed = e.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int):
        raise FlightIDError(f"{where}: seed must be an integer, got {seed!r}")
    estimate = e.get("estimate", True)
    if not isinstance(estimate, bool):
        raise FlightIDError(f"{where}: estimate must be true or false")
    name, flight = e.get("name"), e.get("flight")
    if name is not None and (not isinstance(name, str) or not name.strip() or "/" in name):
        raise FlightIDError(f"{where}: name must be a plain string (used as the file name)")
    if flight is not None and (not isinstance(flight, str) or not flight.strip() or "/" in flight):
        raise FlightIDError(f"{where}: flight must be a plain string (the flight the record belongs to)")
    if "path" in e:
        source = _file_source(e, base, where)
        name = name or Path(source["path"]).stem
    else:
        source = _simulation(e, where)
        source.update(_turbulence(e, source, seed, where))
        name = name or source["case"]
    return RecordSpec(name, source, _windows(e, where), _sensors(e.get("sensors"), base, where), seed, estimate,
                      flight)


def _with_defaults(entry: dict, defaults: dict) -> dict:
    """The entry over the [defaults] of its kind (a record from a file takes no simulation defaults)."""
    from_file = "path" in entry
    skip = (*SIMULATION_DEFAULTS, *TURBULENCE_KEYS) if from_file else FILE_KEYS
    return {**{k: v for k, v in defaults.items() if k not in skip}, **entry}


# ---- reductions -------------------------------------------------------------------------------
#: Grid axes in expansion order (the seed varies fastest).
AXIS_ORDER = ("model", "case", "speed_kts", "altitude_ft", "noise_pct", *TURBULENCE_KEYS, "sensors", "rate_hz",
              "duration", "nonlinear", "path", "format", "column_map", "window", "name", "group", "seed")
GLOB_CHARS = "*?["
TOGETHER_HINT = ("[[records]] are reduced together; for one reduction per file, window or seed write "
                 "[[runs]] (path, window = [[t0, t1], ...], seed = {start, stop}, group) instead")


def _records_reduction(entries, defaults: dict, base: Path) -> Reduction:
    if not isinstance(entries, list) or not entries:
        raise FlightIDError("[[records]] must be an array of tables, each one record")
    records = []
    for i, e in enumerate(entries):
        where = f"[[records]] #{i + 1}"
        if isinstance(e, dict) and ("group" in e or isinstance(e.get("seed"), (dict, list))
                                    or any(c in str(e.get("path", "")) for c in GLOB_CHARS)):
            raise FlightIDError(f"{where}: {TOGETHER_HINT}")
        known_keys(e, RECORD_KEYS, where)
        records.append(_record(_with_defaults(e, defaults), base, where))
    names = [n for r in records for n in r.names()]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise FlightIDError(f"record name '{dup[0]}' used twice; give each [[records]] its own name")
    if not any(r.estimate for r in records):
        raise FlightIDError("every record has estimate = false: nothing to estimate from")
    return Reduction(records)


def _axis(key: str, value, base: Path, where: str) -> list:
    """The values of one grid key: a list is an axis, a scalar a one-value axis; a seed range,
    a glob and a list of windows are axes too."""
    if key == "seed":
        return seeds(value, where)
    if key == "path":
        paths = value if isinstance(value, list) else [value]
        out = []
        for p in paths:
            if isinstance(p, str) and any(c in p for c in GLOB_CHARS):
                found = [f for f in sorted(glob.glob(str(_resolve(base, p)))) if not f.endswith(".json")]
                if not found:
                    raise FlightIDError(f"{where}: no record matches '{p}'")
                out += found
            else:
                out.append(p)
        return out
    if key == "window":
        nested = isinstance(value, list) and value and all(isinstance(w, list) for w in value)
        return [_window(w, where) for w in (value if nested else [value])]
    vals = value if isinstance(value, list) else [value]
    if not vals:
        raise FlightIDError(f"{where}: '{key}' has an empty list")
    return vals


def _points(entry, defaults: dict, base: Path, where: str) -> list[Reduction]:
    """The separate reductions of a [grid] or [[runs]] entry: one per point of its axes."""
    known_keys(entry, POINT_KEYS, where)
    merged = _with_defaults(entry, defaults)
    keys = [k for k in AXIS_ORDER if k in merged]
    axes = [_axis(k, merged[k], base, where) for k in keys]
    out = []
    for combo in itertools.product(*axes):
        point = dict(zip(keys, combo))
        group = point.pop("group", None)
        if group is not None and not isinstance(group, str):
            raise FlightIDError(f"{where}: group must be a string")
        window = point.pop("window", None)
        rec = _record(point, base, where)
        rec.windows = [window] if window is not None else []
        out.append(Reduction([rec], group))
    return out


def check_unique(reductions: list[Reduction]) -> None:
    """The same reduction twice would be computed twice and counted twice in a summary."""
    seen = {}
    for i, r in enumerate(reductions):
        key = json.dumps(r.to_dict(), sort_keys=True)
        if key in seen:
            raise FlightIDError(f"run {r.label()} appears twice (reductions {seen[key] + 1} and {i + 1})")
        seen[key] = i


def _reductions(data: dict, base: Path) -> list[Reduction]:
    defaults = data.get("defaults", {})
    known_keys(defaults, DEFAULT_KEYS, "[defaults]")
    has_points = "grid" in data or "runs" in data
    if "records" in data and has_points:
        raise FlightIDError("give [[records]] (one reduction of those records together) or [grid]/[[runs]] "
                            "(one reduction per point), not both")
    if "records" in data:
        return [_records_reduction(data["records"], defaults, base)]
    out = []
    if "grid" in data:
        out += _points(data["grid"], defaults, base, "[grid]")
    entries = data.get("runs", [])
    if not isinstance(entries, list):
        raise FlightIDError("'runs' must be an array of tables ([[runs]])")
    for i, e in enumerate(entries):
        out += _points(e, defaults, base, f"[[runs]] #{i + 1}")
    if not out:
        raise FlightIDError("no records: give [[records]] (reduced together) or [grid]/[[runs]] (separate reductions)")
    check_unique(out)
    return out


# ---- methods, reconstruction, reference ---------------------------------------------------------
def read_method(e, base: Path = Path("."), where: str = "") -> MethodSpec:
    """One method, checked: ``"ls"``, or a table of method, label and the estimator's options
    inline (a run file's [[methods]] entry, or what ``flightid estimate`` was given)."""
    from ..estimators import REGISTRY, estimator_class

    prefix = f"{where}: " if where else ""
    if isinstance(e, str):
        e = {"method": e}
    if not isinstance(e, dict) or "method" not in e:
        raise FlightIDError(f"{prefix}needs method = " + "|".join(f'"{m}"' for m in REGISTRY))
    if "options" in e:
        raise FlightIDError(f"{prefix}write the options inline in [[methods]] (e.g. seed = \"$seed\"), "
                            "not in options = {...}")
    method = e["method"]
    try:
        cls = estimator_class(method)
        options = normalise(cls, {k: v for k, v in e.items() if k not in ("method", "label")})
        start = options.get("start")
        if method in ("oem", "fem") and isinstance(start, str) and start.endswith(".json"):
            p = _resolve(base, start)
            if not p.exists():
                raise FlightIDError(f"start-value file not found: {p}")
            options["start"] = str(p)
        if isinstance(options.get("model"), str):  # a model file, relative to the run file
            options["model"] = str(_resolve(base, options["model"]))
        construct(cls, MethodSpec(method, "", options).options_for(0), method, check=True)  # the one check
    except FlightIDError as exc:
        raise FlightIDError(f"{prefix}{exc}") from None
    label = e.get("label")
    if label is None:
        label = method
    if not isinstance(label, str) or not label.strip() or "/" in label:
        raise FlightIDError(f"{prefix}label must be a plain string (used as the file name)")
    return MethodSpec(method, label, options)


def parse_methods(entries, base: Path = Path(".")) -> list[MethodSpec]:
    """The checked [[methods]]."""
    if not entries:
        raise FlightIDError("no [[methods]]: give at least one, e.g. [[methods]] method = \"ls\" "
                            "(or methods = [\"ls\"])")
    out = []
    for i, e in enumerate(entries if isinstance(entries, list) else [entries]):
        out.append(e if isinstance(e, MethodSpec) else read_method(e, base, f"[[methods]] #{i + 1}"))
    labels = [m.label for m in out]
    dup = sorted({n for n in labels if labels.count(n) > 1})
    if dup:
        raise FlightIDError(f"method label '{dup[0]}' used twice; set label = \"...\" to tell them apart")
    return out


def read_reconstruction(options: dict, where: str = "reconstruction") -> dict:
    """FlightPathReconstruction options, checked (a run file's [reconstruction] without
    ``enabled``, or what ``flightid reconstruct`` was given)."""
    from ..reconstruction import FlightPathReconstruction

    options = normalise(FlightPathReconstruction, options)
    try:
        construct(FlightPathReconstruction, options, "reconstruction", check=True)
    except FlightIDError as exc:
        raise FlightIDError(f"{where}: {exc}") from None
    return options


def _reconstruction(r) -> dict | None:
    """[reconstruction]: enabled (default true) plus FlightPathReconstruction options."""
    if r is None:
        return None
    where = "[reconstruction]"
    if not isinstance(r, dict):
        raise FlightIDError(f"{where}: expected a table")
    enabled = r.get("enabled", True)
    if not isinstance(enabled, bool):
        raise FlightIDError(f"{where}: enabled must be true or false")
    options = read_reconstruction({k: v for k, v in r.items() if k != "enabled"}, where)
    return options if enabled else None


def _reference(r, base: Path) -> dict | None:
    """[reference]: file = "EST.json", builtin = "attas-160" or values = {...}; optional label."""
    if r is None:
        return None
    where = "[reference]"
    if isinstance(r, str):
        r = {"file": r}
    known_keys(r, REFERENCE_KEYS, where)
    given = [k for k in ("file", "builtin", "values") if k in r]
    if len(given) != 1:
        raise FlightIDError(f"{where}: give exactly one of file, builtin or values")
    label = r.get("label")
    if "file" in r:
        from ..report import load_reference

        p = _resolve(base, r["file"])
        values, lab = load_reference(p)
        return {"values": values, "label": label or lab, "source": str(p)}
    if "builtin" in r:
        from ..aircraft import ATTAS_REFERENCE_DERIVATIVES

        key = str(r["builtin"]).lower().replace(" ", "")
        table = {f"attas-{int(k)}": v for k, v in ATTAS_REFERENCE_DERIVATIVES.items()}
        if key not in table:
            raise FlightIDError(f"{where}: unknown builtin reference '{r['builtin']}' (known: {', '.join(table)})")
        return {"values": dict(table[key]), "label": label or f"ATTAS {key.split('-')[1]} kn (paper Ref. 9)",
                "source": f"builtin {key}"}
    from ..records import LATERAL_PARAMETERS

    vals = r["values"]
    if not isinstance(vals, dict) or not all(isinstance(v, (int, float)) and not isinstance(v, bool)
                                             for v in vals.values()):
        raise FlightIDError(f"{where}: values must be a table of parameter = number")
    bad = [k for k in vals if k not in LATERAL_PARAMETERS]
    if bad:
        raise FlightIDError(f"{where}: unknown parameter '{bad[0]}' (known: {', '.join(LATERAL_PARAMETERS)})")
    return {"values": {k: float(v) for k, v in vals.items()}, "label": label or "reference", "source": "inline"}


def _validation(v, reductions: list) -> dict | None:
    """[validation]: ``records``, names of records of the one reduction (after its windows:
    NAME_1, NAME_2), held back from the estimation; ``biases``: the output biases refit."""
    if v is None:
        return None
    where = "[validation]"
    known_keys(v, VALIDATION_KEYS, where)
    from ..validation import BIAS_CHOICES

    names = _held_records(v, reductions, where)
    biases = v.get("biases", "default")
    if biases not in BIAS_CHOICES:
        raise FlightIDError(f"{where}: biases must be one of {', '.join(BIAS_CHOICES)}, got {biases!r}")
    return {"records": list(names), "biases": biases}


def _held_records(v: dict, reductions: list, where: str) -> list:
    """The ``records`` of a section that holds records back from the estimation: names of
    records of the one reduction, leaving at least one to estimate from."""
    names = v.get("records")
    if not isinstance(names, list) or not names or not all(isinstance(n, str) for n in names):
        raise FlightIDError(f"{where}: records must be a list of record names")
    if len(reductions) != 1:
        raise FlightIDError(f"{where}: names records of one data reduction ([[records]]), not of a [grid] or [[runs]]")
    known = reductions[0].record_names()
    bad = [n for n in names if n not in known]
    if bad:
        raise FlightIDError(f"{where}: no record named '{bad[0]}' (records: {', '.join(known)})")
    held = set(names)
    if not any(r.estimate and n not in held for r in reductions[0].records for n in r.names()):
        raise FlightIDError(f"{where}: every record to estimate from is held back")
    return list(names)


def _proof_of_match(v, reductions: list) -> dict | None:
    """[proof_of_match]: ``records`` held back from the estimation (as [validation]'s); each
    method's estimate is exported as a JSBSim model (the derivatives it does not determine from
    ``base``, default "ATTAS") and flown on them (flightid.proof_of_match); ``segments``:
    seconds per re-trimmed segment (default: one flight)."""
    if v is None:
        return None
    where = "[proof_of_match]"
    known_keys(v, PROOF_KEYS, where)
    names = _held_records(v, reductions, where)
    segments = v.get("segments")
    if segments is not None and (isinstance(segments, bool) or not isinstance(segments, (int, float))
                                 or not segments > 0):
        raise FlightIDError(f"{where}: segments must be a positive number of seconds, got {segments!r}")
    base = v.get("base", "ATTAS")
    if not isinstance(base, str) or not base:
        raise FlightIDError(f"{where}: base must be a model name (\"ATTAS\") or a model folder")
    return {"records": names, "segments": None if segments is None else float(segments), "base": base}


def _repeatability(v, reductions: list, validation: dict | None) -> dict | None:
    """[repeatability]: ``records``, names of records of the one reduction (after its windows)
    or ``"all"`` (every record estimated from), of at least two flights (a record's flight: its
    file, or ``flight = "..."``, :meth:`Reduction.flights`). Each method estimates
    each flight from its records together, and each record alone where another flight holds a
    record of the same kind of manoeuvre."""
    if v is None:
        return None
    where = "[repeatability]"
    known_keys(v, REPEATABILITY_KEYS, where)
    names = v.get("records")
    if not (names == "all" or (isinstance(names, list) and all(isinstance(n, str) for n in names))):
        raise FlightIDError(f"{where}: records must be \"all\" or a list of record names")
    if len(reductions) != 1:
        raise FlightIDError(f"{where}: names records of one data reduction ([[records]]), not of a [grid] or [[runs]]")
    red = reductions[0]
    if names == "all":
        held = set((validation or {}).get("records", ()))
        names = [n for r in red.records if r.estimate for n in r.names() if n not in held]
    known, skipped = red.record_names(), [n for r in red.records if not r.estimate for n in r.names()]
    bad = [n for n in names if n not in known]
    if bad:
        raise FlightIDError(f"{where}: no record named '{bad[0]}' (records: {', '.join(known)})")
    if any(n in skipped for n in names):
        raise FlightIDError(f"{where}: record '{next(n for n in names if n in skipped)}' has estimate = false "
                            "(the reconstruction's only)")
    flights = list(red.flights(names))
    if len(flights) < 2:
        raise FlightIDError(f"{where}: needs records of at least two flights to compare, got {len(flights)} "
                            f"({', '.join(flights) or 'none'}; a record's flight is its file, or flight = \"...\")")
    return {"records": list(dict.fromkeys(names))}


def takes_model(method: str) -> bool:
    """Whether estimator ``method`` takes a model file (its ``model`` option)."""
    from ..estimators import estimator_class

    return "model" in estimator_class(method)._param_names()


def _structure(s, methods: list[MethodSpec]) -> dict | None:
    """[structure]: ``method`` ("stepwise", default, or "mof"), ``use`` (default true: the
    methods that take a model file estimate the chosen structure) and the selection method's
    constructor options (:mod:`.options`, as ``flightid structure`` reads them). With ``use``,
    a method that names its own ``model`` is an error (two models)."""
    if s is None:
        return None
    from ..estimators.structure import selection_class

    where = "[structure]"
    if not isinstance(s, dict):
        raise FlightIDError(f"{where}: expected a table of settings")
    try:
        cls = selection_class(s.get("method", "stepwise"))
    except FlightIDError as exc:
        raise FlightIDError(f"{where}: {exc}") from None
    known_keys(s, STRUCTURE_KEYS + tuple(cls._param_names()), where)
    use = s.get("use", True)
    if not isinstance(use, bool):
        raise FlightIDError(f"{where}: use must be true or false")
    options = normalise(cls, {k: v for k, v in s.items() if k not in STRUCTURE_KEYS})
    try:
        construct(cls, options, where, check=True)
    except FlightIDError as exc:
        raise FlightIDError(f"{where}: {exc}") from None
    takers = [m for m in methods if takes_model(m.method)]
    both = [m.label for m in takers if use and m.options.get("model") is not None]
    if both:
        raise FlightIDError(f"{where}: method '{both[0]}' names its own model and [structure] use = true gives it "
                            "the chosen one: two models (drop its model, or set use = false)")
    if use and not takers:
        raise FlightIDError(f"{where}: use = true, but no method takes a model file (a model option); "
                            "set use = false to select the structure only")
    return {"method": cls.method, "options": options, "use": use}


# ---- the whole file ---------------------------------------------------------------------------
def _parse(data: dict, base: Path, source: str) -> Config:
    where = source
    try:
        known_keys(data, TOP_KEYS, where, OLD_KEYS)
        reductions = _reductions(data, base)
        methods = parse_methods(data.get("methods"), base)
        recon = _reconstruction(data.get("reconstruction"))
        reference = _reference(data.get("reference"), base)
        validation = _validation(data.get("validation"), reductions)
        repeatability = _repeatability(data.get("repeatability"), reductions, validation)
        proof = _proof_of_match(data.get("proof_of_match"), reductions)
        structure = _structure(data.get("structure"), methods)
    except FlightIDError as exc:
        msg = str(exc)
        raise FlightIDError(msg if msg.startswith(where) else f"{where}: {msg}") from None
    truth = data.get("truth", True)
    if not isinstance(truth, bool):
        raise FlightIDError(f"{where}: truth must be true or false")
    out = data.get("output")
    if out is not None and (not isinstance(out, str) or not out.strip()):
        raise FlightIDError(f"{where}: output must be a folder name")
    title = data.get("title")
    if title is not None and not isinstance(title, str):
        raise FlightIDError(f"{where}: title must be a string")
    desc = data.get("description", [])
    desc = [desc] if isinstance(desc, str) else [str(d) for d in desc]
    return Config(reductions, methods, recon, reference, truth, None if out is None else Path(out), title, desc,
                  source, validation, repeatability, proof, structure)
