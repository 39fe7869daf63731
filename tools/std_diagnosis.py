"""Why a default std misses: bias or variance on the simulated rows, which derivatives and std kinds set the real splits' RMS(z), and fem's coherence gate on data held out from its factor.

Three parts (each optional; docs/studies/real_stds.md is their output):

``--mc``: per simulated row of the defaults matrix and method, over ``--seeds`` seeds: honesty
RMS(error/std) with the reported std and without the block jackknife (``defaults_matrix.std_before``),
and its split into a bias part RMS over derivatives of mean(error)/median(std) and a scatter
part RMS of sd(error)/median(std) (the library's ``flightid.statistics.honesty_split``, which
campaign reports print too). A std can fix the scatter part, never the bias part.

``--real``: per real split of ``repeatability.REAL_SPLITS`` and method: RMS(z) with the
reported std, without the jackknife, and with the plain bound (Cramér-Rao for output error,
s^2 (X'X)^-1 for least squares: what FVSysID's and SIDPAC's defaults without their coloured-
residual options would report), then over the derivatives both parts determine (their stds
within a factor ``RATIO`` of each other) against the rest, the share of sum z^2 in the
largest three, and the report's split of the differences (a common relative difference and the
RMS(z) about it: ``flightid.report.repeatability.difference_split``).

``--causes``: the bias's cause, by taking it out of the data (reading the simulation's truth,
as an estimator never does): ls on the JSBSim light-turbulence rows with the measured rates
replaced by the air-relative ones (p - p_g, r - r_g, q - q_g: the aerodynamic rates JSBSim
flies), and ls and oem on the transport with its flow-angle effects and unmodelled terms off
(:data:`CLEAN`).

``--gate``: the first-common-component share of output error's residuals
(``diagnostics.residual_coherence``) against fem's line COHERENCE_FACTOR / m, on seeds 3-7 of
the simulated rows (the factor was set on seeds 0-2), JSBSim variants never used for it (200 kn,
moderate turbulence, Dryden gusts of 1 m/s) and the halves of the real manoeuvres.

Not a :mod:`flightid.campaign`: its rows are the defaults matrix's independent generators,
not one of a campaign's record sources, and it scores the std without its jackknife and the
residuals' coherence, which a campaign's table does not carry.

    python3 tools/std_diagnosis.py [--mc] [--real] [--causes] [--gate] [--methods ls,oem] [--seeds 8]
                                   [--rows a,b] [--records DIR] [-o DIR] [--smoke]
"""

from __future__ import annotations

import argparse
import math
import warnings

import numpy as np
import pandas as pd

import defaults_matrix as dm
import repeatability as rp
from tables_out import write_tables
from flightid.estimators.filter_error import COHERENCE_FACTOR
from flightid.report.repeatability import difference_split, exclusion, repeatability
from flightid.statistics import honesty_split

#: Two parts "both determine" a derivative where their stds are within this factor.
RATIO = 3.0
MC_ROWS = ("indep-lat", "indep-lon", "jsbsim-lat-calm", "jsbsim-lon-calm", "jsbsim-lat-light", "jsbsim-lon-light",
           "transport-lat", "transport-lon")
GATE_ROWS = MC_ROWS + ("transport-lat-held", "transport-lon-interp")
#: The transport without upwash, sidewash, boom bending, vane dynamics and unmodelled terms.
CLEAN = dict(upwash=0.0, sidewash=0.0, boom_bending=0.0, vane_hz=25.0, vane_damping=0.7, nonlinear={})
#: JSBSim flights the gate's factor never saw: (label, speed kn, turbulence).
GATE_VARIANTS = (("JSBSim 200 kn light", 200.0, "light"), ("JSBSim 160 kn moderate", 160.0, "moderate"),
                 ("JSBSim 160 kn Dryden 1 m/s", 160.0, 1.0), ("JSBSim 200 kn calm", 200.0, None))


