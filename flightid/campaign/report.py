"""The campaign report (``flightid campaign-report``): figures and a markdown summary of a finished
Monte-Carlo campaign.

- ``errors_<condition>.png``: error distributions per method (box plots over the runs, one
  panel per parameter) with the mean reported +/- 2 std beside them;
- ``honesty.png``: the honesty ratio (mean reported std / actual spread) per parameter and method;
- ``accuracy_vs_noise.png``: RMS error (and mean reported std) against the noise level;
- ``accuracy_vs_turbulence.png``: the same against the rms gust velocity, and
  ``turbulence.png``: per method, the median over the parameters of |bias|, RMS error (both
  relative to max(|truth|, 0.05)), the honesty ratio and RMS error / mean reported std against it;
- ``summary.md`` and ``summary.csv``: the numbers behind them; in ``summary.md`` per condition
  also each method's honesty RMS(error/std) split into its bias and scatter parts, per parameter
  and over them all, with a sentence per method on which the remaining error is
  (:func:`~flightid.campaign.table.honesty_parts`; its numbers in ``honesty_parts.csv``).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import matplotlib
import numpy as np
import pandas as pd
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from ..errors import FlightIDError
from ..records import KNOWN_PARAMETERS, atomic_write, check_writable
from ..report.axes import LATERAL, parameter_groups
from ..report.figures import RC, colours, png_bytes
from .runner import read_results
from .table import ALL_PARAMETERS, GROUP_COLUMNS, honesty_overview, honesty_parts, summarize

COLUMN_TITLES = {"0": "0", "beta": "β", "p": "p", "r": "r", "da": "δa", "dr": "δr", "alpha": "α", "alpha2": "α²",
                 "q": "q", "de": "δe", "alphadot": "α̇"}
LINESTYLES = ("-", "--", ":", "-.")


def _conditions(summary: pd.DataFrame, exclude=()) -> list[str]:
    return [c for c in GROUP_COLUMNS if c in summary and c not in exclude]


def condition_label(row, columns) -> str:
    parts = []
    for c in columns:
        v = row[c]
        if v is None or (isinstance(v, float) and math.isnan(v)) or v == "":
            continue
        if c == "noise_pct":
            parts.append(f"noise {v:g} %")
        elif c == "speed_kts":
            parts.append(f"{v:g} kn")
        elif c == "altitude_ft":
            parts.append(f"{v:g} ft")
        elif c == "turbulence":
            parts.append(f"turbulence {v}")
        elif c == "turbulence_sigma":
            parts.append(f"gusts {v:.3g} m/s rms")
        elif isinstance(v, float):
            parts.append(f"{c} {v:g}")
        else:
            parts.append(str(v))
    return ", ".join(parts) or "all runs"


def _slug(text: str) -> str:
    keep = "".join(ch if ch.isalnum() else "_" for ch in text.replace(" %", "pct"))
    return "_".join(p for p in keep.split("_") if p) or "all"


def new_figure(width: float, height: float):
    """A headless figure with a fixed layout (constrained layout is slow on many panels)."""
    with matplotlib.rc_context(RC):
        fig = Figure(figsize=(width, height), dpi=110)
    FigureCanvasAgg(fig)
    return fig


def _grid(rows: pd.DataFrame) -> dict[str, list[str]]:
    """Coefficient -> its parameters the results carry (a row of panels each, lateral then
    longitudinal); the lateral grid, empty, where they carry none."""
    return parameter_groups(set(rows["parameter"])) or parameter_groups(LATERAL.parameters, [LATERAL])


def _panels(fig, grid: dict[str, list[str]]):
    """A panel per parameter of the grid, as (axes, parameter, row index); unused panels hidden."""
    ncols = max(len(v) for v in grid.values())
    with matplotlib.rc_context(RC):
        axes = fig.subplots(len(grid), ncols, squeeze=False)
    for i, names in enumerate(grid.values()):
        for ax in axes[i][len(names):]:
            ax.set_visible(False)
    return axes, [(axes[i][j], n, i) for i, names in enumerate(grid.values()) for j, n in enumerate(names)]


def _panel_title(name: str) -> str:
    c, _, x = name.partition("_")
    return f"{c}_{COLUMN_TITLES.get(x, x)}"


def grid_height(grid: dict) -> float:
    """Figure height for the grid's rows (7.2 in for the lateral three)."""
    return 0.9 + 2.1 * max(len(grid), 1)


