"""The report's figures, drawn headless (matplotlib Agg, no pyplot state) and returned as PNG bytes.

- :func:`parameter_figure`: every method's estimates (± 2 std) beside the truth/reference;
- :func:`delta_histograms`: what the Delta method's std means: the per-point estimates with the
  trimmed band (paper mode, the paper's Fig. 2), the bootstrap networks' values (refined mode),
  never a histogram of values that agree to rounding;
- :func:`coefficient_figure`: measured against model total coefficients of one axis (Cy, Cl,
  Cn as the paper's Fig. 4; CL, CD, Cm);
- :func:`alpha_figure`: CL, CD, Cm against alpha: measured, each method's model line with the
  other regressors held at their means, and the partial residuals that line must pass through;
- :func:`output_fit_figure`: measured against model outputs of the output-error fit, with residuals;
- :func:`inputs_figure`: control inputs and motion, with the regressor correlation matrix;
- :func:`tolerance_figure`: a proof of match's record against the model, with the tolerance bands.

Plots are in engineering units (deg, deg/s) although everything inside is SI and radians.
"""

from __future__ import annotations

import io
import math
import zlib
from dataclasses import dataclass

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from matplotlib.figure import Figure

from ..units import DEG
from .formatting import fmt_std, fmt_value

PER_DEG = 1.0 / DEG  # degrees per radian, for display

#: Colour of each method, the same in every report (measured data are black).
METHOD_COLOURS = {"ls": "#1f77b4", "oem": "#d62728", "fem": "#a0522d", "delta-paper": "#2ca02c",
                  "delta-refined": "#ff7f0e", "delta-oe": "#e6550d", "fdee": "#6a3d9a", "fdoe": "#b15928"}
#: Colours of other labels (and of a method's second estimate), chosen by the label's hash.
EXTRA_COLOURS = ("#9467bd", "#8c564b", "#e377c2", "#17becf", "#bcbd22", "#7f7f7f", "#393b79", "#637939")

#: channel -> (label, unit, factor from SI)
CHANNEL_DISPLAY = {
    "beta": ("sideslip β", "deg", PER_DEG),
    "p": ("roll rate p", "deg/s", PER_DEG),
    "r": ("yaw rate r", "deg/s", PER_DEG),
    "phi": ("bank angle φ", "deg", PER_DEG),
    "ay": ("lateral acceleration a_y", "m/s²", 1.0),
    "pdot": ("roll acceleration ṗ", "deg/s²", PER_DEG),
    "rdot": ("yaw acceleration ṙ", "deg/s²", PER_DEG),
    "da": ("aileron δa", "deg", PER_DEG),
    "dr": ("rudder δr", "deg", PER_DEG),
    "de": ("elevator δe", "deg", PER_DEG),
    "V": ("true airspeed V", "m/s", 1.0),
    "alpha": ("angle of attack α", "deg", PER_DEG),
    "q": ("pitch rate q", "deg/s", PER_DEG),
    "theta": ("pitch attitude θ", "deg", PER_DEG),
    "ax": ("longitudinal acceleration a_x", "m/s²", 1.0),
    "az": ("normal acceleration a_z", "m/s²", 1.0),
    "qdot": ("pitch acceleration q̇", "deg/s²", PER_DEG),
}

#: Regressor names as the figures print them (the longitudinal q is q cbar/(2V)).
REGRESSOR_DISPLAY = {"beta": "β", "p": "p s/V", "r": "r s/V", "da": "δa", "dr": "δr", "alpha": "α", "alpha2": "α²",
                     "q": "q c̄/(2V)", "de": "δe", "alphadot": "α̇ c̄/(2V)"}
#: Line colour of each channel in the inputs figure.
INPUT_COLOURS = {"da": "#1f77b4", "dr": "#d62728", "de": "#2ca02c", "beta": "#9467bd", "p": "#ff7f0e",
                 "r": "#17becf", "alpha": "#9467bd", "q": "#ff7f0e"}

