"""Parameter tables: estimates side by side with truth or reference values, as text, markdown or CSV.

One row per parameter (every parameter of the contract's axes the estimates carry, lateral
and longitudinal, in the contract's order, then any extra names an estimate carries); per method its value, its own accuracy figure (std, whose
meaning depends on the method: :func:`std_kind`), whether it is identifiable, and, when a
truth or reference column is given, the error against it.
"""

from __future__ import annotations

import math

import pandas as pd

from ..estimators.coefficient_fit import parameter_values
from ..records import Estimate
from ..records.labels import method_key, method_labels
from .axes import report_axes
from .formatting import fmt_std, fmt_value, missing

# The offsets C_0 (axes.OFFSETS) are trim-dependent: judged by their absolute error and shown
# apart from the derivatives.

#: What each method's std is, and its short form for column headers and legends.
STD_KINDS = {"oem": ("Cramér-Rao bound", "CR bound"), "fem": ("Cramér-Rao bound of the innovations", "CR bound"), "ls": ("standard error", "std error"),
             "delta-paper": ("trimmed per-point standard deviation (the paper's figure: how much the local slopes vary over "
                             "the flight, not how uncertain the value is)", "trimmed std"),
             "delta-refined": ("spread of the block-bootstrap networks", "bootstrap std"),
             "delta-oe": ("Laplace approximation: the networks' posterior covariance propagated to "
                                            "each derivative, coloured-residual corrected", "Laplace std"),
             "fdee": ("frequency-domain standard error, residual-spectrum corrected", "std error"),
             "fdoe": ("frequency-domain Cramér-Rao bound, residual-spectrum corrected", "CR bound")}
#: The coloured-residual correction each time-domain method applied, as its estimate states it.
CORRECTIONS = {"ls": ", coloured-residual corrected (Morelli & Klein: the residuals' autoregressive autocovariance)",
               "oem": ", coloured-residual corrected (Morelli & Klein: the residuals' auto- and cross-covariances)",
               "fem": ", coloured-residual corrected (the innovations' auto- and cross-covariances)"}
#: The model-structure error each time-domain method added, as its estimate states it.
JACKKNIFE = ", widened to the delete-a-block jackknife where that is wider (model-structure error)"
#: The method disagreement with least squares output error can add (``ls_disagreement``).
LS_DISAGREEMENT = ", widened by its significant disagreement with least squares (model-structure error)"
#: The methods whose estimates can carry the block jackknife.
JACKKNIFE_METHODS = ("ls", "oem", "fem", "fdee", "delta-refined", "delta-oe")

#: |truth| below which a relative error is not meaningful (zero-valued true parameters).
RELATIVE_ERROR_FLOOR = 1e-3


def std_kind(est: Estimate) -> tuple[str, str]:
    """(what the estimate's std is, its short form): by method, ``as given`` for others. A
    correction applied on some of the axes fitted only is said with the axes it holds on."""
    key = method_key(est)
    kind = STD_KINDS.get(key) or STD_KINDS.get(str(est.method)) or ("std as given in the estimate", "std")
    for methods, word, text in ((CORRECTIONS, "colo", CORRECTIONS.get(key)), (JACKKNIFE_METHODS, "jackknife", JACKKNIFE),
                                (("oem", "fem"), "ls disagreement", LS_DISAGREEMENT)):
        axes, on = _corrected(est.diagnostics or {}, word) if key in methods else ([], [])
        if on:
            kind = (kind[0] + text + ("" if len(on) == len(axes) else f", on the {', '.join(on)} axis only"), kind[1])
    resting = _dominant_outputs(est.diagnostics or {})
    if resting:
        kind = (kind[0] + f", resting on output {', '.join(resting)} alone (its warning names the refit without it)",
                kind[1])
    return kind


def _dominant_outputs(diagnostics: dict) -> list[str]:
    """The outputs output error marked as outweighing the others, on any axis fitted
    (:mod:`flightid.estimators.output_information`)."""
    named = [diagnostics[a] for a in diagnostics.get("axes") or () if isinstance(diagnostics.get(a), dict)]
    return list(dict.fromkeys(o for d in named or [diagnostics] for o in d.get("dominant_outputs") or ()))


def _corrected(diagnostics: dict, word: str) -> tuple[list, list]:
    """(the axes fitted, those whose stds carry a correction): ``word`` in what the diagnostics say
    the std is, "colo" the coloured-residual one, "jackknife" the block jackknife, "ls disagreement"
    output error's disagreement with least squares (one unnamed axis where the diagnostics are not by axis)."""
    named = [a for a in diagnostics.get("axes") or () if isinstance(diagnostics.get(a), dict)]
    parts = {a: diagnostics[a] for a in named} or {"": diagnostics}
    on = [a for a, d in parts.items()
          if word in str(d.get("std_source", "")) or word in str((d.get("standard_errors") or {}).get("kind", ""))]
    return list(parts), on


def reference_values(reference) -> dict[str, float]:
    """{name: value} from {name: value} or {name: {"value": ...}} (an estimate's parameters)."""
    if reference is None:
        return {}
    if isinstance(reference, Estimate):
        reference = reference.parameters
    return parameter_values(reference)


def _num_or_none(x):
    if x is None:
        return None
    try:
        x = float(x)
    except (TypeError, ValueError):
        return None
    return x if math.isfinite(x) else None


