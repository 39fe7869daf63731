"""Output-error maximum-likelihood estimation of the lateral and the longitudinal derivatives.

Per axis (:mod:`~flightid.models.axis`) a model is simulated from the measured inputs and the record's
motion on the other axis: the lateral one (:mod:`~flightid.models.lateral`) with the 18 derivatives of
Cy, Cl, Cn matched to the measured beta, p, r, phi, ay, pdot, rdot, the longitudinal one
(:mod:`~flightid.models.longitudinal`) with the 12 of CL, CD, Cm matched to V, alpha, q, theta, ax, az,
qdot (and h). The axes fitted are those each record excites unless asked (``axis``); they
share no parameter, so with both each is fitted on its own. The derivatives, output biases
and each record's initial state are adjusted in the maximum-likelihood sense, the
measurement-noise covariance R being re-estimated at every iteration (diagonal by default). The optimiser is Gauss-Newton on the
Fisher information, with step halving and a Levenberg-Marquardt fallback; sensitivities are
analytic where the axis's model has them (the derivative of the discrete simulation,
:mod:`~flightid.models.lateral_sensitivities`, :mod:`~flightid.models.longitudinal_sensitivities`,
a model file's terms included, :mod:`~flightid.models.kirchhoff_sensitivities`), else central (or
forward) differences of the compiled simulation, the bias sensitivities exact.

Results: the estimates with Cramer-Rao standard deviations (by default corrected for
coloured residuals as in SIDPAC, the plain bounds kept in the diagnostics), the parameter
correlation matrix with pairs above 0.9 flagged, the fit per coefficient (the linear model with
the estimates against the measured coefficients, the result's ``fit``) and per output channel
(residual statistics, Theil's U and its share of the Fisher information, ``diagnostics["outputs_fit"]``;
an output that outweighs the others with coloured residuals is warned about:
:mod:`.output_information`), the cost history and a convergence / divergence report. Parameters the data cannot
determine (inputs not excited, inputs moved together, a singular Fisher information) are
marked ``"identifiable": false`` and their identifiable combinations reported.
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np
import pandas as pd

from ..errors import FlightIDError
from ..kinematics import piecewise_constant
from ..records import LATERAL_PARAMETERS, LONGITUDINAL_PARAMETERS, Estimate, FlightRecord, unique_labels
from ..statistics import (JACKKNIFE_BLOCKS, block_jackknife, block_starts, cross_sandwich, residual_statistics,
                          theil_inequality, with_disagreement, with_structure_error)
from . import identifiability as ident
from ..models.axes import AXES, AXIS_CHOICES
from ..models.axis import AXIS_MODELS, BIAS_CHOICES, axis_model, estimate_axis_model
from ..models.model_file import as_model
from ..base import axis_diagnostics, check_choice, check_integer, check_number, stall_hysteresis
from .axis_fit import AxisEstimator, AxisFit
from .coefficient_fit import coefficient_fit
from .least_squares import LeastSquares
from .output_information import dominant_output_warnings, information_share
from .stall_fit import stall_axis_fit
from .stall_stages import COEFFICIENT_OUTPUTS, TwoStageStall, fit_two_stage, with_stabiliser_sense
from ..models.lateral import INPUT_HOLDS, KINEMATICS
from ..records.channels import STABILISER_DERIVATIVES, STALL_PARAMETERS
from ..records.steady import STABILISER_BAND

#: Every output and every derivative of both axes (option checks).
ALL_OUTPUTS = tuple(o for m in AXIS_MODELS.values() for o in m.outputs)
ALL_PARAMETERS = LATERAL_PARAMETERS + LONGITUDINAL_PARAMETERS
#: ... and those of the built-in stall model (``model="kirchhoff"``, its stabiliser's too), which ``fix`` and
#: ``start`` may name too.
MODEL_PARAMETERS = ALL_PARAMETERS + STALL_PARAMETERS + STABILISER_DERIVATIVES
#: |correlation| of two estimates above which the pair is flagged.
FLAG_CORRELATION = 0.9
#: Eigenvalue of the correlation-scaled Fisher information below which a direction of the
#: parameter space counts as not determined by the data (a combination 10^4 times less
#: accurate than its members alone).
NULL_EIGENVALUE = 1e-8
#: A stop by a small change of the cost is a stall, not convergence, where the Gauss-Newton
#: step promised a fall above ``STALL_PROMISE`` of the cost and more than ``STALL_RATIO`` times
#: the fall achieved (near a minimum the quadratic model's promise and the fall agree).
STALL_PROMISE, STALL_RATIO = 1e-4, 100.0
#: The reason of a stall (the promised fall's ratio to the achieved one). The check holds where R
#: is re-estimated exactly at each step: the weighted cost's gradient vanishes at det(R)'s minimum.
STALLED = ("the cost stopped falling, but the Gauss-Newton step promised a fall {:.3g} times the one achieved: "
           "the sensitivities do not describe the cost here (a diverging simulation?); "
           "try other start values, shorter segments (--segments) or filter error")
#: Values of the ``sensitivities`` option.
SENSITIVITIES = ("auto", "central", "forward")
#: Floor of the noise variance, relative to each output's variance (noiseless data).
RELATIVE_VARIANCE_FLOOR = 1e-20


class _Record:
    """One record prepared for one axis's model: the model built on it, the measurements."""

    def __init__(self, record: FlightRecord, label: str, axis, outputs, kinematics: str, substeps: int,
                 input_hold: str = "linear"):
        self.record = record
        self.label = label
        self.axis = axis
        asked = [] if outputs is None or outputs == "auto" else [o for o in outputs if o in axis.outputs]
        # by default every output the record has; a height that never changes (no altimeter) is none
        self.outputs = asked or [o for o in axis.outputs if record.has(o) and (o != "h" or np.ptp(record[o]) > 0)]
        missing = [o for o in self.outputs if not record.has(o)]
        if missing:
            raise FlightIDError(f"{label}: output channel '{missing[0]}' requested but not in the record")
        self.model = axis(record, kinematics, input_hold)
        self.notes = self.model.notes
        self.substeps = int(substeps)
        self.cols = np.array([axis.outputs.index(o) for o in self.outputs])
        self.z = np.column_stack([record[o] for o in self.outputs])
        self.n = len(record)

    def simulate(self, D: np.ndarray, state: np.ndarray) -> np.ndarray:
        """The model's outputs (all of the axis's) from the estimator's initial state."""
        return self.model.simulate(D, state, self.substeps)

    def measured_initial_state(self) -> np.ndarray:
        return self.axis.measured_initial_state(self.record)


