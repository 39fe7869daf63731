"""Flight-path reconstruction of the real ATTAS records against the published sensor biases.

fAttasElv1 and the aileron and rudder parts of fAttasAilRud1 are analysed together (common
biases, each manoeuvre its own initial state) in four ways:

* ``filter``: flightid's default (filter-error maximum likelihood, input and additive process noise, the
  process-noise level chosen by the likelihood, WGS84 gravity at the record's latitude), with the
  sidecar's sensor positions (accelerometer offset, nose boom) and a delay search;
* ``filter-cg``: the same taking every channel as measured at the CG (the innovation cost says
  which assumption the data support);
* ``output-error``: the inputs taken as exact (``output_error=True``), each manoeuvre's initial
  state still estimated, WGS84 gravity, no delay search (with residuals as coloured as an
  output-error fit leaves them, the delay test's likelihood ratios mean little);
* ``source-like``: an emulation of the source's own reconstruction as the issue describes it:
  output error with the initial states held at the first measurements, v0 = -0.9 m/s, g = 9.80.

    python3 tools/reconstruct_attas.py [--shared ../shared] [--only filter,output-error] [-o STEM] [--smoke]
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

import numpy as np

from flightid.importers import import_file
from flightid.reconstruction import FlightPathReconstruction

PUBLISHED = {"ax": 6.76e-3, "ay": -1.51e-3, "az": 8.40e-2, "p": 1.03e-3, "q": 3.41e-3, "r": 9.96e-4}


class HeldInitialStates(FlightPathReconstruction):
    """Output error with each manoeuvre's initial state held (not estimated): from the first
    measurements, with the lateral velocity set to ``v0``."""

    def __init__(self, v0: float = -0.9, **options):
        super().__init__(**options)
        self.v0 = v0

    def initial_state(self, z, uin, rf, params):
        x = FlightPathReconstruction.initial_state(z, uin, rf, params)
        x[1] = self.v0
        return x

    @staticmethod
    def initial_covariance():
        return np.diag(np.array([1e-3, 1e-3, 1e-3, 1e-5, 1e-5, 1e-5, 1e-2]) ** 2)


VARIANTS = {
    "filter": lambda: FlightPathReconstruction(),
    "filter-cg": lambda: FlightPathReconstruction(sensor_positions="cg"),
    "output-error": lambda: FlightPathReconstruction(output_error=True, estimate_delays=False),
    "source-like": lambda: HeldInitialStates(v0=-0.9, output_error=True, estimate_delays=False, gravity=9.80),
}


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--shared", default=str(Path(__file__).resolve().parents[2] / "shared"))
    ap.add_argument("--only", default=",".join(VARIANTS), help="comma-separated variants")
    ap.add_argument("-o", "--output", default=None, help="write the default filter's corrected records as STEM_1..3")
    ap.add_argument("--smoke", action="store_true", help="the smallest case (the output-error variant alone): "
                    "that it runs, not a study")
    a = ap.parse_args(argv)
    if a.smoke:
        a.only = "output-error"
    folder = Path(a.shared) / "reference" / "attas"
    records = import_file(folder / "fAttasElv1.mat") + import_file(folder / "fAttasAilRud1.mat")
    print("records:", ", ".join(f"{r.name} ({len(r)} samples, t = {r.t[0]:g}-{r.t[-1]:g} s)" for r in records))
    results, times = {}, {}
    for name in a.only.split(","):
        t0 = time.perf_counter()
        res = VARIANTS[name]().fit(records)
        times[name] = time.perf_counter() - t0
        results[name] = res
        print(f"\n=== {name} ({times[name]:.1f} s) ===")
        print(res.summary())
        states = res.noise.get("states", {})
        print("additive process noise (per sqrt(s)):", ", ".join(f"{k} {v:.3g}" for k, v in states.items()))
        print("gravity:", "; ".join(f"{k} {v['g']:.5f} ({v['source']})" for k, v in res.gravity.items()))
        for w in res.warnings:
            print("warning:", w)
    names = list(results)
    print("\n| bias | published | " + " | ".join(f"{n}: estimate ± std (ratio)" for n in names) + " |")
    print("| --- | --- | " + " | ".join("---" for _ in names) + " |")
    for ch, pub in PUBLISHED.items():
        cells = [f"{results[n].bias[ch]:+.3g} ± {results[n].std['bias'][ch]:.2g} ({results[n].bias[ch] / pub:.2f})"
                 for n in names]
        print(f"| {ch} | {pub:+.3g} | " + " | ".join(cells) + " |")
    print("| innovation cost | | " + " | ".join(f"{results[n].innovation['cost']:.0f}" for n in names) + " |")
    print("| NIS / expected | | " + " | ".join(f"{results[n].innovation['nis_ratio']:.2f}" for n in names) + " |")
    print("| time, s | | " + " | ".join(f"{times[n]:.1f}" for n in names) + " |")
    print(f"\n(lower cost is the better model of the same observations; load average {os.getloadavg()[0]:.1f})")
    for n in names:
        if results[n].delay:
            print(f"delays {n}: " + ", ".join(f"{k} {v:.3f} s" for k, v in results[n].delay.items()))
    if a.output and "filter" in results:
        for i, rec in enumerate(results["filter"].records):
            rec.write(f"{a.output}_{i + 1}", force=True)
        print(f"wrote {a.output}_1..{len(results['filter'].records)}")


if __name__ == "__main__":
    main()
