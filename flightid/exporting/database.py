"""The aerodynamic database of an export: estimates grouped by the flight condition their
records flew, every derivative of both axes at each condition from the estimates or, where
an estimate marks it not identifiable or does not estimate it, from a named base model, and
the schedule (equivalent airspeed, else Mach number; both equivalent airspeed and altitude
where the conditions form a grid of them) the conditions differ in.

Estimates at one condition (a lateral and a longitudinal one, say) combine into one set of
derivatives; two estimates at one condition that both determine a derivative are refused (the
export takes one value per derivative and condition, and does not average methods).
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..aircraft import AircraftConstants
from ..base import axis_diagnostics, stall_hysteresis
from ..atmosphere import RHO0, speed_of_sound
from ..errors import FlightIDError
from ..models.terms import is_contract_column, parse_term
from ..records import LATERAL_PARAMETERS, LONGITUDINAL_PARAMETERS, Estimate, FlightRecord, record_list
from ..records.channels import STABILISER_DERIVATIVES
from ..records.condition import record_condition
from ..simulation.jsbsim_model import MODEL, truth_derivatives
from ..units import FT, KT
from .jsbsim_xml import ALTITUDE_SCHEDULE, EAS_SCHEDULE, MACH_SCHEDULE

#: The optional term of the Cm model (CONVENTIONS.md): zero where an estimate does not have it.
OPTIONAL = ("Cm_alphadot",)
#: Records closer than these in equivalent airspeed (kn) and altitude (ft) flew one test point:
#: a sweep's test points lie tens of knots or thousands of feet apart, while the records of one
#: point differ by a few knots and a hundred feet in real flight (as the ATTAS's fAttasAilRud1 and
#: fAttasElv1, both flown at its 200 kn, 16,000 ft point).
SAME_EAS_KTS = 10.0
SAME_ALTITUDE_FT = 2000.0
#: Mach numbers closer than this are one condition for a Mach schedule.
SAME_MACH = 0.01
#: Relative difference of two records' aircraft constants still taken as one aircraft.
SAME_CONSTANT = 1e-6


@dataclass
class Point:
    """One flight condition of the database: ``condition`` (eas_kts, tas_kts, mach,
    altitude_ft; None where a record does not tell), the estimates flown there, and per
    derivative its ``values``, ``stds`` and ``sources`` ({"source": "estimate" | "base",
    "method", "record", "why"})."""

    condition: dict
    estimates: list = field(default_factory=list)
    values: dict = field(default_factory=dict)
    stds: dict = field(default_factory=dict)
    sources: dict = field(default_factory=dict)
    cell: tuple | None = None  # (EAS, altitude) breakpoints of a 2-D schedule

    def label(self) -> str:
        c = self.condition
        parts = [f"{c['eas_kts']:.1f} kn EAS" if c.get("eas_kts") is not None else "EAS unknown"]
        if c.get("altitude_ft") is not None:
            parts.append(f"{c['altitude_ft']:.0f} ft")
        if c.get("mach") is not None:
            parts.append(f"Mach {c['mach']:.3f}")
        return ", ".join(parts)


@dataclass
class Database:
    """The points sorted along the schedule (None: one point, constant derivatives), the
    derivatives in table order, the base model's name (or None), and the aircraft the records
    carry (constants, engines, accelerometer position), the model-file terms beyond the linear
    models (:func:`model_terms`)."""

    points: list
    schedule: tuple | None
    parameters: list
    base: str | None
    aircraft: AircraftConstants
    engines: dict | None
    accel_position: tuple
    terms: dict = field(default_factory=dict)  # a model file's terms: {coefficient: ((parameter, factors), ...)}
    column: tuple | None = None  # the column schedule of 2-D tables (altitude)
    stall: dict | None = None  # Kirchhoff's separation: {writer's name: value} (:func:`stall_model`)
    stall_sources: dict = field(default_factory=dict)

    def breakpoints(self) -> list:
        """Each point's breakpoint: its EAS or Mach (a 2-D schedule: its (EAS, altitude) cell)."""
        if self.schedule is None:
            return [0.0]
        if self.column is not None:
            return [p.cell for p in self.points]
        key = "eas_kts" if self.schedule == EAS_SCHEDULE else "mach"
        return [float(p.condition[key]) for p in self.points]

    def tables(self, names) -> dict:
        """{breakpoint: {name: value}} of ``names``, as the XML writer takes them."""
        return {x: {n: p.values[n] for n in names} for x, p in zip(self.breakpoints(), self.points)}


