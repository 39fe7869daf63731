"""Import of real flight data into the data contract: ATTAS ``.mat`` and ``.asc`` records, and any CSV,
MATLAB ``.mat`` (named vectors or a struct of them) or Parquet file through a column map
(:mod:`.column_map`, reading by :mod:`.sources`). A file that holds several manoeuvres joined
together (a jump in the time channel) becomes one record per manoeuvre. The input file is
only read."""

from __future__ import annotations

import copy
from pathlib import Path

import numpy as np

from ..errors import FlightIDError
from ..records import MIN_SAMPLES, FlightRecord, note_input
from .attas import read_attas
from .column_map import read_mapped
from .sources import SOURCES, source_kind

#: "attas": the ATTAS 45-channel .mat or .asc; the others are read through a column map.
FORMATS = ("attas",) + SOURCES


def split_at_time_jumps(record: FlightRecord) -> list[FlightRecord]:
    """One record per uniformly sampled stretch: a split wherever the time step is more than
    1.5 times (or less than half) the median step, or time does not increase."""
    t = record.t
    if len(t) < 2:
        raise FlightIDError(f"{record.name}: too few samples ({len(t)})")
    if not np.all(np.isfinite(t)):
        i = int(np.argmax(~np.isfinite(t)))
        raise FlightIDError(f"{record.name}: time channel is not a number at row {i + 1}")
    dt = np.diff(t)
    step = float(np.median(dt))
    if not step > 0:
        raise FlightIDError(f"{record.name}: time channel does not increase")
    cuts = np.where((dt > 1.5 * step) | (dt < 0.5 * step))[0] + 1
    bounds = [0, *cuts.tolist(), len(t)]
    parts = []
    for k, (a, b) in enumerate(zip(bounds[:-1], bounds[1:])):
        if b - a < MIN_SAMPLES:
            raise FlightIDError(
                f"{record.name}: the stretch t = {t[a]:g}-{t[b - 1]:g} s between time jumps has only {b - a} "
                f"sample(s); cut it out with --start/--end")
        meta = copy.deepcopy(record.meta)
        name = record.name if len(bounds) == 2 else f"{record.name}_{k + 1}"
        if len(bounds) > 2:
            meta.setdefault("import", {})["part"] = [k + 1, len(bounds) - 1]
            meta["source"] = f"{meta.get('source', '')}; part {k + 1} of {len(bounds) - 1} (t = {t[a]:g}-{t[b - 1]:g} s)"
        parts.append(FlightRecord(record.data.iloc[a:b].reset_index(drop=True), meta, name))
    return parts


def import_file(path, format: str | None = None, column_map=None, start: float | None = None,
                end: float | None = None) -> list[FlightRecord]:
    """Read a flight-data file into contract records, one per manoeuvre.

    ``format``: "attas" (a 45-channel ``.mat`` or ``.asc`` text file), or "csv", "mat", "parquet" read through
    ``column_map`` (a JSON file or dict); when None, by the file's content and extension, a
    ``.mat`` without a column map and an ``.asc`` file being ATTAS records. ``start``/``end`` (s, the file's
    time) cut a window first.
    """
    path = Path(path)
    note_input(path, f"the imported file {path}")
    if not path.exists():
        raise FlightIDError(f"input file not found: {path}")
    if format is None:
        format = "attas" if path.suffix.lower() == ".asc" else source_kind(path)
        if format is None:
            raise FlightIDError(f"{path.name}: cannot tell the format from the extension or content; give --format "
                                f"({', '.join(FORMATS)})")
        if format == "mat" and column_map is None:
            format = "attas"
    if format == "attas":
        if column_map is not None:
            raise FlightIDError(f"--map is for the formats {', '.join(SOURCES)}; the ATTAS format has its own "
                                "fixed columns")
        record = read_attas(path)
    elif format in SOURCES:
        if column_map is None:
            raise FlightIDError(f"{path.name}: a {format} import needs a column map (--map FILE.json) naming the "
                                "columns and their units")
        record = read_mapped(path, column_map, format)
    else:
        raise FlightIDError(f"unknown import format '{format}' (known: {', '.join(FORMATS)})")
    if start is not None or end is not None:
        t = record.t
        lo = -np.inf if start is None else start
        hi = np.inf if end is None else end
        keep = (t >= lo - 1e-9) & (t <= hi + 1e-9)
        if keep.sum() == 0:
            raise FlightIDError(f"{path.name}: no samples in the window {start}-{end} s (file: t = {t[0]:g}-{t[-1]:g} s)")
        record = FlightRecord(record.data.loc[keep].reset_index(drop=True), record.meta, record.name)
        record.meta.setdefault("import", {})["window"] = [start, end]
    parts = split_at_time_jumps(record)
    for rec in parts:
        rec.check()
    return parts
