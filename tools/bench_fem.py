"""Speed of the filter-error method on 1,500 samples of the 18 lateral derivatives, and its
result against output error on the same turbulent record.

The record: the independent simulator of the tests (``flightid.simulation.independent.lateral``, scipy's
solve_ivp, no flightid dynamics), 60 s at 25 Hz (1501 samples) of a business jet flying
aileron and rudder 3-2-1-1s and doublets through a Dryden lateral gust (std ``--sigma`` m/s,
scale 300 m), 2 % measurement noise. The fit: 18 derivatives, 4 initial states, 3 output
biases and the 4 process-noise terms free.

1. Compiled fem: iterations, total time (best of ``--repeats``, after a warm-up that pays the
   numba compilation), time per iteration; the largest |estimate - truth| / std of fem and oem.
2. The same Gauss-Newton loop with the filter loop run by the Python interpreter (the very same
   functions of the lateral model and the Riccati solver, their numba wrappers swapped for the
   plain Python originals): time per iteration and the ratio, measured in the same run.

Run alone on the machine:  python3 tools/bench_fem.py [--reference-iterations 1] [--json OUT.json] [--smoke]
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

from flightid.simulation.independent.lateral import (default_aircraft, default_derivatives, dryden_gust, independent_record,
                             multistep)
from bench_oem import interpreted_model

from flightid.estimators import filter_error
from flightid.models import lateral as lateral_model
from flightid.estimators.filter_error import FilterError
from flightid.estimators.output_error import OutputError
from flightid.noise import add_noise


def bench_record(sigma: float, duration: float = 60.0):
    """60 s at 25 Hz: aileron 3-2-1-1 at 1 s and doublet at 30 s, rudder 3-2-1-1 at 12 s and
    doublet at 42 s, through a lateral gust of std ``sigma``; 2 % noise (a shorter ``duration``
    cuts the manoeuvre)."""
    a1, a2 = multistep((3, -2, 1, -1), 0.6, 0.035, 1.0), multistep((1, -1), 1.2, 0.035, 30.0)
    r1, r2 = multistep((3, -2, 1, -1), 0.6, 0.035, 12.0), multistep((1, -1), 1.2, 0.035, 42.0)
    clean = independent_record(default_aircraft(), default_derivatives(), lambda t: (a1(t) + a2(t), r1(t) + r2(t)),
                               duration=duration, dt=0.04, name="bench_fem",
                               gust=dryden_gust(sigma, 300.0, 110.0, seed=5) if sigma > 0 else None)
    return add_noise(clean, 2.0, 3)


def worst_error(est, truth) -> float:
    return max(abs(est.value(p) - truth[p]) / est.std(p) for p in truth)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sigma", type=float, default=1.0, help="gust std, m/s (default 1)")
    ap.add_argument("--repeats", type=int, default=3, help="timed repeats of the compiled fit")
    ap.add_argument("--reference-iterations", type=int, default=1, help="iterations of the Python reference")
    ap.add_argument("--json", default=None, help="write the figures to this JSON file")
    ap.add_argument("--smoke", action="store_true",
                    help="the smallest case (20 s, one fit, no Python reference): that it runs, not a measurement")
    a = ap.parse_args(argv)
    if a.smoke:
        a.repeats, a.reference_iterations = 1, 0
    print(f"cores: {os.cpu_count()} (os.cpu_count), load average {os.getloadavg()[0]:.1f}")
    rec = bench_record(a.sigma, 20.0 if a.smoke else 60.0)
    truth = rec.meta["truth"]
    t0 = time.perf_counter()
    FilterError(max_iterations=1).fit(rec)
    warm = time.perf_counter() - t0
    runs = []
    for _ in range(a.repeats):
        t0 = time.perf_counter()
        est = FilterError().fit(rec)
        runs.append((time.perf_counter() - t0, est))
    total, est = min(runs, key=lambda x: x[0])
    d = est.diagnostics
    oem = OutputError().fit(rec)
    print(f"record {len(rec)} samples, gust std {a.sigma:g} m/s; {d['free_parameters']} free parameters "
          f"({len(est.parameters)} derivatives, process noise on {', '.join(d['process_noise']['estimated'])})")
    print(f"warm-up incl. compilation/cache load: {warm:.2f} s")
    print(f"compiled fem: {d['iterations']} iterations, converged={d['converged']}, fit {total:.2f} s "
          f"(best of {a.repeats}), {d['timings']['per_iteration_s'] * 1e3:.0f} ms per iteration")
    print("F: " + ", ".join(f"{s}={v:.3g}" for s, v in d["process_noise"]["F"].items()))
    print(f"largest |estimate - truth| / std over the 18: fem {worst_error(est, truth):.2f}, "
          f"oem {worst_error(oem, truth):.2f}")

    figures = {"cores": os.cpu_count(), "samples": len(rec), "iterations": d["iterations"], "fit_s": total,
               "per_iteration_s": d["timings"]["per_iteration_s"], "warmup_s": warm,
               "worst_error_fem": worst_error(est, truth), "worst_error_oem": worst_error(oem, truth)}
    if a.reference_iterations:
        figures.update(reference(rec, a.reference_iterations))
    if a.json:
        Path(a.json).write_text(json.dumps(figures, indent=2))


def reference(rec, n_ref: int) -> dict:
    """The same Gauss-Newton loop with the filter loop run by the Python interpreter."""
    truth = rec.meta["truth"]
    compiled_n = FilterError(max_iterations=n_ref, tolerance=1e-300).fit(rec)
    with interpreted_model(lateral_model), interpreted_model(filter_error):
        t0 = time.perf_counter()
        ref = FilterError(max_iterations=n_ref, tolerance=1e-300).fit(rec)
        ref_total = time.perf_counter() - t0
    ref_per_it = ref.diagnostics["timings"]["per_iteration_s"]
    per_it = compiled_n.diagnostics["timings"]["per_iteration_s"]
    agree = max(abs(ref.value(p) - compiled_n.value(p)) / max(abs(compiled_n.value(p)), 1e-3) for p in truth)
    print(f"python reference: {n_ref} iteration(s), fit {ref_total:.1f} s, {ref_per_it:.2f} s per iteration; "
          f"compiled ({per_it:.3f} s per iteration) is {ref_per_it / per_it:.0f}x faster; iterates agree to "
          f"{agree:.1e} (relative)")
    return {"reference_per_iteration_s": ref_per_it, "speedup_per_iteration": ref_per_it / per_it}


if __name__ == "__main__":
    main()
