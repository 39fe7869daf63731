"""Why output error's stds miss between the real lateral parts: flight condition, derivatives, std kinds, band, outputs, and a disagreement-with-least-squares std measured on every row.

docs/studies/real_stds.md ("Why oem's lateral parts differ") is this tool's output.

``--real``: the parts of ``repeatability.REAL_SPLITS`` (fAttasElv1 in halves, the aileron and the
rudder manoeuvre of fAttasAilRud1 each in halves, the two manoeuvres against each other):

- each part's flight condition (means of V, alpha, h, thrust, theta) and excitation (stds of
  the control inputs and of the lateral motion, degrees);
- oem's z per derivative of each lateral split, with its std kinds (Cramér-Rao, coloured-residual,
  block jackknife) on both parts;
- RMS(z) per split of: oem's default std; oem with 4, 8 and 32 jackknife blocks (16 is the
  default); frequency-domain output error (fdoe, the 0.1-2 Hz band fdee fits: no bias, drift or
  initial-condition content); fdee and ls; oem without each of its outputs; and oem with the
  disagreement std below;
- the integrated correlation time of oem's residual per output (the AR model's long-run variance
  over the variance, seconds) beside the jackknife's block length.

``--mc``: per simulated row of the defaults matrix (``--rows``, ``--seeds`` from ``--first-seed``):
RMS(z) of ``--method`` (oem or fem) between the record's halves (the same cut as the real halves,
on data whose truth is the same in both), and the honesty RMS(error/std) over the strong
derivatives of its default std against the disagreement std.

The disagreement std (oem's and fem's opt-in ``ls_disagreement``, not their default): where
oem's and least squares' values of a derivative on the same record differ by more than the upper
5 % point of chi^2(1) times s_oem^2 + s_ls^2, the excess (d^2 - s_oem^2 - s_ls^2) is added to
oem's variance: the two estimate the same derivative when the model is right, and a disagreement
beyond their noise is model-structure error (Hausman's specification test, with the conservative
variance of the difference; :func:`flightid.statistics.with_disagreement`). ``joint``: the same, only on records whose mean d^2 / (s_oem^2 + s_ls^2) over the
derivatives exceeds the upper 1 % point of chi^2(m) / m.

Not a :mod:`flightid.campaign`: its simulated rows are the defaults matrix's independent
generators, not one of a campaign's record sources, and its real part compares the halves and
manoeuvres of a record with each other, which a campaign (one reduction per run, against the
truth) does not.

    python3 tools/oem_real_stds.py [--real] [--mc] [--rows a,b] [--seeds 8] [--first-seed 0] [--method oem|fem] [--records DIR] [-o DIR] [--smoke]
"""

from __future__ import annotations

import argparse
import math
import time
import warnings

import numpy as np
import pandas as pd
from scipy.stats import chi2

import defaults_matrix as dm
import repeatability as rp
from tables_out import write_tables
from flightid.estimators import make_estimator
from flightid.estimators.output_error import simulate_outputs
from flightid.report.repeatability import exclusion
from flightid.statistics import JACKKNIFE_BLOCKS, residual_autocovariance, with_disagreement

MC_ROWS = ("indep-lat", "jsbsim-lat-calm", "jsbsim-lat-light", "transport-lat", "transport-lat-held", "indep-lon",
           "jsbsim-lon-calm", "jsbsim-lon-light", "transport-lon", "transport-lon-interp")
#: The variants of the RMS(z) table: label -> (method, options).
VARIANTS = {"oem": ("oem", {}), "oem 4 blocks": ("oem", {"jackknife_blocks": 4}),
            "oem 8 blocks": ("oem", {"jackknife_blocks": 8}), "oem 32 blocks": ("oem", {"jackknife_blocks": 32}),
            "fem": ("fem", {}), "fdoe": ("fdoe", {}), "fdee": ("fdee", {}), "ls": ("ls", {})}
LATERAL_OUTPUTS = ("beta", "p", "r", "phi", "ay", "pdot", "rdot")
#: Upper tail of the joint test that lets the disagreement std act on a record at all (``joint``).
JOINT_LEVEL = 0.01
DEG = 180.0 / math.pi