def records_of(estimate: Estimate, source: str | None, given: dict) -> list[FlightRecord]:
    """The records ``estimate`` was fitted to: those in ``given`` ({name: [records]}) by name
    (records of one name in turn, the last one for every later estimate), else read from its
    ``record_path`` (as written, else beside the estimate file ``source``)."""
    names = estimate.record if isinstance(estimate.record, list) else [estimate.record]
    paths = estimate.record_path if isinstance(estimate.record_path, list) else [estimate.record_path] * len(names)
    out = []
    for name, path in zip(names, paths):
        queue = given.get(name)
        if queue:
            out.append(queue.pop(0) if len(queue) > 1 else queue[0])
            continue
        where = [Path(path)] if path else []
        if path and source and not Path(path).is_absolute():
            where += [Path(source).parent / path, Path(source).parent / Path(path).name]
        found = next((p for p in where if p.is_file()), None)
        if found is None:
            raise FlightIDError(f"{source or 'estimate'}: its record '{name}' is not found"
                                f"{f' at {path}' if path else ' (no record_path)'}; give the record "
                                "(--record STEM.csv) for its aircraft and flight condition")
        out.extend(record_list(os.fspath(found), "export"))
    return out


def flight_condition(records: list[FlightRecord]) -> dict:
    """The condition the records flew, averaged over them: EAS and TAS (kn), Mach, altitude
    (ft). A simulation's sidecar ``condition`` (its trim) is taken where it gives them, else
    the records' own mean channels (:func:`flightid.records.condition.record_condition`)."""
    rows = [_one_condition(r) for r in records]
    out = {}
    for key in ("eas_kts", "tas_kts", "mach", "altitude_ft"):
        vals = [r[key] for r in rows if r[key] is not None]
        out[key] = float(np.mean(vals)) if len(vals) == len(rows) else None
    out["records"] = [r.name for r in records]
    return out


def _one_condition(record: FlightRecord) -> dict:
    meta = record.meta.get("condition") if isinstance(record.meta.get("condition"), dict) else {}
    c = record_condition(record)
    eas = meta.get("speed_kts", c.eas_kts)
    alt = meta.get("altitude_ft", c.altitude_ft)
    tas_ms = meta.get("V", c.tas_ms)
    if tas_ms is None and eas is not None and record.has("rho"):
        tas_ms = eas * KT * math.sqrt(RHO0 / float(np.mean(record["rho"])))
    mach = meta.get("mach", c.mach)
    if mach is None and tas_ms is not None and alt is not None:
        mach = tas_ms / float(speed_of_sound(alt * FT))
    num = (lambda v: None if v is None else float(v))
    return {"eas_kts": num(eas), "tas_kts": None if tas_ms is None else float(tas_ms) / KT, "mach": num(mach),
            "altitude_ft": num(alt)}


def _same(a: dict, b: dict) -> bool:
    """Two conditions are one where their EAS and altitude agree (unknown agrees with unknown)."""
    for key, tol in (("eas_kts", SAME_EAS_KTS), ("altitude_ft", SAME_ALTITUDE_FT)):
        x, y = a.get(key), b.get(key)
        if (x is None) != (y is None) or (x is not None and abs(x - y) > tol):
            return False
    return True


def group_points(items: list[tuple[Estimate, str, list]]) -> list[Point]:
    """(estimate, its label, its records) grouped into points by condition (within SAME_EAS_KTS
    and SAME_ALTITUDE_FT of a point's first estimate), each point at the mean condition."""
    points: list[Point] = []
    for est, label, recs in items:
        cond = flight_condition(recs)
        point = next((p for p in points if _same(p.condition, cond)), None)
        if point is None:
            point = Point({k: v for k, v in cond.items() if k != "records"})
            points.append(point)
        point.estimates.append({"method": est.method, "record": est.record, "file": label,
                                "condition": cond, "estimate": est})
    for point in points:  # a point's condition: the mean of its estimates'
        conds = [e["condition"] for e in point.estimates]
        point.condition = {k: (None if any(c[k] is None for c in conds) else float(np.mean([c[k] for c in conds])))
                           for k in ("eas_kts", "tas_kts", "mach", "altitude_ft")}
    return points


