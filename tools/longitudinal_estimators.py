"""Accuracy and speed of ls and the Delta method (refined, paper) on the longitudinal axis.

JSBSim ATTAS, elevator 3-2-1-1 (``preset("elv3211")``) at each ``--speeds`` (kn EAS):
noiseless, a table per speed of truth (the sidecar's, the JSBSim tables'), each method's
estimate, std and error in %, with each method's fit time; then ``--seeds`` noise seeds at
``--noise-pct`` % (``flightid.noise.add_noise``: each longitudinal channel's largest excursion
from trim): per method and parameter, bias and RMS error in %, and the RMS and
largest |error| / reported std.

    python3 tools/longitudinal_estimators.py [--speeds 160,220] [--seeds 10] [--noise-pct 2]
                                             [--methods ls,refined,paper] [--workers 1] [--smoke]

The noise seeds run as a campaign (:mod:`flightid.campaign`: one run per seed).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from campaign_runs import campaign_table, per_method
from flightid.estimators import make_estimator
from flightid.manoeuvres import preset
from flightid.records import LONGITUDINAL_PARAMETERS
from flightid.simulation.jsbsim import simulate_jsbsim

#: Name -> the method, as a campaign's [[methods]] entry.
METHODS = {"ls": {"method": "ls", "axis": "longitudinal"},
           "refined": {"method": "delta-refined", "axis": "longitudinal"},
           "paper": {"method": "delta-paper", "axis": "longitudinal"}}


def timed_fit(method: str, record):
    started = time.perf_counter()
    est = make_estimator(**METHODS[method]).fit(record)
    return est, time.perf_counter() - started


def noiseless_table(record, methods) -> None:
    truth = record.meta["truth"]
    fits = {m: timed_fit(m, record) for m in methods}
    print(f"{'parameter':10s} {'truth':>9s} " + " ".join(f"{m + ' (std)':>24s} {'err %':>8s}" for m in methods))
    for k in LONGITUDINAL_PARAMETERS:
        cells = []
        for m in methods:
            e = fits[m][0].parameters[k]
            std = f"{e['std']:.1e}" if e.get("std") is not None else "-"
            cells.append(f"{e['value']:+12.5f} ({std:>8s}) {100 * (e['value'] / truth[k] - 1):+8.3f}")
        print(f"{k:10s} {truth[k]:+9.4f} " + " ".join(cells))
    print("fit time: " + ", ".join(f"{m} {fits[m][1]:.2f} s" for m in methods))


def noise_study(speed: float, methods, seeds: int, pct: float, workers: int) -> None:
    config = {"title": f"elv3211 at {speed:g} kn, {pct:g} % noise",
              "defaults": {"model": "jsbsim", "case": "elv3211", "speed_kts": speed, "noise_pct": pct},
              "grid": {"seed": {"start": 0, "stop": seeds}},
              "methods": [{**METHODS[m], "label": m} for m in methods]}
    table = campaign_table(config, workers=workers)
    truth = table.groupby("parameter")["truth"].first()
    for m, fits in per_method(table).items():
        seconds = table[table["method"] == m].groupby("seed")["fit_time_s"].first()
        print(f"  {m}: mean fit time {seconds.mean():.2f} s")
        print(f"  {'parameter':10s} {'bias %':>8s} {'RMS %':>8s} {'RMS z':>7s} {'max |z|':>8s}")
        for k in LONGITUDINAL_PARAMETERS:
            e = 100 * (fits[k].to_numpy() / truth[k] - 1)
            zz = ((fits[k] - truth[k]) / fits[k + ":std"]).dropna().to_numpy()
            zs = f"{np.sqrt(np.mean(zz ** 2)):7.2f} {np.max(np.abs(zz)):8.2f}" if len(zz) else f"{'-':>7s} {'-':>8s}"
            print(f"  {k:10s} {np.mean(e):+8.3f} {np.sqrt(np.mean(e ** 2)):8.3f} {zs}")


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--speeds", default="160,220")
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--noise-pct", type=float, default=2.0)
    ap.add_argument("--methods", default="ls,refined,paper", help=f"of {','.join(METHODS)}")
    ap.add_argument("--workers", type=int, default=1, help="Dask workers of the noise seeds' campaign")
    ap.add_argument("--smoke", action="store_true",
                    help="the smallest case (160 kn, ls, 2 noise seeds): that it runs, not a study")
    a = ap.parse_args(argv)
    if a.smoke:
        a.speeds, a.seeds, a.methods = "160", 2, "ls"
    methods = [m for m in a.methods.split(",") if m]
    for kn in (float(s) for s in a.speeds.split(",")):
        record = simulate_jsbsim(preset("elv3211"), kn)
        print(f"\n== elv3211 at {kn:g} kn, noiseless")
        noiseless_table(record, methods)
        if a.seeds:
            print(f"\n== elv3211 at {kn:g} kn, {a.noise_pct:g} % noise, {a.seeds} seeds")
            noise_study(kn, [m for m in methods if m != "paper"], a.seeds, a.noise_pct, a.workers)


if __name__ == "__main__":
    main()
