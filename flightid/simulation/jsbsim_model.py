"""The JSBSim ATTAS model's XML, the one source of truth for a JSBSim record's sidecar: where
the model lives (``flightid/_aircraft`` in a wheel, the checkout's ``aircraft/``), the mass,
inertia and geometry (:func:`aircraft_constants`), the lateral and longitudinal derivative
tables (:func:`truth_derivatives`, :func:`truth_along`), the thrust line (:func:`engines`) and
the surfaces' deflection limits.

Every reader takes ``model``: None for the package's ATTAS, or another aircraft written in the
same conventions (a model ``flightid export`` wrote: its folder DIR, DIR/aircraft/NAME or the
XML file itself; :func:`model_file`)."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from functools import lru_cache
from pathlib import Path

import numpy as np

from ..aircraft import AircraftConstants
from ..errors import FlightIDError
from ..records import LATERAL_PARAMETERS, LONGITUDINAL_PARAMETERS
from ..units import FT


MODEL = "ATTAS"
#: The JSBSim property of the stabiliser angle ih (rad, trailing edge down positive as de,
#: CONVENTIONS.md) in a model flightid exports with CL_ih, Cm_ih: 0 as loaded; the playback sets
#: it from a record's ih, which the identified model read whole (not about its trim).
STABILISER_PROPERTY = "fcs/ih-rad"


LBF = 4.4482216152605


SLUG = 32.174049 * 0.45359237


PSF = LBF / FT**2


SLUG_FT3 = SLUG / FT**3


_UNITS = {  # to SI
    "M": 1.0, "FT": FT, "IN": 0.0254, "M2": 1.0, "FT2": FT**2, "KG": 1.0, "LBS": 0.45359237,
    "SLUG": SLUG, "KG*M2": 1.0, "SLUG*FT2": SLUG * FT**2,
}


#: The flightid package folder, where a wheel keeps the aircraft models (``_aircraft``).
PACKAGE_DIR = Path(__file__).resolve().parent.parent


def aircraft_root() -> Path:
    """The folder holding the aircraft models: ``flightid/_aircraft`` in a wheel, the source
    checkout's top-level ``aircraft/`` in an editable install."""
    pkg = PACKAGE_DIR
    for root in (pkg / "_aircraft", pkg.parent / "aircraft"):
        if (root / MODEL / f"{MODEL}.xml").is_file():
            return root
    raise FlightIDError(
        f"JSBSim model {MODEL} not found: neither {pkg / '_aircraft'} nor {pkg.parent / 'aircraft'} "
        f"holds {MODEL}/{MODEL}.xml (reinstall flightid)"
    )


def model_file(model=None) -> Path:
    """The aircraft XML: the package's ATTAS (``model`` None), else ``model`` as an aircraft
    file NAME.xml in its folder NAME/, that folder, or an exported model's folder (the one
    folder under its ``aircraft/``). JSBSim's root is the folder above NAME/."""
    if model is None:
        return aircraft_root() / MODEL / f"{MODEL}.xml"
    path = Path(model)
    if path.is_dir() and (path / "aircraft").is_dir():
        inside = sorted(d for d in (path / "aircraft").iterdir() if (d / f"{d.name}.xml").is_file())
        if len(inside) != 1:
            raise FlightIDError(f"{path}: expected one aircraft folder aircraft/NAME/NAME.xml, found {len(inside)}")
        path = inside[0]
    if path.is_dir():
        path = path / f"{path.name}.xml"
    if not path.is_file() or path.parent.name != path.stem:
        raise FlightIDError(f"JSBSim model not found: {model} (an aircraft is NAME/NAME.xml)")
    return path


@lru_cache(maxsize=4)
def _parse(path: str, mtime: float) -> ET.Element:
    try:
        return ET.parse(path).getroot()
    except ET.ParseError as exc:
        raise FlightIDError(f"malformed JSBSim model {path}: {exc}") from None


def _xml_root(model=None) -> ET.Element:
    path = model_file(model)
    return _parse(str(path), path.stat().st_mtime)


def _model_name(model=None) -> str:
    return MODEL if model is None else model_file(model).stem


