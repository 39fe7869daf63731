"""Monte-Carlo check of the output-error Cramer-Rao bounds.

The same clean record, fresh 2 % measurement noise each run (flightid.noise.add_noise, the
paper's noise): the spread of the estimates over the runs is compared with the mean
Cramer-Rao standard deviation (plain, and as reported: max of plain and the
coloured-residual correction). For white noise the ratio spread / bound should be near 1;
the issue asks for agreement within a factor 2. Also reported: the bias in units of the
spread, and how often the truth lies within 2 reported std.

Models: ``independent`` (:mod:`flightid.simulation.independent.lateral`, a business jet the
project's models have never seen, 30 s: aileron 3-2-1-1, rudder 3-2-1-1, aileron doublet) and
``lateral`` (the project's 3-DOF model, ramped aileron and rudder 3-2-1-1).

Not a :mod:`flightid.campaign`: the study compares the spread with each fit's plain Cramer-Rao
bound (a diagnostic the campaign's table, which keeps the reported std, does not carry).

    python3 tools/montecarlo_oem.py [--model independent|lateral] [--runs 100] [--noise-pct 2] [--csv OUT.csv] [--smoke]
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np
import pandas as pd

from flightid.estimators.output_error import OutputError
from flightid.manoeuvres import DEG, combination, multistep
from flightid.records import LATERAL_PARAMETERS
from flightid.noise import add_noise
from flightid.simulation.lateral import simulate_lateral


def clean_record(model: str, duration: float):
    if model == "independent":
        from flightid.simulation.independent.lateral import (default_aircraft, default_derivatives,
                                                             independent_record, multistep as steps)

        aileron = steps((3, -2, 1, -1), 0.8, 3 * DEG, 1.0, 0.2)
        doublet, rudder = steps((1, -1), 1.2, 2 * DEG, 19.0, 0.2), steps((3, -2, 1, -1), 0.8, 3 * DEG, 10.0, 0.2)
        return independent_record(default_aircraft(), default_derivatives(),
                                  lambda t: (aileron(t) + doublet(t), rudder(t)), duration=duration, name="mc-jet")
    da = multistep("3-2-1-1", 0.72, 2 * DEG, 1.0, rise_time=0.2)
    dr = multistep("3-2-1-1", 0.72, 2 * DEG, 8.0, rise_time=0.2)
    return simulate_lateral(combination(da=da, dr=dr, duration=min(duration, 20.0), name="mc-lateral"))


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--model", choices=("independent", "lateral"), default="independent")
    ap.add_argument("--runs", type=int, default=100)
    ap.add_argument("--noise-pct", type=float, default=2.0, help="noise, %% of each channel's maximum amplitude")
    ap.add_argument("--seed", type=int, default=1000, help="first noise seed")
    ap.add_argument("--csv", default=None, help="write the per-run estimates here")
    ap.add_argument("--smoke", action="store_true", help="the smallest case (2 runs of 16 s): that it runs, not a study")
    a = ap.parse_args(argv)
    if a.smoke:
        a.runs = 2
    clean = clean_record(a.model, 16.0 if a.smoke else 30.0)
    truth = clean.meta["truth"]
    rows, t0, not_conv = [], time.perf_counter(), 0
    for k in range(a.runs):
        est = OutputError().fit(add_noise(clean, a.noise_pct, a.seed + k))
        not_conv += not est.diagnostics["converged"]
        row = {"seed": a.seed + k, "iterations": est.diagnostics["iterations"]}
        for p in LATERAL_PARAMETERS:
            row[p] = est.value(p)
            row[p + ":crb"] = est.diagnostics["cramer_rao_std"][p]
            row[p + ":std"] = est.std(p)
        rows.append(row)
    dt = time.perf_counter() - t0
    df = pd.DataFrame(rows)
    if a.csv:
        df.to_csv(a.csv, index=False)
    print(f"{a.model}: {a.runs} runs, {len(clean)} samples, {a.noise_pct:g} % noise, {dt:.1f} s "
          f"({dt / a.runs:.2f} s per fit, mean {df['iterations'].mean():.1f} iterations), not converged: {not_conv}")
    print(f"{'param':8s} {'truth':>8s} {'mean':>9s} {'bias/sd':>8s} {'spread':>8s} {'CRB':>8s} {'ratio':>6s} "
          f"{'reported':>8s} {'ratio':>6s} {'in 2sd':>6s}")
    ratios = []
    for p in LATERAL_PARAMETERS:
        v = df[p].to_numpy()
        sd = v.std(ddof=1)
        crb, rep = df[p + ":crb"].mean(), df[p + ":std"].mean()
        cover = np.mean(np.abs(v - truth[p]) < 2 * df[p + ":std"].to_numpy())
        ratios.append(sd / crb)
        print(f"{p:8s} {truth[p]:8.4f} {v.mean():9.4f} {(v.mean() - truth[p]) / sd:+8.2f} {sd:8.5f} {crb:8.5f} "
              f"{sd / crb:6.2f} {rep:8.5f} {sd / rep:6.2f} {cover:6.2f}")
    ratios = np.array(ratios)
    print(f"spread / CRB: min {ratios.min():.2f}, max {ratios.max():.2f}, rms {math.sqrt(np.mean(ratios ** 2)):.2f}; "
          f"relative uncertainty of each ratio from {a.runs} runs ~ {1 / math.sqrt(2 * (a.runs - 1)):.0%}")


if __name__ == "__main__":
    main()
