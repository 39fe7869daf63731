"""Estimators sharing one contract: configure in the constructor, ``fit(records)`` returns an
:class:`~flightid.records.Estimate`.

- ``ls``: equation-error least squares (:mod:`.least_squares`)
- ``oem``: output-error maximum likelihood with Cramer-Rao bounds (:mod:`.output_error`)
- ``delta``: the Delta method, neural network (:mod:`.delta_method`)
"""

from __future__ import annotations

from importlib import import_module

from ..errors import FlightIDError, construct

#: method name -> (module, class)
REGISTRY = {
    "ls": (".least_squares", "LeastSquares"),
    "oem": (".output_error", "OutputError"),
    "delta": (".delta_method", "DeltaMethod"),
}


def estimator_class(method: str):
    if method not in REGISTRY:
        raise FlightIDError(f"unknown method '{method}' (known: {', '.join(REGISTRY)})")
    module, cls = REGISTRY[method]
    try:
        return getattr(import_module(module, __name__), cls)
    except (ImportError, AttributeError) as exc:
        raise FlightIDError(f"method '{method}' is not available in this installation ({exc})") from None


def make_estimator(method: str, **options):
    """An estimator by method name, with its constructor options (None values are dropped);
    an unknown or bad option is a one-line FlightIDError."""
    return construct(estimator_class(method), {k: v for k, v in options.items() if v is not None}, method)
