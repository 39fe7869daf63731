"""``flightid export --format jsbsim``: estimates written back as a JSBSim aircraft that stock
JSBSim loads and flightid's JSBSim driver flies.

Layout of the output folder DIR (JSBSim's root: ``FGFDMExec(DIR).load_model(NAME)``)::

    DIR/aircraft/NAME/NAME.xml          the aircraft
    DIR/aircraft/NAME/Engines/*.xml     its engines (the ATTAS M45H turbofans, by name)
    DIR/flightid_model.json             what made it: flightid version, per condition the
                                        estimates (method, records, flight condition), every
                                        derivative with its std and source, the schedule

Mass, inertia, geometry and moment reference are the records' aircraft; the two engines sit
at the records' thrust point (``engines.thrust_position``, else the ATTAS's), the ATTAS
engines' lateral spacing apart. The surfaces follow the commands ``fcs/*-cmd-rad`` (radians
about trim) with no actuator dynamics, within the base model's deflection limits: a record's
da, dr, de are surface positions already, so a model flown on them sees what the aircraft saw.
An estimate with the stabiliser's CL_ih, Cm_ih (ih an input of the stall model) adds CL_ih ih
and Cm_ih ih to CL and Cm, ih read from :data:`STABILISER_PROPERTY` (0 as loaded).
The derivatives are constants at one condition, else tables against the schedule with a
breakpoint at each estimate's condition, held constant outside (JSBSim's table lookup).
"""

from __future__ import annotations

import math
import os
import re
import time
from dataclasses import dataclass
from pathlib import Path

from ..aircraft import ATTAS_GEOMETRY
from ..errors import FlightIDError
from ..records import LONGITUDINAL_MODELS, Estimate, FlightRecord, atomic_write, check_writable, to_json
from ..records.channels import STABILISER_DERIVATIVES
from ..simulation.jsbsim_model import (MODEL, STABILISER_PROPERTY, aircraft_root, engines as attas_engines,
                                       surface_limits)
from ..version import __version__
from .database import Database, collect
from .jsbsim_xml import AircraftXML, EAS_SCHEDULE, aircraft_xml

#: What the metadata and the file header say of the stabiliser where the model has CL_ih, Cm_ih.
STABILISER_NOTE = (f"{STABILISER_PROPERTY}: the stabiliser angle ih (rad, trailing edge down positive as de; "
                   "the record's whole value, not about its trim), which CL_ih ih and Cm_ih ih read; 0 as "
                   "loaded: set it before the trim (the proof of match's playback sets it from the record's ih)")

#: Deflection limits (deg) of a model with no base: wide, the record's surfaces are positions.
OPEN_LIMITS = (-30.0, 30.0)
#: JSBSim's interface of the exported model: contract surface -> its command (rad about trim).
CONTROLS = {"da": "fcs/aileron-cmd-rad", "dr": "fcs/rudder-cmd-rad", "de": "fcs/elevator-cmd-rad"}
FORMATS = ("jsbsim",)
_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]*$")


@dataclass
class ExportedModel:
    """An exported model: ``root`` (JSBSim's root folder DIR), ``name``, ``xml`` (the
    aircraft file), ``metadata`` (the contents of flightid_model.json), ``database``."""

    root: Path
    name: str
    xml: Path
    metadata: dict
    database: Database
    timing_s: float


