"""Internal aerodynamic states a model file may declare (``[state.NAME] kind = "..."``).

A state model (the flow-separation point of Kirchhoff's stall model, say) adds a state to
an axis's equations of motion with parameters of its own. Its class registers under its
``kind`` (:func:`register_state_model`); :func:`flightid.models.axis.axis_model` consults
:data:`STATE_MODELS` for every state a model file declares and lets the state model build
the axis model that integrates it (:meth:`StateModel.axis_model`). The state's parameters are
fitted as ``{NAME}_{parameter}`` (``x_tau1``): one row of the derivative matrix per state
(``AxisModel.rows``), so the output-error family fits, bounds and reports them as any other.
"""

from __future__ import annotations

from importlib import import_module

from ..errors import FlightIDError

#: kind -> state-model class
STATE_MODELS: dict = {}
#: The state kinds flightid ships, kind -> the module that registers it, imported on first use:
#: their modules compile numba kernels, which reading or exporting a model should not pay for.
BUILT_IN_STATES = {"kirchhoff": "flightid.models.kirchhoff"}


def register_state_model(cls):
    """Class decorator: register a :class:`StateModel` subclass under its ``kind``."""
    STATE_MODELS[cls.kind] = cls
    return cls


class StateModel:
    """An internal state declared as ``[state.NAME]``: its kind, its own parameters (start
    values from the model file's table, else ``defaults``) and the variables terms may use."""

    kind = ""
    #: the state model's own parameter names
    parameters: tuple = ()
    #: start values of the parameters not in the model file's table
    defaults: dict = {}
    #: the names the model file's terms may use (the state and functions of it)
    variables: tuple = ()
    #: the axis whose model integrates the state
    axis = "longitudinal"

    def __init__(self, name: str, table: dict):
        self.name = name
        unknown = [k for k in table if k != "kind" and k not in self.parameters]
        if unknown:
            raise FlightIDError(f"state '{name}' ({self.kind}): unknown parameter '{unknown[0]}' "
                                f"(known: {', '.join(self.parameters)})")
        self.values = {p: float(table.get(p, self.defaults.get(p, 0.0))) for p in self.parameters}

    def start_values(self) -> dict:
        """{NAME_parameter: start value}."""
        return {f"{self.name}_{p}": v for p, v in self.values.items()}

    def axis_model(self, base: type) -> type:
        """The axis-model class that integrates this state, built on ``base`` (the axis model
        with the model file's terms)."""
        raise NotImplementedError(f"state model '{self.kind}' builds no axis model")


def state_model(name: str, table: dict) -> StateModel:
    """The registered state model of a ``[state.NAME]`` table; an unknown kind is a one-line error."""
    if not isinstance(table, dict) or "kind" not in table:
        raise FlightIDError(f"state '{name}' needs a kind (known: {', '.join(_known()) or 'none registered'})")
    kind = table["kind"]
    if kind not in STATE_MODELS and kind in BUILT_IN_STATES:
        import_module(BUILT_IN_STATES[kind])
    if kind not in STATE_MODELS:
        raise FlightIDError(f"state '{name}': unknown kind '{kind}' (known: {', '.join(_known()) or 'none registered'})")
    return STATE_MODELS[kind](name, table)


def _known() -> list[str]:
    return list(dict.fromkeys([*BUILT_IN_STATES, *STATE_MODELS]))