RC = {
    "font.size": 9.5, "axes.titlesize": 10.5, "axes.labelsize": 9.5, "legend.fontsize": 8.5,
    "xtick.labelsize": 8.5, "ytick.labelsize": 8.5, "axes.grid": True, "grid.alpha": 0.3,
    "axes.spines.top": False, "axes.spines.right": False,
}


def colours(labels: list[str], methods: list[str] | None = None) -> dict[str, str]:
    """Colour per label: its method's fixed colour (``methods``: method[-mode] per label, default
    the labels themselves), else one picked by the label's hash; never by column order. Of two
    labels of one method, the one named after the method keeps the method's colour (neither
    does if neither is), so that the choice does not depend on the order either."""
    keys = [str(k) for k in (methods or labels)]
    out = {}
    for lab, key in zip(labels, keys):
        c = METHOD_COLOURS.get(key) or METHOD_COLOURS.get(str(lab))
        shared = keys.count(key) > 1 and str(lab) != key
        if c is not None and not shared:
            out[lab] = c
    for lab in labels:
        if lab not in out:
            start = zlib.crc32(str(lab).encode())
            free = [EXTRA_COLOURS[(start + k) % len(EXTRA_COLOURS)] for k in range(len(EXTRA_COLOURS))]
            out[lab] = next((x for x in free if x not in out.values()), free[0])
    return {lab: out[lab] for lab in labels}


def new_figure(width: float, height: float, layout: str | None = "constrained") -> Figure:
    """A bare Agg figure. Grids of many panels pass ``layout=None`` and set their margins with
    :func:`margins`: the constrained layout costs as much as drawing them."""
    # The Agg canvas on a bare Figure: headless, and no pyplot state shared with the caller.
    # deferred: matplotlib loads at the first figure (see _style)
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    with _style():
        fig = Figure(figsize=(width, height), dpi=110, layout=layout)
    FigureCanvasAgg(fig)
    return fig


def _style():
    """The report's matplotlib style (RC) as a context. matplotlib is imported here, at the
    first figure, not with the module: commands that only format the report's tables
    (estimate, reconstruct) draw nothing and need not load it."""
    import matplotlib  # deferred: see the docstring

    return matplotlib.rc_context(RC)


def margins(fig: Figure, left: float, right: float, bottom: float, top: float, wspace: float, hspace: float) -> None:
    """Subplot margins in inches (left, right, bottom, top) and relative gaps."""
    w, h = fig.get_size_inches()
    fig.subplots_adjust(left=left / w, right=1 - right / w, bottom=bottom / h, top=1 - top / h,
                        wspace=wspace, hspace=hspace)


def png_bytes(fig: Figure, dpi: int = 110) -> bytes:
    buf = io.BytesIO()
    with _style():
        fig.savefig(buf, format="png", dpi=dpi)
    return buf.getvalue()


def _subplots(fig: Figure, *args, **kw):
    with _style():
        return fig.subplots(*args, **kw)


