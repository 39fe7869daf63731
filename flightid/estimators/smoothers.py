"""Kinematic smoothers: the measured motion channels of a record smoothed jointly under the exact
kinematic relations between them, and nothing else (no aerodynamics), and the regressor and
coefficient tables of the refined Delta method built from them.

The lateral smoother (:func:`kinematic_smoother`) ties beta, p, r, phi, psi and pdot, rdot, ay
together, the longitudinal one (:func:`longitudinal_smoother`) alpha, q, theta and qdot, ax, az;
both solve one sparse least-squares problem (:func:`constrained_smoother`). Below a pair's
crossover frequency the derivative comes mostly from differentiating the state, above it the
state from integrating the derivative; the relations pass every true signal undistorted (no
smoothing lag, no rounding of the steps a control puts into pdot), only noise is traded.
:func:`denoised_tables` applies them (or a plain Savitzky-Golay or spline smoothing) to one
record's regressor and coefficient tables.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

from ..coefficients import coefficient_table, regressor_table
from ..errors import FlightIDError
from ..kinematics import angular_accelerations, control_steps, rates, smooth_derivative, transfer_to_cg
from ..records import FlightRecord
from ..statistics import white_noise_std
from ..units import G0

#: Roll kinematics of the lateral smoother: "best-fit" smooths with both relations and keeps the
#: one that fits the measurements better (the lower chi-square), "euler" (phi' = p + tan(theta)
#: (q sin(phi) + r cos(phi))), "decoupled" (phi' = p, the paper's 3-DOF model).
SMOOTHER_KINEMATICS = ("best-fit", "euler", "decoupled")
#: How the refined Delta method smooths a record (:func:`denoised_tables`).
SMOOTHING = ("auto", "savgol", "spline", "none")
#: Regressors that are measured (noisy) motion variables and may be smoothed.
MOTION_REGRESSORS = ("beta", "p", "r")
#: Savitzky-Golay window for the regressor smoothing: short beside the Dutch roll and roll
#: mode, long enough to cut white noise variance about fourfold at 25 Hz.
SMOOTHING_WINDOW_S = 0.4
#: White noise (std) above this fraction of a channel's amplitude counts as measurable.
NOISE_THRESHOLD = 0.005
#: The smoothers trust no channel better than this fraction of its amplitude
#: (:func:`floored_noise`).
RELATIVE_NOISE_FLOOR = 1e-3
#: Chi-square per relation sample above which the record's channels are reported as
#: inconsistent with the kinematics (white noise alone gives about 1; sensor biases, scale
#: errors and delays far more).
INCONSISTENCY = 3.0
#: The sideslip choices of the lateral smoother: "kinematic" (the default) always imposes the
#: sideslip relation, "auto" keeps it where the vane's beta obeys it, "measured" never.
SIDESLIP = ("kinematic", "auto", "measured")
#: Largest chi-square per relation sample the sideslip relation adds for ``sideslip="auto"`` to
#: keep it: in calm air it adds about 1 (white noise); in turbulence the air-relative beta moves
#: with the gusts, which no ay, p, r explain, and a vane delay or bias raises it too.
SIDESLIP_CONSISTENCY = 3.0
#: Chi-square per relation row that leaving the intervals of held-input steps out of the
#: relations must save for them to be left out (:func:`_step_choice`): where the simulator
#: interpolates its inputs between samples leaving them out saves about as much as any row;
#: where it holds them (steps at sample instants) each such row carries far more.
STEP_CONSISTENCY = 3.0
#: Constraint weight relative to the noise of the derivative it stands for: the relations are
#: exact kinematics, held to 1 % of the measurement noise (softer would let noise through,
#: harder only costs conditioning).
CONSTRAINT_STIFFNESS = 100.0


# ---------------------------------------------------------------------------------------------
# The constrained least-squares smoother
# ---------------------------------------------------------------------------------------------
def constrained_smoother(measured: dict, noise: dict, relations: list, dt: float, breaks=()) -> tuple[dict, float]:
    """Least-squares estimate of the true time histories of the channels in ``measured`` (each
    weighted by the inverse of its white-noise std in ``noise``) subject to the linear relations
    ``x' = sum_k c_k(t) y_k + u(t)``, each in its trapezoidal form ``(x[i+1] - x[i]) / dt =
    (f[i] + f[i+1]) / 2`` (exact for a derivative linear between samples) and weighted
    ``CONSTRAINT_STIFFNESS`` times harder than the noise of its right-hand side. ``relations``:
    (x, [(y, c_array)], u_array or None). ``breaks``: sample indices k where a held control
    input steps between samples k - 1 and k (:func:`~flightid.kinematics.control_steps`): the
    accelerations step somewhere in that interval, no trapezoid holds across it, and the
    relations leave it out. One sparse normal-equation solve. Returns the
    smoothed channels and the weighted residual sum of squares (a chi-square: twice the
    negative log-likelihood up to a constant, for comparing relations on the same data)."""
    import scipy.sparse as sparse  # deferred: scipy.sparse is slow to import; only the kinematic smoother needs it
    from scipy.sparse.linalg import spsolve

    used = sorted(measured)
    n = len(measured[used[0]])
    index = {c: k for k, c in enumerate(used)}
    sigma = {c: max(float(noise[c]), 1e-12) for c in used}
    rows, cols, vals, rhs = [], [], [], []
    row = 0
    for c in used:  # the measurements
        rows.append(np.arange(row, row + n))
        cols.append(np.arange(index[c] * n, index[c] * n + n))
        vals.append(np.full(n, 1.0 / sigma[c]))
        rhs.append(np.asarray(measured[c], dtype=float) / sigma[c])
        row += n
    row = _relation_rows(relations, sigma, index, n, dt, breaks, row, (rows, cols, vals, rhs))
    b = np.concatenate(rhs)
    M = sparse.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                          shape=(row, len(used) * n))
    solution = spsolve((M.T @ M).tocsc(), M.T @ b)
    cost = float(np.sum((M @ solution - b) ** 2))
    return {c: solution[index[c] * n:(index[c] + 1) * n] for c in used}, cost


def _relation_rows(relations: list, sigma: dict, index: dict, n: int, dt: float, breaks, row: int, out) -> int:
    """Appends the trapezoidal rows of ``relations`` to ``out`` = (rows, cols, vals, rhs) from
    ``row`` on (see :func:`constrained_smoother`); returns the next free row."""
    rows, cols, vals, rhs = out
    i = np.arange(n - 1)
    held = np.ones(n - 1)
    held[[k - 1 for k in breaks if 0 < k < n]] = 0.0
    for x, terms, u in relations:
        s_rhs = math.sqrt(sum((float(np.mean(np.abs(c))) * sigma[y]) ** 2 for y, c in terms))
        w = CONSTRAINT_STIFFNESS / max(s_rhs, 1e-12) * held
        r = row + i
        rows += [r, r]
        cols += [index[x] * n + i + 1, index[x] * n + i]
        vals += [w / dt, -w / dt]
        for y, c in terms:
            rows += [r, r]
            cols += [index[y] * n + i, index[y] * n + i + 1]
            vals += [-0.5 * w * c[:-1], -0.5 * w * c[1:]]
        rhs.append(0.5 * w * (u[:-1] + u[1:]) if u is not None else np.zeros(n - 1))
        row += n - 1
    return row


# ---------------------------------------------------------------------------------------------
# The lateral smoother
# ---------------------------------------------------------------------------------------------
def kinematic_smoother(record: FlightRecord, beta: np.ndarray, ay_cg: np.ndarray, noise: dict,
                       kinematics: str = "best-fit", sideslip: str = "kinematic") -> dict:
    """Joint smoothing of beta, p, r, phi, psi and pdot, rdot, ay under the exact kinematic
    relations between them, and nothing else (no aerodynamics):

        p' = pdot,  r' = rdot,  phi' = p + k tan(theta) (q sin(phi) + r cos(phi)),
        psi' = (q sin(phi) + r cos(phi)) / cos(theta),
        beta' = (ay + g cos(theta) sin(phi)) / (V cos(beta)) + p sin(alpha) - r cos(alpha)

    (:func:`constrained_smoother`; q, alpha, theta, V as recorded and taken as known, q = 0
    where the record has none; the sideslip relation linearised about the measured phi and
    beta, for constant V). Roll kinematics (``kinematics``, :data:`SMOOTHER_KINEMATICS`): k = 1
    ("euler") is a real aircraft's, k = 0 ("decoupled") the paper's decoupled 3-DOF model's;
    imposing the wrong one distorts the smoothed p and biases Cl_r; "best-fit" keeps the lower
    chi-square of the two (a likelihood-ratio choice). The sideslip relation holds for the
    inertial sideslip; a vane measures the air-relative one, which gusts move without any ay, p
    or r: ``sideslip`` (:data:`SIDESLIP`) says whether it is imposed (:func:`_sideslip_choice`).

    ``beta`` is the sideslip at the CG, ``ay_cg`` the CG specific force (the measured ones),
    ``noise`` each channel's white-noise std; a relation is used only where all its channels are
    measured. The heading, where recorded, enters with its own measured noise: an inertial
    heading carries most of what is known of r at low frequency. Returns the smoothed channels
    (those in at least one relation), the relations used, the roll-kinematics choice with the
    chi-square of each candidate, the sideslip and input-step choices and the chi-square per
    relation sample.
    """
    if kinematics not in SMOOTHER_KINEMATICS:
        raise FlightIDError(f"unknown kinematics '{kinematics}' (known: {', '.join(SMOOTHER_KINEMATICS)})")
    measured = lateral_channels(record, beta, ay_cg)
    candidates = _roll_candidates(record, measured, kinematics)
    sigma = floored_noise(measured, noise)
    results = {name: constrained_smoother(_relation_channels(measured, rel), sigma, rel, record.dt)
               for name, rel in candidates.items() if rel}
    if not results:
        return {"channels": {}, "relations": [], "kinematics": None}
    chosen = min(results, key=lambda k: results[k][1])
    breaks, stepped, steps_log = _step_choice(_relation_channels(measured, candidates[chosen]), sigma,
                                              candidates[chosen], results[chosen], record)
    relations, result, sideslip_log = _sideslip_choice(measured, sigma, candidates[chosen], stepped,
                                                       record.dt, sideslip, breaks)
    # chi-square per relation sample: about 1 where the channels agree with the kinematics to
    # within their white noise; far above where biases, delays or scale errors remain
    consistency = result[1] / max(1, (len(beta) - 1) * len(relations))
    return {"channels": result[0], "relations": [x + "'" for x, _, _ in relations],
            "kinematics": {"chosen": chosen, "chi_square": {k: v[1] for k, v in results.items()}},
            "sideslip": sideslip_log, "input_steps": steps_log, "chi_square_per_sample": consistency}


def lateral_channels(record: FlightRecord, beta: np.ndarray, ay_cg: np.ndarray) -> dict:
    """The channels the lateral smoother ties together, as measured: beta and ay at the CG, p, r,
    phi, pdot, rdot where recorded, the unwrapped heading psi where recorded."""
    measured = {"beta": beta, "ay": ay_cg}
    measured.update({c: record[c] for c in ("p", "r", "phi", "pdot", "rdot") if record.has(c)})
    if record.has("psi"):
        measured["psi"] = np.unwrap(record["psi"])
    return measured


def _roll_candidates(record: FlightRecord, measured: dict, kinematics: str) -> dict:
    """{roll kinematics: usable relations} to smooth with: both candidates for "best-fit", the
    one asked for otherwise ("none": no bank angle, no roll relation)."""
    base, roll = _kinematic_relations(record, measured)

    def usable(relations):
        return [(x, terms, u) for x, terms, u in relations
                if x in measured and all(y in measured for y, _ in terms)]

    candidates = {k: usable(base + [rel]) for k, rel in roll.items()} or {"none": usable(base)}
    if kinematics != "best-fit" and kinematics in candidates:
        candidates = {kinematics: candidates[kinematics]}
    return candidates


def _relation_channels(measured: dict, relations: list) -> dict:
    """The measured channels the relations (x, [(y, c)], u) tie together."""
    used = {x for x, _, _ in relations} | {y for _, terms, _ in relations for y, _ in terms}
    return {c: measured[c] for c in used}


def _step_choice(measured: dict, sigma: dict, relations: list, result: tuple, record: FlightRecord):
    """(breaks, smoother result, log): the record's held-input steps
    (:func:`~flightid.kinematics.control_steps`) left out of the relations where that saves
    more than STEP_CONSISTENCY times the chi-square of a typical relation row (at least 1) per
    row left out -- the simulator held its
    inputs between samples, and the accelerations step inside those intervals -- else none
    (inputs interpolated between samples keep every trapezoid exact)."""
    steps = control_steps(record)
    if not len(steps):
        return (), result, None
    without = constrained_smoother(measured, sigma, relations, record.dt, steps)
    saved = (result[1] - without[1]) / (len(steps) * len(relations))
    # against the rows' own level where the channels disagree with the relations throughout
    # (turbulence, delays): there every row left out saves more than 1
    typical = max(1.0, result[1] / max(1, (len(record) - 1) * len(relations)))
    log = {"steps": int(len(steps)), "chi_square_saved_per_row": float(saved),
           "left_out": bool(saved > STEP_CONSISTENCY * typical)}
    return (steps, without, log) if log["left_out"] else ((), result, log)


def _sideslip_choice(measured: dict, sigma: dict, relations: list, result: tuple, dt: float, sideslip: str,
                     breaks=()):
    """(relations, smoother result, log) with or without the sideslip relation: "kinematic"
    keeps it, "auto" drops it where it adds more than SIDESLIP_CONSISTENCY chi-square per
    relation sample, "measured" never uses it (beta is then left to the caller's own smoothing).
    Imposed on a vane's beta in turbulence, the relation bends the smoothed beta, p and r
    towards calm-air kinematics; "auto" cannot tell turbulence from a vane delay or bias, which
    the relation corrects, hence not the default. The log gives the choice and the chi-square
    per relation sample the sideslip relation added."""
    if sideslip not in SIDESLIP:
        raise FlightIDError(f"unknown sideslip '{sideslip}' (known: {', '.join(SIDESLIP)})")
    rest = [rel for rel in relations if rel[0] != "beta"]
    if sideslip == "kinematic" or len(rest) == len(relations):
        return relations, result, {"chosen": "kinematic" if len(rest) < len(relations) else None}
    without = constrained_smoother(_relation_channels(measured, rest), sigma, rest, dt, breaks) if rest else ({}, 0.0)
    added = (result[1] - without[1]) / max(1, len(measured["beta"]) - 1)
    keep = sideslip == "auto" and added <= SIDESLIP_CONSISTENCY
    log = {"chosen": "kinematic" if keep else "measured", "chi_square_per_sample": added}
    return (relations, result, log) if keep else (rest, without, log)


def floored_noise(measured: dict, noise: dict) -> dict:
    """Each channel's noise std, but no better than RELATIVE_NOISE_FLOOR of its amplitude: the
    trapezoidal relations are exact for derivatives linear between samples (the accelerations of
    inputs recorded that way), not for the smooth rates behind phi and psi, and a noiseless
    channel held to them exactly would bend the others."""
    return {c: max(float(noise[c]), RELATIVE_NOISE_FLOOR * float(np.max(np.abs(x - np.median(x)))))
            for c, x in measured.items()}


def _kinematic_relations(record: FlightRecord, measured: dict) -> tuple[list, dict]:
    """The relations of :func:`kinematic_smoother` as (x, [(y, c)], u): those every record
    obeys, and the two candidate roll relations by name (none without a bank angle)."""
    n = len(measured["beta"])
    one = np.ones(n)
    beta, V = measured["beta"], record["V"]
    alpha = record["alpha"] if record.has("alpha") else np.zeros(n)
    theta = record["theta"] if record.has("theta") else np.zeros(n)
    q = record["q"] if record.has("q") else np.zeros(n)
    base = [("p", [("pdot", one)], None), ("r", [("rdot", one)], None)]
    if "phi" not in measured:
        return base, {}
    phi = measured["phi"]
    q_term = q * np.sin(phi) / np.cos(theta)
    base.append(("psi", [("r", np.cos(phi) / np.cos(theta))], q_term))
    cb = V * np.cos(beta)
    base.append(("beta", [("ay", 1.0 / cb), ("phi", G0 * np.cos(theta) * np.cos(phi) / cb),
                          ("p", np.sin(alpha)), ("r", -np.cos(alpha))],
                 G0 * np.cos(theta) * (np.sin(phi) - np.cos(phi) * phi) / cb))
    roll = {"euler": ("phi", [("p", one), ("r", np.tan(theta) * np.cos(phi))], q_term * np.sin(theta)),
            "decoupled": ("phi", [("p", one)], None)}
    return base, roll


# ---------------------------------------------------------------------------------------------
# The longitudinal smoother
# ---------------------------------------------------------------------------------------------
def longitudinal_smoother(record: FlightRecord, alpha: np.ndarray, accel_cg: np.ndarray, noise: dict) -> dict:
    """Joint smoothing of alpha, q, theta and qdot, ax, az under the exact longitudinal
    kinematics, and nothing else (the longitudinal counterpart of :func:`kinematic_smoother`):

        q' = qdot,  theta' = q cos(phi) - r sin(phi),
        alpha' = q - tan(beta) (p cos(alpha) + r sin(alpha))
                 + (az cos(alpha) - ax sin(alpha) + g (cos(phi) cos(theta) cos(alpha) + sin(theta) sin(alpha))) / (V cos(beta))

    (:func:`constrained_smoother`; the alpha relation linear in q, ax, az with its coefficients
    and the gravity and lateral terms evaluated on the measured channels; V, phi, beta, p, r as
    recorded, zero where absent). ``alpha`` is the angle of attack at the CG, ``accel_cg`` the
    CG specific force (n, 3), ``noise`` each channel's white-noise std. Returns the smoothed
    channels, the relations used and the chi-square per relation sample."""
    n = len(alpha)
    zero = np.zeros(n)
    get = {c: (record[c] if record.has(c) else zero) for c in ("phi", "beta", "p", "r")}
    measured = {"alpha": alpha, "ax": accel_cg[:, 0], "az": accel_cg[:, 2]}
    measured.update({c: record[c] for c in ("q", "qdot", "theta") if record.has(c)})
    V, phi, beta = record["V"], get["phi"], get["beta"]
    Vb = V * np.cos(beta)
    relations = [("alpha", [("q", np.ones(n)), ("az", np.cos(alpha) / Vb), ("ax", -np.sin(alpha) / Vb)],
                  -np.tan(beta) * (get["p"] * np.cos(alpha) + get["r"] * np.sin(alpha))
                  + G0 * (np.cos(phi) * np.cos(measured.get("theta", zero)) * np.cos(alpha)
                          + np.sin(measured.get("theta", zero)) * np.sin(alpha)) / Vb)]
    if "qdot" in measured:
        relations.append(("q", [("qdot", np.ones(n))], None))
    if "theta" in measured:
        relations.append(("theta", [("q", np.cos(phi))], -get["r"] * np.sin(phi)))
    sigma = floored_noise(measured, noise)
    _, (smoothed, cost), steps_log = _step_choice(measured, sigma, relations,
                                                  constrained_smoother(measured, sigma, relations, record.dt), record)
    return {"channels": smoothed, "relations": [x + "'" for x, _, _ in relations], "input_steps": steps_log,
            "chi_square_per_sample": cost / max(1, (n - 1) * len(relations))}


# ---------------------------------------------------------------------------------------------
# Plain smoothing and the noise of a channel
# ---------------------------------------------------------------------------------------------
def smooth_savgol(t: np.ndarray, x: np.ndarray, window_s: float = SMOOTHING_WINDOW_S, order: int = 3) -> np.ndarray:
    """Zero-phase Savitzky-Golay smoothing (cubic, about ``window_s`` seconds)."""
    from scipy.signal import savgol_filter  # deferred: scipy.signal is slow to import

    dt = float((t[-1] - t[0]) / (len(t) - 1))
    win = max(order + 2, int(round(window_s / dt)) | 1)
    if win >= len(x):
        return np.asarray(x, dtype=float)
    return savgol_filter(x, win, order, mode="interp")


def smooth_spline(t: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Zero-phase cubic smoothing spline with the smoothing chosen by generalised cross-validation."""
    from scipy.interpolate import make_smoothing_spline  # deferred: scipy.interpolate is slow to import

    scale = float(np.std(x)) or 1.0
    return make_smoothing_spline(t, x / scale)(t) * scale


def channel_noise(x: np.ndarray) -> tuple[float, float, bool]:
    """A channel's noise level (:func:`~flightid.statistics.white_noise_std`), its amplitude, and whether
    the noise is measurable (above ``NOISE_THRESHOLD`` of the amplitude)."""
    sigma = white_noise_std(x)
    amplitude = float(np.max(np.abs(x - np.median(x)))) or 1.0
    return sigma, amplitude, sigma > NOISE_THRESHOLD * amplitude


def _logged_noise(channels: dict, log: dict) -> dict | None:
    """Each channel's white-noise std (its level into ``log``); None where none is measurably noisy."""
    sigmas, any_noisy = {}, False
    for c, x in channels.items():
        sigma, amplitude, noisy = channel_noise(x)
        any_noisy |= noisy
        sigmas[c] = sigma
        log[c] = {"noise_std": sigma, "noise_pct_of_amplitude": 100 * sigma / amplitude, "noisy": bool(noisy)}
    return sigmas if any_noisy else None


def _log_smoother(rec: FlightRecord, result: dict, log: dict) -> None:
    """A kinematic smoother's relations, channels and consistency into ``log`` (a warning where
    the channels disagree with the kinematics)."""
    chi2 = result.get("chi_square_per_sample")
    log["kinematic_smoother"] = {"relations": result["relations"], "channels": sorted(result["channels"]),
                                 "chi_square_per_sample": chi2}
    for key in ("kinematics", "sideslip", "input_steps"):
        if key in result:
            log["kinematic_smoother"][key] = result[key]
    if (chi2 or 0.0) > INCONSISTENCY:
        log["warning"] = (f"{rec.name}: the measured channels disagree with the kinematics "
                          f"(chi-square {chi2:.1f} per sample, about 1 expected): "
                          "sensor biases, delays or scale errors remain (reconstruct the flight path first), "
                          "or turbulence moves the vane's beta (sideslip=\"auto\")")


def _plainly_smoothed(rec: FlightRecord, X: pd.DataFrame, names, smoothing: str, log: dict) -> dict:
    """``names`` of the regressor table smoothed by ``smoothing`` ("savgol" or "spline"), each
    logged with its noise."""
    smoothed = {}
    for name in names:
        x = X[name].to_numpy()
        sigma, amplitude, _ = channel_noise(x)
        smoothed[name] = smooth_spline(rec.t, x) if smoothing == "spline" else smooth_savgol(rec.t, x)
        log[name] = {"method": smoothing, "noise_std": sigma, "noise_pct_of_amplitude": 100 * sigma / amplitude,
                     "smoothed": True}
    return smoothed


# ---------------------------------------------------------------------------------------------
# The tables of the refined Delta method
# ---------------------------------------------------------------------------------------------
def denoised_tables(rec: FlightRecord, extra, axis: str, smoothing: str = "auto", kinematics: str = "best-fit",
                    sideslip: str = "kinematic") -> tuple[pd.DataFrame, pd.DataFrame, dict]:
    """The regressor and coefficient tables of one record on ``axis`` with the measurement noise
    of the motion regressors reduced where it is measurable, and the log of what was done.

    ``smoothing`` (:data:`SMOOTHING`): "auto" smooths by the axis's kinematic smoother wherever
    any channel it ties together carries white noise above NOISE_THRESHOLD of its amplitude (and
    leaves clean data untouched); "savgol" or "spline" smooth the motion regressors always,
    coefficients as measured; "none" leaves the tables as they are. ``kinematics`` and
    ``sideslip``: the lateral smoother's (:func:`kinematic_smoother`)."""
    if smoothing == "none":
        return regressor_table(rec, extra, axis), coefficient_table(rec, axis), {}
    if axis == "lateral":
        return _denoised_lateral(rec, extra, smoothing, kinematics, sideslip)
    return _denoised_longitudinal(rec, extra, smoothing)


def _denoised_lateral(rec: FlightRecord, extra, smoothing: str, kinematics: str, sideslip: str):
    """The lateral tables (see :func:`denoised_tables`): with "auto", the regressors beta, p, r
    from the smoothed states, Cl and Cn from the smoothed rates and angular accelerations, Cy
    from the measured ay; a noisy regressor no relation covers is Savitzky-Golay smoothed."""
    X = regressor_table(rec, extra=extra)
    Y = coefficient_table(rec, "lateral")
    log = {"record": rec.name}
    if smoothing in ("savgol", "spline"):
        for name, x in _plainly_smoothed(rec, X, MOTION_REGRESSORS, smoothing, log).items():
            X[name] = x
        return X, Y, log
    smoothed = _kinematically_smoothed(rec, X, Y, log, kinematics, sideslip)
    for name in MOTION_REGRESSORS:
        entry = log.setdefault(name, {})
        if name in smoothed:
            entry.update({"method": "kinematic smoother", "smoothed": True})
        elif entry.get("noisy"):
            smoothed[name] = smooth_savgol(rec.t, X[name].to_numpy() if name == "beta" else rec[name])
            entry.update({"method": "savgol", "smoothed": True})
        else:
            entry.update({"method": "none", "smoothed": False})
    if not smoothed:
        return X, Y, log
    return (*_with_smoothed(rec, X, Y, smoothed), log)


def _kinematically_smoothed(rec: FlightRecord, X: pd.DataFrame, Y: pd.DataFrame, log: dict, kinematics: str,
                            sideslip: str) -> dict:
    """The channels of :func:`kinematic_smoother` where any of them is measurably noisy
    (else none); each channel's noise, the smoother's choices and any inconsistency into ``log``."""
    ac = rec.aircraft
    beta = X["beta"].to_numpy()
    ay_cg = Y["Cy"].to_numpy() * rec["qbar"] * ac.S / ac.mass
    sigmas = _logged_noise(lateral_channels(rec, beta, ay_cg), log)
    if sigmas is None:
        return {}
    ks = kinematic_smoother(rec, beta, ay_cg, sigmas, kinematics, sideslip)
    _log_smoother(rec, ks, log)
    return ks["channels"]


def _denoised_longitudinal(rec: FlightRecord, extra, smoothing: str):
    """The longitudinal tables (see :func:`denoised_tables`): with "auto", the regressors alpha,
    alpha^2, q cbar/(2V) (and alphadot) from the states of :func:`longitudinal_smoother`; CL, CD
    and Cm stay on the measured accelerations (Cm from the smoothed q and qdot would share their
    errors with the smoothed q regressor)."""
    X = regressor_table(rec, extra, "longitudinal")
    Y = coefficient_table(rec, "longitudinal")
    log = {"record": rec.name, "axis": "longitudinal"}
    if smoothing in ("savgol", "spline"):
        smoothed = _plainly_smoothed(rec, X, ("alpha", "q"), smoothing, log)
        smoothed["q"] = smoothed["q"] / (rec.aircraft.cbar / (2 * rec["V"]))
        return _with_smoothed_longitudinal(rec, X, smoothed), Y, log
    alpha = X["alpha"].to_numpy()
    a = np.column_stack([rec[c] if rec.has(c) else np.zeros(len(rec)) for c in ("ax", "ay", "az")])
    a_cg = transfer_to_cg(a, np.column_stack(rates(rec)), np.column_stack(angular_accelerations(rec)),
                          rec.sensor_position("accel_position"))
    channels = {"alpha": alpha, "ax": a_cg[:, 0], "az": a_cg[:, 2]}
    channels.update({c: rec[c] for c in ("q", "qdot", "theta") if rec.has(c)})
    sigmas = _logged_noise(channels, log)
    if sigmas is None:
        return X, Y, log
    ls = longitudinal_smoother(rec, alpha, a_cg, sigmas)
    _log_smoother(rec, ls, log)
    return _with_smoothed_longitudinal(rec, X, ls["channels"]), Y, log


def _with_smoothed_longitudinal(rec: FlightRecord, X: pd.DataFrame, smoothed: dict) -> pd.DataFrame:
    """Regressors from the smoothed alpha (at the CG) and q."""
    chord_2V = rec.aircraft.cbar / (2 * rec["V"])
    if "alpha" in smoothed:
        X["alpha"] = smoothed["alpha"]
        X["alpha2"] = smoothed["alpha"] ** 2
        if "alphadot" in X.columns:  # the extra regressor follows the smoothed angle of attack
            X["alphadot"] = smooth_derivative(rec.t, X["alpha"].to_numpy()) * chord_2V
    if "q" in smoothed:
        X["q"] = smoothed["q"] * chord_2V
    return X


def _with_smoothed(rec: FlightRecord, X: pd.DataFrame, Y: pd.DataFrame, smoothed: dict):
    """Regressors from the smoothed beta, p, r; Cl, Cn from the smoothed rates and angular
    accelerations (the moment equations' inertia-coupling and lever-arm terms use the rates
    too). Cy stays on the measured ay, whose smoothed value would share errors with the
    smoothed sideslip and yaw rate."""
    ac, V = rec.aircraft, rec["V"]
    motion = {c: smoothed[c] for c in ("p", "r", "pdot", "rdot") if c in smoothed}
    if any(c in motion for c in ("pdot", "rdot")):
        Cy = Y["Cy"]
        Y = coefficient_table(rec.with_channels(**motion), "lateral")
        Y["Cy"] = Cy.to_numpy()
    for name in ("p", "r"):
        if name in smoothed:
            X[name] = smoothed[name] * ac.s / V
    if "beta" in smoothed:
        X["beta"] = smoothed["beta"]
        if "betadot" in X.columns:  # the extra regressor follows the smoothed sideslip
            X["betadot"] = smooth_derivative(rec.t, X["beta"].to_numpy()) * ac.s / V
    return X, Y
