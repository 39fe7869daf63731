"""Kirchhoff's flow-separation model of the stall as an output-error model of the longitudinal axis.

The longitudinal equations of motion of :mod:`.longitudinal` with one more state, the
separation point x of the wing's flow (1: attached, 0: fully separated; Fischenberg's model as
in Jategaonkar, *Flight Vehicle System Identification*, ch. 12, FVSysID test case 27):

* ``tau1 dx/dt + x = x0(alpha - tau2 alphadot)``, ``x0(a) = 1/2 (1 - tanh(a1 (a - alpha*)))``:
  a first-order lag behind the static separation point, whose argument is delayed through
  alpha-dot (hysteresis: the flow separates later while alpha rises and reattaches later
  while it falls);
* ``CL = CL_0 + CL_alpha ((1 + sqrt(x))/2)^2 alpha + CL_q qhat + CL_de de``;
* ``CD = CD_0 + CD_alpha alpha + CD_alpha2 alpha^2 + CD_de de + CD_sep (1 - x)``;
* ``Cm = Cm_0 + Cm_alpha alpha + Cm_q qhat + Cm_de de + Cm_sep (1 - x)``.

``hysteresis`` says where tau2 acts: "both" (default, the formula above: while alpha rises and
while it falls) or "falling" (FVSysID's test case 27: only while alpha falls, alphadot < 0; the
flow separates at the static alpha* as alpha rises and reattaches late). A model file chooses it
in its state's table (``[state.x] kind = "kirchhoff"``, ``hysteresis = "falling"``); the
built-in ``"kirchhoff-falling"`` is the built-in model with it.

With alpha well below alpha* the flow is attached (x = 1) and the model is the contract's
linear one. Parameters: the 12 longitudinal derivatives of the attached flow, ``CD_sep``,
``Cm_sep`` and the separation's own ``x_a1`` (1/rad), ``x_alpha_star`` (rad), ``x_tau1``,
``x_tau2`` (s). alphadot is the model's own (from its udot, wdot), alpha the CG's. The
separation starts at its static value for the first sample's alpha.

:class:`KirchhoffAxis` is the axis model the output-error and filter-error methods fit (``OutputError(model=
"kirchhoff")``, ``FilterError(model="kirchhoff")``, or a model file declaring ``[state.x] kind =
"kirchhoff"``: the state model :class:`KirchhoffState` builds it; in filter error x is a state of
the filter, :func:`filter_record`); the parameters of the separation sit in spare columns of the CL row of the
derivative matrix, so the estimator's parameter vector, sensitivities and Cramer-Rao bounds
handle them as any derivative. :func:`separation_along` and :func:`kirchhoff_coefficients`
evaluate the model along a given alpha history (the coefficients' fit, the derivative
dCL/dalpha along a record).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from scipy.optimize import least_squares

from ..coefficients import coefficient_table, regressor_table
from ..errors import FlightIDError
from ..kinematics import smooth_derivative
from ..records import LONGITUDINAL_PARAMETERS, FlightRecord
from ..records.channels import STABILISER_DERIVATIVES, STALL_PARAMETERS
from ..records.steady import check_stabiliser
from . import kirchhoff_sensitivities as kirchhoff_sens
from . import longitudinal as lon
from .axis import LongitudinalAxis
from .states import StateModel, register_state_model
from .terms import SLOTS
from .lateral import exogenous_between, held_tables

#: The separation's own parameters (named ``x_<name>`` in an estimate).
SEPARATION_PARAMETERS = ("a1", "alpha_star", "tau1", "tau2")
#: Columns of the derivative matrix: the longitudinal model's, the separated share 1 - x, and
#: the separation's parameters (held in the CL row).
COLUMNS = lon.DERIVATIVE_COLUMNS + ("sep",) + SEPARATION_PARAMETERS + ("ih",)
SEP, A1, ASTAR, TAU1, TAU2, IH = (COLUMNS.index(c) for c in ("sep",) + SEPARATION_PARAMETERS + ("ih",))
#: The 18 parameters: the longitudinal ones and the stall's (:data:`flightid.records.channels.STALL_PARAMETERS`:
#: CD_sep, Cm_sep, then x_ and each of SEPARATION_PARAMETERS).
KIRCHHOFF_PARAMETERS = LONGITUDINAL_PARAMETERS + STALL_PARAMETERS
#: Start values of the parameters least squares does not give: a steep separation near the
#: record's largest alpha (``x_alpha_star`` is set from the record), a short lag.
DEFAULTS = {"CD_sep": 0.0, "Cm_sep": 0.0, "x_a1": 30.0, "x_alpha_star": 0.3, "x_tau1": 0.2, "x_tau2": 0.1}
#: The shortest lag the model integrates (s): below it x follows its static value within a sample.
MIN_TAU1 = 1e-3
#: The columns of sep, a1, alpha*, tau1, tau2, ih, as :func:`.kirchhoff_sensitivities.simulate_sensitivities`
#: takes them.
SENSITIVITY_COLUMNS = np.array([SEP, A1, ASTAR, TAU1, TAU2, IH], dtype=np.int64)
#: The stabiliser's parameters of :meth:`KirchhoffAxis.with_stabiliser` (its ``ih`` an input of CL and Cm).
STABILISER_PARAMETERS = STABILISER_DERIVATIVES
#: The column of the stabiliser ``ih`` in the exogenous table, after the longitudinal model's.
IH_INPUT = lon.NEX

#: Where tau2 delays the separation's argument: "both" (alpha rising and falling), "falling" (alphadot < 0 only).
HYSTERESIS = ("both", "falling")


@njit(cache=True)
def delayed_alpha(alpha, alphadot, tau2, falling):
    """The separation's argument alpha - tau2 alphadot; ``falling``: tau2 only while alphadot < 0."""
    if falling and alphadot > 0.0:
        return alpha
    return alpha - tau2 * alphadot