# ---- parameter overview ------------------------------------------------------------------
def parameter_figure(groups: dict[str, list[str]], estimates: dict[str, dict], base: dict | None, base_label: str,
                     colour: dict[str, str]) -> Figure:
    """One small panel per parameter (a row per coefficient: ``groups`` coefficient -> its
    parameter names, offset first), each on its own scale: every method a dot with ± 2 std bars
    (a cross where not identifiable), the truth/reference a dashed line.
    ``estimates``: label -> {name: (value, std, ok)}."""
    from matplotlib.lines import Line2D  # deferred: matplotlib (see _style)
    from matplotlib.ticker import MaxNLocator

    coefs = list(groups)
    ncols = max(len(v) for v in groups.values())
    labels = list(estimates)
    fig = new_figure(13.0 * max(ncols, 4) / 6, 1.2 + (0.95 + 0.22 * len(labels)) * len(coefs), layout=None)
    left = 0.35 + 0.075 * max(len(lab) for lab in labels)
    margins(fig, left, 0.25, 0.7, 0.7, 0.28, 0.8)
    with _style():
        axes = np.atleast_2d(fig.subplots(len(coefs), ncols, squeeze=False))
        y = np.arange(len(labels))[::-1]
        for i, c in enumerate(coefs):
            for ax in axes[i, len(groups[c]):]:
                ax.set_visible(False)
            for j, n in enumerate(groups[c]):
                ax = axes[i, j]
                xs = []
                for yi, lab in zip(y, labels):
                    v, s, ok = estimates[lab].get(n, (None, None, True))
                    if v is None:
                        continue
                    xs += [v] if s is None else [v - 2 * s, v + 2 * s]
                    ax.errorbar(v, yi, xerr=None if s is None else 2 * s, fmt="o" if ok else "x", ms=5,
                                color=colour[lab], capsize=2.5, lw=1.2)
                if base and base.get(n) is not None:
                    ax.axvline(base[n], color="black", ls="--", lw=1.1)
                    xs.append(base[n])
                if xs:
                    lo, hi = min(xs), max(xs)
                    pad = 0.15 * (hi - lo) if hi > lo else max(abs(hi) * 0.05, 1e-3)
                    ax.set_xlim(lo - pad, hi + pad)
                else:
                    ax.text(0.5, 0.5, "not estimated", ha="center", va="center", transform=ax.transAxes,
                            color="0.5", fontsize=8)
                ax.set_ylim(-0.7, len(labels) - 0.3)
                ax.set_yticks(y, labels if j == 0 else [""] * len(labels))
                ax.xaxis.set_major_locator(MaxNLocator(3))
                ax.tick_params(axis="x", labelsize=7.5)
                ax.grid(axis="y", visible=False)
                ax.set_title(n, fontsize=9.5)
        handles = [Line2D([], [], color=colour[lab], marker="o", ls="", label=lab) for lab in labels]
        if base:
            handles.append(Line2D([], [], color="black", ls="--", label=base_label))
        handles.append(Line2D([], [], color="0.3", marker="x", ls="", label="not identifiable"))
        fig.legend(handles=handles, loc="upper center", ncol=len(handles), frameon=False,
                   bbox_to_anchor=(0.5, 1.0))
        fig.supxlabel("parameter value [-]; bars ± 2 std", fontsize=9, y=0.1 / fig.get_size_inches()[1])
    return fig


# ---- Delta method ------------------------------------------------------------------------
#: Per-point values that agree to this relative spread have no distribution worth drawing.
NO_SPREAD = 1e-6


@dataclass
class DeltaPanel:
    """One Delta-method parameter: per-point values, trimmed band, value, std (and what it is),
    and the bootstrap networks' values where the estimate stores them."""

    points: list
    band: list | None
    value: float | None
    std: float | None
    members: list | None = None
    std_label: str = "std"


def relative_spread(x: np.ndarray) -> float:
    return float(np.ptp(x)) / max(float(np.max(np.abs(x))), 1e-300) if x.size else 0.0


def panel_kind(panel: DeltaPanel) -> str:
    """"members" (the bootstrap values), "points" (a real per-point spread) or "line" (per-point
    values that agree to rounding: a line, no histogram narrower than its own noise)."""
    m = np.asarray(panel.members if panel.members is not None else [], dtype=float)
    if np.isfinite(m).sum() >= 2:
        return "members"
    x = np.asarray(panel.points, dtype=float)
    x = x[np.isfinite(x)]
    return "points" if x.size and relative_spread(x) > NO_SPREAD else "line"


def _limits(values: list[float], marks: list, truth) -> tuple[float, float]:
    lo, hi = min(list(values) + marks), max(list(values) + marks)
    if truth is not None and (hi - lo) > 0 and lo - 0.5 * (hi - lo) <= truth <= hi + 0.5 * (hi - lo):
        lo, hi = min(lo, truth), max(hi, truth)  # the truth widens the axis only if it stays readable
    pad = 0.06 * (hi - lo) if hi > lo else max(abs(hi), 1e-3) * 0.05
    return lo - pad, hi + pad


