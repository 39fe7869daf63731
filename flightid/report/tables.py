"""Parameter tables: estimates side by side with truth or reference values, as text, markdown or CSV.

One row per parameter (every parameter of the contract, in the contract's order, then any
extra names an estimate carries); per method its value, its own accuracy figure (std), whether
it is identifiable, and, when a truth or reference column is given, the error against it.
"""

from __future__ import annotations

import math

import pandas as pd

from ..records import PARAMETERS, Estimate

#: |truth| below which a relative error is not meaningful (zero-valued true parameters).
RELATIVE_ERROR_FLOOR = 1e-3


def _base_label(est: Estimate) -> str:
    mode = (est.diagnostics or {}).get("mode")
    return f"{est.method}-{mode}" if mode and not str(est.method).endswith(str(mode)) else str(est.method)


def method_labels(estimates: list[Estimate], labels: list[str] | None = None) -> list[str]:
    """Column label of each estimate: the given label, else method[-mode]; repeats get #2, #3."""
    out, seen = [], {}
    for i, e in enumerate(estimates):
        lab = labels[i] if labels and i < len(labels) and labels[i] else _base_label(e)
        seen[lab] = seen.get(lab, 0) + 1
        out.append(lab if seen[lab] == 1 else f"{lab}#{seen[lab]}")
    return out


def reference_values(reference) -> dict[str, float]:
    """{name: value} from {name: value} or {name: {"value": ...}} (an estimate's parameters)."""
    if reference is None:
        return {}
    if isinstance(reference, Estimate):
        reference = reference.parameters
    out = {}
    for k, v in reference.items():
        v = v.get("value") if isinstance(v, dict) else v
        if v is not None:
            out[k] = float(v)
    return out


def _num_or_none(x):
    if x is None:
        return None
    try:
        x = float(x)
    except (TypeError, ValueError):
        return None
    return x if math.isfinite(x) else None


def parameter_table(estimates: list[Estimate], truth: dict | None = None, reference: dict | None = None,
                    labels: list[str] | None = None) -> pd.DataFrame:
    """One row per parameter; per method ``LABEL`` (value), ``LABEL std``, ``LABEL ok``
    (False where the method flagged it unidentifiable) and, against the truth (else the
    reference), ``LABEL error`` (value - base) and ``LABEL error %`` (relative to |base|)."""
    truth_v = reference_values(truth) if truth is not None else None
    ref_v = reference_values(reference) if reference is not None else None
    names = list(PARAMETERS)
    names += sorted({p for e in estimates for p in e.parameters} - set(names))
    labs = method_labels(estimates, labels)
    rows = []
    for p in names:
        row = {"parameter": p}
        if truth_v is not None:
            row["truth"] = truth_v.get(p)
        if ref_v is not None:
            row["reference"] = ref_v.get(p)
        base = row.get("truth") if truth_v is not None else row.get("reference")
        for lab, e in zip(labs, estimates):
            entry = e.parameters.get(p)
            value = None if entry is None else _num_or_none(entry.get("value"))
            row[lab] = value
            row[f"{lab} std"] = None if entry is None else _num_or_none(entry.get("std"))
            row[f"{lab} ok"] = None if entry is None else bool(entry.get("identifiable", True))
            if truth_v is not None or ref_v is not None:
                err = None if (base is None or value is None) else value - base
                row[f"{lab} error"] = err
                rel = None if err is None or abs(base) < RELATIVE_ERROR_FLOOR else 100.0 * err / abs(base)
                row[f"{lab} error %"] = rel
        rows.append(row)
    return pd.DataFrame(rows).set_index("parameter")


def _flagged(ok) -> bool:
    """True where a method marked the parameter not identifiable (ok is a bool or numpy bool)."""
    return ok is not None and not (isinstance(ok, float) and math.isnan(ok)) and not bool(ok)


def _missing(x) -> bool:
    return x is None or (isinstance(x, float) and math.isnan(x))


def _num(x, width=9, prec=4) -> str:
    if _missing(x):
        return "-".rjust(width)
    return f"{x:+.{prec}f}".rjust(width)