def error_figure(rows: pd.DataFrame, methods: list[str], title: str):
    """Box plots of the estimation error per method, one panel per parameter; the grey bar
    beside each box is +/- 2 x the method's mean reported std (an honest method's box sits
    inside it)."""
    colour = colours(methods)
    grid = _grid(rows)
    fig = new_figure(14.0, grid_height(grid))
    axes, panels = _panels(fig, grid)
    with matplotlib.rc_context(RC):
        for ax, p, i in panels:
            data, stds, pos = [], [], []
            for k, m in enumerate(methods):
                g = rows[(rows["parameter"] == p) & (rows["method"] == m)]
                g = g[g["identifiable"].fillna(False).astype(bool)]
                err = g["error"].to_numpy(float)
                err = err[np.isfinite(err)]
                if not len(err):
                    continue
                data.append(err)
                stds.append(float(np.nanmean(g["std"].to_numpy(float))) if g["std"].notna().any() else np.nan)
                pos.append(k)
            if data:
                bp = ax.boxplot(data, positions=pos, widths=0.5, showfliers=True, patch_artist=True,
                                flierprops={"markersize": 2.5})
                for patch, k in zip(bp["boxes"], pos):
                    patch.set_facecolor(colour[methods[k]])
                    patch.set_alpha(0.55)
                for s, k in zip(stds, pos):
                    if np.isfinite(s):
                        ax.plot([k + 0.38, k + 0.38], [-2 * s, 2 * s], color="0.45", lw=3, alpha=0.6,
                                solid_capstyle="butt")
            ax.axhline(0.0, color="k", lw=0.8)
            ax.set_xticks(range(len(methods)))
            ax.set_xticklabels(methods if i == len(grid) - 1 else [], rotation=45, ha="right")
            ax.set_xlim(-0.6, len(methods) - 0.4)
            ax.set_title(_panel_title(p))
            ax.ticklabel_format(axis="y", style="sci", scilimits=(-2, 3))
        axes[0][0].set_ylabel("error (estimate - truth)")
        fig.suptitle(f"Estimation errors over the runs: {title}  (grey: ± 2 × mean reported std)")
        fig.subplots_adjust(left=0.05, right=0.99, top=0.91, bottom=0.05 + 0.0075 * max(len(m) for m in methods),
                            wspace=0.42, hspace=0.32)
    return fig


