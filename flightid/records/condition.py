"""Flight conditions: the records' (TAS, EAS, altitude, Mach, mass) beside those the truth and the
reference belong to, and the built-in ATTAS reference brought to the records' speed.

The ATTAS tables (:data:`flightid.aircraft.ATTAS_REFERENCE_DERIVATIVES`) are given at 160 and
250 kn, the speed scale both simulators schedule them on (equivalent airspeed; the paper's
indicated airspeed taken as equivalent). A built-in table compared against records flown elsewhere in that range is replaced
by the linear interpolation to the records' mean equivalent airspeed; outside it, the report
says that it compares different conditions.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..aircraft import ATTAS_REFERENCE_DERIVATIVES, attas_derivatives
from ..atmosphere import GAMMA_R, LAPSE, RHO0, T0
from .types import FlightRecord
from ..units import FT, KT

#: Speeds closer than this to a table's speed are that table's condition (kn EAS).
SAME_SPEED_KTS = 2.0
#: A record whose mean altitude is further than this from its truth's trim altitude left it (ft).
SAME_ALTITUDE_FT = 500.0


@dataclass
class Condition:
    """A flight condition; any field may be unknown (None)."""

    label: str
    tas_ms: float | None = None
    eas_kts: float | None = None
    eas_range: tuple[float, float] | None = None
    altitude_ft: float | None = None
    mach: float | None = None
    mass_kg: float | None = None


def _mean(rec: FlightRecord, channel: str) -> float | None:
    return float(np.mean(rec[channel])) if rec.has(channel) else None


def record_condition(rec: FlightRecord, label: str | None = None) -> Condition:
    """Mean TAS, EAS (with its range), altitude, Mach and the aircraft mass of a record."""
    c = Condition(label or f"record {rec.name}", tas_ms=_mean(rec, "V"), altitude_ft=None)
    h = _mean(rec, "h")
    c.altitude_ft = None if h is None else h / FT
    if rec.has("V", "rho"):
        eas = rec["V"] * np.sqrt(rec["rho"] / RHO0) / KT
        c.eas_kts, c.eas_range = float(np.mean(eas)), (float(np.min(eas)), float(np.max(eas)))
    if rec.has("mach"):
        c.mach = _mean(rec, "mach")
    elif c.tas_ms is not None and h is not None and h < 11000.0:
        c.mach = c.tas_ms / math.sqrt(GAMMA_R * (T0 - LAPSE * h))
    try:
        c.mass_kg = float(rec.aircraft.mass)
    except Exception:  # noqa: BLE001 - a record without usable constants just leaves the mass unknown
        c.mass_kg = None
    return c


def truth_condition(rec: FlightRecord) -> Condition | None:
    """The trim condition a simulated record's truth belongs to (its sidecar ``condition``)."""
    cond = rec.meta.get("condition")
    if "truth" not in rec.meta or not isinstance(cond, dict):
        return None
    num = {k: float(v) for k, v in cond.items() if isinstance(v, (int, float)) and not isinstance(v, bool)}
    mass = num.get("mass_kg")
    if mass is None:
        try:
            mass = float(rec.aircraft.mass)
        except Exception:  # noqa: BLE001
            mass = None
    return Condition(f"truth ({rec.name}: trim condition)", tas_ms=num.get("V"), eas_kts=num.get("speed_kts"),
                     altitude_ft=num.get("altitude_ft"), mach=num.get("mach"), mass_kg=mass)


def builtin_speed(values: dict | None) -> float | None:
    """The speed (kn) of the built-in ATTAS table these values are, or None."""
    if not values:
        return None
    for kts, table in ATTAS_REFERENCE_DERIVATIVES.items():
        if set(values) == set(table) and all(math.isclose(values[k], table[k], abs_tol=1e-12) for k in table):
            return kts
    return None


def mean_eas(conditions: list[Condition]) -> float | None:
    speeds = [c.eas_kts for c in conditions if c.eas_kts is not None]
    return float(np.mean(speeds)) if speeds else None


