"""Monte-Carlo check of the output-error Cramer-Rao bounds.

The same clean record, fresh 2 % measurement noise each run (flightid.sensors.add_noise, the
paper's noise): the spread of the estimates over the runs is compared with the mean
Cramer-Rao standard deviation (plain, and as reported: max of plain and the
coloured-residual correction). For white noise the ratio spread / bound should be near 1;
the issue asks for agreement within a factor 2. Also reported: the bias in units of the
spread, and how often the truth lies within 2 reported std.

Models: ``jet`` (the independent solve_ivp simulator of tests/test_output_error.py, an
aircraft the project has never seen) and ``lateral`` (the project's 3-DOF model, ramped
aileron and rudder 3-2-1-1).

    python3 tools/montecarlo_oem.py [--model jet|lateral] [--runs 100] [--noise 2] [--csv OUT.csv]
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))

from flightid.estimators.output_error import OutputError  # noqa: E402
from flightid.manoeuvres import DEG, combination, multistep  # noqa: E402
from flightid.records import PARAMETERS  # noqa: E402
from flightid.sensors import add_noise  # noqa: E402
from flightid.simulation.lateral import simulate_lateral  # noqa: E402


def clean_record(model: str):
    if model == "jet":
        from test_output_error import jet_manoeuvre, jet_record

        return jet_record(jet_manoeuvre())
    da = multistep("3-2-1-1", 0.72, 2 * DEG, 1.0, rise_time=0.2)
    dr = multistep("3-2-1-1", 0.72, 2 * DEG, 8.0, rise_time=0.2)
    return simulate_lateral(combination(da=da, dr=dr, duration=20.0, name="mc-lateral"))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--model", choices=("jet", "lateral"), default="jet")
    ap.add_argument("--runs", type=int, default=100)
    ap.add_argument("--noise", type=float, default=2.0, help="noise, %% of each channel's maximum amplitude")
    ap.add_argument("--seed", type=int, default=1000, help="first noise seed")
    ap.add_argument("--csv", default=None, help="write the per-run estimates here")
    a = ap.parse_args()

    clean = clean_record(a.model)
    truth = clean.meta["truth"]
    rows, t0, not_conv = [], time.perf_counter(), 0
    for k in range(a.runs):
        est = OutputError().fit(add_noise(clean, a.noise, a.seed + k))
        not_conv += not est.diagnostics["converged"]
        row = {"seed": a.seed + k, "iterations": est.diagnostics["iterations"]}
        for p in PARAMETERS:
            row[p] = est.value(p)
            row[p + ":crb"] = est.diagnostics["cramer_rao_std"][p]
            row[p + ":std"] = est.std(p)
        rows.append(row)
    dt = time.perf_counter() - t0
    df = pd.DataFrame(rows)
    if a.csv:
        df.to_csv(a.csv, index=False)
    print(f"{a.model}: {a.runs} runs, {len(clean)} samples, {a.noise:g} % noise, {dt:.1f} s "
          f"({dt / a.runs:.2f} s per fit, mean {df['iterations'].mean():.1f} iterations), not converged: {not_conv}")
    print(f"{'param':8s} {'truth':>8s} {'mean':>9s} {'bias/sd':>8s} {'spread':>8s} {'CRB':>8s} {'ratio':>6s} "
          f"{'reported':>8s} {'ratio':>6s} {'in 2sd':>6s}")
    ratios = []
    for p in PARAMETERS:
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
