"""The reconstruction's delay rule against a rule on the delay's own std, measured downstream.

The reconstruction (:mod:`flightid.reconstruction.delays`) adopts a delay only where its cost
curve rises above its least by the likelihood-ratio threshold at zero delay (and a sub-sample
delay next to 0 only where its own cost is below the cost at 0 by that threshold). The
alternative: keep the parabola's delay wherever the least cost lies off the ends of the range,
below the threshold too (and, listed only, the same where |delay| > 2 std, its std from the
curvature inflated alike). Per record: the default reconstruction, the
alternative's delays computed from the default's own cost curves, and (where they differ) the
reconstruction again with those delays fixed (``--alternative 2-std``: the 2-std rule run
instead); then ls and delta-refined (and oem, fdee,
delta-paper for the CRB and the real records' consensus) on each corrected record.

Rows: the clean transport (:mod:`flightid.simulation.independent.transport` with the options
of issue 19: vane 25 Hz damping 0.7, no upwash, sidewash, boom bending or nonlinearity; held
inputs), noiseless and 2 % noise; the independent lateral and longitudinal generators and
JSBSim calm (both axes) as tools/defaults_matrix.py builds them; fAttasElv1 and fAttasAilRud1
reconstructed as tools/configs says. Dead lateral channels of a longitudinal record get a
1e-6 dither so that the reconstruction runs.

Not a :mod:`flightid.campaign`: the study compares two rules on the reconstruction's delay
cost curves, which a campaign's table (each method's derivatives against the truth) does not
carry, and its rows include the independent transport, not one of a campaign's record sources.

    python3 tools/delay_rule_study.py [-o DIR] [--seeds 2] [--jobs 2] [--rows a,b] [--smoke]

Writes DIR/delay_rule.md and DIR/delay_rule.json. The 2-std rule's delays are listed beside them (computed from the same curves,
not re-run).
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

import defaults_matrix as dm  # the matrix's rows, estimators and metrics (tools/ is on the path)
from flightid.reconstruction.delays import autocorrelation_factor, judge_delay

CLEAN = dict(upwash=0.0, sidewash=0.0, boom_bending=0.0, vane_hz=25.0, vane_damping=0.7, nonlinear={})
LATERAL_CHANNELS = ("beta", "p", "r", "phi", "ay", "psi")
#: the channels dithered where constant (a lateral generator's q, a longitudinal one's lateral channels)
DEAD = LATERAL_CHANNELS + ("q", "theta", "alpha")
METHODS = ("ls", "delta-refined", "oem", "fdee", "delta-paper")
JUDGED = ("ls", "delta-refined")


def _dither(rec, seed: int):
    """``rec`` with 1e-6 noise on its constant channels and its missing lateral ones (the
    reconstruction needs them, moving)."""
    from flightid.records import FlightRecord

    data, rng = rec.data.copy(), np.random.default_rng(100 + seed)
    for c in LATERAL_CHANNELS:
        if c not in data and c != "psi":
            data[c] = 0.0
    for c in DEAD:
        if c in data and float(np.ptp(data[c])) == 0.0:
            data[c] = data[c] + 1e-6 * rng.standard_normal(len(data))
    return FlightRecord(data, rec.meta, rec.name)


def _transport(noise: float):
    def build(seed: int):
        from flightid.simulation.independent.transport import transport_record

        return transport_record("longitudinal", noise_pct=noise, seed=seed, inputs="held",
                                name=f"transport_clean_{noise:g}_s{seed}", **CLEAN)
    return build


def _matrix_row(row: str):
    return lambda seed: dm.ROWS[row][1](seed)


#: name -> (axis, builder(seed) or tools/configs file, seeds used)
ROWS = {
    "transport-clean-noiseless": ("longitudinal", _transport(0.0), 1),
    "transport-clean-2pct": ("longitudinal", _transport(2.0), None),
    "indep-lat": ("lateral", _matrix_row("indep-lat"), None),
    "indep-lon": ("longitudinal", _matrix_row("indep-lon"), None),
    "jsbsim-lat-calm": ("lateral", _matrix_row("jsbsim-lat-calm"), 1),
    "jsbsim-lon-calm": ("longitudinal", _matrix_row("jsbsim-lon-calm"), 1),
    "attas-elv1": ("longitudinal", "attas_elv1.toml", 1),
    "attas-ailrud1": ("lateral", "attas_ailrud1.toml", 1),
}


def alternative_delays(curves: dict, by_std: bool = False) -> dict:
    """{channel: delay} by the alternative rule: the parabola's delay wherever the least cost lies
    off the ends of the range (``by_std``: and |delay| > 2 std), else 0."""
    out = {}
    for ch, c in curves.items():
        grid, cost = np.asarray(c["delay"]), np.asarray(c["cost"])
        zero = int(np.argmin(np.abs(grid)))
        value, std, _ = judge_delay(ch, cost, grid, zero, 0.0, autocorrelation_factor(c["lag1"]))
        j = int(np.argmin(cost))
        keep = 0 < j < len(grid) - 1 and (not by_std or (np.isfinite(std) and abs(value) > 2 * std))
        out[ch] = float(value) if keep else 0.0
    return out


def _inputs(row: str, seed: int):
    """(records, which are estimated from, reconstruction options) of a row."""
    axis, src, _ = ROWS[row]
    if isinstance(src, str):
        from flightid.runs.config import read_config
        from flightid.runs.reduce import reduction_records

        cfg = read_config(dm.ROOT / "tools" / "configs" / src)
        records, use = reduction_records(cfg.single())
        return records, use, dict(cfg.reconstruction or {})
    rec = src(seed)
    return [_dither(rec, seed)], [True], {}


def _fits(recs, axis: str, real: bool) -> dict:
    """{method: {derivative: (value, std)}} on the records (the judged strong derivatives); fdee
    and delta-paper only on real records (the consensus)."""
    out = {}
    for m in METHODS if real else METHODS[:3]:
        t0 = time.perf_counter()
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                est = dm.estimator(m, {"axis": axis}).fit(recs if len(recs) > 1 else recs[0])
            keys = dm.judged(recs, axis) + (["CL_q"] if axis == "longitudinal" else [])
            out[m] = {k: (est.value(k), est.std(k)) for k in keys if k in est.parameters}
        except Exception as exc:  # a failed fit is a finding of the table, not the end of the study
            out[m] = {"failed": f"{type(exc).__name__}: {str(exc)[:120]}"}
        out[m]["_time"] = time.perf_counter() - t0
    return out


def _estimate_all(corrected: list, row: str) -> dict:
    """The fits of a row's corrected records: the whole flight, and each manoeuvre of AilRud1."""
    axis, real = ROWS[row][0], isinstance(ROWS[row][1], str)
    parts = {"all": _fits(corrected, axis, real)}
    if len(corrected) > 1:
        parts.update({f"m{i + 1}": _fits([r], axis, real) for i, r in enumerate(corrected)})
    return parts


