"""Filter-error maximum-likelihood estimation: output error with process noise on the states.

Jategaonkar's formulation (Flight Vehicle System Identification, ch. 5): the output-error
model of each axis (:mod:`~flightid.models.axis`) with process noise ``F w`` on its integrated states
(lateral v, p, r, phi; longitudinal u, w, q, theta; the stall model's separation point x where
``process_noise`` names it), ``F`` diagonal and estimated, and a
steady-state Kalman filter in the loop. The state predicted for each sample is corrected by
the innovations, ``x_hat = x_pred + K (z - y_pred)`` (:func:`~flightid.models.lateral.filter_record`,
:func:`~flightid.models.longitudinal.filter_record`, sharing the model functions and the RK4 step of the
simulation). The gain ``K = P C' R^-1`` comes from the steady-state Riccati equation
``A P + P A' - P C' R^-1 C P / dt + F F' = 0``, A and C the model linearised numerically about
the record's first sample (the stall model: its sample of largest measured alpha, where the
separation moves; :func:`~flightid.models.kirchhoff.filter_record` corrects x with the rest), R the
covariance of the innovations.

The likelihood is output error's with the innovations for the residuals: the derivatives,
output biases, initial states and F are adjusted by the same Gauss-Newton / Levenberg-Marquardt
steps with R held fixed (the innovations' sensitivities include the gain's dependence on the
parameters: analytic for the contract's models and a model file's terms, the filter's own
sensitivity recursion with the gain's derivative by differences of the Riccati solution,
:meth:`_FilterProblem.jacobian`; else finite differences of the whole filter); R is then
re-estimated from the innovations and F compensated for R's change (Maine and Iliff's
heuristic, Jategaonkar eq. 5.41) before the next step. A
filter whose predicted output covariance ``C P C'`` reaches R (no room left for measurement
noise) is refused as a step. Cramer-Rao bounds come from the innovations' Fisher information.

With ``process_noise="zero"`` (or F estimated as zero) the gain is zero and the method is
output error (:mod:`.output_error`), whose setup, parameter table, identifiability, fit per
coefficient and result it shares.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..errors import FlightIDError
from ..models.axis import AXIS_MODELS
from ..records.steady import STABILISER_BAND
from ..statistics import JACKKNIFE_BLOCKS
from .output_error import OutputError, _finite, _log_det, _noise_covariance, _Problem
from .stall_stages import filter_kept

#: Every state process noise can drive, over both axes, and the stall model's separation point x
#: (named here: the estimators import no stall model, :mod:`~flightid.models.kirchhoff`).
NOISE_STATES = tuple(dict.fromkeys(s for m in AXIS_MODELS.values() for s in m.noise_states)) + ("x",)
#: Process-noise increment per sample of each state at the start, relative to the smallest
#: change of that state the measurements resolve (their noise std over the output's sensitivity).
NOISE_START = 0.3
#: An F below this fraction of its start value is taken as zero and no longer estimated: the
#: likelihood is even in F, so near zero the Gauss-Newton model of it (slope and curvature both
#: vanishing with F) stops lowering the cost while the scaled gradient stays finite.
NOISE_DROPPED = 1e-3
#: Mean weighted square of the innovations, e' R^-1 e per measured value (1 when they have the
#: covariance R), above which a filter counts as running away from the data: the nonlinear model
#: drifting from the point its gain was designed at (real data with large F).
RUNAWAY = 100.0
#: Level of the likelihood-ratio test of the estimated process noise against none: below it
#: the data do not support process noise and the answer is output error's (the steady-state
#: gain of an unstable mode, a slow spiral, stays finite however small F is, and would
#: otherwise move the estimates on calm data).
NOISE_TEST_LEVEL = 0.01
#: Process noise needs the output-error residuals to share a common component: the largest
#: eigenvalue of their correlation matrix above this many times the share 1/m of m independent
#: ones (:func:`_coherent`; the likelihood ratio alone takes coloured sensor noise for process noise).
COHERENCE_FACTOR = 2.0


@njit(cache=True)
def steady_state_covariance(A, C, FF, RI, dt):
    """P of ``A P + P A' - P C' RI C P / dt + FF = 0`` by Potter's method (Jategaonkar eq.
    5.15-5.17): the Hamiltonian's eigenvectors of its eigenvalues with positive real parts,
    partitioned [E11; E21], give P = -E11 E21^-1."""
    n = A.shape[0]
    H = np.zeros((2 * n, 2 * n))
    H[:n, :n] = A
    H[:n, n:] = -FF
    H[n:, :n] = -(C.T @ RI @ C) / dt
    H[n:, n:] = -A.T
    w, V = np.linalg.eig(H.astype(np.complex128))
    E = V[:, np.argsort(w.real)[n:]]
    return np.real(-E[:n] @ np.linalg.inv(E[n:]))


class _FilterProblem(_Problem):
    """Innovations and their sensitivities: the state-corrected model of each record, with the
    gain of the parameters' linearised model and the innovation covariance ``R``."""

    biases_inside = True

    def __init__(self, data, kinds, sensitivities, free):
        super().__init__(data, kinds, sensitivities)
        #: (parameter index, state index) of each F, and the indices of those estimated
        self.noise = [(j, k[1]) for j, k in enumerate(kinds) if k[0] == "noise"]
        self.free = free
        self.free_noise = [j for j, _ in self.noise if free[j]]
        #: the last revision of R was refused (no filter with it follows the data)
        self.stalled = False
        #: the states whose F went to zero (:data:`NOISE_DROPPED`)
        self.dropped = []
        #: innovation covariance the gains are computed with (None: no correction)
        self.R = None
        #: per state, the size of F the data resolve (its start value): the floor of its
        #: finite-difference step, above the noise of the gain's solution for an F near zero
        self.noise_scale = np.full(len(self.axis.noise_states), 1e-4)
        # analytic: the filter's own sensitivity recursion, the gain's sensitivities by differences
        self.analytic = sensitivities == "auto" and all(d.model.has_filter_sensitivities() for d in data)
        self.sensitivities = "analytic" if self.analytic else "central" if self.central else "forward"

    def unpack(self, theta: np.ndarray):
        """(D, initial states, output biases, diagonal of F)."""
        F = np.zeros(len(self.axis.noise_states))
        for j, m in self.noise:
            F[m] = theta[j]
        return super().unpack(theta) + (F,)

    def _step(self, theta, j):
        k = self.kinds[j]
        if k[0] == "noise":
            return 1e-3 * max(abs(theta[j]), self.noise_scale[k[1]]), range(len(self.data))
        return super()._step(theta, j)

    @property
    def jackknife_follows(self) -> bool:
        """The block jackknife only where no process noise is kept (the output-error answer): with
        a filter in the loop, one Gauss-Newton step per deleted block does not follow the gain."""
        return not self.free_noise

    def riccati(self, i: int, parts):
        """(P, A, C, R) of record ``i``: the steady-state covariance of the predicted states,
        the linearised model, the innovation covariance of its outputs; P is None where the
        Riccati equation has no solution or C P C' reaches R."""
        D, states, _, F = parts
        d = self.data[i]
        A, C = d.model.linearised(D, states[i], d.cols)
        R = self.R[np.ix_(self.gcols[i], self.gcols[i])]
        try:
            P = steady_state_covariance(A, C, np.diag(F * F), np.linalg.inv(R), d.model.h)
        except np.linalg.LinAlgError:
            return None, A, C, R
        if not np.all(np.isfinite(P)) or np.any(np.einsum("ij,jk,ik->i", C, P, C) >= np.diag(R)):
            return None, A, C, R
        return P, A, C, R

    def gain(self, i: int, parts) -> np.ndarray | None:
        """Kalman gain (integrated states x measured outputs) of record ``i``; zero without
        process noise, None for an infeasible filter."""
        d = self.data[i]
        F = parts[3]
        if self.R is None or not np.any(F):
            return d.model.full_gain(np.zeros((len(F), len(d.cols))))
        P, _, C, R = self.riccati(i, parts)
        if P is None:
            return None
        return d.model.full_gain(P @ C.T @ np.linalg.inv(R))

    def _model(self, i: int, parts) -> np.ndarray:
        d = self.data[i]
        D, states, biases = parts[0], parts[1], parts[2]
        K = self.gain(i, parts)
        if K is None:
            return np.full((d.n, len(d.cols)), np.inf)
        if not np.any(K):
            return d.simulate(D, states[i])[:, d.cols] + biases[i]
        return d.model.filter(D, states[i], d.z, d.cols, biases[i], K, d.substeps)[:, d.cols] + biases[i]

    def jacobian(self, theta: np.ndarray, free: np.ndarray) -> np.ndarray:
        """Innovation sensitivities (N, n_outputs, n_free). Analytic where :attr:`analytic` says:
        the filter's sensitivity recursion (the axis model's ``filter_sensitivities``: the state's
        sensitivities carried through the model and corrected by ``dK e + K de`` at every sample),
        with the steady-state gain's own sensitivities dK by central differences of the gain (the
        linearisation and the Riccati solution, no simulation): exact but for dK's difference
        error. Else, and for models without them, central (or forward) differences of the whole filter."""
        if not self.analytic:
            return super().jacobian(theta, free)
        fidx = np.where(free)[0]
        S = np.zeros(self.mask.shape + (len(fidx),))
        parts = self.unpack(theta)
        for i in range(len(self.data)):
            S[self.offsets[i]:self.offsets[i + 1], self.gcols[i], :] = self._record_jacobian(i, parts, theta, fidx)
        S[~np.isfinite(S)] = 0.0
        return S

    def _column(self, j: int, i: int, parts) -> int | None:
        """Column of parameter j in record i's analytic sensitivities (D's entries, the initial
        state, the biases, the process noise), None where it does not move the record."""
        k, D, nx, m = self.kinds[j], parts[0], len(parts[1][i]), len(self.data[i].cols)
        if k[0] == "aero":
            return k[1] * D.shape[1] + k[2]
        if k[0] == "noise":
            return D.size + nx + m + k[1]
        if k[1] != i:
            return None
        return D.size + k[2] if k[0] == "x0" else D.size + nx + k[2]

    def _record_jacobian(self, i: int, parts, theta: np.ndarray, fidx) -> np.ndarray:
        """Record i's sensitivities (n, its outputs, n_free): the filter's, or with no gain the
        simulation's (its biases added to the outputs); zero for an infeasible filter."""
        d, (D, states, biases, F) = self.data[i], parts
        out = np.zeros((d.n, len(d.cols), len(fidx)))
        K = self.gain(i, parts)
        if K is None:
            return out
        filtered = bool(np.any(K))
        if filtered:
            dK = self._gain_sensitivities(i, parts, theta, fidx, K.shape)
            Si = d.model.filter_sensitivities(D, states[i], d.z, d.cols, biases[i], K, dK, d.substeps)[:, d.cols, :]
        else:
            Si = d.model.sensitivities(D, states[i], d.substeps)[:, d.cols, :]
        for col, j in enumerate(fidx):
            c, k = self._column(j, i, parts), self.kinds[j]
            if c is None or k[0] == "noise" and not filtered:
                continue
            if k[0] != "bias" or filtered:
                out[:, :, col] = Si[:, :, c]  # a bias steers the filtered state through the gain
            if k[0] == "bias":
                out[:, k[2], col] += 1.0  # and is in its output: y + bias is the measured output's model
        return out

    def _gain_sensitivities(self, i: int, parts, theta: np.ndarray, fidx, shape) -> np.ndarray:
        """dK (states, outputs, record i's analytic parameters) by central differences of the gain
        alone (the biases do not move it; inf where a neighbouring filter is infeasible); ``parts``
        is ``theta`` unpacked."""
        D, nx = parts[0], len(parts[1][i])
        dK = np.zeros(shape + (D.size + nx + shape[1] + len(parts[3]),))
        for j in fidx:
            c = self._column(j, i, parts)
            if c is None or self.kinds[j][0] == "bias":
                continue
            h = self._gain_step(theta, j)
            tp, tm = theta.copy(), theta.copy()
            tp[j] += h
            tm[j] -= h
            Kp, Km = self.gain(i, self.unpack(tp)), self.gain(i, self.unpack(tm))
            dK[:, :, c] = np.inf if Kp is None or Km is None else (Kp - Km) / (2 * h)
        return dK

    def _gain_step(self, theta: np.ndarray, j: int) -> float:
        """Step of parameter j in the gain's differences: the process noise's as in :meth:`_step`;
        1e-4 relative for the others, far above the Riccati solution's round-off (the whole filter's
        steps, made for a simulation's, would leave it in dK), the gain smooth in them."""
        k = self.kinds[j]
        if k[0] == "noise":
            return self._step(theta, j)[0]
        return 1e-4 * max(abs(theta[j]), 0.01 if k[0] == "x0" else 0.05)

    def sensitivity_squares(self, parts) -> np.ndarray:
        """Per integrated state and output: C^2 summed over the records (global output order)."""
        out = np.zeros((len(self.axis.noise_states), len(self.out_names)))
        for i, d in enumerate(self.data):
            _, C = d.model.linearised(parts[0], parts[1][i], d.cols)
            out[:, self.gcols[i]] += (C * C).T
        return out


