"""Parameter tables: estimates side by side with truth or reference values, as text or CSV."""

from __future__ import annotations

import math

import pandas as pd

from ..records import PARAMETERS, Estimate


def _label(est: Estimate, i: int, labels) -> str:
    if labels and i < len(labels):
        return labels[i]
    mode = (est.diagnostics or {}).get("mode")
    return f"{est.method}-{mode}" if mode else est.method


def parameter_table(estimates: list[Estimate], truth: dict | None = None, reference: dict | None = None,
                    labels: list[str] | None = None) -> pd.DataFrame:
    """One row per parameter; per method its value, std and (with truth) error; '*' marks
    parameters the method flagged unidentifiable."""
    names = [p for p in PARAMETERS if any(p in e.parameters for e in estimates)]
    names += sorted({p for e in estimates for p in e.parameters} - set(names))
    rows = []
    for p in names:
        row = {"parameter": p}
        if truth is not None:
            row["truth"] = truth.get(p)
        if reference is not None:
            ref = reference.get(p)
            row["reference"] = ref["value"] if isinstance(ref, dict) else ref
        for i, e in enumerate(estimates):
            lab = _label(e, i, labels)
            entry = e.parameters.get(p)
            row[lab] = None if entry is None else entry.get("value")
            row[f"{lab} std"] = None if entry is None else entry.get("std")
            row[f"{lab} ok"] = None if entry is None else entry.get("identifiable", True)
            base = row.get("truth", row.get("reference"))
            if base is not None and entry is not None:
                row[f"{lab} error"] = entry.get("value") - base
        rows.append(row)
    return pd.DataFrame(rows).set_index("parameter")


def _num(x, width=9, prec=4) -> str:
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "-".rjust(width)
    return f"{x:+.{prec}f}".rjust(width)


def format_table(estimates: list[Estimate], truth: dict | None = None, reference: dict | None = None,
                 labels: list[str] | None = None) -> str:
    """A fixed-width text table: parameter, truth/reference, then value (std) per method."""
    df = parameter_table(estimates, truth, reference, labels)
    methods = [_label(e, i, labels) for i, e in enumerate(estimates)]
    head = f"{'parameter':10s}"
    if truth is not None:
        head += f"{'truth':>10s}"
    if reference is not None:
        head += f"{'reference':>10s}"
    for m in methods:
        head += f"{m:>22s}"
    lines = [head, "-" * len(head)]
    for p, row in df.iterrows():
        line = f"{p:10s}"
        if truth is not None:
            line += " " + _num(row.get("truth"))
        if reference is not None:
            line += " " + _num(row.get("reference"))
        for m in methods:
            v, s, ok = row.get(m), row.get(f"{m} std"), row.get(f"{m} ok")
            cell = _num(v) + (f" ({s:.4f})" if s is not None and not pd.isna(s) else " (  -   )")
            cell += "*" if ok is False else " "
            line += cell.rjust(22)
        lines.append(line)
    if any(e.parameters.get(p, {}).get("identifiable", True) is False for e in estimates for p in df.index):
        lines.append("* not identifiable from these data: the value is not an estimate")
    return "\n".join(lines)
