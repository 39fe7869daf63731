"""The campaign results table and its summary statistics.

One row per run x method x parameter (a failed run or method: one row per method, with no
parameter and its error message). Every column except :data:`TIMING_COLUMNS` is a pure
function of the run spec, so two executions of a campaign (1 or 2 workers, interrupted and
resumed or not) give tables whose :func:`reproducible_part` is identical.

The summary, per condition (the run fields except the seed), method and parameter: bias,
RMS error, median absolute error, mean reported std, the actual spread of the estimates
(sample std over the seeds), the honesty ratio = mean reported std / actual spread, and the
fraction of runs whose error is inside 2 reported std.

:func:`honesty_parts`, per condition, method and parameter and per condition and method over
its parameters: honesty RMS(error/std) split into its bias part (the mean error over the runs
against the std: no std covers it) and its scatter part (the errors' spread against the std:
too small a std shows here), by :func:`flightid.statistics.honesty_split`, with a verdict a
sentence long per method (:func:`split_verdict`).
"""

from __future__ import annotations

import json

import numpy as np
import pandas as pd

from ..simulation.turbulence import parse_turbulence
from ..statistics import HONEST_BAND, honesty_split

CONDITION_COLUMNS = ["run_id", "kind", "model", "case", "speed_kts", "altitude_ft", "noise_pct", "turbulence",
                     "turbulence_sigma", "sensors",
                     "rate_hz", "duration", "nonlinear", "record", "window_start", "window_end", "group", "seed"]
METHOD_COLUMNS = ["method", "estimator", "options"]
ROW_COLUMNS = ["parameter", "estimate", "std", "truth", "error", "reference", "identifiable", "fit_R2",
               "fit_residual_std", "warnings", "diagnostics"]
STATUS_COLUMNS = ["status", "stage", "message"]
#: Columns that differ between executions of the same run (where and how fast it ran).
TIMING_COLUMNS = ["sim_time_s", "reconstruction_time_s", "fit_time_s", "run_time_s", "run_cpu_s", "worker"]
COLUMNS = CONDITION_COLUMNS + METHOD_COLUMNS + ROW_COLUMNS + STATUS_COLUMNS + TIMING_COLUMNS

FLOAT_COLUMNS = ["speed_kts", "altitude_ft", "noise_pct", "turbulence_sigma", "rate_hz", "duration", "window_start",
                 "window_end",
                 "estimate", "std", "truth", "error", "reference", "fit_R2", "fit_residual_std", "sim_time_s",
                 "reconstruction_time_s", "fit_time_s", "run_time_s", "run_cpu_s"]
#: Run fields the summary groups by (the seed and the run id are what varies within a group).
GROUP_COLUMNS = ["kind", "model", "case", "speed_kts", "altitude_ft", "noise_pct", "turbulence", "turbulence_sigma",
                 "sensors", "rate_hz",
                 "duration", "nonlinear", "group"]


def _condition(result: dict) -> dict:
    s = result["spec"]
    w = s.get("window") or [None, None]
    return {
        "run_id": result["run_id"], "kind": s["kind"], "model": s.get("model"), "case": s.get("case"),
        "speed_kts": s.get("speed_kts"), "altitude_ft": s.get("altitude_ft"), "noise_pct": s.get("noise_pct"),
        **_turbulence(s), "sensors": s.get("sensors"), "rate_hz": s.get("rate_hz"), "duration": s.get("duration"),
        "nonlinear": json.dumps(s["nonlinear"], sort_keys=True) if s.get("nonlinear") else None,
        "record": s.get("path"), "window_start": w[0], "window_end": w[1], "group": s.get("group"),
        "seed": s.get("seed", 0),
    }


