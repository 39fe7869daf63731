"""End-to-end data-reduction runs: the embedded demo and runs described in a TOML file."""

from __future__ import annotations

from pathlib import Path

from .estimators import make_estimator
from .manoeuvres import preset
from .report.tables import format_table
from .simulation import simulate


def run_demo(output: str | Path = "flightid-demo", force: bool = False) -> None:
    """Simulate case 5, estimate by least squares, print truth against the estimate."""
    out = Path(output)
    record = simulate(preset("case5"), "lateral", noise_pct=1.0, seed=1)
    record.write(out / "case5", force=force)
    estimate = make_estimator("ls").fit(record)
    estimate.record = str(out / "case5.csv")
    estimate.write(out / "ls.json", force=force)
    print(format_table([estimate], truth=record.meta["truth"]))
    print(f"wrote {out}/case5.csv and {out}/ls.json")
