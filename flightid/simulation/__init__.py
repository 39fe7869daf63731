"""Flight simulators that write records in the data contract: the 3-DOF lateral reference
model (``lateral``) and the JSBSim 6-DOF ATTAS (``jsbsim``), with the paper's pseudo-noise on
request. The instruments' errors are the layer above: :func:`flightid.sensors.apply_sensors` on
the simulated record."""

from __future__ import annotations

import inspect

from ..errors import FlightIDError
from ..manoeuvres import Manoeuvre

MODELS = ("jsbsim", "lateral")


def simulate(manoeuvre: Manoeuvre, model: str = "jsbsim", **options):
    """Fly ``manoeuvre`` in the named model; options as the model's simulate function takes them
    (in both, ``speed_kts`` is the trim's equivalent airspeed, EAS, in knots): the true record, with
    the measurement noise ``noise_pct`` asks for. Sensor errors (biases, delays, sensors away from
    the CG): ``flightid.sensors.apply_sensors(record, preset_or_spec, seed=...)`` on the result, as
    ``flightid simulate --sensors`` does."""
    if model == "lateral":
        from .lateral import simulate_lateral as fly  # deferred: a model loads when flown (numba, JSBSim)
    elif model == "jsbsim":
        from .jsbsim import simulate_jsbsim as fly  # deferred: a model loads when flown (numba, JSBSim)
    else:
        raise FlightIDError(f"unknown model '{model}' (known: {', '.join(MODELS)})")
    known = list(inspect.signature(fly).parameters)[1:]
    unknown = [k for k in options if k not in known]
    if unknown:
        hint = (": sensor errors are flightid.sensors.apply_sensors(record, preset_or_spec, seed=...) on the "
                "simulated record" if unknown[0].startswith("sensor") else f" (known: {', '.join(known)})")
        raise FlightIDError(f"simulate ({model}): unknown option '{unknown[0]}'{hint}")
    return fly(manoeuvre, **options)
