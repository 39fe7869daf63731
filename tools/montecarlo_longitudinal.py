"""Monte-Carlo check of the longitudinal estimates and their reported stds.

One clean JSBSim ATTAS elevator 3-2-1-1 (``preset("elv3211")``) at ``--speed`` kn EAS, fresh
``--noise-pct`` % measurement noise per seed (:func:`flightid.noise.add_noise`); per seed ``ls``,
``oem`` and refined ``delta`` on the longitudinal axis. Per method and parameter: the bias and
RMS of the error against the sidecar's truth, the mean reported std, the honesty RMS(error /
std) (about 1 for an honest std; the std of that figure from N seeds is about 1/sqrt(2N)), the
largest |error| / std, and RMS error / mean oem Cramer-Rao bound (the plain bound of each
seed's oem fit; the issue asks for oem and refined delta within 1.5).

``--generator independent`` flies instead the light jet of ``flightid.simulation.independent.longitudinal``
(a simulator sharing no code with flightid; offset flow and acceleration sensors, thrust line).

    python3 tools/montecarlo_longitudinal.py [--seeds 30] [--speed 160] [--noise-pct 2] [--generator jsbsim|independent]
                                             [--methods ls,oem,delta,delta-oe] [--workers 1] [-o DIR] [--smoke]

``-o DIR`` writes ``runs.csv`` (one row per seed, method and parameter) and ``summary.csv``
(the printed table). ``--ensemble``, ``--block-seconds`` (seconds, or ``auto``) and
``--smoothing`` set the refined Delta method's bootstrap and smoothing, ``--decay`` and
``--neurons`` its hidden layer's weight decay and size, and ``--rate-integral auto`` trains its
Cm network on the pitch rate's integral beside the equation error. Method ``delta-oe`` is
refined Delta with its networks trained by output error (``delta-oe``: Laplace
stds, no bootstrap; ``--decay`` and ``--neurons`` apply).

Not a :mod:`flightid.campaign`: the table sets each method's error against oem's plain
Cramer-Rao bound of the same seed (a diagnostic the campaign's table does not carry), and the
independent generator is not one of a campaign's record sources.
"""

from __future__ import annotations

import argparse
import math
import time
from functools import partial

import numpy as np
import pandas as pd

from tables_out import write_tables
from flightid import LeastSquares, OutputError, OutputErrorDelta, RefinedDelta
from flightid.manoeuvres import preset
from flightid.records import LONGITUDINAL_PARAMETERS
from flightid.noise import add_noise
from flightid.simulation.jsbsim import simulate_jsbsim

#: "delta": refined Delta (delta-refined, equation error); "delta-oe": its networks trained by output error.
METHODS = ("ls", "oem", "delta", "delta-oe")


def clean_record(generator: str, speed: float):
    if generator == "jsbsim":
        return simulate_jsbsim(preset("elv3211"), speed)
    from flightid.simulation.independent.longitudinal import independent_longitudinal_record

    return independent_longitudinal_record(flow_position=(6.0, 0.0, 0.3), accel_position=(0.5, 0.0, 0.2),
                                           moment_reference=(0.15, 0.0, 0.0))


def estimator(method: str, delta_options: dict):
    if method == "ls":
        return LeastSquares(axis="longitudinal")
    if method == "oem":
        return OutputError(axis="longitudinal")
    if method == "delta-oe":
        options = {k: v for k, v in delta_options.items() if k in ("decay", "neurons")}
        return OutputErrorDelta(**options)
    return RefinedDelta(axis="longitudinal", **delta_options)


def one_seed(seed: int, clean, noise: float, methods, delta_options: dict) -> list[dict]:
    """Rows (seed, method, parameter, value, std, and the oem Cramer-Rao std) of one noise seed."""
    noisy = add_noise(clean, noise, seed)
    rows = []
    for m in methods:
        started = time.perf_counter()
        est = estimator(m, delta_options).fit(noisy)
        seconds = time.perf_counter() - started
        crb = est.diagnostics.get("cramer_rao_std", {}) if m == "oem" else {}
        for p in LONGITUDINAL_PARAMETERS:
            rows.append({"seed": seed, "method": m, "parameter": p, "value": est.value(p), "std": est.std(p),
                         "cramer_rao_std": crb.get(p), "fit_seconds": seconds})
    return rows


def run(clean, seeds, noise: float, methods, delta_options: dict, workers: int) -> pd.DataFrame:
    work = partial(one_seed, clean=clean, noise=noise, methods=methods, delta_options=delta_options)
    if workers > 1:
        from multiprocessing import get_context

        with get_context("spawn").Pool(workers) as pool:
            parts = pool.map(work, seeds)
    else:
        parts = [work(s) for s in seeds]
    return pd.DataFrame([row for part in parts for row in part])


