"""Speed of the output-error estimator, and its result on the real ATTAS record.

1. A 1500-sample simulated record (3-DOF model, 60 s at 25 Hz, 2 % noise; 18 derivatives,
   4 initial states, 3 output biases free): iterations, total time, time per iteration, after
   a warm-up that pays the numba compilation.
2. The same Gauss-Newton loop with the model run by the Python interpreter (the very same
   functions, their numba wrappers swapped for the plain Python originals): time per
   iteration and the ratio, measured in the same run, and the agreement of the iterates.
3. If /work/shared is there: fAttasAilRud1 (its two manoeuvres analysed together) by least
   squares and output error, under both readings of where the flow angles were measured.

Run alone on the machine:  python3 tools/bench_oem.py [--reference-iterations 2] [--json OUT.json]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from contextlib import contextmanager
from pathlib import Path


ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from flightid.estimators import lateral_model  # noqa: E402
from flightid.estimators.least_squares import LeastSquares  # noqa: E402
from flightid.estimators.output_error import OutputError  # noqa: E402
from flightid.manoeuvres import DEG, combination, multistep  # noqa: E402
from flightid.records import PARAMETERS, FlightRecord  # noqa: E402
from flightid.simulation.lateral import simulate_lateral  # noqa: E402

ATTAS_MAT = ROOT.parent / "shared" / "reference" / "attas" / "fAttasAilRud1.mat"


def bench_record() -> FlightRecord:
    """60 s at 25 Hz (1501 samples): aileron 3-2-1-1, rudder 3-2-1-1, aileron doublet, 2 % noise."""
    da = multistep("3-2-1-1", 0.72, 2 * DEG, 1.0, rise_time=0.2) + multistep((1, 1), 1.2, 2 * DEG, 30.0, rise_time=0.2)
    dr = multistep("3-2-1-1", 0.72, 2 * DEG, 12.0, rise_time=0.2)
    return simulate_lateral(combination(da=da, dr=dr, duration=60.0, name="bench"), noise_pct=2.0, seed=11)


@contextmanager
def interpreted_model():
    """Run the model's numba functions as plain Python (the reference implementation)."""
    names = ("model_rates", "_outputs_at", "_rates_at", "simulate_record")
    saved = {n: getattr(lateral_model, n) for n in names}
    import flightid.estimators.output_error as oe

    saved_oe = oe.simulate_record
    try:
        for n in names:
            setattr(lateral_model, n, saved[n].py_func)
        oe.simulate_record = lateral_model.simulate_record
        yield
    finally:
        for n, f in saved.items():
            setattr(lateral_model, n, f)
        oe.simulate_record = saved_oe


