"""The flight-path reconstruction estimator: options, and the sequence of one fit."""

from __future__ import annotations

import math
import time
from types import SimpleNamespace

import numpy as np

from ..errors import FlightIDError
from ..base import Estimator, check_choice
from ..records import FlightRecord, record_list
from .data import AXIS_CHANNELS, noise_levels, segments
from .delays import delay_search
from .likelihood import OUTPUT_ERROR_NOISE, Fit
from .model import INPUTS, NK, OBSERVATIONS, SENSOR_PARAMETERS, SENSOR_PARAMETER_NAMES, STATES
from .result import ReconstructionResult, corrected_records, innovation_stats

#: Channels whose bias may be estimated, flow angles whose scale may be, triads whose misalignment may be.
BIAS_CHANNELS = INPUTS + ("alpha", "beta")
SCALE_CHANNELS = ("alpha", "beta")
TRIADS = ("accel", "gyro")


class FlightPathReconstruction(Estimator):
    """Flight-path reconstruction (data-compatibility check) of one or more records of one flight.

    Parameters
    ----------
    observe : channels observed by the filter (default V, alpha, beta, phi, theta, psi, h; psi
        and h where the record has them). A channel that is constant in a record (a dead sensor)
        is left out of that record's observations with a warning; where every channel of its
        axis is constant, the axis is not excited and its channels are kept as recorded.
    biases : input/flow channels whose bias is estimated (default ax ay az p q r alpha beta).
    scales : flow angles whose scale factor is estimated (default alpha, beta).
    misalignment : instrument triads whose misalignment angles (roll, pitch, yaw; measured =
        R(angles) @ true, :func:`flightid.sensors.misalignment_matrix`) are estimated: "accel",
        "gyro" (default none). An angle the manoeuvres do not determine (std above
        ``MAX_MISALIGNMENT_STD``) is held at 0 and reported not identifiable.
    fix : parameter values held fixed, e.g. biases known from a calibration:
        ``{"bias_p": 0.001, "delay_beta": 0.1, "misalignment_gyro_psi": 0.0}``; the values are
        removed from the corrected records like estimated ones.
    estimate_delays : search time delays of the observed channels (default True).
    delay_channels : channels whose delay is searched (default: alpha, beta, V, phi, theta).
    max_delay : upper end of the delay search (the longest lag), s.
    min_delay : lower end of the delay search (the longest lead, negative), s, or "auto"
        (default): ``-max_delay / 2``. The rule: lags (pneumatic lines, vane dynamics) up to
        ``max_delay`` and leads up to half of it, because the inertial sensors' own filter lag
        makes the flow angles and attitudes lead the rates and accelerations they are compared
        with, by less than the flow sensors lag.
    delay_threshold : the likelihood-ratio level (a rise of -2 ln L on the chi-square scale)
        a delay's cost curve must clear, times the innovations' autocorrelation factor (their
        lag-one autocorrelation r: (1 + r) / (1 - r)), at zero delay and at both ends of the
        search range; a delay whose curve does not clear it, or whose least cost is at an end
        of the range, is held at 0 with the reason (``held``, the report, a warning).
    sensor_positions : "sidecar" (the positions in each record's sidecar) or "cg" (take every
        channel as measured at the CG, e.g. to test that assumption by the innovation cost).
    process_noise : additive process noise of the kinematic states, std per sqrt(s), dict by
        state name (u, v, w, phi, theta, psi, h), for unmodelled motion such as turbulence.
        A group (height; velocities; attitude angles) given here keeps its level; the others
        are scaled by the likelihood (``estimate_process_noise``).
    estimate_process_noise : choose the process-noise level of each group by maximum likelihood
        (a grid of multipliers of the default levels) after the first maximum-likelihood pass
        (default True; ``estimation="ml"`` only).
    output_error : take the measured accelerations and rates as exact and the kinematics as
        perfect (no input or additive process noise): the classic output-error flight-path reconstruction,
        as the ATTAS source did it. Each record's initial state is still estimated (the filter's
        initial covariance). Its stds are valid only where turbulence and input noise are
        negligible; the default filter's likelihood tells whether they are.
    noise : measurement/input noise std by channel; given values are kept, others are estimated.
    estimation : how the sensor-error parameters are estimated: "ml" (default) by maximum
        likelihood, the filter-error method (the filter runs with the parameters fixed and a
        Levenberg-Marquardt search minimises the innovation cost; stds are Cramer-Rao bounds), or
        "ekf", as augmented states of the filter (one pass each; faster, but a weakly determined
        parameter, e.g. the sideslip bias, can land many of its stds from the truth).
    passes : estimation passes after the delay search (noise levels updated in between).
    max_iterations : Levenberg-Marquardt iterations of each maximum-likelihood pass.
    engine : "filterpy" (final pass with filterpy's ExtendedKalmanFilter) or "numba".
    gravity : "wgs84" (default: WGS84 normal gravity at the sidecar's ``condition.latitude_deg``
        and the record's mean altitude; standard gravity where the sidecar gives no latitude),
        "standard" (9.80665 m/s^2) or a value in m/s^2. A wrong g is not harmless: it enters
        the three force equations through g cos(theta) sin(phi) etc. and, left to the biases,
        the part that varies with the attitude spills into the flow-angle parameters.
    """

    method = "reconstruction"

    def __init__(self, observe=OBSERVATIONS, biases=BIAS_CHANNELS, scales=SCALE_CHANNELS, misalignment=(),
                 fix: dict | None = None, estimate_delays: bool = True,
                 delay_channels=("alpha", "beta", "V", "phi", "theta"), max_delay: float = 0.4,
                 delay_threshold: float = 25.0, sensor_positions: str = "sidecar", process_noise: dict | None = None,
                 noise: dict | None = None, passes: int = 3, engine: str = "filterpy",
                 gravity: str | float = "wgs84", estimation: str = "ml", max_iterations: int = 8,
                 estimate_process_noise: bool = True, output_error: bool = False, min_delay: float | str = "auto"):
        self.observe = observe
        self.biases = biases
        self.scales = scales
        self.misalignment = misalignment
        self.fix = fix
        self.estimate_delays = estimate_delays
        self.delay_channels = delay_channels
        self.max_delay = max_delay
        self.min_delay = min_delay
        self.delay_threshold = delay_threshold
        self.sensor_positions = sensor_positions
        self.process_noise = process_noise
        self.noise = noise
        self.passes = passes
        self.engine = engine
        self.gravity = gravity
        self.estimation = estimation
        self.max_iterations = max_iterations
        self.estimate_process_noise = estimate_process_noise
        self.output_error = output_error

    # -- the model's starting point (hooks a variant may override) --
    @staticmethod
    def initial_state(z, uin, rf, params) -> np.ndarray:
        """A record's initial kinematic state from its first observations (flow angles
        corrected with the current parameters, air velocity moved from the boom to the CG)."""
        first = [z[np.isfinite(z[:, i]), i][0] if np.any(np.isfinite(z[:, i])) else 0.0 for i in range(z.shape[1])]
        V, am, bm, phi, theta, psi, h = first
        if not np.any(np.isfinite(z[:, 0])):
            V = 100.0  # no airspeed observed: any positive start, the filter's covariance is wide
        alpha = (am - params[6]) / params[7]
        beta = (bm - params[8]) / params[9]
        vel = np.array([V * math.cos(alpha) * math.cos(beta), V * math.sin(beta), V * math.sin(alpha) * math.cos(beta)])
        omega = uin[3:6] - params[3:6]
        vel -= np.cross(omega, rf)  # air velocity at the boom -> at the CG
        return np.array([*vel, phi, theta, psi, h])

    @staticmethod
    def initial_covariance() -> np.ndarray:
        """Prior covariance of each record's initial kinematic state."""
        return np.diag(np.array([1.0, 1.0, 1.0, 0.01, 0.01, 0.01, 5.0]) ** 2)

    # -- options --
    def _checked_options(self) -> SimpleNamespace:
        """The options normalised (tuples, dicts, floats) and checked; one-line errors."""
        # The options of this class's signature (a variant may take more, or take them as **options).
        o = SimpleNamespace(**{n: getattr(self, n) for n in FlightPathReconstruction._param_names()})
        for key, known in (("observe", OBSERVATIONS), ("biases", BIAS_CHANNELS), ("scales", SCALE_CHANNELS),
                           ("misalignment", TRIADS), ("delay_channels", OBSERVATIONS)):
            setattr(o, key, _names(getattr(o, key), known, key))
        o.fix = _fixed(o.fix)
        o.process_noise, o.noise = dict(o.process_noise or {}), dict(o.noise or {})
        for key, known in (("process_noise", STATES), ("noise", INPUTS + OBSERVATIONS)):
            _names(list(getattr(o, key)), known, key)
        o.estimate_delays, o.output_error = bool(o.estimate_delays), bool(o.output_error)
        o.estimate_process_noise = bool(o.estimate_process_noise) and not o.output_error
        try:
            o.max_delay, o.delay_threshold = float(o.max_delay), float(o.delay_threshold)
            o.min_delay = -0.5 * o.max_delay if o.min_delay in ("auto", None) else float(o.min_delay)
            o.passes, o.max_iterations = int(o.passes), int(o.max_iterations)
        except (TypeError, ValueError):
            raise FlightIDError("reconstruction: max_delay, min_delay (or \"auto\"), delay_threshold, passes and "
                                "max_iterations must be numbers") from None
        _check_choices(o)
        o.initial_state, o.initial_covariance = self.initial_state, self.initial_covariance
        return o

    # -- the fit --
    def fit(self, records: FlightRecord | list[FlightRecord]) -> ReconstructionResult:
        started = time.perf_counter()
        opts = self._checked_options()
        recs = record_list(records, "reconstruction")
        warnings: list[str] = []
        segs = segments(recs, opts.observe, opts.sensor_positions, opts.gravity, warnings)
        sig_in, sig_z = noise_levels(segs, opts.noise, OUTPUT_ERROR_NOISE if opts.output_error else None)
        fit = Fit(opts, segs, sig_in, sig_z, _requested(opts), opts.fix)
        _unexcited_axis_parameters(fit)
        _unobserved_flow_parameters(fit, warnings)
        fit.hold_unexcited_scales()
        timing: dict = {}
        params, delays, curves, res = _sensor_errors(fit, warnings, timing)
        est, cov, process_curves, ml_info = params
        innovation = innovation_stats(res, warnings)
        parameters = _parameters(fit, est, cov, delays, curves, warnings)
        diagnostics = {
            "innovation": innovation, "delay_cost": curves, "held": dict(fit.held), "timings": timing,
            "gravity": {sg.record.name: {"g": sg.gravity, "source": sg.gravity_source} for sg in segs},
            "noise": {"inputs": dict(zip(INPUTS, fit.sig_in.tolist())),
                      "observations": dict(zip(OBSERVATIONS, fit.sig_z.tolist())),
                      "states": dict(zip(STATES, np.sqrt(fit.process_var()).tolist())), "process_noise_search": process_curves},
            "estimation": {"method": opts.estimation, **ml_info},
            "dead_channels": {s.record.name: list(s.dead) for s in segs if s.dead},
            "unexcited_axes": {s.record.name: list(s.unexcited) for s in segs if s.unexcited}}
        result = self._result(recs, parameters, started, fit=innovation["channels"], warnings=warnings,
                              diagnostics=diagnostics, result_type=ReconstructionResult)
        result.records = corrected_records(segs, res["xs"], result, self._sidecar(opts))
        timing["total_s"] = time.perf_counter() - started
        result.timing_s = float(timing["total_s"])
        return result

    @staticmethod
    def _sidecar(opts) -> dict:
        return {"sensor_positions_used": opts.sensor_positions, "fixed": dict(opts.fix),
                "method": ("sensor errors by maximum likelihood (filter-error method: EKF + RTS smoother, "
                           "Levenberg-Marquardt on the innovations, Cramer-Rao stds)" if opts.estimation == "ml" else
                           "EKF (augmented biases/scales) + RTS smoother") + "; delays by innovation-cost search"}