def fit(method: str, axis: str, rec, **options):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return make_estimator(method, **rp.axis_option(method, axis), **options).fit(rec)


def compared(a, b) -> list[str]:
    """The derivatives both estimates determine (offsets left out), as tools/repeatability.py compares."""
    return [p for p in a.parameters if p in b.parameters and not p.endswith("_0")
            and exclusion("a", a, p) is None and exclusion("b", b, p) is None]


def rms(x) -> float:
    x = [v for v in x if np.isfinite(v)]
    return math.sqrt(float(np.mean(np.square(x)))) if x else float("nan")


# ---------------------------------------------------------------------------------------------
# The disagreement std
# ---------------------------------------------------------------------------------------------
def disagreement_std(est, ls, joint: bool = False) -> dict:
    """{derivative: std} of ``est`` with the disagreement with least squares ``ls`` on the same
    record added where significant (:func:`flightid.statistics.with_disagreement`, the rule of
    oem's ``ls_disagreement``; offsets left alone); with ``joint``, only where the record's
    joint test is significant too (the module's docstring)."""
    out, ratios = {p: est.std(p) for p in est.parameters}, []
    for p in est.parameters:
        s = est.std(p)
        if not s or p.endswith("_0") or p not in ls.parameters or not ls.std(p):
            continue
        ratios.append((est.value(p) - ls.value(p)) ** 2 / (s * s + ls.std(p) ** 2))
        out[p] = float(with_disagreement(s, ls.std(p), est.value(p) - ls.value(p)))
    if joint and not (ratios and np.mean(ratios) > chi2.ppf(1.0 - JOINT_LEVEL, len(ratios)) / len(ratios)):
        return {p: est.std(p) for p in est.parameters}
    return out


# ---------------------------------------------------------------------------------------------
# --real
# ---------------------------------------------------------------------------------------------
def real_parts(records: str) -> dict:
    """{split: (axis, part a, part b)} of the real splits."""
    return {split: (axis, *rp.real_parts(records, row, cut)) for split, axis, row, cut in rp.REAL_SPLITS}


def condition_table(parts: dict) -> pd.DataFrame:
    """Flight condition and excitation of each part."""
    lines = []
    for split, (axis, *recs) in parts.items():
        for name, rec in zip(("a", "b"), recs):
            d = rec.data
            line = {"split": split, "part": name, "seconds": float(rec.t[-1] - rec.t[0]), "V": float(d["V"].mean()),
                    "alpha_deg": float(d["alpha"].mean() * DEG), "h": float(d["h"].mean()),
                    "theta_deg": float(d["theta"].mean() * DEG)}
            line["thrust"] = float(d["thrust"].mean()) if rec.has("thrust") else float("nan")
            for c in ("de", "da", "dr", "beta", "p", "r", "phi", "q", "alpha"):
                line[f"sd_{c}_deg"] = float(d[c].std() * DEG) if rec.has(c) else float("nan")
            lines.append(line)
            print(f"{split:18s} {name}: {line['seconds']:.0f} s, V {line['V']:.1f} m/s, alpha {line['alpha_deg']:.2f} deg, "
                  f"h {line['h']:.0f} m, thrust {line['thrust']:.0f} N, theta {line['theta_deg']:.2f} deg; sd de "
                  f"{line['sd_de_deg']:.2f}, da {line['sd_da_deg']:.2f}, dr {line['sd_dr_deg']:.2f}, beta "
                  f"{line['sd_beta_deg']:.2f}, p {line['sd_p_deg']:.2f}, phi {line['sd_phi_deg']:.2f}", flush=True)
    return pd.DataFrame(lines)


def std_kinds(est, p: str) -> dict:
    d = est.diagnostics or {}
    return {k: (d.get(key) or {}).get(p) for k, key in
            (("cramer_rao", "cramer_rao_std"), ("colored", "colored_residual_std"), ("jackknife", "jackknife_std"))}


