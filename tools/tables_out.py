"""Where the tools/ studies write their tables: ``write_tables(folder, name=frame, ...)`` puts
each pandas frame into FOLDER/NAME.csv (the folder made where missing); no folder, nothing."""

from __future__ import annotations

from pathlib import Path


def write_tables(folder, **frames) -> None:
    if not folder:
        return
    out = Path(folder)
    out.mkdir(parents=True, exist_ok=True)
    for name, frame in frames.items():
        frame.to_csv(out / f"{name}.csv", index=False)