def honesty_figure(summary: pd.DataFrame, methods: list[str], cond_cols: list[str]):
    """Honesty ratio per parameter, one panel per condition, a marker per method (log scale);
    1 is an honest std, below it the method claims more accuracy than it delivers."""
    colour = colours(methods)
    groups = list(summary.groupby(cond_cols, dropna=False, sort=False)) if cond_cols else [(None, summary)]
    fig = new_figure(12.0, 0.9 + 2.3 * len(groups))
    with matplotlib.rc_context(RC):
        axes = fig.subplots(len(groups), 1, squeeze=False)[:, 0]
        names = [p for p in KNOWN_PARAMETERS if p in set(summary["parameter"])]
        for ax, (key, g) in zip(axes, groups):
            for k, m in enumerate(methods):
                gm = g[g["method"] == m].set_index("parameter").reindex(names)
                x = np.arange(len(names)) + (k - (len(methods) - 1) / 2) * 0.12
                ax.plot(x, gm["honesty_ratio"].to_numpy(float), "o", color=colour[m], ms=4.5, label=m)
            ax.axhline(1.0, color="k", lw=0.8)
            ax.axhspan(0.5, 2.0, color="0.85", alpha=0.5, lw=0)
            ax.set_yscale("log")
            vals = g["honesty_ratio"].to_numpy(float)
            vals = vals[np.isfinite(vals) & (vals > 0)]
            lo = min([0.4] + list(vals * 0.8))
            hi = max([2.5] + list(vals * 1.25))
            ax.set_ylim(lo, hi)
            ticks = [v for v in (0.01, 0.03, 0.1, 0.25, 0.5, 1, 2, 4, 10, 30, 100) if lo <= v <= hi]
            ax.set_yticks(ticks, [f"{v:g}" for v in ticks])
            ax.minorticks_off()
            ax.set_xticks(range(len(names)))
            ax.set_xticklabels(names, rotation=60, ha="right", fontsize=7.5)
            ax.set_ylabel("mean std / spread")
            label = condition_label(g.iloc[0], cond_cols) if cond_cols else "all runs"
            ax.set_title(label, loc="left")
        # Above the first panel, right of its title: a legend never hides a point.
        axes[0].legend(loc="lower right", bbox_to_anchor=(1.0, 1.0), ncol=len(methods), frameon=False)
        fig.suptitle("Honesty ratio: mean reported std / actual spread of the estimates (band: 0.5-2)")
        height = 0.9 + 2.3 * len(groups)
        fig.subplots_adjust(left=0.07, right=0.99, top=1 - 0.75 / height, bottom=0.75 / height, hspace=0.75)
    return fig


#: Sweep variables of the accuracy figures: column -> (x label, title, file name).
SWEEPS = {"noise_pct": ("noise, % of max amplitude", "measurement noise", "accuracy_vs_noise.png"),
          "turbulence_sigma": ("rms gust velocity, m/s", "turbulence", "accuracy_vs_turbulence.png")}
#: Floor of |truth| in the relative errors of turbulence_figure (derivatives near zero).
RELATIVE_FLOOR = 0.05


def noise_figure(summary: pd.DataFrame, methods: list[str], other_cols: list[str], x: str = "noise_pct"):
    """RMS error (filled markers) and mean reported std (open markers, thin lines) against the
    sweep variable ``x`` (a SWEEPS column), one panel per parameter; line style per remaining
    condition (e.g. the case)."""
    colour = colours(methods)
    grid = _grid(summary)
    fig = new_figure(14.0, grid_height(grid))
    axes, panels = _panels(fig, grid)
    groups = list(summary.groupby(other_cols, dropna=False, sort=False)) if other_cols else [(None, summary)]
    with matplotlib.rc_context(RC):
        for ax, p, i in panels:
            for gi, (key, g) in enumerate(groups):
                ls = LINESTYLES[gi % len(LINESTYLES)]
                for m in methods:
                    gm = g[(g["method"] == m) & (g["parameter"] == p)].sort_values(x)
                    if not len(gm):
                        continue
                    ax.plot(gm[x], gm["rms_error"], ls, marker="o", ms=3.5, color=colour[m], lw=1.5)
                    ax.plot(gm[x], gm["mean_std"], ls, marker="o", ms=3.5, mfc="white",
                            color=colour[m], lw=0.7, alpha=0.8)
            ax.set_title(_panel_title(p))
            ax.ticklabel_format(axis="y", style="sci", scilimits=(-2, 3))
            if i == len(grid) - 1:
                ax.set_xlabel(SWEEPS[x][0])
        axes[0][0].set_ylabel("RMS error")
        handles = [Line2D([], [], color=colour[m], marker="o", label=m) for m in methods]
        handles += [Line2D([], [], color="0.3", marker="o", mfc="white", lw=0.7,
                           label="open markers, thin: mean reported std")]
        if other_cols:
            handles += [Line2D([], [], color="0.3", ls=LINESTYLES[gi % len(LINESTYLES)],
                               label=condition_label(g.iloc[0], other_cols)) for gi, (_, g) in enumerate(groups)]
        fig.legend(handles=handles, loc="lower center", ncol=min(len(handles), 8))
        fig.suptitle(f"Accuracy against {SWEEPS[x][1]}: RMS error over the seeds")
        fig.subplots_adjust(left=0.05, right=0.99, top=0.91, bottom=0.14, wspace=0.42, hspace=0.35)
    return fig


