"""The estimator contract every method and the reconstruction share.

As in scikit-learn: the constructor stores its arguments as given, one attribute per
argument, and checks nothing; ``fit(records)`` checks options and data and returns an
:class:`~flightid.records.Estimate`. ``get_params`` and ``repr`` come from the constructor's
signature, so a configured estimator can be printed, copied and written to a run file.
"""

from __future__ import annotations

import functools
import inspect
import math
import numbers
import threading
import time
import warnings as _warnings

from .errors import FlightIDError, FlightIDWarning
from .records import Estimate, FlightRecord
from .records.plausibility import implausible


class Estimator:
    """Base of every estimator and of the flight-path reconstruction.

    A fit's warnings are its result's ``warnings`` and, raised by ``fit`` as
    :class:`~flightid.errors.FlightIDWarning`, what a script's user hears through the
    ``warnings`` module, as from any scientific library; a fit inside another estimator's fit
    (start values) raises none: the outer result says what of it matters."""

    #: the method name used in configs, the CLI and estimate files
    method: str = ""

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        if "fit" in cls.__dict__:  # a class with a fit of its own (the reconstruction)
            cls.fit = _warning_fit(cls.__dict__["fit"])

    @classmethod
    def _param_names(cls) -> list[str]:
        sig = inspect.signature(cls.__init__)
        kinds = (inspect.Parameter.POSITIONAL_OR_KEYWORD, inspect.Parameter.KEYWORD_ONLY)
        return [n for n, p in sig.parameters.items() if n != "self" and p.kind in kinds]

    def _checked_options(self) -> None:
        """Check the options as given; a bad one is a one-line FlightIDError. ``fit`` calls it
        before any work, :func:`~flightid.estimators.make_estimator` right after construction."""

    def get_params(self) -> dict:
        """The constructor options, as given."""
        return {n: getattr(self, n) for n in self._param_names()}

    def __repr__(self) -> str:
        args = ", ".join(f"{k}={v!r}" for k, v in self.get_params().items())
        return f"{type(self).__name__}({args})"

    def fit(self, records: FlightRecord | list[FlightRecord]) -> Estimate:
        """The options checked, then the fit of ``records`` (one record or a list): the result."""
        started = time.perf_counter()
        self._checked_options()
        return self._fit(records, started)

    def _fit(self, records, started: float) -> Estimate:
        """The work of :meth:`fit` (``started``: the ``time.perf_counter()`` its time counts from)."""
        raise NotImplementedError

    def _result(self, records: list[FlightRecord], parameters: dict, started: float, *,
                fit: dict | None = None, warnings: list | None = None, diagnostics: dict | None = None,
                result_type=Estimate, **extra) -> Estimate:
        """The fit's result: names and paths of ``records``, the wall time since ``started``
        (a ``time.perf_counter()`` value) and the options as given; a derivative outside its
        plausible range adds a warning (:func:`~flightid.records.plausibility.implausible`)."""
        names = [r.name for r in records]
        paths = [None if r.path is None else str(r.path) for r in records]
        one = len(records) == 1
        return result_type(self.method, parameters, names[0] if one else names, dict(diagnostics or {}),
                           warnings=list(warnings or []) + implausible(parameters),
                           timing_s=float(time.perf_counter() - started), fit=dict(fit or {}),
                           record_path=paths[0] if one else paths,
                           options=_plain(self.get_params()), **extra)


_FITTING = threading.local()  # how many fits are running in this thread (a fit inside a fit: start values)


def _warning_fit(fit):
    """``fit`` that raises its result's warnings as FlightIDWarning, unless it runs inside another fit."""
    @functools.wraps(fit)
    def warning_fit(self, *args, **kwargs):
        depth = getattr(_FITTING, "depth", 0)
        _FITTING.depth = depth + 1
        try:
            result = fit(self, *args, **kwargs)
        finally:
            _FITTING.depth = depth
        if depth == 0:
            for w in getattr(result, "warnings", None) or ():
                _warnings.warn(str(w), FlightIDWarning, stacklevel=2)
        return result
    return warning_fit


Estimator.fit = _warning_fit(Estimator.fit)


def axis_diagnostics(diagnostics: dict, axis: str) -> dict:
    """The diagnostics of one axis of an estimate (see
    :func:`~flightid.estimators.axis_fit.combine_axes`): the section of
    that name when both axes were fitted, else the whole (a lateral estimate of before the
    axes has no ``axes``)."""
    section = diagnostics.get(axis)
    if isinstance(section, dict) and axis in (diagnostics.get("axes") or ()):
        return section
    return diagnostics


def stall_hysteresis(est: Estimate) -> str:
    """Where the estimate's tau2 acted (:data:`flightid.models.kirchhoff.HYSTERESIS`), as its
    diagnostics say (an estimate is flown and exported with the hysteresis it was fitted with): the coefficient form's ``stall_fit``, the flown model's per-record model
    description; "both" where they do not say."""
    d = axis_diagnostics(est.diagnostics or {}, "longitudinal")
    said = [(d.get("stall_fit") or {}).get("hysteresis")]
    said += [r.get("hysteresis") for r in ((d.get("model") or {}).get("records") or {}).values() if isinstance(r, dict)]
    return "falling" if "falling" in said else "both"


def _plain(options: dict) -> dict:
    """Options as JSON-ready values (tuples as lists, other objects by their repr)."""
    def plain(v):
        if v is None or isinstance(v, (bool, int, float, str)):
            return v
        if isinstance(v, (list, tuple)):
            return [plain(x) for x in v]
        if isinstance(v, dict):
            return {str(k): plain(x) for k, x in v.items()}
        return repr(v)
    return {k: plain(v) for k, v in options.items()}


def check_choice(name: str, value, choices) -> None:
    """One-line FlightIDError unless ``value`` is one of ``choices``."""
    if not isinstance(value, str) or value not in choices:
        raise FlightIDError(f"{name} must be one of {', '.join(choices)}; got {value!r}")


def check_integer(name: str, value, minimum: int) -> None:
    """One-line FlightIDError unless ``value`` is an integer >= ``minimum``."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < minimum:
        raise FlightIDError(f"{name} must be an integer >= {minimum}; got {value!r}")


def check_number(name: str, value, low: float, high: float = math.inf, *, low_open=False, high_open=False) -> None:
    """One-line FlightIDError unless ``value`` is a finite number in [low, high] (open ends as asked)."""
    ok = not isinstance(value, bool) and isinstance(value, numbers.Real) and math.isfinite(value)
    if ok:
        ok = (value > low if low_open else value >= low) and (value < high if high_open else value <= high)
    if not ok:
        lo, hi = ("(" if low_open else "[") + f"{low:g}", f"{high:g}" + (")" if high_open else "]")
        raise FlightIDError(f"{name} must be a number in {lo}, {hi}; got {value!r}")
