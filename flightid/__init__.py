"""flightid: flight-test data reduction to aerodynamic stability and control derivatives.

The pipeline, one module each: ``records`` (the data contract) -> ``simulation`` /
``importers`` (where records come from) -> ``sensors`` -> ``reconstruction``
(data-compatibility check) -> ``coefficients`` -> ``models`` (the aircraft models) -> ``estimators``
(ls, oem, fem, delta-paper, delta-refined, delta-oe, fdee, fdoe)
-> ``validation`` (the models flown on records they were not fitted to) -> ``report``
(``flightid.report.repeatability``: one method's estimates on different flights against their
stds) -> ``exporting`` (:func:`export`: estimates written back as a JSBSim aircraft) -> ``runs``
-> ``campaign`` -> ``cli``. No module imports one further along (the layer table:
docs/CONVENTIONS.md, tests/test_layers.py).

The estimator classes (:class:`LeastSquares`, :class:`OutputError`, :class:`FilterError`,
:class:`PaperDelta`, :class:`RefinedDelta`, :class:`OutputErrorDelta`, :class:`FrequencyEquationError`,
:class:`FrequencyOutputError`, :class:`FlightPathReconstruction`) are imported on first use: their
modules compile numba kernels, which ``import flightid`` alone should not pay for.
"""

from importlib import import_module

from .aircraft import ATTAS, AircraftConstants, get_aircraft
from .errors import FlightIDError
from .records import LATERAL_PARAMETERS, Estimate, FlightRecord
from .version import __version__

#: class name -> module, for the lazy imports below
_LAZY = {"LeastSquares": ".estimators", "OutputError": ".estimators", "FilterError": ".estimators",
         "PaperDelta": ".estimators", "RefinedDelta": ".estimators", "OutputErrorDelta": ".estimators",
         "FrequencyEquationError": ".estimators", "FrequencyOutputError": ".estimators",
         "FlightPathReconstruction": ".reconstruction", "validate": ".validation",
         "repeatability": ".report.repeatability", "proof_of_match": ".report.proof",
         "structure": ".estimators.structure", "StepwiseRegression": ".estimators.stepwise",
         "OrthogonalFunctions": ".estimators.orthogonal", "export": ".exporting"}
__all__ = ["ATTAS", "AircraftConstants", "Estimate", "FilterError", "FlightIDError",
           "FlightPathReconstruction", "FlightRecord", "FrequencyEquationError", "FrequencyOutputError",
           "LATERAL_PARAMETERS", "LeastSquares", "OrthogonalFunctions", "OutputError", "OutputErrorDelta", "PaperDelta", "RefinedDelta",
           "StepwiseRegression", "export", "get_aircraft", "proof_of_match", "repeatability", "structure", "validate",
           "__version__"]


def __getattr__(name: str):
    if name in _LAZY:
        return getattr(import_module(_LAZY[name], __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
