"""Multivariate orthogonal functions against stepwise regression: recovery, invention, refit, time, ATTAS.

Not a :mod:`flightid.campaign`: the study is of the model-structure selection (the terms
``flightid structure`` keeps), not of an estimator's derivatives, which is what a campaign's
table holds.

    python tools/mof_study.py -o OUT [--seeds 10] [--smoke]

The selection methods of ``flightid structure`` (:data:`METHODS`: stepwise regression, and
orthogonal functions in both orders, with the PSE's p counting the ordinary terms or the
retained functions) on the stepwise study's rows (tools/stepwise_study.py):

1. Known extra term (its :data:`GENERATORS`: case 5, 1 % noise, 3-DOF and JSBSim, a yaw cube
   of two sizes and a roll-rate cube): per method the seeds in which exactly the true term is
   kept, and in which every refit derivative of the chosen model (the selection's own least
   squares, coloured-residual stds) is within 3 std of the truth.
2. No term to find (its :data:`NO_TERM` records): the seeds with no extra term.
3. fAttasAilRud1 (tools/configs/attas_ailrud1.toml) and fAttasElv1: the extra terms each method
   keeps per coefficient, and Cn_r and Cy_dr of the refit.
4. Time: one coefficient's selection on a synthetic 50-term pool of 3000 samples, and the
   whole fit of a 3006-sample record (six seeds of case 5 stacked) with a 50-term pool (the
   default lateral pool and :data:`EXTRA`, the first 50).

Writes OUT/summary.md (the tables of docs/studies/mof.md). ``--smoke``: two seeds, the 3-DOF
generator and the 3-DOF no-term record, no real records (that the tool runs, not a study).
"""

from __future__ import annotations

import argparse
import sys
import time
import warnings
from pathlib import Path

import numpy as np
import pandas as pd

from flightid.errors import FlightIDError
from flightid.estimators.orthogonal import _standardised, decompose, orthogonalise, rank_functions
from flightid.estimators.stepwise import candidate_pool, search
from flightid.estimators.structure import structure
from flightid.manoeuvres import preset
from flightid.simulation import simulate
from stepwise_study import GENERATORS, NO_TERM, attas_records, extra_terms, md, true_terms

#: the methods compared: label -> (method, options)
METHODS = {"stepwise": ("stepwise", {}), "mof (greedy order, p = ordinary terms: default)": ("mof", {}),
           "mof, correlation order": ("mof", {"order": "correlation"}),
           "mof, p = retained functions (offit)": ("mof", {"penalty": "functions"}),
           "mof, correlation order, p = functions": ("mof", {"order": "correlation", "penalty": "functions"})}
#: terms beyond the default lateral pool, of which enough make the timing's pool 50 candidates
EXTRA = [f"{x}**4" for x in ("beta", "p", "r", "da", "dr")] + ["beta*p*r", "beta**2*p", "beta**2*r", "beta*abs(p)",
                                                                 "beta*abs(r)", "p*abs(r)", "r*abs(p)",
                                                                 "beta**2*da", "beta**2*dr"]
POOL_50 = (candidate_pool("lateral") + EXTRA)[:50]


def _within(result, truth) -> bool:
    """Every refit parameter of the chosen model that has a truth within 3 std of it."""
    z = [abs(p["value"] - truth[n]) / p["std"] for s in result.coefficients.values()
         for n, p in s.parameters.items() if n in truth and p["std"]]
    return max(z) <= 3.0


