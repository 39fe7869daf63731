"""Global Fourier smoothing of one channel (Morelli's optimal smoother, SIDPAC's ``smoo``).

The record is detrended by the line through its end values (each end value estimated from a
line fitted to the samples of the first and last :data:`END_WINDOW_S` seconds, so that a noisy
end sample does not set the trend), which makes the rest zero at both ends; its odd extension
is then a periodic, continuous function with a continuous slope, expanded in a Fourier sine
series (the type-1 discrete sine transform). A smooth signal's sine coefficients fall off as
the cube of their index beyond its bandwidth, white noise's are flat: the noise floor is the
robust mean square of the upper half of the coefficients (their median over the median of
chi-square with one degree of freedom, so a few signal lines there do not raise it), and the
cutoff the index where the signal's k^-3 model meets that floor. The Wiener filter of the two
models, ``W_k = S_k^2 / (S_k^2 + N^2) = 1 / (1 + (k / k_c)^6)``, weights the coefficients, the
inverse transform gives the smoothed interior and the trend is restored. It is zero-phase and,
unlike a moving polynomial, has no fixed window: the cutoff follows each channel's own
spectrum, so a slow signal is passed whole and only the band where noise dominates is cut.
"""

from __future__ import annotations

import numpy as np
from scipy.fft import dst, idst

#: Seconds at each end whose samples set the end values of the trend line.
END_WINDOW_S = 0.5
#: A sine coefficient's local mean power (over :data:`POWER_WINDOW` neighbours) above this many
#: times the noise floor counts as signal; the last one so is where the signal model is
#: ``RATIO - 1`` times the noise power, from which the cutoff follows by the k^-6 fall-off.
SIGNAL_RATIO = 4.0
#: Least number of neighbouring coefficients whose power is averaged (and 1 % of them): the
#: mean of 11 chi-square(1) values exceeds 4 with a probability near 1e-6, so noise alone
#: does not pass for signal.
POWER_WINDOW = 11
#: The median of chi-square with one degree of freedom (a noise coefficient's power over its mean).
_MEDIAN_CHI2_1 = 0.454936
#: Fewest samples the smoother works on; shorter channels are returned as they are.
MIN_SAMPLES = 16


def end_values(x: np.ndarray, dt: float, window_s: float = END_WINDOW_S) -> tuple[float, float]:
    """The values at the first and last sample of lines fitted to the first and last
    ``window_s`` seconds of ``x`` (at least 4 samples each)."""
    m = min(max(4, int(round(window_s / dt))), len(x))
    s = np.arange(m, dtype=float)
    first = np.polyfit(s, x[:m], 1)
    last = np.polyfit(s, x[-m:], 1)
    return float(first[1]), float(np.polyval(last, m - 1))


def moving_mean(x: np.ndarray, width: int) -> np.ndarray:
    """The mean of ``x`` over ``width`` (odd) neighbours centred on each sample, the end samples
    repeated beyond the ends."""
    padded = np.pad(x, width // 2, mode="edge")
    total = np.concatenate([[0.0], np.cumsum(padded)])
    return (total[width:] - total[:-width]) / width


def wiener_weights(b: np.ndarray) -> tuple[np.ndarray, float, float]:
    """The Wiener filter's weights for the sine coefficients ``b`` (index k = 1, 2, ...), the
    cutoff index k_c and the noise floor (the rms of a noise coefficient)."""
    m = len(b)
    power = b * b
    noise = float(np.median(power[m // 2:])) / _MEDIAN_CHI2_1
    if noise <= 0.0:
        return np.ones(m), float(m), 0.0
    local = moving_mean(power, max(POWER_WINDOW, (m // 100) | 1))
    above = np.flatnonzero(local > SIGNAL_RATIO * noise)
    if not above.size:
        return np.zeros(m), 0.0, float(np.sqrt(noise))
    kc = (above[-1] + 1.0) * (SIGNAL_RATIO - 1.0) ** (1.0 / 6.0)
    k = np.arange(1, m + 1, dtype=float)
    return 1.0 / (1.0 + (k / kc) ** 6), float(kc), float(np.sqrt(noise))


def smooth_fourier(t: np.ndarray, x: np.ndarray, details: bool = False):
    """``x`` (sampled at the uniform times ``t``) smoothed by the global Fourier smoother (see
    the module docstring); with ``details`` also {"cutoff_hz", "noise_std"}: the cutoff
    frequency and the white-noise std the floor stands for."""
    x = np.asarray(x, dtype=float)
    n = len(x)
    if n < MIN_SAMPLES:
        return (x.copy(), {"cutoff_hz": float("nan"), "noise_std": float("nan")}) if details else x.copy()
    dt = float((t[-1] - t[0]) / (n - 1))
    x0, x1 = end_values(x, dt)
    trend = x0 + (x1 - x0) * np.linspace(0.0, 1.0, n)
    b = dst(x[1:-1] - trend[1:-1], type=1)
    w, kc, floor = wiener_weights(b)
    smooth = trend.copy()
    smooth[1:-1] += idst(b * w, type=1)
    if not details:
        return smooth
    # coefficient k is the frequency k / (2 (n - 1) dt); a coefficient's noise variance is 2 (n - 1) sigma^2
    return smooth, {"cutoff_hz": kc / (2.0 * (n - 1) * dt), "noise_std": floor / np.sqrt(2.0 * (n - 1))}
