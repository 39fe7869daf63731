"""Three candidate default stds for the model-structure error, measured against today's default on the real splits and on the simulated rows' honesty.

docs/studies/real_stds.md ("Three more candidates") is this tool's output. The candidates are
computed here, around the library's own fits (none is a library option):

- ``hac``: the coloured-residual bound replaced by the heteroskedasticity-and-autocorrelation-
  consistent sandwich of the per-sample scores (Newey-West: Bartlett window, lag by Andrews'
  AR(1) plug-in), F^-1 [sum_st g_s w(s - t) g_t'] F^-1 with g_t = S_t' R^-1 e_t (oem) or
  x_t e_t (ls, per coefficient), per record; ``max``: the wider of it and the coloured-residual
  bound. The block jackknife's rule follows as in the default (``with_structure_error``).
  Morelli's form sums r(s - t) A_s' A_t, a residual autocovariance averaged over the record;
  the sandwich keeps each pair's own product, so a residual that is large where the
  sensitivities are large (an error growing with the motion) widens it and not Morelli's.
- ``pieces``: each part is cut in halves and the method fitted to each; where both halves
  determine a derivative (each std within a factor 3 of the other's, both usable), their
  disagreement gives a method-of-moments between-piece variance (DerSimonian-Laird; for two
  pieces tau^2 = max(0, d^2 - s1^2 - s2^2) / 2), added to the whole part's variance.
  ``pieces sig``: only where d^2 / (s1^2 + s2^2) exceeds the upper 5 % point of chi^2(1);
  ``pieces joint``: only on parts whose mean of it over the derivatives exceeds the upper 1 %
  point of chi^2(m) / m; ``pieces joint, or jackknife``: the same, the between-piece variance added
  to the std without the jackknife and the wider of it and today's taken (the jackknife and the
  pieces measure the same between-block scatter; added to each other it would count twice).
- ``discount`` (oem): an output whose residuals' lag-1 autocorrelation is at least 0.9
  (``output_information.DOMINANT_LAG1``) gets its R scaled by the residuals' long-run-variance
  factor (the AR model's, :func:`flightid.statistics.residual_autocovariance`) at every noise
  update, so the fit weights it as the independent samples it holds; a refit. ``discount dominant``:
  only the outputs the default fit marks dominant (``diagnostics["dominant_outputs"]``: also at
  least ``DOMINANT_SHARE`` of the information); the default fit where none is.

``--real``: the parts of ``repeatability.REAL_SPLITS``; RMS(z) per split, method and std.
``--mc``: the simulated rows (``--rows``, ``--seeds``): honesty RMS(error/std) over the strong
derivatives (``defaults_matrix.judged``; the simulator's truth, read here, never by an estimator).

Not a :mod:`flightid.campaign`: the candidates are computed around the library's fits (none is
an option a campaign's method could name), and the simulated rows are the defaults matrix's
independent generators, not one of a campaign's record sources.

    python3 tools/std_candidates.py [--real] [--mc] [--rows a,b] [--seeds 4] [--first-seed 0] [--methods ls,oem] [--records DIR] [-o DIR] [--smoke]
"""

from __future__ import annotations

import argparse
import math
import time
import warnings
from contextlib import contextmanager

import numpy as np
import pandas as pd
from scipy.stats import chi2

import defaults_matrix as dm
import repeatability as rp
from tables_out import write_tables
from flightid.estimators import least_squares as ls_module
from flightid.estimators import make_estimator
from flightid.estimators import output_error as oe
from flightid.estimators.output_information import DOMINANT_LAG1
from flightid.report.repeatability import exclusion
from flightid.statistics import colored_sandwich, residual_autocovariance, with_structure_error

MC_ROWS = ("indep-lat", "jsbsim-lat-calm", "jsbsim-lat-light", "transport-lat", "transport-lat-held", "indep-lon",
           "jsbsim-lon-calm", "jsbsim-lon-light", "transport-lon", "transport-lon-interp")
#: The std variants of each method (besides "now" and the pieces variants).
FIT_VARIANTS = {"ls": ("hac", "max"), "oem": ("hac", "max", "discount", "discount dominant")}
PIECE_VARIANTS = ("pieces", "pieces sig", "pieces joint", "pieces joint, or jackknife")
BALANCED_VARIANTS = ("pieces", "pieces joint")
#: Largest ratio of two pieces' stds for both to count as determining a derivative.
DETERMINE_RATIO = 3.0
PIECE_LEVEL, JOINT_LEVEL = 0.05, 0.01
_ORIG = {"ls_colored": ls_module.colored_covariance, "oem_stds": oe._stds, "oem_noise": oe._noise_covariance,
         "oem_accuracy": oe.OutputError._accuracy}
