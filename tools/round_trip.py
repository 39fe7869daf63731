"""The round trip: identified models exported to JSBSim and flown on a different manoeuvre,
judged by the Part 60 tests (flightid.proof_of_match). Writes docs/studies/round_trip.md.

    python3 tools/round_trip.py [--methods ls,oem,fem,delta-refined] [--no-real] [--no-mapped] [-o FILE] [--smoke]

Simulated case: the JSBSim ATTAS at 160 kn EAS, 16,000 ft flies the estimation manoeuvres
(``case5``: aileron then rudder 3-2-1-1; ``elv3211``: elevator 3-2-1-1) through the default
sensor errors (seeds 1, 2); the flight-path reconstruction corrects them; each method
estimates both axes from the corrected records; each estimate is exported
(``flightid.export``, the derivatives it does not determine from the base ATTAS) and flown on
two other manoeuvres of the same aircraft and condition that no estimate saw (``combined``:
elevator, aileron, rudder 3-2-1-1s and 32 s of free flight, 60 s; ``elvpulse``: a 2 s elevator
pulse and a minute of phugoid), recorded without sensor errors. The first row is the JSBSim
ATTAS itself (the true model: it must pass every supported test).

Real case (``../shared/reference/attas/`` beside the repository; skipped with a note when it is
absent): fAttasAilRud1's aileron part (t = 50.08-80.04 s) and rudder part (110.16-140.16 s) and
fAttasElv1, reconstructed together as tools/configs/attas_ailrud1.toml does; the model from
the aileron part and fAttasElv1 is flown on the rudder part and the model from the rudder part
and fAttasElv1 on the aileron part. The JSBSim ATTAS flown on them is the baseline row. There is
no second elevator record, so no longitudinal round trip on real data.

Mapped case (an aircraft none of flightid's models is, through the import path an HFB-320
data set would take): the independent 6-DOF transport's manoeuvres written as a CSV file in
engineering units and imported through a column map (:func:`mapped_records`).

``--smoke``: ls only, the simulated case without sensor errors, one proof manoeuvre, no real
data, nothing written unless ``-o`` names a file.

Not a :mod:`flightid.campaign`: each row is an estimate exported and flown on other records,
which a campaign's table (one data reduction per run against its truth) does not hold.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import pandas as pd

from flightid import export, proof_of_match
from flightid.estimators import make_estimator
from flightid.importers import import_file
from flightid.importers.column_map import UNITS
from flightid.manoeuvres import preset
from flightid.proof import TESTS
from flightid.reconstruction import FlightPathReconstruction
from flightid.sensors import apply_sensors
from flightid.simulation import simulate
from flightid.simulation.independent.transport import transport_record

REPO = Path(__file__).resolve().parents[1]
ATTAS_DIR = REPO.parent / "shared" / "reference" / "attas"
TRUE_MODEL = REPO / "aircraft" / "ATTAS"
DEFAULT_OUTPUT = REPO / "docs" / "studies" / "round_trip.md"
METHODS = ("ls", "oem", "fem", "delta-refined")
CONDITION = {"speed_kts": 160.0, "altitude_ft": 16000.0}


def simulated_records(smoke: bool):
    """(records to estimate from, as the estimators see them; records to prove on)."""
    est = [simulate(preset("case5"), "jsbsim", **CONDITION), simulate(preset("elv3211"), "jsbsim", **CONDITION)]
    if not smoke:
        est = [apply_sensors(r, "default", seed=k + 1) for k, r in enumerate(est)]
        est = FlightPathReconstruction().fit(est).records
    proof = [simulate(preset("combined"), "jsbsim", duration=60.0, noise_pct=0, **CONDITION)]
    if not smoke:
        proof.append(simulate(preset("elvpulse"), "jsbsim", noise_pct=0, **CONDITION))
    return est, proof


def real_records():
    """The reconstructed fAttasAilRud1 aileron and rudder parts and fAttasElv1."""
    ail = import_file(ATTAS_DIR / "fAttasAilRud1.mat", start=50.08, end=80.04)
    rud = import_file(ATTAS_DIR / "fAttasAilRud1.mat", start=110.16, end=140.16)
    elv = import_file(ATTAS_DIR / "fAttasElv1.mat")
    recs = [elv[0], ail[0], rud[0]]
    recs[1].name, recs[2].name, recs[0].name = "ailrud1_1", "ailrud1_2", "elv1"
    fpr = FlightPathReconstruction(estimate_delays=True, min_delay=-0.2).fit(recs)
    elv1, ail1, rud1 = fpr.records
    return elv1, ail1, rud1


#: The foreign file's columns: contract channel -> (column, unit) (a flight-test CSV in
#: engineering units, as an HFB-320 data set comes).
FOREIGN = {"t": ("TIME", "s"), "V": ("TAS_KT", "kt"), "alpha": ("AOA", "deg"), "beta": ("AOS", "deg"),
           "p": ("P", "deg/s"), "q": ("Q", "deg/s"), "r": ("R", "deg/s"), "phi": ("PHI", "deg"),
           "theta": ("THETA", "deg"), "psi": ("PSI", "deg"), "ax": ("AX", "g"), "ay": ("AY", "g"),
           "az": ("AZ", "g"), "pdot": ("PDOT", "deg/s^2"), "qdot": ("QDOT", "deg/s^2"), "rdot": ("RDOT", "deg/s^2"),
           "da": ("AIL", "deg"), "dr": ("RUD", "deg"), "de": ("ELV", "deg"), "h": ("ALT", "ft"),
           "rho": ("RHO", "kg/m^3"), "thrust": ("FN", "lbf")}


def mapped_records(folder: Path):
    """The independent 6-DOF transport's lateral, longitudinal and combined manoeuvres (its own
    equations and aircraft, 1 % noise) written as foreign CSV files in engineering units and
    imported back through a column map: (records to estimate from, records to prove on, the
    true derivatives). Not
    reconstructed: the longitudinal manoeuvre's lateral channels are constant, which the
    reconstruction refuses; the estimators and the playback take the sensor positions."""
    out = {}
    for k, manoeuvre in enumerate(("lateral", "longitudinal", "combined")):
        rec = transport_record(manoeuvre, duration=60.0 if manoeuvre == "combined" else None, noise_pct=1.0, seed=k)
        table = pd.DataFrame({col: rec[ch] / UNITS[unit][1] for ch, (col, unit) in FOREIGN.items()})
        path = folder / f"transport_{manoeuvre}.csv"
        table.to_csv(path, index=False)
        cmap = {"columns": {ch: {"column": col, "unit": unit} for ch, (col, unit) in FOREIGN.items()},
                "aircraft": rec.meta["aircraft"], "sensors": rec.meta["sensors"], "engines": rec.meta["engines"],
                "source": f"independent transport, {manoeuvre}, as a foreign CSV", "name": f"transport_{manoeuvre}"}
        (folder / "map.json").write_text(json.dumps(cmap))
        out[manoeuvre] = import_file(path, column_map=folder / "map.json")[0]
    truth = transport_record("combined", duration=1.0).meta["truth"]  # the import keeps no truth
    return [out["lateral"], out["longitudinal"]], [out["combined"]], truth


def round_trip(methods, fit_records, proof_records, work: Path, tag: str) -> list[dict]:
    """Per method a row: the estimate from ``fit_records`` exported and flown on ``proof_records``."""
    rows = []
    for m in methods:
        t0 = time.perf_counter()
        est = make_estimator(m).fit(fit_records)
        t1 = time.perf_counter()
        model = export(est, work / f"{tag}_{m}", base="ATTAS", records=fit_records, force=True)
        t2 = time.perf_counter()
        rows.append(_row(m, proof_of_match(model.root, proof_records), t1 - t0, t2 - t1))
        rows[-1]["estimate"] = est
    return rows


#: The derivatives that mainly set the tests (part60.TESTS' "derivatives"), shown per estimate.
BEHIND = ("Cl_p", "Cl_da", "Cn_beta", "Cn_r", "Cl_beta", "Cm_alpha", "Cm_q")


def derivative_lines(rows: list[dict], truth: dict | None) -> list[str]:
    """Each estimate's value (std) of the derivatives behind the tests; the truth where known."""
    out = ["| model | " + " | ".join(BEHIND) + " |", "|---|" + "---|" * len(BEHIND)]
    if truth:
        out.append("| truth | " + " | ".join(f"{truth[n]:+.3f}" if n in truth else "–" for n in BEHIND) + " |")
    for r in rows:
        est = r.get("estimate")
        if est is None:
            continue
        cells = []
        for n in BEHIND:
            p = est.parameters.get(n)
            if p is None:
                cells.append("base")
            else:
                std = f" ({p['std']:.3f})" if p.get("std") is not None else ""
                cells.append(f"{p['value']:+.3f}{std}" + ("" if p.get("identifiable", True) else " n/i"))
        out.append(f"| {r['label']} | " + " | ".join(cells) + " |")
    return out