def format_table(estimates: list[Estimate], truth: dict | None = None, reference: dict | None = None,
                 labels: list[str] | None = None) -> str:
    """A fixed-width text table: parameter, truth/reference, then value (std) per method."""
    df = parameter_table(estimates, truth, reference, labels)
    methods = method_labels(estimates, labels)
    names = list(df.index)
    head = f"{'parameter':10s}"
    if truth is not None:
        head += f"{'truth':>10s}"
    if reference is not None:
        head += f"{'reference':>10s}"
    for m in methods:
        head += f"{m:>22s}"
    lines = [head, "-" * len(head)]
    for p in names:
        row = df.loc[p]
        line = f"{p:10s}"
        if truth is not None:
            line += " " + _num(row.get("truth"))
        if reference is not None:
            line += " " + _num(row.get("reference"))
        for m in methods:
            v, s, ok = row.get(m), row.get(f"{m} std"), row.get(f"{m} ok")
            cell = _num(v) + (f" ({s:.4f})" if not _missing(s) else " (  -   )")
            cell += "*" if _flagged(ok) else " "
            line += cell.rjust(22)
        lines.append(line)
    if any(e.parameters.get(p, {}).get("identifiable", True) is False for e in estimates for p in names):
        lines.append("* not identifiable from these data: the value is not an estimate")
    return "\n".join(lines)


def _fmt(x, prec=4, signed=True) -> str:
    """4 decimals like the paper's tables; small non-zero numbers in scientific notation so
    that a C_0 of 3e-5 does not read as zero."""
    if _missing(x):
        return "–"
    if x != 0 and abs(x) < 10 ** -(prec - 1):
        return f"{x:+.2e}" if signed else f"{x:.2e}"
    return f"{x:+.{prec}f}" if signed else f"{x:.{prec}f}"


def report_rows(estimates: list[Estimate], truth: dict | None = None, reference: dict | None = None,
                labels: list[str] | None = None) -> tuple[list[str], list[list[str]], list[str]]:
    """Header, rows and footnotes of the report's parameter table (strings, for markdown/HTML).

    Per method a value cell ``-0.9746 ± 0.0037`` (``*`` = not identifiable) and, with a truth
    or reference, an error cell ``+0.0034 (0.3 %)``.
    """
    df = parameter_table(estimates, truth, reference, labels)
    methods = method_labels(estimates, labels)
    compare_to = "truth" if truth is not None else ("reference" if reference is not None else None)
    header = ["parameter"]
    if truth is not None:
        header.append("truth")
    if reference is not None:
        header.append("reference")
    for m in methods:
        header.append(f"{m} value ± std")
        if compare_to:
            header.append(f"{m} error")
    rows, starred = [], False
    for p, row in df.iterrows():
        cells = [p]
        if truth is not None:
            cells.append(_fmt(row.get("truth")))
        if reference is not None:
            cells.append(_fmt(row.get("reference")))
        for m in methods:
            v, s, ok = row.get(m), row.get(f"{m} std"), row.get(f"{m} ok")
            if _missing(v):
                cell = "not estimated"
            else:
                cell = _fmt(v) + ("" if _missing(s) else f" ± {_fmt(s, signed=False)}")
                if _flagged(ok):
                    cell += " *"
                    starred = True
            cells.append(cell)
            if compare_to:
                err, rel = row.get(f"{m} error"), row.get(f"{m} error %")
                if _missing(err):
                    cells.append("–")
                else:
                    cells.append(_fmt(err) + ("" if _missing(rel) else f" ({rel:+.1f} %)"))
        rows.append(cells)
    notes = []
    if starred:
        notes.append("* not identifiable from these data: the value is not an estimate (see the warnings).")
    if compare_to:
        notes.append(f"error = value − {compare_to}; the percentage is relative to |{compare_to}| "
                     f"(not given where |{compare_to}| < {RELATIVE_ERROR_FLOOR:g}).")
    notes.append("std is each method's own accuracy figure: Cramér-Rao bound (oem), standard error (ls), "
                 "trimmed sample standard deviation (delta).")
    return header, rows, notes
