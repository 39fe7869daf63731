"""Local derivatives along the record (docs/studies/local_derivatives.md): the refined Delta
method's per-sample derivative, stepwise regression's chosen model and the truth, binned by
alpha (or beta), on simulated records with a known extra term.

    python tools/local_derivatives.py [--seeds 10] [--figure docs/figures/local_derivatives.png] [--cases TEXT]
        [--decay 0.01] [--smoke]

Not a :mod:`flightid.campaign`: the study is of a derivative as a function of a flow angle
(per-sample readouts and the chosen model's slope along the record), not of an estimator's
derivatives, which is what a campaign's table holds.

The records (:data:`CASES`): the generators of tools/stepwise_study.py with a power of alpha in
CL or Cm (the independent longitudinal generator's 3-2-1-1, the JSBSim ATTAS on elv3211 and on
qstall with the stall off) or of beta in Cn (case 5, the JSBSim ATTAS and the 3-DOF model),
1 % noise, seeds 1 to ``--seeds``. Per record and seed:

- the refined Delta method (tools/local_slopes.py's settings, one network): its per-sample
  derivative of the coefficient by the variable (the perturbation read at each sample);
- stepwise regression (``flightid.structure``, defaults): the chosen model's dC/dx along the
  record (:func:`flightid.estimators.stepwise.derivative_along`), whatever terms it kept, with
  the std of each bin's mean from the refit's covariance;
- the truth: the simulator's linear derivative plus the slope of the known term.

The bins: equal widths of the variable (as the record measures it, at the CG) between its 2nd
and 98th percentiles on seed 1's record, the same for every seed. Printed per record: per bin
the samples, the Delta's mean over seeds with the std over seeds and the mean std within the
bins (the per-sample spread), stepwise's mean with the mean refit std and the std over seeds,
the truth; each mean's error from the truth (:func:`summary`); the extra terms stepwise kept
per seed; the seconds. ``--figure``: a panel a record.

``--cases TEXT``: only the cases whose label holds TEXT; ``--decay``: the refined Delta's weight
decay (default tools/local_slopes.py's). ``--smoke``: the independent Cm alpha^2 record, two
seeds, no figure.
"""

from __future__ import annotations

import argparse
import time
import warnings
from pathlib import Path

import numpy as np

from flightid.estimators.stepwise import derivative_along
from flightid.estimators.structure import structure
from flightid.manoeuvres import preset
from flightid.models.model_file import contract_terms
from flightid.models.terms import term_columns
from flightid.simulation import simulate
from local_slopes import DELTA_DECAY, band_figure, refined_local
from stepwise_study import GENERATORS, LONGITUDINAL_GENERATORS, longitudinal_record

#: label -> (axis, generator label in tools/stepwise_study.py, coefficient, variable)
CASES = {"independent, Cm alpha^2 = -10 (3-2-1-1)": ("longitudinal", "independent, Cm alpha^2", "Cm", "alpha"),
         "independent, CL alpha^2 = -20 (3-2-1-1)": ("longitudinal", "independent, CL alpha^2", "CL", "alpha"),
         "JSBSim, Cm alpha^2 = -5 (qstall, stall off)": (
             "longitudinal", "JSBSim, Cm alpha^2 (qstall, stall off)", "Cm", "alpha"),
         "JSBSim, Cm alpha^2 = -20 (elv3211)": ("longitudinal", "JSBSim, Cm alpha^2 (elv3211)", "Cm", "alpha"),
         "JSBSim, Cn beta^3 = -60 (case 5)": ("lateral", "JSBSim", "Cn", "beta"),
         "3-DOF, Cn beta^3 = -40 (case 5)": ("lateral", "3-DOF", "Cn", "beta")}
#: Equal-width bins of the variable.
BINS = 8
#: The variable's range binned: these percentiles of seed 1's record.
RANGE_PERCENTILES = (2.0, 98.0)


def case_record(label: str, seed: int):
    """The record of case ``label`` at ``seed`` (1 % noise) and its known terms {"Cm_alpha2": K}."""
    axis, generator, _, _ = CASES[label]
    if axis == "lateral":
        model, nonlinear, case = GENERATORS[generator]
        return simulate(preset(case), model, noise_pct=1.0, seed=seed, nonlinear=nonlinear), nonlinear
    simulator, nonlinear, case = LONGITUDINAL_GENERATORS[generator]
    return longitudinal_record(simulator, nonlinear, case, seed), nonlinear


def true_slope(rec, nonlinear: dict, coef: str, variable: str, x: np.ndarray) -> np.ndarray:
    """The truth's dC/dx at x: the simulator's linear derivative plus N K x^(N-1) of each known
    power term C_xN = K of this coefficient and variable."""
    out = np.full(len(x), float(rec.meta["truth"][f"{coef}_{variable}"]))
    for name, k in nonlinear.items():
        c, _, term = name.partition("_")
        if c == coef and term[:-1] == variable and term[-1].isdigit():
            out += int(term[-1]) * k * x ** (int(term[-1]) - 1)
    return out