@njit(cache=True)
def static_separation(alpha, a1, alpha_star):
    """x0 = 1/2 (1 - tanh(a1 (alpha - alpha*)))."""
    return 0.5 * (1.0 - math.tanh(a1 * (alpha - alpha_star)))


@njit(cache=True)
def lift_factor(x):
    """((1 + sqrt(x))/2)^2: the lift of the attached flow left at separation point x."""
    s = 0.5 * (1.0 + math.sqrt(min(max(x, 0.0), 1.0)))
    return s * s


@njit(cache=True)
def _effective(D, xs, ih, De):
    """The longitudinal model's (3, 6) derivative matrix of separation point ``xs`` and stabiliser
    ``ih`` into ``De`` (CL_ih ih and Cm_ih ih join CL_0 and Cm_0)."""
    for i in range(3):
        for j in range(De.shape[1]):
            De[i, j] = D[i, j]
    De[0, 1] = D[0, 1] * lift_factor(xs)
    De[0, 0] = D[0, 0] + D[0, IH] * ih
    De[1, 0] = D[1, 0] + D[1, SEP] * (1.0 - xs)
    De[2, 0] = D[2, 0] + D[2, SEP] * (1.0 - xs) + D[2, IH] * ih


@njit(cache=True)
def _rates(x, e, D, c, De, dx, falling, linear):
    """Rates of (u, w, q, theta, h, xs) at exogenous row ``e`` (``falling``: :func:`delayed_alpha`;
    ``linear``: the longitudinal model's empty hidden layer and term table)."""
    _effective(D, x[5], e[IH_INPUT], De)
    udot, wdot, qdot, thetadot, hdot, _, _ = lon.model_rates(x[0], x[1], x[2], x[3], e[0], e[1], e[2], e[3],
                                                             e[4], e[5], e[8], De, c, linear[0], linear[1])
    alpha = math.atan2(x[1], x[0])
    alphadot = (x[0] * wdot - x[1] * udot) / (x[0] * x[0] + x[1] * x[1])
    x0 = static_separation(delayed_alpha(alpha, alphadot, D[0, TAU2], falling), D[0, A1], D[0, ASTAR])
    dx[0], dx[1], dx[2], dx[3], dx[4] = udot, wdot, qdot, thetadot, hdot
    dx[5] = (x0 - x[5]) / max(D[0, TAU1], MIN_TAU1)