def _row(label: str, result, t_est: float, t_export: float) -> dict:
    cells = {}
    for rec, results in result.tests.items():
        for r in results:
            cells[(rec, r.test)] = (f"{'PASS' if r.passed else 'FAIL'} {r.margin:+.2f}" if r.supported else "n/s")
    fails = [f"{rec} {r.test}: {r.explanation()}" for rec, rs in result.tests.items() for r in rs
             if r.supported and not r.passed]
    dr = {rec: m["Dutch roll"] for rec, m in result.modes.items()}
    return {"label": label, "cells": cells, "fails": fails, "timing": (t_est, t_export, result.timing_s),
            "dutch_roll": dr}


def table(rows: list[dict]) -> list[str]:
    keys = list(dict.fromkeys(k for r in rows for k in r["cells"]))
    cols = [k for k in keys if any(r["cells"].get(k, "n/s") not in ("n/s", "–") for r in rows)]
    head = "| model | " + " | ".join(f"{rec}: {t}" for rec, t in cols) + " | estimate s | export s | proof s |"
    out = [head, "|" + "---|" * (len(cols) + 4)]
    for r in rows:
        te, tx, tp = r["timing"]
        out.append(f"| {r['label']} | " + " | ".join(r["cells"].get(k, "–") for k in cols) +
                   f" | {te:.1f} | {tx:.2f} | {tp:.2f} |")
    return out