def run_case(task: tuple) -> dict:
    """One row and seed: both rules' delays, reconstruction times and fits."""
    from flightid.runs.reduce import reconstruct

    row, seed, by_std = task
    records, use, options = _inputs(row, seed)
    out = {"row": row, "seed": seed}
    t0 = time.perf_counter()
    res, corrected = reconstruct(records, options)
    out["t_default"] = time.perf_counter() - t0
    curves = res.delay_cost or {}
    out["default"] = {ch: float(res.delay.get(ch, 0.0)) for ch in curves}
    out["alternative"] = alternative_delays(curves, by_std)
    out["std2"] = alternative_delays(curves, by_std=True)
    out["curves"] = {ch: {k: c[k] for k in ("minimum", "threshold", "gain", "std", "lag1")} for ch, c in curves.items()}
    out["fits_default"] = _estimate_all([r for r, u in zip(corrected, use) if u], row)
    differ = {ch: v for ch, v in out["alternative"].items() if abs(v - out["default"][ch]) > 1e-9}
    if differ:
        opts = dict(options)
        opts["fix"] = {**(opts.get("fix") or {}), **{f"delay_{ch}": v for ch, v in differ.items()}}
        t0 = time.perf_counter()
        _, corrected = reconstruct(records, opts)
        out["t_alternative"] = time.perf_counter() - t0
        out["fits_alternative"] = _estimate_all([r for r, u in zip(corrected, use) if u], row)
    else:
        out["fits_alternative"] = out["fits_default"]
    out["truth"] = {} if isinstance(ROWS[row][1], str) else ROWS[row][1](seed).meta.get("truth", {})
    return out