class FilterError(OutputError):
    """Filter-error maximum-likelihood estimator (process noise, steady-state Kalman filter).

    The options are output error's (:class:`~.output_error.OutputError`), the noise covariance
    being that of the innovations and ``tolerance`` 1e-4 by default (R is revised with relaxation
    between the Gauss-Newton steps, and the gain with it: a looser test than output error's), and:

    process_noise : "estimate" (default: F on every integrated rigid-body state of the axis), "zero"
        (no process noise: output error), or a list of the states whose F is estimated (one state:
        its name), the others zero (lateral v, p, r, phi; longitudinal u, w, q, theta; with the
        stall model also x, its separation point).
    model : a model file or the built-in ``"kirchhoff"`` stall model, as output error takes them.
        With the stall model the separation point x is a state of the filter: propagated by the
        model's lag, linearised with the rigid-body states (at the record's largest measured
        alpha, :meth:`~flightid.models.kirchhoff.KirchhoffAxis.linearisation_state`) so that the
        steady-state gain has a row for x and the innovations correct it; the sensitivities are
        central differences of the whole filter. The stall options (``separation``, ``stabiliser``,
        ``stabiliser_band``) act as in output error: stage 2 of the two stages is the filter, and
        where it keeps process noise the rule of what stage 2 holds is applied again with its own
        bounds (:func:`~.stall_stages.held_by_the_filter`).
    segments : seconds, as output error takes it: each record filtered in pieces of about that
        length, each with its own initial state and biases (None: whole).
    outputs : output channels to match, as output error takes them (default: all of the axis's
        the record has); the stall model's coefficient form (["CL", "CD", "Cm"]) is refused: the
        filter corrects the flown states, and that form flies none.

    The block jackknife (``jackknife_blocks``) widens the stds only where no process noise is
    kept. The estimated F (diagonal, per sqrt(s) in the states' SI units), with Cramer-Rao bounds,
    the measurement-noise variances ``R - C P C'`` and the gain are in the diagnostics
    (``process_noise``, ``measurement_noise``, ``kalman_gain``).
    """

    method = "fem"
    title = "filter error"
    #: R is revised with relaxation and the gain follows it, so the Gauss-Newton step's promise
    #: on the weighted cost need not vanish at the minimum: no stall check
    checks_stall = False

    def __init__(self, start="ls", fix=None, outputs: list[str] | None = None, biases="default", estimate_initial_state=True,
                 max_iterations=50, tolerance=1e-4, colored_residual_correction=True, noise_covariance="diagonal",
                 kinematics="auto", substeps=1, sensitivities="auto", axis="auto", input_hold="auto",
                 jackknife_blocks=JACKKNIFE_BLOCKS, model=None, process_noise="estimate", segments=None,
                 separation="auto", stabiliser_band=STABILISER_BAND, stabiliser="input", ls_disagreement=False):
        given = locals()  # output error's options
        super().__init__(**{n: given[n] for n in OutputError._param_names() if n in given})
        self.process_noise = process_noise

    def _checked_options(self) -> None:
        super()._checked_options()
        pn = _one_or_more(self.process_noise)
        if pn in ("estimate", "zero"):
            return
        if not isinstance(pn, (list, tuple)) or not all(isinstance(s, str) for s in pn):
            raise FlightIDError(f"process_noise must be 'estimate', 'zero' or a list of states; got {pn!r}")
        bad = [s for s in pn if s not in NOISE_STATES]
        if bad:
            raise FlightIDError(f"process_noise: unknown state '{bad[0]}' (known: {', '.join(NOISE_STATES)})")

    def _noise_estimated(self, axis) -> list[bool]:
        pn = _one_or_more(self.process_noise)
        if pn == "estimate":
            return [s not in axis.noise_by_name for s in axis.noise_states]
        if pn == "zero":
            return [False] * len(axis.noise_states)
        return [s in pn for s in axis.noise_states]

    def _fit_model(self, axis, recs) -> tuple[dict, dict, list, dict]:
        """The filter-error fit, kept where the likelihood ratio against the same model without
        process noise is significant (NOISE_TEST_LEVEL) and that model's residuals move together
        as process noise makes them (:func:`_coherent`); otherwise that output-error fit."""
        noisy = super()._fit_model(axis, recs)
        if not any(self._noise_estimated(axis)):
            return noisy
        calm = type(self)(**{**self.get_params(), "process_noise": "zero"})._fit_model(axis, recs)
        test = {**_noise_test(noisy[3], calm[3], sum(self._noise_estimated(axis))), **_coherent(calm[3])}
        test["significant"] = test["significant"] and test["coherent"]
        kept = noisy if test["significant"] else calm
        kept[3]["process_noise"]["test"] = test
        if not test["significant"]:
            stalled = "" if test["converged_with_noise"] else "the filter-error fit did not converge and "
            why = (f"likelihood ratio {test['likelihood_ratio']:.3g} below {test['critical']:.3g}"
                   if test["likelihood_ratio"] <= test["critical"] else
                   f"the output-error residuals do not move together: {test['first_component_share']:.2f} of their "
                   f"correlation in one component, at most {test['coherence_needed']:.2f}: coloured measurement noise")
            kept[2].append(f"{axis.name}: {stalled}process noise is not supported by the data ({why}): "
                           "the output-error estimate")
        return kept

    def _fit_filter(self, axis, recs) -> tuple[dict, dict, list, dict]:
        """The filter-error fit alone, without the test against output error (the stall's two
        stages: a fit again of a model whose process noise a test has kept)."""
        return super()._fit_model(axis, recs)

    def _problem(self, setup) -> _FilterProblem:
        """The output-error layout with F appended (zero, free where estimated)."""
        estimated = self._noise_estimated(setup.axis)
        for m, s in enumerate(setup.axis.noise_states):
            setup.names.append(f"F_{s}")
            setup.kinds.append(("noise", m))
        setup.theta = np.concatenate([setup.theta, np.zeros(len(estimated))])
        setup.free = np.concatenate([setup.free, estimated])
        return _FilterProblem(setup.data, setup.kinds, self.sensitivities, setup.free)

    def _noise_update(self, problem: _FilterProblem, theta, E, R_old) -> tuple:
        """R from the innovations; F started (R_old None) or compensated for R's change; the
        innovations of the new gains (F halved while the filter is infeasible or runs away;
        where that does not help, R is kept and the fit marked stalled)."""
        R = _noise_covariance(E, problem, self.noise_covariance)
        given, theta, dropped = theta, theta.copy(), []
        if R_old is not None:
            dropped = _drop_vanishing_noise(problem, theta)
        free_noise = problem.free_noise
        if free_noise:
            c2 = problem.sensitivity_squares(problem.unpack(theta))
            if R_old is None:
                start = _start_noise(problem, c2, np.diag(R))
                problem.noise_scale = np.where(start > 0, start, problem.noise_scale)
                theta[free_noise] = start[[m for j, m in problem.noise if j in free_noise]]
            else:
                w_old, ratio = 1.0 / np.diag(R_old), np.sqrt(np.diag(R) / np.diag(R_old))
                den = c2 @ w_old
                comp = np.where(den > 0, (c2 @ (w_old * ratio)) / np.where(den > 0, den, 1.0), 1.0)
                theta[free_noise] *= comp[[m for j, m in problem.noise if j in free_noise]]
        problem.R = R
        E_new, _ = problem.residuals(theta)
        for _ in range(10):
            if _followed(problem, E_new, R, theta) or not free_noise:
                break
            theta[free_noise] *= 0.5
            E_new, _ = problem.residuals(theta)
        if R_old is not None and not _followed(problem, E_new, R, theta):
            for j in dropped:  # undone: the fit stays where its last step left it
                problem.free[j] = True
                problem.free_noise.append(j)
                problem.dropped.pop()
            problem.R, problem.stalled = R_old, True
            return given, E, R_old
        return theta, E_new, R

    def _iterate(self, problem: _FilterProblem, theta, free, max_iterations=None) -> dict:
        run = super()._iterate(problem, theta, free, max_iterations)
        if problem.stalled:
            run["converged"] = False
            run["divergence"]["reason"] = ("R could not be revised: no filter with the innovations' covariance "
                                           "follows the data (C P C' above R, or innovations far beyond R)")
        return run

    def _stall_bounds(self, model, recs, values: dict, fix: dict, diagnostics: dict) -> dict | None:
        """{parameter: std} of the free parameters filter error reports at ``values`` (the held ones
        free, ``fix`` fixed) with the process noise and the innovations' covariance of the fit
        whose ``diagnostics`` are given, its input hold, without iterating (the stall's two stages:
        :func:`~.stall_stages.held_by_the_filter`); None where that fit kept no process noise or
        its filter is infeasible or diverges there on a record (the model without the filter may
        diverge at a filter's values: the start is not checked without it)."""
        if not filter_kept(diagnostics):
            return None
        probe = type(self)(**{**self.get_params(), "start": values, "fix": fix, "jackknife_blocks": 0,
                              "separation": "free"})
        setup = probe._prepare(model, recs, diagnostics["model"]["input_hold"], checked=False)
        theta = setup.theta.copy()
        for s, f in diagnostics["process_noise"]["F"].items():
            theta[setup.names.index(f"F_{s}")] = f
        setup.problem.R = _covariance_of(diagnostics["noise_covariance"], setup.problem.out_names)
        if not np.all(np.isfinite(setup.problem.residuals(theta)[0])):
            return None
        acc = probe._accuracy(setup, theta)
        return {n: float(acc["std_used"][i]) for i, n in enumerate(setup.names) if setup.free[i]}

    def _diagnostics(self, setup, run, acc, pairs, timings) -> dict:
        d = super()._diagnostics(setup, run, acc, pairs, timings)
        names, theta, problem = setup.names, run["theta"], setup.problem
        states = setup.axis.noise_states
        idx = [names.index(f"F_{s}") for s in states]
        d["cost"] = "det(R), the determinant of the innovations' covariance (maximum likelihood)"
        d["process_noise"] = {"F": {s: abs(float(theta[j])) for s, j in zip(states, idx)},
                              "std": {s: _finite(acc["std_used"][j]) if setup.free[j] else None
                                      for s, j in zip(states, idx)},
                              "estimated": [s for s, j in zip(states, idx) if setup.free[j]],
                              "dropped": list(problem.dropped),
                              "gain": "steady state, the model linearised about each record's "
                                      + setup.data[0].model.linearised_at}
        parts = problem.unpack(theta)
        if np.any(parts[3]) and problem.R is not None:
            P, _, C, R = problem.riccati(0, parts)
            if P is not None:
                d0 = setup.data[0]
                meas = np.diag(R) - np.einsum("ij,jk,ik->i", C, P, C)
                d["measurement_noise"] = {"variance": dict(zip(d0.outputs, map(float, meas))),
                                          "record": d0.label}
                K = problem.gain(0, parts)
                d["kalman_gain"] = {"states": list(states), "outputs": list(d0.outputs),
                                    "matrix": K[d0.model.noise_rows()].tolist()}
        return d