def _number(el: ET.Element | None, what: str, default_unit: str, model=None) -> float:
    if el is None or el.text is None:
        raise FlightIDError(f"JSBSim model {_model_name(model)}: element '{what}' missing")
    unit = el.get("unit", default_unit).upper()
    if unit not in _UNITS:
        raise FlightIDError(f"JSBSim model {_model_name(model)}: unit '{unit}' of '{what}' not understood")
    return float(el.text) * _UNITS[unit]


def _location(el: ET.Element) -> np.ndarray:
    k = _UNITS[el.get("unit", "IN").upper()]
    return np.array([float(el.find(a).text) * k for a in ("x", "y", "z")])


def aircraft_constants(model=None) -> AircraftConstants:
    """Mass, inertia and reference geometry as the XML gives them (SI; s = span/2).

    The mass is the empty weight plus the fuel and point masses; the fuel sits at the CG
    (so the inertia is the XML's) and its burn is frozen in flight.
    """
    root = _xml_root(model)
    metrics, mb = root.find("metrics"), root.find("mass_balance")
    if metrics is None or mb is None:
        raise FlightIDError(f"JSBSim model {_model_name(model)}: <metrics> or <mass_balance> missing")
    mass = _number(mb.find("emptywt"), "emptywt", "LBS", model)
    for pm in mb.findall("pointmass"):
        mass += _number(pm.find("weight"), "pointmass weight", "LBS", model)
    for tank in root.findall("propulsion/tank"):
        mass += _number(tank.find("contents"), "tank contents", "LBS", model)
    inertia = {k: _number(mb.find(k), k, "SLUG*FT2", model) for k in ("ixx", "iyy", "izz")}
    ixz_el = mb.find("ixz")
    ixz = _number(ixz_el, "ixz", "SLUG*FT2", model) if ixz_el is not None else 0.0
    if mb.get("negated_crossproduct_inertia", "true").lower() != "false":
        ixz = -ixz  # the file gives -integral(x z dm)
    locs = {el.get("name"): el for el in metrics.findall("location")}
    cg = _location(mb.find("location[@name='CG']"))
    aero_rp = _location(locs["AERORP"]) if "AERORP" in locs else cg
    d = aero_rp - cg
    moment_reference = (-d[0], d[1], -d[2])  # structural (x aft, z up) -> body axes
    return AircraftConstants(
        # rounded to 1e-3 kg m^2: the XML's SLUG*FT2 figures carry 1e-6 slug ft^2
        name=_model_name(model), mass=round(mass, 6), Ix=round(inertia["ixx"], 3), Iy=round(inertia["iyy"], 3),
        Iz=round(inertia["izz"], 3), Ixz=round(ixz, 3),
        S=_number(metrics.find("wingarea"), "wingarea", "FT2", model),
        s=0.5 * _number(metrics.find("wingspan"), "wingspan", "FT", model),
        cbar=_number(metrics.find("chord"), "chord", "FT", model),
        moment_reference=tuple(float(round(x, 9)) + 0.0 for x in moment_reference),
    )


def _derivative_tables(model=None) -> dict[str, tuple]:
    """name -> (independent variable, breakpoints, values) of each aero/derivatives/* function;
    a 2-D table (an export's EAS rows, altitude columns): (row variable, row breakpoints,
    values (rows x columns), column variable, column breakpoints)."""
    tables = {}
    for fn in _xml_root(model).iter("function"):
        name = fn.get("name", "")
        if not name.startswith("aero/derivatives/"):
            continue
        key = name.rsplit("/", 1)[1]
        table = fn.find("table")
        if table is None:
            value = fn.find("value")
            tables[key] = ("", np.zeros(1), np.array([float(value.text)]))
            continue
        variables = [v.text.strip() for v in table.findall("independentVar")]
        lines = table.find("tableData").text.strip().splitlines()
        if len(variables) == 2:
            rows = np.array([[float(x) for x in line.split()] for line in lines[1:]])
            tables[key] = (variables[0], rows[:, 0], rows[:, 1:], variables[1], np.array([float(x) for x in lines[0].split()]))
            continue
        rows = np.array([[float(x) for x in line.split()] for line in lines])
        tables[key] = (variables[0], rows[:, 0], rows[:, 1])
    missing = [p for p in LATERAL_PARAMETERS + LONGITUDINAL_PARAMETERS if p not in tables]
    if missing:
        raise FlightIDError(f"JSBSim model {_model_name(model)}: derivative tables missing for {', '.join(missing)}")
    return tables