# ---- the steps of a fit ------------------------------------------------------------------------
def _sensor_errors(fit: Fit, warnings: list, timing: dict):
    """The sequence of one fit: a first augmented pass (start values, noise levels), the delay
    search, the estimation passes (maximum likelihood or augmented states, with the process-noise
    scan after the first), and the final smoothed pass for the corrected records."""
    opts = fit.opts
    # First pass: the parameters as augmented states of the filter, for start values and the
    # noise levels, without delays.
    res = fit.run(fit.fixed_delays(), fit.start(), smooth=True)
    if opts.estimation == "ekf" and fit.hold_imprecise(fit.augmented_cov(res)):
        res = fit.run(fit.fixed_delays(), fit.start(), smooth=True)
    params = fit.with_held(res["xs"][0, NK:].copy())
    fit.residual_noise(res)
    delays, curves = fit.fixed_delays(), {}
    if opts.estimate_delays and (opts.max_delay > 0 or opts.min_delay < 0):
        t0 = time.perf_counter()
        delays, curves = delay_search(fit, params)
        timing["delay_search_s"] = time.perf_counter() - t0
    process_curves, ml_info = {}, {}
    t0 = time.perf_counter()
    for it in range(opts.passes):
        last = it == opts.passes - 1
        if opts.estimation == "ml":
            params, cov, ml_info = fit.maximum_likelihood(delays, params)
            while fit.hold_imprecise(cov):  # a parameter the data do not determine: hold, again
                params = fit.with_held(params)
                params, cov, ml_info = fit.maximum_likelihood(delays, params)
            if it == 0 and opts.estimate_process_noise:
                # The process-noise level, once the parameters are near their maximum-likelihood
                # values (with the first pass's, the noise would have to cover their errors).
                t1 = time.perf_counter()
                process_curves = fit.process_noise_scan(delays, params)
                timing["process_noise_s"] = time.perf_counter() - t1
                if last:
                    params, cov, ml_info = fit.maximum_likelihood(delays, params)
            if not last:
                res = fit.run(delays, params, smooth=True, augmented=False)
        else:
            res = fit.run(delays, params, engine=opts.engine if last else "numba", smooth=True)
            params, cov = fit.with_held(res["xs"][0, NK:].copy()), fit.augmented_cov(res)
        if not last:
            fit.residual_noise(res)
    timing["estimation_s"] = time.perf_counter() - t0
    if opts.estimation == "ml":  # the final pass: states for the corrected records, innovations
        t0 = time.perf_counter()
        res = fit.run(delays, params, engine=opts.engine, smooth=True, augmented=False)
        timing["final_pass_s"] = time.perf_counter() - t0
    return (params, cov, process_curves, ml_info), delays, curves, res