def export(estimates, out_dir, base: str | None = None, name: str | None = None, force: bool = False,
           records=None, format: str = "jsbsim") -> ExportedModel:
    """Write ``estimates`` (Estimate objects or EST.json paths) as a JSBSim aircraft into
    ``out_dir`` (see the module's layout). ``base``: the model a derivative no estimate
    determines is taken from ("ATTAS" or a model folder flightid wrote; None: such a
    derivative is a one-line error naming it). ``records``: records (or their paths) to use in
    place of those the estimates' ``record_path`` name, matched by name (records of one name
    in the estimates' order). Existing files are replaced only with
    ``force``."""
    started = time.perf_counter()
    if format not in FORMATS:
        raise FlightIDError(f"unknown export format '{format}' (known: {', '.join(FORMATS)})")
    pairs = _estimates(estimates)
    given: dict = {}
    for r in [] if records is None else _records(records):
        given.setdefault(r.name, []).append(r)
    if name is not None:
        _check_name(name)
    root = Path(out_dir)
    check_writable([root / "flightid_model.json"], force)  # before the work; the model's files below
    db = collect(pairs, given, base)
    name = name or default_name(db, pairs)
    _check_name(name)
    _check_one_model(root, name)
    engine_files = _engine_files()
    metadata = model_metadata(db, name, list(engine_files))
    texts = [aircraft_xml(aircraft_spec(db, name, metadata))] + list(engine_files.values()) + [to_json(metadata)]
    files = dict(zip(_paths(root, name, list(engine_files)), texts))
    check_writable(list(files), force)
    atomic_write(files, force=force)
    return ExportedModel(root, name, root / "aircraft" / name / f"{name}.xml", metadata, db,
                         time.perf_counter() - started)


def _estimates(estimates) -> list[tuple[Estimate, str]]:
    items = list(estimates) if isinstance(estimates, (list, tuple)) else [estimates]
    if not items:
        raise FlightIDError("no estimates given to export")
    out = []
    for k, item in enumerate(items):
        if isinstance(item, Estimate):
            out.append((item, f"{item.method} estimate #{k + 1}"))
        elif isinstance(item, (str, os.PathLike)):
            out.append((Estimate.read(item), os.fspath(item)))
        else:
            raise FlightIDError(f"export takes Estimate objects or EST.json paths, got {type(item).__name__}")
    return out


def _records(records) -> list[FlightRecord]:
    items = list(records) if isinstance(records, (list, tuple)) else [records]
    return [r if isinstance(r, FlightRecord) else FlightRecord.read(r) for r in items]


def _check_name(name: str) -> None:
    if not _NAME.match(name):
        raise FlightIDError(f"model name '{name}' must be letters, digits, '_', '-', '.' (it names files)")


def _check_one_model(root: Path, name: str) -> None:
    """One aircraft per output folder (its readers take the folder's one aircraft): another
    one already there is refused, --force or not."""
    folder = root / "aircraft"
    others = sorted(d.name for d in folder.iterdir() if d.is_dir() and d.name != name) if folder.is_dir() else []
    if others:
        raise FlightIDError(f"{folder} already holds the aircraft {', '.join(others)}: one model per output folder "
                            "(choose another -o, or the same --name to replace it)")


def _paths(root: Path, name: str, engine_names: list) -> list[Path]:
    folder = root / "aircraft" / name
    return [folder / f"{name}.xml"] + [folder / "Engines" / n for n in engine_names] + [root / "flightid_model.json"]


def _engine_files() -> dict:
    """The ATTAS engine model's files (the turbofan and the direct thruster), by file name."""
    folder = aircraft_root() / MODEL / "Engines"
    return {p.name: p.read_text() for p in sorted(folder.glob("*.xml"))}


def default_name(db: Database, pairs) -> str:
    methods = sorted({est.method for est, _ in pairs})
    stem = re.sub(r"[^A-Za-z0-9_.-]", "_", db.aircraft.name) or "aircraft"
    return f"{stem}_{methods[0] if len(methods) == 1 else 'identified'}"


def _surfaces(base: str | None) -> dict:
    """Deflection limits (deg) of each surface: the base model's, else OPEN_LIMITS; no lag."""
    limits = {}
    if base is not None:
        model = None if str(base).upper() == MODEL else base
        limits = {ch: tuple(math.degrees(v) for v in lim) for ch, lim in surface_limits(model).items()}
    return {surface: dict(zip(("min", "max"), limits.get(ch, OPEN_LIMITS)))
            for surface, ch in (("elevator", "de"), ("aileron", "da"), ("rudder", "dr"))}