def _delta_panel(ax, n: str, p: DeltaPanel, truth, base_label: str) -> None:
    kind = panel_kind(p)
    x = np.asarray(p.points, dtype=float)
    x = x[np.isfinite(x)]
    v, s = p.value, p.std
    sband = [v - s, v + s] if v is not None and s else []
    if kind == "members":
        data = np.asarray(p.members, dtype=float)
        data = data[np.isfinite(data)]
        lo, hi = _limits(list(data), sband + ([v] if v is not None else []), truth)
    elif kind == "points":
        data = x
        marks = [b for b in (p.band or [])[:2] if b is not None] + ([v] if v is not None else []) + sband
        lo, hi = _limits(list(np.percentile(x, [1, 99])), marks, truth)  # the body; per-point tails can be far
    else:
        data = np.array([])
        centre = v if v is not None else (float(np.mean(x)) if x.size else 0.0)
        half = max(3 * (s or 0.0), 1e-3 * abs(centre), 1e-4)
        # No distribution to keep readable: the truth always on the axis.
        lo, hi = _limits([centre - half, centre + half], [] if truth is None else [truth], None)
    if kind == "points" and p.band:
        ax.axvspan(p.band[0], p.band[1], color="#f2c14e", alpha=0.35, zorder=0, lw=0)
    elif sband:
        ax.axvspan(*sband, color="#b9d3ee", alpha=0.5, zorder=0, lw=0)
    shown = data[(data >= lo) & (data <= hi)]
    if shown.size:
        bins = int(min(60, max(15, 2 * np.sqrt(shown.size)))) if kind == "points" else max(5, min(15, shown.size // 2))
        ax.hist(shown, bins=bins, range=(lo, hi), color="#6f8fc0", alpha=0.85, edgecolor="#3d5a8a", lw=0.4, zorder=2)
        ax.set_ylim(0, 1.15 * ax.get_ylim()[1])  # headroom: the std bar above the tallest bin
    if kind == "line":
        ax.text(0.5, 0.2, f"per-point values agree\nto {relative_spread(x):.0e} (relative):\nno spread to draw",
                transform=ax.transAxes, ha="center", va="center", fontsize=8, color="0.35", zorder=4,
                bbox=dict(fc="white", ec="none", alpha=0.8))
        ax.set_yticks([])
    if v is not None:
        ax.axvline(v, color="#b2182b", lw=1.6, zorder=3)
    if kind == "points" and sband:
        # The table's std, whatever it is (trimmed per-point std, bootstrap spread), as a bar.
        ax.errorbar(v, 0.93, xerr=s, transform=ax.get_xaxis_transform(), color="#b2182b", capsize=3, lw=1.4,
                    zorder=4)
    if truth is not None and lo <= truth <= hi:
        ax.axvline(truth, color="black", ls="--", lw=1.2, zorder=3)
    elif truth is not None:
        right = truth > hi
        ax.annotate(f"{base_label} {truth:+.4f}", xy=(0.99 if right else 0.01, 0.9), xycoords="axes fraction",
                    ha="right" if right else "left", va="center", fontsize=8,
                    bbox=dict(boxstyle="rarrow" if right else "larrow", fc="white", ec="0.3", lw=0.8))
    ax.set_xlim(lo, hi)
    ax.ticklabel_format(axis="x", useOffset=False)  # no offset printed over the label
    ax.set_xlabel(f"{n} [-]")
    ax.set_ylabel("count" if kind != "line" else "")
    cut = data.size - shown.size
    count = {"members": f"{data.size} networks", "points": f"n = {data.size}", "line": f"n = {x.size}"}[kind]
    head = n if v is None else f"{n} = {fmt_value(v)}" + (f" ± {fmt_std(s)}" if s is not None else "")
    ax.set_title(head + (f"  ({cut} of {data.size} off-scale)" if cut else f"  ({count})"), fontsize=9.5)


def _delta_legend(panels: dict[str, DeltaPanel], base, base_label: str) -> list:
    from matplotlib.lines import Line2D  # deferred: matplotlib (see _style)
    from matplotlib.patches import Patch

    kinds = {panel_kind(p) for p in panels.values()}
    std_label = next(iter(panels.values())).std_label
    handles = []
    if "points" in kinds:
        handles += [Patch(color="#6f8fc0", label="per-point estimates"),
                    Patch(color="#f2c14e", alpha=0.35, label="trimmed band (the values averaged)")]
    if "members" in kinds:
        handles.append(Patch(color="#6f8fc0", label="bootstrap networks' values"))
    if "points" in kinds:
        handles.append(Line2D([], [], color="#b2182b", marker="|", ms=8, lw=1.4, label=f"± {std_label}"))
    if kinds - {"points"}:
        handles.append(Patch(color="#b9d3ee", alpha=0.5, label=f"estimate ± {std_label}"))
    what = "trimmed mean" if kinds == {"points"} else "reported value"
    handles.append(Line2D([], [], color="#b2182b", lw=1.6, label=f"estimate ({what})"))
    if base:
        handles.append(Line2D([], [], color="black", ls="--", lw=1.2, label=base_label))
    return handles


def delta_histograms(panels: dict[str, DeltaPanel], base: dict | None, base_label: str, title: str) -> Figure:
    """One coefficient's Delta-method parameters, a panel each: the distribution behind the
    reported std (bootstrap networks, or the per-point estimates with the trimmed band), or,
    where the per-point values agree to rounding, the value with its std and no histogram."""
    from matplotlib.ticker import MaxNLocator  # deferred: matplotlib (see _style)

    names = list(panels)
    fig, axes = panel_grid(len(names), 2.5, 0.95, (0.65, 0.2, 0.55, 0.85, 0.3, 0.6))
    with _style():
        for ax, n in zip(axes, names):
            _delta_panel(ax, n, panels[n], (base or {}).get(n), base_label)
            ax.xaxis.set_major_locator(MaxNLocator(4))
        title_and_legend(fig, title, _delta_legend(panels, base, base_label))
    return fig


def panel_grid(count: int, row_height: float, extra_height: float, margin: tuple) -> tuple[Figure, list]:
    """A figure of ``count`` panels, three to a row (``row_height`` inches each, ``extra_height``
    for the title and legend; ``margin`` as :func:`margins`), the unused places hidden."""
    ncol = min(3, count)
    nrow = math.ceil(count / ncol)
    fig = new_figure(3.7 * ncol + 0.4, row_height * nrow + extra_height, layout=None)
    margins(fig, *margin)
    with _style():
        axes = list(np.atleast_1d(fig.subplots(nrow, ncol, squeeze=False)).ravel())
    for ax in axes[count:]:
        ax.set_visible(False)
    return fig, axes[:count]


def title_and_legend(fig: Figure, title: str, handles: list) -> None:
    """The figure's title and, under it, one row of legend entries."""
    h = fig.get_size_inches()[1]
    fig.suptitle(title, y=1 - 0.1 / h, va="top")
    fig.legend(handles=handles, loc="upper center", ncol=len(handles), frameon=False,
               bbox_to_anchor=(0.5, 1 - 0.38 / h))


# ---- total coefficients ----------------------------------------------------------------
def coefficient_figure(t: np.ndarray, measured, models: dict, colour: dict[str, str], title: str,
                       measured_label: str = "measured (eq. 3)") -> Figure:
    """Measured against each method's model total coefficients over time, a row per column of
    ``measured`` (a DataFrame: Cy, Cl, Cn or CL, CD, Cm); ``models``: label -> DataFrame."""
    coefs = list(measured.columns)
    fig = new_figure(11.0, 0.6 + 2.27 * len(coefs))
    with _style():
        axes = np.atleast_1d(fig.subplots(len(coefs), 1, sharex=True))
        for ax, c in zip(axes, coefs):
            ax.plot(t, measured[c], color="black", lw=1.4, label=measured_label)
            for lab, m in models.items():
                if c in m:
                    res = measured[c].to_numpy() - m[c].to_numpy()
                    rms = float(np.sqrt(np.mean(res ** 2)))
                    ax.plot(t, m[c], color=colour[lab], lw=1.1, ls="--", label=f"{lab} (rms {rms:.2e})")
            ax.set_ylabel(f"{c} [-]")
            # Outside the axes, right: a legend never hides a peak.
            ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False)
        axes[-1].set_xlabel("time [s]")
        fig.suptitle(title)
    return fig


# ---- coefficients against alpha ------------------------------------------------------------
@dataclass
class AlphaCurve:
    """One coefficient against alpha (rad): the measured values, per method its model line over
    ``grid`` with the other regressors held at ``held`` (their means over the record) and its
    partial residuals (measured less the other regressors' deviations from their means, times
    that method's derivatives: the points its line must pass through); ``slopes``: per line
    the legend's text of its alpha terms."""

    coefficient: str
    alpha: np.ndarray
    measured: np.ndarray
    grid: np.ndarray
    held: dict
    lines: dict
    partial: dict
    slopes: dict
    base_line: np.ndarray | None = None


def alpha_figure(curves: list[AlphaCurve], colour: dict[str, str], base_label: str, title: str) -> Figure:
    """A panel per coefficient against alpha (deg): measured points (grey), each method's
    partial residuals (its colour, small) and model line, the truth/reference dashed."""
    fig = new_figure(13.5, 0.7 + 3.1 * len(curves))
    with _style():
        axes = np.atleast_1d(fig.subplots(len(curves), 1))
        for ax, cv in zip(axes, curves):
            ax.scatter(cv.alpha * PER_DEG, cv.measured, s=5, color="0.72", lw=0, label="measured", zorder=1)
            for lab, line in cv.lines.items():
                ax.scatter(cv.alpha * PER_DEG, cv.partial[lab], s=6, color=colour[lab], alpha=0.5, lw=0, zorder=2)
                ax.plot(cv.grid * PER_DEG, line, color=colour[lab], lw=1.3, zorder=3, label=f"{lab}: {cv.slopes[lab]}")
            if cv.base_line is not None:
                ax.plot(cv.grid * PER_DEG, cv.base_line, color="black", ls="--", lw=1.2, zorder=4,
                        label=f"{base_label}: {cv.slopes.get(base_label, '')}".rstrip(": "))
            ax.scatter([], [], s=6, color="0.35", alpha=0.6, lw=0, label="dots in a method's colour: its partial residuals")
            held = ", ".join(f"{REGRESSOR_DISPLAY.get(x, x)} = {_held_text(x, v)}" for x, v in cv.held.items())
            ax.set_title(f"{cv.coefficient} against α" + (f" (held at the record's means: {held})" if held else ""),
                         loc="left", fontsize=9.5)
            ax.set_xlabel("angle of attack α at the CG [deg]")
            ax.set_ylabel(f"{cv.coefficient} [-]")
            # Outside the axes, right: a legend never hides a point.
            ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False, markerscale=2.5)
        fig.suptitle(title)
    return fig