@njit(cache=True)
def _advance(x, ex_from, ex_to, i, substeps, hs, D, c, De, e0, em, e1, k1, k2, k3, k4, xt, falling, linear):
    """The state carried by RK4 from sample i to i + 1, in place."""
    for j in range(substeps):
        exogenous_between(ex_from, ex_to, i, j, substeps, e0, em, e1)
        _rates(x, e0, D, c, De, k1, falling, linear)
        for m in range(6):
            xt[m] = x[m] + 0.5 * hs * k1[m]
        _rates(xt, em, D, c, De, k2, falling, linear)
        for m in range(6):
            xt[m] = x[m] + 0.5 * hs * k2[m]
        _rates(xt, em, D, c, De, k3, falling, linear)
        for m in range(6):
            xt[m] = x[m] + hs * k3[m]
        _rates(xt, e1, D, c, De, k4, falling, linear)
        for m in range(6):
            x[m] += hs / 6.0 * (k1[m] + 2.0 * k2[m] + 2.0 * k3[m] + k4[m])
        x[5] = min(max(x[5], 0.0), 1.0)


@njit(cache=True)
def simulate_record(D, x0, ex, ex_from, ex_to, c, h, substeps, falling=False):
    """Outputs (n, 9) of the stall model from the state ``x0`` = (u, w, q, theta, h): the eight
    of :data:`.longitudinal.OUTPUTS`, then the separation point x (``falling``: tau2 only while
    alpha falls). A diverging simulation yields inf. It is :func:`filter_record` with no output
    measured: no correction."""
    return filter_record(D, x0, ex, ex_from, ex_to, c, h, substeps, np.zeros((ex.shape[0], 0)),
                         np.zeros(0, dtype=np.int64), np.zeros(0), np.zeros((6, 0)), falling)


@njit(cache=True)
def filter_record(D, x0, ex, ex_from, ex_to, c, h, substeps, z, cols, bias, K, falling=False):
    """Predicted outputs (n, 9) of the stall model with a constant-gain state correction at every
    sample (the filter-error method): the state (u, w, q, theta, h, x), x starting at its static
    value for the first sample's alpha, predicted for sample i is corrected by ``K`` (6, m) times
    the innovations ``z[i] - y[i, cols] - bias`` of the m measured outputs (x then kept in
    [0, 1]) and carried by RK4 to sample i + 1. A diverging filter yields inf."""
    n = ex.shape[0]
    out = np.empty((n, 9))
    x = np.empty(6)
    x[:5] = x0
    x[5] = static_separation(math.atan2(x0[1], x0[0]), D[0, A1], D[0, ASTAR])
    De = np.empty((3, len(lon.DERIVATIVE_COLUMNS)))
    hs = h / substeps
    e0, em, e1 = np.empty(ex.shape[1]), np.empty(ex.shape[1]), np.empty(ex.shape[1])
    k1, k2, k3, k4, xt = np.empty(6), np.empty(6), np.empty(6), np.empty(6), np.empty(6)
    # no hidden layer, no terms: made here, as numba types the global NO_HIDDEN, NO_TERMS read-only
    # and an omitted one by its default, each another compilation of the longitudinal model
    linear = (np.zeros((3, 0, 5)), np.zeros((0, 2 * SLOTS)))
    for i in range(n):
        _effective(D, x[5], ex[i, IH_INPUT], De)
        lon._outputs_at(x, ex, i, De, c, out, linear[0], linear[1])
        out[i, 8] = x[5]
        if i == n - 1:
            break
        lon.correct_state(x, K, z[i], out[i], cols, bias)
        x[5] = min(max(x[5], 0.0), 1.0)
        _advance(x, ex_from, ex_to, i, substeps, hs, D, c, De, e0, em, e1, k1, k2, k3, k4, xt, falling, linear)
        if lon._diverged(x) or not np.isfinite(x[5]):
            out[i + 1:, :] = np.inf
            return out
    return out