def _parameters(fit: Fit, est, cov, delays: dict, curves: dict, warnings: list) -> dict:
    """The result's parameters: every sensor error asked for or fixed, {"value", "std",
    "identifiable"} (and "held" or "fixed"), then the delays."""
    prior = fit.prior_std()
    out = {}
    for i, name in enumerate(SENSOR_PARAMETER_NAMES):
        if name in fit.held:
            out[name] = {"value": float(est[i]), "std": None, "identifiable": False, "held": fit.held[name]}
            warnings.append(fit.held[name])
        elif name in fit.fixed:
            out[name] = {"value": float(fit.fixed[name]), "std": None, "identifiable": True, "fixed": True}
        elif prior[i] > 0:
            sd = float(math.sqrt(max(cov[i, i], 0.0)))
            ident = bool(sd < 0.3 * prior[i])
            out[name] = {"value": float(est[i]), "std": sd, "identifiable": ident}
            if not ident:
                kind, ch = SENSOR_PARAMETERS[i]
                warnings.append(f"{kind} of {ch} is poorly determined by these data (std {sd:.3g}, "
                                f"prior {prior[i]:.3g}); its value is not an estimate")
    for ch, d in delays.items():
        sd, name = curves.get(ch, {}).get("std"), f"delay_{ch}"
        if name in fit.held:
            out[name] = {"value": 0.0, "std": None, "identifiable": False, "held": fit.held[name]}
            warnings.append(fit.held[name])
            continue
        out[name] = {"value": float(d), "std": sd if sd is not None and np.isfinite(sd) else None,
                     "identifiable": True, **({"fixed": True} if name in fit.fixed else {})}
    return out