def _held_text(regressor: str, value: float) -> str:
    return f"{value * PER_DEG:.2f} deg" if regressor == "de" else f"{value:.2e}"


def output_fit_figure(t: np.ndarray, measured: dict, models: dict, colour: dict[str, str], title: str) -> Figure:
    """Per output a row: measured against model (left) and the residual measured - model (right).
    ``measured``: channel -> SI array; ``models``: label -> {channel: SI array}."""
    channels = [c for c in measured if any(c in m for m in models.values())]
    fig = new_figure(11.5, 1.75 * len(channels) + 1.2, layout=None)
    margins(fig, 0.85, 0.2, 0.5, 0.85, 0.2, 0.5)
    with _style():
        axes = fig.subplots(len(channels), 2, sharex=True, squeeze=False, width_ratios=[2.2, 1])
        for (ax, axr), ch in zip(axes, channels):
            name, unit, k = CHANNEL_DISPLAY.get(ch, (ch, "SI", 1.0))
            y = np.asarray(measured[ch]) * k
            ax.plot(t, y, color="black", lw=1.2, label="measured")
            span = float(np.ptp(y)) or 1.0
            for lab, m in models.items():
                if ch not in m:
                    continue
                ym = np.asarray(m[ch]) * k
                ax.plot(t, ym, color=colour[lab], lw=1.0, ls="--", label=lab)
                axr.plot(t, y - ym, color=colour[lab], lw=0.8, label=lab)
            # A diverged model must not squash the measurement into a line.
            ax.set_ylim(y.min() - 0.25 * span, y.max() + 0.25 * span)
            ax.set_ylabel(f"{ch} [{unit}]")
            ax.set_title(name, loc="left", fontsize=9)
            axr.axhline(0.0, color="0.5", lw=0.7)
            axr.set_title("residual", loc="left", fontsize=9)
            axr.set_ylabel(f"[{unit}]")
        axes[-1, 0].set_xlabel("time [s]")
        axes[-1, 1].set_xlabel("time [s]")
        h = fig.get_size_inches()[1]
        fig.suptitle(title, y=1 - 0.1 / h, va="top")
        # Above the panels, below the title: a legend never hides a peak.
        fig.legend(*axes[0, 0].get_legend_handles_labels(), loc="upper center", ncol=len(models) + 1,
                   frameon=False, bbox_to_anchor=(0.5, 1 - 0.36 / h))
    return fig