def choose_schedule(points: list[Point]) -> tuple:
    """(row schedule, column schedule) of the points, sorted along it: one point, (None, None);
    EAS where every point has its own (the altitudes then not tabulated: the ATTAS's tables are
    against EAS alone); EAS rows and altitude columns where the points' EAS and altitudes form
    a full grid, one point per cell (each point's ``cell``: its row and column level), and a
    one-line error naming the missing cells where they differ in both but do not; else Mach
    (one EAS, other altitudes). Conditions none of these tells apart are a one-line error."""
    if len(points) == 1:
        return None, None
    if _distinct(points, "eas_kts", SAME_EAS_KTS):
        points.sort(key=lambda p: p.condition["eas_kts"])
        return EAS_SCHEDULE, None
    if grid_cells(points):
        points.sort(key=lambda p: p.cell)
        return EAS_SCHEDULE, ALTITUDE_SCHEDULE
    if _distinct(points, "mach", SAME_MACH):
        points.sort(key=lambda p: p.condition["mach"])
        return MACH_SCHEDULE, None
    raise FlightIDError("the estimates' flight conditions (" + "; ".join(p.label() for p in points) + ") differ "
                        "but not in equivalent airspeed or Mach number alone: export one of them at a time")


def _distinct(points: list[Point], key: str, tol: float) -> bool:
    vals = [p.condition.get(key) for p in points]
    ordered = sorted(v for v in vals if v is not None)
    return len(ordered) == len(vals) and all(b - a > tol for a, b in zip(ordered, ordered[1:]))


def _levels(values: list[float], tol: float) -> tuple[list[float], list[int]]:
    """Values within ``tol`` of their sorted neighbour as one level: the levels' means and
    each value's level."""
    order = sorted(range(len(values)), key=lambda k: values[k])
    groups: list[list[float]] = []
    index = [0] * len(values)
    for k in order:
        if not groups or values[k] - groups[-1][-1] > tol:
            groups.append([])
        groups[-1].append(values[k])
        index[k] = len(groups) - 1
    return [float(np.mean(g)) for g in groups], index


def grid_cells(points: list[Point]) -> bool:
    """Whether the points differ in both EAS and altitude and fill the grid of their levels
    (each point's ``cell`` set to its (EAS, altitude) levels); differing in both without
    filling it is a one-line error naming the missing cells."""
    eas = [p.condition.get("eas_kts") for p in points]
    alt = [p.condition.get("altitude_ft") for p in points]
    if None in eas or None in alt:
        return False
    (rows, ri), (cols, ci) = _levels(eas, SAME_EAS_KTS), _levels(alt, SAME_ALTITUDE_FT)
    if len(rows) < 2 or len(cols) < 2:
        return False
    cells = {}
    for p, r, c in zip(points, ri, ci):
        if (r, c) in cells:
            raise FlightIDError(f"the flight conditions {cells[(r, c)].label()} and {p.label()} are one cell of the "
                                f"EAS-altitude grid: export one of them at a time")
        cells[(r, c)] = p
        p.cell = (rows[r], cols[c])
    missing = [f"{rows[r]:.1f} kn EAS at {cols[c]:.0f} ft" for r in range(len(rows)) for c in range(len(cols))
               if (r, c) not in cells]
    if missing:
        raise FlightIDError(f"the estimates' flight conditions differ in EAS and altitude, and a 2-D table needs every "
                            f"EAS at every altitude: no estimate at {', '.join(missing)} (add those points, or "
                            "export one altitude or one EAS at a time)")
    return True


def base_derivatives(base: str | None, condition: dict) -> dict | None:
    """The base model's derivatives at ``condition``: ``base`` "ATTAS" (the package's JSBSim
    ATTAS tables) or the folder of a JSBSim model in flightid's conventions; None: no base."""
    if base is None:
        return None
    model = None if str(base).upper() == MODEL else base
    if model is not None and not Path(model).exists():
        raise FlightIDError(f"unknown base model '{base}': {MODEL}, or the folder of a JSBSim model flightid wrote")
    if condition.get("eas_kts") is None:
        raise FlightIDError(f"the base model {base} is read at the estimates' equivalent airspeed, which their "
                            "records do not give (no rho or qbar, no sidecar condition)")
    alt = condition.get("altitude_ft")
    return truth_derivatives(condition["eas_kts"], 16000.0 if alt is None else alt, model, condition.get("mach"))