def reference_at_condition(values: dict | None, label: str, conditions: list[Condition],
                           aircraft: set[str]) -> tuple[dict | None, str, Condition | None, list[str]]:
    """The reference as the report uses it: (values, label, its condition, notes).

    A built-in ATTAS table is interpolated to the records' mean EAS where that lies within the
    tables (160-250 kn); otherwise the notes say that the conditions differ."""
    kts = builtin_speed(values)
    if kts is None:
        return values, label, None, (["The reference's flight condition is not known to the report: "
                                      "compare it with the records' above."] if values else [])
    ref_cond = Condition(f"reference: ATTAS {kts:g} kn table", eas_kts=kts)
    speed = mean_eas(conditions)
    if speed is None:
        return values, label, ref_cond, [f"The reference is the ATTAS {kts:g} kn table; the records' "
                                         "equivalent airspeed is not known (no V and rho)."]
    if aircraft and aircraft != {"attas"}:
        return values, label, ref_cond, [f"The reference is the ATTAS {kts:g} kn table, the records are of "
                                         f"{', '.join(sorted(aircraft))}: they compare different aircraft."]
    if abs(speed - kts) <= SAME_SPEED_KTS:
        return values, label, ref_cond, [f"The reference (ATTAS {kts:g} kn table) is at the records' speed "
                                         f"({speed:.1f} kn EAS)."]
    lo, hi = min(ATTAS_REFERENCE_DERIVATIVES), max(ATTAS_REFERENCE_DERIVATIVES)
    if not lo <= speed <= hi:
        return values, label, ref_cond, [f"The reference is the ATTAS {kts:g} kn table, the records flew at "
                                         f"{speed:.1f} kn EAS, outside the tables' {lo:g}-{hi:g} kn: this report "
                                         "compares different flight conditions."]
    ref_cond = Condition(f"reference: ATTAS tables interpolated to {speed:.1f} kn", eas_kts=speed)
    note = (f"The built-in reference (ATTAS {kts:g} kn table) is interpolated linearly between the {lo:g} and "
            f"{hi:g} kn tables to the records' mean equivalent airspeed, {speed:.1f} kn (the speed the tables "
            "are scheduled on; altitude, Mach and mass are not interpolated).")
    return attas_derivatives(speed), f"ATTAS tables at {speed:.0f} kn", ref_cond, [note]


def truth_notes(records: list[FlightRecord], conditions: list[Condition]) -> list[str]:
    """Where a simulated record's mean condition left the condition its truth belongs to.

    A sidecar with ``truth_spread`` states the truth along the record's own condition (the
    tables' mean over the record; derivatives that varied too much are in ``truth_withheld``):
    only the withheld names are noted. An older sidecar's truth belongs to the trim condition.
    """
    notes = []
    for rec, cond in zip(records, conditions):
        if "truth_spread" in rec.meta:
            withheld = rec.meta.get("truth_withheld") or []
            if withheld:
                notes.append(f"Record {rec.name}: no single true value for {', '.join(withheld)} (the tables "
                             "vary along the record's flight condition); those derivatives are not judged.")
            continue
        trim = truth_condition(rec)
        if trim is None:
            continue
        gone = []
        if None not in (trim.eas_kts, cond.eas_kts) and abs(cond.eas_kts - trim.eas_kts) > SAME_SPEED_KTS:
            gone.append(f"{cond.eas_kts:.1f} kn EAS against {trim.eas_kts:.1f} kn")
        if None not in (trim.altitude_ft, cond.altitude_ft) and abs(cond.altitude_ft - trim.altitude_ft) > SAME_ALTITUDE_FT:
            gone.append(f"{cond.altitude_ft:,.0f} ft against {trim.altitude_ft:,.0f} ft")
        if gone:
            notes.append(f"Record {rec.name} flew away from the trim condition its truth belongs to ("
                         + "; ".join(gone) + "): its errors against the truth include that change of condition.")
    return notes