def known_terms(seeds, gens) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Part 1: per method and generator the seeds with exactly the true term and with every refit
    derivative within 3 std; and the extra terms kept, with the number of seeds of each."""
    rows, kept = {}, {}
    for g in gens:
        model, nonlinear, case = GENERATORS[g]
        want, values = true_terms(nonlinear, "lateral")
        for seed in seeds:
            rec = simulate(preset(case), model, noise_pct=1.0, seed=seed, nonlinear=nonlinear)
            for label, (method, opts) in METHODS.items():
                result = structure(rec, "lateral", method=method, **opts)
                found = extra_terms(result)
                row = rows.setdefault(label, {})
                key = f"{g} {nonlinear}"
                seen = kept.setdefault(label, {}).setdefault(key, {})
                for c, ts in found.items():
                    for t in ts:
                        seen[f"{c} {t}"] = seen.get(f"{c} {t}", 0) + 1
                row[f"{key}: exactly the true term"] = row.get(f"{key}: exactly the true term", 0) + \
                    all(found[c] == want.get(c, []) for c in found)
                row[f"{key}: refit within 3 std"] = row.get(f"{key}: refit within 3 std", 0) + \
                    _within(result, {**rec.meta["truth"], **values})
    terms = {m: {k: ", ".join(f"{t} ({n})" for t, n in sorted(v.items(), key=lambda x: -x[1])) or "none"
                 for k, v in by.items()} for m, by in kept.items()}
    return pd.DataFrame(rows), pd.DataFrame(terms)


def no_terms(seeds, labels) -> pd.DataFrame:
    """Part 2: per method the seeds with no extra term on each record without one."""
    rows = {}
    for label in labels:
        axis, fly = NO_TERM[label]
        for seed in seeds:
            rec = fly(seed)
            for m, (method, opts) in METHODS.items():
                key = f"no term, {label}: no extra term"
                found = extra_terms(structure(rec, axis, method=method, **opts))
                rows.setdefault(m, {})[key] = rows.get(m, {}).get(key, 0) + (not any(found.values()))
    return pd.DataFrame(rows)


def attas_part(out: Path) -> str:
    """Part 3: the extra terms each method keeps on fAttasAilRud1 and fAttasElv1, and Cn_r, Cy_dr."""
    rows = []
    for name, axis in (("ailrud1", "lateral"), ("elv1", "longitudinal")):
        try:
            recs = attas_records(out, name, axis)
        except FlightIDError as exc:
            return f"real records left out: {exc}\n"
        for label, (method, opts) in METHODS.items():
            result = structure(recs, axis, method=method, **opts)
            found = extra_terms(result)
            params = {n: p for s in result.coefficients.values() for n, p in s.parameters.items()}
            named = {n: f"{params[n]['value']:+.4f} ({params[n]['std']:.4f})" for n in ("Cn_r", "Cy_dr") if n in params}
            rows.append({"record": {"ailrud1": "fAttasAilRud1", "elv1": "fAttasElv1"}[name], "method": label,
                         "seconds": f"{result.seconds:.2f}", "extra terms (total)": sum(len(t) for t in found.values()),
                         **{c: ", ".join(t) or "–" for c, t in found.items()}, **named})
    return "\n\n".join(f"### {rec}\n\n" + md(pd.DataFrame([r for r in rows if r["record"] == rec])
                                             .drop(columns="record").dropna(axis=1))
                       for rec in dict.fromkeys(r["record"] for r in rows)) + "\n"


def speed_part(repeats: int = 3) -> str:
    """Part 4: the selection of one coefficient on 50 synthetic candidates of 3000 samples (best
    of ``repeats``), and whole fits of a stacked 3006-sample record with a 50-term pool."""
    rng = np.random.default_rng(0)
    A = rng.standard_normal((3000, 50))
    y = A[:, :6] @ np.linspace(1, 2, 6) + 0.5 * A[:, 6] * A[:, 7] + 0.1 * rng.standard_normal(3000)
    recs = [simulate(preset("case5"), "lateral", noise_pct=1.0, seed=s, nonlinear={"Cn_beta3": -40.0})
            for s in range(1, 7)]
    rows = []
    for label, (method, opts) in METHODS.items():
        one = min(_one_coefficient(A, y, method, opts) for _ in range(repeats))
        results = [structure(recs, "lateral", method=method, pool="given", terms=POOL_50, **opts) for _ in range(repeats)]
        result = min(results, key=lambda r: r.seconds)
        rows.append({"method": label, "one coefficient, synthetic 50 x 3000 (best of 3)": f"{one:.3f} s",
                     f"whole fit, 3 coefficients, {len(result.pool)} candidates, {result.samples} samples "
                     "(case 5, six seeds stacked; best of 3)": f"{result.seconds:.2f} s"})
    return md(pd.DataFrame(rows))


def _one_coefficient(A, y, method, order: dict) -> float:
    """The seconds of one coefficient's selection on the candidates ``A`` (``order``: mof's options)."""
    t0 = time.perf_counter()
    if method == "stepwise":
        search(A, y, [f"x{i}" for i in range(A.shape[1])], 4.0, 4.0)
    else:
        Z, _ = _standardised(A)
        zc = y - y.mean()
        gen = orthogonalise(Z, zc, (), order.get("order", "greedy"))
        ranking, chosen = rank_functions(gen, zc, [str(j) for j in gen.order], 0, order.get("penalty", "terms"))
        decompose(gen, [r.position - 1 for r in ranking[1:chosen + 1]], zc, 0)
    return time.perf_counter() - t0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("-o", "--output", required=True, help="output folder")
    ap.add_argument("--seeds", type=int, default=10, help="noise seeds per row (default 10)")
    ap.add_argument("--smoke", action="store_true", help="two seeds, the 3-DOF rows only: that it runs")
    args = ap.parse_args(argv)
    warnings.simplefilter("ignore")
    out = Path(args.output)
    out.mkdir(parents=True, exist_ok=True)
    seeds = range(1, 3) if args.smoke else range(1, args.seeds + 1)
    gens = ["3-DOF"] if args.smoke else list(GENERATORS)
    labels = ["3-DOF lateral (case5)"] if args.smoke else list(NO_TERM)
    t0 = time.perf_counter()
    known, kept = known_terms(seeds, gens)
    table = pd.concat([known, no_terms(seeds, labels)])
    table.index.name = f"row (of {len(seeds)} seeds)"
    kept.index.name = "generator"
    parts = ["## Known extra term, and no term to find (case 5 / elv3211, 1 % noise)", md(table.reset_index()),
             "### The extra terms kept (in how many seeds)", md(kept.reset_index()),
             "## Time (2 cores, shared with other helpers)", speed_part()]
    if not args.smoke:
        parts += ["## The real records: extra terms kept", attas_part(out)]
    parts.append(f"Study wall time {time.perf_counter() - t0:.0f} s.")
    text = "\n\n".join(parts) + "\n"
    (out / "summary.md").write_text(text)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
