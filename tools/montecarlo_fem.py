"""Noise-and-gust Monte-Carlo of output error against the filter-error method.

Each run: the independent simulator of the tests (``flightid.simulation.independent.lateral``), 20 s at 25 Hz
of its business jet (aileron and rudder 3-2-1-1), 2 % measurement noise of seed 100 + k and a
Dryden lateral gust of std ``--sigma`` m/s (scale 300 m) of seed 200 + k. Printed per method:
the RMS and the largest |estimate - truth| / std over the runs and the 18 derivatives, and the
share within 2 std (0.95 for an honest, unbiased method).

Not a :mod:`flightid.campaign`: each run flies its own gust in the independent generator, which
is not one of a campaign's record sources (flightid's own simulators and record files).

Run:  python3 tools/montecarlo_fem.py [--sigma 1.5] [--runs 12] [--smoke]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from flightid.simulation.independent.lateral import (default_aircraft, default_derivatives, dryden_gust, independent_record,
                             multistep)

from flightid.estimators.filter_error import FilterError
from flightid.estimators.output_error import OutputError
from flightid.noise import add_noise

AILERON = multistep((3, -2, 1, -1), 0.6, 0.035, 1.0)
RUDDER = multistep((3, -2, 1, -1), 0.6, 0.035, 7.0)


def run(k: int, sigma: float) -> dict:
    """{method: [error / std per derivative]} of run ``k``, and whether fem converged."""
    gust = dryden_gust(sigma, 300.0, 110.0, seed=200 + k) if sigma > 0 else None
    rec = add_noise(independent_record(default_aircraft(), default_derivatives(), lambda t: (AILERON(t), RUDDER(t)),
                                       duration=20.0, gust=gust), 2.0, 100 + k)
    truth = rec.meta["truth"]
    out = {}
    for est in (OutputError(), FilterError()):
        e = est.fit(rec)
        out[est.method] = [(e.value(p) - truth[p]) / e.std(p) for p in truth]
        out["converged"] = e.diagnostics["converged"]
    return out


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sigma", type=float, default=1.5, help="gust std, m/s (0: calm air)")
    ap.add_argument("--runs", type=int, default=12, help="runs")
    ap.add_argument("--smoke", action="store_true", help="the smallest case (one run): that it runs, not a study")
    a = ap.parse_args(argv)
    if a.smoke:
        a.runs = 1
    t0 = time.perf_counter()
    runs = [run(k, a.sigma) for k in range(a.runs)]
    for m in ("oem", "fem"):
        z = np.abs(np.array([r[m] for r in runs]))
        print(f"gust std {a.sigma:g} m/s, {a.runs} runs: {m} RMS error/std {np.sqrt(np.mean(z ** 2)):.2f}, "
              f"max {z.max():.2f}, within 2 std {np.mean(z < 2):.2f}")
    print(f"fem converged in {sum(r['converged'] for r in runs)} of {a.runs} runs; {time.perf_counter() - t0:.0f} s")


if __name__ == "__main__":
    main()
