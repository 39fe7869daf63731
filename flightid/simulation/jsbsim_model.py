"""The JSBSim ATTAS model's XML, the one source of truth for a JSBSim record's sidecar: where
the model lives (``flightid/_aircraft`` in a wheel, the checkout's ``aircraft/``), the mass,
inertia and geometry (:func:`aircraft_constants`), the lateral and longitudinal derivative
tables (:func:`truth_derivatives`, :func:`truth_along`), the thrust line (:func:`engines`) and
the surfaces' deflection limits."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from functools import lru_cache
from pathlib import Path

import numpy as np

import flightid

from ..aircraft import AircraftConstants
from ..errors import FlightIDError
from ..records import LATERAL_PARAMETERS, LONGITUDINAL_PARAMETERS
from ..units import FT


MODEL = "ATTAS"


LBF = 4.4482216152605


SLUG = 32.174049 * 0.45359237


PSF = LBF / FT**2


SLUG_FT3 = SLUG / FT**3


_UNITS = {  # to SI
    "M": 1.0, "FT": FT, "IN": 0.0254, "M2": 1.0, "FT2": FT**2, "KG": 1.0, "LBS": 0.45359237,
    "SLUG": SLUG, "KG*M2": 1.0, "SLUG*FT2": SLUG * FT**2,
}


def aircraft_root() -> Path:
    """The folder holding the aircraft models: ``flightid/_aircraft`` in a wheel, the source
    checkout's top-level ``aircraft/`` in an editable install."""
    pkg = Path(flightid.__file__).resolve().parent
    for root in (pkg / "_aircraft", pkg.parent / "aircraft"):
        if (root / MODEL / f"{MODEL}.xml").is_file():
            return root
    raise FlightIDError(
        f"JSBSim model {MODEL} not found: neither {pkg / '_aircraft'} nor {pkg.parent / 'aircraft'} "
        f"holds {MODEL}/{MODEL}.xml (reinstall flightid)"
    )


def model_file() -> Path:
    return aircraft_root() / MODEL / f"{MODEL}.xml"


@lru_cache(maxsize=4)
def _parse(path: str, mtime: float) -> ET.Element:
    try:
        return ET.parse(path).getroot()
    except ET.ParseError as exc:
        raise FlightIDError(f"malformed JSBSim model {path}: {exc}") from None


def _xml_root() -> ET.Element:
    path = model_file()
    return _parse(str(path), path.stat().st_mtime)


def _number(el: ET.Element | None, what: str, default_unit: str) -> float:
    if el is None or el.text is None:
        raise FlightIDError(f"JSBSim model {MODEL}: element '{what}' missing")
    unit = el.get("unit", default_unit).upper()
    if unit not in _UNITS:
        raise FlightIDError(f"JSBSim model {MODEL}: unit '{unit}' of '{what}' not understood")
    return float(el.text) * _UNITS[unit]


def _location(el: ET.Element) -> np.ndarray:
    k = _UNITS[el.get("unit", "IN").upper()]
    return np.array([float(el.find(a).text) * k for a in ("x", "y", "z")])


def aircraft_constants() -> AircraftConstants:
    """Mass, inertia and reference geometry as the XML gives them (SI; s = span/2).

    The mass is the empty weight plus the fuel and point masses; the fuel sits at the CG
    (so the inertia is the XML's) and its burn is frozen in flight.
    """
    root = _xml_root()
    metrics, mb = root.find("metrics"), root.find("mass_balance")
    if metrics is None or mb is None:
        raise FlightIDError(f"JSBSim model {MODEL}: <metrics> or <mass_balance> missing")
    mass = _number(mb.find("emptywt"), "emptywt", "LBS")
    for pm in mb.findall("pointmass"):
        mass += _number(pm.find("weight"), "pointmass weight", "LBS")
    for tank in root.findall("propulsion/tank"):
        mass += _number(tank.find("contents"), "tank contents", "LBS")
    inertia = {k: _number(mb.find(k), k, "SLUG*FT2") for k in ("ixx", "iyy", "izz")}
    ixz_el = mb.find("ixz")
    ixz = _number(ixz_el, "ixz", "SLUG*FT2") if ixz_el is not None else 0.0
    if mb.get("negated_crossproduct_inertia", "true").lower() != "false":
        ixz = -ixz  # the file gives -integral(x z dm)
    locs = {el.get("name"): el for el in metrics.findall("location")}
    cg = _location(mb.find("location[@name='CG']"))
    aero_rp = _location(locs["AERORP"]) if "AERORP" in locs else cg
    d = aero_rp - cg
    moment_reference = (-d[0], d[1], -d[2])  # structural (x aft, z up) -> body axes
    return AircraftConstants(
        # rounded to 1e-3 kg m^2: the XML's SLUG*FT2 figures carry 1e-6 slug ft^2
        name=MODEL, mass=round(mass, 6), Ix=round(inertia["ixx"], 3), Iy=round(inertia["iyy"], 3),
        Iz=round(inertia["izz"], 3), Ixz=round(ixz, 3),
        S=_number(metrics.find("wingarea"), "wingarea", "FT2"),
        s=0.5 * _number(metrics.find("wingspan"), "wingspan", "FT"),
        cbar=_number(metrics.find("chord"), "chord", "FT"),
        moment_reference=tuple(float(round(x, 9)) + 0.0 for x in moment_reference),
    )


