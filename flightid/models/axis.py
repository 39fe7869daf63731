"""The two models the output-error method fits, as it sees them: one class per axis.

Each gives the axis's parameter names and where they sit in the model's derivative matrix,
its outputs, the initial state the estimator adjusts, the output biases estimated by default,
and, built on one record, the simulation of the outputs from a derivative matrix and an
initial state (:mod:`.lateral`, :mod:`.longitudinal`).
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from ..coefficients import regressor_table
from ..errors import FlightIDError
from ..records import (LATERAL_COEFFICIENTS, LATERAL_PARAMETERS, LATERAL_REGRESSORS, LONGITUDINAL_COEFFICIENTS,
                        LONGITUDINAL_PARAMETERS, FlightRecord)
from ..records.channels import STABILISER_DERIVATIVES, STALL_PARAMETERS
from . import lateral as lat
from . import lateral_sensitivities as lat_sens
from . import longitudinal as lon
from . import longitudinal_sensitivities as lon_sens
from .model_file import ModelSpec, models_of
from .terms import NO_TERMS, RECORD_ONLY, is_contract_column, model_from_parameters, term_table


class AxisModel:
    """What the two axes share: the parameters' places in the derivative matrix."""

    parameters: tuple = ()
    coefficients: tuple = ()
    columns: tuple = ()
    #: rows of the derivative matrix: the coefficients, then one per internal state (:mod:`.states`)
    rows: tuple = ()
    #: the extra terms (:mod:`.terms`), their parameters in the columns after the contract's
    T: np.ndarray = NO_TERMS
    #: the model file's model (None: the contract's linear model)
    spec = None

    @classmethod
    def index(cls, name: str) -> tuple[int, int]:
        """(row, column) of a parameter in the derivative matrix."""
        c, _, x = name.partition("_")
        return cls.rows.index(c), cls.columns.index(x)

    @classmethod
    def derivative_matrix(cls, values: dict) -> np.ndarray:
        """The model's derivative matrix from ``{parameter: value}`` (every parameter of the axis)."""
        D = np.zeros((len(cls.rows), len(cls.columns)))
        for p in cls.parameters:
            D[cls.index(p)] = values[p]
        return D

    #: the integrated states the filter-error method corrects and drives by process noise
    noise_states: tuple = ()
    #: those of :attr:`noise_states` whose process noise ``process_noise="estimate"`` leaves at
    #: zero (estimated where the list of ``process_noise`` names them)
    noise_by_name: tuple = ()

    #: the filter's state vector, in the order the model's ``filter`` corrects it (:attr:`noise_states` among them)
    filter_states: tuple = ()

    @classmethod
    def noise_rows(cls) -> list[int]:
        """Where each of :attr:`noise_states` sits in :attr:`filter_states`."""
        return [cls.filter_states.index(s) for s in cls.noise_states]

    def full_gain(self, KP: np.ndarray) -> np.ndarray:
        """The gain over :attr:`filter_states` from ``KP``'s rows of :attr:`noise_states`; the
        other states' rows zero."""
        K = np.zeros((len(self.filter_states), KP.shape[1]))
        K[self.noise_rows()] = KP
        return K

    #: where :meth:`linearisation_state` is, in words
    linearised_at = "first sample"

    def linearisation_state(self, D: np.ndarray, state: np.ndarray) -> np.ndarray:
        """The filter's state about which :meth:`linearised` linearises: the first sample's."""
        return self.model_state(state)

    @classmethod
    def has_sensitivities(cls) -> bool:
        """Whether :meth:`sensitivities` gives the outputs' analytic sensitivities (none here)."""
        return False

    @classmethod
    def has_filter_sensitivities(cls) -> bool:
        """Whether :meth:`filter_sensitivities` gives the filter's analytic sensitivities (none here)."""
        return False

    @classmethod
    def start_values(cls, records) -> dict:
        """Start values of the parameters least squares does not give (none: it gives them all)."""
        return {}

    def linearised(self, D: np.ndarray, state: np.ndarray, cols) -> tuple[np.ndarray, np.ndarray]:
        """A = df/dx and C = dy/dx (outputs ``cols``) over :attr:`noise_states`, by central
        differences about :meth:`linearisation_state` (the model state of the estimator's ``state``
        at the first sample, unless a model says otherwise)."""
        x = self.linearisation_state(D, state)
        rows = self.noise_rows()
        A, C = np.zeros((len(rows), len(rows))), np.zeros((len(cols), len(rows)))
        for k, s in enumerate(rows):
            h = 1e-4 * max(abs(x[s]), 1.0)  # a smooth truncation error: finite differences of K stay clean
            xp, xm = x.copy(), x.copy()
            xp[s] += h
            xm[s] -= h
            (fp, yp), (fm, ym) = self._point(D, xp), self._point(D, xm)
            A[:, k] = (fp[rows] - fm[rows]) / (2 * h)
            C[:, k] = (yp[cols] - ym[cols]) / (2 * h)
        return A, C