class OutputError(AxisEstimator, TwoStageStall):
    """Output-error maximum-likelihood estimator (Gauss-Newton / Levenberg-Marquardt).

    Parameters
    ----------
    start : "ls" (equation-error least squares, default), "delta-refined" (the refined Delta
        method, lateral axis; least squares on the longitudinal), a dict {name: value} (missing
        names from least squares), or the path of an estimate JSON file.
    fix : {name: value} parameters held fixed: any of the 18 lateral or 12 longitudinal
        derivatives, or ``bias_<output>``.
    outputs : output channels to match (default: all of beta, p, r, phi, ay, pdot, rdot, resp.
        V, alpha, q, theta, ax, az, qdot, h, the record has; an axis none of whose outputs is
        listed matches all of its own). With a model declaring Kirchhoff's separation state,
        ["CL", "CD", "Cm"] fits FVSysID test case 27's form instead of the flown model: the
        measured coefficients are the outputs of the stall model driven by the measured alpha,
        q, de (:mod:`.stall_fit`, the same fit as least squares with that model).
    biases : the outputs whose biases are estimated (one per output and record): "default"
        (the axis's ``default_biases``: ay, pdot, rdot, resp. ax, az, qdot), "all", "none", or a list.
    estimate_initial_state : estimate the state at each record's first sample (beta, p, r, phi,
        resp. V, alpha, q, theta and h where it is an output), else the measured values are used.
    max_iterations, tolerance : iteration cap; convergence when the relative change of the
        cost (det R) is below ``tolerance``, unless the step promised a far larger fall (a stall).
    colored_residual_correction : report Cramer-Rao bounds corrected for coloured residuals
        (SIDPAC's method, Morelli & Klein); the plain bounds stay in the diagnostics.
    jackknife_blocks : blocks per record of the delete-a-block jackknife of model-structure error
        (one Gauss-Newton step per deleted block, :func:`~flightid.statistics.block_jackknife`); 0: none.
    ls_disagreement : widen each std by its significant disagreement with least squares (:func:`with_ls_disagreement`).
    noise_covariance : "diagonal" (default) or "full".
    kinematics : "auto" (Euler kinematics, except for records of the project's decoupled 3-DOF
        model), "euler" or "decoupled" (phidot = p).
    substeps : RK4 steps per sample interval.
    input_hold : how the control inputs run between samples in the simulation: "linear",
        "previous" (a zero-order hold), "next" (held since the sample before), or "auto"
        (default): linear, unless every record's control inputs are piecewise constant (a
        simulator's held inputs): then the one of the three of highest likelihood (where in a
        sample interval a step falls, the samples cannot say; ``diagnostics["input_hold"]``).
    sensitivities : "auto" (default): analytic where the fitted outputs are the plain simulation of
        a model that has them (the contract's lateral and longitudinal models and a model file's
        terms: :mod:`~flightid.models.lateral_sensitivities`,
        :mod:`~flightid.models.longitudinal_sensitivities`; the kirchhoff stall:
        :mod:`~flightid.models.kirchhoff_sensitivities`), else central differences; or always
        "central" or "forward" differences.
    axis : "auto" (default: each record on the axes whose control inputs it moves, stated in
        ``diagnostics["axis_selection"]``), "lateral", "longitudinal" or "both".
    model : a model file (docs/guide.md "Model structure", written by ``flightid structure``) or
        "kirchhoff" (the stall, :mod:`~flightid.models.kirchhoff`): its axis gets the file's terms
        and any internal state; the other axis keeps the linear model.
    segments : seconds (None: each record flown whole): each record longer than that is flown
        in pieces of about that length, each piece with its own initial state and biases and all
        sharing the derivatives (multiple shooting): a long, slow record (a quasi-steady
        deceleration) flown whole accumulates every small model error into V, alpha, theta.
    The stall's options (:class:`.stall_stages.TwoStageStall`): ``separation``, ``stabiliser_band``, ``stabiliser``.

    Std of an estimate: the wider of its Cramer-Rao and coloured-residual bounds, the block
    jackknife's where significantly wider (:func:`~flightid.statistics.with_structure_error`).
    ``fit`` of the result: the linear model with the estimates on the measured regressors
    against the measured coefficients; the fit of the output channels is in
    ``diagnostics["outputs_fit"]`` (per axis under ``diagnostics[axis]`` when both were fitted).
    """

    method = "oem"
    #: the method's name in messages
    title = "output error"
    #: whether a stop by a small cost change is checked for a stall (:func:`_stall_ratio`)
    checks_stall = True

    def __init__(self, start="ls", fix=None, outputs: list[str] | None = None, biases="default", estimate_initial_state=True,
                 max_iterations=50, tolerance=1e-6, colored_residual_correction=True, noise_covariance="diagonal",
                 kinematics="auto", substeps=1, sensitivities="auto", axis="auto", input_hold="auto",
                 jackknife_blocks=JACKKNIFE_BLOCKS, model=None, segments=None, separation="auto",
                 stabiliser_band=STABILISER_BAND, stabiliser="input", ls_disagreement=False):
        self.start = start
        self.fix = fix
        self.outputs = outputs
        self.biases = biases
        self.estimate_initial_state = estimate_initial_state
        self.max_iterations = max_iterations
        self.tolerance = tolerance
        self.colored_residual_correction = colored_residual_correction
        self.noise_covariance = noise_covariance
        self.kinematics = kinematics
        self.substeps = substeps
        self.sensitivities = sensitivities
        self.axis = axis
        self.input_hold = input_hold
        self.jackknife_blocks, self.ls_disagreement = jackknife_blocks, ls_disagreement
        self.model = model
        self.segments = segments
        self.separation, self.stabiliser_band, self.stabiliser = separation, stabiliser_band, stabiliser

    def _checked_options(self) -> None:
        check_choice("axis", self.axis, AXIS_CHOICES)
        if self.segments is not None:
            check_number("segments", self.segments, 0.0, low_open=True)
        as_model(self.model)
        self._check_stall_options()
        check_choice("input_hold", self.input_hold, ("auto",) + INPUT_HOLDS)
        check_choice("noise_covariance", self.noise_covariance, ("diagonal", "full"))
        check_choice("sensitivities", self.sensitivities, SENSITIVITIES)
        check_choice("kinematics", self.kinematics, KINEMATICS)
        check_integer("max_iterations", self.max_iterations, 1)
        check_integer("substeps", self.substeps, 1)
        check_integer("jackknife_blocks", self.jackknife_blocks, 0)
        check_number("tolerance", self.tolerance, 0.0, low_open=True)
        if self.outputs is not None and self.outputs != "auto":
            check_outputs("outputs", self.outputs)
        if isinstance(self.biases, str) or not isinstance(self.biases, (list, tuple)):
            check_choice("biases (or a list of outputs)", self.biases, BIAS_CHOICES)
        else:
            check_outputs("biases", self.biases)
        _checked_fix(self.fix, MODEL_PARAMETERS, ALL_OUTPUTS)
        start = self.start
        if isinstance(start, dict):
            _start_dict(start)
        elif start is not None and not isinstance(start, (str, Path)):
            raise FlightIDError(f"start must be 'ls', 'delta-refined', a dict of values or an estimate file, "
                                f"got {start!r}")

    # ------------------------------------------------------------------------------------
    def _fit_axis(self, recs: list[FlightRecord], axis: str) -> AxisFit:
        model = axis_model(axis, self.model)
        if self._coefficient_outputs(model):
            return stall_axis_fit(recs, model, _coefficient_start(self.start, model), self.colored_residual_correction,
                                  fix=_checked_fix(self.fix, MODEL_PARAMETERS, ALL_OUTPUTS))
        if self._two_stages(model):
            return fit_two_stage(self, model, recs, _checked_fix(self.fix, MODEL_PARAMETERS, ALL_OUTPUTS),
                                 _coefficient_start(self.start, model), lambda rs: segmented(rs, self.segments))
        fit = AxisFit(*self._fit_model(model := self._flown_model(model, recs), segmented(recs, self.segments)))
        return with_stabiliser_sense(with_ls_disagreement(self, fit, recs, model), model)

    def _fit_model(self, axis, recs: list[FlightRecord]) -> tuple[dict, dict, list, dict]:
        """Parameters, coefficient fit, warnings and diagnostics of one axis's model, with the
        input hold of highest likelihood among those ``input_hold`` asks for."""
        holds = input_holds(self.input_hold, axis, recs)
        fits = {holds[0]: self._fit_held(axis, recs, holds[0])}
        warm = fits[holds[0]][3]["theta"]
        log_det = {holds[0]: fits[holds[0]][3]["log_det_R"]}
        for hold in holds[1:]:
            # screened by a few iterations from where the first converged (the cost only falls
            # further); finished only where it already beats the first
            trial = self._run_held(axis, recs, hold, warm, HOLD_SCREEN_ITERATIONS)[1]
            log_det[hold] = trial["log_det_R"]
            if log_det[hold] < log_det[holds[0]]:
                fits[hold] = self._fit_held(axis, recs, hold, trial["theta"])
                log_det[hold] = fits[hold][3]["log_det_R"]
        chosen = min(fits, key=lambda h: log_det[h])
        kept = fits[chosen]
        for key in ("theta", "log_det_R"):
            kept[3].pop(key)
        kept[3]["input_hold"] = {"chosen": chosen, "log_det_R": log_det if len(holds) > 1 else None,
                                 "why": ("the control inputs are piecewise constant: the hold of highest likelihood"
                                         if len(holds) > 1 else "as asked" if self.input_hold != "auto"
                                         else "the control inputs are not piecewise constant")}
        kept[3]["model"]["input_hold"] = chosen
        return kept

    def _fit_held(self, axis, recs: list[FlightRecord], hold: str, warm=None) -> tuple[dict, dict, list, dict]:
        """The fit with one input hold, started from ``warm`` (a parameter vector of the same
        layout) where given."""
        setup, run, t_iter = self._run_held(axis, recs, hold, warm)
        t0 = time.perf_counter()
        acc = self._accuracy(setup, run["theta"])
        timings = {"start_values_s": setup.start_seconds, "iterations_s": t_iter,
                   "per_iteration_s": t_iter / max(run["iterations"], 1), "covariance_s": time.perf_counter() - t0}
        fit = self._assemble(setup, run, acc, timings)
        fit[3]["log_det_R"], fit[3]["theta"] = run["log_det_R"], run["theta"]
        return fit

    def _run_held(self, axis, recs, hold: str, warm=None, max_iterations: int | None = None):
        """(setup, iteration run, its seconds) with one input hold, from ``warm`` where given,
        stopped after ``max_iterations`` where given."""
        setup = self._prepare(axis, recs, hold)
        if warm is not None and len(warm) == len(setup.theta):
            setup.theta = np.where(setup.free, warm, setup.theta)
        t0 = time.perf_counter()
        run = self._iterate(setup.problem, setup.theta, setup.free, max_iterations)
        return setup, run, time.perf_counter() - t0

    def _prepare(self, axis, recs: list[FlightRecord], hold: str = "linear", checked: bool = True) -> "_Setup":
        """The records prepared for the axis's model, their identifiability, the start values
        and the parameter layout; a model diverging at the start values is refused here
        (``checked``; not checked: the caller's, who changes the problem before it is run)."""
        labels = unique_labels(r.name for r in recs)
        data = [_Record(r, lab, axis, self.outputs, self.kinematics, self.substeps, hold)
                for r, lab in zip(recs, labels)]
        out_names = sorted({o for d in data for o in d.outputs}, key=axis.outputs.index)
        warnings = [f"{d.label}: {n}" for d in data for n in d.notes]
        # identifiability of the measured inputs and motion, before anything is estimated
        diagnosis = ident.diagnose(axis.regressors(recs), derived=axis.derived)
        warnings += diagnosis.warnings
        fix = {k: v for k, v in _checked_fix(self.fix, MODEL_PARAMETERS, ALL_OUTPUTS).items()
               if k in axis.parameters or (k.startswith("bias_") and k[5:] in out_names)}
        t0 = time.perf_counter()
        starts, start_info = start_values(self.start, axis, recs)
        start_seconds = time.perf_counter() - t0
        setup = _Setup(axis, recs, data, out_names, diagnosis, fix, bias_outputs(self.biases, axis, out_names),
                       warnings, start_info, start_seconds)
        setup.lay_out(starts, bool(self.estimate_initial_state))
        setup.problem = self._problem(setup)
        if checked and not np.all(np.isfinite(setup.problem.residuals(setup.theta)[0])):
            raise FlightIDError(f"{self.title}, {axis.name} axis: the model diverges at the start values (simulation overflows); "
                                "give other start values (--start), fix the unstable derivatives, or leave the axis out (--axis)")
        return setup

    def _accuracy(self, setup: "_Setup", theta: np.ndarray) -> dict:
        """Noise covariance, Fisher information and the bounds at the optimum (:func:`_stds`)."""
        problem, free, names = setup.problem, setup.free, setup.names
        E, _ = problem.residuals(theta)
        R = _noise_covariance(E, problem, self.noise_covariance)
        S = problem.jacobian(theta, free)
        fidx = np.where(free)[0]
        fnames = [names[i] for i in fidx]
        F = _fisher(S, R) + problem.prior_precision(free)
        cov, null_groups, no_info = _covariance(F, fnames)
        blocks = self.jackknife_blocks if problem.jackknife_follows else 0
        stds = _stds(S, E, R, F, cov, problem, fidx, len(names), self.colored_residual_correction, blocks)
        corr = _correlation(stds["cov_colored"] if stds["colored"] else cov)
        return {"R": R, "fnames": fnames, "null_groups": null_groups, "no_info": no_info, "corr": corr, "cov": cov,
                "share": information_share(S, R, fnames, setup.axis.parameters, problem.out_names), **stds}

    def _assemble(self, setup: "_Setup", run: dict, acc: dict, timings: dict) -> tuple[dict, dict, list, dict]:
        """The axis's part of the estimate: parameter table, coefficient fit, warnings and
        diagnostics (with the combinations and the fit of the outputs)."""
        theta, names, std, parameters = run["theta"], setup.names, acc["std_used"], setup.axis.parameters
        unident = dict(setup.unident)
        combos = _fisher_combinations(acc["null_groups"], acc["no_info"], theta, names, unident, parameters)
        params = _parameter_table(theta, std, setup.free, setup.fix, unident, parameters)
        combos.update(_input_combinations(setup.diagnosis, setup.fix, theta, std, names, params, setup.axis))
        E, Y = setup.problem.residuals(theta)
        fnames, corr = acc["fnames"], acc["corr"]
        pairs = [{"a": fnames[a], "b": fnames[b], "correlation": float(corr[a, b])}
                 for a in range(len(fnames)) for b in range(a + 1, len(fnames)) if abs(corr[a, b]) > FLAG_CORRELATION]
        warnings = setup.warnings + [f"{pr['a']} and {pr['b']} are strongly correlated ({pr['correlation']:+.3f})"
                                     for pr in pairs if pr["a"] in parameters and pr["b"] in parameters]
        if not run["converged"]:
            warnings.append(f"{self.title} did not converge: {run['divergence']['reason']}")
        if unident:
            warnings.append("not identifiable from these data: " + ", ".join(sorted(unident, key=parameters.index)))
        diagnostics = self._diagnostics(setup, run, acc, pairs, timings)
        diagnostics["outputs_fit"] = _output_fit(setup.problem, E, Y)
        warnings += dominant_output_warnings(diagnostics, acc["share"])
        diagnostics["residual_coherence"] = _coherence(setup.problem, E)
        for key, value in (("fixed", setup.fix), ("combinations", combos),
                           ("unidentifiable", {k: unident[k] for k in parameters if k in unident})):
            if value:
                diagnostics[key] = value
        return params, coefficient_fit(setup.recs, params, setup.axis.name), warnings, diagnostics

    def _diagnostics(self, setup: "_Setup", run: dict, acc: dict, pairs: list, timings: dict) -> dict:
        return _fit_diagnostics(self, setup, run, acc, pairs, timings)  # a method: FilterError adds to it

    def _problem(self, setup: "_Setup") -> "_Problem":
        """The stacked residuals and sensitivities of the setup's parameter vector."""
        return _Problem(setup.data, setup.kinds, self.sensitivities)

    def _noise_update(self, problem: "_Problem", theta: np.ndarray, E: np.ndarray, R_old) -> tuple:
        """(theta, residuals, R) after R is re-estimated from the residuals ``E`` of ``theta``
        (``R_old`` the one before, None at the start); output error changes nothing else."""
        return theta, E, _noise_covariance(E, problem, self.noise_covariance)

    @staticmethod
    def _small_step(problem: "_Problem", step: np.ndarray, theta: np.ndarray, free: np.ndarray) -> bool:
        """Converged by the step: no free parameter moved by more than 1e-9 of itself."""
        return float(np.max(np.abs(step[free]) / (np.abs(theta[free]) + 1e-3))) < 1e-9

    def _iterate(self, problem: "_Problem", theta: np.ndarray, free: np.ndarray, max_iterations=None) -> dict:
        """Gauss-Newton with R re-estimated each iteration, step halving, then Levenberg-Marquardt
        (at most ``max_iterations``, default the estimator's)."""
        E, _ = problem.residuals(theta)
        theta, E, R = self._noise_update(problem, theta, E, None)
        cost = _log_det(R)
        history, whistory = [math.exp(cost) if cost > -700 else 0.0], [_weighted(E, R)]
        counts = {"cost_increases": 0, "step_halvings": 0, "levenberg_marquardt_steps": 0}
        converged, reason, it, cond, change = False, None, 0, None, np.inf
        cap = self.max_iterations if max_iterations is None else min(max_iterations, self.max_iterations)
        for it in range(1, cap + 1):
            S = problem.jacobian(theta, free)
            cand, En, cond, at_minimum, promised = _lower_cost(problem, theta, free, E, R, S, counts)
            if cand is None:  # no direction lowers the cost: at the minimum to numerical precision, or stuck
                converged = at_minimum
                reason = None if at_minimum else "no step reduces the cost (stuck); try other start values"
                break
            step = cand - theta
            theta, E, R_new = self._noise_update(problem, cand, En, R)
            cost_new = _log_det(R_new)
            change = abs(math.expm1(cost_new - cost)) if cost_new - cost < 700 else np.inf
            if cost_new > cost + 1e-12:
                counts["cost_increases"] += 1
            R, cost = R_new, cost_new
            history.append(math.exp(cost) if cost > -700 else 0.0)
            whistory.append(_weighted(E, R))
            if change < self.tolerance or self._small_step(problem, step, theta, free):
                converged = not self.checks_stall or promised is None or promised < STALL_RATIO
                reason = None if converged else STALLED.format(promised)
                break
        if not converged and reason is None:
            reason = f"iteration cap ({cap}) reached, last relative cost change {change:.3g}"
        divergence = {"diverged": (not converged) and counts["cost_increases"] > 0, "reason": reason, **counts}
        return {"theta": theta, "iterations": it, "converged": converged, "cost_history": history, "log_det_R": cost,
                "weighted_history": whistory, "divergence": divergence, "fisher_condition": cond}