@njit(cache=True)
def linearisation_point(D, x, ex_row, c, falling):
    """State rates (6) and outputs (9) of the state ``x`` = (u, w, q, theta, h, x) at one exogenous row."""
    De = np.empty((3, len(lon.DERIVATIVE_COLUMNS)))
    dx = np.empty(6)
    out = np.empty((1, 9))
    linear = (np.zeros((3, 0, 5)), np.zeros((0, 2 * SLOTS)))
    _rates(x, ex_row, D, c, De, dx, falling, linear)
    _effective(D, x[5], ex_row[IH_INPUT], De)
    lon._outputs_at(x, ex_row.reshape(1, -1), 0, De, c, out, linear[0], linear[1])
    out[0, 8] = x[5]
    return dx, out[0]


#: How far inside [0, 1] the separation point the filter is linearised at is kept: the lift factor
#: and the lag clip x at 0 and 1, and the central differences of :meth:`AxisModel.linearised` step
#: 1e-4 either side.
LINEARISED_X_MARGIN = 1e-3


@njit(cache=True)
def separation_along(alpha, alphadot, h, a1, alpha_star, tau1, tau2, falling=False):
    """The separation point along an alpha history (every ``h`` s, with its rate ``alphadot``):
    the lag integrated exactly for inputs linear between samples' static values, started at
    the static value of the first sample (``falling``: tau2 only while alpha falls)."""
    n = alpha.shape[0]
    x = np.empty(n)
    xs = np.empty(n)
    for i in range(n):
        xs[i] = static_separation(delayed_alpha(alpha[i], alphadot[i], tau2, falling), a1, alpha_star)
    x[0] = xs[0]
    tau = max(tau1, MIN_TAU1)
    f = math.exp(-h / tau)
    g = tau / h * (1.0 - f)  # exact discretisation of the lag for a ramp between samples
    for i in range(1, n):
        x[i] = f * x[i - 1] + (1.0 - g) * xs[i] + (g - f) * xs[i - 1]
    return x


def kirchhoff_coefficients(values: dict, alpha, qhat, de, x, ih=0.0) -> dict:
    """CL, CD, Cm of the stall model (``values`` {parameter: value}) at separation ``x`` and
    stabiliser ``ih`` (CL_ih, Cm_ih: zero where ``values`` has none)."""
    v = {p: float(values.get(p, 0.0)) for p in KIRCHHOFF_PARAMETERS + STABILISER_PARAMETERS}
    alpha, qhat, de, x, ih = (np.asarray(a, dtype=float) for a in (alpha, qhat, de, x, ih))
    factor = (0.5 * (1.0 + np.sqrt(np.clip(x, 0.0, 1.0)))) ** 2
    sep = 1.0 - x
    return {"CL": v["CL_0"] + v["CL_alpha"] * factor * alpha + v["CL_q"] * qhat + v["CL_de"] * de + v["CL_ih"] * ih,
            "CD": v["CD_0"] + v["CD_alpha"] * alpha + v["CD_alpha2"] * alpha ** 2 + v["CD_de"] * de + v["CD_sep"] * sep,
            "Cm": v["Cm_0"] + v["Cm_alpha"] * alpha + v["Cm_q"] * qhat + v["Cm_de"] * de + v["Cm_sep"] * sep
            + v["Cm_ih"] * ih}


def steady_lift_slope(values: dict, alpha) -> np.ndarray:
    """dCL/dalpha of the steady stall model (x at its static value, q = 0) at ``alpha``
    (analytic: the lift factor's own derivative included)."""
    alpha = np.asarray(alpha, dtype=float)
    a1, astar, cla = values["x_a1"], values["x_alpha_star"], values["CL_alpha"]
    x = 0.5 * (1.0 - np.tanh(a1 * (alpha - astar)))
    dx = -0.5 * a1 / np.cosh(a1 * (alpha - astar)) ** 2
    s = np.sqrt(np.clip(x, 1e-12, 1.0))
    factor = (0.5 * (1.0 + s)) ** 2
    return cla * (factor + alpha * (1.0 + s) / (4.0 * s) * dx)