def derivative_table(parts: dict, fits: dict) -> pd.DataFrame:
    """oem's z per derivative of each lateral split, with both parts' std kinds."""
    lines = []
    for split, (axis, *_) in parts.items():
        if axis != "lateral":
            continue
        a, b = fits[split]["oem"]
        for p in compared(a, b):
            line = {"split": split, "parameter": p, "value_a": a.value(p), "std_a": a.std(p),
                    "value_b": b.value(p), "std_b": b.std(p),
                    "z": (a.value(p) - b.value(p)) / math.hypot(a.std(p), b.std(p))}
            for part, e in (("a", a), ("b", b)):
                line.update({f"{k}_{part}": v for k, v in std_kinds(e, p).items()})
            lines.append(line)
        top = sorted((x for x in lines if x["split"] == split), key=lambda x: -abs(x["z"]))
        print(f"{split:18s} oem z: " + ", ".join(f"{x['parameter']} {x['z']:+.1f}" for x in top), flush=True)
    return pd.DataFrame(lines)


def variant_fits(parts: dict) -> dict:
    """{split: {variant: (estimate a, estimate b)}}, the variants of :data:`VARIANTS` and oem
    without each output (lateral splits)."""
    out = {}
    for split, (axis, *recs) in parts.items():
        variants = dict(VARIANTS)
        if axis == "lateral":
            variants.update({f"oem without {o}": ("oem", {"outputs": [x for x in LATERAL_OUTPUTS if x != o]})
                             for o in LATERAL_OUTPUTS})
        out[split] = {}
        for label, (method, options) in variants.items():
            if rp.ONE_AXIS.get(method, axis) == axis:
                out[split][label] = tuple(fit(method, axis, r, **options) for r in recs)
    return out


def z_table(fits: dict) -> pd.DataFrame:
    """RMS(z) per split and variant, and oem's with the disagreement std."""
    lines = []
    for split, variants in fits.items():
        for label, (a, b) in variants.items():
            names = compared(a, b)
            lines.append({"split": split, "variant": label, "derivatives": len(names),
                          "rms_z": rms([(a.value(p) - b.value(p)) / math.hypot(a.std(p), b.std(p)) for p in names])})
        for method, joint in ((m, j) for m in ("oem", "fem") for j in (False, True)):
            (a, b), (la, lb) = variants[method], variants["ls"]
            sa, sb = disagreement_std(a, la, joint), disagreement_std(b, lb, joint)
            names = compared(a, b)
            lines.append({"split": split, "variant": f"{method}, disagreement std" + (" (joint)" if joint else ""),
                          "derivatives": len(names),
                          "rms_z": rms([(a.value(p) - b.value(p)) / math.hypot(sa[p], sb[p]) for p in names])})
    table = pd.DataFrame(lines)
    print(table.pivot(index="variant", columns="split", values="rms_z").round(2).to_string(), flush=True)
    return table


def correlation_times(parts: dict, fits: dict) -> pd.DataFrame:
    """Integrated correlation time of oem's residual per output and part, and the jackknife's block."""
    lines = []
    for split, (axis, *recs) in parts.items():
        for name, rec, est in zip(("a", "b"), recs, fits[split]["oem"]):
            sim = simulate_outputs(est, rec, axis)
            dt = float(np.median(np.diff(rec.t)))
            line = {"split": split, "part": name, "block_s": (rec.t[-1] - rec.t[0]) / JACKKNIFE_BLOCKS}
            for o in (c for c in sim.columns if c != "t"):
                r = residual_autocovariance(np.asarray(rec[o] - sim[o], float))
                n = len(r)
                line[o] = float(dt * (r[0] + 2 * np.sum(r[1:] * (1 - np.arange(1, n) / n))) / r[0]) if r[0] > 0 else 0.0
            lines.append(line)
            print(f"{split:18s} {name}: block {line['block_s']:.2f} s; residual correlation time (s) "
                  + ", ".join(f"{o} {v:.2f}" for o, v in line.items() if o not in ("split", "part", "block_s")), flush=True)
    return pd.DataFrame(lines)