def _engine_positions(db: Database) -> tuple[list, float]:
    """The two engines (body axes, m from the CG) about the records' thrust point, the ATTAS's
    lateral spacing apart, and their inclination (deg)."""
    eng = db.engines or attas_engines()
    x, y, z = (float(v) for v in eng.get("thrust_position", attas_engines()["thrust_position"]))
    half = abs(ATTAS_GEOMETRY["engine_position"][1])
    return [(x, y + half, z), (x, y - half, z)], math.degrees(float(eng.get("thrust_inclination", 0.0)))


def aircraft_spec(db: Database, name: str, metadata: dict) -> AircraftXML:
    """The aircraft file's content from the database."""
    lateral = [n for n in db.parameters if n[:2] in ("Cy", "Cl", "Cn")]
    longitudinal = [n for n in db.parameters if n not in lateral]
    models = {c: xs + (("alphadot",) if c == "Cm" and "Cm_alphadot" in db.parameters else ())
              for c, xs in LONGITUDINAL_MODELS.items()}
    positions, inclination = _engine_positions(db)
    about = "about the CG" if not any(db.aircraft.moment_reference) else "about the moment reference (AERORP)"
    return AircraftXML(
        name=name, constants=db.aircraft, lateral=db.tables(lateral), longitudinal=db.tables(longitudinal),
        fileheader=fileheader(db, metadata), surfaces=_surfaces(db.base),
        generated_by=f"Written by flightid {__version__} (flightid export) from identified derivatives; "
                     "flightid_model.json beside the aircraft folder holds the estimates behind it.",
        engine_positions=positions, engine_inclination_deg=inclination, accel_position=db.accel_position,
        schedule=db.schedule or EAS_SCHEDULE, prefix="aero/flightid", longitudinal_models=models,
        titles=("lateral-directional derivatives (identified)", "longitudinal derivatives (identified)"),
        about=about, notes=derivative_notes(db), value_format="{:.12g}", terms=db.terms, column_schedule=db.column,
        kirchhoff=db.stall)


def derivative_notes(db: Database) -> dict:
    """Per derivative, what each breakpoint's value is: the method and its std, or the base."""
    notes = {}
    for n in db.parameters:
        parts = []
        for p in db.points:
            src, std = p.sources[n], p.stds[n]
            what = (f"{src['method']} on {_names(src['record'])}" + (f", std {std:.3g}" if std is not None else ", no std")
                    if src["source"] == "estimate" else f"{src['source']} {src.get('base', '')}: {src['why']}".replace("  ", " "))
            parts.append(f"{p.label()}: {what}")
        notes[n] = " [" + "; ".join(parts) + "]"
    return notes


def _names(record) -> str:
    return ", ".join(record) if isinstance(record, list) else str(record)