#: Bounds of the separation's parameters in the fit to the coefficients (outside them the
#: tanh is a step or a line and the lag a wall or nothing).
BOUNDS = {"x_a1": (2.0, 300.0), "x_alpha_star": (0.0, 0.8), "x_tau1": (MIN_TAU1, 10.0), "x_tau2": (-2.0, 5.0)}
#: Offsets of alpha*'s start from the records' largest alpha (rad) tried by :func:`fit_coefficients`.
ALPHA_STAR_STARTS = (-0.03, 0.0, 0.03)


def measured_along(records: list[FlightRecord], stabiliser: bool = False) -> list[dict]:
    """Per record the measured CL, CD, Cm (the thrust removed) and alpha, alphadot (rad/s),
    qhat, de the stall model needs along it (``stabiliser``: and ih, zero where the record has none)."""
    out = []
    for r in records:
        X, Y = regressor_table(r, axis="longitudinal"), coefficient_table(r, "longitudinal")
        alpha = np.array(X["alpha"], dtype=float)  # writable: numba compiles again for pandas' read-only view
        out.append({"alpha": alpha, "alphadot": smooth_derivative(r.t, alpha), "q": X["q"].to_numpy(dtype=float),
                    "de": X["de"].to_numpy(dtype=float), "h": r.dt,
                    **{c: Y[c].to_numpy(dtype=float) for c in ("CL", "CD", "Cm")}})
        if stabiliser:
            out[-1]["ih"] = np.asarray(r["ih"], dtype=float) if r.has("ih") else np.zeros(len(r))
    return out


def coefficients_along(values: dict, m: dict, falling: bool = False) -> dict:
    """CL, CD, Cm and x of the stall model along one record's measured alpha history ``m``
    (:func:`measured_along`), x integrated by :func:`separation_along`."""
    x = separation_along(m["alpha"], m["alphadot"], m["h"], values["x_a1"], values["x_alpha_star"],
                         values["x_tau1"], values["x_tau2"], falling)
    return {**kirchhoff_coefficients(values, m["alpha"], m["q"], m["de"], x, m.get("ih", 0.0)), "x": x}


#: The terms of each coefficient in which the stall model is linear, given the separation x
#: (``design_columns``): the parameters solved by linear least squares inside :func:`fit_coefficients`.
LINEAR_TERMS = {"CL": ("0", "alpha", "q", "de"), "CD": ("0", "alpha", "alpha2", "de", "sep"),
                "Cm": ("0", "alpha", "q", "de", "sep")}


#: ... with the stabiliser an input: CL's and Cm's with ih.
STABILISER_TERMS = {c: ts + (("ih",) if c != "CD" else ()) for c, ts in LINEAR_TERMS.items()}


def terms_of(m: dict) -> dict:
    """The linear terms of one record ``m`` (:func:`measured_along`): :data:`STABILISER_TERMS` where it has ih."""
    return STABILISER_TERMS if "ih" in m else LINEAR_TERMS


def design_columns(m: dict, x: np.ndarray) -> dict:
    """Per coefficient the columns multiplying its linear parameters (:func:`terms_of`) along
    one record ``m`` with separation ``x`` (CL_alpha's: the lift factor times alpha)."""
    factor = (0.5 * (1.0 + np.sqrt(np.clip(x, 0.0, 1.0)))) ** 2
    col = {"0": np.ones_like(x), "alpha": m["alpha"], "alpha2": m["alpha"] ** 2, "q": m["q"], "de": m["de"],
           "sep": 1.0 - x, "ih": m.get("ih")}
    out = {c: np.column_stack([col[t] for t in ts]) for c, ts in terms_of(m).items()}
    out["CL"][:, 1] *= factor
    return out


