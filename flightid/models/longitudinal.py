"""The output-error method's longitudinal model: state equations, sensor outputs, RK4.

The rigid-body equations of the symmetric motion in body axes, with the lift, drag and
pitching-moment model of CONVENTIONS.md "Longitudinal" (stability axes, ``qhat = q cbar/(2V)``):

* ``udot = r v - q w - g sin(theta) + (X + Tx)/m``, ``wdot = q u - p v + g cos(theta) cos(phi)
  + (Z + Tz)/m``, with ``X = qbar S (CL sin(alpha) - CD cos(alpha))`` and ``Z = -qbar S
  (CL cos(alpha) + CD sin(alpha))`` (the inverse of ``coefficients.py``'s CL, CD);
* ``Iy qdot = M + (Iz - Ix) p r + Ixz (r^2 - p^2)``, M about the CG: the derivative model's
  moment about the sidecar's moment reference point P transferred, ``M_cg = M_P + (r_P x F)_y``,
  plus the thrust's ``z_T Tx - x_T Tz`` (``engines.thrust_position``, ``thrust_inclination``);
* ``thetadot = q cos(phi) - r sin(phi)``, ``hdot = u sin(theta) - v sin(phi) cos(theta)
  - w cos(phi) cos(theta)``.

The states are integrated as u, w, q, theta, h (the estimator speaks V, alpha, q, theta, h at
the flow sensor: :func:`initial_state` converts). The lateral motion (v, p, r, phi, pdot, rdot),
the elevator, the thrust and the density come from the record sample by sample (interpolated
linearly between samples), zero where the record has no lateral channels -- as the lateral
model takes the longitudinal motion from the record. Gravity is the record's: WGS84 normal
gravity at the sidecar's latitude and the record's mean height, standard gravity where the
sidecar gives no latitude. Outputs at the sensors: V and alpha at the flow sensor (air
velocity ``(u, v, w) + omega x r_f``), ax and az at the accelerometer (lever-arm terms), q,
theta, qdot, h. Everything hot is numba-compiled.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..errors import FlightIDError
from ..kinematics import angular_accelerations, rates, thrust_line
from ..records import FlightRecord
from ..records.gravity import gravity_of
from .lateral import exogenous_between
from .terms import NO_TERMS, ROWS, mach_at_density, term_sum

#: Model output channels, in the column order of :func:`simulate_record`.
OUTPUTS = ("V", "alpha", "q", "theta", "ax", "az", "qdot", "h")
#: The integrated states.
STATES = ("u", "w", "q", "theta", "h")
#: Columns of the exogenous table: the measured inputs and the record's lateral motion.
EXOGENOUS = ("de", "thrust", "v", "p", "r", "phi", "pdot", "rdot", "rho")
NEX = len(EXOGENOUS)
#: Columns of the derivative matrix (rows CL, CD, Cm): the contract's regressors (q means
#: q cbar/(2V), alpha2 alpha^2) and Cm's optional alphadot cbar/(2V).
DERIVATIVE_COLUMNS = ("0", "alpha", "alpha2", "q", "de", "alphadot")
#: Layout of the constants vector.
#: No hidden layer: ``NW`` of shape (3, 0, 5), the linear model (see :func:`model_rates`).
NO_HIDDEN = np.zeros((3, 0, 5))
#: The first sample as a numpy integer (see :data:`.terms.ROWS`).
_FIRST_SAMPLE = np.int64(0)
CONSTANTS = ("mass", "Ix", "Iy", "Iz", "Ixz", "S", "cbar", "xP", "yP", "zP", "xa", "ya", "za", "xf", "yf", "zf",
             "xT", "zT", "cos_i", "sin_i", "g")


@njit(cache=True)
def hidden_term(NW, row, x0, x1, x2):
    """The hidden layer of coefficient ``row``: ``sum_k NW[row, k, 4] tanh(NW[row, k, :3] . x +
    NW[row, k, 3])`` (zero with no neurons)."""
    out = 0.0
    for k in range(NW.shape[1]):
        out += NW[row, k, 4] * math.tanh(NW[row, k, 0] * x0 + NW[row, k, 1] * x1 + NW[row, k, 2] * x2
                                         + NW[row, k, 3])
    return out


@njit(cache=True)
def model_rates(u, w, q, theta, de, T, v, p, r, phi, rho, D, c, NW=NO_HIDDEN, terms=NO_TERMS):
    """udot, wdot, qdot, thetadot, hdot and the specific force (X + Tx)/m, (Z + Tz)/m at the CG.

    ``D`` is the (3, 6) derivative matrix (rows CL, CD, Cm; columns :data:`DERIVATIVE_COLUMNS`),
    ``c`` the constants (:data:`CONSTANTS`), ``T`` the thrust (N). ``NW`` (3, H, 5) adds a
    hidden layer of H tanh neurons to each coefficient (the Delta method's network trained by
    output error): per neuron the weights on the physical inputs (alpha, q cbar/(2V), de for
    CL and Cm; alpha, alpha^2, de for CD), the bias and the output weight. With H = 0 (the
    default) the model is the linear one, to the bit. ``terms`` is the term table of extra terms
    (:mod:`.terms`: variables alpha, q cbar/(2V), de, beta, Mach), their parameters in the columns of
    ``D`` after :data:`DERIVATIVE_COLUMNS`; none by default.
    """
    mass, Ix, Iy, Iz, Ixz, S, cbar, g = c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[20]
    V = math.sqrt(u * u + v * v + w * w)
    alpha = math.atan2(w, u)
    qS = 0.5 * rho * V * V * S
    qh = q * cbar / (2.0 * V)
    a2 = alpha * alpha
    CL = D[0, 0] + D[0, 1] * alpha + D[0, 2] * a2 + D[0, 3] * qh + D[0, 4] * de
    CD = D[1, 0] + D[1, 1] * alpha + D[1, 2] * a2 + D[1, 3] * qh + D[1, 4] * de
    if NW.shape[1] > 0:
        CL += hidden_term(NW, ROWS[0], alpha, qh, de)
        CD += hidden_term(NW, ROWS[1], alpha, a2, de)
    nd = len(DERIVATIVE_COLUMNS)
    if terms.shape[0] > 0:
        z = (alpha, qh, de, math.asin(min(max(v / V, -1.0), 1.0)), mach_at_density(V, rho), 0.0, 0.0, 0.0)
        CL += term_sum(D, ROWS[0], nd, terms, z)
        CD += term_sum(D, ROWS[1], nd, terms, z)
    ca, sa = math.cos(alpha), math.sin(alpha)
    X = qS * (CL * sa - CD * ca)
    Z = -qS * (CL * ca + CD * sa)
    Tx, Tz = T * c[18], -T * c[19]
    fx, fz = (X + Tx) / mass, (Z + Tz) / mass
    cth, sth = math.cos(theta), math.sin(theta)
    cph, sph = math.cos(phi), math.sin(phi)
    udot = r * v - q * w - g * sth + fx
    wdot = q * u - p * v + g * cth * cph + fz
    # Cm's alphadot term: alpha = atan(w/u) changes as (u wdot - w udot)/(u^2 + w^2)
    adh = (u * wdot - w * udot) / (u * u + w * w) * cbar / (2.0 * V)
    Cm = D[2, 0] + D[2, 1] * alpha + D[2, 2] * a2 + D[2, 3] * qh + D[2, 4] * de + D[2, 5] * adh
    if NW.shape[1] > 0:
        Cm += hidden_term(NW, ROWS[2], alpha, qh, de)
    if terms.shape[0] > 0:
        Cm += term_sum(D, ROWS[2], nd, terms, (alpha, qh, de, math.asin(min(max(v / V, -1.0), 1.0)), mach_at_density(V, rho),
                                         0.0, 0.0, 0.0))
    # about the CG: M_cg = M_P + (r_P x F)_y, and the thrust's moment z_T Tx - x_T Tz
    M = qS * cbar * Cm + c[9] * X - c[7] * Z + c[17] * Tx - c[16] * Tz
    qdot = (M + (Iz - Ix) * p * r + Ixz * (r * r - p * p)) / Iy
    thetadot = q * cph - r * sph
    hdot = u * sth - v * sph * cth - w * cph * cth
    return udot, wdot, qdot, thetadot, hdot, fx, fz


@njit(cache=True)
def _outputs_at(x, ex, i, D, c, out, NW=NO_HIDDEN, terms=NO_TERMS):
    """Write the eight outputs of the state ``x`` = (u, w, q, theta, h) at sample ``i`` into ``out[i]``."""
    u, w, q, theta = x[0], x[1], x[2], x[3]
    de, T, v, p, r, phi, pdot, rdot, rho = ex[i, 0], ex[i, 1], ex[i, 2], ex[i, 3], ex[i, 4], ex[i, 5], ex[i, 6], \
        ex[i, 7], ex[i, 8]
    _, _, qdot, _, _, fx, fz = model_rates(u, w, q, theta, de, T, v, p, r, phi, rho, D, c, NW, terms)
    xa, ya, za, xf, yf, zf = c[10], c[11], c[12], c[13], c[14], c[15]
    # flow sensor: air velocity at the sensor, u_s = u + omega x r_f
    us = u + q * zf - r * yf
    vs = v + r * xf - p * zf
    ws = w + p * yf - q * xf
    out[i, 0] = math.sqrt(us * us + vs * vs + ws * ws)
    out[i, 1] = math.atan2(ws, us)
    out[i, 2] = q
    out[i, 3] = theta
    # accelerometer: a_s = a_cg + omegadot x r_a + omega x (omega x r_a), x and z components
    wr = p * xa + q * ya + r * za
    w2 = p * p + q * q + r * r
    out[i, 4] = fx + qdot * za - rdot * ya + p * wr - xa * w2
    out[i, 5] = fz + pdot * ya - qdot * xa + r * wr - za * w2
    out[i, 6] = qdot
    out[i, 7] = x[4]


@njit(cache=True)
def _rates_at(x, e, D, c, dx, NW=NO_HIDDEN, terms=NO_TERMS):
    udot, wdot, qdot, thetadot, hdot, _, _ = model_rates(x[0], x[1], x[2], x[3], e[0], e[1], e[2], e[3], e[4],
                                                         e[5], e[8], D, c, NW, terms)
    dx[0], dx[1], dx[2], dx[3], dx[4] = udot, wdot, qdot, thetadot, hdot


@njit(cache=True)
def _advance(x, ex_from, ex_to, i, substeps, hs, D, c, e0, em, e1, k1, k2, k3, k4, xt, NW=NO_HIDDEN, terms=NO_TERMS):
    """The state ``x`` (u, w, q, theta, h) carried by RK4 from sample i to i + 1, in place
    (``substeps`` steps of ``hs``; the other arrays are work space)."""
    for j in range(substeps):
        exogenous_between(ex_from, ex_to, i, j, substeps, e0, em, e1)
        _rates_at(x, e0, D, c, k1, NW, terms)
        for m in range(5):
            xt[m] = x[m] + 0.5 * hs * k1[m]
        _rates_at(xt, em, D, c, k2, NW, terms)
        for m in range(5):
            xt[m] = x[m] + 0.5 * hs * k2[m]
        _rates_at(xt, em, D, c, k3, NW, terms)
        for m in range(5):
            xt[m] = x[m] + hs * k3[m]
        _rates_at(xt, e1, D, c, k4, NW, terms)
        for m in range(5):
            x[m] += hs / 6.0 * (k1[m] + 2.0 * k2[m] + 2.0 * k3[m] + k4[m])


@njit(cache=True)
def _diverged(x):
    """Diverged, or flying backwards."""
    return not (0.0 < x[0] < 1e4 and abs(x[1]) < 1e4 and abs(x[2]) < 1e3 and abs(x[3]) < 1e3 and abs(x[4]) < 1e6)


@njit(cache=True)
def simulate_record(D, x0, ex, ex_from, ex_to, c, h, substeps, NW=NO_HIDDEN, terms=NO_TERMS):
    """Outputs (n, 8) of the model from state ``x0`` = (u, w, q, theta, h) over the exogenous
    table ``ex`` (n, 9) sampled every ``h`` s: RK4 with ``substeps`` steps per sample, exogenous
    variables between samples as :func:`.lateral.exogenous_between` says; ``NW`` the
    hidden layer and ``terms`` the extra terms of :func:`model_rates`. A diverging simulation yields inf."""
    n = ex.shape[0]
    out = np.empty((n, 8))
    x = x0.copy()
    _outputs_at(x, ex, _FIRST_SAMPLE, D, c, out, NW, terms)
    hs = h / substeps
    e0 = np.empty(NEX)
    em = np.empty(NEX)
    e1 = np.empty(NEX)
    k1, k2, k3, k4, xt = np.empty(5), np.empty(5), np.empty(5), np.empty(5), np.empty(5)
    for i in range(n - 1):
        _advance(x, ex_from, ex_to, i, substeps, hs, D, c, e0, em, e1, k1, k2, k3, k4, xt, NW, terms)
        if _diverged(x):
            out[i + 1:, :] = np.inf  # report it instead of overflowing
            return out
        _outputs_at(x, ex, i + 1, D, c, out, NW, terms)
    return out


@njit(cache=True)
def correct_state(x, K, z, y, cols, bias):
    """The state ``x`` corrected in place by the gain ``K`` (states, m) times one sample's
    innovations ``z - y[cols] - bias`` (``z``, ``bias``: the m measured outputs; ``y``: all outputs)."""
    for j in range(cols.shape[0]):
        e = z[j] - y[cols[j]] - bias[j]
        for m in range(K.shape[0]):
            x[m] += K[m, j] * e


@njit(cache=True)
def filter_record(D, x0, ex, ex_from, ex_to, c, h, substeps, z, cols, bias, K, NW=NO_HIDDEN, terms=NO_TERMS):
    """Predicted outputs (n, 8) of the model with a constant-gain state correction at every
    sample (the filter-error method): the state predicted for sample i is corrected by
    ``K`` (5, m) times the innovations ``z[i] - y[i, cols] - bias`` of the m measured outputs,
    then carried to sample i + 1 as in :func:`simulate_record`. A diverging filter yields inf."""
    n = ex.shape[0]
    out = np.empty((n, 8))
    x = x0.copy()
    hs = h / substeps
    e0 = np.empty(NEX)
    em = np.empty(NEX)
    e1 = np.empty(NEX)
    k1, k2, k3, k4, xt = np.empty(5), np.empty(5), np.empty(5), np.empty(5), np.empty(5)
    for i in range(n):
        _outputs_at(x, ex, i, D, c, out, NW, terms)
        if i == n - 1:
            break
        correct_state(x, K, z[i], out[i], cols, bias)
        _advance(x, ex_from, ex_to, i, substeps, hs, D, c, e0, em, e1, k1, k2, k3, k4, xt, NW, terms)
        if _diverged(x):
            out[i + 1:, :] = np.inf
            return out
    return out


def linearisation_point(D, x, ex_row, c, NW=NO_HIDDEN, terms=NO_TERMS) -> tuple[np.ndarray, np.ndarray]:
    """State rates (5) and outputs (8) of the state ``x`` = (u, w, q, theta, h) at one exogenous row."""
    out = np.empty((1, 8))
    dx = np.empty(5)
    _outputs_at(np.asarray(x, dtype=float), ex_row[None, :], 0, D, c, out, NW, terms)
    _rates_at(np.asarray(x, dtype=float), ex_row, D, c, dx, NW, terms)
    return dx, out[0]


# ---------------------------------------------------------------------------------------------
# What a record gives the model
# ---------------------------------------------------------------------------------------------
def constants_vector(record: FlightRecord) -> np.ndarray:
    """:data:`CONSTANTS` of the record (the mean chord is required); g is the flight-path
    reconstruction's WGS84 normal gravity of the record (:func:`~flightid.records.gravity.gravity_of`)."""
    ac = record.aircraft
    if not np.isfinite(ac.cbar):
        raise FlightIDError(f"{record.name}: the longitudinal model needs the mean chord 'cbar' in the sidecar")
    (xT, _, zT), inclination = thrust_line(record)
    return np.array([ac.mass, ac.Ix, ac.Iy, ac.Iz, ac.Ixz, ac.S, ac.cbar, *ac.moment_reference,
                     *record.sensor_position("accel_position"), *record.sensor_position("flow_position"),
                     xT, zT, math.cos(inclination), math.sin(inclination), gravity_of(record, "wgs84")[0]], dtype=float)