class LateralAxis(AxisModel):
    """Cy, Cl, Cn: the 18 derivatives; outputs beta, p, r, phi, ay, pdot, rdot; initial state
    beta (at the CG), p, r, phi; the longitudinal motion from the record."""

    name = "lateral"
    stage = "oem"
    parameters = LATERAL_PARAMETERS
    coefficients = rows = LATERAL_COEFFICIENTS
    columns = ("0",) + LATERAL_REGRESSORS
    outputs = lat.OUTPUTS
    states = ("beta0", "p0", "r0", "phi0")
    #: the accelerations, whose offsets the C_0 terms cannot absorb. Biases of beta, r (and phi
    #: with a free initial bank angle) are confounded with Cy_0, Cl_0, Cn_0 (a constant
    #: sideslip offset is exactly a change of the three C_0).
    default_biases = ("ay", "pdot", "rdot")
    #: regressors that are functions of another (none on this axis)
    derived: dict = {}
    noise_states = filter_states = lat.STATES
    #: the control inputs and their exogenous columns (held between samples as ``input_hold`` says)
    controls = ("da", "dr")
    control_columns = tuple(lat.EXOGENOUS.index(c) for c in controls)

    def __init__(self, record: FlightRecord, kinematics: str, input_hold: str = "linear"):
        self.ex, self.notes = lat.exogenous_table(record)
        self.ex_from, self.ex_to = lat.held_tables(self.ex, self.control_columns, input_hold)
        self.c = lat.constants_vector(record)
        self.euler = lat.uses_euler_kinematics(record, kinematics)
        self.h = record.dt

    def model_state(self, state: np.ndarray) -> np.ndarray:
        """The integrated state (v, p, r, phi) of the estimator's initial ``state``."""
        return lat.initial_state(state[0], state[1], state[2], state[3], self.ex[0])

    def simulate(self, D: np.ndarray, state: np.ndarray, substeps: int) -> np.ndarray:
        """All outputs (n, 7) from the estimator's initial ``state``."""
        return lat.simulate_record(D, self.model_state(state), self.ex, self.ex_from, self.ex_to, self.c, self.h,
                                   self.euler, substeps, self.T)

    @classmethod
    def has_sensitivities(cls) -> bool:
        """Analytic sensitivities for the contract's linear model and a model file's extra terms; none
        with a model file's states."""
        return cls.spec is None or not cls.spec.state_models

    def sensitivities(self, D: np.ndarray, state: np.ndarray, substeps: int) -> np.ndarray:
        """Sensitivities (n, 7, D.size + 4) of all outputs by ``D``'s entries, row by row, and by the
        estimator's initial ``state`` (:func:`.lateral_sensitivities.simulate_sensitivities`)."""
        return lat_sens.simulate_sensitivities(D, self.model_state(state), self.initial_jacobian(state), self.ex,
                                               self.ex_from, self.ex_to, self.c, self.h, self.euler, substeps,
                                               self.T)[1]

    @classmethod
    def has_filter_sensitivities(cls) -> bool:
        """The filter's analytic sensitivities where the simulation has them."""
        return cls.has_sensitivities()

    def filter_sensitivities(self, D, state, z, cols, bias, K, dK, substeps: int) -> np.ndarray:
        """Sensitivities (n, 7, parameters) of the outputs of :meth:`filter` with the gain's ``dK``
        (:func:`.lateral_sensitivities.filter_sensitivities`: D's entries, the initial state, the biases, ...)."""
        return lat_sens.filter_sensitivities(D, self.model_state(state), self.initial_jacobian(state), self.ex,
                                             self.ex_from, self.ex_to, self.c, self.h, self.euler, substeps, self.T, z,
                                             cols, bias, K, dK)[1]

    def initial_jacobian(self, state: np.ndarray) -> np.ndarray:
        """X0 (4, 4): d(v, p, r, phi)/d(beta0, p0, r0, phi0) of :meth:`model_state`."""
        X0 = np.eye(4)
        # v0 = sqrt(u0^2 + w0^2) tan(beta0) (lateral.initial_state)
        X0[0, 0] = np.hypot(self.ex[0, 2], self.ex[0, 3]) / np.cos(state[0]) ** 2
        return X0

    def filter(self, D, state, z, cols, bias, K, substeps: int) -> np.ndarray:
        """All outputs (n, 7) predicted by the state-corrected model (:func:`.lateral.filter_record`)."""
        return lat.filter_record(D, self.model_state(state), self.ex, self.ex_from, self.ex_to, self.c, self.h,
                                 self.euler, substeps, z, cols, bias, K, self.T)

    def _point(self, D, x):
        return lat.linearisation_point(D, x, self.ex[0], self.c, self.euler, self.T)

    @staticmethod
    def measured_initial_state(record: FlightRecord) -> np.ndarray:
        """beta0 (at the CG), p0, r0, phi0 from the first samples (a short mean against noise)."""
        k = min(3, len(record))
        V = record["V"][:k].mean()
        p0, r0, phi0 = record["p"][:k].mean(), record["r"][:k].mean(), record["phi"][:k].mean()
        xf, _, zf = record.sensor_position("flow_position")
        beta0 = record["beta"][:k].mean() - (r0 * xf - p0 * zf) / V
        return np.array([beta0, p0, r0, phi0])

    def states_used(self, outputs) -> list[bool]:
        """Which initial states the outputs depend on (all of them here)."""
        return [True] * len(self.states)

    @staticmethod
    def regressors(records) -> pd.DataFrame:
        """The measured regressors the identifiability diagnosis looks at."""
        return pd.concat([regressor_table(r) for r in records], ignore_index=True)

    def describe(self) -> dict:
        return {"kinematics": "euler" if self.euler else "decoupled"}