def _derivative_tables() -> dict[str, tuple[str, np.ndarray, np.ndarray]]:
    """name -> (independent variable, breakpoints, values) of each aero/derivatives/* function."""
    tables = {}
    for fn in _xml_root().iter("function"):
        name = fn.get("name", "")
        if not name.startswith("aero/derivatives/"):
            continue
        key = name.rsplit("/", 1)[1]
        table = fn.find("table")
        if table is None:
            value = fn.find("value")
            tables[key] = ("", np.zeros(1), np.array([float(value.text)]))
            continue
        var = table.find("independentVar").text.strip()
        rows = np.array([[float(x) for x in line.split()] for line in table.find("tableData").text.strip().splitlines()])
        tables[key] = (var, rows[:, 0], rows[:, 1])
    missing = [p for p in LATERAL_PARAMETERS + LONGITUDINAL_PARAMETERS if p not in tables]
    if missing:
        raise FlightIDError(f"JSBSim model {MODEL}: derivative tables missing for {', '.join(missing)}")
    return tables


def truth_derivatives(speed_kts: float, altitude_ft: float = 16000.0) -> dict:
    """The derivatives the model flies at level trim at ``speed_kts`` equivalent airspeed:
    the 18 lateral ones (half-span normalisation) and the 16 longitudinal ones (stability-axis
    CL, CD, q cbar/(2V)), all about the CG, interpolated in the XML's tables as JSBSim does
    (linear, held constant beyond the ends). The tables are against equivalent airspeed, so
    the altitude does not enter."""
    return {name: float(v) for name, v in _tables_at(np.asarray(float(speed_kts))).items()}


def _tables_at(ve_kts: np.ndarray) -> dict[str, np.ndarray]:
    """Each derivative table (lateral, then longitudinal) at every equivalent airspeed (knots)
    of ``ve_kts``."""
    tables, out = _derivative_tables(), {}
    for name in LATERAL_PARAMETERS + LONGITUDINAL_PARAMETERS:
        var, x, y = tables[name]
        if var in ("", None):
            out[name] = np.full(np.shape(ve_kts), y[0])
        elif var == "velocities/ve-kts":
            out[name] = np.interp(ve_kts, x, y)
        else:
            raise FlightIDError(f"JSBSim model {MODEL}: table {name} is against '{var}', expected velocities/ve-kts")
    return out


def truth_along(ve_kts: np.ndarray) -> tuple[dict, dict, dict]:
    """The tables along an equivalent-airspeed history (knots, one value per sample): (mean of
    each derivative over the samples, {name: [min, max]}, {name: relative spread (max - min) /
    max(|mean|, TRUTH_MAGNITUDE_FLOOR)})."""
    mean, spread, relative = {}, {}, {}
    for name, v in _tables_at(np.asarray(ve_kts, dtype=float)).items():
        lo, hi = float(np.min(v)), float(np.max(v))
        spread[name] = [lo, hi]
        # a table constant over the record is its value exactly, not a mean with rounding
        mean[name] = lo if lo == hi else float(np.mean(v))
        relative[name] = (hi - lo) / max(abs(mean[name]), TRUTH_MAGNITUDE_FLOOR)
    return mean, spread, relative


def engines() -> dict:
    """The sidecar's ``engines``: the total thrust's point of action (the mean of the
    thrusters' locations, m from the CG, body axes: the engines are alike and fly at the same
    throttle) and its inclination above body x (rad), from the XML."""
    root = _xml_root()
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
        raise FlightIDError(f"JSBSim model {MODEL}: the driver records thrust as the force along body x "
                            "and needs thrust lines along it (thruster pitch 0)")
    return {"thrust_position": [round(float(x), 9) + 0.0 for x in np.mean(places, axis=0)],
            "thrust_inclination": pitches[0]}


def surface_limits() -> dict[str, tuple[float, float]]:
    out = {}
    for act in _xml_root().iter("actuator"):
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