def _fit(label: str, axis: str, rec):
    """The defaults matrix's variant ``label`` fitted to ``rec``."""
    _, _, method, options, _ = next(v for v in dm.VARIANTS if v[0] == label)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return dm.estimator(method, options if method in dm.AXISLESS else {"axis": axis, **options}).fit(rec)


def _rms(x) -> float:
    x = np.asarray([v for v in x if np.isfinite(v)], float)
    return float(np.sqrt(np.mean(x ** 2))) if len(x) else float("nan")


def mc_table(rows, methods, seeds: int) -> pd.DataFrame:
    """Bias and scatter of the errors against the stds, per row and method."""
    lines = []
    for row in rows:
        axis = dm.ROWS[row][0]
        for m in methods:
            per = _errors([dm.record(row, s) for s in range(seeds)], m, axis)
            lines.append({"row": row, "method": m, "seeds": seeds, **_bias_scatter(per)})
            print(_mc_line(lines[-1]), flush=True)
    return pd.DataFrame(lines)


def _bias_scatter(per: dict) -> dict:
    """The library's split (:func:`flightid.statistics.honesty_split`) with the reported std and without the jackknife."""
    split = honesty_split({k: [e for e, _, _ in v] for k, v in per.items()}, {k: [s for _, s, _ in v] for k, v in per.items()})
    before = honesty_split({k: [e for e, _, b in v if b] for k, v in per.items()},
                           {k: [b for _, _, b in v if b] for k, v in per.items()})
    return {"honesty": split["honesty"], "honesty_before": before["honesty"], "bias_part": split["bias_part"],
            "scatter_part": split["scatter_part"],
            "largest_bias": ", ".join(f"{k} {v:+.1f}" for k, v in split["largest_bias"])}


def _mc_line(r: dict) -> str:
    return (f"{r['row']:18s} {r['method']:14s} honesty {r['honesty']:.2f} (without jackknife {r['honesty_before']:.2f}); "
            f"bias part {r['bias_part']:.2f}, scatter part {r['scatter_part']:.2f}; largest mean error/std: {r['largest_bias']}")


def _errors(cases, method: str, axis: str) -> dict:
    """{derivative: [(error, std, std before)]} of ``method`` over the records ``cases``."""
    per = {}
    for rec in cases:
        truth, est = rec.meta.get("truth", {}), _fit(method, axis, rec)
        for k in dm.judged(rec, axis):
            if k in est.parameters and k in truth and est.std(k):
                per.setdefault(k, []).append((est.value(k) - truth[k], est.std(k), dm.std_before(est, k)))
    return per


def air_relative(rec):
    """The record with its measured rates replaced by the air-relative ones (its gust truth)."""
    g = rec.meta["truth_gusts"]
    t = np.asarray(g["t"], float)
    return rec.with_channels(**{c: rec[c] - np.interp(rec.t, t, np.asarray(g[f"{c}_g"], float))
                                for c in ("p", "q", "r") if rec.has(c) and f"{c}_g" in g})


def causes_table(seeds: int) -> pd.DataFrame:
    """Bias and scatter with the suspected cause taken out of the data, beside the data as they are."""
    from flightid.simulation.independent.transport import transport_record

    cases = []
    for row in ("jsbsim-lat-light", "jsbsim-lon-light"):
        recs = [dm.record(row, s) for s in range(seeds)]
        cases += [(row, "measured rates", "ls", recs), (row, "air-relative rates", "ls", [air_relative(r) for r in recs])]
    for man, inputs in (("lateral", "interpolated"), ("longitudinal", "held")):
        for label, kw in (("as generated", {}), ("flow-angle effects and unmodelled terms off", CLEAN)):
            recs = [transport_record(man, noise_pct=2.0, seed=s, inputs=inputs, **kw) for s in range(seeds)]
            cases += [(f"transport-{man[:3]}", label, m, recs) for m in ("ls", "oem")]
    lines = []
    for row, label, m, recs in cases:
        lines.append({"row": row, "data": label, "method": m, "seeds": seeds,
                      **_bias_scatter(_errors(recs, m, dm.ROWS[row][0]))})
        print(f"{label:44s} " + _mc_line(lines[-1]), flush=True)
    return pd.DataFrame(lines)


