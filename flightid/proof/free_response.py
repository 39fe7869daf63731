"""The free response of an oscillatory mode: a damped sinusoid fitted to a channel over the
samples after the input ended, giving the mode's period, damping ratio and time to half (or
double) amplitude, the numbers the Part 60 tests on the Dutch roll and the phugoid compare.

Model: y(t) = A exp(-sigma t) cos(omega_d t + phase) + c0 [+ c1 t], by nonlinear least
squares from the largest peaks of the segment's spectrum (the drift term only where the
segment holds more than two cycles: over fewer it would trade with the oscillation). A fit
counts as a free oscillation (``Oscillation.supported``) where it explains most of the
segment's variance (R^2 >= MIN_R2), covers at least MIN_CYCLES cycles and its amplitude stands
above the residual noise."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

#: Least share of the segment's variance the damped sinusoid must explain.
MIN_R2 = 0.7
#: Fewest cycles the segment must cover for a period and a damping to be read from it.
MIN_CYCLES = 1.0
#: Least ratio of the fitted amplitude to the residual rms.
MIN_SIGNAL_TO_NOISE = 3.0
#: Longest period looked for, as a share of the segment length (a longer one is a drift).
MAX_PERIOD_SHARE = 1.0


@dataclass
class Oscillation:
    """A fitted damped sinusoid: damped frequency ``omega_d`` (rad/s), decay rate ``sigma``
    (1/s, positive: decaying), amplitude, phase at the segment start, R^2, cycles covered,
    and whether it counts as a free oscillation (``supported``, else ``reason``)."""

    omega_d: float
    sigma: float
    amplitude: float
    phase: float
    r2: float
    cycles: float
    t0: float
    supported: bool
    reason: str = ""

    @property
    def period(self) -> float:
        return 2 * math.pi / self.omega_d

    @property
    def omega_n(self) -> float:
        return math.hypot(self.omega_d, self.sigma)

    @property
    def damping_ratio(self) -> float:
        return self.sigma / self.omega_n

    @property
    def time_to_half(self) -> float:
        """Time to half amplitude (s; positive, decaying) or to double amplitude (negative,
        growing); infinite for an undamped oscillation."""
        return math.log(2) / self.sigma if self.sigma != 0 else math.inf

    def peak_time(self) -> float:
        """The first maximum of the oscillation after the segment start (s, record time)."""
        # d/dt [exp(-s t) cos(w t + ph)] = 0  <=>  tan(w t + ph) = -s / w
        t = (math.atan2(-self.sigma, self.omega_d) - self.phase) / self.omega_d
        return self.t0 + t % self.period


def _model(x, tt, drift):
    a, s, w, ph, c0 = x[:5]
    y = a * np.exp(-s * tt) * np.cos(w * tt + ph) + c0
    return y + x[5] * tt if drift else y


def _guesses(tt: np.ndarray, y: np.ndarray, count: int = 3) -> list[float]:
    """Angular frequencies of the largest peaks of the (zero-padded) spectrum."""
    n = len(y)
    spec = np.abs(np.fft.rfft((y - y.mean()) * np.hanning(n), 8 * n))
    freqs = np.fft.rfftfreq(8 * n, tt[1] - tt[0]) * 2 * math.pi
    lowest = 2 * math.pi / (MAX_PERIOD_SHARE * tt[-1])
    peaks = [i for i in range(1, len(spec) - 1) if spec[i] >= spec[i - 1] and spec[i] >= spec[i + 1]
             and freqs[i] >= lowest]
    peaks.sort(key=lambda i: -spec[i])
    return [float(freqs[i]) for i in peaks[:count]] or [2 * lowest]


def fit_oscillation(t: np.ndarray, y: np.ndarray, omega: float | None = None, sigma: float | None = None
                    ) -> Oscillation | None:
    """The damped sinusoid of ``y`` over ``t`` (one free-response segment); with ``omega`` and
    ``sigma`` given, only amplitude, phase and offset are fitted (another channel of the same
    mode). None where the segment is too short to fit."""
    t = np.asarray(t, float)
    y = np.asarray(y, float)
    if len(t) < 8 or not np.all(np.isfinite(y)):
        return None
    tt = t - t[0]
    best = None
    for w0 in ([omega] if omega is not None else _guesses(tt, y)):
        drift = tt[-1] * w0 / (2 * math.pi) > 2.0
        amp = 0.5 * float(np.ptp(y)) or 1e-12
        x0 = [amp, 0.1 * w0 if sigma is None else sigma, w0, 0.0, float(np.mean(y))] + ([0.0] if drift else [])
        free = np.ones(len(x0), bool)
        if omega is not None:
            free[1:3] = False

        def resid(xf, x0=np.array(x0), free=free, drift=drift):
            x = x0.copy()
            x[free] = xf
            return _model(x, tt, drift) - y

        sol = least_squares(resid, np.array(x0)[free], method="lm", max_nfev=400)
        x = np.array(x0)
        x[free] = sol.x
        cost = float(np.sum(sol.fun ** 2))
        if best is None or cost < best[0]:
            best = (cost, x, sol.fun)
    return _oscillation(best[1], best[2], y, t[0], tt[-1])


def _oscillation(x: np.ndarray, res: np.ndarray, y: np.ndarray, t0: float, length: float) -> Oscillation:
    a, s, w, ph = x[:4]
    if a < 0:
        a, ph = -a, ph + math.pi
    w = abs(w) if w != 0 else 1e-9
    var = float(np.var(y))
    r2 = 1.0 - float(np.mean(res ** 2)) / var if var > 0 else 0.0
    cycles = length * w / (2 * math.pi)
    noise = float(np.std(res))
    reasons = []
    if cycles < MIN_CYCLES:
        reasons.append(f"the free response covers {cycles:.1f} cycles (< {MIN_CYCLES:g})")
    if r2 < MIN_R2:
        reasons.append(f"a damped sinusoid explains {max(r2, 0):.0%} of it (< {MIN_R2:.0%})")
    if a < MIN_SIGNAL_TO_NOISE * noise:
        reasons.append("its amplitude is within the noise")
    return Oscillation(float(w), float(s), float(a), float(math.remainder(ph, 2 * math.pi)), float(r2),
                       float(cycles), float(t0), not reasons, "; ".join(reasons))