def _linear_solution(along: list[dict], nonlinear: np.ndarray, falling: bool = False) -> tuple[dict, np.ndarray]:
    """The linear parameters of the best fit for the separation's parameters ``nonlinear``
    (a1, alpha*, tau1, tau2), and the stacked residuals scaled by each coefficient's spread."""
    designs = [design_columns(m, separation_along(m["alpha"], m["alphadot"], m["h"], *nonlinear, falling))
               for m in along]
    values, residuals = {}, []
    for c, terms in terms_of(along[0]).items():
        X = np.concatenate([d[c] for d in designs])
        y = np.concatenate([m[c] for m in along])
        beta = np.linalg.lstsq(X, y, rcond=None)[0]
        values.update({f"{c}_{t}": float(b) for t, b in zip(terms, beta)})
        residuals.append((y - X @ beta) / max(float(np.std(y)), 1e-9))
    return values, np.concatenate(residuals)


def fit_coefficients(records: list[FlightRecord], falling: bool = False, stabiliser: bool = False) -> dict:
    """The stall model's parameters fitted to the measured coefficients (equation error: the
    measured alpha history drives x; each coefficient's residuals weighted by its spread; the
    separation's four parameters by nonlinear least squares, the others, linear given x, by
    linear least squares inside), from a few starts of alpha* near the records' largest alpha
    (``stabiliser``: CL_ih and Cm_ih too, the records' ih an input)."""
    along = measured_along(records, stabiliser)
    top = max(float(np.max(m["alpha"])) for m in along)
    names = [f"x_{p}" for p in SEPARATION_PARAMETERS]
    lo, hi = np.array([BOUNDS[n][0] for n in names]), np.array([BOUNDS[n][1] for n in names])
    best = None
    for offset in ALPHA_STAR_STARTS:
        theta0 = np.clip([DEFAULTS[n] if n != "x_alpha_star" else top + offset for n in names], lo, hi)
        res = least_squares(lambda th: _linear_solution(along, th, falling)[1], theta0, bounds=(lo, hi),
                            x_scale="jac")
        if best is None or res.cost < best.cost:
            best = res
    values = {p: 0.0 for p in KIRCHHOFF_PARAMETERS}
    values.update(_linear_solution(along, best.x, falling)[0])
    values.update(dict(zip(names, map(float, best.x))))
    return values