# ---------------------------------------------------------------------------------------------
# --mc
# ---------------------------------------------------------------------------------------------
def halves_z(rec, axis: str, method: str = "oem") -> list[float]:
    """``method``'s z between the record's halves."""
    mid = 0.5 * (rec.t[0] + rec.t[-1])
    a, b = (fit(method, axis, r) for r in (rec.window(None, mid), rec.window(mid, None)))
    return [(a.value(p) - b.value(p)) / math.hypot(a.std(p), b.std(p)) for p in compared(a, b)]


def mc_table(rows, seeds: int, first: int = 0, method: str = "oem") -> pd.DataFrame:
    """Per simulated row: ``method``'s halves RMS(z) and its honesty with the default and the disagreement std."""
    lines = []
    for row in rows:
        axis, t0 = dm.ROWS[row][0], time.process_time()
        z, err = [], {"default": [], "disagreement": [], "joint": []}
        for s in range(first, first + seeds):
            rec = dm.record(row, s)
            truth = rec.meta.get("truth", {})
            est, ls = fit(method, axis, rec), fit("ls", axis, rec)
            stds = {"default": {p: est.std(p) for p in est.parameters},
                    "disagreement": disagreement_std(est, ls), "joint": disagreement_std(est, ls, joint=True)}
            for p in dm.judged(rec, axis):
                if p in est.parameters and p in truth and est.std(p):
                    for k in err:
                        err[k].append((est.value(p) - truth[p]) / stds[k][p])
            z += halves_z(rec, axis, method)
        lines.append({"row": row, "method": method, "seeds": f"{first}-{first + seeds - 1}", "halves_rms_z": rms(z), **{f"honesty_{k}": rms(v) for k, v in err.items()},
                      "cpu_s": time.process_time() - t0})
        r = lines[-1]
        print(f"{row:20s} {method} halves RMS(z) {r['halves_rms_z']:.2f}; honesty default {r['honesty_default']:.2f}, "
              f"disagreement std {r['honesty_disagreement']:.2f}, joint {r['honesty_joint']:.2f} "
              f"({r['cpu_s']:.0f} s CPU)", flush=True)
    return pd.DataFrame(lines)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--real", action="store_true", help="the real splits: condition, derivatives, std kinds, variants")
    ap.add_argument("--mc", action="store_true", help="the simulated rows: halves and the disagreement std's honesty")
    ap.add_argument("--rows", default=",".join(MC_ROWS), help="simulated rows of --mc")
    ap.add_argument("--seeds", type=int, default=8, help="seeds per simulated row (--mc)")
    ap.add_argument("--method", choices=("oem", "fem"), default="oem", help="the method of --mc")
    ap.add_argument("--first-seed", type=int, default=0, help="the first seed of --mc (data held out from a choice)")
    ap.add_argument("--records", default="defaults-matrix/records",
                    help="folder of the reconstructed real records (shared with tools/defaults_matrix.py)")
    ap.add_argument("-o", "--output", default=None, help="folder for conditions.csv, derivatives.csv, z.csv, "
                                                         "correlation_times.csv, mc.csv")
    ap.add_argument("--smoke", action="store_true", help="the smallest case (--mc, one row, one seed): that it runs")
    a = ap.parse_args(argv)
    if a.smoke:
        a.real, a.mc, a.rows, a.seeds = False, True, "indep-lat", 1
    rows = [r for r in a.rows.split(",") if r]
    bad = [r for r in rows if r not in dm.ROWS or not dm.ROWS[r][2]]
    if bad or a.seeds < 1 or a.first_seed < 0:
        ap.error(f"unknown or real row {bad[0]}" if bad else "--seeds must be at least 1, --first-seed at least 0")
    if not (a.real or a.mc):
        ap.error("nothing to do: give --real or --mc")
    tables = {}
    if a.real:
        dm.RECORDS_DIR[0] = a.records
        parts = real_parts(a.records)
        fits = variant_fits(parts)
        tables.update(conditions=condition_table(parts), derivatives=derivative_table(parts, fits), z=z_table(fits),
                      correlation_times=correlation_times(parts, fits))
    if a.mc:
        tables["mc"] = mc_table(rows, a.seeds, a.first_seed, a.method)
    write_tables(a.output, **tables)


if __name__ == "__main__":
    main()
