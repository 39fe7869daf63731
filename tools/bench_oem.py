"""Speed of the output-error estimator on both axes, and its result on the real ATTAS record.

1. Lateral: a 1500-sample simulated record (3-DOF model, 60 s at 25 Hz, 2 % noise; 18
   derivatives, 4 initial states, 3 output biases free); longitudinal: a 1500-sample JSBSim
   ATTAS elevator record (60 s at 25 Hz: 3-2-1-1, doublet, pulse; 2 % noise; 12 derivatives,
   5 initial states, 3 output biases free). Each: iterations, total time, time per iteration,
   after a warm-up that pays the numba compilation.
2. The same Gauss-Newton loop with the axis's model run by the Python interpreter (the very
   same functions, their numba wrappers swapped for the plain Python originals): time per
   iteration and the ratio, measured in the same run, and the agreement of the iterates.
3. If /work/shared is there: fAttasAilRud1 (its two manoeuvres analysed together) by least
   squares and output error, under both readings of where the flow angles were measured.

Run alone on the machine:  python3 tools/bench_oem.py [--axis lateral|longitudinal|both]
                           [--reference-iterations 2] [--json OUT.json] [--smoke]
"""

from __future__ import annotations

import argparse
import json
import time
from contextlib import contextmanager
from pathlib import Path


ROOT = Path(__file__).resolve().parents[1]

from flightid.models import lateral as lateral_model, longitudinal as longitudinal_model
from flightid.estimators.least_squares import LeastSquares
from flightid.estimators.output_error import OutputError
from flightid.manoeuvres import DEG, combination, doublet, multistep, pulse
from flightid.records import LATERAL_PARAMETERS, FlightRecord
from flightid.simulation import simulate
from flightid.simulation.lateral import simulate_lateral

ATTAS_MAT = ROOT.parent / "shared" / "reference" / "attas" / "fAttasAilRud1.mat"


def bench_record(duration: float = 60.0) -> FlightRecord:
    """60 s at 25 Hz (1501 samples): aileron 3-2-1-1, rudder 3-2-1-1, aileron doublet, 2 % noise
    (a shorter ``duration`` cuts the manoeuvre)."""
    da = multistep("3-2-1-1", 0.72, 2 * DEG, 1.0, rise_time=0.2) + multistep((1, 1), 1.2, 2 * DEG, 30.0, rise_time=0.2)
    dr = multistep("3-2-1-1", 0.72, 2 * DEG, 12.0, rise_time=0.2)
    return simulate_lateral(combination(da=da, dr=dr, duration=60.0, name="bench"), noise_pct=2.0, seed=11,
                            duration=duration)


def longitudinal_bench_record(duration: float = 60.0) -> FlightRecord:
    """60 s at 25 Hz (1501 samples) of the JSBSim ATTAS at 160 kn: elevator 3-2-1-1, doublet
    at 20 s, pulse at 40 s (nose up first, 1.5 deg), 2 % noise."""
    e = -1.5 * DEG
    de = multistep("3-2-1-1", 0.7, e, 1.0) + doublet(1.2, e, 20.0) + pulse(2.0, e, 40.0)
    return simulate(combination(de=de, duration=60.0, name="bench_longitudinal"), model="jsbsim", speed_kts=160,
                    noise_pct=2.0, seed=11, duration=duration)


#: axis -> (its model module, the bench record)
BENCHES = {"lateral": (lateral_model, bench_record), "longitudinal": (longitudinal_model, longitudinal_bench_record)}


@contextmanager
def interpreted_model(module):
    """Run a model module's numba functions as plain Python (the reference implementation);
    the estimator calls them through the module, so swapping its attributes is enough."""
    saved = {n: f for n, f in vars(module).items() if hasattr(f, "py_func")}
    try:
        for n, f in saved.items():
            setattr(module, n, f.py_func)
        yield
    finally:
        for n, f in saved.items():
            setattr(module, n, f)