def _fit_diagnostics(est: OutputError, setup: "_Setup", run: dict, acc: dict, pairs: list, timings: dict) -> dict:
    """The diagnostics of one axis's fit: convergence, noise, the stds and their source, correlations,
    identifiability, the model as fitted (``est``'s options) and the timings."""
    names, free, theta, parameters = setup.names, setup.free, run["theta"], setup.axis.parameters
    aero_free = [n for n in acc["fnames"] if n in parameters]
    fnames, corr = acc["fnames"], acc["corr"]
    free_aero = [n for n in parameters if free[names.index(n)]]
    return {
        "iterations": run["iterations"],
        "converged": run["converged"],
        "cost_history": run["cost_history"],
        "weighted_cost_history": run["weighted_history"],
        "cost": "det(R), the determinant of the estimated noise covariance (maximum likelihood)",
        "divergence": run["divergence"],
        "noise_covariance": _noise_dict(acc["R"], setup.out_names),
        "std_source": _std_source(acc),
        "cramer_rao_std": {n: _finite(acc["std_plain"][names.index(n)]) for n in free_aero},
        "colored_residual_std": ({n: _finite(acc["std_colored"][names.index(n)]) for n in free_aero}
                                 if acc["colored"] else None),
        "jackknife_std": ({n: _finite(acc["std_jackknife"][names.index(n)]) for n in free_aero}
                          if acc["jackknife"] else None),
        "correlation": {"parameters": aero_free,
                        "matrix": [[float(corr[fnames.index(a), fnames.index(b)]) for b in aero_free]
                                   for a in aero_free]},
        "high_correlations": pairs,
        "fisher_condition_number": run.get("fisher_condition"),
        "identifiability": setup.diagnosis.to_dict(),
        "start": setup.start_info,
        "model": {"axis": setup.axis.name, "outputs": setup.out_names, "substeps": est.substeps,
                  "records": _records_info(setup, theta, acc["std_used"]),
                  "biases_estimated": sorted(setup.bias_outputs, key=setup.axis.outputs.index),
                  "initial_state_estimated": bool(est.estimate_initial_state),
                  "noise_covariance": est.noise_covariance, "sensitivities": setup.problem.sensitivities},
        "free_parameters": len(fnames),
        "samples": int(sum(d.n for d in setup.data)),
        "timings": timings,
    }