def _requested(opts) -> set:
    """Names of the parameters the options ask to estimate."""
    names = {f"bias_{c}" for c in opts.biases} | {f"scale_{c}" for c in opts.scales}
    names |= {n for n in SENSOR_PARAMETER_NAMES for t in opts.misalignment if n.startswith(f"misalignment_{t}_")}
    return names


def _unobserved_flow_parameters(fit: Fit, warnings: list) -> None:
    """A flow angle that no record observes (not asked for, or a dead sensor) cannot have its
    bias and scale estimated: they are left out, with a warning where they were asked for."""
    for ch in ("alpha", "beta"):
        if fit.observed(ch):
            continue
        asked = sorted(n for n in (f"bias_{ch}", f"scale_{ch}") if n in fit.requested and n not in fit.fixed)
        fit.requested -= {f"bias_{ch}", f"scale_{ch}"}
        if asked:
            warnings.append(f"{ch} is not observed: {' and '.join(a.replace('_', ' of ') for a in asked)} "
                            "not estimated")


def _unexcited_axis_parameters(fit: Fit) -> None:
    """An axis no record excites (every channel constant) determines none of its channels'
    biases, scale factors and delays (a constant bias trades against the initial state): they
    are not estimated (its channels, unobserved, have no delay searched), and its channels
    stay as recorded."""
    for axis, chans in AXIS_CHANNELS.items():
        if all(axis in s.unexcited for s in fit.segs):
            fit.requested -= {f"{kind}_{ch}" for kind in ("bias", "scale") for ch in chans}


