"""Each output's share of output error's Fisher information and the colour of its residuals, on
the rows of the defaults matrix, and output error with and without its most informative output
(issue 19: an output whose residuals are that coloured is reported, not silently trusted).

Per row and seed, oem with its defaults: per output its share of the Fisher information (the
mean over the axis's free derivatives of its share of each one's, the number the estimator's
rule reads: :mod:`flightid.estimators.output_information`), the same mean over the judged strong
derivatives only (:func:`defaults_matrix.judged`), its residuals' lag-1 autocorrelation and
Durbin-Watson, and whether the rule fired (its warning); then oem
again without the output of the largest share (``--outputs`` without it), whether or not the
rule fired, to measure what dropping it would do. Scores over the judged strong derivatives:
simulated rows ``rel`` RMS relative error, ``z`` RMS(error / own std), ``unident`` how many
are "not identifiable"; real rows ``dev`` RMS relative deviation from the median of ls, fdee,
refined Delta and the oem fit in question, and for fAttasAilRud1 ``d12`` RMS of the two
manoeuvres' relative difference.

Not a :mod:`flightid.campaign`: per fit it keeps each output's share of the Fisher
information and oem refitted without an output, which a campaign's table (each method's
derivatives against the truth) does not carry; its rows are the defaults matrix's independent
generators, not one of a campaign's record sources.

    python3 tools/output_information.py [-o DIR] [--rows a,b] [--seeds 3] [--jobs 1]
                                        [--cache FILE] [--records DIR] [--smoke]

Writes DIR/outputs.csv (one line per output and fit), DIR/fits.csv and DIR/information.md.
"""

from __future__ import annotations

import argparse
import json
import math
import multiprocessing
import sys
import time
import warnings
from pathlib import Path

import numpy as np
import pandas as pd

import defaults_matrix as dm
from flightid.errors import FlightIDError
from flightid.estimators.output_error import OutputError

ROWS = ("transport-plain-lon-clean-h", "transport-plain-lon", "transport-lon-clean-h", "transport-lon",
        "transport-lat", "indep-lat", "indep-lon", "jsbsim-lat-calm", "jsbsim-lat-light", "jsbsim-lon-calm",
        "jsbsim-lon-light", "attas-elv1", "attas-ailrud1", "attas-ailrud1-m1", "attas-ailrud1-m2")
SMOKE_ROWS = ("transport-plain-lon-clean-h",)
#: Methods fitted on the real rows besides oem, for their median.
CONSENSUS = ("ls", "fdee", "delta-refined")


def _values(est, keys) -> dict:
    out = {}
    for k in keys:
        if k in est.parameters:
            out[f"v_{k}"] = est.value(k)
            out[f"s_{k}"] = est.std(k)
            out[f"i_{k}"] = bool(est.parameters[k].get("identifiable", True))
    return out


def _outputs(est, keys) -> list[dict]:
    """Per output of an oem estimate: its mean information share over ``keys``, colour, noise."""
    d = est.diagnostics
    share, fit = d.get("information_share") or {}, d.get("outputs_fit") or {}
    out = []
    for o, f in fit.items():
        s = [share.get(o, {}).get(k) for k in keys]
        s = [v for v in s if v is not None]
        out.append({"output": o, "share": f["information_share"],
                    "share_strong": float(np.mean(s)) if s else float("nan"),
                    "share_max": float(np.max(s)) if s else float("nan"),
                    "lag1": f["lag1_autocorrelation"], "dw": f["durbin_watson"], "residual_std": f["residual_std"]})
    return out


def _fired(est) -> list[str]:
    return list(est.diagnostics.get("dominant_outputs") or [])


def fit_row(task: tuple) -> dict:
    """oem with its defaults and oem without its most informative output, on one row and seed."""
    row, seed = task
    axis = dm.ROWS[row][0]
    out = {"row": row, "seed": seed}
    try:
        rec = dm.record(row, seed)
        keys = dm.judged(rec, axis)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            t0 = time.perf_counter()
            est = OutputError(axis=axis).fit(rec)
            out["time_s"] = time.perf_counter() - t0
            outputs = _outputs(est, keys)
            top = max(outputs, key=lambda o: o["share"])["output"]
            rest = [o["output"] for o in outputs if o["output"] != top]
            without = OutputError(axis=axis, outputs=rest).fit(rec)
        out.update({"outputs": outputs, "fired": _fired(est), "top": top, "keys": keys,
                    "truth": rec.meta.get("truth") if dm.ROWS[row][2] else None,
                    "shares": est.diagnostics.get("information_share"),
                    "parameters": {k: [est.value(k), est.std(k)] for k in est.parameters},
                    "default": _values(est, keys), "without_top": _values(without, keys)})
    except (FlightIDError, ValueError, RuntimeError, np.linalg.LinAlgError) as exc:
        out["failed"] = f"{type(exc).__name__}: {' '.join(str(exc).split())[:200]}"
    return out