def tolerance_figure(t: np.ndarray, panels: dict, title: str) -> Figure:
    """Two columns of panels, one per channel: ``panels`` {channel: (record, model, band)} in
    SI (``nz`` in g), ``band`` None or ((start, end) s, tolerance): the record +- the tolerance
    over that window, shaded."""
    rows = max(1, math.ceil(len(panels) / 2))
    fig = new_figure(11.0, 1.6 * rows + 1.0, layout=None)
    margins(fig, 0.8, 0.2, 0.5, 0.7, 0.25, 0.55)
    with _style():
        axes = fig.subplots(rows, 2, sharex=True, squeeze=False).ravel()
        for ax, (ch, (z, y, band)) in zip(axes, panels.items()):
            name, unit, k = CHANNEL_DISPLAY.get(ch, ("load factor n_z", "g", 1.0))
            ax.plot(t, np.asarray(z) * k, color="black", lw=1.1, label="record")
            ax.plot(t, np.asarray(y) * k, color="#d62728", lw=1.0, ls="--", label="model")
            if band is not None:
                (lo, hi), tol = band
                sl = (t >= lo) & (t <= hi)
                zk = np.asarray(z)[sl] * k
                ax.fill_between(t[sl], zk - tol * k, zk + tol * k, color="0.6", alpha=0.35, lw=0, label="tolerance")
            ax.set_title(f"{name} [{unit}]", loc="left", fontsize=9)
        for ax in axes[len(panels):]:
            ax.set_visible(False)
        for ax in axes[max(len(panels) - 2, 0):len(panels)]:
            ax.set_xlabel("time [s]")
        h = fig.get_size_inches()[1]
        fig.suptitle(title, y=1 - 0.08 / h, va="top")
        handles = {}
        for ax in axes[:len(panels)]:
            for hd, lb in zip(*ax.get_legend_handles_labels()):
                handles.setdefault(lb, hd)
        fig.legend(list(handles.values()), list(handles), loc="upper center", ncol=3, frameon=False,
                   bbox_to_anchor=(0.5, 1 - 0.3 / h))
    return fig