def plain_std(est, p: str) -> float | None:
    """The plain bound of ``p``: the Cramér-Rao bound (output error) or s^2 (X'X)^-1 (least squares)."""
    d = est.diagnostics or {}
    for kinds in ((d.get("cramer_rao_std") or {}), ((d.get("standard_errors") or {}).get("plain") or {})):
        if kinds.get(p):
            return kinds[p]
    return None


def real_table(records: str, methods) -> pd.DataFrame:
    """RMS(z) of the real splits per std kind and per subset of derivatives."""
    lines = []
    for split, axis, row, cut in rp.REAL_SPLITS:
        parts = rp.real_parts(records, row, cut)
        for m in methods:
            a, b = (_fit(m, axis, r) for r in parts)
            names = [p for p in a.parameters if p in b.parameters and not p.endswith("_0")
                     and exclusion("a", a, p) is None and exclusion("b", b, p) is None]
            lines.append({"split": split, "method": m, "derivatives": len(names), **_split_z(a, b, names),
                          **_common(a, b)})
            r = lines[-1]
            print(f"{split:18s} {m:14s} RMS(z) {r['reported']:.2f}, without jackknife {r['without_jackknife']:.2f}, "
                  f"plain bound {r['plain_bound']:.2f}; both determine {r['both_n']} ({r['both_rms']:.2f}), "
                  f"one barely {r['one_n']} ({r['one_rms']:.2f}); largest: {r['largest']}; common relative "
                  f"difference {100 * r['common']:+.1f} % ± {100 * r['common_std']:.1f} % ({100 * r['common_share']:.0f} % "
                  f"of sum z²), RMS(z) about it {r['spread_rms_z']:.2f}", flush=True)
    return pd.DataFrame(lines)


def _common(a, b) -> dict:
    """The report's split of the two parts' differences (``flightid.report.repeatability.difference_split``)."""
    r = difference_split(repeatability({"part 1": a, "part 2": b})).iloc[0]
    return {k: r[k] for k in ("common", "common_std", "common_share", "spread_rms_z")}


def _split_z(a, b, names) -> dict:
    def z(std):
        out = {}
        for p in names:
            sa, sb = std(a, p), std(b, p)
            if sa and sb:
                out[p] = (a.value(p) - b.value(p)) / math.hypot(sa, sb)
        return out
    used = z(lambda e, p: e.std(p))
    both = [p for p in used if max(a.std(p), b.std(p)) <= RATIO * min(a.std(p), b.std(p))]
    one = [p for p in used if p not in both]
    z2 = sorted((v * v for v in used.values()), reverse=True)
    return {"reported": _rms(list(used.values())), "without_jackknife": _rms(list(z(dm.std_before).values())),
            "plain_bound": _rms(list(z(plain_std).values())),
            "both_n": len(both), "both_rms": _rms([used[p] for p in both]),
            "one_n": len(one), "one_rms": _rms([used[p] for p in one]),
            "top3_share": float(sum(z2[:3]) / sum(z2)) if z2 else float("nan"),
            "largest": ", ".join(f"{p} {used[p]:+.1f}" for p in sorted(used, key=lambda p: -abs(used[p]))[:3])}