CAPTURE: dict = {}


# ---------------------------------------------------------------------------------------------
# The sandwich of the scores
# ---------------------------------------------------------------------------------------------
def andrews_lag(G: np.ndarray) -> float:
    """Andrews' (1991) bandwidth of the Bartlett window for the score series ``G`` (n x p): the
    AR(1) plug-in over the components, equally weighted, 1.1447 (alpha(1) n)^(1/3)."""
    n = len(G)
    Gc = G - G.mean(axis=0)
    num = den = 0.0
    for g in Gc.T:
        v = float(g @ g)
        if v <= 0:
            continue
        rho = float(np.clip(g[1:] @ g[:-1] / v, -0.97, 0.97))
        s4 = (v / n * (1 - rho * rho)) ** 2
        num += 4 * rho * rho * s4 / ((1 - rho) ** 6 * (1 + rho) ** 2)
        den += s4 / (1 - rho) ** 4
    return 1.1447 * (num / den * n) ** (1 / 3) if den > 0 else 0.0


def hac_middle(G: np.ndarray) -> np.ndarray:
    """sum_st g_s w(s - t) g_t' with the Bartlett weights w(k) = 1 - |k| / (L + 1), L = :func:`andrews_lag`."""
    n = len(G)
    L = min(andrews_lag(G), n - 1)
    CAPTURE.setdefault("lags", []).append(L)
    k = np.arange(n)
    return colored_sandwich(G, np.clip(1.0 - k / (L + 1.0), 0.0, None))


def ls_hac_covariance(A, res, P, ends=()) -> np.ndarray:
    """The sandwich of least squares' scores x_t e_t, per record, with the small-sample factor n / (n - k)."""
    n, k = A.shape
    M = sum(hac_middle(A[rows] * res[rows, None]) for rows in np.split(np.arange(n), ends))
    return P @ M @ P * (n / max(n - k, 1))


def ls_max_covariance(A, res, P, ends=()) -> np.ndarray:
    """The wider (per parameter) of the sandwich and the coloured-residual covariance (its diagonal only)."""
    return np.diag(np.fmax(np.diag(_ORIG["ls_colored"](A, res, P, ends)), np.diag(ls_hac_covariance(A, res, P, ends))))


def oem_hac_covariance(S, E, R, cov, problem) -> np.ndarray:
    """The sandwich of output error's scores g_t = S_t' R^-1 e_t, per record: its coloured-residual
    covariance with the middle taken by :func:`hac_middle` of the scores."""
    saved = oe.cross_sandwich
    oe.cross_sandwich = lambda A, E_: hac_middle(np.einsum("tjp,tj->tp", A, np.nan_to_num(E_)))
    try:
        return oe._colored_covariance(S, E, R, cov, problem)
    finally:
        oe.cross_sandwich = saved


def _stds_capturing(S, E, R, F, cov, problem, fidx, n, colored, blocks):
    """oem's stds, and beside them (in CAPTURE) the sandwich variants with the same jackknife rule."""
    out = _ORIG["oem_stds"](S, E, R, F, cov, problem, fidx, n, colored, blocks)
    hac = np.full(n, np.nan)
    hac[fidx] = np.sqrt(np.clip(np.diag(oem_hac_covariance(S, E, R, cov, problem)), 0, None))
    CAPTURE["ratio"] = _median_ratio(hac, out["std_colored"])
    for name, base in (("hac", np.fmax(out["std_plain"], hac)),
                       ("max", np.fmax(np.fmax(out["std_plain"], out["std_colored"]), hac))):
        CAPTURE[name] = with_structure_error(base, out["std_jackknife"], out["jackknife_count"]) if blocks else base
    return out