def _turbulence(spec: dict) -> dict:
    """The turbulence columns: the option as given ("none" in calm air) and its rms gust
    velocity (m/s; 0 in calm air; both empty for a record from a file)."""
    if spec["kind"] != "simulation":
        return {"turbulence": None, "turbulence_sigma": None}
    level = spec.get("turbulence")
    if level is None:
        return {"turbulence": "none", "turbulence_sigma": 0.0}
    turb = parse_turbulence(level, spec["altitude_ft"], spec.get("turbulence_scale"), spec.get("turbulence_seed") or 0)
    return {"turbulence": str(level), "turbulence_sigma": turb.sigma}


def result_rows(result: dict) -> list[dict]:
    """The table rows of one run's result (as :func:`~flightid.campaign.execute.execute_run` returns it)."""
    cond = _condition(result)
    timing = result.get("timing", {})
    base_time = {"sim_time_s": timing.get("sim_time_s"), "reconstruction_time_s": timing.get("reconstruction_time_s"),
                 "run_time_s": timing.get("run_time_s"), "run_cpu_s": timing.get("run_cpu_s"),
                 "worker": result.get("worker")}
    rows = []
    if result["status"] == "failed" and not result.get("estimates"):
        for m in result["methods"]:
            rows.append({**cond, "method": m["label"], "estimator": m["method"],
                         "options": json.dumps(m.get("options", {}), sort_keys=True),
                         "status": "failed", "stage": result["stage"], "message": result["message"],
                         **base_time, "fit_time_s": None})
        return rows
    for e in result["estimates"]:
        head = {**cond, "method": e["method"], "estimator": e["estimator"], "options": e["options"]}
        t = {**base_time, "fit_time_s": e.get("fit_time_s")}
        if e["status"] != "ok":
            rows.append({**head, "status": "failed", "stage": "estimate", "message": e["message"], **t})
            continue
        for r in e["rows"]:
            rows.append({**head, **r, "status": "ok", "stage": "", "message": "", **t})
    return rows


def build_table(results: list[dict]) -> pd.DataFrame:
    """The results table of runs given in campaign order, with fixed columns and dtypes."""
    rows = [row for res in results for row in result_rows(res)]
    table = pd.DataFrame(rows, columns=COLUMNS)
    for c in FLOAT_COLUMNS:
        table[c] = pd.to_numeric(table[c], errors="coerce").astype(float)
    table["seed"] = table["seed"].astype("int64")
    table["identifiable"] = table["identifiable"].astype("boolean")
    for c in COLUMNS:
        if c not in FLOAT_COLUMNS and c not in ("seed", "identifiable"):
            table[c] = table[c].where(table[c].notna(), "").astype(str)
    return table.reset_index(drop=True)


def reproducible_part(table: pd.DataFrame) -> pd.DataFrame:
    """The table without the columns that record where and how fast each run went."""
    return table.drop(columns=[c for c in TIMING_COLUMNS if c in table])


def _group_columns(table: pd.DataFrame) -> list[str]:
    """The run fields that vary within the campaign (constant ones add nothing to a summary)."""
    return [c for c in GROUP_COLUMNS if c in table and table[c].nunique(dropna=False) > 1]


def _accuracy(est: np.ndarray, err: np.ndarray, std: np.ndarray, truth: np.ndarray) -> dict:
    """The statistics of one condition, method and parameter from its usable runs."""
    has_err = np.isfinite(err)
    # identical estimates (a deterministic method on noise-free data) spread by exactly 0,
    # not by the rounding of np.std
    spread = (0.0 if np.all(est == est[0]) else float(np.std(est, ddof=1))) if len(est) > 1 else np.nan
    mean_std = float(np.nanmean(std)) if np.isfinite(std).any() else np.nan
    both = has_err & np.isfinite(std)
    return {
        "truth": float(np.nanmean(truth)) if np.isfinite(truth).any() else np.nan,
        "mean_estimate": float(np.mean(est)) if len(est) else np.nan,
        "bias": float(np.mean(err[has_err])) if has_err.any() else np.nan,
        "rms_error": float(np.sqrt(np.mean(err[has_err] ** 2))) if has_err.any() else np.nan,
        "median_abs_error": float(np.median(np.abs(err[has_err]))) if has_err.any() else np.nan,
        "mean_std": mean_std,
        "spread": spread,
        "honesty_ratio": mean_std / spread if spread > 0 and np.isfinite(mean_std) else np.nan,
        "within_2std": float(np.mean(np.abs(err[both]) <= 2 * std[both])) if both.any() else np.nan,
    }


