"""The output-error method's lateral-directional model: state equations, sensor outputs, RK4.

The physics is that of :func:`flightid.simulation.lateral.lateral_rates` (the side-force,
rolling and yawing equations with the inertia coupling Ixz, the linear derivative model of
CONVENTIONS.md with half-span normalisation), extended for real data:

* the longitudinal variables u, w, q, theta and the density come from the record, sample by
  sample (time-varying, interpolated linearly between samples), instead of a frozen trim;
* the gyroscopic terms in q of the moment equations, and optionally the full Euler kinematics
  ``phidot = p + tan(theta) (q sin(phi) + r cos(phi))`` (``euler=False`` gives the paper's
  eq. 1d ``phidot = p``, the project's 3-DOF simulator);
* the moments of the derivative model are about the sidecar's moment reference point P and
  are transferred to the CG for the equations of motion, ``M_cg = M_P + r_P x F`` (the
  inverse of ``coefficients.py``'s ``M_P = M_cg - r_P x F``); F_x, F_z are the measured
  specific forces times the mass, F_y the model's side force;
* outputs at the sensors: sideslip at the flow-angle sensor (``v + r x_f - p z_f`` etc.),
  lateral specific force at the accelerometer (lever-arm terms), pdot and rdot.

With q = 0, a CG moment reference, sensors at the CG and ``euler=False`` the state rates are
those of ``lateral_rates`` exactly (the tests check it). Everything hot is numba-compiled.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..units import G0
from ..errors import FlightIDError
from ..kinematics import angular_accelerations, rates, transfer_to_cg
from ..records import FlightRecord
from .terms import NO_TERMS, ROWS, mach_at_density, term_sum

#: Model output channels, in the column order of :func:`simulate_record`.
OUTPUTS = ("beta", "p", "r", "phi", "ay", "pdot", "rdot")
#: The integrated states.
STATES = ("v", "p", "r", "phi")
#: Columns of the exogenous table: the measured inputs and the record's longitudinal variables.
EXOGENOUS = ("da", "dr", "u", "w", "q", "cos_theta", "tan_theta", "rho", "fx_m", "fz_m")
NEX = len(EXOGENOUS)
#: Values of the ``kinematics`` option (docs/CONVENTIONS.md, glossary): Euler kinematics ``phidot = p +
#: tan(theta) (q sin(phi) + r cos(phi))`` unless the record is the decoupled 3-DOF model's
#: ("auto"), always Euler ("euler"), or the paper's ``phidot = p`` ("decoupled").
KINEMATICS = ("auto", "euler", "decoupled")
#: Layout of the constants vector.
CONSTANTS = ("mass", "Ix", "Iy", "Iz", "Ixz", "S", "s", "xP", "yP", "zP", "xa", "ya", "za", "xf", "yf", "zf")
#: The column of D's first extra term and the first sample, as numpy integers (see :data:`.terms.ROWS`).
_FIRST_TERM, _FIRST_SAMPLE = np.int64(6), np.int64(0)


@njit(cache=True)
def model_rates(v, p, r, phi, da, dr, u, w, q, cth, tth, rho, fxm, fzm, D, c, euler, T=NO_TERMS):
    """vdot, pdot, rdot, phidot and the side force per unit mass Y/m.

    ``D`` is the (3, 6 + k) derivative matrix (rows Cy, Cl, Cn; columns 0, beta, p, r, da, dr,
    then one per extra term of the term table ``T``, :mod:`.terms`; none by default),
    ``c`` the constants (:data:`CONSTANTS`), ``cth``/``tth`` cos and tan of the pitch attitude,
    ``fxm``/``fzm`` the measured specific forces at the CG.
    """
    mass, Ix, Iy, Iz, Ixz, S, s = c[0], c[1], c[2], c[3], c[4], c[5], c[6]
    V = math.sqrt(u * u + v * v + w * w)
    beta = math.asin(v / V)
    qS = 0.5 * rho * V * V * S
    x2 = p * s / V
    x3 = r * s / V
    Cy = D[0, 0] + D[0, 1] * beta + D[0, 2] * x2 + D[0, 3] * x3 + D[0, 4] * da + D[0, 5] * dr
    Cl = D[1, 0] + D[1, 1] * beta + D[1, 2] * x2 + D[1, 3] * x3 + D[1, 4] * da + D[1, 5] * dr
    Cn = D[2, 0] + D[2, 1] * beta + D[2, 2] * x2 + D[2, 3] * x3 + D[2, 4] * da + D[2, 5] * dr
    if T.shape[0] > 0:
        z = (beta, x2, x3, da, dr, math.atan2(w, u), mach_at_density(V, rho), 0.0)
        Cy += term_sum(D, ROWS[0], _FIRST_TERM, T, z)
        Cl += term_sum(D, ROWS[1], _FIRST_TERM, T, z)
        Cn += term_sum(D, ROWS[2], _FIRST_TERM, T, z)
    Y = qS * Cy
    # moments about the CG from those about the reference point: M_cg = M_P + r_P x F
    L = qS * s * Cl + c[8] * mass * fzm - c[9] * Y
    N = qS * s * Cn + c[7] * Y - c[8] * mass * fxm
    Lg = L + (Iy - Iz) * q * r + Ixz * p * q
    Ng = N + (Ix - Iy) * p * q - Ixz * q * r
    det = Ix * Iz - Ixz * Ixz
    pdot = (Iz * Lg + Ixz * Ng) / det
    rdot = (Ix * Ng + Ixz * Lg) / det
    vdot = -r * u + p * w + G0 * cth * math.sin(phi) + Y / mass
    if euler:
        phidot = p + tth * (q * math.sin(phi) + r * math.cos(phi))
    else:
        phidot = p
    return vdot, pdot, rdot, phidot, Y / mass


@njit(cache=True)
def _outputs_at(v, p, r, phi, ex, i, D, c, euler, out, T=NO_TERMS):
    """Write the seven outputs of the state (v, p, r, phi) at sample ``i`` into ``out[i]``."""
    u, w, q = ex[i, 2], ex[i, 3], ex[i, 4]
    vdot, pdot, rdot, phidot, ym = model_rates(v, p, r, phi, ex[i, 0], ex[i, 1], u, w, q, ex[i, 5], ex[i, 6],
                                               ex[i, 7], ex[i, 8], ex[i, 9], D, c, euler, T)
    xa, ya, za, xf, yf, zf = c[10], c[11], c[12], c[13], c[14], c[15]
    # flow-angle sensor: air velocity at the sensor, u_s = u + omega x r_f
    us = u + q * zf - r * yf
    vs = v + r * xf - p * zf
    ws = w + p * yf - q * xf
    out[i, 0] = math.asin(vs / math.sqrt(us * us + vs * vs + ws * ws))
    out[i, 1] = p
    out[i, 2] = r
    out[i, 3] = phi
    # accelerometer: a_s = a_cg + omegadot x r_a + omega x (omega x r_a), y component
    out[i, 4] = ym + rdot * xa - pdot * za + q * (p * xa + q * ya + r * za) - ya * (p * p + q * q + r * r)
    out[i, 5] = pdot
    out[i, 6] = rdot


@njit(cache=True)
def _rates_at(v, p, r, phi, e, D, c, euler, T=NO_TERMS):
    vdot, pdot, rdot, phidot, _ = model_rates(v, p, r, phi, e[0], e[1], e[2], e[3], e[4], e[5], e[6], e[7], e[8],
                                              e[9], D, c, euler, T)
    return vdot, pdot, rdot, phidot


@njit(cache=True)
def exogenous_between(ex_from, ex_to, i, j, substeps, e0, em, e1):
    """The exogenous variables at the start, middle and end of RK4 step ``j`` (of ``substeps``)
    between samples i and i + 1, linear from ``ex_from[i]`` to ``ex_to[i + 1]``, into ``e0``,
    ``em``, ``e1``. Both are the exogenous table itself for linear interpolation between
    samples; :func:`held_tables` gives them for inputs held between samples."""
    f0 = j / substeps
    f1 = (j + 1.0) / substeps
    fm = 0.5 * (f0 + f1)
    for m in range(ex_from.shape[1]):
        a, b = ex_from[i, m], ex_to[i + 1, m]
        e0[m] = a + f0 * (b - a)
        em[m] = a + fm * (b - a)
        e1[m] = a + f1 * (b - a)


#: How the inputs run between samples (``OutputError(input_hold=)``): "linear" interpolation;
#: "previous", each sample's value held until the next sample (a zero-order hold: a step at a
#: sample instant, first read at that sample); "next", each sample's value held since the one
#: before (a step just after a sample, first read at the next).
INPUT_HOLDS = ("linear", "previous", "next")


def held_tables(ex: np.ndarray, columns, hold: str) -> tuple[np.ndarray, np.ndarray]:
    """(ex_from, ex_to) of :func:`exogenous_between` for the exogenous table ``ex`` with the
    ``columns`` (indices, the control inputs) run between samples as ``hold`` says
    (:data:`INPUT_HOLDS`); the other columns stay linear."""
    if hold == "linear" or not len(columns):
        return ex, ex
    ex_from, ex_to = ex.copy(), ex.copy()
    cols = list(columns)
    if hold == "previous":
        ex_to[1:, cols] = ex[:-1, cols]
    else:
        ex_from[:-1, cols] = ex[1:, cols]
    return np.ascontiguousarray(ex_from), np.ascontiguousarray(ex_to)


@njit(cache=True)
def _advance(v, p, r, phi, ex_from, ex_to, i, substeps, hs, D, c, euler, e0, em, e1, T=NO_TERMS):
    """The state (v, p, r, phi) carried by RK4 from sample i to i + 1 (``substeps`` steps of ``hs``)."""
    for j in range(substeps):
        exogenous_between(ex_from, ex_to, i, j, substeps, e0, em, e1)
        a1, b1, c1, d1 = _rates_at(v, p, r, phi, e0, D, c, euler, T)
        a2, b2, c2, d2 = _rates_at(v + 0.5 * hs * a1, p + 0.5 * hs * b1, r + 0.5 * hs * c1, phi + 0.5 * hs * d1,
                                   em, D, c, euler, T)
        a3, b3, c3, d3 = _rates_at(v + 0.5 * hs * a2, p + 0.5 * hs * b2, r + 0.5 * hs * c2, phi + 0.5 * hs * d2,
                                   em, D, c, euler, T)
        a4, b4, c4, d4 = _rates_at(v + hs * a3, p + hs * b3, r + hs * c3, phi + hs * d3, e1, D, c, euler, T)
        k = hs / 6.0
        v += k * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
        p += k * (b1 + 2.0 * b2 + 2.0 * b3 + b4)
        r += k * (c1 + 2.0 * c2 + 2.0 * c3 + c4)
        phi += k * (d1 + 2.0 * d2 + 2.0 * d3 + d4)
    return v, p, r, phi


@njit(cache=True)
def _diverged(v, p, r, phi):
    return not (abs(v) < 1e6 and abs(p) < 1e3 and abs(r) < 1e3 and abs(phi) < 1e3)


@njit(cache=True)
def simulate_record(D, x0, ex, ex_from, ex_to, c, h, euler, substeps, T=NO_TERMS):
    """Outputs (n, 7) of the model from state ``x0`` = (v, p, r, phi) over the exogenous table
    ``ex`` (n, 10) sampled every ``h`` s: RK4 with ``substeps`` steps per sample, exogenous
    variables between samples as :func:`exogenous_between` says; ``T`` the extra terms of
    :func:`model_rates`. A diverging simulation yields inf."""
    n = ex.shape[0]
    out = np.empty((n, 7))
    v, p, r, phi = x0[0], x0[1], x0[2], x0[3]
    _outputs_at(v, p, r, phi, ex, _FIRST_SAMPLE, D, c, euler, out, T)
    hs = h / substeps
    e0 = np.empty(NEX)
    em = np.empty(NEX)
    e1 = np.empty(NEX)
    for i in range(n - 1):
        v, p, r, phi = _advance(v, p, r, phi, ex_from, ex_to, i, substeps, hs, D, c, euler, e0, em, e1, T)
        if _diverged(v, p, r, phi):
            out[i + 1:, :] = np.inf  # diverged: report it instead of overflowing
            return out
        _outputs_at(v, p, r, phi, ex, i + 1, D, c, euler, out, T)
    return out


@njit(cache=True)
def filter_record(D, x0, ex, ex_from, ex_to, c, h, euler, substeps, z, cols, bias, K, T=NO_TERMS):
    """Predicted outputs (n, 7) of the model with a constant-gain state correction at every
    sample (the filter-error method): the state predicted for sample i is corrected by
    ``K`` (4, m) times the innovations ``z[i] - y[i, cols] - bias`` of the m measured outputs,
    then carried to sample i + 1 as in :func:`simulate_record`. A diverging filter yields inf."""
    n = ex.shape[0]
    out = np.empty((n, 7))
    v, p, r, phi = x0[0], x0[1], x0[2], x0[3]
    hs = h / substeps
    e0 = np.empty(NEX)
    em = np.empty(NEX)
    e1 = np.empty(NEX)
    dx = np.empty(4)
    for i in range(n):
        _outputs_at(v, p, r, phi, ex, i, D, c, euler, out, T)
        if i == n - 1:
            break
        dx[:] = 0.0
        for j in range(cols.shape[0]):
            e = z[i, j] - out[i, cols[j]] - bias[j]
            for m in range(4):
                dx[m] += K[m, j] * e
        v, p, r, phi = _advance(v + dx[0], p + dx[1], r + dx[2], phi + dx[3], ex_from, ex_to, i, substeps, hs, D,
                                c, euler, e0, em, e1, T)
        if _diverged(v, p, r, phi):
            out[i + 1:, :] = np.inf
            return out
    return out


def linearisation_point(D, x, ex_row, c, euler, T=NO_TERMS) -> tuple[np.ndarray, np.ndarray]:
    """State rates (4) and outputs (7) of the state ``x`` = (v, p, r, phi) at one exogenous row."""
    out = np.empty((1, 7))
    _outputs_at(x[0], x[1], x[2], x[3], ex_row[None, :], 0, D, c, euler, out, T)
    return np.array(_rates_at(x[0], x[1], x[2], x[3], ex_row, D, c, euler, T)), out[0]


# ---------------------------------------------------------------------------------------------
# What a record gives the model
# ---------------------------------------------------------------------------------------------
def uses_euler_kinematics(record: FlightRecord, kinematics: str = "auto") -> bool:
    """Euler kinematics (real flight) unless asked otherwise or the record comes from the paper's
    decoupled 3-DOF model (``phidot = p``), which the sidecar says in ``kinematics`` or ``source``."""
    if kinematics == "euler":
        return True
    if kinematics == "decoupled":
        return False
    if kinematics != "auto":
        raise FlightIDError(f"kinematics must be 'auto', 'euler' or 'decoupled', got '{kinematics}'")
    declared = str(record.meta.get("kinematics", "")).lower()
    if declared:
        return not declared.startswith("decoupled")
    return not str(record.meta.get("source", "")).startswith("flightid 3-DOF lateral model")


def constants_vector(record: FlightRecord) -> np.ndarray:
    ac = record.aircraft
    return np.array([ac.mass, ac.Ix, ac.Iy, ac.Iz, ac.Ixz, ac.S, ac.s, *ac.moment_reference,
                     *record.sensor_position("accel_position"), *record.sensor_position("flow_position")],
                    dtype=float)


def exogenous_table(record: FlightRecord) -> tuple[np.ndarray, list[str]]:
    """(n, 10) table of :data:`EXOGENOUS` from the record, and the assumptions made for missing channels.

    u and w follow from the measured V, alpha and beta (u = V cos(alpha) cos(beta) etc. at the
    flow sensor, transferred to the CG with the measured rates), the
    density from rho (or 2 qbar / V^2), F_x/m and F_z/m from the accelerometers transferred to
    the CG (0 and -g where absent).
    """
    notes = []
    n = len(record)
    V = record["V"]
    beta = record["beta"]
    if record.has("alpha"):
        alpha = record["alpha"]
    else:
        alpha = np.zeros(n)
        notes.append("no alpha channel: angle of attack taken as 0 (w = 0)")
    if record.has("theta"):
        theta = record["theta"]
    else:
        theta = alpha.copy()
        notes.append("no theta channel: pitch attitude taken equal to alpha (level flight)")
    q = record["q"] if record.has("q") else np.zeros(n)
    rho = record["rho"]
    p, qq, r = rates(record)
    # V, alpha, beta are measured at the flow sensor: the CG's u and w are the air velocity
    # there minus omega x r_f
    xf, yf, zf = record.sensor_position("flow_position")
    u = V * np.cos(alpha) * np.cos(beta) - (qq * zf - r * yf)
    w = V * np.sin(alpha) * np.cos(beta) - (p * yf - qq * xf)
    pdot, qdot, rdot = angular_accelerations(record)
    ax = record["ax"] if record.has("ax") else np.zeros(n)
    az = record["az"] if record.has("az") else np.full(n, -G0)
    ay = record["ay"] if record.has("ay") else np.zeros(n)
    a_cg = transfer_to_cg(np.column_stack([ax, ay, az]), np.column_stack([p, qq, r]),
                          np.column_stack([pdot, qdot, rdot]), record.sensor_position("accel_position"))
    ex = np.column_stack([record["da"], record["dr"], u, w, q, np.cos(theta), np.tan(theta), rho,
                          a_cg[:, 0], a_cg[:, 2]])
    return np.ascontiguousarray(ex, dtype=float), notes


def initial_state(beta0: float, p0: float, r0: float, phi0: float, ex_row: np.ndarray) -> np.ndarray:
    """State (v, p, r, phi) at the first sample from sideslip and rates: v = sqrt(u^2+w^2) tan(beta)."""
    return np.array([math.hypot(ex_row[2], ex_row[3]) * math.tan(beta0), p0, r0, phi0])