def _why_not(name: str, given: list, point: Point) -> str:
    """Why no estimate at ``point`` determines ``name`` (``given``: the (entry, parameter)
    pairs of the estimates that list it), with the estimate's own reason where it gives one."""
    for entry, p in given:
        reasons = entry["estimate"].diagnostics.get("unidentifiable")
        why = reasons.get(name) if isinstance(reasons, dict) else None
        what = "marked not identifiable" if p.get("identifiable", True) is False else "no finite value"
        return f"{what} by {entry['method']} ({entry['file']})" + (f": {why}" if isinstance(why, str) else "")
    for entry in point.estimates:
        reasons = entry["estimate"].diagnostics.get("not_estimated")
        why = reasons.get(name) if isinstance(reasons, dict) else None
        if isinstance(why, str):
            return f"not estimated by {entry['method']}: {why}"
    return "not estimated"


def _finite(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def fill(point: Point, names, base: str | None, optional=OPTIONAL) -> list[str]:
    """Each derivative of ``names`` at ``point`` from the one estimate that determines it, else
    from the base model (the ``optional`` terms: zero without one); returns those neither gives."""
    base_values, missing = None, []
    for name in names:
        given = [(e, e["estimate"].parameters[name]) for e in point.estimates if name in e["estimate"].parameters]
        good = [(e, p) for e, p in given if p.get("identifiable", True) is not False and _finite(p.get("value"))]
        if len(good) > 1:
            raise FlightIDError(f"{' and '.join(e['file'] for e, _ in good)} both determine {name} at "
                                f"{point.label()}: export one estimate per derivative and condition")
        if good:
            (entry, p), = good
            std = p.get("std")
            point.values[name], point.stds[name] = float(p["value"]), float(std) if _finite(std) else None
            point.sources[name] = {"source": "estimate", "method": entry["method"], "record": entry["record"],
                                   "file": entry["file"]}
            continue
        why = _why_not(name, given, point)
        if base is not None and base_values is None:
            base_values = base_derivatives(base, point.condition)
        if base_values is not None and name in base_values:
            point.values[name], point.stds[name] = base_values[name], None
            point.sources[name] = {"source": "base", "base": base, "why": why}
        elif name in optional:
            point.values[name], point.stds[name] = 0.0, None
            point.sources[name] = {"source": "zero", "why": f"{why}; " + ("an optional term of the model" if name in OPTIONAL
                                                                        else "a model-file term of another condition")}
        else:
            missing.append(f"{name} ({why})")
    return missing


def same_aircraft(records: list[FlightRecord]) -> AircraftConstants:
    """The aircraft all records carry; records of different aircraft are a one-line error."""
    first = records[0].aircraft
    ref = first.to_dict()
    for r in records[1:]:
        other = r.aircraft.to_dict()
        for key in ("mass", "Ix", "Iy", "Iz", "Ixz", "S", "s", "cbar"):
            a, b = ref.get(key), other.get(key)
            if (a is None) != (b is None) or (a is not None and abs(a - b) > SAME_CONSTANT * max(abs(a), abs(b), 1.0)):
                raise FlightIDError(f"records {records[0].name} and {r.name} carry different aircraft constants "
                                    f"({key} {a} and {b}): one exported model is one aircraft")
    if not math.isfinite(first.cbar):
        raise FlightIDError(f"record {records[0].name}: the aircraft has no mean chord 'cbar', which the model needs")
    return first


#: The axis of each coefficient (a term's variables are its axis's).
COEFFICIENT_AXIS = {**{c: "lateral" for c in ("Cy", "Cl", "Cn")}, **{c: "longitudinal" for c in ("CL", "CD", "Cm")}}


#: Kirchhoff's flow separation in an estimate (flightid.models.kirchhoff) -> the XML writer's names.
STALL = {"x_a1": "a1", "x_alpha_star": "alpha_star", "x_tau1": "tau1", "x_tau2": "tau2", "CD_sep": "CD_sep",
         "Cm_sep": "Cm_sep"}


def stall_model(estimates) -> tuple[dict | None, dict]:
    """Kirchhoff's separation from the one estimate that determines all its parameters, a
    constant of the model at every condition: ({writer's name: value}, {parameter: value, std,
    method, file}); (None, {}) where no estimate has them. Some of them only, or two estimates
    with them, are a one-line error (the stall is exported as identified, or not at all)."""
    found = [(est, label) for est, label in estimates if any(n in est.parameters for n in STALL)]
    if len(found) > 1:
        raise FlightIDError(f"{' and '.join(lab for _, lab in found)} both have a stall model: export one of them")
    if not found:
        return None, {}
    (est, label), = found
    bad = [n for n in STALL if n not in est.parameters or est.parameters[n].get("identifiable", True) is False
           or not _finite(est.parameters[n].get("value"))]
    if bad:
        raise FlightIDError(f"{label}: its stall model lacks a value for {', '.join(bad)}: the JSBSim export flies "
                            "Kirchhoff's separation with all its parameters or not at all")
    sources = {n: {"value": float(est.parameters[n]["value"]), "std": est.parameters[n].get("std"),
                   "method": est.method, "file": label} for n in STALL}
    values = {w: sources[n]["value"] for n, w in STALL.items()}
    if stall_hysteresis(est) == "falling":
        values["hysteresis"] = "falling"
    return values, sources


def model_terms(estimates, names) -> dict:
    """{coefficient: ((parameter, factors), ...)} of the model-file terms (``Cn_beta*abs(beta)``,
    ``CL_alpha*de``) the estimates determine beyond the contract's ``names``: each a product of
    powers and absolute values of its axis's contract variables, which JSBSim functions say,
    and the stabiliser's CL_ih, Cm_ih (a term of the record channel ih). Any other parameter (an internal state's) is refused, naming it: leaving it out would fly
    another model than the one identified."""
    out: dict = {}
    for est, label in estimates:
        for n, p in est.parameters.items():
            if n in names or n in STALL or p.get("identifiable", True) is False or not _finite(p.get("value")):
                continue
            coef, _, x = n.partition("_")
            try:
                term = parse_term(x, COEFFICIENT_AXIS[coef], ("ih",) if n in STABILISER_DERIVATIVES else ())
            except (KeyError, FlightIDError):
                raise FlightIDError(f"{label}: the JSBSim export writes the contract's models and a model file's "
                                    f"product, power and abs terms of their variables, which have no term for {n}") from None
            if is_contract_column(term.name, COEFFICIENT_AXIS[coef]) or f"{coef}_{term.name}" != n:
                raise FlightIDError(f"{label}: the term {n} is spelled {coef}_{term.name} (its canonical form)")
            known = out.setdefault(coef, {})
            known.setdefault(n, term.factors)
    return {c: tuple(ts.items()) for c, ts in out.items()}


def collect(estimates: list[tuple[Estimate, str]], given: dict, base: str | None) -> Database:
    """The database of ``estimates`` ((estimate, its file or label) pairs), their records from
    ``given`` ({name: [FlightRecord, ...]}, see :func:`records_of`) or their record paths, the
    gaps from ``base``."""
    items = [(est, label, records_of(est, label, given)) for est, label in estimates]
    points = group_points(items)
    schedule, column = choose_schedule(points)
    names = list(LATERAL_PARAMETERS + LONGITUDINAL_PARAMETERS)
    names += [n for n in OPTIONAL if any(n in est.parameters and est.identifiable(n) for est, _ in estimates)]
    terms = model_terms(estimates, names)
    extra = [n for ts in terms.values() for n, _ in ts]
    names += extra
    missing = []
    for point in points:  # a term of the model at one point, not estimated at another: zero there
        gaps = fill(point, names, base, OPTIONAL + tuple(extra))
        if gaps:
            missing.append(f"{', '.join(gaps)} at {point.label()}")
    if missing:
        raise FlightIDError("no value for " + "; ".join(missing) + f" (take them from a base model: --base {MODEL})")
    records = [r for _, _, recs in items for r in recs]
    engines = records[0].meta.get("engines")
    return Database(points, schedule, names, base, same_aircraft(records),
                    engines if isinstance(engines, dict) else None,
                    tuple(float(x) for x in records[0].sensor_position("accel_position")), terms, column,
                    *stall_model(estimates))