def exogenous_table(record: FlightRecord) -> tuple[np.ndarray, list[str]]:
    """(n, 9) table of :data:`EXOGENOUS` from the record, and the assumptions made for missing channels.

    v at the CG follows from the measured V and beta at the flow sensor (``V sin(beta)`` less
    the rotation's ``r x_f - p z_f``); p, r, phi and the angular accelerations are the record's
    (pdot, rdot differentiated where absent), zero for a record without lateral channels; the
    density is rho (or 2 qbar / V^2); the thrust is the ``thrust`` channel, zero where absent.
    """
    notes = []
    n = len(record)
    V = record["V"]
    p, _, r = rates(record)
    pdot, _, rdot = angular_accelerations(record)
    if record.has("beta"):
        xf, _, zf = record.sensor_position("flow_position")
        v = V * np.sin(record["beta"]) - (r * xf - p * zf)
    else:
        v = np.zeros(n)
    phi = record["phi"] if record.has("phi") else np.zeros(n)
    absent = [c for c in ("beta", "p", "r", "phi") if not record.has(c)]
    if absent:
        notes.append(f"no {', '.join(absent)} channel(s): taken as zero in the longitudinal model")
    if record.has("thrust"):
        T = record["thrust"]
    else:
        T = np.zeros(n)
        notes.append("no 'thrust' channel: thrust taken as zero in the longitudinal model")
    if not record.has("rho") and not record.has("qbar"):
        raise FlightIDError(f"{record.name}: the longitudinal model needs the density (rho) or the dynamic pressure (qbar)")
    rho = record["rho"]
    ex = np.column_stack([record["de"], T, v, p, r, phi, pdot, rdot, rho])
    return np.ascontiguousarray(ex, dtype=float), notes