def gate_cases(records: str, seeds=range(3, 8)):
    """(group, case, axis, builder) of the data held out from the gate's factor."""
    from flightid.manoeuvres import preset
    from flightid.simulation.jsbsim import simulate_jsbsim

    for row in GATE_ROWS:
        for s in seeds:
            yield row, f"seed {s}", dm.ROWS[row][0], (lambda row=row, s=s: dm.record(row, s))
    for label, speed, turb in GATE_VARIANTS:
        for case, axis in (("case5", "lateral"), ("elv3211", "longitudinal")):
            for s in list(seeds)[:3]:
                yield f"{label} {case}", f"seed {s}", axis, (lambda case=case, s=s, speed=speed, turb=turb: simulate_jsbsim(
                    preset(case), speed, noise_pct=1.0, seed=s, turbulence=turb))
    for split, axis, row, cut in rp.REAL_SPLITS[:3]:
        for i in (0, 1):
            yield f"real {split}", f"part {i}", axis, (lambda row=row, cut=cut, i=i: rp.real_parts(records, row, cut)[i])


def gate_table(cases) -> pd.DataFrame:
    """Per group: the range of the first-component shares and how many cross fem's line."""
    shares = {}
    for group, case, axis, build in cases:
        c = _fit("oem", axis, build()).diagnostics.get("residual_coherence") or {}
        if c.get("first_component_share") is not None:
            shares.setdefault(group, []).append((c["first_component_share"], c["outputs"]))
    lines = []
    for group, v in shares.items():
        s = [x for x, _ in v]
        line = COHERENCE_FACTOR / v[0][1]
        lines.append({"data": group, "cases": len(v), "share_min": min(s), "share_max": max(s), "line": line,
                      "coherent": sum(x > line for x in s)})
        print(f"{group:34s} {len(v)} cases, share {min(s):.2f}-{max(s):.2f}, line {line:.3f}, "
              f"coherent {lines[-1]['coherent']}/{len(v)}", flush=True)
    return pd.DataFrame(lines)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--mc", action="store_true", help="bias and scatter on the simulated rows")
    ap.add_argument("--real", action="store_true", help="RMS(z) of the real splits by std kind and derivative")
    ap.add_argument("--causes", action="store_true", help="bias with its suspected cause taken out of the data")
    ap.add_argument("--gate", action="store_true", help="fem's coherence gate on held-out data")
    ap.add_argument("--methods", default="ls,oem", help="methods of --mc and --real (defaults-matrix labels)")
    ap.add_argument("--seeds", type=int, default=8, help="seeds per simulated row (--mc)")
    ap.add_argument("--rows", default=",".join(MC_ROWS), help="simulated rows of --mc")
    ap.add_argument("--records", default="defaults-matrix/records",
                    help="folder of the reconstructed real records (shared with tools/defaults_matrix.py)")
    ap.add_argument("-o", "--output", default=None, help="folder for mc.csv, real.csv, causes.csv, gate.csv")
    ap.add_argument("--smoke", action="store_true", help="the smallest case (one seed of one row, ls): that it runs")
    a = ap.parse_args(argv)
    if a.smoke:
        a.mc, a.real, a.gate, a.causes, a.methods, a.seeds, a.rows = True, False, False, False, "ls", 2, "indep-lon"
    methods = [m for m in a.methods.split(",") if m]
    rows = [r for r in a.rows.split(",") if r]
    bad = [m for m in methods if m not in {v[0] for v in dm.VARIANTS}] + [r for r in rows if r not in dm.ROWS]
    if bad or a.seeds < 2:
        ap.error(f"unknown method or row {bad[0]}" if bad else "--seeds must be at least 2")
    dm.RECORDS_DIR[0] = a.records
    tables = {}
    if a.mc:
        tables["mc"] = mc_table(rows, methods, a.seeds)
    if a.real:
        tables["real"] = real_table(a.records, methods)
    if a.causes:
        tables["causes"] = causes_table(a.seeds)
    if a.gate:
        tables["gate"] = gate_table(gate_cases(a.records))
    if not tables:
        ap.error("nothing to do: give --mc, --real, --causes or --gate")
    write_tables(a.output, **tables)


if __name__ == "__main__":
    main()
