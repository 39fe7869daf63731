"""The Delta method: derivatives from a neural network trained to map regressors to coefficients.

One network per coefficient (Cy, Cl, Cn) maps beta, p s/V, r s/V, da, dr (and optional extras)
to the coefficient. At every time point each input is perturbed by +Delta and -Delta with the
others held, and ``(C+ - C-) / (2 Delta)`` (physical units) is that point's estimate of the
derivative; the estimates are sorted, 25 % are dropped at each end, and the mean and sample
standard deviation of the rest are the derivative and its accuracy figure. ``C_0`` is the
prediction at zero inputs.

Two modes:

``paper``
    The paper's network and training, faithfully (:class:`~.network.PaperNetwork`): 6 logistic
    neurons, gain 0.85, sequential back-propagation with learning rate 0.3 and momentum 0.5,
    5000 epochs or an MSE change below the tolerance. Std: the trimmed sample std.
``refined``
    What makes the method trustworthy on multistep and noisy data: noisy regressors beta, p, r
    smoothed first (zero-phase cubic Savitzky-Golay over 0.4 s, on the measurements alone, and
    only where their third differences show white noise above 0.5 % of the amplitude); networks with a linear path beside the tanh
    layer and weight decay on the nonlinear part (:class:`~.network.RefinedNetwork`), trained
    full-batch by L-BFGS; an ensemble whose members see block-bootstrap weights of the data, so
    that their spread measures what the data allow; derivatives from the exact input gradient
    (the +/-Delta figures are kept as a check). Value: ensemble mean of the members' trimmed
    means. Std: ensemble spread.

Where regressors cannot be told apart (:mod:`.identifiability`), the affected derivatives
are marked ``"identifiable": false`` and the identifiable combination is estimated directly,
by perturbing the inseparable inputs together along the direction in which they move.
"""

from __future__ import annotations

import math
import time

import numpy as np
import pandas as pd

from ..coefficients import coefficient_table, regressor_table
from ..errors import FlightIDError
from ..records import COEFFICIENTS, REGRESSORS, Estimate, FlightRecord
from . import identifiability as ident
from .network import PaperNetwork, RefinedNetwork

MODES = ("paper", "refined")
#: Default perturbation: this fraction of each input's range (max - min) over the data.
DEFAULT_DELTA_FRACTION = 0.01
#: Fraction dropped at each end of the sorted per-point estimates (the paper's 25 %).
TRIM_FRACTION = 0.25
#: Channels that local derivatives can be binned against, beside the regressors.
LOCAL_VARIABLES = ("beta", "alpha", "V", "p", "r", "da", "dr", "phi")
#: Regressors that are measured (noisy) motion variables and may be smoothed in refined mode.
MOTION_REGRESSORS = ("beta", "p", "r")
#: Savitzky-Golay window for the regressor smoothing: short beside the Dutch roll and roll
#: mode, long enough to cut white noise variance about fourfold at 25 Hz.
SMOOTHING_WINDOW_S = 0.4


# ---------------------------------------------------------------------------------------------
# Statistics of the per-point estimates
# ---------------------------------------------------------------------------------------------
def trimmed_statistics(values: np.ndarray, trim: float = TRIM_FRACTION) -> tuple[float, float, float, float]:
    """Mean, sample std (ddof 1), and the lower and upper limits of the values kept after
    dropping ``trim`` of the sorted values at each end."""
    s = np.sort(np.asarray(values, dtype=float))
    k = int(math.floor(trim * len(s)))
    kept = s[k:len(s) - k] if len(s) - 2 * k >= 2 else s
    std = float(np.std(kept, ddof=1)) if len(kept) > 1 else 0.0
    return float(np.mean(kept)), std, float(kept[0]), float(kept[-1])


