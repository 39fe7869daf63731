"""Validation flown in segments (``flightid validate --segments``, docs/studies/stall.md, "Validation
in segments"): Theil's U per output of a model flown whole from one initial state against the
same model re-initialised from the measured state at each segment's start.

    python3 tools/validation_segments.py [--smoke]

Cases:
- fAttas_qst01 (when ../shared/reference/attas is there) with its shipped stall estimate
  (``OutputError(model="kirchhoff", axis="longitudinal", segments=23.5, biases=[ax, az, qdot, q])``,
  as the README's commands make it), validated on its own record (the fit's record: the question
  is how much of U is the open-loop drift of one long flight), whole and in 2-4 segments; and
  per segment for the starts 50, 80 s;
- the JSBSim ATTAS longitudinal (elv3211 seed 1 fitted by oem, validated on elvdoublet seed 2,
  2 % noise) and the independent lateral simulator (its truth flown on a held manoeuvre): whole,
  and one segment (the table must be the whole flight's), and in segments.

``--smoke``: the independent lateral case only.
"""

from __future__ import annotations

import argparse
import time
import warnings
from pathlib import Path

import pandas as pd

from flightid.estimators.output_error import OutputError
from flightid.importers import import_file
from flightid.noise import add_noise
from flightid.records import Estimate
from flightid.simulation.independent import lateral as sim
from flightid.validation import validate

ATTAS = Path(__file__).resolve().parents[2] / "shared" / "reference" / "attas"
ATTAS_OPTIONS = {"segments": 23.5, "biases": ["ax", "az", "qdot", "q"]}
QST_SEGMENTS = (None, 40.0, 30.0, 23.5, [50.0, 80.0], [45.0, 70.0, 95.0])


def _name(segments) -> str:
    if segments is None:
        return "whole"
    if isinstance(segments, float):
        return f"{segments:g} s each"
    return "starts " + ", ".join(f"{s:g}" for s in segments)


def print_table(title: str, est, rec, choices) -> dict:
    """One row per segments choice: each output's U over the record and the mean; returns the results."""
    print(f"\n#### {title}\n")
    results, rows = {}, []
    for s in choices:
        t0 = time.perf_counter()
        res = validate([est], [rec], segments=s)
        sec = time.perf_counter() - t0
        u = res.table.set_index("output")["theil_u"]
        n = res.segment_table["segment"].max() if not res.segment_table.empty else 1
        rows.append([_name(s), str(n)] + [f"{x:.4f}" for x in u] + [f"{u.mean():.4f}", f"{sec:.2f}"])
        results[_name(s)] = res
    header = ["flown", "segments"] + list(u.index) + ["mean", "s"]
    print("| " + " | ".join(header) + " |\n|" + " --- |" * len(header))
    for r in rows:
        print("| " + " | ".join(r) + " |")
    return results


def print_segments(res) -> None:
    """Theil's U per segment (rows) and output (columns)."""
    p = res.segment_table.pivot_table(index=["segment", "start", "end"], columns="output", values="theil_u",
                                      sort=False)
    header = ["segment (s)"] + list(p.columns)
    print("\n| " + " | ".join(header) + " |\n|" + " --- |" * len(header))
    for (_, a, b), vals in zip(p.index, p.to_numpy()):
        print(f"| {a:g}-{b:g} | " + " | ".join(f"{x:.4f}" for x in vals) + " |")


def lateral_case() -> None:
    """The independent lateral simulator's truth flown on a 15 s manoeuvre with 2 % noise."""
    inputs = lambda t: (sim.multistep((1, 1, -1, -1), 0.8, 0.025, 1.0, 0.1)(t),  # noqa: E731
                        sim.multistep((-2, 2), 1.0, 0.025, 6.0, 0.1)(t))
    clean = sim.independent_record(sim.default_aircraft(), sim.default_derivatives(), inputs, duration=15.0,
                                   pitch_rate_amplitude=0.01, name="held")
    truth = Estimate("truth", {k: {"value": v, "std": None} for k, v in sim.default_derivatives().items()})
    res = print_table("Independent lateral simulator, its truth flown on a held manoeuvre (2 % noise)", truth,
                      add_noise(clean, 2.0, 2), (None, 100.0, 5.0, [4.0, 8.0, 12.0]))
    same = res["whole"].table.equals(res["100 s each"].table)
    print(f"\none segment (100 s each) gives the whole flight's table exactly: {same}")


def jsbsim_case() -> None:
    """The JSBSim ATTAS longitudinal: oem on elv3211 (seed 1), validated on elvdoublet (seed 2)."""
    from flightid.manoeuvres import preset  # JSBSim is slow to load: only the full study needs it
    from flightid.simulation.jsbsim import simulate_jsbsim

    fit = add_noise(simulate_jsbsim(preset("elv3211"), 160.0), 2.0, seed=1)
    held = add_noise(simulate_jsbsim(preset("elvdoublet"), 160.0), 2.0, seed=2)
    held.name = "elvdoublet"
    est = OutputError(axis="longitudinal").fit(fit)
    res = print_table("JSBSim ATTAS longitudinal: oem on elv3211, validated on elvdoublet (2 % noise)", est, held,
                      (None, 100.0, 4.0))
    print(f"\none segment gives the whole flight's table exactly: {res['whole'].table.equals(res['100 s each'].table)}")


def qst01_case() -> None:
    rec = import_file(ATTAS / "fAttas_qst01.asc")[0]
    t0 = time.perf_counter()
    est = OutputError(model="kirchhoff", axis="longitudinal", **ATTAS_OPTIONS).fit(rec)
    print(f"\nshipped stall estimate of qst01: {time.perf_counter() - t0:.1f} s wall")
    res = print_table("fAttas_qst01, its shipped stall estimate flown on its record (flown 20.52-120 s)", est, rec,
                      QST_SEGMENTS)
    print("\nPer segment, starts 50, 80 s (the biases those of the whole record):")
    print_segments(res["starts 50, 80"])
    fit = pd.Series({o: v["theil_u"] for o, v in est.diagnostics["outputs_fit"].items()})
    print("\nThe fit's own U (23.5 s pieces, each with its fitted initial state and biases): "
          + ", ".join(f"{o} {u:.4f}" for o, u in fit.items()))


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--smoke", action="store_true", help="the independent lateral case only")
    a = ap.parse_args(argv)
    warnings.simplefilter("ignore")  # the estimators' and validation's warnings: the tables say what matters
    lateral_case()
    if a.smoke:
        return
    jsbsim_case()
    if not (ATTAS / "fAttas_qst01.asc").exists():
        print(f"\n{ATTAS} not found: the ATTAS case is left out")
        return
    qst01_case()


if __name__ == "__main__":
    main()
