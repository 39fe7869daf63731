"""Import of any flight-test file (CSV, MATLAB ``.mat``, Parquet) through a column map with
unit declarations.

The map (a JSON file, ``flightid import FILE --map MAP.json``) says which column of the file
is which contract channel and in which unit it is recorded::

    {
      "columns": {
        "t": "TIME",                                   # a column already in SI
        "alpha": {"column": "AOA", "unit": "deg"},
        "da": {"columns": ["AIL_R", "AIL_L"], "weights": [0.5, -0.5], "unit": "deg"},
        "dr": {"column": "RUDDER", "unit": "deg", "scale": -1.0},   # sign flip to the contract
        "h": {"column": "ALT", "unit": "ft", "offset": 0.0},
        "thrust": {"columns": ["FN_L", "FN_R"], "unit": "lbf"}       # total thrust
      },
      "aircraft": "ATTAS" | {"name": ..., "mass": ..., "cbar": ..., ...},   # required
      "sensors": {"accel_position": [x, y, z], "flow_position": [x, y, z]},
      "engines": {"thrust_position": [x, y, z], "thrust_inclination": 0.0},  # m from the CG, rad
      "source": "free text",
      "delimiter": ",", "skip_rows": 0                 # CSV only
    }

In a ``.mat`` file a column is a variable (one vector per channel) or a struct's field,
``flight.alpha`` (a file holding one struct may name its fields alone, ``alpha``); in Parquet
it is a column. A channel value = (sum of weight * column) converted from ``unit`` to SI,
times ``scale``, plus ``offset`` (in SI). Units must fit the channel's dimension (no degrees
for an airspeed). ``sensors`` and ``engines`` go to the sidecar as they are
(CONVENTIONS.md); a record needs only the channels of the stages it is meant for (e.g. a
longitudinal one: t, V, alpha, q, ax, az, de, rho or qbar, thrust).
"""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from ..aircraft import AircraftConstants
from ..errors import FlightIDError
from ..kinematics import thrust_line
from ..records import CHANNELS, FlightRecord, read_json
from ..units import DEG, FT, G0, KT
from .sources import read_table

#: pound-force in newtons: the avoirdupois pound (0.45359237 kg, exact) under standard gravity
LBF = 0.45359237 * G0

#: unit name -> (dimension, factor to SI)
UNITS = {
    "s": ("time", 1.0), "ms": ("time", 1e-3), "min": ("time", 60.0),
    "rad": ("angle", 1.0), "deg": ("angle", DEG),
    "rad/s": ("rate", 1.0), "deg/s": ("rate", DEG),
    "rad/s^2": ("angacc", 1.0), "deg/s^2": ("angacc", DEG),
    "m/s": ("speed", 1.0), "kt": ("speed", KT), "kts": ("speed", KT), "knots": ("speed", KT),
    "km/h": ("speed", 1 / 3.6), "ft/s": ("speed", FT),
    "m/s^2": ("accel", 1.0), "g": ("accel", G0), "ft/s^2": ("accel", FT),
    "m": ("length", 1.0), "ft": ("length", FT), "km": ("length", 1000.0),
    "kg/m^3": ("density", 1.0), "slug/ft^3": ("density", 515.378818),
    "Pa": ("pressure", 1.0), "hPa": ("pressure", 100.0), "psf": ("pressure", 47.880259),
    "N": ("force", 1.0), "kN": ("force", 1000.0), "lbf": ("force", LBF),
    "-": ("none", 1.0),
}
#: the dimension of each contract unit
CONTRACT_DIMENSION = {"s": "time", "rad": "angle", "rad/s": "rate", "rad/s^2": "angacc", "m/s": "speed",
                      "m/s^2": "accel", "m": "length", "kg/m^3": "density", "Pa": "pressure", "N": "force",
                      "-": "none"}
_MAP_KEYS = {"columns", "aircraft", "sensors", "engines", "source", "delimiter", "skip_rows", "name"}
_CHANNEL_KEYS = {"column", "columns", "weights", "unit", "scale", "offset"}