def local_curve(by: np.ndarray, values: np.ndarray, bins: int) -> dict:
    """Per-point estimates binned by equal counts of ``by``: bin centres (mean of ``by``),
    the mean, std and count of the estimates in each bin."""
    order = np.argsort(by, kind="stable")
    groups = [g for g in np.array_split(order, max(1, min(bins, len(by) // 5))) if len(g)]
    centres, vals, stds, counts = [], [], [], []
    for g in groups:
        centres.append(float(np.mean(by[g])))
        vals.append(float(np.mean(values[g])))
        stds.append(float(np.std(values[g], ddof=1)) if len(g) > 1 else 0.0)
        counts.append(int(len(g)))
    return {"centres": centres, "values": vals, "std": stds, "counts": counts}


# ---------------------------------------------------------------------------------------------
# Regressor noise (refined mode)
# ---------------------------------------------------------------------------------------------
def white_noise_std(x: np.ndarray) -> float:
    """Std of the white noise on a smooth signal, from the robust spread (MAD) of its third
    differences (variance 20 sigma^2 for white noise; a smooth signal contributes little)."""
    x = np.asarray(x, dtype=float)
    if len(x) < 8:
        return 0.0
    d = np.diff(x, 3)
    return float(1.4826 * np.median(np.abs(d - np.median(d))) / math.sqrt(20.0))


def smooth_savgol(t: np.ndarray, x: np.ndarray, window_s: float = SMOOTHING_WINDOW_S, order: int = 3) -> np.ndarray:
    """Zero-phase Savitzky-Golay smoothing (cubic, about ``window_s`` seconds)."""
    from scipy.signal import savgol_filter

    dt = float((t[-1] - t[0]) / (len(t) - 1))
    win = max(order + 2, int(round(window_s / dt)) | 1)
    if win >= len(x):
        return np.asarray(x, dtype=float)
    return savgol_filter(x, win, order, mode="interp")


def smooth_spline(t: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Zero-phase cubic smoothing spline with the smoothing chosen by generalised cross-validation."""
    from scipy.interpolate import make_smoothing_spline

    scale = float(np.std(x)) or 1.0
    return make_smoothing_spline(t, x / scale)(t) * scale


# ---------------------------------------------------------------------------------------------
# The estimator
# ---------------------------------------------------------------------------------------------
class DeltaMethod:
    """The Delta method (see the module docstring).

    Parameters
    ----------
    mode : "paper" or "refined".
    seed : seed of the initial weights (refined: of the first ensemble member and the bootstrap).
    neurons : hidden neurons per network (paper: 6).
    iterations : epoch limit (paper mode) or L-BFGS iteration limit (refined mode).
    delta : perturbation as a fraction of each input's range (default 0.01), or a dict
        {input: absolute perturbation} in the input's own units.
    local_by : None, or a variable (beta, alpha, V, ...) to bin the per-point estimates by.
    learning_rate, momentum, gain, tolerance : paper-mode training (the paper's 0.3, 0.5, 0.85).
    extra_inputs : extra regressors ("q", "betadot") for every network, or a dict
        {coefficient: (extras...)}; their derivatives go to diagnostics["extra_parameters"].
    ensemble : refined mode, number of networks per coefficient.
    decay : refined mode, weight decay on the nonlinear part, relative to the mean square
        residual of a straight-line fit (standardised units): see RefinedNetwork.
    smoothing : refined mode, "auto" (Savitzky-Golay smoothing of beta, p, r where they carry
        measurable white noise), "savgol" or "spline" (GCV smoothing spline) always, or "none".
    block_seconds : refined mode, length of the bootstrap blocks.
    local_bins : number of bins of the local derivative curves.
    """

    method = "delta"

    def __init__(self, mode="paper", seed=0, neurons=6, iterations=5000, delta=None, local_by=None,
                 learning_rate=0.3, momentum=0.5, gain=0.85, tolerance=1e-9, extra_inputs=(),
                 ensemble=8, decay=0.3, smoothing="auto", block_seconds=1.0, local_bins=8,
                 trim=TRIM_FRACTION):
        if mode not in MODES:
            raise FlightIDError(f"unknown Delta-method mode '{mode}' (known: {', '.join(MODES)})")
        if isinstance(delta, (int, float)) and not (0 < float(delta) < 1):
            raise FlightIDError(f"--delta must be a fraction of the input range between 0 and 1, got {delta:g}")
        if smoothing not in ("auto", "savgol", "spline", "none"):
            raise FlightIDError(f"unknown regressor smoothing '{smoothing}' (known: auto, savgol, spline, none)")
        if int(ensemble) < 1 or not 0 <= trim < 0.5 or int(local_bins) < 1:
            raise FlightIDError("need ensemble >= 1, 0 <= trim < 0.5 and local_bins >= 1")
        if local_by is not None and not isinstance(local_by, str):
            raise FlightIDError("local_by must be a variable name such as beta, alpha or V")
        self.mode, self.seed, self.neurons, self.iterations = mode, int(seed), int(neurons), int(iterations)
        self.delta, self.local_by = delta, local_by
        self.learning_rate, self.momentum, self.gain, self.tolerance = learning_rate, momentum, gain, tolerance
        self.extra_inputs = extra_inputs
        self.ensemble, self.decay, self.smoothing = int(ensemble), float(decay), smoothing
        self.block_seconds, self.local_bins, self.trim = float(block_seconds), int(local_bins), float(trim)
        # Build one network now so that bad network settings fail before any work.
        if mode == "paper":
            PaperNetwork(neurons, learning_rate, momentum, gain, iterations, tolerance, seed)
        else:
            RefinedNetwork(neurons, decay, iterations, seed=seed)

    # ---- inputs ---------------------------------------------------------------------------
    def _extras(self, coef: str) -> tuple:
        if isinstance(self.extra_inputs, dict):
            return tuple(self.extra_inputs.get(coef, ()))
        return tuple(self.extra_inputs or ())

    def _tables(self, recs: list[FlightRecord]):
        all_extra = sorted({x for c in COEFFICIENTS for x in self._extras(c)})
        X_parts, Y_parts, by_parts, smoothing_log = [], [], [], []
        for rec in recs:
            X = regressor_table(rec, extra=all_extra)
            if self.mode == "refined" and self.smoothing != "none":
                X, log = self._smooth(rec, X)
                smoothing_log.append(log)
            X_parts.append(X)
            Y_parts.append(coefficient_table(rec))
            if self.local_by is not None:
                by_parts.append(self._local_variable(rec, X))
        X = pd.concat(X_parts, ignore_index=True)
        Y = pd.concat(Y_parts, ignore_index=True)
        by = np.concatenate(by_parts) if by_parts else None
        return X, Y, by, smoothing_log

    def _smooth(self, rec: FlightRecord, X: pd.DataFrame):
        """Smoothed beta, p, r where the measurements carry noise (refined mode)."""
        X = X.copy()
        log = {"record": rec.name}
        for name in MOTION_REGRESSORS:
            x = X[name].to_numpy()
            sigma = white_noise_std(x)
            amplitude = float(np.max(np.abs(x - np.median(x)))) or 1.0
            noisy = sigma > 0.005 * amplitude  # 0.5 % of the amplitude: clean data stay untouched
            if self.smoothing == "spline":
                X[name] = smooth_spline(rec.t, x)
                log[name] = {"smoothed": True, "noise_std": sigma, "noise_pct_of_amplitude": 100 * sigma / amplitude}
            elif self.smoothing == "savgol" or (self.smoothing == "auto" and noisy):
                X[name] = smooth_savgol(rec.t, x)
                log[name] = {"smoothed": True, "noise_std": sigma, "noise_pct_of_amplitude": 100 * sigma / amplitude}
            else:
                log[name] = {"smoothed": False, "noise_std": sigma, "noise_pct_of_amplitude": 100 * sigma / amplitude}
        return X, log

    def _local_variable(self, rec: FlightRecord, X: pd.DataFrame) -> np.ndarray:
        v = self.local_by
        if v in X.columns:
            return X[v].to_numpy()
        if rec.has(v):
            return rec[v]
        raise FlightIDError(f"{rec.name}: channel '{v}' missing, needed for local derivatives by {v}")

    def _deltas(self, X: np.ndarray, names: list[str]) -> np.ndarray:
        span = X.max(axis=0) - X.min(axis=0)
        if isinstance(self.delta, dict):
            unknown = [k for k in self.delta if k not in names]
            if unknown:
                raise FlightIDError(f"delta given for unknown input(s) {', '.join(unknown)} (inputs: {', '.join(names)})")
            frac = np.array([DEFAULT_DELTA_FRACTION * s for s in span])
            out = np.array([float(self.delta.get(n, f)) for n, f in zip(names, frac)])
        else:
            fraction = DEFAULT_DELTA_FRACTION if self.delta is None else float(self.delta)
            out = fraction * span
        # An input that does not move gets a nominal perturbation (its derivative is flagged anyway).
        return np.where(out > 0, out, 1e-3)

    # ---- fitting --------------------------------------------------------------------------
    def fit(self, records: FlightRecord | list[FlightRecord]) -> Estimate:
        t_start = time.perf_counter()
        recs = list(records) if isinstance(records, (list, tuple)) else [records]
        if not recs:
            raise FlightIDError("no records to estimate from")
        for r in recs:
            r.validate("delta")
        X_all, Y, by, smoothing_log = self._tables(recs)
        diagnosis = ident.diagnose(X_all[list(REGRESSORS)])
        bad = diagnosis.unidentifiable()

        parameters, per_point, band, fit_info, extra_params, local = {}, {}, {}, {}, {}, {}
        combos, checks = {}, {}
        for coef in COEFFICIENTS:
            names = list(REGRESSORS) + list(self._extras(coef))
            X = X_all[names].to_numpy(dtype=float)
            y = Y[coef].to_numpy(dtype=float)
            deltas = self._deltas(X, names)
            t0 = time.perf_counter()
            nets = self._train(X, y, recs)
            train_s = time.perf_counter() - t0

            # Per-point derivative estimates of every member: (members, n, d)
            grads = np.stack([self._per_point(net, X, deltas) for net in nets])
            zero = np.array([float(net.predict(np.zeros((1, len(names))))[0]) for net in nets])
            directions = {}
            for g in diagnosis.groups:
                w = np.zeros(len(names))
                for m in g["members"]:
                    w[names.index(m)] = g["ratios"][m]
                directions[diagnosis.combination_name(coef, g)] = w

            for j, x in enumerate(names):
                pname = f"{coef}_{x}"
                member_values, member_std = [], []
                for k in range(len(nets)):
                    m, s, _, _ = trimmed_statistics(grads[k, :, j], self.trim)
                    member_values.append(m)
                    member_std.append(s)
                points = grads[:, :, j].mean(axis=0)
                mean, pstd, lo, hi = trimmed_statistics(points, self.trim)
                value = float(np.mean(member_values))
                std = pstd if self.mode == "paper" else self._ensemble_std(member_values)
                entry = {"value": value, "std": std}
                per_point[pname] = points.tolist()
                band[pname] = [lo, hi]
                if x in REGRESSORS:
                    parameters[pname] = entry
                else:
                    extra_params[pname] = entry
                if by is not None:
                    local[pname] = {"by": self.local_by, **local_curve(by, points, self.local_bins)}
            parameters[f"{coef}_0"] = {"value": float(np.mean(zero)),
                                       "std": None if self.mode == "paper" else self._ensemble_std(zero)}
            for label, w in directions.items():
                vals = [self._directional(net, X, w, deltas) for net in nets]
                pts = np.mean(vals, axis=0)
                mean, pstd, lo, hi = trimmed_statistics(pts, self.trim)
                member = [trimmed_statistics(v, self.trim)[0] for v in vals]
                combos[label] = {"value": float(np.mean(member)),
                                 "std": pstd if self.mode == "paper" else self._ensemble_std(member)}
            fit_info[coef] = self._fit_summary(nets, y, X, train_s)
            if self.mode == "refined":
                checks[coef] = self._delta_check(nets, X, deltas, names)

        ident.mark_unidentifiable(parameters, diagnosis)
        for e in parameters.values():
            if e.get("identifiable", True):
                e.pop("identifiable", None)
        diagnostics = {
            "mode": self.mode,
            "settings": self._settings(),
            "samples": int(len(X_all)),
            "fit": fit_info,
            "per_point": per_point,
            "trimmed_band": band,
            "identifiability": diagnosis.to_dict(),
            "warnings": list(diagnosis.warnings),
            "timing_s": time.perf_counter() - t_start,
        }
        if smoothing_log:
            diagnostics["regressor_smoothing"] = smoothing_log
        if extra_params:
            diagnostics["extra_parameters"] = extra_params
        if combos:
            diagnostics["combinations"] = combos
        if bad:
            diagnostics["unidentifiable"] = {f"{c}_{x}": why for c in COEFFICIENTS for x, why in bad.items()}
        if local:
            diagnostics["local"] = local
        if checks:
            diagnostics["gradient_vs_delta"] = checks
        record = [r.name for r in recs] if len(recs) > 1 else recs[0].name
        return Estimate(self.method, parameters, record, diagnostics)

    # ---- networks -----------------------------------------------------------------------------
    def _train(self, X: np.ndarray, y: np.ndarray, recs: list[FlightRecord]) -> list:
        if self.mode == "paper":
            net = PaperNetwork(self.neurons, self.learning_rate, self.momentum, self.gain, self.iterations,
                               self.tolerance, self.seed)
            return [net.fit(X, y)]
        weights = self._bootstrap_weights(recs)
        nets = []
        for k in range(self.ensemble):
            net = RefinedNetwork(self.neurons, self.decay, self.iterations, seed=self.seed + k)
            nets.append(net.fit(X, y, sample_weight=weights[k]))
        return nets

    def _bootstrap_weights(self, recs: list[FlightRecord]) -> list[np.ndarray]:
        """Bayesian block bootstrap: each member weighs contiguous blocks of ``block_seconds``
        by exponential(1) draws (Dirichlet over blocks), so that correlated errors within a
        block move together. With one member there is nothing to spread: unit weights."""
        n_total = sum(len(r) for r in recs)
        if self.ensemble == 1:
            return [np.ones(n_total)]
        block_id, offset = [], 0
        for r in recs:
            size = max(2, int(round(self.block_seconds / r.dt)))
            ids = np.arange(len(r)) // size
            block_id.append(ids + offset)
            offset += int(ids.max()) + 1
        block_id = np.concatenate(block_id)
        rng = np.random.default_rng(self.seed + 10_007)
        return [rng.exponential(1.0, offset)[block_id] for _ in range(self.ensemble)]

    def _ensemble_std(self, values) -> float:
        values = np.asarray(values, dtype=float)
        return float(np.std(values, ddof=1)) if len(values) > 1 else 0.0

    def _per_point(self, net, X: np.ndarray, deltas: np.ndarray) -> np.ndarray:
        """(n, d) per-point derivatives: +/-Delta in paper mode, the exact gradient in refined mode."""
        if self.mode == "refined":
            return net.gradient(X)
        return self._central_differences(net, X, deltas)

    @staticmethod
    def _central_differences(net, X: np.ndarray, deltas: np.ndarray) -> np.ndarray:
        n, d = X.shape
        out = np.empty((n, d))
        for j in range(d):
            Xp, Xm = X.copy(), X.copy()
            Xp[:, j] += deltas[j]
            Xm[:, j] -= deltas[j]
            out[:, j] = (net.predict(Xp) - net.predict(Xm)) / (2.0 * deltas[j])
        return out

    def _directional(self, net, X: np.ndarray, w: np.ndarray, deltas: np.ndarray) -> np.ndarray:
        """Per-point derivative along the direction w (inseparable inputs moved together)."""
        if self.mode == "refined":
            return net.gradient(X) @ w
        h = float(np.min(deltas[w != 0]))
        return (net.predict(X + h * w) - net.predict(X - h * w)) / (2.0 * h)

    def _delta_check(self, nets, X, deltas, names) -> dict:
        """Trimmed means of the +/-Delta estimates beside the gradient ones (refined mode)."""
        fd = np.mean([self._central_differences(net, X, deltas) for net in nets], axis=0)
        return {x: trimmed_statistics(fd[:, j], self.trim)[0] for j, x in enumerate(names)}

    def _fit_summary(self, nets, y, X, train_s) -> dict:
        pred = np.mean([net.predict(X) for net in nets], axis=0)
        mse = float(np.mean((pred - y) ** 2))
        var = float(np.var(y))
        out = {"mse": mse, "rmse": math.sqrt(mse), "R2": 1.0 - mse / var if var > 0 else float("nan"),
               "train_seconds": train_s}
        if self.mode == "paper":
            net = nets[0]
            out.update({"iterations": net.epochs, "mse_scaled_final": float(net.mse_history[-1]),
                        "stopped_by": "tolerance" if net.epochs < self.iterations else "iteration limit"})
        else:
            out.update({"iterations": [n.iterations for n in nets], "converged": all(n.converged for n in nets),
                        "member_mse": [n.mse for n in nets]})
        return out

    def _settings(self) -> dict:
        s = {"seed": self.seed, "neurons": self.neurons, "iterations": self.iterations,
             "delta": self.delta if self.delta is not None else f"{DEFAULT_DELTA_FRACTION} of each input's range",
             "trim": self.trim, "extra_inputs": self.extra_inputs if isinstance(self.extra_inputs, dict) else list(self.extra_inputs)}
        if self.mode == "paper":
            s.update({"learning_rate": self.learning_rate, "momentum": self.momentum, "gain": self.gain,
                      "tolerance": self.tolerance, "training": "sequential back-propagation (numba)",
                      "output_scaling": [0.3, 0.7], "input_scaling": [-1.0, 1.0]})
        else:
            s.update({"ensemble": self.ensemble, "decay": self.decay, "smoothing": self.smoothing,
                      "block_seconds": self.block_seconds, "training": "full-batch L-BFGS, linear path + tanh layer",
                      "derivatives": "exact input gradient"})
        if self.local_by:
            s["local_by"] = self.local_by
            s["local_bins"] = self.local_bins
        return s
