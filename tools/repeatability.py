"""Monte-Carlo of flight pairs: are the reported stds honest against the difference between two flights?

Per pair, two elevator flights of the same aircraft with fresh ``--noise-pct`` % measurement noise
each (:func:`flightid.noise.add_noise`), every method estimated on each flight alone, then
:func:`flightid.repeatability` (z = (a - b) / sqrt(std_a² + std_b²) per derivative; offsets
kept out). Printed per method, over all pairs and derivatives: RMS(z) (about 1 for honest
stds; ± its standard error from the spread between pairs), the fraction with |z| <= 2 (about
0.95), the median of the pairs' own RMS(z), the fraction of pairs whose chi-square test says
"stds too small" (upper tail below 0.5 %, the two-sided 1 % of the report's verdict; with
uncorrelated derivatives about 0.005, more where a flight's derivatives are correlated, as the
test knows only the stds), and per derivative its RMS(z) over the pairs.

``--generator independent`` (default): the light jet of ``flightid.simulation.independent.longitudinal``
(a simulator sharing no code with flightid; offset flow and acceleration sensors, thrust line),
flight A the default 3-2-1-1, flight B a shorter, larger one starting later.
``--generator jsbsim``: the JSBSim ATTAS elevator 3-2-1-1 (``preset("elv3211")``) at ``--speed``
kn EAS, the same manoeuvre with different noise seeds.

    python3 tools/repeatability.py [--pairs 20] [--generator independent|jsbsim] [--noise-pct 2]
                                   [--methods ls,oem,delta-refined] [--speed 160] [--workers 1] [-o DIR]
                                   [--smoke]

``-o DIR`` writes ``pairs.csv`` (every pair's repeatability table) and ``summary.csv``.

``--real``: the real ATTAS records (reconstructed as tools/configs says, through the defaults
matrix's cache in ``--records``), split where both parts are excited: fAttasElv1 in halves, the
aileron and the rudder manoeuvre of fAttasAilRud1 each in halves, and the two manoeuvres against
each other. Every method on each part alone; RMS(z) over the derivatives both parts determine
(offsets left out), with each method's default std ("after") and, for the methods with a block
jackknife (``jackknife_blocks``), the std without it ("before": the widest of the plain and the
coloured-residual bound, read from the same fit's diagnostics).

Not a :mod:`flightid.campaign`: a pair is two flights estimated apart and compared with each
other, which a campaign (one data reduction per run, its estimates against the truth) does not
do; it refuses [repeatability] for the same reason.
"""

from __future__ import annotations

import argparse
import math
import time
import warnings
from functools import partial

import numpy as np
import pandas as pd

import defaults_matrix as dm
from tables_out import write_tables
from flightid import repeatability
from flightid.estimators import REGISTRY, make_estimator
from flightid.report.repeatability import SIGNIFICANCE, exclusion, summary
from flightid.noise import add_noise

SENSORS = dict(flow_position=(6.0, 0.0, 0.3), accel_position=(0.5, 0.0, 0.2), moment_reference=(0.15, 0.0, 0.0))


def clean_flights(generator: str, speed: float) -> tuple:
    """The two noiseless flights (A, B) every pair adds its own noise to."""
    if generator == "jsbsim":
        from flightid.manoeuvres import preset
        from flightid.simulation.jsbsim import simulate_jsbsim

        rec = simulate_jsbsim(preset("elv3211"), speed)
        return rec, rec
    from flightid.simulation.independent import longitudinal as lon

    b_input = lon.elevator_3211(unit=0.5, amplitude=-0.03, start=1.5)
    return lon.independent_longitudinal_record(**SENSORS), lon.independent_longitudinal_record(inputs=b_input, **SENSORS)


def one_pair(k: int, flights: tuple, noise: float, methods: list) -> pd.DataFrame:
    """The repeatability table of pair ``k`` (noise seeds 2k and 2k + 1), every method."""
    recs = []
    for name, clean, seed in (("A", flights[0], 2 * k), ("B", flights[1], 2 * k + 1)):
        rec = add_noise(clean, noise, seed=seed)
        rec.name = name
        recs.append(rec)
    tables = []
    for m in methods:
        method, options = registry_method(m)
        ests = {r.name: make_estimator(method, **axis_option(method, "longitudinal"), **options).fit(r) for r in recs}
        tables.append(repeatability(ests, m).assign(pair=k))
    return pd.concat(tables, ignore_index=True)