def attas_records(flow_at_nose: bool = True) -> list[FlightRecord]:
    """fAttasAilRud1's two parts through the project's importer; ``flow_at_nose=False`` takes
    the flow angles as measured at the CG instead of at the nose boom."""
    from flightid.importers import import_file

    records = import_file(ATTAS_MAT, format="attas")
    if not flow_at_nose:
        for rec in records:
            rec.meta["sensors"]["flow_position"] = [0.0, 0.0, 0.0]
    return records


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--reference-iterations", type=int, default=2, help="iterations of the Python reference")
    ap.add_argument("--repeats", type=int, default=3, help="timed repeats of the compiled fit")
    ap.add_argument("--json", default=None, help="write the figures to this JSON file")
    a = ap.parse_args()
    out = {}

    rec = bench_record()
    t0 = time.perf_counter()
    OutputError(max_iterations=1).fit(rec)
    warm = time.perf_counter() - t0
    runs = []
    for _ in range(a.repeats):
        t0 = time.perf_counter()
        est = OutputError().fit(rec)
        runs.append((time.perf_counter() - t0, est))
    total, est = min(runs, key=lambda x: x[0])
    d = est.diagnostics
    it = d["iterations"]
    print(f"record: {len(rec)} samples, {d['free_parameters']} free parameters "
          f"(18 derivatives, 4 initial states, {len(d['model']['biases_estimated'])} biases)")
    print(f"warm-up incl. compilation/cache load: {warm:.2f} s")
    print(f"compiled: {it} iterations, converged={d['converged']}, fit {total:.3f} s "
          f"(best of {a.repeats}), iterations {d['timings']['iterations_s']:.3f} s, "
          f"{d['timings']['per_iteration_s'] * 1e3:.1f} ms per iteration, covariance {d['timings']['covariance_s']:.3f} s, "
          f"start values {d['timings']['start_values_s']:.3f} s")
    truth = rec.meta["truth"]
    worst = max(abs(est.value(p) - truth[p]) / est.std(p) for p in PARAMETERS)
    print(f"largest |estimate - truth| / std over the 18: {worst:.2f}")

    n_ref = a.reference_iterations
    compiled_n = OutputError(max_iterations=n_ref, tolerance=1e-300).fit(rec)
    with interpreted_model():
        t0 = time.perf_counter()
        ref = OutputError(max_iterations=n_ref, tolerance=1e-300).fit(rec)
        ref_total = time.perf_counter() - t0
    ref_per_it = ref.diagnostics["timings"]["per_iteration_s"]
    agree = max(abs(ref.value(p) - compiled_n.value(p)) / max(abs(compiled_n.value(p)), 1e-3) for p in PARAMETERS)
    ratio = ref_per_it / d["timings"]["per_iteration_s"]
    print(f"python reference: {n_ref} iterations, fit {ref_total:.1f} s, {ref_per_it:.2f} s per iteration; "
          f"compiled is {ratio:.0f}x faster per iteration; iterates agree to {agree:.1e} (relative)")
    out["bench"] = {"samples": len(rec), "free_parameters": d["free_parameters"], "iterations": it,
                    "fit_s": total, "per_iteration_s": d["timings"]["per_iteration_s"], "warmup_s": warm,
                    "reference_per_iteration_s": ref_per_it, "speedup_per_iteration": ratio,
                    "reference_agreement": agree}

    if ATTAS_MAT.exists():
        out["attas"] = {}
        for nose in (True, False):
            recs = attas_records(nose)
            ls = LeastSquares().fit(recs)
            t0 = time.perf_counter()
            oem = OutputError().fit(recs)
            dt = time.perf_counter() - t0
            dg = oem.diagnostics
            where = "nose boom (13.08, -0.01, -0.027) m" if nose else "CG"
            print(f"\nfAttasAilRud1 (ail + rud manoeuvres together), flow angles at the {where}: "
                  f"OEM {dg['iterations']} iterations, converged={dg['converged']}, {dt:.2f} s, det R {dg['cost_history'][-1]:.3e}")
            print(f"{'param':8s} {'LS':>9s} {'LS std':>8s} {'OEM':>9s} {'OEM std':>8s} {'CR std':>8s}")
            for p in PARAMETERS:
                print(f"{p:8s} {ls.value(p):9.4f} {ls.std(p):8.4f} {oem.value(p):9.4f} {oem.std(p):8.4f} "
                      f"{dg['cramer_rao_std'][p]:8.4f}")
            print("output fit:      " + "  ".join(f"{k} R2={v['R2']:.4f} U={v['theil_u']:.3f} rms={v['residual_std']:.4g}"
                                                  for k, v in dg["outputs_fit"].items()))
            print("coefficient fit: " + "  ".join(f"{k} R2={v['R2']:.4f}" for k, v in oem.fit.items()))
            for w in oem.warnings:
                print("warning:", w)
            out["attas"]["nose" if nose else "cg"] = {"ls": ls.to_dict()["parameters"], "oem": oem.to_dict()["parameters"],
                                                      "outputs_fit": dg["outputs_fit"], "fit": oem.fit,
                                                      "iterations": dg["iterations"],
                                                      "converged": dg["converged"], "det_R": dg["cost_history"][-1]}
    else:
        print(f"\n(ATTAS data not found at {ATTAS_MAT}: real-data part skipped)")
    if a.json:
        Path(a.json).write_text(json.dumps(out, indent=2, default=float))


if __name__ == "__main__":
    main()