def bench(axis: str, repeats: int, n_ref: int, duration: float = 60.0) -> dict:
    """Compiled fit (best of ``repeats``) and the Python reference's ``n_ref`` iterations (none:
    skipped) on the axis's bench record; printed, and returned as figures."""
    module, make_record = BENCHES[axis]
    rec = make_record(duration)
    t0 = time.perf_counter()
    OutputError(max_iterations=1).fit(rec)
    warm = time.perf_counter() - t0
    runs = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        est = OutputError().fit(rec)
        runs.append((time.perf_counter() - t0, est))
    total, est = min(runs, key=lambda x: x[0])
    d = est.diagnostics
    it, names = d["iterations"], list(est.parameters)
    print(f"{axis}: record {len(rec)} samples, {d['free_parameters']} free parameters ({len(names)} derivatives, "
          f"{len(d['model']['records'][rec.name]['initial_state'])} initial states, "
          f"{len(d['model']['biases_estimated'])} biases)")
    print(f"warm-up incl. compilation/cache load: {warm:.2f} s")
    print(f"compiled: {it} iterations, converged={d['converged']}, fit {total:.3f} s "
          f"(best of {repeats}), iterations {d['timings']['iterations_s']:.3f} s, "
          f"{d['timings']['per_iteration_s'] * 1e3:.1f} ms per iteration, covariance {d['timings']['covariance_s']:.3f} s, "
          f"start values {d['timings']['start_values_s']:.3f} s")
    hold = d["input_hold"]
    if hold["log_det_R"]:  # the alternative holds were screened too
        t0 = time.perf_counter()
        OutputError(input_hold=hold["chosen"]).fit(rec)
        print(f"input hold {hold['chosen']} of {', '.join(hold['log_det_R'])} (the inputs are piecewise constant); "
              f"the fit with that hold alone {time.perf_counter() - t0:.3f} s")
    truth = rec.meta["truth"]
    worst = max(abs(est.value(p) - truth[p]) / est.std(p) for p in names)
    print(f"largest |estimate - truth| / std over the {len(names)}: {worst:.2f}")
    figures = {"samples": len(rec), "free_parameters": d["free_parameters"], "iterations": it,
               "fit_s": total, "per_iteration_s": d["timings"]["per_iteration_s"], "warmup_s": warm,
               "largest_error_in_std": worst}
    return {**figures, **reference(module, rec, n_ref, d["timings"]["per_iteration_s"])} if n_ref else figures


def reference(module, rec, n_ref: int, per_iteration_s: float) -> dict:
    """The same Gauss-Newton loop with ``module``'s model run by the Python interpreter."""
    compiled_n = OutputError(max_iterations=n_ref, tolerance=1e-300).fit(rec)
    names = list(compiled_n.parameters)
    with interpreted_model(module):
        t0 = time.perf_counter()
        ref = OutputError(max_iterations=n_ref, tolerance=1e-300).fit(rec)
        ref_total = time.perf_counter() - t0
    ref_per_it = ref.diagnostics["timings"]["per_iteration_s"]
    agree = max(abs(ref.value(p) - compiled_n.value(p)) / max(abs(compiled_n.value(p)), 1e-3) for p in names)
    ratio = ref_per_it / per_iteration_s
    print(f"python reference: {n_ref} iterations, fit {ref_total:.1f} s, {ref_per_it:.2f} s per iteration; "
          f"compiled is {ratio:.0f}x faster per iteration; iterates agree to {agree:.1e} (relative)\n")
    return {"reference_per_iteration_s": ref_per_it, "speedup_per_iteration": ratio, "reference_agreement": agree}


def attas_records(flow_at_nose: bool = True) -> list[FlightRecord]:
    """fAttasAilRud1's two parts through the project's importer; ``flow_at_nose=False`` takes
    the flow angles as measured at the CG instead of at the nose boom."""
    from flightid.importers import import_file

    records = import_file(ATTAS_MAT, format="attas")
    if not flow_at_nose:
        for rec in records:
            rec.meta["sensors"]["flow_position"] = [0.0, 0.0, 0.0]
    return records


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--reference-iterations", type=int, default=2, help="iterations of the Python reference (0: none)")
    ap.add_argument("--repeats", type=int, default=3, help="timed repeats of the compiled fit")
    ap.add_argument("--json", default=None, help="write the figures to this JSON file")
    ap.add_argument("--axis", choices=("lateral", "longitudinal", "both"), default="both", help="which benches")
    ap.add_argument("--smoke", action="store_true", help="the smallest case (lateral, 20 s, one fit, no reference, "
                    "no ATTAS): that it runs, not a measurement")
    a = ap.parse_args(argv)
    duration = 20.0 if a.smoke else 60.0
    if a.smoke:
        a.axis, a.repeats, a.reference_iterations = "lateral", 1, 0
    out = {}
    for axis in BENCHES if a.axis == "both" else (a.axis,):
        out["bench" if axis == "lateral" else "bench_longitudinal"] = bench(axis, a.repeats, a.reference_iterations,
                                                                             duration)

    if ATTAS_MAT.exists() and not a.smoke:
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
            for p in LATERAL_PARAMETERS:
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