# ---------------------------------------------------------------------------------------------
# Options, parameter layout and the pieces of the result
# ---------------------------------------------------------------------------------------------
#: Iterations that screen an alternative input hold (``input_hold="auto"``).
HOLD_SCREEN_ITERATIONS = 4


def with_ls_disagreement(est: OutputError, fit: AxisFit, recs: list[FlightRecord], axis) -> AxisFit:
    """``fit`` of ``est``, where its ``ls_disagreement`` asks, with each derivative's std widened
    by its method disagreement with least squares on the same records
    (:func:`~flightid.statistics.with_disagreement`: the model-structure error that moves output
    error's values with the manoeuvre, which no within-record resampling sees); what changed in
    ``diagnostics["ls_disagreement"]`` and the std's source. The offsets (``*_0``) are left as
    they are: output error shares their information with its output biases and initial state,
    least squares does not, so the two need not agree on them where the model is right. Off by
    default (``ls_disagreement``): the disagreement cannot say which method is off, so where least
    squares is biased (noise or gusts in its regressors) it widens a right std too."""
    if not est.ls_disagreement:
        return fit
    ls = LeastSquares(axis=axis.name, model=axis.spec).fit(recs)
    widened = {}
    for p, entry in fit.parameters.items():
        if (p in ls.parameters and not p.endswith("_0") and entry.get("std") and ls.std(p)
                and entry.get("value") is not None):
            std = float(with_disagreement(entry["std"], ls.std(p), entry["value"] - ls.value(p)))
            if std > entry["std"]:
                widened[p] = {"std_before": entry["std"], "ls_value": ls.value(p), "ls_std": ls.std(p)}
                entry["std"] = std
    fit.diagnostics["ls_disagreement"] = widened
    fit.diagnostics["std_source"] = f"{fit.diagnostics.get('std_source', '')}, ls disagreement".lstrip(", ")
    return fit


def input_holds(choice: str, axis, recs: list[FlightRecord]) -> tuple:
    """The input holds ``input_hold=choice`` tries on the records: all where "auto" finds the
    control inputs piecewise constant, else linear."""
    if choice != "auto":
        return (choice,)
    stepped = all(piecewise_constant(r[c]) for r in recs for c in axis.controls if r.has(c))
    return INPUT_HOLDS if stepped else ("linear",)


def piece_edges(t: np.ndarray, seconds: float) -> list[int]:
    """Sample indices where the equal pieces of about ``seconds`` that ``t`` is cut into begin, and
    its length last ([0, len(t)]: one piece, for a record shorter than 1.5 ``seconds``)."""
    n = max(1, int(round((t[-1] - t[0]) / float(seconds))))
    return [int(e) for e in np.linspace(0, len(t), n + 1).astype(int)] if n > 1 else [0, len(t)]


def segmented(recs: list[FlightRecord], seconds) -> list[FlightRecord]:
    """The records cut into pieces of about ``seconds`` each (:func:`piece_edges`), each named
    ``NAME@T0s``; None: the records as they are."""
    if seconds is None:
        return list(recs)
    out = []
    for r in recs:
        t = r.t
        edges = piece_edges(t, seconds)
        if len(edges) == 2:
            out.append(r)
            continue
        for a, b in zip(edges[:-1], edges[1:]):
            piece = r.window(t[a], t[b - 1])
            piece.name = f"{r.name}@{t[a]:g}s"
            out.append(piece)
    return out


def _coefficient_start(start, model) -> dict | None:
    """Start values of the coefficient form: given ones (a dict or an estimate file) over those the
    model file's state table gives; the rest from the equation-error fit
    (:func:`~flightid.models.kirchhoff.fit_coefficients`)."""
    states = model.spec.state_models.values() if model.spec else ()
    own = {k: v for m in states for k, v in getattr(m, "given", {}).items()}
    if isinstance(start, dict):
        return {**own, **_start_dict(start)}
    if isinstance(start, (str, Path)) and str(start) not in ("ls", "delta-refined"):
        return {**own, **{k: v for k, v in Estimate.read(start).values().items() if k in MODEL_PARAMETERS}}
    return own or None


def check_outputs(option: str, outputs) -> None:
    """A list of output names, else a one-line error naming the option."""
    known = ALL_OUTPUTS + (COEFFICIENT_OUTPUTS if option == "outputs" else ())
    if isinstance(outputs, str) or not all(isinstance(o, str) for o in outputs):
        raise FlightIDError(f"{option} must be a list of outputs (known: {', '.join(known)})")
    bad = [o for o in outputs if o not in known]
    if bad:
        raise FlightIDError(f"{option}: unknown output '{bad[0]}' (known: {', '.join(known)})")