def table_names(estimates: list[Estimate]) -> list[str]:
    """The rows of the report's axes: every contract parameter of each axis the estimates carry,
    an optional one (Cm_alphadot) where an estimate has it."""
    carried = {n for e in estimates for n in e.parameters}
    return [n for a in report_axes(estimates) for n in a.known if n in a.parameters or n in carried]


def parameter_table(estimates: list[Estimate], truth: dict | None = None, reference: dict | None = None,
                    labels: list[str] | None = None) -> pd.DataFrame:
    """One row per parameter; per method ``LABEL`` (value), ``LABEL std``, ``LABEL identifiable``
    (False where the method flagged it unidentifiable from the data) and, against the truth (else the
    reference), ``LABEL error`` (value - base) and ``LABEL error %`` (relative to |base|)."""
    truth_v = reference_values(truth) if truth is not None else None
    ref_v = reference_values(reference) if reference is not None else None
    names = table_names(estimates)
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
            row[f"{lab} identifiable"] = None if entry is None else bool(entry.get("identifiable", True))
            if entry is not None and entry.get("held"):  # a stall fit's stage-1 value (only then a column)
                row[f"{lab} held"] = entry["held"]
            if truth_v is not None or ref_v is not None:
                err = None if (base is None or value is None) else value - base
                row[f"{lab} error"] = err
                rel = None if err is None or abs(base) < RELATIVE_ERROR_FLOOR else 100.0 * err / abs(base)
                row[f"{lab} error %"] = rel
        rows.append(row)
    return pd.DataFrame(rows).set_index("parameter")


def _flagged(ok) -> bool:
    """True where a method marked the parameter not identifiable (a bool or numpy bool)."""
    return not missing(ok) and not bool(ok)


def _num(x, width=9) -> str:
    return ("-" if missing(x) else fmt_value(x)).rjust(width)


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
            v, s, ok = row.get(m), row.get(f"{m} std"), row.get(f"{m} identifiable")
            cell = _num(v) + (f" ({fmt_std(s)})" if not missing(s) else " (  -   )")
            cell += "*" if _flagged(ok) else "^" if isinstance(row.get(f"{m} held"), str) else " "
            line += cell.rjust(22)
        lines.append(line)
    if any(e.parameters.get(p, {}).get("identifiable", True) is False for e in estimates for p in names):
        lines.append("* not identifiable from these data: the value is not an estimate")
    if any(e.parameters.get(p, {}).get("held") for e in estimates for p in names):
        lines.append("^ held at the coefficient form's value, with its std (stage 1 of the stall fit): "
                     "the flown record does not determine it")
    lines.append("(std) " + "; ".join(f"{m}: {std_kind(e)[0]}" for m, e in zip(methods, estimates)))
    return "\n".join(lines)


def _error_cell(err, rel) -> str:
    if missing(err):
        return "–"
    return fmt_value(err) + ("" if missing(rel) else f" ({rel:+.1f} %)")


def report_rows(estimates: list[Estimate], truth: dict | None = None, reference: dict | None = None,
                labels: list[str] | None = None, names=None,
                std_labels: dict[str, str] | None = None) -> tuple[list[str], list[list[str]], list[str]]:
    """Header, rows and footnotes of the report's parameter table (strings, for markdown/HTML).

    Rows: ``names`` (default every parameter). Per method a value cell ``-0.9746 ± 0.0037``
    (``*`` = not identifiable) under the header ``LABEL value ± KIND`` (``std_labels``: which std
    each method gives) and, with a truth or reference, an error cell ``+0.0034 (0.3 %)``.
    """
    df = parameter_table(estimates, truth, reference, labels)
    methods = method_labels(estimates, labels)
    kinds = std_labels or {}
    compare_to = "truth" if truth is not None else ("reference" if reference is not None else None)
    header = ["parameter"] + [c for c, given in (("truth", truth), ("reference", reference)) if given is not None]
    for m in methods:
        header.append(f"{m} value ± {kinds.get(m, 'std')}")
        if compare_to:
            header.append(f"{m} error")
    rows, starred, held = [], False, False
    for p, row in df.loc[[n for n in (names or df.index) if n in df.index]].iterrows():
        cells = [p] + [fmt_value(row.get(c)) for c in ("truth", "reference") if c in header]
        for m in methods:
            v, s, ok = row.get(m), row.get(f"{m} std"), row.get(f"{m} identifiable")
            cell = "not estimated" if missing(v) else fmt_value(v) + ("" if missing(s) else f" ± {fmt_std(s)}")
            if not missing(v) and _flagged(ok):
                cell += " *"
                starred = True
            elif isinstance(row.get(f"{m} held"), str):
                cell += " ^"
                held = True
            cells.append(cell)
            if compare_to:
                cells.append(_error_cell(row.get(f"{m} error"), row.get(f"{m} error %")))
        rows.append(cells)
    notes = []
    if starred:
        notes.append("* not identifiable from these data: the value is not an estimate (see the warnings).")
    if held:
        notes.append("^ held at the coefficient form's value, with its std (stage 1 of the stall fit): the flown "
                     "record does not determine it.")
    if compare_to:
        notes.append(f"error = value − {compare_to}; the percentage is relative to |{compare_to}| "
                     f"(not given where |{compare_to}| < {RELATIVE_ERROR_FLOOR:g}).")
    return header, rows, notes