#: Methods of one axis, without an ``axis`` option.
ONE_AXIS = {"fdoe": "lateral", "delta-oe": "longitudinal"}


def axis_option(method: str, axis: str) -> dict:
    """The ``axis`` option, for the methods that take one."""
    return {} if method in ONE_AXIS else {"axis": axis}


def registry_method(name: str) -> tuple[str, dict]:
    """A registry name as it is, or METHOD-MODE as the method and its mode option."""
    if name in REGISTRY:
        return name, {}
    method, _, mode = name.partition("-")
    return method, ({"mode": mode} if mode else {})


def measure(pairs: pd.DataFrame) -> pd.DataFrame:
    """Per method, over every pair and derivative compared."""
    rows = []
    for m, g in pairs[pairs["used"]].groupby("method", sort=False):
        per_pair = pd.concat([summary(p).assign(pair=k) for k, p in g.groupby("pair")])
        rms = math.sqrt(float(np.mean(g["z"] ** 2)))
        # the pairs are independent, a pair's derivatives are not: the standard error from the pairs
        mean_z2 = g.groupby("pair")["z"].apply(lambda z: float(np.mean(z ** 2)))
        rows.append({"method": m, "pairs": g["pair"].nunique(), "derivatives": g["parameter"].nunique(),
                     "rms_z": rms, "rms_z_se": float(mean_z2.std(ddof=1) / math.sqrt(len(mean_z2)) / (2 * rms)),
                     "within_2": float(np.mean(np.abs(g["z"]) <= 2.0)),
                     "median_pair_rms_z": float(per_pair["rms_z"].median()),
                     "pairs_too_small": float(np.mean(per_pair["p_value"] < SIGNIFICANCE / 2)),
                     **{f"rms_z {p}": math.sqrt(float(np.mean(q["z"] ** 2)))
                        for p, q in g.groupby("parameter", sort=False)}})
    return pd.DataFrame(rows)


def print_table(table: pd.DataFrame) -> None:
    print(f"{'method':14s} {'pairs':>5s} {'RMS(z)':>14s} {'|z|<=2':>7s} {'median pair RMS(z)':>19s} "
          f"{'pairs rejected (stds too small, 1 %)':>37s}")
    for r in table.to_dict("records"):
        rms = f"{r['rms_z']:.2f} ± {r['rms_z_se']:.2f}"
        print(f"{r['method']:14s} {r['pairs']:5d} {rms:>14s} {r['within_2']:7.2f} "
              f"{r['median_pair_rms_z']:19.2f} {r['pairs_too_small']:37.2f}")
    for r in table.to_dict("records"):
        per = ", ".join(f"{k.split(' ', 1)[1]} {v:.2f}" for k, v in r.items() if k.startswith("rms_z "))
        print(f"{r['method']}: RMS(z) per derivative: {per}")


#: The real splits: (name, axis, row of the defaults matrix, how it is cut: "halves" or the other row).
REAL_SPLITS = (("Elv1 halves", "longitudinal", "attas-elv1", "halves"),
               ("aileron halves", "lateral", "attas-ailrud1-m1", "halves"),
               ("rudder halves", "lateral", "attas-ailrud1-m2", "halves"),
               ("aileron vs rudder", "lateral", "attas-ailrud1-m1", "attas-ailrud1-m2"))


def real_parts(records_dir: str, row: str, cut: str) -> tuple:
    """The two parts of a real split (reconstructed records, cached in ``records_dir``)."""
    dm.RECORDS_DIR[0] = records_dir
    rec = dm.ROWS[row][1](0)
    if cut != "halves":
        return rec, dm.ROWS[cut][1](0)
    mid = 0.5 * (rec.t[0] + rec.t[-1])
    return rec.window(None, mid), rec.window(mid, None)