def initial_state(V0: float, alpha0: float, q0: float, theta0: float, h0: float, ex_row: np.ndarray,
                  c: np.ndarray) -> np.ndarray:
    """State (u, w, q, theta, h) at the CG from the airspeed and angle of attack at the flow
    sensor: the sensor's air velocity less omega x r_f, with the exogenous v, p, r."""
    v, p, r = ex_row[2], ex_row[3], ex_row[4]
    xf, yf, zf = c[13], c[14], c[15]
    vs = v + r * xf - p * zf
    cos_beta = math.sqrt(max(1.0 - (vs / V0) ** 2, 0.0))
    u = V0 * math.cos(alpha0) * cos_beta - (q0 * zf - r * yf)
    w = V0 * math.sin(alpha0) * cos_beta - (p * yf - q0 * xf)
    return np.array([u, w, q0, theta0, h0])


def derivative_matrix(derivatives: dict) -> np.ndarray:
    """The (3, 6) matrix of :func:`model_rates` from ``{"CL_alpha": ..., "Cm_alphadot": ...}``;
    names not given are zero, names of other coefficients (the lateral ones) ignored."""
    D = np.zeros((3, len(DERIVATIVE_COLUMNS)))
    for name, value in derivatives.items():
        coef, _, x = name.partition("_")
        if coef not in ("CL", "CD", "Cm"):
            continue
        if x not in DERIVATIVE_COLUMNS:
            raise FlightIDError(f"unknown longitudinal derivative '{name}' (columns: {', '.join(DERIVATIVE_COLUMNS)})")
        D[("CL", "CD", "Cm").index(coef), DERIVATIVE_COLUMNS.index(x)] = float(value)
    return D