def _median_ratio(a, b) -> float:
    """Median over the parameters of a / b (where both are finite and positive)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    ok = np.isfinite(a) & np.isfinite(b) & (a > 0) & (b > 0)
    return float(np.median(a[ok] / b[ok])) if ok.any() else float("nan")


def _accuracy_capturing(self, setup, theta):
    acc = _ORIG["oem_accuracy"](self, setup, theta)
    CAPTURE["last"] = {k: dict(zip(setup.names, np.asarray(CAPTURE[k], float).tolist())) for k in ("hac", "max")}
    CAPTURE["last"]["_kinds"] = {"hac_over_colored": CAPTURE["ratio"], "lag": float(np.median(CAPTURE["lags"]))}
    return acc


def _discounted_noise(E, problem, kind, only=None):
    """R with each coloured output's variance (of those in ``only``; None: every output) scaled by
    its long-run-variance factor."""
    R = _ORIG["oem_noise"](E, problem, kind)
    for k in range(E.shape[1]):
        e = E[:, k][np.isfinite(E[:, k])]
        if len(e) < 16 or (only is not None and problem.out_names[k] not in only):
            continue
        ec = e - e.mean()
        v = float(ec @ ec)
        if v <= 0 or float(ec[1:] @ ec[:-1]) / v < DOMINANT_LAG1:
            continue
        r = residual_autocovariance(e)
        m = len(r)
        factor = (r[0] + 2 * np.sum(r[1:] * (1 - np.arange(1, m) / m))) / r[0]
        f = math.sqrt(max(factor, 1.0))
        R[k, :] *= f
        R[:, k] *= f
    return R


@contextmanager
def patched(method: str, variant: str, only=None):
    """The library's functions replaced for one variant's fit (restored after)."""
    try:
        if method == "ls" and variant in ("hac", "max"):
            ls_module.colored_covariance = ls_hac_covariance if variant == "hac" else ls_max_covariance
        if method == "oem":
            oe._stds, oe.OutputError._accuracy = _stds_capturing, _accuracy_capturing
            if variant.startswith("discount"):
                oe._noise_covariance = lambda E, problem, kind: _discounted_noise(E, problem, kind, only)
        yield
    finally:
        ls_module.colored_covariance = _ORIG["ls_colored"]
        oe._stds, oe._noise_covariance, oe.OutputError._accuracy = (_ORIG["oem_stds"], _ORIG["oem_noise"],
                                                                    _ORIG["oem_accuracy"])


# ---------------------------------------------------------------------------------------------
# Fits and the stds of each variant
# ---------------------------------------------------------------------------------------------
def fit(method: str, axis: str, rec, variant: str = "now", only=None):
    """(estimate, {variant: {parameter: std}}) of one fit; oem's sandwich variants come with its default fit.
    ``only``: the outputs "discount dominant" discounts."""
    with warnings.catch_warnings(), patched(method, variant, only):
        warnings.simplefilter("ignore")
        CAPTURE.clear()
        est = make_estimator(method, axis=axis).fit(rec)
    stds = {variant: {p: est.std(p) for p in est.parameters}}
    if method == "oem" and variant == "now":
        stds.update(CAPTURE["last"])
    if method == "ls" and variant == "hac":
        stds["_kinds"] = {"lag": float(np.median(CAPTURE["lags"]))}
    return est, stds


def ls_kinds(now, hac, hac_stds: dict) -> dict:
    """Least squares' median ratio of the sandwich to the coloured-residual standard error and its lag."""
    a, b = (e.diagnostics["standard_errors"].get("colored", {}) for e in (hac, now))
    names = [k for k in a if k in b]
    return {"hac_over_colored": _median_ratio([a[k] for k in names], [b[k] for k in names]), **hac_stds["_kinds"]}


def usable(est, p: str) -> bool:
    return exclusion("a", est, p) is None


def piece_stds(est, pieces, joint_ok=None) -> dict:
    """{variant: {parameter: std}} of the pieces variants (the module docstring)."""
    a, b = pieces
    out = {v: {p: est.std(p) for p in est.parameters} for v in PIECE_VARIANTS}
    q = {}
    for p in est.parameters:
        if p.endswith("_0") or not (usable(est, p) and usable(a, p) and usable(b, p)):
            continue
        sa, sb = a.std(p), b.std(p)
        if max(sa, sb) > DETERMINE_RATIO * min(sa, sb):
            continue
        d2, v = (a.value(p) - b.value(p)) ** 2, sa * sa + sb * sb
        q[p] = (d2 / v, max(0.0, d2 - v) / 2.0)
    joint = bool(q) and np.mean([x[0] for x in q.values()]) > chi2.ppf(1 - JOINT_LEVEL, len(q)) / len(q)
    for p, (ratio, tau2) in q.items():
        wide = math.sqrt(est.std(p) ** 2 + tau2)
        out["pieces"][p] = wide
        if ratio > chi2.ppf(1 - PIECE_LEVEL, 1):
            out["pieces sig"][p] = wide
        if joint:
            out["pieces joint"][p] = wide
            out["pieces joint, or jackknife"][p] = max(est.std(p), math.sqrt(dm.std_before(est, p) ** 2 + tau2))
    return out