# ---------------------------------------------------------------------------------------------
# Metrics and the table
# ---------------------------------------------------------------------------------------------
def _simulated_metric(case: dict, rule: str, method: str) -> dict:
    """{derivative: (error %, error / CRB)}: the CRB is oem's std on the default reconstruction."""
    fit, crb, truth = case[f"fits_{rule}"]["all"][method], case["fits_default"]["all"]["oem"], case["truth"]
    out = {}
    for k, (v, _s) in ((k, x) for k, x in fit.items() if not k.startswith("_") and k != "failed"):
        if k in truth and truth[k]:
            bound = crb.get(k, (0, 0))[1] if isinstance(crb.get(k), (list, tuple)) else 0
            out[k] = (100 * (v - truth[k]) / abs(truth[k]), (v - truth[k]) / bound if bound else float("nan"))
    return out


def _median(fits: dict, k: str) -> float:
    vals = [fits[m][k][0] for m in ("oem", "fdee", "delta-paper") if k in fits.get(m, {})]
    return float(np.median(vals)) if vals else float("nan")


def _real_metric(case: dict, rule: str, method: str) -> dict:
    """dev: RMS relative deviation from the median of oem, fdee and delta-paper (same reconstruction);
    d12: RMS((m1 - m2) / that median) where the record has two manoeuvres."""
    parts, axis = case[f"fits_{rule}"], ROWS[case["row"]][0]
    whole = parts["all"]
    keys = [k for k in dm.STRONG[axis] if k in whole.get(method, {})]
    med = {k: _median(whole, k) for k in keys}
    out = {"dev": dm._rms([(whole[method][k][0] - med[k]) / abs(med[k]) for k in keys if med[k]])}
    if "m2" in parts:
        a, b = parts["m1"].get(method, {}), parts["m2"].get(method, {})
        out["d12"] = dm._rms([(a[k][0] - b[k][0]) / abs(med[k]) for k in keys if k in a and k in b and med[k]])
    return out


def score(cases: list[dict], rule: str, method: str) -> dict:
    """A row's score over its seeds: RMS err/CRB and the largest |error| % (simulated), dev and d12 (real)."""
    if not cases[0]["truth"]:
        return _real_metric(cases[0], rule, method)
    cells = [_simulated_metric(c, rule, method) for c in cases]
    ratio = [r for cell in cells for k, (_p, r) in cell.items() if k in dm.STRONG[ROWS[cases[0]["row"]][0]]]
    pct = {k: dm._rms([cell[k][0] for cell in cells if k in cell]) for k in cells[0]}
    crb = {} if "noiseless" in cases[0]["row"] else {"err/CRB": dm._rms(ratio)}  # no noise: no bound to judge by
    return {**crb, "max abs err %": max((abs(v) for k, v in pct.items() if k != "CL_q"), default=np.nan),
            **({k: pct[k] for k in ("Cm_q", "CL_de", "CL_q") if k in pct})}


def _ms(d: dict) -> str:
    return ", ".join(f"{ch} {1000 * v:+.2f}" for ch, v in d.items() if v) or "none"


def _worse(a: dict, b: dict, tolerance: float) -> bool:
    """Whether scores ``a`` are worse than ``b`` by more than ``tolerance`` (relative) in any metric."""
    keys = [k for k in ("err/CRB", "max abs err %", "dev", "d12") if k in a and k in b]
    return any(np.isfinite(a[k]) and np.isfinite(b[k]) and a[k] > b[k] * (1 + tolerance) + 1e-9 for k in keys)