# ---- option checks -------------------------------------------------------------------------------
def _names(value, known, key: str) -> tuple:
    """A list of names (a sequence, or one comma-separated string) checked against ``known``."""
    if value is None or (isinstance(value, str) and value.strip().lower() == "none"):
        return ()
    items = [v.strip() for v in value.split(",") if v.strip()] if isinstance(value, str) else list(value)
    bad = [str(v) for v in items if v not in known]
    if bad:
        raise FlightIDError(f"reconstruction: {key}: unknown name(s) {', '.join(bad)} (known: {', '.join(known)})")
    return tuple(items)


def _fixed(fix) -> dict:
    """The ``fix`` option checked: {parameter name: number}."""
    known = SENSOR_PARAMETER_NAMES + tuple(f"delay_{c}" for c in OBSERVATIONS)
    if fix is None:
        return {}
    if not isinstance(fix, dict):
        raise FlightIDError("reconstruction: fix must be a table of parameter values, e.g. {bias_p = 0.001}")
    _names(list(fix), known, "fix")
    out = {}
    for name, v in fix.items():
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise FlightIDError(f"reconstruction: fix: {name} = {v!r} is not a number")
        out[name] = float(v)
    if any(out[n] == 0 for n in out if n.startswith("scale_")) or any(abs(out[n]) > 2 for n in out if n.startswith("delay_")):
        raise FlightIDError("reconstruction: fix: a scale factor must not be 0 nor a delay beyond -2..2 s")
    return out


def _check_choices(o) -> None:
    gravity = o.gravity
    if isinstance(gravity, str):
        check_choice("reconstruction: gravity (or a number in m/s^2)", gravity, ("wgs84", "standard"))
    elif not (isinstance(gravity, (int, float)) and 9.7 <= float(gravity) <= 9.9):
        raise FlightIDError(f"reconstruction: gravity {gravity!r} is not an Earth value (9.7-9.9 m/s^2)")
    check_choice("reconstruction: estimation ('ml' maximum likelihood, 'ekf' augmented states)", o.estimation,
                 ("ml", "ekf"))
    if o.passes < 1 or o.max_iterations < 1:
        raise FlightIDError("reconstruction: passes and max_iterations must be at least 1")
    if o.output_error and (o.process_noise or any(ch in o.noise for ch in INPUTS)):
        raise FlightIDError("reconstruction: output_error takes the inputs as exact; it cannot be combined "
                            "with process_noise or input noise levels")
    check_choice("reconstruction: sensor_positions", o.sensor_positions, ("sidecar", "cg"))
    check_choice("reconstruction: engine", o.engine, ("filterpy", "numba"))
    if not 0 <= o.max_delay <= 2.0:
        raise FlightIDError("reconstruction: max_delay must be between 0 and 2 s")
    if not -2.0 <= o.min_delay <= 0:
        raise FlightIDError("reconstruction: min_delay must be between -2 and 0 s")
    if not o.observe:
        raise FlightIDError(f"reconstruction: observe: no channel (known: {', '.join(OBSERVATIONS)})")