class KirchhoffAxis(LongitudinalAxis):
    """The longitudinal axis with Kirchhoff's flow separation (the module docstring): the 12
    attached-flow derivatives, CD_sep, Cm_sep and x_a1, x_alpha_star, x_tau1, x_tau2."""

    model_name = "kirchhoff"
    #: where tau2 acts (:data:`HYSTERESIS`)
    hysteresis = "both"
    #: whether the stabiliser ih is an input (:meth:`with_stabiliser`)
    stabiliser = False
    parameters = KIRCHHOFF_PARAMETERS
    columns = COLUMNS
    rows = LongitudinalAxis.coefficients
    # The coefficient form (the model along a measured alpha history), which the fits to the
    # measured coefficients (flightid.estimators.stall_fit) reach through the model they are
    # given: the estimators import no stall model, whose module loads only where one is declared.
    #: the coefficient form's parameters, all of :data:`KIRCHHOFF_PARAMETERS` whatever the model file leaves out
    form_parameters = KIRCHHOFF_PARAMETERS
    separation_parameters = SEPARATION_PARAMETERS
    linear_terms = LINEAR_TERMS
    measured_along = staticmethod(measured_along)
    coefficients_along = staticmethod(coefficients_along)
    separation_along = staticmethod(separation_along)
    design_columns = staticmethod(design_columns)
    controls = ("de", "ih")
    control_columns = (lon.EXOGENOUS.index("de"), IH_INPUT)

    def __init__(self, record: FlightRecord, kinematics: str, input_hold: str = "linear"):
        """The longitudinal model's exogenous table with the stabiliser ``ih`` as its last column
        (zero where the record has none; only :meth:`with_stabiliser`'s CL_ih, Cm_ih read it)."""
        ex, self.notes = lon.exogenous_table(record)
        ih = record["ih"] if record.has("ih") else np.zeros(len(record))
        if self.stabiliser:
            check_stabiliser(record)  # in rad: degrees read as rad are refused
        self.ex = np.ascontiguousarray(np.column_stack([ex, ih]), dtype=float)
        self.ex_from, self.ex_to = held_tables(self.ex, self.control_columns, input_hold)
        self.c = lon.constants_vector(record)
        self.h = record.dt
        # the filter's linearisation point: the measured state at the largest measured alpha
        self.stall_sample = int(np.argmax(record["alpha"])) if record.has("alpha") else 0
        self.stall_state = np.array([record[c][self.stall_sample] if record.has(c) else 0.0
                                     for c in ("V", "alpha", "q", "theta", "h")], dtype=float)

    @classmethod
    def with_stabiliser(cls) -> type:
        """This model with the stabiliser ih an input: CL_ih ih and Cm_ih ih added to CL and Cm
        and to their coefficient form (start values: :func:`fit_coefficients` with ih), for records whose ih moves."""
        if cls.stabiliser:
            return cls
        return type(cls.__name__ + "Stabiliser", (cls,), {
            "parameters": cls.parameters + STABILISER_PARAMETERS, "stabiliser": True,
            "form_parameters": cls.form_parameters + STABILISER_PARAMETERS, "linear_terms": STABILISER_TERMS,
            "measured_along": staticmethod(lambda records: measured_along(records, True))})

    @classmethod
    def without_stabiliser(cls) -> type:
        """The model :meth:`with_stabiliser` was made from (this one where ih is no input)."""
        return cls.__bases__[0] if cls.stabiliser else cls

    @classmethod
    def index(cls, name: str) -> tuple[int, int]:
        """(row, column) of a parameter: the separation's own in spare columns of the CL row."""
        if name.startswith("x_"):
            return 0, cls.columns.index(name[2:])
        return super().index(name)

    @classmethod
    def start_values(cls, records: list[FlightRecord]) -> dict:
        """Start values of every parameter: the stall model fitted to the measured coefficients
        (:func:`fit_coefficients`; the linear least squares of the attached flow would be
        biased by the stall)."""
        return fit_coefficients(records, cls.hysteresis == "falling", cls.stabiliser)

    def simulate(self, D: np.ndarray, state: np.ndarray, substeps: int) -> np.ndarray:
        """All outputs (n, 8), then the separation point x, from the estimator's initial ``state``."""
        return simulate_record(D, self.model_state(state), self.ex, self.ex_from, self.ex_to, self.c, self.h, substeps,
                               self.hysteresis == "falling")

    @classmethod
    def has_sensitivities(cls) -> bool:
        """Analytic sensitivities (:mod:`.kirchhoff_sensitivities`): the model takes no extra terms."""
        return True

    def sensitivities(self, D: np.ndarray, state: np.ndarray, substeps: int) -> np.ndarray:
        """Sensitivities (n, 9, D.size + 5) of all outputs, the separation point last, by ``D``'s
        entries, row by row, and by the estimator's initial ``state``."""
        return kirchhoff_sens.simulate_sensitivities(D, self.model_state(state), self.initial_jacobian(state), self.ex,
                                                     self.ex_from, self.ex_to, self.c, self.h, substeps,
                                                     SENSITIVITY_COLUMNS, MIN_TAU1, self.hysteresis == "falling")[1]

    # The filter-error method (fem): the separation point x a state of the filter, beside the
    # rigid-body ones, linearised with them at the largest measured alpha (where the separation
    # moves: at the first sample of a stall record the flow is attached, x's row of the model
    # is empty and the gain would leave x uncorrected). Its process noise is estimated only where
    # ``process_noise`` names it; the filter's sensitivities are differences of the whole filter.
    noise_states = lon.STATES[:4] + ("x",)
    noise_by_name = ("x",)
    filter_states = lon.STATES + ("x",)
    linearised_at = "sample of the largest measured alpha (the separation point at its static value there)"

    def linearisation_state(self, D: np.ndarray, state: np.ndarray) -> np.ndarray:
        """(u, w, q, theta, h, x) at the largest measured alpha: the measured V, alpha, q, theta, h
        there (at the CG) and x at its static value for that alpha (where alpha-dot is zero), kept
        :data:`LINEARISED_X_MARGIN` inside [0, 1]."""
        x = np.empty(6)
        x[:5] = lon.initial_state(*self.stall_state, self.ex[self.stall_sample], self.c)
        x0 = static_separation(math.atan2(x[1], x[0]), D[0, A1], D[0, ASTAR])
        x[5] = min(max(x0, LINEARISED_X_MARGIN), 1.0 - LINEARISED_X_MARGIN)
        return x

    def filter(self, D, state, z, cols, bias, K, substeps: int) -> np.ndarray:
        """All outputs (n, 8), then x, predicted by the state-corrected model (:func:`filter_record`)."""
        return filter_record(D, self.model_state(state), self.ex, self.ex_from, self.ex_to, self.c, self.h, substeps,
                             np.ascontiguousarray(z, dtype=float), np.asarray(cols, dtype=np.int64),
                             np.asarray(bias, dtype=float), np.ascontiguousarray(K, dtype=float),
                             self.hysteresis == "falling")

    def _point(self, D, x):
        return linearisation_point(D, np.asarray(x, dtype=float), self.ex[self.stall_sample], self.c,
                                   self.hysteresis == "falling")

    def describe(self) -> dict:
        return {"model": "kirchhoff", "separation": "tau1 dx/dt + x = 1/2 (1 - tanh(a1 (alpha - tau2 alphadot "
                "- alpha*))); CL_alpha ((1 + sqrt(x))/2)^2; CD_sep, Cm_sep (1 - x)", "hysteresis": self.hysteresis,
                **({"stabiliser": "CL_ih ih, Cm_ih ih (ih an input)"} if self.stabiliser else {})}