def _checked_fix(fix, parameters, out_names) -> dict:
    """The fixed values as numbers, each one of ``parameters`` or ``bias_<output>``."""
    if fix is not None and not isinstance(fix, dict):
        raise FlightIDError(f"fix must be a dict {{name: value}}, got {fix!r}")
    out = {}
    for k, v in (fix or {}).items():
        try:
            v = float(v)
        except (TypeError, ValueError):
            raise FlightIDError(f"fixed value of {k} is not a number: {v!r}") from None
        if not (k in parameters or (k.startswith("bias_") and k[5:] in out_names)):
            raise FlightIDError(f"cannot fix '{k}': not one of the {len(LATERAL_PARAMETERS)} lateral or "
                                f"{len(LONGITUDINAL_PARAMETERS)} longitudinal parameters or bias_<output> "
                                f"(outputs: {', '.join(out_names)})")
        out[k] = v
    return out


def _start_dict(start: dict) -> dict:
    """User start values {name: value or {"value": ...}} as numbers."""
    given = {}
    for k, v in start.items():
        if k not in MODEL_PARAMETERS:
            raise FlightIDError(f"start value for unknown parameter '{k}' (known: {', '.join(MODEL_PARAMETERS)})")
        try:
            given[k] = float(v["value"] if isinstance(v, dict) else v)
        except (TypeError, ValueError, KeyError):
            raise FlightIDError(f"start value of {k} is not a number: {v!r}") from None
    return given


def bias_outputs(biases, axis, out_names) -> set:
    """The outputs whose biases are estimated (``biases`` as OutputError takes it)."""
    if biases == "default":
        return {o for o in axis.default_biases if o in out_names}
    if biases == "all":
        return set(out_names)
    if biases == "none":
        return set()
    return set(biases) & set(out_names)


def start_values(start, axis, recs) -> tuple[dict, dict]:
    """Start values of the axis's derivatives (``start`` as OutputError takes it) and where they
    came from."""
    start = "ls" if start is None else start
    if isinstance(start, (str, Path)) and str(start) in ("ls", "delta-refined"):
        if start == "delta-refined" and axis.name == "lateral":
            from .delta_refined import RefinedDelta  # deferred: its networks compile numba kernels an ls start needs not

            delta = RefinedDelta(axis="lateral")
            delta.jackknife_blocks = 0  # the values only
            values = delta.fit(recs).values()
            return values, {"source": start, "values": values}
        # a model's own start values (a stall model's fit to the coefficients) win over least squares
        values = {**_state_starts(axis), **LeastSquares(axis=axis.name, model=axis.spec).fit(recs).values(),
                  **axis.start_values(recs)}
        source = "ls" if start == "ls" else "ls (delta-refined starts the lateral axis only)"
        return values, {"source": source, "values": values}
    if isinstance(start, dict):
        given, source = _start_dict(start), "user values"
    else:
        given, source = Estimate.read(start), f"estimate file {start}"
        source += f" ({given.method})"
        given = given.values()
    values = {k: v for k, v in given.items() if k in axis.parameters}
    if any(p not in values for p in axis.parameters):  # the model's own start values only where needed
        own = {**_state_starts(axis), **axis.start_values(recs)}
        values.update({k: v for k, v in own.items() if k not in values})
    missing = [p for p in axis.parameters if p not in values]
    if missing:
        ls = LeastSquares(axis=axis.name, model=axis.spec).fit(recs).values()
        values.update({p: ls[p] for p in missing})
        source += f"; least squares for {', '.join(missing)}"
    return values, {"source": source, "values": values}


def _state_starts(axis) -> dict:
    """Start values of the internal states' parameters (the model file's, :mod:`~flightid.models.states`)."""
    spec = axis.spec
    return {k: v for m in (spec.state_models.values() if spec else ()) for k, v in m.start_values().items()}


class _Setup:
    """Per-fit state of one axis: the prepared records and the parameter vector's layout (the
    axis's derivatives, then per record the initial state and the output biases)."""

    def __init__(self, axis, recs, data, out_names, diagnosis, fix, bias_outputs, warnings, start_info, start_seconds):
        self.axis = axis
        self.recs, self.data, self.out_names, self.diagnosis = recs, data, out_names, diagnosis
        self.fix, self.bias_outputs, self.warnings = fix, bias_outputs, warnings
        self.start_info, self.start_seconds = start_info, start_seconds
        self.names, self.kinds, self.unident = [], [], {}
        self.theta = self.free = self.problem = None

    def lay_out(self, start_values: dict, estimate_initial_state: bool) -> None:
        values, free = [], []

        def add(name, kind, value, is_free):
            self.names.append(name)
            self.kinds.append(kind)
            values.append(float(value))
            free.append(bool(is_free))

        bad = self.diagnosis.unidentifiable()
        group_lead = {m: g for g in self.diagnosis.groups for m in g["members"][1:]}
        for p in self.axis.parameters:
            x = p.partition("_")[2]
            v, is_free = start_values.get(p, 0.0), True
            if p in self.fix:
                v, is_free = self.fix[p], False
            elif x in bad:
                self.unident[p] = bad[x]
                if x in group_lead:      # carried by the group's lead input
                    v, is_free = 0.0, False
                elif x in self.diagnosis.unexcited:
                    is_free = False
            add(p, ("aero",) + self.axis.index(p), v, is_free)
        for i, d in enumerate(self.data):
            x0 = d.measured_initial_state()
            used = d.model.states_used(d.outputs)
            for k, s in enumerate(self.axis.states):
                add(f"{s}[{d.label}]", ("x0", i, k), x0[k], estimate_initial_state and used[k])
            for o in d.outputs:
                if o in self.bias_outputs or f"bias_{o}" in self.fix:
                    add(f"bias_{o}[{d.label}]", ("bias", i, d.outputs.index(o)), self.fix.get(f"bias_{o}", 0.0),
                        f"bias_{o}" not in self.fix)
        self.theta, self.free = np.array(values), np.array(free)


def _lower_cost(problem: "_Problem", theta, free, E, R, S, counts: dict) -> tuple:
    """A step from ``theta`` that lowers the weighted cost (with the problem's prior term, if
    any: :meth:`_Problem.prior_cost`): the minimum-norm Gauss-Newton step
    (directions with almost no information are not moved along), halved up to 10 times, then
    Levenberg-Marquardt steps of growing damping towards the gradient. Returns (theta, E) of
    the accepted step or (None, None), the Fisher condition number, and whether, without a
    step, theta is at the minimum to numerical precision (else: stuck)."""
    F = _fisher(S, R) + problem.prior_precision(free)
    g = _gradient(S, E, R) - problem.prior_gradient(theta, free)
    if not (np.all(np.isfinite(F)) and np.all(np.isfinite(g))):  # sensitivities overflowing: no direction
        return None, None, float("inf"), False
    d = np.sqrt(np.diag(F))
    d[d == 0] = 1.0
    w, U = _eigh(F / np.outer(d, d))
    cond = float(w[-1] / max(w[0], 1e-300))
    keep = w > NULL_EIGENVALUE * w[-1] * 1e-4
    gs = g / d
    J0 = _weighted(E, R) + problem.prior_cost(theta)

    def trial(step_free):
        cand = theta.copy()
        cand[free] += step_free
        En, _ = problem.residuals(cand)
        Jn = _weighted(En, R) + problem.prior_cost(cand) if np.all(np.isfinite(En)) else np.inf
        return cand, En, Jn

    step = (U[:, keep] @ ((U[:, keep].T @ gs) / w[keep])) / d
    predicted = float(np.sum((U[:, keep].T @ gs) ** 2 / w[keep]))  # the quadratic model's fall, full step
    alpha = 1.0
    for _ in range(10):
        cand, En, Jn = trial(alpha * step)
        if Jn < J0:
            return cand, En, cond, False, _stall_ratio(predicted, J0 - Jn, J0)
        alpha *= 0.5
        counts["step_halvings"] += 1
    for lam in (1e-3, 1e-2, 1e-1, 1.0, 10.0, 100.0, 1e3):
        counts["levenberg_marquardt_steps"] += 1
        cand, En, Jn = trial((U @ ((U.T @ gs) / (w + lam))) / d)
        if Jn < J0:
            return cand, En, cond, False, None
    rel_grad = float(np.max(np.abs(gs))) / max(J0, 1e-300) ** 0.5
    return None, None, cond, bool(J0 < 1e-20 * len(E) or rel_grad < 1e-6), None


