"""The stall workflow on a second flight (docs/studies/stall.md, "A second stall flight"):
identify the stall model on one flight, validate it on another (Theil's U per output), identify
the other and compare the two estimates' separation and lift slope.

    python3 tools/stall_second_flight.py [--smoke]

Pairs:
- the independent longitudinal simulator (its own equations, a known truth): flight one at
  90 m/s (seed 1; its stabiliser ``ih`` trimmed in the first 1.5 s, so the fit flies from
  there), flight two at 86 m/s with a smaller pull held 1 s longer (seed 2); 1 % noise; the
  truth's own validation beside the estimates';
- the JSBSim ATTAS with its stall on, the ``qstall`` preset from 160 kn (seed 1) and from
  150 kn (seed 2), 1 % noise;
- fAttas_qst01.asc (when ../shared/reference/attas is there) and second flights cut from it,
  each written as an ``.asc`` file with its own clock and imported as a user would: the second
  part (30-120 s, clock from 0), the first part (0-100 s), a shifted part (10-110 s, clock from 5).
  They overlap qst01, so their agreement is not that of independent flights: it is how much the
  answer moves with the stretch of the same flight.

Every flight is estimated by ``OutputError(model="kirchhoff", axis="longitudinal")`` with the
shipped options (the ATTAS: ``segments=23.5, biases=[ax, az, qdot, q]``; the simulated: the
defaults), and ``stabiliser="cut"`` where a stabiliser moves (flight one, the ATTAS flights): each
flown over its steady stabiliser, the model without ih, as before ih became an input (the
stabiliser as an input: tools/stall_stabiliser.py). Printed per pair: the seconds, which separation parameters stage 2 held, the four
parameters the check compares (x_alpha_star, x_a1, x_tau2, CL_alpha; and stage 1's CL_alpha, the
coefficient form's) with stds and their difference in combined stds, and Theil's U per output of
each estimate flown on the other flight.

``--smoke``: the independent pair only.
"""

from __future__ import annotations

import argparse
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

from flightid.estimators.output_error import OutputError
from flightid.importers import import_file
from flightid.models import kirchhoff as K
from flightid.noise import add_noise
from flightid.records import Estimate
from flightid.simulation.independent import longitudinal as L
from flightid.validation import validate

ATTAS = Path(__file__).resolve().parents[2] / "shared" / "reference" / "attas"
STALL = {"a1": 25.0, "alpha_star": 0.20, "tau1": 0.3, "tau2": 0.4, "CD_sep": 0.05, "Cm_sep": -0.06}
OUTPUTS = ("V", "alpha", "q", "theta", "ax", "az", "qdot", "h")
COMPARED = ("x_alpha_star", "x_a1", "x_tau2", "CL_alpha")
ATTAS_OPTIONS = {"segments": 23.5, "biases": ["ax", "az", "qdot", "q"]}
#: The cuts of fAttas_qst01 (s), and where each one's clock starts.
CUTS = {"second part": (30.0, 120.0, 0.0), "first part": (0.0, 100.0, 0.0), "shifted": (10.0, 110.0, 5.0)}
#: Each flight flown over its steady stabiliser, the model without ih (the default before ih became
#: an input; tools/stall_stabiliser.py flies the records whole with ih).
CUT = {"stabiliser": "cut"}


def independent_flight(V: float, pull: float, top: float, seed: int, name: str, trimmed: bool = False):
    a = L.elevator_3211(unit=0.6, amplitude=-0.03, start=0.5)
    b = L.elevator_3211(unit=0.6, amplitude=-0.02, start=top - 5.0)

    def inputs(t):
        return -pull * min(max((t - 4) / 4, 0), 1) + pull * min(max((t - top) / 2, 0), 1) + a(t) + b(t)

    rec = L.independent_longitudinal_record(inputs=inputs, duration=top + 6.0, V=V, stall=STALL, name=name)
    if trimmed:
        rec.data["ih"] = np.where(rec.t < 1.5, 0.01, 0.0)
    return add_noise(rec, 1.0, seed=seed, channels=OUTPUTS)


def estimate(rec, options: dict):
    t0, c0 = time.perf_counter(), time.process_time()
    est = OutputError(model="kirchhoff", axis="longitudinal", **options).fit(rec)
    return est, time.perf_counter() - t0, time.process_time() - c0