@register_state_model
class KirchhoffState(StateModel):
    """``[state.x] kind = "kirchhoff"`` in a model file (or ``model = "kirchhoff"``): the
    separation point x, its parameters a1, alpha_star, tau1, tau2 (start values from the
    table, else the stall model fitted to the measured coefficients); the axis model it builds
    also estimates CD_sep and Cm_sep. It takes the contract's terms only (a term left out is
    zero): its simulation is its own. ``hysteresis = "falling"`` in the table: tau2 acts only
    while alpha falls (:data:`HYSTERESIS`)."""

    kind = "kirchhoff"
    parameters = SEPARATION_PARAMETERS
    defaults = {p: DEFAULTS[f"x_{p}"] for p in SEPARATION_PARAMETERS}

    def __init__(self, name: str, table: dict):
        table = dict(table)
        self.hysteresis = table.pop("hysteresis", "both")
        if self.hysteresis not in HYSTERESIS:
            raise FlightIDError(f"state '{name}' (kirchhoff): hysteresis must be one of {', '.join(HYSTERESIS)}, "
                                f"got {self.hysteresis!r}")
        super().__init__(name, table)
        if name != "x":
            raise FlightIDError(f"state '{name}' (kirchhoff): declare the separation point as [state.x]")
        self.given = {f"x_{p}": float(table[p]) for p in SEPARATION_PARAMETERS if p in table}

    def axis_model(self, base: type) -> type:
        if base.name != "longitudinal":
            raise FlightIDError("the kirchhoff state belongs to a longitudinal model (axis = \"longitudinal\")")
        if len(base.T):
            raise FlightIDError("the kirchhoff stall model takes the contract's terms only, not extra terms")
        own = tuple(p for p in base.parameters if p in LONGITUDINAL_PARAMETERS)
        given, falling = self.given, self.hysteresis == "falling"
        return type("KirchhoffLongitudinalAxis", (KirchhoffAxis,), {
            "spec": base.spec, "parameters": own + KIRCHHOFF_PARAMETERS[len(LONGITUDINAL_PARAMETERS):],
            "hysteresis": self.hysteresis,
            "start_values": classmethod(lambda cls, records: {**fit_coefficients(records, falling, cls.stabiliser),
                                                                     **given})})