# ---- inputs and identifiability ----------------------------------------------------------
def inputs_figure(t: np.ndarray, channels: dict, correlation, condition_number: float, title: str,
                  controls=("da", "dr", "de"), responses=("beta", "p", "r")) -> Figure:
    """Control inputs (deg) and motion (deg, deg/s) over time, and the regressor correlation matrix."""
    fig = new_figure(12.0, 5.6)
    with _style():
        gs = fig.add_gridspec(2, 2, width_ratios=[2.3, 1])
        ax_u = fig.add_subplot(gs[0, 0])
        ax_x = fig.add_subplot(gs[1, 0], sharex=ax_u)
        ax_c = fig.add_subplot(gs[:, 1])
        for ch in controls:
            if ch in channels and np.ptp(channels[ch]) > 1e-6:
                name, unit, k = CHANNEL_DISPLAY[ch]
                ax_u.plot(t, np.asarray(channels[ch]) * k, color=INPUT_COLOURS[ch], lw=1.2, label=name)
        ax_u.set_ylabel("deflection [deg]")
        ax_u.set_title("control inputs", loc="left", fontsize=9.5)
        if ax_u.get_legend_handles_labels()[0]:  # no control moved: no legend
            ax_u.legend(loc="lower right", bbox_to_anchor=(1.0, 1.0), ncol=3, frameon=False)  # above the axes
        for ch in responses:
            if ch in channels:
                name, unit, k = CHANNEL_DISPLAY[ch]
                ax_x.plot(t, np.asarray(channels[ch]) * k, color=INPUT_COLOURS[ch], lw=1.1, label=f"{name} [{unit}]")
        ax_x.set_ylabel("deg, deg/s")
        ax_x.set_xlabel("time [s]")
        ax_x.set_title("response", loc="left", fontsize=9.5)
        ax_x.legend(loc="lower right", bbox_to_anchor=(1.0, 1.0), ncol=3, frameon=False)
        names = list(correlation.columns)
        C = correlation.to_numpy(dtype=float)
        im = ax_c.imshow(C, vmin=-1, vmax=1, cmap="RdBu_r")
        ticks = [REGRESSOR_DISPLAY.get(n, n) for n in names]
        ax_c.set_xticks(range(len(names)), ticks)
        ax_c.set_yticks(range(len(names)), ticks)
        ax_c.grid(False)
        for i in range(len(names)):
            for j in range(len(names)):
                ax_c.text(j, i, f"{C[i, j]:+.2f}", ha="center", va="center", fontsize=8,
                          color="white" if abs(C[i, j]) > 0.6 else "black")
        cond = f"{condition_number:.1f}" if np.isfinite(condition_number) else "∞"
        ax_c.set_title(f"regressor correlation (condition number {cond})", fontsize=9.5)
        fig.colorbar(im, ax=ax_c, shrink=0.7, label="correlation")
        fig.suptitle(title)
    return fig