def _covariance_of(noise: dict, out_names) -> np.ndarray:
    """The noise covariance of an estimate's ``noise_covariance`` diagnostics over ``out_names``
    (all of them, in their own order: ``list(noise["diagonal"])``)."""
    if "matrix" in noise:
        order = [noise["order"].index(o) for o in out_names]
        return np.array(noise["matrix"])[np.ix_(order, order)]
    return np.diag([noise["diagonal"][o] for o in out_names])


def _noise_test(noisy: dict, calm: dict, dof: int) -> dict:
    """Likelihood ratio 2 (log L_fem - log L_oem) = sum over outputs of n (ln R_oem - ln R_fem)
    from the two fits' noise covariances, against the chi-square quantile of ``dof`` at
    1 - NOISE_TEST_LEVEL (conservative at the boundary F = 0)."""
    from scipy.stats import chi2  # deferred: scipy.stats is slow to import; only the noise test needs it

    def log_det(d: dict) -> float:
        nc = d["noise_covariance"]
        return _log_det(_covariance_of(nc, list(nc["diagonal"])))

    ratio = calm["samples"] * (log_det(calm) - log_det(noisy))
    critical = float(chi2.ppf(1.0 - NOISE_TEST_LEVEL, dof))
    return {"likelihood_ratio": float(ratio), "critical": critical, "dof": int(dof), "level": NOISE_TEST_LEVEL,
            "significant": bool(ratio > critical), "converged_with_noise": bool(noisy["converged"])}