class LongitudinalAxis(AxisModel):
    """CL, CD, Cm: the 12 derivatives of CONVENTIONS.md "Longitudinal"; outputs V, alpha, q,
    theta, ax, az, qdot, h; initial state V and alpha at the flow sensor, q, theta, h (h only
    where it is an output); the lateral motion from the record."""

    name = "longitudinal"
    stage = "oem longitudinal"
    parameters = LONGITUDINAL_PARAMETERS
    coefficients = rows = LONGITUDINAL_COEFFICIENTS
    columns = lon.DERIVATIVE_COLUMNS
    outputs = lon.OUTPUTS
    states = ("V0", "alpha0", "q0", "theta0", "h0")
    #: the accelerations, as on the lateral side: offsets of alpha and q trade with CL_0, Cm_0
    default_biases = ("ax", "az", "qdot")
    derived = {"alpha2": "alpha"}
    #: the height enters no other equation: it is neither corrected nor driven by process noise
    noise_states = lon.STATES[:4]
    filter_states = lon.STATES
    controls = ("de",)
    control_columns = tuple(lon.EXOGENOUS.index(c) for c in controls)

    def __init__(self, record: FlightRecord, kinematics: str, input_hold: str = "linear"):
        self.ex, self.notes = lon.exogenous_table(record)
        self.ex_from, self.ex_to = lat.held_tables(self.ex, self.control_columns, input_hold)
        self.c = lon.constants_vector(record)
        self.h = record.dt

    def model_state(self, state: np.ndarray) -> np.ndarray:
        """The integrated state (u, w, q, theta, h) of the estimator's initial ``state``."""
        return lon.initial_state(state[0], state[1], state[2], state[3], state[4], self.ex[0], self.c)

    def simulate(self, D: np.ndarray, state: np.ndarray, substeps: int, NW: np.ndarray = lon.NO_HIDDEN) -> np.ndarray:
        """All outputs (n, 8) from the estimator's initial ``state`` (``NW``: the hidden layer
        of :func:`.longitudinal.model_rates`, none by default)."""
        return lon.simulate_record(D, self.model_state(state), self.ex, self.ex_from, self.ex_to, self.c, self.h,
                                   substeps, NW, self.T)

    @classmethod
    def has_sensitivities(cls) -> bool:
        """Analytic sensitivities for the contract's model and a model file's extra terms; none with a
        model file's states, nor for a subclass with a simulation of its own that does not give its own."""
        return (cls.spec is None or not cls.spec.state_models) and cls.simulate is LongitudinalAxis.simulate

    def sensitivities(self, D: np.ndarray, state: np.ndarray, substeps: int, NW: np.ndarray = lon.NO_HIDDEN,
                      means: np.ndarray | None = None) -> np.ndarray:
        """Sensitivities (n, 8, D.size + 5 + 15 H) of all outputs by ``D``'s entries, row by row, by
        the estimator's initial ``state`` and by the hidden layer ``NW``'s weights, its neurons taken
        less their value and tangent at the inputs' ``means`` (3, 3)
        (:func:`.longitudinal_sensitivities.simulate_sensitivities`)."""
        M = np.zeros((3, 3)) if means is None else np.asarray(means, dtype=float)
        return lon_sens.simulate_sensitivities(D, self.model_state(state), self.initial_jacobian(state), self.ex,
                                               self.ex_from, self.ex_to, self.c, self.h, substeps, self.T,
                                               np.ascontiguousarray(NW, dtype=float), M)[1]

    def initial_jacobian(self, state: np.ndarray) -> np.ndarray:
        """X0 (5, 5): d(u, w, q, theta, h)/d(V0, alpha0, q0, theta0, h0) of :meth:`model_state`."""
        V0, alpha0 = state[0], state[1]
        v, p, r = self.ex[0, 2], self.ex[0, 3], self.ex[0, 4]
        xf, zf = self.c[13], self.c[15]
        cos_beta = np.sqrt(max(1.0 - ((v + r * xf - p * zf) / V0) ** 2, 0.0))
        # u0 = V0 cos(alpha0) cos(beta) - q0 zf + ..., w0 = V0 sin(alpha0) cos(beta) + q0 xf - ...
        # (longitudinal.initial_state), cos(beta) = sqrt(1 - (vs / V0)^2): d(V0 cos(beta))/dV0 = 1/cos(beta)
        X0 = np.eye(5)
        X0[0, :3] = np.cos(alpha0) / cos_beta, -V0 * np.sin(alpha0) * cos_beta, -zf
        X0[1, :3] = np.sin(alpha0) / cos_beta, V0 * np.cos(alpha0) * cos_beta, xf
        return X0

    @classmethod
    def has_filter_sensitivities(cls) -> bool:
        """The filter's analytic sensitivities where the simulation has them, for a class that keeps this filter."""
        return LongitudinalAxis.has_sensitivities.__func__(cls) and cls.filter is LongitudinalAxis.filter

    def filter_sensitivities(self, D, state, z, cols, bias, K, dK, substeps: int) -> np.ndarray:
        """Sensitivities (n, 8, parameters) of the outputs of :meth:`filter` with the gain's ``dK``
        (:func:`.longitudinal_sensitivities.filter_sensitivities`)."""
        return lon_sens.filter_sensitivities(D, self.model_state(state), self.initial_jacobian(state), self.ex,
                                             self.ex_from, self.ex_to, self.c, self.h, substeps, self.T, z, cols, bias,
                                             K, dK)[1]

    def filter(self, D, state, z, cols, bias, K, substeps: int, NW: np.ndarray = lon.NO_HIDDEN) -> np.ndarray:
        """All outputs (n, 8) predicted by the state-corrected model (:func:`.longitudinal.filter_record`);
        ``K`` has a row per integrated state (the height's zero)."""
        return lon.filter_record(D, self.model_state(state), self.ex, self.ex_from, self.ex_to, self.c, self.h,
                                 substeps, z, cols, bias, K, NW, self.T)

    def _point(self, D, x, NW: np.ndarray = lon.NO_HIDDEN):
        return lon.linearisation_point(D, x, self.ex[0], self.c, NW, self.T)

    @staticmethod
    def measured_initial_state(record: FlightRecord) -> np.ndarray:
        """V0, alpha0 (at the flow sensor, as measured), q0, theta0, h0 from the first samples."""
        k = min(3, len(record))
        first = [record[c][:k].mean() if record.has(c) else 0.0 for c in ("V", "alpha", "q", "theta", "h")]
        return np.array(first, dtype=float)

    def states_used(self, outputs) -> list[bool]:
        """The height enters no equation but its own: its initial value only where h is an output."""
        return [True, True, True, True, "h" in outputs]

    @staticmethod
    def regressors(records) -> pd.DataFrame:
        return pd.concat([regressor_table(r, axis="longitudinal") for r in records], ignore_index=True)

    def describe(self) -> dict:
        return {}