def dutch_roll_lines(rows: list[dict]) -> list[str]:
    out = ["| model | record | record period s | model period s | record ζ | model ζ |", "|---|---|---|---|---|---|"]
    for r in rows:
        for rec, m in r["dutch_roll"].items():
            z, y = m["record"], m["model"]
            if z is None or not z.supported:
                continue
            out.append(f"| {r['label']} | {rec} | {z.period:.2f} | {y.period:.2f} | {z.damping_ratio:.3f} | "
                       f"{y.damping_ratio:.3f} |" if y else f"| {r['label']} | {rec} | {z.period:.2f} | – | "
                                                              f"{z.damping_ratio:.3f} | – |")
    return out


def section(title: str, intro: str, rows: list[dict], truth: dict | None = None) -> list[str]:
    tests = "; ".join(f"{k}: {v['title']} ({v['entry']})" for k, v in TESTS.items())
    lines = [f"## {title}", "", intro, ""] + table(rows) + ["", f"Tests: {tests}.", "",
                                                            "Dutch roll of record and model:", ""]
    lines += dutch_roll_lines(rows) + ["", "The derivatives behind the tests, each estimate's value (its std; "
                                            "base: taken from the base ATTAS; n/i: marked not identifiable):", ""]
    lines += derivative_lines(rows, truth) + [""]
    fails = [f"- {r['label']}: {f}" for r in rows for f in r["fails"]]
    return lines + (["Failures explained:", ""] + fails + [""] if fails else [])


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--methods", default=",".join(METHODS), help="methods, comma-separated")
    ap.add_argument("--no-real", action="store_true", help="leave out the real ATTAS flights")
    ap.add_argument("--no-mapped", action="store_true", help="leave out the transport imported through a CSV map")
    ap.add_argument("-o", "--output", default=None, help=f"study file (default {DEFAULT_OUTPUT}; --smoke: none)")
    ap.add_argument("--smoke", action="store_true", help="smallest case: ls, no sensor errors, no real data")
    a = ap.parse_args(argv)
    methods = ["ls"] if a.smoke else [m.strip() for m in a.methods.split(",") if m.strip()]
    started = time.perf_counter()
    lines = ["# Round trip: identified models exported to JSBSim and flown on another manoeuvre", "",
             "Regenerated by:", "", "```", "python tools/round_trip.py", "```", "",
             "Timings are wall seconds on 2 cores shared with other work. Cells: PASS/FAIL and the margin "
             "(1 - error/tolerance of the test's worst criterion, 14 CFR Part 60 Appendix A Table A2A); "
             "n/s: the record does not support the test; –: not flown on that record.", ""]
    with tempfile.TemporaryDirectory() as tmp:
        fit, proof = simulated_records(a.smoke)
        rows = [_row("JSBSim ATTAS (true model)", proof_of_match(TRUE_MODEL, proof), 0.0, 0.0)]
        rows += round_trip(methods, fit, proof, Path(tmp), "sim")
        lines += section("Simulated: JSBSim ATTAS, 160 kn, 16,000 ft", "Estimated from case5 and elv3211 "
                         "(default sensor errors, reconstructed); flown on combined (60 s) and elvpulse.", rows,
                         proof[0].meta.get("truth"))
        if not a.smoke and not a.no_real:
            if ATTAS_DIR.is_dir():
                elv1, ail1, rud1 = real_records()
                real = [_row("JSBSim ATTAS (the simulator's model)", proof_of_match(TRUE_MODEL, [ail1, rud1]), 0, 0)]
                for fit_rec, proof_rec in ((ail1, rud1), (rud1, ail1)):
                    for r in round_trip(methods, [fit_rec, elv1], [proof_rec], Path(tmp), fit_rec.name):
                        r["label"] += f" (from {fit_rec.name} + elv1)"
                        real.append(r)
                lines += section("Real ATTAS flights", "Models from one part of fAttasAilRud1 (with fAttasElv1 "
                                 "for the longitudinal axis) flown on the other part, reconstructed records.", real)
            else:
                lines += [f"(real ATTAS records not found at {ATTAS_DIR}: left out)", ""]
        if not a.smoke and not a.no_mapped:
            fit, proof, truth = mapped_records(Path(tmp))
            rows = round_trip(methods, fit, proof, Path(tmp), "transport")
            lines += section("An aircraft through a CSV map: the independent transport", "The 6-DOF twin-turboprop "
                             "of flightid.simulation.independent.transport (its own equations, nose-boom vanes, "
                             "actuators; not the ATTAS), written as a foreign CSV in knots, degrees, g, feet and "
                             "lbf, imported through a column map (not reconstructed); estimated from its lateral and "
                             "longitudinal manoeuvres, exported (the base ATTAS supplies only what an estimate "
                             "does not determine; mass, inertia and geometry are the transport's) and flown on its "
                             "combined manoeuvre (60 s).", rows, truth)
    lines.append(f"Total {time.perf_counter() - started:.0f} s.")
    text = "\n".join(lines) + "\n"
    print(text)
    out = a.output if a.output is not None else (None if a.smoke else DEFAULT_OUTPUT)
    if out is not None:
        Path(out).parent.mkdir(parents=True, exist_ok=True)
        Path(out).write_text(text)
        print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