def stall_truth(model=None) -> dict:
    """The Kirchhoff stall's parameters the model flies with ``aero/attas/kirchhoff-on`` set
    (the XML's aero/stall/* constants: CD_sep, Cm_sep, x_a1, x_alpha_star, x_tau1, x_tau2)."""
    out = {}
    for fn in _xml_root(model).iter("function"):
        name = fn.get("name", "")
        if name.startswith("aero/stall/"):
            out[name.rsplit("/", 1)[1]] = float(fn.find("value").text)
    if not out:
        raise FlightIDError(f"JSBSim model {_model_name(model)}: no stall model (aero/stall/*) in the XML")
    return out


def truth_derivatives(speed_kts: float, altitude_ft: float = 16000.0, model=None, mach: float | None = None) -> dict:
    """The derivatives the model flies at level trim at ``speed_kts`` equivalent airspeed:
    the 18 lateral ones (half-span normalisation) and the 16 longitudinal ones (stability-axis
    CL, CD, q cbar/(2V)), all about the CG, interpolated in the XML's tables as JSBSim does
    (linear, held constant beyond the ends). The ATTAS tables are against equivalent airspeed,
    so the altitude does not enter; a model scheduled on Mach (an export) needs ``mach``.
    A term a model does not have (Cm_alphadot) is left out."""
    mach_arr = None if mach is None else np.asarray(float(mach))
    return {name: float(v) for name, v in
            _tables_at(np.asarray(float(speed_kts)), model, mach_arr, np.asarray(float(altitude_ft))).items()}


#: The schedules a derivative table may be against: property -> argument of :func:`_tables_at`.
SCHEDULES = ("velocities/ve-kts", "velocities/mach")


#: The column of an export's 2-D tables (rows: equivalent airspeed).
ALTITUDE_COLUMN = "position/h-sl-ft"


def _interp2(x, y, xs: np.ndarray, ys: np.ndarray, Z: np.ndarray) -> np.ndarray:
    """Bilinear interpolation in the grid (rows xs, columns ys, values Z), held at the edges
    (JSBSim's table lookup)."""
    x, y = np.broadcast_arrays(np.asarray(x, dtype=float), np.asarray(y, dtype=float))
    along = np.stack([np.interp(x, xs, Z[:, j]) for j in range(len(ys))], axis=-1)  # (..., columns)
    yc = np.clip(y, ys[0], ys[-1])
    k = np.clip(np.searchsorted(ys, yc) - 1, 0, len(ys) - 2)
    w = (yc - ys[k]) / (ys[k + 1] - ys[k])
    lo = np.take_along_axis(along, k[..., None], -1)[..., 0]
    hi = np.take_along_axis(along, k[..., None] + 1, -1)[..., 0]
    return lo + w * (hi - lo)


def _tables_at(ve_kts: np.ndarray, model=None, mach: np.ndarray | None = None,
               altitude_ft: np.ndarray | None = None) -> dict[str, np.ndarray]:
    """Each derivative table (lateral, then longitudinal, then optional terms the model has)
    at every equivalent airspeed (knots) of ``ve_kts`` (and Mach number of ``mach``, altitude
    (ft) of ``altitude_ft`` for a model scheduled on them)."""
    tables, out = _derivative_tables(model), {}
    names = LATERAL_PARAMETERS + LONGITUDINAL_PARAMETERS
    for name in list(names) + [k for k in tables if k not in names]:
        var, x, y = tables[name][:3]
        if len(tables[name]) == 5:
            column, cols = tables[name][3:]
            if var != SCHEDULES[0] or column != ALTITUDE_COLUMN or altitude_ft is None:
                raise FlightIDError(f"JSBSim model {_model_name(model)}: table {name} is against '{var}' and "
                                    f"'{column}', expected {SCHEDULES[0]} and {ALTITUDE_COLUMN} (with an altitude)")
            out[name] = _interp2(ve_kts, altitude_ft, x, cols, y)
        elif var in ("", None):
            out[name] = np.full(np.shape(ve_kts), y[0])
        elif var == SCHEDULES[0]:
            out[name] = np.interp(ve_kts, x, y)
        elif var == SCHEDULES[1] and mach is not None:
            out[name] = np.interp(mach, x, y)
        else:
            raise FlightIDError(f"JSBSim model {_model_name(model)}: table {name} is against '{var}', "
                                f"expected one of {', '.join(SCHEDULES)}" + (" (with a Mach number)" if var == SCHEDULES[1] else ""))
    return out