def halves(rec) -> tuple:
    mid = 0.5 * (rec.t[0] + rec.t[-1])
    return rec.window(None, mid), rec.window(mid, None)


#: The controls of each axis, whose excursions the balanced halves share equally.
CONTROLS = {"lateral": ("da", "dr"), "longitudinal": ("de",)}


def balanced_halves(rec, axis: str) -> tuple:
    """The record cut where the cumulative squared control excursion (about each control's median,
    over the largest control's variance) reaches half its total: two pieces of equal excitation."""
    u = [np.asarray(rec[c], float) for c in CONTROLS[axis] if rec.has(c)]
    dev = [(x - np.median(x)) ** 2 for x in u]
    scale = max(float(np.mean(d)) for d in dev) or 1.0
    cum = np.cumsum(sum(dev) / scale)
    i = int(np.clip(np.searchsorted(cum, 0.5 * cum[-1]), len(cum) // 10, len(cum) - len(cum) // 10))
    return rec.window(None, float(rec.t[i])), rec.window(float(rec.t[i]), None)


def all_stds(method: str, axis: str, rec, cache: dict, key: str) -> tuple:
    """(estimate, {variant: stds}) of ``rec`` with every variant; fits cached by ``key``."""
    def one(k, r, variant="now"):
        if (method, k, variant) not in cache:
            if variant == "discount dominant":   # the default fit where no output dominates
                only = (cache[method, k, "now"][0].diagnostics or {}).get("dominant_outputs")
                now_est, now_stds = cache[method, k, "now"]
                cache[method, k, variant] = (fit(method, axis, r, variant, only) if only else
                                             (now_est, {variant: now_stds["now"]}))
            else:
                cache[method, k, variant] = fit(method, axis, r, variant)
        return cache[method, k, variant]

    est, stds = one(key, rec)
    stds = dict(stds)
    for variant in FIT_VARIANTS[method]:
        if variant not in stds:
            stds[variant] = one(key, rec, variant)[1][variant]
    stds["_values"] = {variant: one(key, rec, variant)[0] for variant in FIT_VARIANTS[method] if variant.startswith("discount")}
    if method == "ls":
        stds["_kinds"] = ls_kinds(est, *one(key, rec, "hac"))
    dt = float(np.median(np.diff(rec.t)))
    stds["_kinds"] = {**stds["_kinds"], "lag_s": stds["_kinds"]["lag"] * dt}
    a, b = halves(rec)
    stds.update(piece_stds(est, (one(key + "/a", a)[0], one(key + "/b", b)[0])))
    a, b = balanced_halves(rec, axis)
    balanced = piece_stds(est, (one(key + "/ea", a)[0], one(key + "/eb", b)[0]))
    stds.update({f"balanced {v}": balanced[v] for v in BALANCED_VARIANTS})
    return est, stds


def variants(method: str) -> list[str]:
    return ["now", *FIT_VARIANTS[method], *PIECE_VARIANTS, *(f"balanced {v}" for v in BALANCED_VARIANTS)]


def rms(x) -> float:
    x = [v for v in x if np.isfinite(v)]
    return math.sqrt(float(np.mean(np.square(x)))) if x else float("nan")


# ---------------------------------------------------------------------------------------------
# --real and --mc
# ---------------------------------------------------------------------------------------------
def real_table(records: str, methods) -> pd.DataFrame:
    """RMS(z) per real split, method and std variant."""
    lines, cache = [], {}
    for split, axis, row, cut in rp.REAL_SPLITS:
        parts = rp.real_parts(records, row, cut)
        keys = (f"{row}/a", f"{row}/b") if cut == "halves" else (row, cut)
        for m in methods:
            t0 = time.process_time()
            (a, sa), (b, sb) = (all_stds(m, axis, r, cache, k) for r, k in zip(parts, keys))
            line = {"split": split, "method": m}
            for v in variants(m):
                ea, eb = (sa["_values"].get(v, a), sb["_values"].get(v, b))
                names = [p for p in ea.parameters if p in eb.parameters and not p.endswith("_0")
                         and usable(ea, p) and usable(eb, p)]
                line[v] = rms([(ea.value(p) - eb.value(p)) / math.hypot(sa[v][p], sb[v][p]) for p in names])
            for part, st in (("a", sa), ("b", sb)):
                line[f"hac_over_colored_{part}"] = st["_kinds"]["hac_over_colored"]
                line[f"lag_s_{part}"] = st["_kinds"]["lag_s"]
            line["cpu_s"] = time.process_time() - t0
            lines.append(line)
            print(f"{split:18s} {m:4s} " + ", ".join(f"{v} {line[v]:.2f}" for v in variants(m))
                  + f"; sandwich / coloured std {line['hac_over_colored_a']:.2f}, {line['hac_over_colored_b']:.2f}, "
                  f"lag {line['lag_s_a']:.2f}, {line['lag_s_b']:.2f} s ({line['cpu_s']:.0f} s CPU)", flush=True)
    return pd.DataFrame(lines)


def mc_table(rows, methods, seeds: int, first: int = 0) -> pd.DataFrame:
    """Honesty RMS(error/std) of the strong derivatives per simulated row, method and std variant."""
    lines = []
    for row in rows:
        axis = dm.ROWS[row][0]
        for m in methods:
            t0, err, kinds = time.process_time(), {v: [] for v in variants(m)}, []
            for s in range(first, first + seeds):
                rec = dm.record(row, s)
                truth = rec.meta.get("truth", {})
                est, stds = all_stds(m, axis, rec, {}, "r")
                kinds.append(stds["_kinds"])
                for v in err:
                    e = stds["_values"].get(v, est)
                    err[v] += [(e.value(p) - truth[p]) / stds[v][p] for p in dm.judged(rec, axis)
                               if p in e.parameters and p in truth and stds[v].get(p)]
            lines.append({"row": row, "method": m, "seeds": f"{first}-{first + seeds - 1}", **{v: rms(x) for v, x in err.items()},
                          **{k: float(np.median([x[k] for x in kinds])) for k in ("hac_over_colored", "lag_s")},
                          "cpu_s": time.process_time() - t0})
            r = lines[-1]
            print(f"{row:20s} {m:4s} " + ", ".join(f"{v} {r[v]:.2f}" for v in err)
                  + f"; sandwich / coloured std {r['hac_over_colored']:.2f}, lag {r['lag_s']:.2f} s ({r['cpu_s']:.0f} s CPU)",
                  flush=True)
    return pd.DataFrame(lines)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--real", action="store_true", help="the real splits: RMS(z) per method and std variant")
    ap.add_argument("--mc", action="store_true", help="the simulated rows: honesty per method and std variant")
    ap.add_argument("--rows", default=",".join(MC_ROWS), help="simulated rows of --mc")
    ap.add_argument("--seeds", type=int, default=4, help="seeds per simulated row (--mc)")
    ap.add_argument("--first-seed", type=int, default=0, help="the first seed of --mc (data held out from a choice)")
    ap.add_argument("--methods", default="ls,oem", help="methods (ls, oem)")
    ap.add_argument("--records", default="defaults-matrix/records",
                    help="folder of the reconstructed real records (shared with tools/defaults_matrix.py)")
    ap.add_argument("-o", "--output", default=None, help="folder for real.csv and mc.csv")
    ap.add_argument("--smoke", action="store_true", help="the smallest case (--mc, one row, one seed, ls): that it runs")
    a = ap.parse_args(argv)
    if a.smoke:
        a.real, a.mc, a.rows, a.seeds, a.methods = False, True, "indep-lat", 1, "ls"
    rows, methods = [r for r in a.rows.split(",") if r], [m for m in a.methods.split(",") if m]
    bad = [r for r in rows if r not in dm.ROWS or not dm.ROWS[r][2]]
    if bad or a.seeds < 1 or a.first_seed < 0 or any(m not in FIT_VARIANTS for m in methods):
        ap.error(f"unknown or real row {bad[0]}" if bad else "--seeds must be at least 1, --first-seed at least 0; methods: ls, oem")
    if not (a.real or a.mc):
        ap.error("nothing to do: give --real or --mc")
    tables = {}
    if a.real:
        dm.RECORDS_DIR[0] = a.records
        tables["real"] = real_table(a.records, methods)
    if a.mc:
        tables["mc"] = mc_table(rows, methods, a.seeds, a.first_seed)
    write_tables(a.output, **tables)


if __name__ == "__main__":
    main()
