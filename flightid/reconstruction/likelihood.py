"""The maximum-likelihood estimator of the sensor errors (the filter-error method) and the
process-noise level, on one fit's data (the delay search over it: :mod:`.delays`).

A :class:`Fit` holds everything one ``FlightPathReconstruction.fit`` call works on (the
prepared records, noise levels, which parameters are free, fixed or held, the process-noise
multipliers), so that one estimator object can run any number of fits.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..errors import FlightIDError
from .data import NOISE_FLOOR, shift
from .filter import OUTPUTS, ekf, ekf_filterpy, rts
from .model import NEUTRAL, NK, NP, OBSERVATIONS, PSI, SENSOR_PARAMETERS, SENSOR_PARAMETER_NAMES, STATES, observe

#: Prior standard deviations of the parameters (biases in the channel's unit; scales -;
#: misalignment angles rad).
PARAMETER_PRIOR = {"ax": 0.5, "ay": 0.5, "az": 0.5, "p": 0.02, "q": 0.02, "r": 0.02,
                   "alpha": 0.05, "beta": 0.05, "alpha_scale": 0.2, "beta_scale": 0.2, "misalignment": 0.02}
#: Default additive process noise of the kinematic states, std per sqrt(s) (m/s, rad, m), and the groups whose level is
#: chosen by the likelihood as a multiple of it from :data:`PROCESS_NOISE_GRID`.
PROCESS_NOISE = {"u": 0.05, "v": 0.05, "w": 0.05, "phi": 2e-4, "theta": 2e-4, "psi": 2e-4, "h": 0.05}
STATE_GROUP = {"u": "velocity", "v": "velocity", "w": "velocity", "h": "height",
               "phi": "attitude", "theta": "attitude", "psi": "attitude"}
PROCESS_NOISE_GRID = 10.0 ** np.arange(-3.0, 2.01, 0.5)
#: With ``output_error``: input noise (std per sample) and additive process noise (per sqrt(s)) small enough
#: to make the filter an output-error method, large enough to keep its covariances regular.
OUTPUT_ERROR_NOISE = {"ax": 1e-4, "ay": 1e-4, "az": 1e-4, "p": 1e-6, "q": 1e-6, "r": 1e-6,
                      "u": 1e-4, "v": 1e-4, "w": 1e-4, "h": 1e-4, "phi": 1e-7, "theta": 1e-7, "psi": 1e-7}
#: A flow-angle scale factor is estimated only where the channel's variation over the records
#: is at least this many times its noise ...
MIN_SCALE_EXCITATION = 3.0
#: ... and at least this (rad, its std noise removed): a vane's scale error acts on the angle's
#: change, and over less than a tenth of a degree that is a change of thousandths of a degree,
#: far below what the kinematics (integrated accelerations, their biases free) resolve; a noise
#: estimate near its floor (a channel recorded almost clean) would otherwise pass any motion
MIN_SCALE_MOTION = 0.1 * math.pi / 180.0
#: ... and its estimated std is at most this; otherwise it is held at 1 (not identifiable).
MAX_SCALE_STD = 0.02
#: A misalignment angle whose estimated std exceeds this (rad, 0.17 deg) is held at 0: the
#: manoeuvres do not separate it from the biases (e.g. an accelerometer pitch angle, seen only
#: through az times the angle, is a second ax bias while az stays near -g).
MAX_MISALIGNMENT_STD = 3e-3
#: How a parameter held by the data is described, and its held value.
_HELD_AT = {"scale": "1", "misalignment": "0"}


@dataclass
class Fit:
    """One fit's data and state. ``opts``: the estimator's checked options (a namespace with
    the constructor's names); ``segs``: the prepared records."""

    opts: object
    segs: list
    sig_in: np.ndarray
    sig_z: np.ndarray
    requested: set                      # parameter names the options ask to estimate
    fixed: dict                         # parameter name -> value held by the user
    held: dict = field(default_factory=dict)          # name -> why the data cannot determine it
    process_scale: dict = field(default_factory=dict)   # process-noise multiplier by group

    @property
    def dt(self) -> float:
        return self.segs[0].record.dt

    # -- parameters --
    def prior_std(self) -> np.ndarray:
        """Prior std of each parameter, 0 where it is not free (not asked for, fixed or held)."""
        std = np.zeros(NP)
        for i, (kind, ch) in enumerate(SENSOR_PARAMETERS):
            name = SENSOR_PARAMETER_NAMES[i]
            if name in self.requested and name not in self.fixed and name not in self.held:
                std[i] = PARAMETER_PRIOR[{"bias": ch, "scale": ch + "_scale"}.get(kind, kind)]
        return std

    def free(self) -> np.ndarray:
        return np.where(self.prior_std() > 0)[0]

    def start(self) -> np.ndarray:
        """The parameter vector with every parameter neutral, the fixed ones at their values."""
        return self.with_held(NEUTRAL.copy())

    def with_held(self, params: np.ndarray) -> np.ndarray:
        """``params`` with the held parameters neutral and the fixed ones at their values."""
        out = params.copy()
        for i, name in enumerate(SENSOR_PARAMETER_NAMES):
            if name in self.held:
                out[i] = NEUTRAL[i]
            elif name in self.fixed:
                out[i] = self.fixed[name]
        return out

    def hold(self, name: str, why: str) -> None:
        """Hold parameter ``name`` at its neutral value because ``why``."""
        kind, ch = SENSOR_PARAMETERS[SENSOR_PARAMETER_NAMES.index(name)]
        what = ch.replace("_", " ") + " misalignment" if kind == "misalignment" else f"{kind} of {ch}"
        tail = (f"; the {ch} bias is then the offset at the records' mean {ch}" if kind == "scale"
                else "; the manoeuvres do not separate it from the biases")
        self.held[name] = f"{what} not identifiable: held at {_HELD_AT[kind]} ({why}){tail}"

    def hold_unexcited_scales(self) -> None:
        """Hold the flow-angle scale factors the data cannot determine because the channel hardly
        moves: its variation over all the records (noise removed) is less than
        ``MIN_SCALE_EXCITATION`` times its noise or less than ``MIN_SCALE_MOTION``. A scale factor
        then only trades against the bias (scale * x + bias with x nearly constant) and fits the
        noise: the filter's linearised parameter update regresses the measurement on a state
        estimate whose error is as large as the signal, which drags the scale towards 0 (an
        errors-in-variables bias) far outside its reported std, and a sideslip bias with it."""
        for ch in ("alpha", "beta"):
            if f"scale_{ch}" not in self.requested or f"scale_{ch}" in self.fixed:
                continue
            i = OBSERVATIONS.index(ch)
            x = np.concatenate([s.obs[:, i] for s in self.segs])
            x = x[np.isfinite(x)]
            if x.size == 0:
                continue
            noise = float(self.sig_z[i])
            signal = math.sqrt(max(float(np.var(x)) - noise ** 2, 0.0))
            if signal < MIN_SCALE_EXCITATION * noise:
                self.hold(f"scale_{ch}", f"{ch} hardly moves: its variation {signal:.2g} rad is {signal / noise:.2g} "
                                         f"times its noise {noise:.2g} rad, less than {MIN_SCALE_EXCITATION:g}")
            elif signal < MIN_SCALE_MOTION:
                self.hold(f"scale_{ch}", f"{ch} hardly moves: its variation {signal:.2g} rad is less than "
                                         f"{MIN_SCALE_MOTION:.2g} rad ({math.degrees(MIN_SCALE_MOTION):g} deg)")

    def hold_imprecise(self, cov) -> bool:
        """Hold the free scale factors whose estimated std (``cov``: covariance of the parameters)
        exceeds ``MAX_SCALE_STD``, and the one misalignment angle whose std exceeds
        ``MAX_MISALIGNMENT_STD`` by the largest factor: too uncertain to correct anything, and a
        sign that the estimate is fitting noise. (One angle at a time: the three angles of a
        triad are correlated with each other and with its biases, and holding the worst often
        leaves the others determined.) True when it held one."""
        sd = np.sqrt(np.maximum(np.diag(cov), 0.0))
        worst, excess = None, 1.0
        added = False
        for i in self.free():
            kind = SENSOR_PARAMETERS[i][0]
            if kind == "scale" and sd[i] > MAX_SCALE_STD:
                self.hold(SENSOR_PARAMETER_NAMES[i], f"its std would be {sd[i]:.2g}, more than {MAX_SCALE_STD:g}")
                added = True
            elif kind == "misalignment" and sd[i] / MAX_MISALIGNMENT_STD > excess:
                worst, excess = i, sd[i] / MAX_MISALIGNMENT_STD
        if worst is not None:
            self.hold(SENSOR_PARAMETER_NAMES[worst], f"its std would be {sd[worst]:.2g}, more than {MAX_MISALIGNMENT_STD:g}")
            added = True
        return added

    # -- noise --
    def process_var(self) -> np.ndarray:
        """Variances (per second) of the additive process noise of the kinematic states: the defaults (or the
        ``process_noise`` given), times the multipliers the likelihood chose for each group."""
        if self.opts.output_error:
            default = {k: OUTPUT_ERROR_NOISE[k] for k in STATES}
        else:
            default = dict(PROCESS_NOISE)
            default.update({k: float(v) for k, v in self.opts.process_noise.items()})
        std = np.array([default[s] * self.process_scale.get(STATE_GROUP[s], 1.0) for s in STATES])
        return std ** 2

    def residual_noise(self, res) -> None:
        """Observation noise re-estimated from the smoothed residuals (with the floor)."""
        xs, U, RF, Z = res["xs"], res["U"], res["RF"], res["Z"]
        zh = np.array([observe(xs[k], U[k], RF[k]) for k in range(len(xs))])
        e = Z - zh
        e[:, PSI] = (e[:, PSI] + np.pi) % (2 * np.pi) - np.pi
        for i, ch in enumerate(OBSERVATIONS):
            if ch in self.opts.noise:
                continue
            ok = np.isfinite(e[:, i])
            if ok.sum() > 10:
                self.sig_z[i] = max(float(np.sqrt(np.mean(e[ok, i] ** 2))), NOISE_FLOOR[ch])

    # -- the filter --
    def stack(self, delays, params, tail=0, head=0):
        """Concatenated inputs, delay-shifted observations, flow positions, segment starts and
        the initial kinematic states (from the first measurements, current parameter values).
        ``tail`` samples at each record's end and ``head`` at its start (negative delays) are
        left unobserved (so that the costs of all candidate delays in a search sum over the
        same samples)."""
        U = np.concatenate([s.inputs for s in self.segs])
        Zs, X0 = [], []
        for s in self.segs:
            z = s.obs.copy()
            for i, ch in enumerate(OBSERVATIONS):
                if delays.get(ch, 0.0):
                    z[:, i] = shift(s.t, z[:, i], delays[ch])
            if tail:
                z[-tail:] = np.nan
            if head:
                z[:head] = np.nan
            Zs.append(z)
            X0.append(self.opts.initial_state(z, s.inputs[0], s.flow_position, params))
        Z = np.concatenate(Zs)
        RF = np.concatenate([np.broadcast_to(s.flow_position, (len(s.t), 3)) for s in self.segs])
        starts = np.zeros(len(U), dtype=np.bool_)
        starts[np.cumsum([0] + [len(s.t) for s in self.segs[:-1]])] = True
        return U, Z, np.ascontiguousarray(RF), starts, np.array(X0)

    def run(self, delays, params, engine="numba", smooth=False, tail=0, augmented=True, head=0):
        """One filter pass (and the smoother with ``smooth``); with ``augmented`` the free
        parameters are filter states (prior as in :meth:`prior_std`), else all are fixed."""
        U, Z, RF, starts, X0 = self.stack(delays, params, tail, head)
        P0 = self.opts.initial_covariance()
        free = self.free() if augmented else np.zeros(0, dtype=np.int64)
        act = np.concatenate([np.arange(NK), NK + free]).astype(np.int64)
        P0par = np.diag(self.prior_std()[free] ** 2)
        x0 = np.concatenate([np.zeros(NK), params])
        args = (U, Z, RF, starts, X0, P0, x0, P0par, act, self.dt, self.sig_in ** 2, self.process_var(), self.sig_z ** 2)
        res = dict(zip(OUTPUTS, (ekf if engine == "numba" else ekf_filterpy)(*args)))
        if not np.isfinite(res["cost"]) or not np.all(np.isfinite(res["xf"])):
            raise FlightIDError("flight-path reconstruction diverged (non-finite states): check the units and "
                                "signs of the channels and the sensor positions")
        if smooth:
            res["xs"], res["Ps"] = rts(res["xf"], res["Pf"], res["xp"], res["Pp"], res["Fs"], act)
        res.update(U=U, Z=Z, RF=RF, starts=starts, act=act)
        return res

    @staticmethod
    def augmented_cov(res) -> np.ndarray:
        """Covariance of all parameters (zero rows for the fixed ones) from a smoothed
        augmented pass."""
        free = res["act"][NK:] - NK
        cov = np.zeros((NP, NP))
        cov[np.ix_(free, free)] = res["Ps"][0, NK:, NK:]
        return cov

    # -- maximum likelihood --
    def maximum_likelihood(self, delays, params):
        """Maximum-likelihood values of the free parameters (the filter-error method): the filter
        runs with the parameters fixed, and a Levenberg-Marquardt search minimises the sum of the
        squared whitened innovations, with their sensitivities by forward differences. The
        covariance is the inverse of the information matrix J'J (Cramer-Rao bound).

        Why not the augmented-state estimate: a parameter carried as a filter state is updated by
        a linearised regression on state estimates; where the data determine it weakly (the
        sideslip bias, known only through the attitude changes) that estimate lands many of its
        own stds away from the likelihood's maximum."""
        free = self.free()
        full = np.zeros((NP, NP))
        if len(free) == 0:
            return params, full, {"ml_iterations": 0}
        step = 1e-3 * self.prior_std()[free]  # first differences; then 0.1 std

        def evaluate(theta):
            pp = params.copy()
            pp[free] = theta
            r = self.run(delays, pp, augmented=False)
            e = r["wnu"][mask]
            cost = float(r["cost"])
            return e, cost, cost - float(e @ e)  # whitened innovations, cost, sum of ln det S

        mask = np.isfinite(self.run(delays, params, augmented=False)["wnu"])
        theta = params[free].copy()
        e0, c0, ld0 = evaluate(theta)
        lam, it, converged = 1e-3, 0, False
        cov = np.zeros((len(free), len(free)))
        for it in range(1, self.opts.max_iterations + 1):
            # The gradient of cost/2 is J'e (exact for the squares) plus half the gradient of
            # ln det S (the scale factors change S through H).
            J, dld = _sensitivities(evaluate, theta, e0, ld0, step)
            M = J.T @ J
            g = J.T @ e0 + 0.5 * dld
            try:
                cov = np.linalg.inv(M)
            except np.linalg.LinAlgError:
                cov = np.linalg.pinv(M)
            sd = np.sqrt(np.maximum(np.diag(cov), 1e-300))
            step = np.clip(0.1 * sd, 1e-6 * step, step)  # differences small against the std
            while True:
                d = -np.linalg.solve(M + lam * np.diag(np.diag(M)), g)
                e1, c1, ld1 = evaluate(theta + d)
                if np.isfinite(c1) and c1 <= c0:
                    theta, e0, c0, ld0 = theta + d, e1, c1, ld1
                    lam = max(lam / 10.0, 1e-7)
                    break
                lam *= 10.0
                if lam > 1e4:  # no step lowers the cost: at the minimum to rounding
                    d = np.zeros_like(d)
                    break
            if np.all(np.abs(d) < 0.01 * sd):
                converged = True
                break
        out = params.copy()
        out[free] = theta
        full[np.ix_(free, free)] = cov
        return out, full, {"ml_iterations": it, "ml_converged": converged, "ml_cost": c0}

    def process_noise_scan(self, delays, params) -> dict:
        """Maximum-likelihood level of the additive process noise, by group (height; velocities;
        attitude angles): a grid of multipliers of the default levels, one group after
        the other, with the parameters fixed. The noise stands for what the kinematics miss
        (turbulence, unmodelled sensor dynamics); more of it than the data show makes every
        std too large, less makes them too small."""
        curves = {}
        for group in ("height", "velocity", "attitude"):
            if any(STATE_GROUP[st] == group for st in self.opts.process_noise):
                continue  # the user's level is kept
            costs = []
            for m in PROCESS_NOISE_GRID:
                self.process_scale[group] = float(m)
                costs.append(float(self.run(delays, params, augmented=False)["cost"]))
            j = int(np.argmin(costs))
            self.process_scale[group] = float(PROCESS_NOISE_GRID[j])
            curves[group] = {"multiplier": PROCESS_NOISE_GRID.tolist(), "cost": [c - costs[j] for c in costs],
                             "chosen": float(PROCESS_NOISE_GRID[j])}
        return curves

    def fixed_delays(self) -> dict:
        return {name[len("delay_"):]: float(v) for name, v in self.fixed.items() if name.startswith("delay_")}

    def observed(self, ch: str) -> bool:
        """Whether any record observes ``ch``."""
        i = OBSERVATIONS.index(ch)
        return any(np.any(np.isfinite(s.obs[:, i])) for s in self.segs)


def _sensitivities(evaluate, theta, e0, ld0, step) -> tuple[np.ndarray, np.ndarray]:
    """Forward differences of the whitened innovations (J) and of the sum of ln det S (dld)
    in each parameter, by ``step``."""
    J = np.empty((e0.size, theta.size))
    dld = np.empty(theta.size)
    for j in range(theta.size):
        th = theta.copy()
        th[j] += step[j]
        ej, _, ldj = evaluate(th)
        J[:, j] = (ej - e0) / step[j]
        dld[j] = (ldj - ld0) / step[j]
    return J, dld
