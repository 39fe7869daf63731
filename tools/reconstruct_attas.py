"""Flight-path reconstruction of the real ATTAS records against the published sensor biases.

fAttasElv1 and the aileron and rudder parts of fAttasAilRud1 are analysed together (common
biases, each manoeuvre its own initial state), once with the sidecar's sensor positions
(accelerometer offset, nose boom) and once taking every channel as measured at the CG; the
innovation cost says which assumption the data support.

    python3 tools/reconstruct_attas.py [--shared ../shared] [--no-delays] [-o STEM]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from flightid.importers import import_file  # noqa: E402
from flightid.reconstruction import FlightPathReconstruction  # noqa: E402

PUBLISHED = {"ax": 6.76e-3, "ay": -1.51e-3, "az": 8.40e-2, "p": 1.03e-3, "q": 3.41e-3, "r": 9.96e-4}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--shared", default=str(Path(__file__).resolve().parents[2] / "shared"))
    ap.add_argument("--no-delays", action="store_true")
    ap.add_argument("-o", "--output", default=None, help="write the corrected records as STEM_1..3")
    a = ap.parse_args()
    folder = Path(a.shared) / "reference" / "attas"
    records = import_file(folder / "fAttasElv1.mat") + import_file(folder / "fAttasAilRud1.mat")
    print("records:", ", ".join(f"{r.name} ({len(r)} samples, t = {r.t[0]:g}-{r.t[-1]:g} s)" for r in records))
    results = {}
    for positions in ("sidecar", "cg"):
        t0 = time.perf_counter()
        res = FlightPathReconstruction(estimate_delays=not a.no_delays, sensor_positions=positions).fit(records)
        results[positions] = res
        print(f"\n=== sensor positions: {positions} ({time.perf_counter() - t0:.1f} s) ===")
        print(res.summary())
        for w in res.warnings:
            print("warning:", w)
    print("\n| bias | published | flightid (sensor positions) | std | ratio | flightid (all at CG) | ratio |")
    print("| --- | --- | --- | --- | --- | --- | --- |")
    s, c = results["sidecar"], results["cg"]
    for ch, pub in PUBLISHED.items():
        print(f"| {ch} | {pub:.3g} | {s.bias[ch]:.3g} | {s.std['bias'][ch]:.2g} | {s.bias[ch] / pub:.2f} "
              f"| {c.bias[ch]:.3g} | {c.bias[ch] / pub:.2f} |")
    print(f"\ninnovation cost: sensor positions {s.innovation['cost']:.1f}, all at CG {c.innovation['cost']:.1f} "
          f"(lower is better); delays found: positions {s.delay}, CG {c.delay}")
    if a.output:
        for i, rec in enumerate(s.records):
            rec.write(f"{a.output}_{i + 1}", force=True)
        print(f"wrote {a.output}_1..{len(s.records)}")


if __name__ == "__main__":
    main()