AXIS_MODELS = {"lateral": LateralAxis, "longitudinal": LongitudinalAxis}


def axis_model(axis: str, model=None) -> type:
    """The axis-model class of ``axis`` with a model file's terms and states (``model``: a path,
    a table or a :class:`~.model_file.ModelSpec`; None, or a model of the other axis: the
    contract's linear model). The terms' parameters are the model's (a contract term the model
    leaves out is zero); each declared state's model then builds the class that integrates it
    (:meth:`.states.StateModel.axis_model`). A term in a variable the compiled model has no
    input for (:data:`~.terms.RECORD_ONLY`: the stabiliser ih) is a one-line error."""
    base = AXIS_MODELS[axis]
    spec = models_of(model, axis)
    if spec is None:
        return base
    terms = spec.extra_terms()
    unflown = next((t.name for t in terms if set(t.variables) & set(RECORD_ONLY[axis])), None)
    if unflown is not None:
        raise FlightIDError(f"the term '{unflown}' needs the stabiliser ih as an input, which the flown linear model "
                            f"does not have: fit it by least squares (--method ls), or fly ih with --model kirchhoff "
                            f"(its CL_ih, Cm_ih)")
    states = tuple(spec.state_models)
    own = tuple(p for p in spec.parameters() if p.partition("_")[0] not in states)
    cls = type(f"{base.__name__}Model", (base,), {
        "parameters": own, "columns": base.columns + tuple(t.name for t in terms),
        "T": term_table(terms, axis, spec.state_variables()), "spec": spec, "rows": base.coefficients})
    for state in spec.state_models.values():
        cls = state.axis_model(cls)
    return cls
