"""Filter error beside output error on the stall (docs/studies/stall.md, "Filter error on the
stall"): both methods' default flown stall fit (``--model kirchhoff``, the two stages) on a
simulated stall with a known truth flown through an unmeasured elevator disturbance (process
noise), and on the ATTAS quasi-steady stall fAttas_qst01.

    python3 tools/stall_fem.py [--smoke | --jsbsim]

Records:
- disturbed: the independent longitudinal simulator's stall (the record of the test suite's
  stall filter-error test: its pull through the stall, 20 s at 25 Hz) flown with a smooth
  elevator disturbance of 0.003 rad std that the record's de leaves out, 1 % noise on every
  output (seed 1);
- fAttas_qst01.asc from ../shared/reference/attas (when present), imported and read back as
  ``flightid import`` and ``flightid estimate`` do: 120 s, 3001 samples, with the default options
  (the stabiliser an input where it moves) and with the README's (23.5-s segments, the pitch
  gyro's bias);
- ``--jsbsim`` (instead of the two): the JSBSim ATTAS with its stall on flying the ``qstall``
  preset from 160 kn through MIL-F-8785C light turbulence (seed 1), 1 % noise on every output
  (seed 1), with the defaults and in one stage (``separation="free"``).

Printed per record: the parameters (value +- std, "held" where stage 2 holds them at the
coefficient form's values; on the simulated record z = error / std against the truth), what
filter error's rule did (its process noise, the test, the parameters its bounds freed), the fit
per output (Theil's U: output error's of its simulation, filter error's of its innovations, and
the filter-error estimate flown as a simulation on its record by ``validate``), and each fit's
CPU seconds (this process's, the first fit's numba compilation included where it compiles).

``--smoke``: the simulated record only.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

from flightid.estimators.filter_error import FilterError
from flightid.estimators.output_error import OutputError
from flightid.models import kirchhoff as K
from flightid.noise import add_noise
from flightid.simulation.independent import longitudinal as L
from flightid.simulation.independent.lateral import dryden_gust
from flightid.validation import validate

ATTAS = Path(__file__).resolve().parents[2] / "shared" / "reference" / "attas"
STALL = {"a1": 25.0, "alpha_star": 0.20, "tau1": 0.3, "tau2": 0.4, "CD_sep": 0.05, "Cm_sep": -0.06}
OUTPUTS = ("V", "alpha", "q", "theta", "ax", "az", "qdot", "h")
#: The README's options for fAttas_qst01: 23.5-s segments, the pitch gyro's bias.
SHIPPED = {"segments": 23.5, "biases": ["ax", "az", "qdot", "q"]}


def disturbed_record():
    """The simulated stall through the elevator disturbance, noisy (the module docstring)."""
    a = L.elevator_3211(unit=0.6, amplitude=-0.03, start=0.5)
    b = L.elevator_3211(unit=0.6, amplitude=-0.02, start=9.0)

    def pull(t):
        return -0.08 * min(max((t - 4) / 4, 0), 1) + 0.08 * min(max((t - 14) / 2, 0), 1) + a(t) + b(t)

    gust = dryden_gust(0.003, length=50.0, V=90.0, seed=1)
    rec = L.independent_longitudinal_record(inputs=lambda t: pull(t) + gust(t), duration=20.0, V=90.0,
                                            stall=STALL, name="disturbed")
    rec.data["de"] = rec["de"] - np.array([gust(t) for t in rec.t])
    return add_noise(rec, 1.0, seed=1, channels=OUTPUTS), rec.meta["truth"]


def fitted(rec, options: dict) -> dict:
    """{method: (estimate, CPU seconds)} of the two methods' stall fits with ``options``."""
    out = {}
    for name, est in (("oem", OutputError(model="kirchhoff", axis="longitudinal", **options)),
                      ("fem", FilterError(model="kirchhoff", axis="longitudinal", **options))):
        t0 = time.process_time()
        out[name] = (est.fit(rec), time.process_time() - t0)
    return out


def cell(v: dict, truth: float | None) -> str:
    std = v.get("std")
    text = f"{v['value']:.4g} +- {std:.3g}" if std else f"{v['value']:.4g}"
    if v.get("held"):
        text += " (held)"
    if truth is not None and std:
        text += f", z {(v['value'] - truth) / std:+.2f}"
    return text


