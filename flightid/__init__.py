"""flightid: flight-test data reduction to aerodynamic stability and control derivatives.

The pipeline, one module each: ``records`` (the data contract) -> ``simulation`` /
``importers`` (where records come from) -> ``sensors`` -> ``reconstruction``
(data-compatibility check) -> ``coefficients`` -> ``estimators`` (ls, oem, delta) -> ``report``.
"""

from .aircraft import ATTAS, AircraftConstants, get_aircraft
from .errors import FlightIDError
from .records import PARAMETERS, Estimate, FlightRecord

__version__ = "0.1.0"
__all__ = ["ATTAS", "AircraftConstants", "Estimate", "FlightIDError", "FlightRecord", "PARAMETERS",
           "get_aircraft", "__version__"]