# ---- recursive estimation ----------------------------------------------------------------
def recursive_figure(t: np.ndarray, series: dict[str, dict], final: dict, base: dict | None, base_label: str,
                     colour: str, title: str) -> Figure:
    """One coefficient's recursive estimates against time, a panel per parameter: the value
    with its ±1 std band, the final value and the truth (or reference)."""
    from matplotlib.lines import Line2D  # deferred: matplotlib (see _style)

    names = list(series)
    fig, axes = panel_grid(len(names), 2.3, 0.9, (0.7, 0.2, 0.55, 1.0, 0.35, 0.65))
    with _style():
        for ax, n in zip(axes, names):
            v, s = np.asarray(series[n]["value"]), np.asarray(series[n]["std"])
            ax.fill_between(t, v - s, v + s, color=colour, alpha=0.2, lw=0)
            ax.plot(t, v, color=colour, lw=1.4)
            ax.axhline(final[n], color=colour, lw=0.8, ls=":")
            marks = [final[n]]
            if base and n in base:
                ax.axhline(base[n], color="black", lw=1.1, ls="--")
                marks.append(base[n])
            ax.set_ylim(*_converged_limits(v, s, marks))
            ax.set_title(n)
            ax.set_xlabel("time of data, s")
        handles = [Line2D([], [], color=colour, lw=1.4, label="recursive estimate ± std"),
                   Line2D([], [], color=colour, lw=0.8, ls=":", label="final (= batch)")]
        if base:
            handles.append(Line2D([], [], color="black", ls="--", lw=1.1, label=base_label))
        title_and_legend(fig, title, handles)
    return fig


def _converged_limits(v: np.ndarray, s: np.ndarray, marks: list) -> tuple[float, float]:
    """y limits showing the second half of the history and the marks (early estimates, from a
    few seconds of data, may be far off and are clipped)."""
    late = slice(len(v) // 2, None)
    lo = min(np.min(v[late] - s[late]), *marks)
    hi = max(np.max(v[late] + s[late]), *marks)
    pad = 0.6 * (hi - lo) if hi > lo else max(abs(hi), 1e-6) * 0.1
    return lo - pad, hi + pad