def turbulence_table(summary: pd.DataFrame) -> pd.DataFrame:
    """Per turbulence level and method (and any other condition that varies, e.g. the model),
    medians over the identifiable parameters: |bias| and RMS error relative to
    max(|truth|, RELATIVE_FLOOR) (%), |bias| / mean std, the honesty ratio (mean std / spread)
    and RMS error / mean std (1 for an honest, unbiased method)."""
    s = summary[summary["parameter"] != ""].copy()
    scale = np.maximum(np.abs(s["truth"]), RELATIVE_FLOOR)
    s["bias_pct"] = 100 * np.abs(s["bias"]) / scale
    s["rms_pct"] = 100 * s["rms_error"] / scale
    s["bias_over_std"] = np.abs(s["bias"]) / s["mean_std"]
    s["rms_over_std"] = s["rms_error"] / s["mean_std"]
    keys = _other_conditions(s) + ["turbulence_sigma", "turbulence", "method"]
    g = s.groupby(keys, dropna=False, sort=False)
    out = g[["bias_pct", "rms_pct", "bias_over_std", "honesty_ratio", "rms_over_std"]].median()
    out = out.reset_index().sort_values(keys[:-3] + ["turbulence_sigma", "method"], kind="stable")
    return out.reset_index(drop=True)


def _other_conditions(summary: pd.DataFrame) -> list[str]:
    """The condition columns besides the turbulence that vary in the summary."""
    return [c for c in _conditions(summary, ("turbulence", "turbulence_sigma"))
            if summary[c].nunique(dropna=False) > 1]


def _ratio_axis(ax, values: np.ndarray) -> None:
    """A log axis for ratios around 1, its line at 1 and plainly labelled ticks."""
    ax.axhline(1.0, color="k", lw=0.8)
    ax.set_yscale("log")
    values = values[np.isfinite(values) & (values > 0)]
    lo, hi = min([0.7] + list(values * 0.85)), max([1.4] + list(values * 1.2))
    ax.set_ylim(lo, hi)
    ticks = [v for v in (0.1, 0.2, 0.3, 0.5, 0.7, 1, 1.5, 2, 3, 5, 10) if lo <= v <= hi]
    ax.set_yticks(ticks, [f"{v:g}" for v in ticks])
    ax.minorticks_off()


def turbulence_figure(summary: pd.DataFrame, methods: list[str]):
    """The turbulence_table's medians against the rms gust velocity, one panel each."""
    table = turbulence_table(summary)
    others = _other_conditions(summary)
    groups = list(table.groupby(others, dropna=False, sort=False)) if others else [(None, table)]
    colour = colours(methods)
    panels = (("bias_pct", "median |bias|, % of |truth|", False), ("rms_pct", "median RMS error, % of |truth|", False),
              ("honesty_ratio", "median honesty (mean std / spread)", True),
              ("rms_over_std", "median RMS error / mean std", True))
    fig = new_figure(14.0, 3.6)
    with matplotlib.rc_context(RC):
        axes = fig.subplots(1, len(panels))
        for ax, (col, title, log) in zip(axes, panels):
            for gi, (_, g) in enumerate(groups):
                for m in methods:
                    tm = g[g["method"] == m]
                    ax.plot(tm["turbulence_sigma"], tm[col], LINESTYLES[gi % len(LINESTYLES)], marker="o", ms=4,
                            color=colour[m], label=m if gi == 0 else None)
            if log:
                _ratio_axis(ax, table[col].to_numpy(float))
            ax.set_title(title)
            ax.set_xlabel("rms gust velocity, m/s")
        axes[0].legend(frameon=False)
        if others:
            styles = "; ".join(f"{LINESTYLES[gi % len(LINESTYLES)]} {condition_label(g.iloc[0], others)}"
                               for gi, (_, g) in enumerate(groups))
            axes[-1].set_title(axes[-1].get_title() + "\n" + styles, fontsize=7)
        fig.suptitle("Methods in turbulence: medians over the derivatives of each method's campaign statistics")
        fig.subplots_adjust(left=0.05, right=0.99, top=0.82, bottom=0.16, wspace=0.3)
    return fig


