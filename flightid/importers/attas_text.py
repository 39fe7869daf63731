"""The layout of the ATTAS 45-channel records, and the reading of their ``.asc`` text form.

The ``.mat`` files and the ``.asc`` text files (the quasi-steady stall ``fAttas_qst01.asc``)
hold the same 45 columns in the same order (:data:`ATTAS_COLUMNS`). A text file without a
header has the ``.mat`` units except HQNH in m and PSTAT in Pa (the source's README). A text
file with a header (a few lines of text, then a line of the 45 channel names and a line of
their units) is checked against the layout: every name must be the expected one (BETDOT is the
text files' name of BEDOT), every unit one of the expected dimension; the columns are then
brought to the ``.mat`` units. The header of ``fAttas_qst01_withHeader.asc`` says DEG where its
numbers are radians (all angles and rates but ALCG and BECG): :func:`read_attas_text` therefore
also returns that reading as an alternative, and the importer keeps the one the record's
kinematics accept (:mod:`flightid.records.kinematic_units`).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import FlightIDError
from ..units import DEG, FT

#: The 45 columns of an ATTAS record, in order (1-based numbering in the source's README).
ATTAS_COLUMNS = (
    "T", "AXCG", "AYCG", "AZCG", "AYCKP", "AZCKP", "PRGX", "QRGY", "RRGZ", "PHI", "THE", "PSI", "ALCG",
    "BECG", "VTASCG", "HQNH", "PDOT", "QDOT", "RDOT", "HRADIO", "VCAS", "DELV", "IHTRM", "N1T1L", "N1T2R",
    "DLC_L", "DLC_R", "DAIL_L", "DAIL_R", "DRUD", "MACH", "SAT", "PSTAT", "RHO", "PHLAT", "LALON", "FN_L",
    "FN_R", "FUELUS", "BEDOT", "FW", "ALDOT", "FLAP", "DSPL_L", "DSPL_R",
)
#: Each column's unit in the ``.mat`` files.
MAT_UNITS = (
    "s", "m/s^2", "m/s^2", "m/s^2", "m/s^2", "m/s^2", "deg/s", "deg/s", "deg/s", "deg", "deg", "deg", "deg",
    "deg", "m/s", "ft", "deg/s^2", "deg/s^2", "deg/s^2", "m", "m/s", "deg", "deg", "%", "%",
    "deg", "deg", "deg", "deg", "deg", "-", "K", "hPa", "kg/m^3", "deg", "deg", "N",
    "N", "kg", "deg/s", "-", "deg/s", "deg", "deg", "deg",
)
#: Other names a text header may give a column.
ALIASES = {"BETDOT": "BEDOT"}
#: A header's unit words (upper case, degree sign dropped) -> unit.
UNIT_WORDS = {"S": "s", "M/S**2": "m/s^2", "M/S2": "m/s^2", "DEG/S": "deg/s", "DEG": "deg", "M/S": "m/s",
              "M": "m", "FT": "ft", "DEG/S2": "deg/s^2", "DEG/S**2": "deg/s^2", "PROZENT": "%", "%": "%",
              "--": "-", "-": "-", "K": "K", "PA": "Pa", "HPA": "hPa", "KG/M3": "kg/m^3", "KG/M**3": "kg/m^3",
              "N": "N", "KG": "kg", "RAD": "rad", "RAD/S": "rad/s", "RAD/S2": "rad/s^2", "RAD/S**2": "rad/s^2"}
#: unit -> (dimension, factor to the dimension's base unit).
DIMENSION = {"s": ("time", 1.0), "m/s^2": ("acceleration", 1.0), "m/s": ("speed", 1.0),
             "m": ("length", 1.0), "ft": ("length", FT), "deg": ("angle", DEG), "rad": ("angle", 1.0),
             "deg/s": ("rate", DEG), "rad/s": ("rate", 1.0), "deg/s^2": ("angular acceleration", DEG),
             "rad/s^2": ("angular acceleration", 1.0), "%": ("percent", 1.0), "-": ("number", 1.0),
             "K": ("temperature", 1.0), "Pa": ("pressure", 1.0), "hPa": ("pressure", 100.0),
             "kg/m^3": ("density", 1.0), "N": ("force", 1.0), "kg": ("mass", 1.0)}
#: The units of a text file without a header (the source's README).
PLAIN_TEXT_UNITS = tuple("m" if c == "HQNH" else "Pa" if c == "PSTAT" else u for c, u in zip(ATTAS_COLUMNS, MAT_UNITS))
#: The columns a header saying degrees may hold in radians (see the module docstring).
RADIAN_EXPORT = tuple(c for c, u in zip(ATTAS_COLUMNS, MAT_UNITS)
                      if u.startswith("deg") and c not in ("ALCG", "BECG"))


def is_attas_text(path: Path) -> bool:
    """An ``.asc`` file, or one not named ``.mat`` whose first bytes are printable text."""
    if path.suffix.lower() in (".asc", ".mat"):
        return path.suffix.lower() == ".asc"
    try:
        with open(path, "rb") as fh:
            head = fh.read(256)
    except OSError as exc:
        raise FlightIDError(f"cannot read {path}: {exc.strerror}") from None
    return bool(head) and all(b in b"\t\n\r" or 32 <= b < 127 or b >= 160 for b in head)


def read_attas_text(path: Path) -> list[tuple[np.ndarray, str]]:
    """The file's (samples, 45) array in the ``.mat`` units with a note saying how it got
    there; for a header saying degrees, a second reading with :data:`RADIAN_EXPORT` in radians."""
    try:
        lines = path.read_text(encoding="latin-1").splitlines()
    except OSError as exc:
        raise FlightIDError(f"cannot read {path}: {exc.strerror}") from None
    first = next((i for i, line in enumerate(lines) if _numeric(line)), None)
    if first is None:
        raise FlightIDError(f"{path.name}: no line of numbers (an ATTAS .asc file holds 45 numeric columns)")
    matrix = _matrix(path, lines, first)
    if first == 0:
        return [(_to_mat_units(matrix, PLAIN_TEXT_UNITS), "text without header: HQNH m, PSTAT Pa")]
    units = _header_units(path, lines[:first])
    readings = [(_to_mat_units(matrix, units), "text header's units")]
    if any(units[ATTAS_COLUMNS.index(c)].startswith("deg") for c in RADIAN_EXPORT):
        rad = tuple(u.replace("deg", "rad") if c in RADIAN_EXPORT else u for c, u in zip(ATTAS_COLUMNS, units))
        readings.append((_to_mat_units(matrix, rad), "text header's units, but its angles and rates other than "
                         "ALCG, BECG in radians (the header says degrees; the kinematics say radians)"))
    return readings


def _numeric(line: str) -> bool:
    words = line.split()
    try:
        [float(w) for w in words]
    except ValueError:
        return False
    return bool(words)


def _matrix(path: Path, lines: list[str], first: int) -> np.ndarray:
    rows = [line.split() for line in lines[first:] if line.strip()]
    bad = next((i for i, r in enumerate(rows) if len(r) != len(ATTAS_COLUMNS)), None)
    if bad is not None:
        raise FlightIDError(f"{path.name}: a data line has {len(rows[bad])} columns, expected {len(ATTAS_COLUMNS)} "
                            f"(the ATTAS 45-channel layout)")
    try:
        return np.array(rows, dtype=float)
    except ValueError as exc:
        raise FlightIDError(f"{path.name}: a value is not a number ({exc})") from None


def _header_units(path: Path, header: list[str]) -> tuple:
    """The units the header's name and unit lines state, after checking the names."""
    rows = [line.split() for line in header if line.split()]
    names_at = next((i for i, r in enumerate(rows) if r and r[0].upper() == "T" and len(r) == len(ATTAS_COLUMNS)), None)
    if names_at is None or names_at + 1 >= len(rows):
        raise FlightIDError(f"{path.name}: the header has no line of the {len(ATTAS_COLUMNS)} channel names "
                            "(T AXCG AYCG ...) followed by their units")
    names, words = rows[names_at], rows[names_at + 1]
    units = []
    for k, (name, word, want, expected) in enumerate(zip(names, words, ATTAS_COLUMNS, MAT_UNITS)):
        if ALIASES.get(name.upper(), name.upper()) != want:
            raise FlightIDError(f"{path.name}: header column {k + 1} is '{name}', expected '{want}' "
                                "(the ATTAS 45-channel layout)")
        unit = UNIT_WORDS.get(word.upper().replace("°", "").replace("\xb0", ""))
        if unit is None or DIMENSION[unit][0] != DIMENSION[expected][0]:
            raise FlightIDError(f"{path.name}: header column {k + 1} ({name}) has the unit '{word}', expected "
                                f"a {DIMENSION[expected][0]} (like {expected})")
        units.append(unit)
    if len(words) != len(ATTAS_COLUMNS):
        raise FlightIDError(f"{path.name}: the header's unit line has {len(words)} entries, expected "
                            f"{len(ATTAS_COLUMNS)}")
    return tuple(units)


def _to_mat_units(matrix: np.ndarray, units) -> np.ndarray:
    factors = [DIMENSION[u][1] / DIMENSION[m][1] for u, m in zip(units, MAT_UNITS)]
    return matrix * np.asarray(factors)
