"""Import of the DLR ATTAS 45-channel flight records (Jategaonkar, *Flight Vehicle System
Identification*, supplementary data) into the data contract: the ``.mat`` files (one array) and
the ``.asc`` text files of the quasi-steady stall (the same 45 columns, whitespace-separated,
with or without a header naming them and their units, :mod:`.attas_text`).

Units to SI and radians; aileron da = (DAIL_R - DAIL_L) / 2 and rudder dr = DRUD, whose signs
agree with the contract (checked on fAttasAilRud1: the roll acceleration answers da with
Cl_da < 0, the yaw acceleration answers dr with Cn_dr < 0); HQNH ft -> h in m. The sidecar
gets the ATTAS constants with the aerodynamic centre as moment reference point and the
accelerometer and nose-boom positions, the engines' thrust line (``engines``: the total thrust
FN_L + FN_R, in N, acts between the two engines) and ``condition.latitude_deg``/``longitude_deg``
(the record's mean PHLAT/LALON). The "...CG" accelerations and flow channels are taken
as measured at those sensor positions, as the source's own processing treats them; the
data-compatibility check (``flightid reconstruct``) transfers them to the CG.
"""

from __future__ import annotations

import copy
from pathlib import Path

import numpy as np
import pandas as pd

from ..aircraft import ATTAS, ATTAS_GEOMETRY
from ..errors import FlightIDError
from ..records import FlightRecord
from ..units import DEG, FT
from ..records.kinematic_units import diagnose
from .attas_text import ATTAS_COLUMNS, is_attas_text, read_attas_text
from .sources import load_mat

#: Contract channel -> (function of the named columns), all in SI units and radians.
CHANNEL_MAP = {
    "t": lambda c: c["T"],
    "V": lambda c: c["VTASCG"],
    "alpha": lambda c: c["ALCG"] * DEG,
    "beta": lambda c: c["BECG"] * DEG,
    "p": lambda c: c["PRGX"] * DEG,
    "q": lambda c: c["QRGY"] * DEG,
    "r": lambda c: c["RRGZ"] * DEG,
    "pdot": lambda c: c["PDOT"] * DEG,
    "qdot": lambda c: c["QDOT"] * DEG,
    "rdot": lambda c: c["RDOT"] * DEG,
    "phi": lambda c: c["PHI"] * DEG,
    "theta": lambda c: c["THE"] * DEG,
    "psi": lambda c: c["PSI"] * DEG,
    "ax": lambda c: c["AXCG"],
    "ay": lambda c: c["AYCG"],
    "az": lambda c: c["AZCG"],
    "da": lambda c: 0.5 * (c["DAIL_R"] - c["DAIL_L"]) * DEG,
    "dr": lambda c: c["DRUD"] * DEG,
    "de": lambda c: c["DELV"] * DEG,
    "rho": lambda c: c["RHO"],
    "h": lambda c: c["HQNH"] * FT,
    # Extras beyond the contract, kept for the engineer (SI): Mach number and total thrust.
    "mach": lambda c: c["MACH"],
    "thrust": lambda c: c["FN_L"] + c["FN_R"],
    # The horizontal stabiliser's trim angle: the stall fit flies only where it is steady.
    "ih": lambda c: c["IHTRM"] * DEG,
}

#: The total thrust's line: the source gives one engine at (-1.343, 2.990, -0.652) m from the
#: CG; the two engines are mirror images, so FN_L + FN_R acts at y = 0 (their yawing moments
#: cancel only as far as FN_L and FN_R agree). No engine inclination is given: 0.
ENGINES = {"thrust_position": [ATTAS_GEOMETRY["engine_position"][0], 0.0, ATTAS_GEOMETRY["engine_position"][2]],
           "thrust_inclination": 0.0}

CG_ASSUMPTION = (
    "accelerations AXCG/AYCG/AZCG taken as measured at the accelerometer (sensors.accel_position) and "
    "ALCG/BECG/VTASCG at the nose boom (sensors.flow_position), as the source's own processing treats "
    "them despite their names; `flightid reconstruct` transfers them to the CG"
)


def _load_matrix(path: Path) -> np.ndarray:
    arrays = {k: v for k, v in load_mat(path).items() if isinstance(v, np.ndarray)}
    cands = [v for k, v in arrays.items() if v.ndim == 2 and v.shape[1] == len(ATTAS_COLUMNS)]
    if path.stem in arrays and arrays[path.stem].ndim == 2 and arrays[path.stem].shape[1] == len(ATTAS_COLUMNS):
        mat = arrays[path.stem]
    elif len(cands) == 1:
        mat = cands[0]
    else:
        shapes = ", ".join(f"{k} {v.shape}" for k, v in arrays.items()) or "none"
        raise FlightIDError(f"{path.name}: expected one array of shape (samples, {len(ATTAS_COLUMNS)}) "
                            f"(the ATTAS 45-channel format); found {shapes}")
    if not np.issubdtype(mat.dtype, np.number):
        raise FlightIDError(f"{path.name}: the data array is not numeric")
    return np.asarray(mat, dtype=float)


def read_attas(path: str | Path) -> FlightRecord:
    """The whole file (``.mat``, or ``.asc`` text) as one record (not yet split at time jumps,
    not checked)."""
    path = Path(path)
    if not is_attas_text(path):
        return attas_record(_load_matrix(path), path, "")
    records = [attas_record(mat, path, note) for mat, note in read_attas_text(path)]
    # the first reading the kinematics accept; none: the first, which the record's check then refuses by name
    return next((r for r in records if not diagnose(r.data).refuses), records[0])


def attas_record(mat: np.ndarray, path: Path, note: str) -> FlightRecord:
    """The record of a (samples, 45) array in the ``.mat`` files' units; ``note`` says how a
    text file's columns were brought to those units."""
    cols = {name: mat[:, i] for i, name in enumerate(ATTAS_COLUMNS)}
    data = pd.DataFrame({ch: np.asarray(f(cols), dtype=float) for ch, f in CHANNEL_MAP.items()})
    aircraft = ATTAS.to_dict()
    aircraft["moment_reference"] = list(ATTAS_GEOMETRY["aerodynamic_centre"])
    meta = {
        "aircraft": aircraft,
        "sensors": {"accel_position": list(ATTAS_GEOMETRY["accel_position"]),
                    "flow_position": list(ATTAS_GEOMETRY["flow_position"])},
        "engines": copy.deepcopy(ENGINES),
        "source": f"ATTAS flight record {path.name} (Jategaonkar, Flight Vehicle System Identification); "
                  f"{CG_ASSUMPTION}",
        # Where the flight was: the flight-path reconstruction's normal gravity needs the latitude.
        "condition": {"latitude_deg": float(np.mean(cols["PHLAT"])), "longitude_deg": float(np.mean(cols["LALON"]))},
        "import": {"file": str(path), "format": "attas",
                   "conversions": "deg -> rad, deg/s -> rad/s, deg/s^2 -> rad/s^2, HQNH ft -> h m; "
                                  "da = (DAIL_R - DAIL_L)/2, dr = DRUD, de = DELV; ih = IHTRM; mach = MACH; "
                                  "thrust = FN_L + FN_R (N)" + (f"; {note}" if note else ""),
                   "sensor_assumption": CG_ASSUMPTION},
    }
    return FlightRecord(data, meta, path.stem)
