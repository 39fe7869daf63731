"""The kinematic unit check (flightid.records.kinematic_units) on every generator and the real
ATTAS records: false alarms and how near one came on records whose units are right, and the
detection of each angle and rate channel put in degrees, made 57 times too small or given the
wrong sign.

Records: flightid's 3-DOF (case 1, 5, 7; case 2 at 5 % noise), the independent lateral and
longitudinal simulators (flightid.simulation.independent: noiseless, a gentle elevator input at
2 % noise, 10 % noise), the JSBSim ATTAS (elevator and case 5 at 160 kn, the combined manoeuvre at 180 kn with
5 % noise, light and moderate turbulence) and ../shared/reference/attas (both flights, when
present, and the quasi-steady stall fAttas_qst01.asc).

    python3 tools/unit_check_margins.py [-o DIR] [--smoke]

``--smoke``: the 3-DOF case 5 alone.

Printed (and with ``-o DIR`` written as good.csv and detection.csv): per good record whether
it is refused and the largest margin a wrong hypothesis reaches in a relation it explains
(refusal needs MIN_MARGIN); per record and channel in another unit, whether the magnitude
limits refuse it first, whether the kinematics name it (or another channel), and the margin.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import pandas as pd
from tables_out import write_tables

from flightid.manoeuvres import preset
from flightid.records import PLAUSIBLE_RADIANS
from flightid.records.kinematic_units import ANGULAR, RADIANS, diagnose
from flightid.simulation.lateral import simulate_lateral
from flightid.units import DEG

ATTAS = Path(__file__).resolve().parents[2] / "shared" / "reference" / "attas"


def records() -> dict:
    from flightid.importers import import_file
    from flightid.noise import add_noise
    from flightid.simulation.independent import lateral as il_lat
    from flightid.simulation.independent import longitudinal as il
    from flightid.simulation.jsbsim import simulate_jsbsim

    out = {f"3-DOF {c}": simulate_lateral(preset(c)) for c in ("case1", "case5", "case7")}
    out["3-DOF case2 5 %"] = simulate_lateral(preset("case2"), noise_pct=5.0, seed=2)
    aileron = il_lat.multistep((3, -2, 1, -1), 0.6, 0.03, 1.0, 0.1)
    rudder = il_lat.multistep((2, -1, -1, 2), 0.7, 0.03, 5.5, 0.1)
    out["independent lateral"] = il_lat.independent_record(
        il_lat.default_aircraft(), il_lat.default_derivatives(), lambda t: (aileron(t), rudder(t)),
        duration=15.0, dt=0.04, accel_position=[3.0, 0.4, -0.8], moment_reference=[0.6, 0.0, -0.3],
        pitch_rate_amplitude=0.01, name="testjet")
    out["independent longitudinal"] = il.independent_longitudinal_record()
    out["independent longitudinal gentle 2 %"] = add_noise(
        il.independent_longitudinal_record(inputs=il.elevator_3211(amplitude=-0.012)), 2.0, seed=1)
    out["independent longitudinal 10 %"] = add_noise(il.independent_longitudinal_record(), 10.0, seed=3)
    out["JSBSim elv3211 160 kn"] = simulate_jsbsim(preset("elv3211"), 160.0)
    out["JSBSim case5 160 kn"] = simulate_jsbsim(preset("case5"), 160.0)
    out["JSBSim combined 180 kn 5 %"] = simulate_jsbsim(preset("combined"), 180.0, noise_pct=5.0)
    out["JSBSim elv3211 light turbulence"] = simulate_jsbsim(preset("elv3211"), 160.0, turbulence="light")
    out["JSBSim case5 moderate turbulence"] = simulate_jsbsim(preset("case5"), 160.0, turbulence="moderate")
    for name in ("fAttasElv1", "fAttasAilRud1"):
        if (ATTAS / f"{name}.mat").exists():
            out.update({f"ATTAS {r.name}": r for r in import_file(ATTAS / f"{name}.mat")})
    if (ATTAS / "fAttas_qst01.asc").exists():
        out["ATTAS fAttas_qst01"] = attas_text_record(ATTAS / "fAttas_qst01.asc")
    return out


def attas_text_record(path: Path):
    """The quasi-steady stall (the 45 ATTAS columns as text) through the ATTAS importer's
    channel table (its heading is folded to 0-180 deg)."""
    from flightid.importers.attas import ATTAS_COLUMNS, CHANNEL_MAP
    from flightid.records import FlightRecord

    m = np.loadtxt(path)
    cols = {n: m[:, i] for i, n in enumerate(ATTAS_COLUMNS)}
    return FlightRecord(pd.DataFrame({ch: np.asarray(f(cols), float) for ch, f in CHANNEL_MAP.items()}),
                        {"aircraft": "ATTAS"}, path.stem)


def said(hyp) -> str:
    channels, scale = hyp
    if hyp == RADIANS:
        return "radians"
    return ("every angle" if len(channels) > 1 else channels[0]) + {DEG: " in deg", -1.0: " sign"}.get(scale, " x 1/57")


def good_rows(recs: dict) -> pd.DataFrame:
    rows = []
    for name, rec in recs.items():
        d = diagnose(rec.data)
        rows.append({"record": name, "relations": len(d.rms), "refused": d.refuses,
                     "largest wrong margin": round(d.largest_alternative_margin(), 2)})
    return pd.DataFrame(rows)


def detection_rows(recs: dict) -> pd.DataFrame:
    rows = []
    for mode, factor, scale in (("in degrees", 1 / DEG, DEG), ("57 times too small", DEG, 1 / DEG),
                                ("of the wrong sign", -1.0, -1.0)):
        for name, rec in recs.items():
            for ch in (c for c in ANGULAR if c in rec.data):
                data = rec.data.copy()
                data[ch] = data[ch] * factor
                d = diagnose(data)
                decided = d.decided(d.best)
                verdict = ("named" if d.best == ((ch,), scale) else f"other: {said(d.best)}") if decided else "-"
                too_big = scale == DEG and np.max(np.abs(data[ch])) > PLAUSIBLE_RADIANS.get(ch, np.inf)
                rows.append({"record": name, "channel": ch, "unit": mode, "moves": bool(np.ptp(rec[ch]) > 1e-6),
                             "magnitude refuses": bool(too_big), "kinematics": verdict,
                             "margin": round(max((d.margin(r, d.best) for r in decided), default=0.0), 1)})
    return pd.DataFrame(rows)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("-o", "--output", default=None, help="folder for good.csv and detection.csv")
    ap.add_argument("--smoke", action="store_true", help="the 3-DOF case 5 alone (a quick check of the tool)")
    args = ap.parse_args(argv)
    recs = {"3-DOF case5": simulate_lateral(preset("case5"))} if args.smoke else records()
    good, detection = good_rows(recs), detection_rows(recs)
    print(good.to_string(index=False))
    print()
    summary = detection.groupby(["unit", "kinematics", "magnitude refuses", "moves"]).size()
    print(summary.to_string())
    named = detection[detection["kinematics"] == "named"]
    print("\nsmallest margin named, per unit:", named.groupby("unit")["margin"].min().to_dict())
    write_tables(args.output, good=good, detection=detection)


if __name__ == "__main__":
    main()