def print_pair(title: str, recs: dict, options: dict, truth: dict | None = None) -> dict:
    """Estimate each flight of ``recs`` {label: record}, validate each on the others, print."""
    ests = {}
    print(f"\n### {title}\n")
    for lab, rec in recs.items():
        est, wall, cpu = estimate(rec, options)
        st = est.diagnostics["stall_stages"]
        win = "; ".join(f"{w['window'][0]:g}-{w['window'][1]:g} s" for w in st["windows"]) or "whole"
        print(f"- {lab}: {len(rec)} samples, {wall:.1f} s wall, {cpu:.1f} s CPU, {est.diagnostics['iterations']} "
              f"iterations, converged {est.diagnostics['converged']}; flown {win}; held: "
              f"{', '.join(st['held']) or 'none'}; x down to {min(st['stage1']['separation_min']):.3f} (stage 1)")
        ests[lab] = est
    labs = list(recs)
    head = "| parameter | " + " | ".join(labs) + (" | truth" if truth else "") + " | " + " | ".join(
        f"{labs[0]} - {b} (combined std)" for b in labs[1:]) + " |"
    print("\n" + head + "\n|" + " --- |" * (head.count("|") - 1))
    for p, stage in [(p, "") for p in COMPARED] + [("CL_alpha", "stage1")]:
        entries = {lab: (ests[lab].diagnostics["stall_stages"]["stage1"]["parameters"][p] if stage
                         else ests[lab].parameters[p]) for lab in labs}
        cells = [f"{v['value']:.4g} +- {v['std']:.3g}" + (" (held)" if v.get("held") else "") for v in entries.values()]
        if truth:
            cells.append(f"{truth[p]:.4g}")
        a = entries[labs[0]]
        cells += [f"{(a['value'] - entries[b]['value']) / np.hypot(a['std'], entries[b]['std']):+.2f}"
                  for b in labs[1:]]
        print(f"| {p}{' (stage 1)' if stage else ''} | " + " | ".join(cells) + " |")
    print_validation(ests, recs, truth)
    return ests


def print_validation(ests: dict, recs: dict, truth: dict | None) -> None:
    """Theil's U per output of each estimate flown on each other flight (and the truth's)."""
    rows = []
    for lab, est in ests.items():
        for other, rec in recs.items():
            if other == lab:
                continue
            models = {lab: est}
            if truth:
                models["truth"] = Estimate(method="truth", parameters={p: {"value": truth[p], "std": None}
                                                                        for p in K.KIRCHHOFF_PARAMETERS})
            table = validate(models, [rec]).table.set_index(["method", "output"])["theil_u"]
            rows += [(f"{m} on {other}", [table.get((m, o), np.nan) for o in OUTPUTS]) for m in models]
    print("\n| flown | " + " | ".join(OUTPUTS) + " |\n|" + " --- |" * (len(OUTPUTS) + 1))
    for name, us in rows:
        print(f"| {name} | " + " | ".join(f"{u:.4f}" for u in us) + " |")


def attas_flights(folder: Path) -> dict:
    """fAttas_qst01 and its cuts, each written as an .asc file and imported."""
    rows = np.loadtxt(ATTAS / "fAttas_qst01.asc")
    recs = {"qst01": import_file(ATTAS / "fAttas_qst01.asc")[0]}
    for lab, (a, b, start) in CUTS.items():
        cut = rows[(rows[:, 0] >= a - 1e-9) & (rows[:, 0] <= b + 1e-9)].copy()
        cut[:, 0] += start - cut[0, 0]
        path = folder / f"qst_{lab.replace(' ', '_')}.asc"
        np.savetxt(path, cut, fmt="%.7g")
        recs[lab] = import_file(path)[0]
    return recs


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--smoke", action="store_true", help="the independent pair only")
    a = ap.parse_args(argv)
    warnings.simplefilter("ignore")  # the estimators' warnings: the tables say what matters here
    one = independent_flight(90.0, 0.08, 14.0, 1, "one", trimmed=True)
    two = independent_flight(86.0, 0.075, 15.0, 2, "two")
    print_pair("Independent simulator: 90 m/s (trimmed in its first 1.5 s) and 86 m/s", {"one": one, "two": two},
               CUT, one.meta["truth"])
    if a.smoke:
        return
    from flightid.manoeuvres import preset
    from flightid.simulation.jsbsim import simulate_jsbsim

    jsb = {f"{kn} kn": add_noise(simulate_jsbsim(preset("qstall"), float(kn), stall=True), 1.0, seed=seed,
                                 channels=OUTPUTS) for kn, seed in ((160, 1), (150, 2))}
    print_pair("JSBSim ATTAS qstall: 160 kn (seed 1) and 150 kn (seed 2)", jsb, {}, jsb["160 kn"].meta["truth"])
    if not (ATTAS / "fAttas_qst01.asc").exists():
        print(f"\n{ATTAS} not found: the ATTAS part is left out")
        return
    with tempfile.TemporaryDirectory() as tmp:
        recs = attas_flights(Path(tmp))
    print_pair("fAttas_qst01 and second flights cut from it (shipped options, stabiliser cut)", recs,
               {**ATTAS_OPTIONS, **CUT})


if __name__ == "__main__":
    main()
