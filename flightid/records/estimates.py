"""Estimates as inputs: an EST.json file or an Estimate object, every parameter entry checked
against the contract's names before it is used (a hand-written estimate's mistake is one line
naming it), and the labels they are shown under."""

from __future__ import annotations

import difflib
import math
import os
from pathlib import Path

from ..errors import FlightIDError
from .channels import (KNOWN_PARAMETERS, LATERAL_PARAMETERS, LONGITUDINAL_PARAMETERS, STABILISER_DERIVATIVES,
                       STALL_PARAMETERS, TERM_PARAMETER)
from .io import read_json
from .labels import method_labels
from .types import Estimate


_KNOWN = (f"lateral {LATERAL_PARAMETERS[0]} ... {LATERAL_PARAMETERS[-1]}, "
          f"longitudinal {LONGITUDINAL_PARAMETERS[0]} ... {KNOWN_PARAMETERS[-1]}")


def is_number(x) -> bool:
    """A real number: int or float, not a bool."""
    return isinstance(x, (int, float)) and not isinstance(x, bool)


def _unknown_name(source: str, name: str) -> FlightIDError:
    close = difflib.get_close_matches(str(name), KNOWN_PARAMETERS, n=1)
    hint = f"; did you mean '{close[0]}'?" if close else ""
    return FlightIDError(f"{source}: unknown parameter '{name}' (known: the contract's {_KNOWN}, and model "
                         f"terms such as Cn_beta**3, the stall model's "
                         f"{', '.join(STALL_PARAMETERS + STABILISER_DERIVATIVES)}){hint}")


def check_parameters(parameters: dict, source: str) -> None:
    """Refuse, in one line naming the entry, a parameter the contract does not know or a value,
    std or identifiable flag of the wrong type (hand-written estimates). ``parameters``: an
    estimate's, as objects {"value", "std", "identifiable"} or bare numbers."""
    for name, entry in parameters.items():
        if name not in KNOWN_PARAMETERS and name not in STALL_PARAMETERS + STABILISER_DERIVATIVES \
                and not TERM_PARAMETER.match(name):
            raise _unknown_name(source, name)
        if not isinstance(entry, dict):
            entry = {"value": entry}
        v, s = entry.get("value"), entry.get("std")
        if v is not None and not (is_number(v) and math.isfinite(v)):
            raise FlightIDError(f"{source}: parameter '{name}': value {v!r} is not a number")
        if s is not None and not (is_number(s) and (s >= 0 or math.isnan(s))):
            raise FlightIDError(f"{source}: parameter '{name}': std {s!r} is not a non-negative number or null")
        if not isinstance(entry.get("identifiable", True), bool):
            raise FlightIDError(f"{source}: parameter '{name}': identifiable {entry['identifiable']!r} "
                                "is not true or false")


def check_estimate(est: Estimate, source: str) -> Estimate:
    """``est``, once :func:`check_parameters` found nothing wrong with its parameters."""
    check_parameters(est.parameters, source)
    return est


def read_input(path, what: str):
    """(path, its JSON object) of an input file, a one-line error naming ``what`` where it is missing."""
    path = Path(path)
    if not path.exists():
        raise FlightIDError(f"{what} file not found: {path}")
    return path, read_json(path, what)


def estimate_from(data, source: str) -> Estimate:
    """An estimate from its JSON object, every parameter entry checked before it is used."""
    if isinstance(data, dict) and isinstance(data.get("parameters"), dict):
        check_parameters(data["parameters"], source)
    return Estimate.from_dict(data, source)


def read_estimate(path) -> Estimate:
    """An EST.json file, every parameter entry checked."""
    path, data = read_input(path, "estimate")
    return estimate_from(data, str(path))


def load_estimates(results, labels: list[str] | None = None) -> tuple[list[str], list[Estimate], list[Path | None]]:
    """Labels, estimates and each estimate file's folder (None for objects) from ``{label: result}``,
    a list of results or one result; a result is an Estimate or an EST.json path."""
    if isinstance(results, (Estimate, str, os.PathLike)):
        results = [results]
    if isinstance(results, dict):
        labels, results = list(results), list(results.values())
    ests, bases = [], []
    for r in results:
        if isinstance(r, Estimate):
            ests.append(check_estimate(r, f"estimate {r.method}"))
            bases.append(None)
        else:
            ests.append(read_estimate(r))
            bases.append(Path(r).resolve().parent)
    if not ests:
        raise FlightIDError("no estimates to compare")
    return method_labels(ests, labels), ests, bases