def truth_along(ve_kts: np.ndarray, model=None, mach: np.ndarray | None = None,
                altitude_ft: np.ndarray | None = None) -> tuple[dict, dict, dict]:
    """The tables along an equivalent-airspeed history (knots, one value per sample; ``mach``
    the Mach number's, ``altitude_ft`` the altitude's, for a model scheduled on them): (mean of each derivative over the
    samples, {name: [min, max]}, {name: relative spread (max - min) /
    max(|mean|, TRUTH_MAGNITUDE_FLOOR)})."""
    mean, spread, relative = {}, {}, {}
    mach_arr = None if mach is None else np.asarray(mach, dtype=float)
    alt = None if altitude_ft is None else np.asarray(altitude_ft, dtype=float)
    for name, v in _tables_at(np.asarray(ve_kts, dtype=float), model, mach_arr, alt).items():
        lo, hi = float(np.min(v)), float(np.max(v))
        spread[name] = [lo, hi]
        # a table constant over the record is its value exactly, not a mean with rounding
        mean[name] = lo if lo == hi else float(np.mean(v))
        relative[name] = (hi - lo) / max(abs(mean[name]), TRUTH_MAGNITUDE_FLOOR)
    return mean, spread, relative


def engines(model=None) -> dict:
    """The sidecar's ``engines``: the total thrust's point of action (the mean of the
    thrusters' locations, m from the CG, body axes: the engines are alike and fly at the same
    throttle) and its inclination above body x (rad), from the XML."""
    root = _xml_root(model)
    cg = _location(root.find("mass_balance/location[@name='CG']"))
    places, pitches = [], []
    for thruster in root.findall("propulsion/engine/thruster"):
        d = _location(thruster.find("location")) - cg
        places.append((-d[0], d[1], -d[2]))  # structural (x aft, z up) -> body axes
        orient = thruster.find("orient")
        pitch = orient.find("pitch") if orient is not None else None
        unit = orient.get("unit", "RAD").upper() if orient is not None else "RAD"
        pitches.append(0.0 if pitch is None else float(pitch.text) * (math.pi / 180 if unit == "DEG" else 1.0))
    if not places or any(abs(i) > 1e-12 for i in pitches):
        # the thrust channel is the propulsive force along body x: the total thrust only so
        raise FlightIDError(f"JSBSim model {_model_name(model)}: the driver records thrust as the force along body x "
                            "and needs thrust lines along it (thruster pitch 0)")
    return {"thrust_position": [round(float(x), 9) + 0.0 for x in np.mean(places, axis=0)],
            "thrust_inclination": pitches[0]}


def surface_limits(model=None) -> dict[str, tuple[float, float]]:
    out = {}
    for act in _xml_root(model).iter("actuator"):
        o = act.find("output")
        clip = act.find("clipto")
        if o is not None and clip is not None:
            ch = o.text.strip().split("/")[-1].replace("-rad", "")
            out[ch] = (float(clip.find("min").text), float(clip.find("max").text))
    return out


#: Largest relative spread of a derivative's table value over the record, (max - min) /
#: max(|mean|, TRUTH_MAGNITUDE_FLOOR), for its mean to be stated as the record's truth: a few
#: per cent is the accuracy the estimators reach on the paper's noisy cases. The floor keeps
#: derivatives near zero (Cy_da) from being judged on a vanishing magnitude.
TRUTH_SPREAD_TOLERANCE = 0.05


TRUTH_MAGNITUDE_FLOOR = 0.05
