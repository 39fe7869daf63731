"""Labels of records and estimates made unique for tables and plots."""

from __future__ import annotations


def unique_labels(names) -> list[str]:
    """The names in order; the second and later copies of a name get ``#2``, ``#3``."""
    out, seen = [], {}
    for n in names:
        seen[n] = seen.get(n, 0) + 1
        out.append(n if seen[n] == 1 else f"{n}#{seen[n]}")
    return out


def method_key(est) -> str:
    """The method of an estimate (``delta-refined``), whatever label it is shown under."""
    return str(est.method)


def method_labels(estimates, labels: list[str] | None = None) -> list[str]:
    """Column label of each estimate: the given label, else its method; repeats get #2, #3."""
    return unique_labels(labels[i] if labels and i < len(labels) and labels[i] else method_key(e)
                         for i, e in enumerate(estimates))