def print_parameters(fits: dict, truth: dict | None) -> None:
    names = [p for p in fits["oem"][0].parameters if p in fits["fem"][0].parameters]
    print("| parameter |" + (" truth |" if truth else "") + " oem | fem |")
    print("| --- |" + (" --- |" if truth else "") + " --- | --- |")
    for p in names:
        t = truth.get(p) if truth else None
        row = f"| {p} |" + (f" {t:.4g} |" if truth else "")
        print(row + "".join(f" {cell(e.parameters[p], t)} |" for e, _ in fits.values()))


def print_fits(fits: dict, rec) -> None:
    outputs = list(fits["oem"][0].diagnostics["outputs_fit"])
    flown = validate(fits["fem"][0], rec).table.set_index("output")["theil_u"]
    print("| Theil's U | " + " | ".join(outputs) + " |")
    print("| --- |" + " --- |" * len(outputs))
    for label, d in (("oem (simulation)", fits["oem"][0].diagnostics),
                     ("fem (innovations)", fits["fem"][0].diagnostics)):
        print(f"| {label} | " + " | ".join(f"{d['outputs_fit'][o]['theil_u']:.4f}" for o in outputs) + " |")
    print("| fem flown (validate) | " + " | ".join(f"{flown.get(o, float('nan')):.4f}" for o in outputs) + " |")


def print_filter(fits: dict) -> None:
    for name, (est, cpu) in fits.items():
        d = est.diagnostics
        print(f"- {name}: {cpu:.1f} s CPU, {d.get('iterations')} iterations, converged {d['converged']}, "
              f"held: {', '.join(d.get('stall_stages', {}).get('held', {})) or 'none'}")
    d = fits["fem"][0].diagnostics
    pn, rule = d["process_noise"], d.get("stall_stages", {}).get("filter_rule")
    print(f"- fem process noise F: {', '.join(f'{s} {f:.3g}' for s, f in pn['F'].items())}; likelihood ratio "
          f"{pn['test']['likelihood_ratio']:.4g} (critical {pn['test']['critical']:.3g}), kept "
          f"{pn['test']['significant']}")
    if rule:
        bounds = ", ".join(f"{p} {b:.3g}" for p, b in (rule["bounds"] or {}).items() if p.startswith("x_") or p == "CL_ih")
        print(f"- fem's rule: its bounds {bounds or 'none'}; freed {', '.join(rule['freed']) or 'none'}; "
              f"kept: {rule['kept']}")


def report(title: str, rec, truth: dict | None, options: dict | None = None) -> None:
    print(f"\n### {title}\n")
    fits = fitted(rec, options or {})
    print_filter(fits)
    print()
    print_parameters(fits, truth)
    print()
    print_fits(fits, rec)
    print(f"\nload average (1, 5, 15 min) after these fits: {', '.join(f'{x:.1f}' for x in os.getloadavg())}")


def imported(path: Path):
    """The record as ``flightid import`` writes it and ``flightid estimate`` reads it (through the CSV:
    filter error's fit of fAttas_qst01 depends on the last digits of the record, see the study)."""
    from flightid.importers import import_file
    from flightid.records import FlightRecord

    with tempfile.TemporaryDirectory() as tmp:
        import_file(path)[0].write(Path(tmp) / "qst01")
        return FlightRecord.read(Path(tmp) / "qst01.csv")


def jsbsim_record():
    """The JSBSim ATTAS's qstall with its stall on, through light turbulence, noisy (the module docstring)."""
    from flightid.manoeuvres import preset
    from flightid.simulation.jsbsim import simulate_jsbsim

    rec = simulate_jsbsim(preset("qstall"), 160.0, stall=True, turbulence="light", seed=1)
    return add_noise(rec, 1.0, seed=1, channels=OUTPUTS), rec.meta["truth"]


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--smoke", action="store_true", help="the simulated record only")
    ap.add_argument("--jsbsim", action="store_true", help="the JSBSim ATTAS's stall in light turbulence only")
    a = ap.parse_args(argv)
    warnings.simplefilter("ignore")  # the estimators' warnings: the tables say what matters here
    if a.jsbsim:
        report("JSBSim ATTAS qstall in light turbulence", *jsbsim_record())
        report("JSBSim ATTAS qstall in light turbulence, one stage (separation free)", *jsbsim_record(),
               {"separation": "free"})
        return
    report("Simulated stall through an unmeasured elevator disturbance", *disturbed_record())
    if a.smoke or not (ATTAS / "fAttas_qst01.asc").exists():
        return
    rec = imported(ATTAS / "fAttas_qst01.asc")
    report("fAttas_qst01, the defaults", rec, None)
    report("fAttas_qst01, --segments 23.5 --biases ax,az,qdot,q (the README's options)", rec, None, SHIPPED)


if __name__ == "__main__":
    main()
