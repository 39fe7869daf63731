"""The estimator contract every method and the reconstruction share.

As in scikit-learn: the constructor stores its arguments as given, one attribute per
argument, and checks nothing; ``fit(records)`` validates options and data and returns an
:class:`~flightid.records.Estimate`. ``get_params`` and ``repr`` come from the constructor's
signature, so a configured estimator can be printed, copied and written to a run file.
"""

from __future__ import annotations

import inspect
import time

from ..records import Estimate, FlightRecord


class Estimator:
    """Base of ls, oem, delta and the flight-path reconstruction."""

    #: the method name used in configs, the CLI and estimate files
    method: str = ""

    @classmethod
    def _param_names(cls) -> list[str]:
        sig = inspect.signature(cls.__init__)
        kinds = (inspect.Parameter.POSITIONAL_OR_KEYWORD, inspect.Parameter.KEYWORD_ONLY)
        return [n for n, p in sig.parameters.items() if n != "self" and p.kind in kinds]

    def get_params(self) -> dict:
        """The constructor options, as given."""
        return {n: getattr(self, n) for n in self._param_names()}

    def __repr__(self) -> str:
        args = ", ".join(f"{k}={v!r}" for k, v in self.get_params().items())
        return f"{type(self).__name__}({args})"

    def fit(self, records: FlightRecord | list[FlightRecord]) -> Estimate:
        raise NotImplementedError

    def _result(self, records: list[FlightRecord], parameters: dict, started: float, *,
                fit: dict | None = None, warnings: list | None = None, diagnostics: dict | None = None,
                result_type=Estimate, **extra) -> Estimate:
        """The fit's result: names and paths of ``records``, the wall time since ``started``
        (a ``time.perf_counter()`` value) and the options as given."""
        names = [r.name for r in records]
        paths = [None if r.path is None else str(r.path) for r in records]
        one = len(records) == 1
        return result_type(self.method, parameters, names[0] if one else names, dict(diagnostics or {}),
                           warnings=list(warnings or []), timing_s=float(time.perf_counter() - started),
                           fit=dict(fit or {}), record_path=paths[0] if one else paths,
                           options=_plain(self.get_params()), **extra)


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
