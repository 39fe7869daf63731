"""What the local-derivative studies share (tools/stall_study.py, tools/local_derivatives.py):
the refined Delta method fitted for its per-sample readout along a variable, and the figure of
curves with bands, one panel a record."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from flightid.estimators.delta_refined import RefinedDelta

#: The refined Delta's weight decay here: its default (0.3) keeps the networks linear on these
#: records (the lift curve's bend is a small share of the coefficient's variance).
DELTA_DECAY = 0.01
#: Hidden neurons of the networks here.
DELTA_NEURONS = 8


def refined_local(record, axis: str, by: str, ensemble: int = 8, decay: float = DELTA_DECAY) -> RefinedDelta:
    """The refined Delta method on ``record`` with this module's neurons and (unless given)
    decay, its per-sample derivatives binned by ``by`` (``diagnostics["local"]``); ``ensemble``
    as the estimator's (the first network, which gives the per-sample readout, does not depend on it)."""
    return RefinedDelta(axis=axis, local_by=by, decay=decay, neurons=DELTA_NEURONS, ensemble=ensemble).fit(record)


def band_figure(panels: list[dict], path: Path, columns: int | None = None) -> None:
    """A PNG of panels {"title", "xlabel", "ylabel", "series"}, each series {"x", "y", "fmt",
    "color", "label"} with optional "std" (a band of +/- std, labelled "band_label") and "ms";
    ``columns`` panels a row (default: all in one)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg  # deferred: only the figure needs it
    from matplotlib.figure import Figure

    columns = columns or len(panels)
    rows = math.ceil(len(panels) / columns)
    fig = Figure(figsize=(5.0 * columns, 3.8 * rows))
    FigureCanvasAgg(fig)
    for k, panel in enumerate(panels):
        ax = fig.add_subplot(rows, columns, k + 1)
        for s in panel["series"]:
            x, y = np.asarray(s["x"], dtype=float), np.asarray(s["y"], dtype=float)
            if s.get("std") is not None:
                sd = np.asarray(s["std"], dtype=float)
                ax.fill_between(x, y - sd, y + sd, color=s["color"], alpha=0.25, label=s["band_label"])
            ax.plot(x, y, s["fmt"], color=s["color"], label=s["label"], **({"ms": s["ms"]} if "ms" in s else {}))
        ax.set_xlabel(panel["xlabel"])
        ax.set_ylabel(panel["ylabel"])
        ax.set_title(panel["title"])
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