def summarize(table: pd.DataFrame, by: list[str] | None = None) -> pd.DataFrame:
    """Accuracy statistics per condition, method and parameter (see the module docstring).

    Unidentifiable entries (``identifiable`` False) are counted but not used: their value is
    not an estimate. ``honesty_ratio`` is NaN where the estimates do not spread at all
    (e.g. a noise-free simulation estimated by a deterministic method).
    """
    by = _group_columns(table) if by is None else list(by)
    keys = by + ["method"]
    ok = table[(table["status"] == "ok") & (table["parameter"] != "")]
    failed_runs = (table[table["status"] == "failed"].groupby(keys, dropna=False)["run_id"].nunique()
                   .rename("failed_runs"))
    # one pass over numpy columns (pandas indexing per group costs more than the statistics)
    usable = (ok["identifiable"].fillna(False).astype(bool) & np.isfinite(ok["estimate"])).to_numpy()
    columns = {c: ok[c].to_numpy(float) for c in ("estimate", "error", "std", "truth")}
    run_ids = ok["run_id"].to_numpy()
    out = []
    for key, rows in ok.groupby(keys + ["parameter"], dropna=False, sort=False).indices.items():
        use = rows[usable[rows]]
        est, err, std, truth = (columns[c][use] for c in ("estimate", "error", "std", "truth"))
        row = dict(zip(keys + ["parameter"], key if isinstance(key, tuple) else (key,)))
        row.update({"runs": int(len(set(run_ids[rows]))), "unidentifiable": int(len(rows) - len(use)),
                    **_accuracy(est, err, std, truth)})
        out.append(row)
    cols = keys + ["parameter", "runs", "failed_runs", "unidentifiable", "truth", "mean_estimate", "bias",
                   "rms_error", "median_abs_error", "mean_std", "spread", "honesty_ratio", "within_2std"]
    summary = pd.DataFrame(out, columns=[c for c in cols if c != "failed_runs"])
    failed_runs = failed_runs.reset_index()
    summary = summary.merge(failed_runs, on=keys, how="left")
    # A condition whose runs all failed still gets a line (with no parameter), so that the
    # failure shows in the summary and not only in the table.
    seen = summary[keys].drop_duplicates()
    lost = failed_runs.merge(seen, on=keys, how="left", indicator=True)
    lost = lost[lost["_merge"] == "left_only"].drop(columns="_merge")
    if len(lost):
        lost = lost.assign(parameter="", runs=0, unidentifiable=0)
        summary = pd.concat([summary, lost], ignore_index=True) if len(summary) else lost.reindex(columns=cols)
    summary["failed_runs"] = summary["failed_runs"].fillna(0).astype(int)
    return summary[cols].reset_index(drop=True)


def honesty_overview(summary: pd.DataFrame) -> pd.DataFrame:
    """Per condition and method: the median, min and max honesty ratio over the parameters,
    and the mean fraction inside 2 std (the figures a closing note quotes)."""
    keys = [c for c in summary.columns if c in GROUP_COLUMNS] + ["method"]
    g = summary.groupby(keys, dropna=False, sort=False)
    return pd.DataFrame({
        "parameters": g["parameter"].agg(lambda names: int((names != "").sum())),
        "honesty_median": g["honesty_ratio"].median(),
        "honesty_min": g["honesty_ratio"].min(),
        "honesty_max": g["honesty_ratio"].max(),
        "within_2std": g["within_2std"].mean(),
        "failed_runs": g["failed_runs"].max(),
    }).reset_index()