def run(tasks: list, jobs: int, cache: Path | None, records: Path, work) -> list[dict]:
    """Every task's result (those in ``cache`` read back), in ``jobs`` processes."""
    done = {}
    if cache is not None and cache.exists():
        for line in cache.read_text().splitlines():
            d = json.loads(line)
            done[tuple(d["task"])] = d
    left = [t for t in tasks if t not in done]
    dm._init_worker(str(records))
    pool = multiprocessing.get_context("spawn").Pool(jobs, dm._init_worker, (str(records),)) if jobs > 1 else None
    sink = cache.open("a") if cache is not None else None
    t0 = time.perf_counter()
    for i, res in enumerate(pool.imap(work, left) if pool else map(work, left), 1):
        res["task"] = list(left[i - 1])
        done[left[i - 1]] = res
        if sink:
            sink.write(json.dumps(res) + "\n")
            sink.flush()
        print(f"[{i}/{len(left)} {time.perf_counter() - t0:.0f}s] {left[i - 1]}", flush=True)
    if pool:
        pool.close()
    return [done[t] for t in tasks]


def consensus_fit(task: tuple) -> dict:
    row, seed, label = task
    return dm.fit_one((row, seed, label))


# ---------------------------------------------------------------------------------------------
def _rms(x) -> float:
    x = np.asarray([v for v in x if v is not None and np.isfinite(v)], float)
    return float(np.sqrt(np.mean(x ** 2))) if len(x) else float("nan")


def _simulated_scores(vals: dict, keys, truth: dict) -> dict:
    rel = [(vals[f"v_{k}"] - truth[k]) / abs(truth[k]) for k in keys if f"v_{k}" in vals and truth.get(k)]
    z = [(vals[f"v_{k}"] - truth[k]) / vals[f"s_{k}"] for k in keys if f"v_{k}" in vals and vals.get(f"s_{k}")]
    return {"rel": _rms(rel), "z": _rms(z), "unident": sum(not vals.get(f"i_{k}", True) for k in keys)}


def _median(fits: list[dict], vals: dict, row: str, keys) -> dict:
    others = [f for f in fits if f["row"] == row and "failed" not in f]
    return {k: float(np.median([f[f"v_{k}"] for f in others if f"v_{k}" in f] + [vals[f"v_{k}"]]))
            for k in keys if f"v_{k}" in vals}


def scores(results: list[dict], consensus: list[dict]) -> pd.DataFrame:
    """One line per row and seed: the default's and the without-top fit's scores."""
    by = {(r["row"], r["seed"]): r for r in results if "failed" not in r}
    lines = []
    for (row, seed), r in by.items():
        line = {"row": row, "seed": seed, "fired": ",".join(r["fired"]) or "-", "top": r["top"]}
        for kind in ("default", "without_top"):
            vals = r[kind]
            if dm.ROWS[row][2]:
                sc = _simulated_scores(vals, r["keys"], r["truth"])
            else:
                med = _median(consensus, vals, row, r["keys"])
                whole = _median(consensus, by.get((dm._whole_flight(row), 0), r)[kind], dm._whole_flight(row),
                                r["keys"])
                sc = {"dev": _rms([(vals[f"v_{k}"] - med[k]) / abs(whole.get(k) or med[k]) for k in med])}
                pair = [by.get((f"attas-ailrud1-m{i}", 0)) for i in (1, 2)] if row == "attas-ailrud1" else None
                if pair and all(pair):
                    a, b = pair[0][kind], pair[1][kind]
                    sc["d12"] = _rms([(a[f"v_{k}"] - b[f"v_{k}"]) / abs(med[k]) for k in med
                                      if f"v_{k}" in a and f"v_{k}" in b])
            line.update({f"{kind}:{k}": v for k, v in sc.items()})
        lines.append(line)
    return pd.DataFrame(lines)


def output_table(results: list[dict]) -> pd.DataFrame:
    rows = [{"row": r["row"], "seed": r["seed"], **o, "fired": o["output"] in r["fired"]}
            for r in results if "failed" not in r for o in r["outputs"]]
    return pd.DataFrame(rows)


def _cell(v) -> str:
    if isinstance(v, (float, np.floating)):
        return "" if not np.isfinite(v) else f"{v:.3g}"
    return str(v)


def markdown(df: pd.DataFrame) -> str:
    lines = ["| " + " | ".join(df.columns) + " |", "|" + "---|" * len(df.columns)]
    return "\n".join(lines + ["| " + " | ".join(_cell(v) for v in row) + " |" for row in df.itertuples(index=False)])