def load_map(column_map: str | Path | dict) -> dict:
    """The column map, checked: from a JSON file or a dict."""
    if isinstance(column_map, dict):
        m, where = column_map, "column map"
    else:
        path = Path(column_map)
        if not path.exists():
            raise FlightIDError(f"column map not found: {path}")
        m = read_json(path, "column map")
        where = f"column map {path}"
    if not isinstance(m, dict) or not isinstance(m.get("columns"), dict):
        raise FlightIDError(f"{where}: expected an object with a 'columns' object (channel -> column)")
    unknown = set(m) - _MAP_KEYS
    if unknown:
        raise FlightIDError(f"{where}: unknown key(s) {', '.join(sorted(unknown))} (known: {', '.join(sorted(_MAP_KEYS))})")
    if "t" not in m["columns"]:
        raise FlightIDError(f"{where}: no column for time 't'")
    if "aircraft" not in m:
        raise FlightIDError(f"{where}: no 'aircraft' (a known name such as \"ATTAS\" or the constants)")
    result = dict(m)
    result["columns"] = {ch: _channel_spec(ch, spec, where) for ch, spec in m["columns"].items()}
    return result


def _channel_spec(ch: str, spec, where: str) -> dict:
    """One channel's entry of the map as {columns, weights, unit, factor, scale, offset}."""
    if ch not in CHANNELS:
        raise FlightIDError(f"{where}: '{ch}' is not a contract channel (known: {', '.join(CHANNELS)})")
    if isinstance(spec, str):
        spec = {"column": spec}
    if not isinstance(spec, dict) or set(spec) - _CHANNEL_KEYS:
        raise FlightIDError(f"{where}: channel '{ch}' must be a column name or an object with "
                            f"{', '.join(sorted(_CHANNEL_KEYS))}")
    if ("column" in spec) == ("columns" in spec):
        raise FlightIDError(f"{where}: channel '{ch}' needs exactly one of 'column' or 'columns'")
    cols = [spec["column"]] if "column" in spec else list(spec["columns"])
    weights = [1.0] if "column" in spec else [float(w) for w in spec.get("weights", [1.0] * len(cols))]
    if len(weights) != len(cols) or not cols:
        raise FlightIDError(f"{where}: channel '{ch}': one weight per column")
    target = CHANNELS[ch]
    unit = spec.get("unit", target)
    if unit not in UNITS:
        raise FlightIDError(f"{where}: channel '{ch}': unknown unit '{unit}' (known: {', '.join(UNITS)})")
    if UNITS[unit][0] != CONTRACT_DIMENSION[target]:
        raise FlightIDError(f"{where}: channel '{ch}' is in {target}; unit '{unit}' does not convert to it")
    return {"columns": [str(c) for c in cols], "weights": weights, "unit": unit, "factor": UNITS[unit][1],
            "scale": float(spec.get("scale", 1.0)), "offset": float(spec.get("offset", 0.0))}


def read_mapped(path: str | Path, column_map, kind: str = "csv") -> FlightRecord:
    """The file (``kind``: "csv", "mat" or "parquet") as one record in the contract, through
    the column map (not yet split at time jumps, not checked for a stage)."""
    path = Path(path)
    m = load_map(column_map)
    if not path.exists():
        raise FlightIDError(f"input file not found: {path}")
    table = read_table(path, [c for spec in m["columns"].values() for c in spec["columns"]], kind,
                       delimiter=m.get("delimiter", ","), skip_rows=int(m.get("skip_rows", 0)))
    data = {}
    for ch, spec in m["columns"].items():
        total = sum(w * table[col].to_numpy() for col, w in zip(spec["columns"], spec["weights"]))
        data[ch] = total * spec["factor"] * spec["scale"] + spec["offset"]
    ac = m["aircraft"]
    aircraft = AircraftConstants.from_dict({"name": ac} if isinstance(ac, str) else ac).to_dict()
    meta = {"aircraft": aircraft, "source": m.get("source", f"imported from {path.name}"),
            "import": {"file": str(path), "format": kind,
                       "map": {ch: {k: v for k, v in s.items() if k != "factor"} for ch, s in m["columns"].items()}}}
    for section in ("sensors", "engines"):
        if section in m:
            meta[section] = m[section]
    rec = FlightRecord(pd.DataFrame(data), meta, m.get("name", path.stem))
    for key in ("accel_position", "flow_position"):
        rec.sensor_position(key)  # checks the form
    if "engines" in m:
        thrust_line(rec)  # checks the form
    return rec