def one_seed(label: str, seed: int, decay: float = DELTA_DECAY) -> dict:
    """Per sample of one record: the variable, the Delta's, stepwise's and the truth's
    derivative, stepwise's gradient rows and covariance, the extra terms it kept; the seconds."""
    axis, _, coef, variable = CASES[label]
    rec, nonlinear = case_record(label, seed)
    t0 = time.perf_counter()
    delta = refined_local(rec, axis, variable, ensemble=1, decay=decay)
    t1 = time.perf_counter()
    result = structure(rec, axis)
    slope, G, C = derivative_along(result, rec, coef, variable)
    x = term_columns(rec, axis, [variable])[variable].to_numpy()
    extra = [t for t in result.coefficients[coef].terms if t not in contract_terms(axis)[coef]]
    return {"x": x, "delta": np.asarray(delta.diagnostics["per_point"][f"{coef}_{variable}"]), "stepwise": slope,
            "G": G, "C": C, "truth": true_slope(rec, nonlinear, coef, variable, x), "extra": extra,
            "seconds": (t1 - t0, time.perf_counter() - t1)}


def bin_edges(runs: list[dict]) -> np.ndarray:
    """:data:`BINS` equal widths over seed 1's :data:`RANGE_PERCENTILES` of the variable: the
    same bins for every seed, so that their means over seeds are of one range of the variable."""
    return np.linspace(*np.percentile(runs[0]["x"], RANGE_PERCENTILES), BINS + 1)


def per_seed(run: dict, lo: float, hi: float) -> tuple | None:
    """One seed's bin [lo, hi]: the Delta's mean and std, stepwise's mean and the std of that
    mean from the refit's covariance, the truth's mean, the samples; None under two samples."""
    m = (run["x"] >= lo) & (run["x"] <= hi)
    if m.sum() < 2:
        return None
    g = run["G"][m].mean(axis=0)
    return (run["delta"][m].mean(), run["delta"][m].std(ddof=1), run["stepwise"][m].mean(),
            float(np.sqrt(max(g @ run["C"] @ g, 0.0))), run["truth"][m].mean(), int(m.sum()))


def _spread(v) -> float:
    return float(np.std(v, ddof=1)) if len(v) > 1 else float("nan")


def binned(runs: list[dict]) -> list[dict]:
    """Per bin (:func:`bin_edges`): centre, samples (seed 1), the Delta's and stepwise's means
    over seeds with their stds, the truth, and per set of extra terms stepwise kept
    {terms: (its mean, mean refit std, seeds)}."""
    edges, rows = bin_edges(runs), []
    for lo, hi in zip(edges[:-1], edges[1:]):
        per = [(r, v) for r in runs if (v := per_seed(r, lo, hi)) is not None]
        if not per:
            continue
        d, dsd, sw, ssd, truth, n = np.array([v for _, v in per]).T
        choice = {}
        for r, v in per:
            choice.setdefault(", ".join(r["extra"]) or "none", []).append(v)
        rows.append({"centre": 0.5 * (lo + hi), "n": int(n[0]), "delta": d.mean(), "delta_seeds": _spread(d),
                     "delta_bin": dsd.mean(), "stepwise": sw.mean(), "stepwise_std": ssd.mean(),
                     "stepwise_seeds": _spread(sw), "truth": truth.mean(),
                     "by_choice": {k: (np.mean([v[2] for v in vs]), np.mean([v[3] for v in vs]), len(vs))
                                   for k, vs in choice.items()}})
    return rows


def choice_table(variable: str, rows: list[dict]) -> list[str]:
    """Stepwise's derivative per set of extra terms it kept (where the seeds differ)."""
    choices = list(dict.fromkeys(k for r in rows for k in r["by_choice"]))
    if len(choices) < 2:
        return []
    seeds = {k: max(r["by_choice"].get(k, (0, 0, 0))[2] for r in rows) for k in choices}
    lines = ["", "Stepwise by the terms it kept (mean +- mean refit std):", "",
             f"| {variable} (deg) | truth | " + " | ".join(f"{k} ({seeds[k]} seeds)" for k in choices) + " |",
             "|" + " --- |" * (2 + len(choices))]
    for r in rows:
        cells = [f"{r['by_choice'][k][0]:.3f} +- {r['by_choice'][k][1]:.3f}" if k in r["by_choice"] else "–"
                 for k in choices]
        lines.append(f"| {np.degrees(r['centre']):.2f} | {r['truth']:.3f} | " + " | ".join(cells) + " |")
    return lines