def share_tables(outputs: pd.DataFrame) -> list[pd.DataFrame]:
    """Per axis, per row: each output's information share and lag-1 (means over the seeds)."""
    if outputs.empty:
        return []
    g = outputs.groupby(["row", "output"], sort=False)[["share", "lag1"]].mean().reset_index()
    cells = {(r.row, r.output): f"{r.share:.2f} / {r.lag1:.3f}" for r in g.itertuples()}
    tables = []
    for axis in ("longitudinal", "lateral"):
        rows = [r for r in dict.fromkeys(g["row"]) if dm.ROWS[r][0] == axis]
        order = list(dict.fromkeys(g[g["row"].isin(rows)]["output"]))
        if rows:
            tables.append(pd.DataFrame([{"row": row, **{o: cells.get((row, o), "") for o in order}} for row in rows]))
    return tables


def rule_table(outputs: pd.DataFrame, fits: pd.DataFrame) -> pd.DataFrame:
    """Per row: the output of the largest share, its share and lag-1 over the seeds (min-max),
    on how many seeds the rule fired, and oem's scores with and without that output (means
    over the seeds; "unident" summed)."""
    top = outputs.loc[outputs.groupby(["row", "seed"], sort=False)["share"].idxmax()]
    lines = []
    for row, t in top.groupby("row", sort=False):
        f = fits[fits["row"] == row]
        line = {"row": row, "top output": "/".join(dict.fromkeys(t["output"])),
                "share": f"{t['share'].min():.2f} to {t['share'].max():.2f}",
                "lag-1": f"{t['lag1'].min():.3f} to {t['lag1'].max():.3f}",
                "fired": f"{int((f['fired'] != '-').sum())}/{len(f)}"}
        for col in [c for c in f.columns if ":" in c]:
            line[col] = f[col].sum(min_count=1) if col.endswith("unident") else f[col].mean()
        lines.append(line)
    return pd.DataFrame(lines)


def write(out: Path, results, consensus, seconds: float) -> None:
    out.mkdir(parents=True, exist_ok=True)
    outputs, fits = output_table(results), scores(results, consensus)
    outputs.to_csv(out / "outputs.csv", index=False)
    fits.to_csv(out / "fits.csv", index=False)
    failed = [f"{r['row']} s{r['seed']}: {r['failed']}" for r in results if "failed" in r]
    text = (f"# Output information shares\n\n`python3 tools/output_information.py {' '.join(sys.argv[1:])}`: "
            f"{len(results)} row-seeds, {seconds:.0f} s wall.\n\n## Share / lag-1 per output (mean over seeds)\n\n"
            + "\n\n".join(markdown(t) for t in share_tables(outputs))
            + "\n\n## The rule per row, and oem without its most informative output\n\n"
            + markdown(rule_table(outputs, fits)) + "\n\n## Per seed\n\n" + markdown(fits) + "\n"
            + ("\nfailed:\n" + "\n".join(failed) + "\n" if failed else ""))
    (out / "information.md").write_text(text)


def parse_args(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("-o", "--output", default="output-information", help="output folder (default: output-information)")
    p.add_argument("--rows", help=f"comma-separated rows (default: {','.join(ROWS)})")
    p.add_argument("--seeds", type=int, default=3, help="noise seeds per simulated row (default 3)")
    p.add_argument("--jobs", type=int, default=1, help="worker processes (default 1)")
    p.add_argument("--cache", help="JSON-lines file of finished fits (read back, appended to)")
    p.add_argument("--records", help="folder of the reconstructed real records (default: OUTPUT/records)")
    p.add_argument("--smoke", action="store_true", help="the smallest case: the clean-altimeter row, one seed")
    args = p.parse_args(argv)
    rows = SMOKE_ROWS if args.smoke else tuple((args.rows or ",".join(ROWS)).split(","))
    bad = [r for r in rows if r not in dm.ROWS]
    if bad:
        p.error(f"unknown row '{bad[0]}'")
    if args.smoke:
        args.seeds = 1
    if args.seeds < 1 or args.jobs < 1:
        p.error("--seeds and --jobs must be at least 1")
    return args, rows


def main(argv=None) -> int:
    args, rows = parse_args(argv)
    t0, out = time.perf_counter(), Path(args.output)
    records = Path(args.records) if args.records else out / "records"
    tasks = [(r, s) for s in range(args.seeds) for r in rows if s == 0 or dm.ROWS[r][2]]
    cache = Path(args.cache) if args.cache else None
    results = run(tasks, args.jobs, cache, records, fit_row)
    real = [(r, 0, m) for r in rows if not dm.ROWS[r][2] for m in CONSENSUS]
    consensus = run(real, args.jobs, cache.with_suffix(".consensus.jsonl") if cache else None, records,
                    consensus_fit) if real else []
    write(out, results, consensus, time.perf_counter() - t0)
    print(f"wrote {out / 'information.md'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
