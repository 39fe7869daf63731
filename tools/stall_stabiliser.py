"""The stabiliser as an input of the flown stall model (docs/studies/stall.md, "The stabiliser as an
input: the whole record"): a simulated stall with a known Cm_ih, the sign and unit checks of ih,
and fAttas_qst01 flown whole with ih against the steady-stabiliser cut, on the record and its cuts.

    python3 tools/stall_stabiliser.py [--smoke]

Records:
- the independent longitudinal simulator (its own equations) with the stall of tools/stall_study.py
  and a stabiliser (CL_ih 0.35, Cm_ih -2.6 per rad) trimmed 0.86 deg nose-up over 5-7 s during a
  slow pull through the stall and back at 14-16 s; 90 m/s, 20 s at 25 Hz, 1 % noise (seed 1). Fitted
  with the defaults (ih an input, two stages), with ``stabiliser="cut"`` (the steady stretch only,
  no ih) and in one stage (``separation="free"``); then with ih's sign flipped (Cm_ih's sign and the
  warning) and ih in degrees (the one-line error);
- fAttas_qst01.asc from ../shared/reference/attas (when present) and its cuts of
  tools/stall_second_flight.py (each written as an .asc file and imported), with that tool's
  options (``segments=23.5``, the pitch gyro's bias): ih an input and the records flown whole (the
  default), ``stabiliser="cut"`` (the earlier default), the whole record without ih
  (``stabiliser_band=None``), and in one stage (from the equation-error start, and from the
  two-stage fit's values); the defaults rule on two stages or one: the simulated record above and
  the JSBSim ATTAS qstall (160 kn, 1 % noise, seed 1) against their truths, fAttas_qst01 fitted on
  0-100 s and flown on the held-out 100-120 s.

Printed: parameter tables with stds (z against the truth where known), Theil's U and R^2 per output
of every run, which parameters stage 2 held, the trim relation of the record (de regressed on 1,
alpha, ih: d de/d ih at fixed alpha, against -Cm_ih/Cm_de of the fit), wall and CPU seconds of
each fit and the load average.

``--smoke``: the simulated record with the defaults only.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

from flightid.errors import FlightIDError
from flightid.estimators.output_error import OutputError
from flightid.importers import import_file
from flightid.noise import add_noise
from flightid.simulation.independent import longitudinal as L
from flightid.validation import validate
from stall_second_flight import ATTAS, ATTAS_OPTIONS, attas_flights

STALL = {"a1": 25.0, "alpha_star": 0.20, "tau1": 0.3, "tau2": 0.4, "CD_sep": 0.05, "Cm_sep": -0.06}
STABILISER = {"CL_ih": 0.35, "Cm_ih": -2.6}
OUTPUTS = ("V", "alpha", "q", "theta", "ax", "az", "qdot", "h")
#: The parameters of the tables, in order.
SHOWN = ("CL_0", "CL_alpha", "CL_q", "CL_de", "CL_ih", "CD_0", "CD_alpha", "CD_alpha2", "CD_de", "Cm_0", "Cm_alpha",
         "Cm_q", "Cm_de", "Cm_ih", "CD_sep", "Cm_sep", "x_a1", "x_alpha_star", "x_tau1", "x_tau2")


def simulated(sign: float = 1.0, unit: float = 1.0):
    """The simulated stall with a stabiliser trim; ``sign``, ``unit`` applied to the recorded ih only."""
    top, pull = 14.0, 0.06
    a = L.elevator_3211(unit=0.6, amplitude=-0.03, start=0.5)
    b = L.elevator_3211(unit=0.6, amplitude=-0.02, start=top - 5.0)

    def de(t):
        return -pull * min(max((t - 4) / 4, 0), 1) + pull * min(max((t - top) / 2, 0), 1) + a(t) + b(t)

    def ih(t):
        return -0.015 * min(max((t - 5.0) / 2.0, 0.0), 1.0) + 0.015 * min(max((t - top) / 2.0, 0.0), 1.0)

    rec = L.independent_longitudinal_record(inputs=de, duration=top + 6.0, V=90.0, stall=STALL, name="ih-stall",
                                            stabiliser={**STABILISER, "ih": ih})
    rec.data["ih"] = rec.data["ih"] * sign * unit
    return rec, add_noise(rec, 1.0, seed=1, channels=OUTPUTS)


def fit(rec, **options):
    """(estimate, wall s, CPU s)."""
    t0, c0 = time.perf_counter(), time.process_time()
    est = OutputError(model="kirchhoff", axis="longitudinal", **options).fit(rec)
    return est, time.perf_counter() - t0, time.process_time() - c0


def describe(label: str, est, wall: float, cpu: float) -> str:
    d = est.diagnostics
    held = list((d.get("stall_stages") or {}).get("held", {}))
    windows = (d.get("stall_stages") or {}).get("windows") or []
    flown = f"flown {windows[0]['window'][0]:g}-{windows[0]['window'][1]:g} s" if windows else "flown whole"
    return (f"- {label}: {d.get('samples', '?')} samples, {wall:.1f} s wall, {cpu:.1f} s CPU, {d.get('iterations')} "
            f"iterations, converged {d.get('converged')}; {flown}; held: {', '.join(held) or 'none'}")


def print_parameters(ests: dict, truth: dict | None = None) -> None:
    labels = list(ests)
    head = "| parameter | " + " | ".join(labels) + (" | truth | z |" if truth else " |")
    print(head)
    print("|" + " --- |" * (head.count("|") - 1))
    for p in SHOWN:
        cells = []
        for lab in labels:
            v = ests[lab].parameters.get(p)
            if v is None:
                cells.append("-")
                continue
            std = v.get("std")
            mark = " (held)" if v.get("held") else " (fixed)" if v.get("fixed") else ""
            cells.append(f"{v['value']:.4g} +- {std:.3g}{mark}" if std else f"{v['value']:.4g}{mark}")
        row = f"| {p} | " + " | ".join(cells)
        if truth:
            v = ests[labels[0]].parameters.get(p)
            z = (v["value"] - truth[p]) / v["std"] if v and v.get("std") and p in truth else float("nan")
            row += f" | {truth.get(p, float('nan')):.4g} | {z:+.2f}"
        print(row + " |")


def print_fit(ests: dict) -> None:
    print("| run | " + " | ".join(f"{o} U / R^2" for o in OUTPUTS) + " |")
    print("|" + " --- |" * (len(OUTPUTS) + 1))
    for lab, est in ests.items():
        f = est.diagnostics.get("outputs_fit", {})
        print(f"| {lab} | " + " | ".join(f"{f[o]['theil_u']:.4f} / {f[o]['R2']:.3f}" if o in f else "-"
                                         for o in OUTPUTS) + " |")


def simulated_part(smoke: bool) -> None:
    print("\n## Simulated stall with a known stabiliser\n")
    rec, noisy = simulated()
    print(f"x down to {rec['x'].min():.3f}; ih {np.degrees(rec['ih'].min()):.2f} to {np.degrees(rec['ih'].max()):.2f} "
          "deg\n")
    runs = {"defaults": fit(noisy)}
    if not smoke:
        runs["cut"] = fit(noisy, stabiliser="cut")
        runs["one stage"] = fit(noisy, separation="free")
    for lab, (est, wall, cpu) in runs.items():
        print(describe(lab, est, wall, cpu))
    print()
    ests = {lab: r[0] for lab, r in runs.items()}
    print_parameters(ests, rec.meta["truth"])
    print()
    print_fit(ests)
    if smoke:
        return
    print("\nSign and unit of ih:\n")
    est = fit(simulated(sign=-1.0)[1])[0]
    v = est.parameters["Cm_ih"]
    named = [w for w in est.warnings if "Cm_ih" in w and "sign" in w]
    print(f"- ih of the wrong sign: Cm_ih {v['value']:+.4g} +- {v['std']:.3g}; warning: {named[0] if named else 'none'}")
    try:
        fit(simulated(unit=np.degrees(1.0))[1])
        print("- ih in degrees: no error")
    except FlightIDError as exc:
        print(f"- ih in degrees: {exc}")


def trim_relation(rec, est) -> None:
    a, ih, de = rec["alpha"], rec["ih"], rec["de"]
    b = np.linalg.lstsq(np.column_stack([np.ones_like(a), a, ih]), de, rcond=None)[0]
    p = est.parameters
    print(f"\nTrim relation of {rec.name}: de = {b[0]:.4f} {b[1]:+.4f} alpha {b[2]:+.4f} ih (least squares), so "
          f"d de/d ih = {b[2]:.3f} at fixed alpha; the fit's -Cm_ih/Cm_de = "
          f"{-p['Cm_ih']['value'] / p['Cm_de']['value']:.3f}")


def attas_part() -> None:
    print("\n## fAttas_qst01: the whole record with ih, and the cut without\n")
    with tempfile.TemporaryDirectory() as tmp:
        recs = attas_flights(Path(tmp))
    q = recs["qst01"]
    runs = {"whole, ih (default)": fit(q, **ATTAS_OPTIONS), "steady cut, no ih": fit(q, **ATTAS_OPTIONS, stabiliser="cut"),
            "whole, no ih": fit(q, **ATTAS_OPTIONS, stabiliser_band=None),
            "whole, ih, one stage": fit(q, **ATTAS_OPTIONS, separation="free")}
    start = {p: v["value"] for p, v in runs["whole, ih (default)"][0].parameters.items()}
    runs["whole, ih, one stage from the default's values"] = fit(q, **ATTAS_OPTIONS, separation="free", start=start)
    for lab, (est, wall, cpu) in runs.items():
        print(describe(lab, est, wall, cpu))
    print(f"\nload average (1, 5, 15 min) after these fits: {', '.join(f'{x:.1f}' for x in os.getloadavg())}\n")
    ests = {lab: r[0] for lab, r in runs.items()}
    print_parameters({k: ests[k] for k in ("whole, ih (default)", "steady cut, no ih", "whole, no ih")})
    print()
    print_fit(ests)
    print()
    print_parameters({k: ests[k] for k in ("whole, ih, one stage", "whole, ih, one stage from the default's values")})
    trim_relation(q, ests["whole, ih (default)"])
    print("\n### The cuts of fAttas_qst01, with ih and cut\n")
    cuts = {}
    for lab in (k for k in recs if k != "qst01"):
        cuts[f"{lab}, ih (default)"] = fit(recs[lab], **ATTAS_OPTIONS)
        cuts[f"{lab}, steady cut, no ih"] = fit(recs[lab], **ATTAS_OPTIONS, stabiliser="cut")
    for lab, (est, wall, cpu) in cuts.items():
        print(describe(lab, est, wall, cpu))
    print()
    print_parameters({lab: r[0] for lab, r in cuts.items()})
    print()
    print_fit({lab: r[0] for lab, r in cuts.items()})
    held_or_free(recs)


def worst_z(est, truth: dict) -> tuple[float, str]:
    """The largest |error| / std over the parameters with a truth (held ones with their held std)."""
    zs = {p: abs(v["value"] - truth[p]) / v["std"] for p, v in est.parameters.items() if p in truth and v.get("std")}
    p = max(zs, key=zs.get)
    return zs[p], p


def held_or_free(recs: dict) -> None:
    """The defaults rule on the separation's choice: the two-stage default against one stage
    (``separation="free"``) on the simulated rows with a truth and on fAttas_qst01, fitted on
    0-100 s and flown on its held-out 100-120 s."""
    from flightid.manoeuvres import preset  # deferred: JSBSim is heavy and the smoke case does not fly it
    from flightid.simulation.jsbsim import simulate_jsbsim

    print("\n### Two stages or one: the defaults rule\n")
    rec, noisy = simulated()
    jsb = simulate_jsbsim(preset("qstall"), 160.0, stall=True)
    rows = {"independent, stabiliser trimmed": (rec.meta["truth"], noisy),
            "JSBSim qstall 160 kn": (jsb.meta["truth"], add_noise(jsb, 1.0, seed=1, channels=OUTPUTS))}
    print("| row | two stages: largest z | held | one stage: largest z |")
    print("| --- | --- | --- | --- |")
    for lab, (truth, r) in rows.items():
        two, one = fit(r)[0], fit(r, separation="free")[0]
        held = ", ".join((two.diagnostics.get("stall_stages") or {}).get("held", {})) or "none"
        (z2, p2), (z1, p1) = worst_z(two, truth), worst_z(one, truth)
        print(f"| {lab} | {z2:.2f} ({p2}) | {held} | {z1:.2f} ({p1}) |")
    rows = np.loadtxt(ATTAS / "fAttas_qst01.asc")
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "qst01_100_120.asc"
        np.savetxt(path, rows[rows[:, 0] >= 100.0 - 1e-9], fmt="%.7g")
        late = import_file(path)[0]
    fits = {"two stages": fit(recs["first part"], **ATTAS_OPTIONS)[0],
            "one stage": fit(recs["first part"], **ATTAS_OPTIONS, separation="free")[0]}
    print("\nfAttas_qst01 fitted on 0-100 s (ih an input), flown on 100-120 s (held out; its own initial state):\n")
    table = validate(fits, [late]).table.set_index(["method", "output"])["theil_u"]
    print("| fit | CL_alpha | x_a1 | " + " | ".join(f"{o} U" for o in OUTPUTS) + " |")
    print("|" + " --- |" * (len(OUTPUTS) + 3))
    for lab, est in fits.items():
        p = est.parameters
        cells = " | ".join(f"{table[lab, o]:.4f}" if (lab, o) in table.index else "-" for o in OUTPUTS)
        print(f"| {lab} | {p['CL_alpha']['value']:.3g} +- {p['CL_alpha']['std']:.2g} | "
              f"{p['x_a1']['value']:.3g} +- {p['x_a1']['std']:.2g} | {cells} |")


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--smoke", action="store_true", help="the simulated record with the defaults only")
    a = ap.parse_args(argv)
    warnings.simplefilter("ignore")  # the estimators' warnings: the tables say what matters here
    simulated_part(a.smoke)
    if a.smoke:
        return
    if not (ATTAS / "fAttas_qst01.asc").exists():
        print(f"\n{ATTAS} not found: the ATTAS part is left out")
        return
    attas_part()


if __name__ == "__main__":
    main()