def _stall_ratio(predicted: float, achieved: float, J0: float) -> float | None:
    """How many times the cost's fall the Gauss-Newton model promised (``predicted``, for the
    full step) exceeds the fall a step achieved, where the promise is not negligible (above
    :data:`STALL_PROMISE` of the cost ``J0``), else None. A large ratio with a small change of
    the cost is a stall, not a minimum: the sensitivities do not describe the cost near theta."""
    if predicted <= STALL_PROMISE * J0:
        return None
    return predicted / max(achieved, 1e-300)


def _fisher_combinations(null_groups, no_info, theta, names, unident: dict, parameters) -> dict:
    """Parameters the Fisher information does not determine, into ``unident``; the identifiable
    combinations of the inseparable groups with their bounds."""
    for name in no_info:
        if name in parameters:
            unident.setdefault(name, "the outputs do not depend on it (no information in the data)")
    combos = {}
    for grp in null_groups:
        members = list(grp["members"])
        aero = [m for m in members if m in parameters]
        label = " + ".join(f"{w:.4g}*{m}" if abs(w - 1) > 1e-3 else m for m, w in grp["combination"].items())
        for m in aero:
            unident.setdefault(m, f"inseparable in the Fisher information ({', '.join(members)}); "
                                  f"only combinations such as {label} are identifiable")
        if aero:
            combos[label] = {"value": float(sum(w * theta[names.index(m)] for m, w in grp["combination"].items())),
                             "std": grp["std"]}
    return combos


def _parameter_table(theta, std, free, fix, unident, parameters) -> dict:
    params = {}
    for j, p in enumerate(parameters):
        entry = {"value": float(theta[j]), "std": _finite(std[j])}
        if not free[j]:
            entry["std"] = None
            if p in fix:
                entry["fixed"] = True
        if p in unident:
            entry["identifiable"] = False
            entry["std"] = None
        params[p] = entry
    return params


def _input_combinations(diagnosis, fix, theta, std, names, params, axis) -> dict:
    """Combinations of inputs that moved together (the group lead carries them); the members'
    values in ``params`` set to the minimum-norm split, which is not an estimate."""
    combos = {}
    for g in diagnosis.groups:
        lead = g["members"][0]
        for c in axis.coefficients:
            lead_name = f"{c}_{lead}"
            if lead_name in fix or lead_name not in names or any(f"{c}_{m}" not in params for m in g["members"]):
                continue
            j = names.index(lead_name)
            combos[diagnosis.combination_name(c, g)] = {"value": float(theta[j]), "std": _finite(std[j])}
            w = np.array([g["ratios"][m] for m in g["members"]])
            for m, wm in zip(g["members"], w):
                params[f"{c}_{m}"]["value"] = float(theta[j] * wm / (w @ w))
    return combos


def _records_info(setup: _Setup, theta, std) -> dict:
    """Per record: initial state and output biases with their bounds, outputs, kinematics."""
    names, out = setup.names, {}
    for d in setup.data:
        idx = {s: names.index(f"{s}[{d.label}]") for s in setup.axis.states}
        bias_idx = {o: names.index(f"bias_{o}[{d.label}]") for o in d.outputs if f"bias_{o}[{d.label}]" in names}
        out[d.label] = {"name": d.record.name,
                        "initial_state": {s: float(theta[j]) for s, j in idx.items()},
                        "initial_state_std": {s: _finite(std[j]) for s, j in idx.items()},
                        "biases": {o: float(theta[j]) for o, j in bias_idx.items()},
                        "biases_std": {o: _finite(std[j]) for o, j in bias_idx.items()},
                        "outputs": d.outputs, **d.model.describe(), "samples": d.n}
    return out