def _fmt(v, prec=3) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "-"
    if isinstance(v, (int, np.integer)):
        return str(v)
    return f"{v:.{prec}g}"


def _md_table(frame: pd.DataFrame) -> str:
    head = "| " + " | ".join(frame.columns) + " |\n|" + "|".join("---" for _ in frame.columns) + "|\n"
    body = "".join("| " + " | ".join(_fmt(v) if not isinstance(v, str) else v for v in row) + " |\n"
                   for row in frame.itertuples(index=False))
    return head + body


#: What the bias and scatter parts are, under each condition's table of them.
PARTS_NOTE = ("RMS(error/std) over the runs (about 1 for an honest std), split: bias part = mean error / median "
              "std (the error every run repeats: of the model structure or the data; no std covers it), scatter "
              "part = sd of the errors / median std (above 1: the std is too small). With a constant std, "
              "RMS² = bias part² + (runs - 1)/runs × scatter part². bias floor = scatter part / √runs: the bias "
              "part the scatter alone leaves in a mean of so few runs; a bias part within twice it is not "
              "counted as bias. The row 'all parameters': RMS over the parameters.")


def parts_lines(parts: pd.DataFrame, row, cond_cols: list[str]) -> list[str]:
    """The markdown of one condition's :func:`honesty_parts`: a verdict per method, then the table."""
    mine = parts
    for c in cond_cols:
        mine = mine[(mine[c] == row[c]) | (mine[c].isna() & pd.isna(row[c]))] if c in mine else mine
    if not len(mine):
        return []
    rows = mine[["method", "parameter", "runs", "rms_z", "bias_part", "scatter_part", "bias_floor"]]
    rows = rows.rename(columns={"rms_z": "RMS(error/std)", "bias_part": "bias part", "scatter_part": "scatter part",
                                "bias_floor": "bias floor"})
    verdicts = [f"- {v}" for v in mine.loc[mine["parameter"] == ALL_PARAMETERS, "verdict"]]
    return ["### Bias or scatter: what the remaining error is", ""] + verdicts + ["", _md_table(rows), "",
                                                                                  PARTS_NOTE, ""]


def summary_markdown(table: pd.DataFrame, summary: pd.DataFrame, name: str, figures: list[str]) -> str:
    runs = table["run_id"].nunique()
    failed = table[table["status"] == "failed"]
    lines = [f"# Campaign report: {name}", "",
             f"{runs} runs, {table['method'].nunique()} methods ({', '.join(table['method'].unique())}), "
             f"{failed['run_id'].nunique()} runs with a failure.", ""]
    lines += ["## Honesty ratio per condition and method", "",
              "Honesty ratio = mean reported std / actual spread (sample std over the seeds); 1 is honest, "
              "below 1 the method claims more accuracy than it delivers. `within_2std`: fraction of the runs "
              "whose error is inside 2 reported std (0.95 for an honest, unbiased method).", "",
              _md_table(honesty_overview(summary)), ""]
    if "turbulence_sigma" in summary and summary["turbulence_sigma"].nunique() > 1:
        lines += ["## Methods in turbulence", "",
                  "Medians over the identifiable derivatives: |bias| and RMS error in % of max(|truth|, "
                  f"{RELATIVE_FLOOR:g}), |bias| / mean reported std, the honesty ratio and RMS error / mean "
                  "reported std (1 for an honest, unbiased method).", "",
                  _md_table(turbulence_table(summary)), ""]
    cond_cols = _conditions(summary)
    parts = honesty_parts(table, cond_cols)
    groups = list(summary.groupby(cond_cols, dropna=False, sort=False)) if cond_cols else [(None, summary)]
    for _, g in groups:
        label = condition_label(g.iloc[0], cond_cols) if cond_cols else "all runs"
        lines += [f"## {label}", ""]
        cols = ["method", "parameter", "runs", "truth", "mean_estimate", "bias", "rms_error", "median_abs_error",
                "mean_std", "spread", "honesty_ratio", "within_2std"]
        lines += [_md_table(g[cols]), ""]
        lines += parts_lines(parts, g.iloc[0], cond_cols)
    if len(failed):
        lines += ["## Failures", ""]
        f = failed.drop_duplicates(["run_id", "method"])[["run_id", "method", "stage", "message"]]
        lines += [_md_table(f.head(50)), ""]
        if len(f) > 50:
            lines += [f"... and {len(f) - 50} more (see results.parquet, column 'message').", ""]
    lines += ["## Figures", ""] + [f"![{f}]({f})" for f in figures] + [""]
    return "\n".join(lines)