#: Which output biases a fit of these models estimates, besides a list of outputs: "default" (each
#: axis's ``default_biases``), "all", "none" (``OutputError(biases=)``, ``validate(biases=)``).
BIAS_CHOICES = ("default", "all", "none")


def estimate_axis_model(axis: str, parameters, model=None, hysteresis: str = "both") -> type:
    """The axis-model class an estimate's ``parameters`` (names) fly on: that of ``model``
    where given, else the one their names spell (``Cn_beta**3`` is a term of Cn; ``x_a1`` and
    the stall model's other parameters: the built-in "kirchhoff", or "kirchhoff-falling" with
    ``hysteresis`` "falling" (:func:`flightid.base.stall_hysteresis`); an estimate of the
    contract's linear model flies on the linear model; a stall estimate with CL_ih, Cm_ih flies
    with the stabiliser as an input)."""
    if models_of(model, axis) is not None:
        return _with_stabiliser(axis_model(axis, model), parameters)
    if axis == "longitudinal" and any(p in STALL_PARAMETERS for p in parameters):
        # the stall model's own parameters name it
        return _with_stabiliser(axis_model(axis, "kirchhoff-falling" if hysteresis == "falling" else "kirchhoff"),
                                parameters)
    terms = model_from_parameters(parameters, axis)
    if not any(not is_contract_column(t, axis) for ts in terms.values() for t in ts):
        return AXIS_MODELS[axis]
    return axis_model(axis, ModelSpec(axis, {c: ts for c, ts in terms.items() if ts}))


def _with_stabiliser(cls: type, parameters) -> type:
    """``cls`` with the stabiliser an input where ``parameters`` name its derivatives (a stall model's)."""
    if any(p in STABILISER_DERIVATIVES for p in parameters) and hasattr(cls, "with_stabiliser"):
        return cls.with_stabiliser()
    return cls