def _coherent(calm: dict) -> dict:
    """Whether the output-error residuals move together as process noise would make them: noise on
    the states reaches every output through the dynamics, so their residuals share one common
    component, where measurement noise, coloured or not, is each sensor's own. Coherent: the
    largest eigenvalue of the residuals' correlation matrix holds more than
    :data:`COHERENCE_FACTOR` times the share 1/m of m independent residuals."""
    coherence = calm.get("residual_coherence") or {}
    share, m = coherence.get("first_component_share"), coherence.get("outputs") or 1
    needed = min(COHERENCE_FACTOR / m, 1.0)
    return {"first_component_share": share, "coherence_needed": needed,
            "coherent": bool(share is not None and share > needed)}


def _followed(problem: _FilterProblem, E: np.ndarray, R: np.ndarray, theta: np.ndarray) -> bool:
    """The filter follows the data: its innovations are finite and, where there is a filter (an
    F not zero), below RUNAWAY in R's measure. Without one they are output error's residuals,
    whatever their size."""
    if not np.all(np.isfinite(E)):
        return False
    if not any(theta[j] for j, _ in problem.noise):
        return True
    return float(np.sum((E @ np.linalg.inv(R)) * E)) < RUNAWAY * problem.mask.sum()


def _start_noise(problem: _FilterProblem, c2: np.ndarray, r: np.ndarray) -> np.ndarray:
    """Start values of F: per state, a process-noise increment per sample of NOISE_START times
    the smallest change of the state the outputs resolve, min_j sqrt(R_jj) / |C_jk|; zero for a
    state no output sees."""
    with np.errstate(divide="ignore"):
        resolved = np.sqrt(np.min(np.where(c2 > 0, r[None, :] / np.where(c2 > 0, c2, 1.0), np.inf), axis=1))
    dt = problem.data[0].model.h
    return np.where(np.isfinite(resolved), NOISE_START * resolved / math.sqrt(dt), 0.0)


def _drop_vanishing_noise(problem: _FilterProblem, theta: np.ndarray) -> list:
    """F of the states the data do not support (below NOISE_DROPPED of their start) set to
    zero and fixed, in ``theta`` and the problem's free set (the fit's, shared); their indices."""
    dropped = []
    for j, m in problem.noise:
        if j in problem.free_noise and abs(theta[j]) < NOISE_DROPPED * problem.noise_scale[m]:
            theta[j] = 0.0
            problem.free[j] = False
            problem.free_noise.remove(j)
            problem.dropped.append(problem.axis.noise_states[m])
            dropped.append(j)
    return dropped


def _one_or_more(process_noise):
    """``process_noise`` with one state's name (not "estimate" or "zero") as a list of that state."""
    if isinstance(process_noise, str) and process_noise not in ("estimate", "zero"):
        return [process_noise]
    return process_noise