def summary(runs: pd.DataFrame, truth: dict) -> pd.DataFrame:
    """Per method and parameter: bias, RMS error, mean std, RMS and max of error / std, RMS / CRB."""
    runs = runs.assign(error=runs["value"] - runs["parameter"].map(truth))
    runs = runs.assign(z=runs["error"] / runs["std"])
    crb = runs[runs["method"] == "oem"].groupby("parameter")["cramer_rao_std"].mean()
    rows = []
    for (method, p), g in runs.groupby(["method", "parameter"], sort=False):
        rms = math.sqrt(float(np.mean(g["error"] ** 2)))
        z = g["z"].dropna()
        rows.append({"method": method, "parameter": p, "truth": truth[p], "n": len(g),
                     "bias": float(g["error"].mean()), "rms_error": rms, "mean_std": float(g["std"].mean()),
                     "rms_z": math.sqrt(float(np.mean(z ** 2))) if len(z) else math.nan,
                     "max_abs_z": float(np.max(np.abs(z))) if len(z) else math.nan,
                     "mean_crb": float(crb.get(p, math.nan)),
                     "rms_over_crb": rms / float(crb.get(p, math.nan)),
                     "mean_fit_seconds": float(g["fit_seconds"].mean())})
    return pd.DataFrame(rows)


def print_table(table: pd.DataFrame) -> None:
    print(f"{'method':8s} {'parameter':10s} {'truth':>9s} {'bias':>10s} {'RMS err':>10s} {'mean std':>10s} "
          f"{'RMS z':>6s} {'max|z|':>6s} {'oem CRB':>10s} {'RMS/CRB':>7s}")
    for r in table.itertuples():
        print(f"{r.method:8s} {r.parameter:10s} {r.truth:+9.4f} {r.bias:+10.2e} {r.rms_error:10.2e} "
              f"{r.mean_std:10.2e} {r.rms_z:6.2f} {r.max_abs_z:6.2f} {r.mean_crb:10.2e} {r.rms_over_crb:7.2f}")
    for method, g in table.groupby("method", sort=False):
        print(f"{method}: RMS z {g['rms_z'].min():.2f}-{g['rms_z'].max():.2f}, max |z| {g['max_abs_z'].max():.2f}, "
              f"RMS/CRB {g['rms_over_crb'].min():.2f}-{g['rms_over_crb'].max():.2f}, "
              f"mean fit {g['mean_fit_seconds'].iloc[0]:.2f} s")


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=30, help="number of noise seeds")
    ap.add_argument("--first-seed", type=int, default=0)
    ap.add_argument("--speed", type=float, default=160.0, help="kn EAS (JSBSim)")
    ap.add_argument("--generator", choices=("jsbsim", "independent"), default="jsbsim",
                    help="JSBSim ATTAS elv3211, or the independent light-jet simulator")
    ap.add_argument("--noise-pct", type=float, default=2.0, help="%% of each channel's amplitude")
    ap.add_argument("--methods", default="ls,oem,delta", help=f"of {','.join(METHODS)}")
    ap.add_argument("--workers", type=int, default=1, help="processes (the seeds are independent)")
    ap.add_argument("--ensemble", type=int, default=None, help="refined Delta: bootstrap members")
    ap.add_argument("--block-seconds", type=lambda v: v if v == "auto" else float(v), default=None,
                    help="refined Delta: bootstrap block length (s) or auto")
    ap.add_argument("--smoothing", default=None, help="refined Delta: smoothing (auto, savgol, spline, none)")
    ap.add_argument("--decay", type=float, default=None, help="refined Delta: weight decay of the hidden layer")
    ap.add_argument("--rate-integral", default=None, help="refined Delta: off or auto (Cm on the pitch rate's integral)")
    ap.add_argument("--neurons", type=int, default=None, help="refined Delta: hidden neurons per network")
    ap.add_argument("-o", "--output", default=None, help="folder for runs.csv and summary.csv")
    ap.add_argument("--smoke", action="store_true",
                    help="the smallest case (independent generator, 2 seeds, ls): that it runs, not a study")
    a = ap.parse_args(argv)
    if a.smoke:
        a.generator, a.seeds, a.methods, a.workers = "independent", 2, "ls", 1
    methods = [m for m in a.methods.split(",") if m]
    unknown = [m for m in methods if m not in METHODS]
    if unknown or a.seeds < 2:
        ap.error(f"unknown method {unknown[0]}" if unknown else "--seeds must be at least 2")
    delta_options = {k: v for k, v in (("ensemble", a.ensemble), ("block_seconds", a.block_seconds),
                                                 ("smoothing", a.smoothing), ("decay", a.decay),
                                                 ("rate_integral", a.rate_integral), ("neurons", a.neurons))
                     if v is not None}
    clean = clean_record(a.generator, a.speed)
    started = time.perf_counter()
    runs = run(clean, range(a.first_seed, a.first_seed + a.seeds), a.noise_pct, methods, delta_options, a.workers)
    print(f"{clean.meta['source'][:60]}, {len(clean)} samples, {a.noise_pct:g} % noise, {a.seeds} seeds, "
          f"{time.perf_counter() - started:.0f} s with {a.workers} worker(s); "
          f"delta options {delta_options or 'default'}")
    table = summary(runs, clean.meta["truth"])
    print_table(table)
    print(f"(std of RMS z from {a.seeds} seeds ~ {1 / math.sqrt(2 * a.seeds):.2f})")
    write_tables(a.output, runs=runs, summary=table)


if __name__ == "__main__":
    main()