#: The parameter column of a method's row over all its parameters in :func:`honesty_parts`.
ALL_PARAMETERS = "all parameters"
PARTS_COLUMNS = ["parameter", "runs", "rms_z", "bias_part", "scatter_part", "bias_floor", "verdict"]


def honesty_parts(table: pd.DataFrame, by: list[str] | None = None) -> pd.DataFrame:
    """Per condition (``by``: default the run fields that vary), method and parameter: the runs
    used (identifiable, with an error and a positive std), ``rms_z`` = RMS(error/std), its
    ``bias_part``, ``scatter_part`` and ``bias_floor`` (:func:`~flightid.statistics.error_split`);
    then per condition and method a row of parameter :data:`ALL_PARAMETERS` over them all
    (:func:`~flightid.statistics.honesty_split`) and its ``verdict``."""
    by = _group_columns(table) if by is None else list(by)
    keys = by + ["method"]
    ok = table[(table["status"] == "ok") & (table["parameter"] != "")]
    ok = ok[ok["identifiable"].fillna(False).astype(bool) & np.isfinite(ok["error"]) & (ok["std"] > 0)]
    out = []
    for key, g in ok.groupby(keys, dropna=False, sort=False):
        head = dict(zip(keys, key if isinstance(key, tuple) else (key,)))
        names = list(dict.fromkeys(g["parameter"]))
        cols = {p: rows for p, rows in g.groupby("parameter", sort=False)}
        split = honesty_split({p: cols[p]["error"].to_numpy(float) for p in names},
                              {p: cols[p]["std"].to_numpy(float) for p in names})
        for p, d in split["derivatives"].items():
            out.append({**head, "parameter": p, "runs": d["runs"], "rms_z": d["honesty"], "bias_part": d["bias_part"],
                        "scatter_part": d["scatter_part"], "bias_floor": d["bias_floor"], "verdict": ""})
        out.append({**head, "parameter": ALL_PARAMETERS, "runs": split["runs"], "rms_z": split["honesty"],
                    "bias_part": split["bias_part"], "scatter_part": split["scatter_part"],
                    "bias_floor": split["bias_floor"], "verdict": split_verdict(head["method"], split)})
    return pd.DataFrame(out, columns=keys + PARTS_COLUMNS)


def split_verdict(method: str, split: dict) -> str:
    """One sentence on what ``method``'s remaining error is, from its :func:`honesty_split`:
    the bias part counts as bias where it is above the scatter part and twice the bias floor
    (what the runs' scatter alone would leave in a mean of so few runs)."""
    h, b, s, floor = (split[k] for k in ("honesty", "bias_part", "scatter_part", "bias_floor"))
    if not np.isfinite(h):
        return f"{method}: no run gives an error with a positive std; nothing to judge."
    s = s if np.isfinite(s) else 0.0
    floor = floor if np.isfinite(floor) else 0.0
    parts = f"RMS(error/std) {h:.2f}: bias part {b:.2f}, scatter part {s:.2f}"
    biased = b > s and b > 2 * floor
    worst = ", ".join(f"{k} {v:+.1f}" for k, v in split["largest_bias"] if abs(v) > 2 * floor)
    where = f"; largest mean error / std: {worst}" if biased and worst else ""
    if h < HONEST_BAND[0]:
        return f"{method}: the std is larger than the errors ({parts})."
    if h <= HONEST_BAND[1]:
        return (f"{method}: the std covers the errors ({parts})" + (
            "; most of the error is bias, which more data would not shrink" + where if biased else "") + ".")
    if biased:
        return (f"{method}: the error is mostly bias, which every run repeats: a larger std would not cover it; "
                f"the model structure or the data is the cause ({parts}{where}).")
    return (f"{method}: the std is too small (scatter {s:.1f}x the std; {parts}"
            + ("; a bias besides, above what the scatter alone gives" if b > 2 * floor and b > 0.5 else "") + ").")