def fileheader(db: Database, metadata: dict) -> str:
    """The <fileheader>: who wrote it, the conventions, one note per flight condition."""
    lines = [f"  <author> flightid {__version__} (flightid export) </author>",
             f"  <description> {db.aircraft.name} as identified by flightid: {len(db.points)} flight condition(s)"
             + (f", scheduled on {db.schedule[1]} ({db.schedule[0]})" if db.schedule else "")
             + (f" and {db.column[1]} ({db.column[0]})" if db.column else "") + " </description>",
             "  <note> Conventions (flightid CONVENTIONS.md, flightid/exporting/jsbsim_xml.py): forces in body axes;",
             "   Cy, Cl, Cn with the HALF span s = b/2 (rolling moment = qbar S s Cl), rates p s/V, r s/V;",
             "   CL, CD in stability axes written as body X and Z; Cm with q cbar/(2V). The surfaces follow",
             "   fcs/aileron-cmd-rad, fcs/rudder-cmd-rad, fcs/elevator-cmd-rad (rad about trim, contract signs)",
             "   without actuator dynamics. </note>"]
    if any(n in db.parameters for n in STABILISER_DERIVATIVES):
        lines.append(f"  <note> Stabiliser: {_xml_text(STABILISER_NOTE)}. </note>")
    for k, cond in enumerate(metadata["conditions"]):
        ests = "; ".join(f"{e['method']} on {_names(e['record'])} ({e['file']})" for e in cond["estimates"])
        base = [n for n, d in cond["derivatives"].items() if d["source"] != "estimate"]
        c = cond["condition"]
        origin = (f"From the base model {db.base}: {', '.join(base) if base else 'none'}" if db.base else
                  "No base model" + (f"; zero: {', '.join(base)}" if base else ""))
        lines.append(f"  <note> Condition {k + 1}: {_condition_text(c)}. Estimates: {_xml_text(ests)}. "
                     f"{_xml_text(origin)}. </note>")
    return "\n".join(lines) + "\n"


def _condition_text(c: dict) -> str:
    fmt = (lambda v, f: "unknown" if v is None else format(v, f))
    return (f"EAS {fmt(c.get('eas_kts'), '.2f')} kn, TAS {fmt(c.get('tas_kts'), '.2f')} kn, "
            f"Mach {fmt(c.get('mach'), '.4f')}, altitude {fmt(c.get('altitude_ft'), '.0f')} ft")


def _xml_text(text: str) -> str:
    return text.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;").replace("--", "- -")


def _columns(db: Database) -> dict:
    """A 2-D schedule's column: its property, quantity and breakpoints."""
    if db.column is None:
        return {}
    return {"column_property": db.column[0], "column_quantity": db.column[1],
            "column_breakpoints": sorted({b[1] for b in db.breakpoints()})}


def model_metadata(db: Database, name: str, engine_names: list) -> dict:
    """flightid_model.json: what made the model and everything behind each derivative."""
    conditions = []
    for p in db.points:
        derivs = {n: {"value": p.values[n], "std": p.stds[n], **p.sources[n]} for n in db.parameters}
        conditions.append({"condition": p.condition, "derivatives": derivs,
                           "estimates": [{"method": e["method"], "record": e["record"], "file": e["file"],
                                          "condition": e["condition"]} for e in p.estimates],
                           "from_base": {n: d["why"] for n, d in derivs.items() if d["source"] != "estimate"}})
    return {
        "flightid_version": __version__, "format": "jsbsim", "name": name,
        "aircraft_file": f"aircraft/{name}/{name}.xml",
        "engine_files": [f"aircraft/{name}/Engines/{n}" for n in engine_names],
        "load": f"jsbsim.FGFDMExec(<this folder>).load_model('{name}')",
        "base": db.base, "aircraft": db.aircraft.to_dict(), "engines": db.engines,
        "schedule": None if db.schedule is None else {"property": db.schedule[0], "quantity": db.schedule[1],
                                                      "breakpoints": sorted({b[0] for b in db.breakpoints()})
                                                      if db.column else db.breakpoints(),
                                                      **_columns(db),
                                                      "outside": "held at the end values"},
        "controls": {**CONTROLS, "meaning": "surface deflection about the trim, rad, contract signs; the surfaces "
                                            "follow their commands without actuator dynamics"},
        "conditions": conditions,
        "stall": None if db.stall is None else {
            "model": "Kirchhoff's flow separation (flightid.models.kirchhoff), the same at every condition",
            "switch": "aero/flightid/kirchhoff-on (0 as loaded: set it to 1 after the trim, as simulate_jsbsim(stall=True) does)",
            "parameters": db.stall_sources},
        **({"stabiliser": {"property": STABILISER_PROPERTY, "meaning": STABILISER_NOTE}}
           if any(n in db.parameters for n in STABILISER_DERIVATIVES) else {}),
    }