def split_z(a, b) -> dict:
    """RMS(z) of two estimates over the derivatives both determine (offsets left out), with the
    stds after and before the jackknife."""
    names = [p for p in a.parameters if p in b.parameters and not p.endswith("_0")
             and exclusion("a", a, p) is None and exclusion("b", b, p) is None]
    out = {"derivatives": len(names)}
    for when, std in (("after", lambda e, p: e.std(p)), ("before", dm.std_before)):
        z = [(a.value(p) - b.value(p)) / math.hypot(std(a, p), std(b, p)) for p in names]
        out[when] = math.sqrt(float(np.mean(np.square(z)))) if z else float("nan")
    return out


def real_table(records_dir: str, methods: list) -> pd.DataFrame:
    """RMS(z) before and after, per method and real split; the seconds per fit."""
    rows = []
    for split, axis, row, cut in REAL_SPLITS:
        parts = real_parts(records_dir, row, cut)
        for m in methods:
            method, options = registry_method(m)
            if ONE_AXIS.get(method, axis) != axis:
                continue  # a method of the other axis only
            t0 = time.perf_counter()
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                ests = [make_estimator(method, **axis_option(method, axis), **options).fit(r) for r in parts]
            rows.append({"split": split, "method": m, **split_z(*ests),
                         "seconds_per_fit": (time.perf_counter() - t0) / 2})
            print(f"{split:18s} {m:14s} before {rows[-1]['before']:.2f} after {rows[-1]['after']:.2f} "
                  f"({rows[-1]['derivatives']} derivatives, {rows[-1]['seconds_per_fit']:.1f} s a fit)", flush=True)
    return pd.DataFrame(rows)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--pairs", type=int, default=20, help="number of flight pairs")
    ap.add_argument("--generator", choices=("independent", "jsbsim"), default="independent")
    ap.add_argument("--noise-pct", type=float, default=2.0, help="%% of each channel's amplitude")
    ap.add_argument("--methods", default="ls,oem",
                    help=f"any of {', '.join(REGISTRY)}; METHOD-MODE sets a mode (delta-refined, delta-paper)")
    ap.add_argument("--speed", type=float, default=160.0, help="kn EAS (jsbsim)")
    ap.add_argument("--workers", type=int, default=1, help="processes (the pairs are independent)")
    ap.add_argument("-o", "--output", default=None, help="folder for pairs.csv and summary.csv")
    ap.add_argument("--real", action="store_true", help="the real ATTAS splits (halves, manoeuvres) instead of pairs")
    ap.add_argument("--records", default="defaults-matrix/records",
                    help="folder of the reconstructed real records (--real; shared with tools/defaults_matrix.py)")
    ap.add_argument("--smoke", action="store_true", help="the smallest case (one pair, ls): that it runs, not a study")
    a = ap.parse_args(argv)
    if a.smoke:
        a.pairs, a.methods, a.workers, a.real = 1, "ls", 1, False
    methods = [m for m in a.methods.split(",") if m]
    unknown = [m for m in methods if registry_method(m)[0] not in REGISTRY]
    if unknown or a.pairs < 1:
        ap.error(f"unknown method {unknown[0]}" if unknown else "--pairs must be at least 1")
    if a.real:
        table = real_table(a.records, methods)
        print(table.pivot(index="method", columns="split", values=["before", "after"]).round(2).to_string())
        write_tables(a.output, real=table)
        return
    started = time.perf_counter()
    flights = clean_flights(a.generator, a.speed)
    work = partial(one_pair, flights=flights, noise=a.noise_pct, methods=methods)
    if a.workers > 1:
        from multiprocessing import get_context

        with get_context("spawn").Pool(a.workers) as pool:
            parts = pool.map(work, range(a.pairs))
    else:
        parts = [work(k) for k in range(a.pairs)]
    pairs = pd.concat(parts, ignore_index=True)
    table = measure(pairs)
    print(f"{a.generator}: {len(flights[0])} samples per flight, {a.noise_pct:g} % noise, {a.pairs} pairs, "
          f"{time.perf_counter() - started:.0f} s with {a.workers} worker(s)")
    print_table(table)
    print("(honest stds: RMS(z) 1 within its standard error (from the spread between pairs), |z| <= 2 about "
          "0.95; the chi-square test of one pair uses the stds alone, and a flight's correlated derivatives "
          "make it reject honest stds more often than its level)")
    write_tables(a.output, pairs=pairs, summary=table)


if __name__ == "__main__":
    main()