def _campaign_name(src: Path | None) -> str:
    """The name in the campaign's ``campaign.json`` (beside its results), else the folder's."""
    if src is None:
        return "campaign"
    folder = src if src.is_dir() else src.parent
    try:
        with open(folder / "campaign.json", encoding="utf-8") as fh:
            return str(json.load(fh).get("name") or folder.name)
    except (OSError, ValueError):
        return folder.name


def campaign_report(results, output_dir: str | Path, force: bool = False, name: str | None = None) -> list[Path]:
    """Write the figures and summary of a campaign (its folder, its results file or a table)."""
    if isinstance(results, pd.DataFrame):
        table, src = results, None
    else:
        src = Path(results)
        table = read_results(src)
    if not len(table) or "run_id" not in table:
        raise FlightIDError("the campaign results table is empty")
    out = Path(output_dir)
    summary = summarize(table)
    methods = list(dict.fromkeys(table["method"]))
    ok = table[(table["status"] == "ok") & (table["parameter"] != "")]
    cond_cols = _conditions(summary)
    files: dict[Path, bytes | str] = {}
    groups = list(ok.groupby(cond_cols, dropna=False, sort=False)) if cond_cols else [(None, ok)]
    for _, g in groups:
        label = condition_label(g.iloc[0], cond_cols) if cond_cols else "all runs"
        files[out / f"errors_{_slug(label)}.png"] = png_bytes(error_figure(g, methods, label))
    estimated = summary[summary["parameter"] != ""]  # conditions whose every run failed have no parameters
    if len(estimated):
        files[out / "honesty.png"] = png_bytes(honesty_figure(estimated, methods, cond_cols))
        for x, (_, _, file_name) in SWEEPS.items():
            if x in cond_cols and estimated[x].nunique() > 1:
                # the sweep's own text column (turbulence beside turbulence_sigma) is no other condition
                skip = {x, "turbulence" if x == "turbulence_sigma" else "turbulence_sigma"}
                others = [c for c in cond_cols if c not in skip and estimated[c].nunique(dropna=False) > 1]
                files[out / file_name] = png_bytes(noise_figure(estimated, methods, others, x))
        if "turbulence_sigma" in cond_cols and estimated["turbulence_sigma"].nunique() > 1:
            files[out / "turbulence.png"] = png_bytes(turbulence_figure(estimated, methods))
    figures = [p.name for p in files]
    if name is None:
        name = _campaign_name(src)
    files[out / "summary.md"] = summary_markdown(table, summary, name, figures)
    files[out / "summary.csv"] = summary.to_csv(index=False, float_format="%.10g", lineterminator="\n")
    files[out / "honesty_parts.csv"] = honesty_parts(table, cond_cols).to_csv(index=False, float_format="%.10g",
                                                                              lineterminator="\n")
    check_writable(list(files), force)
    atomic_write(files, force=force)
    return list(files)


def campaign_report_cli(args) -> None:
    """``flightid campaign-report RESULTS -o DIR [--force]``."""
    paths = campaign_report(args.results, args.output, force=args.force)
    print(f"wrote {len(paths)} files to {args.output}: {', '.join(p.name for p in paths)}")
