"""Flight simulators that write records in the data contract: the 3-DOF lateral reference
model (``lateral``) and the JSBSim 6-DOF ATTAS (``jsbsim``); sensor errors on request."""

from __future__ import annotations

from ..errors import FlightIDError
from ..manoeuvres import Manoeuvre

MODELS = ("jsbsim", "lateral")


def simulate(manoeuvre: Manoeuvre, model: str = "jsbsim", sensors: str | dict | None = None, **options):
    """Fly ``manoeuvre`` in the named model; options as the model's simulate function takes them
    (in both, ``speed_kts`` is the trim's equivalent airspeed, EAS, in knots). ``sensors``: the
    sensor errors the record is measured with, as ``flightid simulate --sensors`` takes them (a
    preset of :data:`flightid.sensors.PRESETS`, a JSON file or a dict), drawn with ``seed``;
    None: the true record (with the measurement noise ``noise_pct`` asks for)."""
    if model == "lateral":
        from .lateral import simulate_lateral  # deferred: a model loads when flown (numba, JSBSim)

        record = simulate_lateral(manoeuvre, **options)
    elif model == "jsbsim":
        from .jsbsim import simulate_jsbsim  # deferred: a model loads when flown (numba, JSBSim)

        record = simulate_jsbsim(manoeuvre, **options)
    else:
        raise FlightIDError(f"unknown model '{model}' (known: {', '.join(MODELS)})")
    if sensors is None:
        return record
    from ..sensors import apply_sensors  # deferred: the sensor models load numba and scipy, which reading a model's tables does not need

    return apply_sensors(record, sensors, seed=options.get("seed", 0))