# ---------------------------------------------------------------------------------------------
# The stacked problem over all records
# ---------------------------------------------------------------------------------------------
class _Problem:
    """Residuals and sensitivities of the parameter vector over all records."""

    def __init__(self, data: list[_Record], kinds: list[tuple], sensitivities: str):
        self.data = data
        self.kinds = kinds
        # analytic where the axis's model has them and the problem's outputs are its plain
        # simulation (a subclass whose _model differs falls back to differences)
        self.analytic = (sensitivities == "auto" and type(self)._model is _Problem._model
                         and all(d.model.has_sensitivities() for d in data))
        self.central = sensitivities in ("central", "auto")
        self.sensitivities = "analytic" if self.analytic else "central" if self.central else "forward"
        self.aero = [(j, k[1], k[2]) for j, k in enumerate(kinds) if k[0] == "aero"]
        self.axis = data[0].axis
        self.out_names = sorted({o for d in data for o in d.outputs}, key=self.axis.outputs.index)
        # rows of the stacked residual table: record i, output column -> global output index
        self.offsets = np.cumsum([0] + [d.n for d in data])
        self.gcols = [np.array([self.out_names.index(o) for o in d.outputs]) for d in data]
        self.mask = np.zeros((self.offsets[-1], len(self.out_names)), dtype=bool)
        for i, d in enumerate(data):
            self.mask[self.offsets[i]:self.offsets[i + 1], self.gcols[i]] = True

    #: the model's outputs include the output biases (else they are added, their sensitivities exact)
    biases_inside = False
    #: whether one Gauss-Newton step per deleted block follows the fit (the block jackknife applies)
    jackknife_follows = True

    def prior_precision(self, free: np.ndarray):
        """Precision matrix of a Gaussian prior on the free parameters, added to the Fisher
        information (0: maximum likelihood, no prior)."""
        return 0.0

    def prior_cost(self, theta: np.ndarray) -> float:
        """The prior's term of the weighted cost, theta' P theta (0: no prior)."""
        return 0.0

    def prior_gradient(self, theta: np.ndarray, free: np.ndarray):
        """P theta over the free parameters: half the gradient of :meth:`prior_cost` (0: no prior)."""
        return 0.0

    def unpack(self, theta: np.ndarray):
        """(D, initial states, output biases) of the parameter vector."""
        D = np.zeros((len(self.axis.rows), len(self.axis.columns)))
        for j, a, b in self.aero:
            D[a, b] = theta[j]
        states = [np.zeros(len(self.axis.states)) for _ in self.data]
        biases = [np.zeros(len(d.outputs)) for d in self.data]
        for j, k in enumerate(self.kinds):
            if k[0] == "x0":
                states[k[1]][k[2]] = theta[j]
            elif k[0] == "bias":
                biases[k[1]][k[2]] = theta[j]
        return D, states, biases

    def _model(self, i: int, parts) -> np.ndarray:
        """The measured outputs of record ``i``'s model (without the biases) from :meth:`unpack`'s parts."""
        d = self.data[i]
        D, states = parts[0], parts[1]
        return d.simulate(D, states[i])[:, d.cols]

    def residuals(self, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Stacked residuals z - y and model outputs y, (N, n_outputs); unmeasured cells are 0."""
        parts = self.unpack(theta)
        E = np.zeros(self.mask.shape)
        Y = np.zeros(self.mask.shape)
        for i, d in enumerate(self.data):
            y = self._model(i, parts)
            if not self.biases_inside:
                y = y + parts[2][i]
            rows = slice(self.offsets[i], self.offsets[i + 1])
            Y[rows, self.gcols[i]] = y
            E[rows, self.gcols[i]] = d.z - y
        return E, Y

    def _step(self, theta: np.ndarray, j: int) -> tuple[float, list]:
        """Finite-difference step of parameter j and the records whose outputs it moves."""
        k = self.kinds[j]
        if k[0] in ("x0", "bias"):
            return 1e-7 * max(abs(theta[j]), 0.01), [k[1]]  # rad, rad/s; the biases' units
        return 1e-6 * max(abs(theta[j]), 0.05), range(len(self.data))

    def jacobian(self, theta: np.ndarray, free: np.ndarray) -> np.ndarray:
        """Output sensitivities dy/dtheta (N, n_outputs, n_free): analytic where
        :attr:`analytic` says, else by finite differences of the compiled model (exact for
        biases added to its outputs)."""
        if self.analytic:
            return self._analytic_jacobian(theta, free)
        fidx = np.where(free)[0]
        S = np.zeros(self.mask.shape + (len(fidx),))
        parts = self.unpack(theta)
        base = [self._model(i, parts) for i in range(len(self.data))] if not self.central else None
        for col, j in enumerate(fidx):
            k = self.kinds[j]
            if k[0] == "bias" and not self.biases_inside:
                i = k[1]
                S[self.offsets[i]:self.offsets[i + 1], self.gcols[i][k[2]], col] = 1.0
                continue
            h, targets = self._step(theta, j)
            tp, tm = theta.copy(), theta.copy()
            tp[j] += h
            tm[j] -= h
            plus, minus = self.unpack(tp), self.unpack(tm) if self.central else None
            for i in targets:
                yp = self._model(i, plus)
                sens = (yp - self._model(i, minus)) / (2 * h) if self.central else (yp - base[i]) / h
                S[self.offsets[i]:self.offsets[i + 1], self.gcols[i], col] = sens
        S[~np.isfinite(S)] = 0.0
        return S

    #: kinds of parameter beyond the derivatives, initial states and biases (a subclass's), whose
    #: analytic columns :meth:`_extra_sensitivity` gives
    extra_kinds: tuple = ()

    def _record_sensitivities(self, i: int, parts) -> np.ndarray:
        """All outputs' analytic sensitivities of record ``i`` from :meth:`unpack`'s parts."""
        d = self.data[i]
        return d.model.sensitivities(parts[0], parts[1][i], d.substeps)

    def _extra_sensitivity(self, Si: np.ndarray, kind: tuple) -> np.ndarray:
        """The column of a parameter of :attr:`extra_kinds` from the record's sensitivities ``Si``."""
        raise NotImplementedError(kind)

    def _analytic_jacobian(self, theta: np.ndarray, free: np.ndarray) -> np.ndarray:
        """:meth:`jacobian` from the axis model's analytic sensitivities (columns: the
        derivative matrix's entries row by row, then the initial state)."""
        fidx = np.where(free)[0]
        S = np.zeros(self.mask.shape + (len(fidx),))
        parts = self.unpack(theta)
        D = parts[0]
        width = D.shape[1]
        for i, d in enumerate(self.data):
            Si = self._record_sensitivities(i, parts)[:, d.cols, :]
            rows = slice(self.offsets[i], self.offsets[i + 1])
            for col, j in enumerate(fidx):
                k = self.kinds[j]
                if k[0] == "aero":
                    S[rows, self.gcols[i], col] = Si[:, :, k[1] * width + k[2]]
                elif k[0] in self.extra_kinds:
                    S[rows, self.gcols[i], col] = self._extra_sensitivity(Si, k)
                elif k[1] == i and k[0] == "x0":
                    S[rows, self.gcols[i], col] = Si[:, :, D.size + k[2]]
                elif k[1] == i:  # an output bias, added to the outputs
                    S[rows, self.gcols[i][k[2]], col] = 1.0
        S[~np.isfinite(S)] = 0.0
        return S


# ---------------------------------------------------------------------------------------------
# Likelihood pieces
# ---------------------------------------------------------------------------------------------
def _noise_covariance(E: np.ndarray, problem: _Problem, kind: str) -> np.ndarray:
    """Maximum-likelihood R from the residuals (per output, over the samples that have it)."""
    counts = problem.mask.sum(axis=0).astype(float)
    z_var = np.array([np.var(np.concatenate([d.z[:, list(d.outputs).index(o)] for d in problem.data
                                              if o in d.outputs])) for o in problem.out_names])
    floor = RELATIVE_VARIANCE_FLOOR * np.maximum(z_var, 1e-12)
    if kind == "full" and np.all(problem.mask):
        R = E.T @ E / len(E)
        R[np.diag_indices_from(R)] = np.maximum(np.diag(R), floor)
        return R
    var = np.sum(E * E, axis=0) / counts
    return np.diag(np.maximum(var, floor))


def _log_det(R: np.ndarray) -> float:
    sign, logdet = np.linalg.slogdet(R)
    return float(logdet) if sign > 0 else float("inf")


def _weighted(E: np.ndarray, R: np.ndarray) -> float:
    """Sum over samples of e' R^-1 e."""
    if not np.all(np.isfinite(E)):
        return float("inf")
    return float(np.sum((E @ np.linalg.inv(R)) * E))


def _fisher(S: np.ndarray, R: np.ndarray) -> np.ndarray:
    """S' R^-1 S summed over the samples. By einsum's own loop, not BLAS: a product of this
    shape is one that BLAS spreads over threads, which on a shared machine wait (spinning) for
    far more CPU than the product costs."""
    W = np.linalg.inv(R)
    if np.count_nonzero(W - np.diag(np.diag(W))) == 0:
        return np.einsum("kjp,kjq->pq", S * np.diag(W)[None, :, None], S)
    SW = np.einsum("kjp,ji->kip", S, W)
    return np.einsum("kip,kiq->pq", SW, S)


def _gradient(S: np.ndarray, E: np.ndarray, R: np.ndarray) -> np.ndarray:
    W = np.linalg.inv(R)
    return np.einsum("kjp,kj->p", S, E @ W)


def _eigh(M: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Eigenvalues and eigenvectors of the symmetric ``M``; where numpy's LAPACK driver does not
    converge (it happened on a finite, unit-scaled Fisher information of 32 parameters),
    scipy's relatively robust representation driver."""
    try:
        return np.linalg.eigh(M)
    except np.linalg.LinAlgError:
        import scipy.linalg  # deferred: only where numpy's eigh fails; scipy.linalg is slow to import

        return scipy.linalg.eigh(M, driver="evr")


def _covariance(F: np.ndarray, fnames: list[str]) -> tuple[np.ndarray, list[dict], list[str]]:
    """Inverse Fisher information (pseudo-inverse across null directions), the null directions
    as groups of parameters with their identifiable combination, and the parameters without
    any information."""
    n = len(fnames)
    diag = np.diag(F).copy()
    no_info_idx = [i for i in range(n) if not diag[i] > 1e-300 or not np.isfinite(diag[i])]
    d = np.sqrt(np.where(diag > 0, diag, 1.0))
    Fs = F / np.outer(d, d)
    for i in no_info_idx:
        Fs[i, :] = 0.0
        Fs[:, i] = 0.0
        Fs[i, i] = 1.0
    w, U = _eigh(Fs)
    null = w < NULL_EIGENVALUE * max(w[-1], 1e-300)
    inv_w = np.where(null, 0.0, 1.0 / np.where(null, 1.0, w))
    cov = (U * inv_w) @ U.T / np.outer(d, d)
    for i in no_info_idx:
        cov[i, :] = 0.0
        cov[:, i] = 0.0
        cov[i, i] = np.inf
    groups = []
    for k in np.where(null)[0]:
        v = U[:, k]
        members = [fnames[i] for i in range(n) if abs(v[i]) > 0.1 and i not in no_info_idx]
        if len(members) < 2:
            continue
        idx = [fnames.index(m) for m in members]
        # the identifiable combination within the group: its best-determined direction
        sub = Fs[np.ix_(idx, idx)]
        ws, Us = np.linalg.eigh(sub)
        u = Us[:, -1] / d[idx]
        u = u / u[np.argmax(np.abs(u))]
        std = float(1.0 / math.sqrt(ws[-1]) * np.linalg.norm(u * d[idx])) if ws[-1] > 0 else None
        groups.append({"members": members, "combination": {m: float(c) for m, c in zip(members, u)}, "std": std})
    return cov, groups, [fnames[i] for i in no_info_idx]


def _colored_covariance(S, E, R, cov, problem: _Problem) -> np.ndarray:
    """Cramer-Rao covariance corrected for coloured residuals (Morelli & Klein; SIDPAC's
    ``m_colores``): F^-1 [sum_st S_s' R^-1 Ree(s - t) R^-1 S_t] F^-1, Ree(k) the residuals'
    covariance matrix at lag k within each record, the cross-covariances of the outputs
    included (:func:`~flightid.statistics.cross_sandwich`): the outputs of one model share its
    errors (theta's residual is the integral of q's), and left out, their agreement would
    count as independent evidence."""
    Ri = np.linalg.inv(R)
    p = S.shape[2]
    M = np.zeros((p, p))
    for i in range(len(problem.data)):
        rows = slice(problem.offsets[i], problem.offsets[i + 1])
        cols = problem.gcols[i]
        A = np.einsum("jk,tkp->tjp", Ri[np.ix_(cols, cols)], S[rows][:, cols, :])
        M += cross_sandwich(A, E[rows][:, cols])
    finite = np.all(np.isfinite(cov), axis=0)
    out = np.full_like(cov, np.inf)
    c = cov[np.ix_(finite, finite)]
    out[np.ix_(finite, finite)] = c @ M[np.ix_(finite, finite)] @ c
    return out


def _stds(S, E, R, F, cov, problem: _Problem, fidx, n: int, colored: bool, blocks: int) -> dict:
    """The stds of the ``n`` parameters (free at ``fidx``): the Cramer-Rao bound ``cov``, the
    coloured-residual bound (where ``colored``), the block jackknife's (``blocks`` per record; 0:
    none) and the one reported: the wider of the first two, the jackknife's where significantly
    wider (:func:`~flightid.statistics.with_structure_error`)."""
    std_plain, std_colored, std_jackknife = (np.full(n, np.nan) for _ in range(3))
    std_plain[fidx] = np.sqrt(np.clip(np.diag(cov), 0, None))
    std_used, cov_colored, jk, count = std_plain.copy(), None, None, 0
    if colored:
        # the correction only ever widens the bounds: below the plain bound it is the
        # scatter of the residual's autocovariance estimate, not information
        cov_colored = _colored_covariance(S, E, R, cov, problem)
        std_colored[fidx] = np.sqrt(np.clip(np.diag(cov_colored), 0, None))
        std_used = np.fmax(std_plain, std_colored)
    if blocks:
        jk, count = _jackknife_covariance(S, E, R, F, problem, blocks)
        std_jackknife[fidx] = np.where(np.isfinite(std_plain[fidx]), np.sqrt(np.clip(np.diag(jk), 0, None)), np.nan)
        std_used = with_structure_error(std_used, std_jackknife, count)
    return {"cov_colored": cov_colored, "colored": bool(colored), "std_plain": std_plain, "std_colored": std_colored,
            "std_jackknife": std_jackknife, "jackknife": bool(blocks), "std_used": std_used,
            "cov_jackknife": jk, "jackknife_count": count}


def _jackknife_covariance(S, E, R, F, problem: _Problem, blocks: int) -> np.ndarray:
    """Delete-a-block jackknife covariance of the free parameters (:func:`~flightid.statistics.block_jackknife`)
    and the number of blocks:
    each record in ``blocks`` blocks, each deletion one Gauss-Newton step from the estimate on
    the information ``F`` (the prior's included) less the block's."""
    A = np.einsum("tjp,jk->tkp", S, np.linalg.inv(R))
    starts = block_starts(np.diff(problem.offsets), blocks)
    G = np.add.reduceat(np.einsum("tkp,tk->tp", A, E), starts, axis=0)
    Fb = np.stack([np.einsum("tkp,tkq->pq", A[a:b], S[a:b]) for a, b in zip(starts, np.r_[starts[1:], len(E)])])
    return block_jackknife(F, G, Fb), len(starts)


def _std_source(acc: dict) -> str:
    """Which bounds the reported std is the widest of."""
    kinds = ["cramer_rao"] + (["colored_residual"] if acc["colored"] else []) + (["block_jackknife"] if acc["jackknife"] else [])
    return f"max({', '.join(kinds)})" if len(kinds) > 1 else kinds[0]


def _correlation(cov: np.ndarray) -> np.ndarray:
    sd = np.sqrt(np.clip(np.diag(cov), 0, None))
    ok = np.isfinite(sd) & (sd > 0)
    corr = np.eye(len(sd))
    corr[np.ix_(ok, ok)] = cov[np.ix_(ok, ok)] / np.outer(sd[ok], sd[ok])
    return np.clip(corr, -1.0, 1.0)


def _output_fit(problem: _Problem, E: np.ndarray, Y: np.ndarray) -> dict:
    """Per output channel: the residual statistics (:func:`~flightid.statistics.residual_statistics`),
    Theil's inequality coefficient U and the number of samples."""
    out = {}
    for j, o in enumerate(problem.out_names):
        m = problem.mask[:, j]
        e, y = E[m, j], Y[m, j]
        z = y + e
        out[o] = {**residual_statistics(e, z), "theil_u": theil_inequality(z, y), "n": int(m.sum())}
    return out


def _coherence(problem: _Problem, E: np.ndarray) -> dict:
    """How much the outputs' residuals move together: the share of their correlation matrix's
    trace in its largest eigenvalue (1/m for m independent residuals, 1 for one common cause),
    over the samples where every output but h (the integral of the others' motion) is measured."""
    cols = [j for j, o in enumerate(problem.out_names) if o != "h"]
    rows = np.all(problem.mask[:, cols], axis=1)
    X = E[rows][:, cols]
    sd = X.std(axis=0)
    if len(cols) < 2 or X.shape[0] < 3 or not np.all(sd > 0):
        return {"first_component_share": None, "outputs": len(cols)}
    w = np.linalg.eigvalsh(np.corrcoef(X.T))
    return {"first_component_share": float(w[-1] / w.sum()), "outputs": len(cols)}


def _noise_dict(R: np.ndarray, out_names) -> dict:
    out = {"diagonal": {o: float(R[j, j]) for j, o in enumerate(out_names)},
           "std": {o: float(math.sqrt(R[j, j])) for j, o in enumerate(out_names)}}
    if np.count_nonzero(R - np.diag(np.diag(R))):
        out["matrix"] = R.tolist()
        out["order"] = list(out_names)
    return out


def _finite(x) -> float | None:
    x = float(x)
    return x if math.isfinite(x) else None


# ---------------------------------------------------------------------------------------------
def simulate_outputs(estimate: Estimate, record: FlightRecord, axis: str | None = None,
                     fitted_state: bool = True, model=None) -> pd.DataFrame:
    """Model outputs of ``estimate`` over ``record``'s inputs and time points: t and the
    record's outputs of ``axis`` (None: of each axis whose parameters the estimate has), with
    the output biases and initial state the estimate found for that record (by name; for an
    estimate of another method or record: the measured initial state and no biases). With
    ``fitted_state`` False (a record the model is validated on): always the record's measured
    initial state and no biases. The model is that of the estimate's parameter names (extra
    terms included: :func:`~flightid.models.axis.estimate_axis_model`) or of the model file ``model``."""
    if axis is not None:
        check_choice("axis", axis, AXES)
    models = {a: estimate_axis_model(a, estimate.parameters, model, stall_hysteresis(estimate)) for a in AXES}
    axes = [axis] if axis else [a for a, m in models.items() if all(p in estimate.parameters for p in m.parameters)]
    out = {"t": record.t}
    for a in axes or ["lateral"]:  # neither axis complete: say what the lateral model lacks
        out.update(_simulated_axis(estimate, record, models[a], fitted_state))
    return pd.DataFrame(out)


def _simulated_axis(estimate: Estimate, record: FlightRecord, axis, fitted_state: bool = True) -> dict:
    """{output: model output} of one axis's model for :func:`simulate_outputs`."""
    missing = [p for p in axis.parameters if p not in estimate.parameters]
    unusable = [p for p in axis.parameters if p in estimate.parameters and not _is_number(estimate.parameters[p].get("value"))]
    if missing or unusable:
        raise FlightIDError(f"estimate lacks {'' if missing else 'a value of '}parameter(s) "
                            f"{', '.join(missing or unusable)} needed to simulate the model")
    record.check(axis.stage)
    model = axis_diagnostics(estimate.diagnostics or {}, axis.name).get("model") or {}
    infos = model.get("records") or {} if model.get("axis", "lateral") == axis.name else {}
    info = None
    for label, inf in infos.items():
        if label == record.name or inf.get("name") == record.name:
            info = inf
            break
    if info is None and len(infos) == 1:
        info = next(iter(infos.values()))
    if not fitted_state:
        info = None
    kin = (info or {}).get("kinematics", "auto")
    d = _Record(record, record.name, axis, None, kin, int(model.get("substeps", 1)), model.get("input_hold", "linear"))
    D = axis.derivative_matrix({p: estimate.value(p) for p in axis.parameters})
    if info is not None:
        s = info["initial_state"]
        x0 = np.array([s[k] for k in axis.states])
        biases = info.get("biases", {})
    else:
        x0, biases = d.measured_initial_state(), {}
    y = d.simulate(D, x0)
    return {o: y[:, axis.outputs.index(o)] + float(biases.get(o, 0.0)) for o in axis.outputs if record.has(o)}


def _is_number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