def table(cases: list[dict], tolerance: float) -> tuple[str, bool]:
    """The markdown table (one line per row x rule x method) and whether the alternative is no
    worse than the default on every row."""
    by = {}
    for c in cases:
        by.setdefault(c["row"], []).append(c)
    lines = ["| row | seeds | rule | delays found, ms | method | score | worse than the other rule |", "|---|---|---|---|---|---|---|"]
    alt_ok = True
    for row, group in by.items():
        for method in JUDGED:
            s = {rule: score(group, rule, method) for rule in ("default", "alternative")}
            for rule, other in (("default", "alternative"), ("alternative", "default")):
                worse = _worse(s[rule], s[other], tolerance)
                alt_ok &= not (rule == "alternative" and worse)
                delays = "; ".join(f"s{c['seed']}: {_ms(c[rule])}" for c in group)
                if rule == "default":
                    delays += " (2-std rule: " + "; ".join(_ms(c["std2"]) for c in group) + ")"
                cell = ", ".join(f"{k} {v:.3g}" for k, v in s[rule].items())
                lines.append(f"| {row} | {len(group)} | {rule} | {delays} | {method} | {cell} | {'yes' if worse else ''} |")
    return "\n".join(lines), alt_ok


def parse_args(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("-o", "--output", default="delay-rule", help="output folder (default: delay-rule)")
    p.add_argument("--rows", help=f"comma-separated rows (default: all: {','.join(ROWS)})")
    p.add_argument("--seeds", type=int, default=2, help="noise seeds of the noisy simulated rows (default 2)")
    p.add_argument("--jobs", type=int, default=1, help="worker processes (default 1)")
    p.add_argument("--tolerance", type=float, default=0.1, help="relative margin of 'worse' (default 0.1)")
    p.add_argument("--alternative", choices=("below-threshold", "2-std"), default="below-threshold",
                   help="the rule run against the default: the parabola's delay kept below the threshold "
                        "too, or only where |delay| > 2 std (default below-threshold)")
    p.add_argument("--smoke", action="store_true", help="the smallest case: the noiseless transport")
    args = p.parse_args(argv)
    rows = ("transport-clean-noiseless",) if args.smoke else tuple((args.rows or ",".join(ROWS)).split(","))
    bad = [r for r in rows if r not in ROWS]
    if bad:
        p.error(f"unknown row '{bad[0]}'")
    if args.seeds < 1 or args.jobs < 1:
        p.error("--seeds and --jobs must be at least 1")
    return args, rows


def main(argv=None) -> int:
    args, rows = parse_args(argv)
    out = Path(args.output)
    out.mkdir(parents=True, exist_ok=True)
    todo = [(r, s, args.alternative == "2-std") for r in rows for s in range(ROWS[r][2] or args.seeds)]
    t0 = time.perf_counter()
    pool = multiprocessing.get_context("spawn").Pool(args.jobs) if args.jobs > 1 else None
    cache = out / "cases.jsonl"
    cases = [json.loads(x) for x in cache.read_text().splitlines()] if cache.exists() else []
    todo = [t for t in todo if t[:2] not in {(c["row"], c["seed"]) for c in cases}]
    for c in (pool.imap_unordered(run_case, todo) if pool else map(run_case, todo)):
        cases.append(c)
        with cache.open("a") as sink:
            sink.write(json.dumps(c, default=float) + "\n")
        print(f"[{time.perf_counter() - t0:.0f}s] {c['row']} s{c['seed']}: default {_ms(c['default'])}; "
              f"alternative {_ms(c['alternative'])}", flush=True)
    if pool:
        pool.close()
    cases = [c for c in cases if c["row"] in rows]
    cases.sort(key=lambda c: (list(ROWS).index(c["row"]), c["seed"]))
    text, alt_ok = table(cases, args.tolerance)
    (out / "delay_rule.json").write_text(json.dumps(cases, default=float, indent=1))
    (out / "delay_rule.md").write_text(
        f"`python3 tools/delay_rule_study.py {' '.join(sys.argv[1:])}`: {len(cases)} records, "
        f"{time.perf_counter() - t0:.0f} s wall with {args.jobs} process(es), tolerance {args.tolerance:g}.\n\n"
        f"{text}\n\nThe alternative is {'no worse than the default on every row' if alt_ok else 'worse on some row'}.\n")
    print(text)
    print(f"wrote {out / 'delay_rule.md'}; alternative no worse on every row: {alt_ok}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