def summary(rows: list[dict]) -> str:
    """The bins' error of each mean (over seeds) from the truth, root mean square weighted by
    the bins' samples, beside the truth's change across the bins: how much of the derivative's
    variation with the variable each method follows."""
    n = np.array([r["n"] for r in rows], dtype=float)
    truth = np.array([r["truth"] for r in rows])
    error = {name: np.array([r[k] for r in rows]) - truth for k, name in (("delta", "Delta"), ("stepwise", "stepwise"))}
    parts = [f"{k} {np.sqrt(np.sum(n * e ** 2) / n.sum()):.3f} (largest "
             f"{np.abs(e).max():.3f}, at {np.degrees(rows[int(np.argmax(np.abs(e)))]['centre']):.2f} deg)"
             for k, e in error.items()]
    return (f"Error from the truth (RMS over the bins, weighted by samples; the largest bin's): {'; '.join(parts)}; "
            f"the truth changes by {truth.max() - truth.min():.3f} across the bins.")


def table(label: str, rows: list[dict], runs: list[dict]) -> str:
    _, _, coef, variable = CASES[label]
    head = (f"| {variable} (deg) | samples | Delta d{coef}/d{variable} | Delta std over seeds | Delta std in bin | "
            "stepwise | stepwise refit std | stepwise std over seeds | truth |")
    lines = [f"### {label}", "", head, "|" + " --- |" * 9]
    for r in rows:
        lines.append(f"| {np.degrees(r['centre']):.2f} | {r['n']} | {r['delta']:.3f} | {r['delta_seeds']:.3f} | "
                     f"{r['delta_bin']:.3f} | {r['stepwise']:.3f} | {r['stepwise_std']:.3f} | "
                     f"{r['stepwise_seeds']:.3f} | {r['truth']:.3f} |")
    kept = {}
    for k, r in enumerate(runs):
        kept.setdefault(", ".join(r["extra"]) or "none", []).append(str(k + 1))
    dt, st = np.mean([r["seconds"][0] for r in runs]), np.mean([r["seconds"][1] for r in runs])
    lines += ["", summary(rows), "", f"Stepwise's extra terms in {coef}: " + "; ".join(f"{t} (seeds {', '.join(v)})" for t, v in kept.items())
              + f". Seconds per record (mean): Delta {dt:.1f}, stepwise {st:.2f}; {len(runs[0]['x'])} samples."]
    return "\n".join(lines + choice_table(variable, rows))


def panel(label: str, rows: list[dict]) -> dict:
    _, _, coef, variable = CASES[label]
    x = np.degrees([r["centre"] for r in rows])
    pick = (lambda k: [r[k] for r in rows])
    return {"title": label, "xlabel": f"{variable} (deg)", "ylabel": f"d{coef}/d{variable} (1/rad)", "series": [
        {"x": x, "y": pick("delta"), "std": pick("delta_seeds"), "fmt": "o-", "color": "C0",
         "label": "refined Delta, local", "band_label": "Delta, std over seeds"},
        {"x": x, "y": pick("stepwise"), "std": pick("stepwise_std"), "fmt": "s--", "color": "C1",
         "label": "stepwise model", "band_label": "stepwise, refit std"},
        {"x": x, "y": pick("truth"), "fmt": "-", "color": "k", "label": "truth"}]}


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=10, help="noise seeds per record (default 10)")
    ap.add_argument("--figure", default=None, help="PNG of the local derivatives (default: none)")
    ap.add_argument("--smoke", action="store_true", help="one record, two seeds, no figure")
    ap.add_argument("--cases", default=None, help="only the cases whose label holds this text (default: all)")
    ap.add_argument("--decay", type=float, default=DELTA_DECAY,
                    help=f"the refined Delta's weight decay (default {DELTA_DECAY}, as tools/stall_study.py)")
    a = ap.parse_args(argv)
    warnings.simplefilter("ignore")  # the estimators' warnings: the tables say what matters here
    labels = list(CASES)[:1] if a.smoke else [k for k in CASES if a.cases is None or a.cases in k]
    seeds = range(1, 3) if a.smoke else range(1, a.seeds + 1)
    panels, t0 = [], time.perf_counter()
    for label in labels:
        runs = [one_seed(label, s, a.decay) for s in seeds]
        rows = binned(runs)
        print(table(label, rows, runs) + "\n")
        panels.append(panel(label, rows))
    print(f"{len(labels)} records x {len(seeds)} seeds: {time.perf_counter() - t0:.0f} s wall")
    if a.figure and not a.smoke:
        band_figure(panels, Path(a.figure), columns=3)
        print(f"wrote {a.figure}")


if __name__ == "__main__":
    main()
