"""Fit statistics shared by every estimator, the validation and the report: one definition of
R^2, of the residual checks (whiteness, largest residual), of Theil's inequality coefficient
and of a channel's white-noise level."""

from __future__ import annotations

import math
from statistics import NormalDist

import numpy as np


def residual_statistics(residual: np.ndarray, measured: np.ndarray) -> dict:
    """R^2 of ``measured`` explained by ``measured - residual``, residual std, lag-1
    autocorrelation, Durbin-Watson statistic and largest absolute residual."""
    residual = np.asarray(residual, dtype=float)
    measured = np.asarray(measured, dtype=float)
    ss_res = float(residual @ residual)
    yc = measured - measured.mean() if len(measured) else measured
    ss_tot = float(yc @ yc)
    rc = residual - residual.mean() if len(residual) else residual
    denom = float(rc @ rc)
    return {
        "R2": 1.0 - ss_res / ss_tot if ss_tot > 0 else float("nan"),
        "residual_std": float(np.sqrt(ss_res / max(len(measured), 1))),
        "lag1_autocorrelation": float(rc[1:] @ rc[:-1] / denom) if denom > 0 else 0.0,
        "durbin_watson": float(np.sum(np.diff(residual) ** 2) / ss_res) if ss_res > 0 else float("nan"),
        "max_abs_residual": float(np.max(np.abs(residual))) if len(residual) else 0.0,
    }


def r_squared(measured: np.ndarray, model: np.ndarray) -> float:
    """Coefficient of determination of ``model`` against ``measured``."""
    measured = np.asarray(measured, dtype=float)
    return residual_statistics(measured - np.asarray(model, dtype=float), measured)["R2"]


def theil_inequality(measured: np.ndarray, model: np.ndarray) -> float:
    """Theil's inequality coefficient U = rms(measured - model) / (rms(measured) + rms(model)):
    0 for a perfect prediction, 1 for no skill at all (NaN where both are zero)."""
    measured = np.asarray(measured, dtype=float)
    model = np.asarray(model, dtype=float)
    rms_z, rms_y = (float(np.sqrt(np.mean(a * a))) for a in (measured, model))
    if rms_z + rms_y <= 0:
        return float("nan")
    return float(np.sqrt(np.mean((measured - model) ** 2))) / (rms_z + rms_y)


def white_noise_std(x: np.ndarray, order: int = 3) -> float:
    """Std of the white noise on a smooth signal (a channel's noise level), from the robust
    spread (MAD) of its differences of ``order``: their variance is C(2 order, order) sigma^2
    for white noise (20 for the third differences, 6 for the second) and a smooth signal
    contributes little; the median absolute deviation ignores the manoeuvre's own curvature.
    The estimators use the third differences; the flight-path reconstruction's noise levels
    the second (:func:`flightid.reconstruction.data.noise_levels`). 0 for fewer than 8 samples."""
    if order not in (2, 3):
        raise ValueError(f"white_noise_std: order must be 2 or 3, got {order!r}")
    x = np.asarray(x, dtype=float)
    if len(x) < 8:
        return 0.0
    d = x[2:] - 2.0 * x[1:-1] + x[:-2] if order == 2 else np.diff(x, 3)
    return float(1.4826 * np.median(np.abs(d - np.median(d))) / math.sqrt(math.comb(2 * order, order)))


#: Highest order of the autoregressive model of a residual (:func:`residual_autocovariance`).
MAX_AR_ORDER = 20


def sample_autocovariance(e: np.ndarray) -> np.ndarray:
    """Biased sample autocovariance of ``e`` about its mean at lags 0..n-1 (divided by n)."""
    e = np.asarray(e, dtype=float)
    n = len(e)
    e = e - e.mean()
    nfft = 1 << int(math.ceil(math.log2(max(2 * n, 2))))
    ef = np.fft.rfft(e, nfft)
    return np.fft.irfft(ef * np.conj(ef), nfft)[:n] / max(n, 1)


def residual_autocovariance(e: np.ndarray, kind: str = "ar") -> np.ndarray:
    """Autocovariance of a residual at lags 0..n-1, the kernel of :func:`colored_sandwich`.

    ``kind="sample"``: the biased sample autocovariance at every lag (SIDPAC's form). Its lags
    sum to zero for a residual of zero mean, so it says the residual has no power at the lowest
    frequencies, where a fit's sensitivities live and where a fit has removed what the
    parameters can explain: on a strongly coloured, short residual it understates the
    covariance. ``kind="ar"`` (default): the autocovariance of the autoregressive model of the
    residual (Yule-Walker, order up to :data:`MAX_AR_ORDER` by Schwarz's criterion), which
    extends the well-determined short lags to the long ones; a white residual gets order 0
    (the criterion's penalty keeps chance correlations out), the variance at lag 0 and nothing else."""
    r = sample_autocovariance(e)
    if kind == "sample" or len(r) < 8 or r[0] <= 0:
        return r
    from scipy.linalg import solve_toeplitz  # deferred: scipy.linalg is slow to import

    n = len(r)
    best, coef, aic = 0, np.zeros(0), n * math.log(r[0])
    for p in range(1, min(MAX_AR_ORDER, n // 10) + 1):
        a = solve_toeplitz(r[:p], r[1:p + 1])
        s2 = r[0] - a @ r[1:p + 1]
        if s2 <= 0:
            break
        score = n * math.log(s2) + p * math.log(n)
        if score < aic:
            best, coef, aic = p, a, score
    out = np.zeros(n)
    out[:best + 1] = r[:best + 1]
    for k in range(best + 1, n):  # the model's own recursion beyond its order
        out[k] = coef @ out[k - best:k][::-1]
    return out


def colored_sandwich(A: np.ndarray, kernel: np.ndarray) -> np.ndarray:
    """sum_i sum_j A_i' r(i - j) A_j of the rows A_i (n x p) and an autocovariance r at lags
    0..n-1 (:func:`residual_autocovariance`): the middle of the coloured-residual covariance
    P [sum_ij A_i' r(i - j) A_j] P (Morelli & Klein, ch. 5), by FFT (the Toeplitz product)."""
    A = np.asarray(A, dtype=float)
    n = A.shape[0]
    nfft = 1 << int(math.ceil(math.log2(max(2 * n, 2))))
    kern = np.zeros(nfft)
    kern[:n] = kernel
    kern[nfft - n + 1:] = kernel[1:][::-1]
    TA = np.fft.irfft(np.fft.rfft(A, nfft, axis=0) * np.fft.rfft(kern)[:, None], nfft, axis=0)[:n]
    return np.einsum("kp,kq->pq", A, TA)   # not BLAS: its threads spin on a shared machine


def cross_sandwich(A: np.ndarray, E: np.ndarray) -> np.ndarray:
    """sum_jl sum_st A_j(s)' r_jl(s - t) A_l(t) of weighted sensitivities ``A`` (n x m x p: sample,
    output, parameter) and residuals ``E`` (n x m), r_jl the biased sample cross-covariance of
    outputs j and l about their means: the middle of the coloured-residual covariance of a fit of
    several outputs whose residuals are correlated with each other as well as in time (SIDPAC's
    ``m_colores`` uses the residual correlation matrices, all outputs together). By FFT: at
    each frequency the cross-periodogram is of rank one, so the sum is over h(f) h(f)^H with
    h(f) = sum_j A_j(f) conj(E_j(f))."""
    A = np.asarray(A, dtype=float)
    E = np.asarray(E, dtype=float)
    n = A.shape[0]
    nfft = 1 << int(math.ceil(math.log2(max(2 * n, 2))))
    Ef = np.fft.rfft(E - E.mean(axis=0), nfft, axis=0)
    Af = np.fft.rfft(A, nfft, axis=0)
    h = np.einsum("fjp,fj->fp", Af, np.conj(Ef))
    w = np.full(h.shape[0], 2.0)
    w[0] = 1.0
    if nfft % 2 == 0:
        w[-1] = 1.0
    return np.real(np.einsum("f,fp,fq->pq", w, h, np.conj(h))) / (n * nfft)


#: Contiguous blocks per record of the delete-a-block jackknife (:func:`block_jackknife`).
JACKKNIFE_BLOCKS = 16
#: Largest share of the information on any direction a deleted block takes away (:func:`block_jackknife`).
MAX_LEVERAGE = 0.5
#: Upper-tail probability of the test that lets the jackknife replace the bound (:func:`with_structure_error`).
JACKKNIFE_LEVEL = 0.05


def block_starts(lengths, blocks: int = JACKKNIFE_BLOCKS) -> np.ndarray:
    """First row of each block of a stacked table of records of ``lengths`` samples: each record
    cut into ``blocks`` contiguous blocks of (nearly) equal length (fewer where it is short;
    no block spans two records)."""
    starts, offset = [], 0
    for n in lengths:
        k = max(1, min(int(blocks), int(n) // 4))
        starts += [offset + int(round(i * n / k)) for i in range(k)]
        offset += int(n)
    return np.array(starts, dtype=int)


def block_jackknife(F: np.ndarray, G: np.ndarray, Fb: np.ndarray, null: float = 1e-8) -> np.ndarray:
    """Delete-a-block jackknife covariance of an estimate at the optimum of a (weighted) least-
    squares or likelihood fit, each deletion by one Gauss-Newton step from the estimate.

    ``F`` (p x p) the fit's information (Gauss-Newton Hessian, with any prior's precision),
    ``G`` (B x p) each block's share of the gradient at the estimate (S_b' W e_b: they sum to the
    prior's gradient, zero without one), ``Fb`` (B x p x p) each block's share of the information.
    Deleting block b moves the estimate by d_b = -(F - F_b)^-1 G_b (exact for linear least
    squares, within the leverage cap below); the covariance is (B - 1)/B sum_b (d_b - mean d)(d_b - mean d)'. Where the model
    is right and the residuals white, it estimates the Cramer-Rao covariance (with B - 1 degrees
    of freedom); where the model is wrong in a way that changes over the record, the blocks
    pull the estimate apart, and that scatter is what it adds (the model-structure error that
    no residual-based bound sees). A block holding more than :data:`MAX_LEVERAGE` of the
    information on some direction is deleted only that far (its information scaled down to it):
    without it the estimate along that direction rests on the other blocks' few samples, and one
    such deletion would carry the whole jackknife (a drag polar's alpha^2 term on a half record
    whose alpha barely moves). Directions ``F`` does not determine (eigenvalue below
    ``null`` of its largest, scaled to unit diagonal) are left out, as the bound leaves them out."""
    B, p = G.shape
    d = np.sqrt(np.clip(np.diag(F), 0, None))
    d[d == 0] = 1.0
    w, U = np.linalg.eigh(F / np.outer(d, d))
    keep = w > null * max(w[-1], 1e-300)
    Uk = U[:, keep] / d[:, None]                       # scaled back: Uk' F Uk = diag(w[keep])
    # two contractions (a single three-operand einsum loops over p^4 per block)
    Fbk = np.einsum("ip,biq->bpq", Uk, np.einsum("bij,jq->biq", Fb, Uk))
    Gk = G @ Uk
    wk = np.sqrt(w[keep])
    leverage = np.linalg.eigvalsh(Fbk / np.outer(wk, wk)[None])[:, -1] if keep.any() else np.zeros(B)
    scale = np.minimum(1.0, MAX_LEVERAGE / np.maximum(leverage, 1e-300))
    M = np.diag(w[keep])[None] - scale[:, None, None] * Fbk
    y = np.linalg.solve(M, -Gk[..., None])[..., 0]
    D = y @ Uk.T                                       # (B, p) the moves of the deletions
    Dc = D - D.mean(axis=0)
    return (B - 1) / B * (Dc.T @ Dc)


def with_structure_error(bound: np.ndarray, jackknife: np.ndarray, blocks: int) -> np.ndarray:
    """The std with the model-structure error: the jackknife's (of ``blocks`` blocks) where its
    variance exceeds the bound's by more than chance allows (above the upper
    :data:`JACKKNIFE_LEVEL` point of chi^2(blocks - 1) / (blocks - 1), the jackknife variance's
    spread about a right bound; Wilson-Hilferty's approximation), the bound elsewhere: on a
    record the model fits, the jackknife's own scatter does not widen the std."""
    k = max(int(blocks) - 1, 1)
    z = NormalDist().inv_cdf(1.0 - JACKKNIFE_LEVEL)
    q = (1 - 2 / (9 * k) + z * math.sqrt(2 / (9 * k))) ** 3
    bound, jackknife = np.asarray(bound, float), np.asarray(jackknife, float)
    return np.where(np.isfinite(jackknife) & (jackknife ** 2 > q * bound ** 2), jackknife, bound)


#: RMS(z) of an honest std (z an error, or a difference of two estimates, over its std): below the
#: band the std is larger than what it describes, above it too small.
HONEST_BAND = (0.8, 1.5)


def with_disagreement(std, other_std, difference) -> np.ndarray:
    """The std with the disagreement of two estimators of the same parameters on the same data
    (output error and least squares): where the difference d of their values exceeds the upper
    :data:`JACKKNIFE_LEVEL` point of chi^2(1) times std^2 + other_std^2 (Hausman's specification
    test, with the conservative variance of a difference: where the model is right both estimate
    the same parameter and differ by their noise), the excess d^2 - std^2 - other_std^2 is added
    to the variance; ``std`` elsewhere (and where either std is missing). The difference cannot
    tell which estimator is off: the other's own bias widens the std too."""
    std, other, d = (np.asarray(x, float) for x in (std, other_std, difference))
    v = std ** 2 + other ** 2
    q = NormalDist().inv_cdf(1.0 - JACKKNIFE_LEVEL / 2) ** 2
    wider = np.isfinite(v) & np.isfinite(d) & (d ** 2 > q * v)
    return np.where(wider, np.sqrt(np.where(wider, std ** 2 + d ** 2 - v, 0.0)), std)


def error_split(error, std) -> dict:
    """One derivative's errors over repeated runs (estimate - the simulator's truth) against the
    stds reported with them: ``honesty`` RMS(error/std), its ``bias_part`` mean(error) /
    median(std) and ``scatter_part`` sd(error) / median(std) (sample std), ``bias_floor`` =
    scatter_part / sqrt(runs) (the std of the bias part that the scatter alone gives: a mean of
    few runs is not 0), and ``runs``.

    A std describes how far an estimate scatters from run to run; the mean error is the part of
    the error every run repeats (a bias: of the model structure or the data), which no std can
    cover honestly. With a constant std, honesty² = bias_part² + (runs - 1)/runs scatter_part².
    Runs without a finite error or a positive std are left out; NaN parts where none (the
    scatter part and floor, where one) is left."""
    e, s = np.asarray(error, float).ravel(), np.asarray(std, float).ravel()
    ok = np.isfinite(e) & np.isfinite(s) & (s > 0)
    e, s = e[ok], s[ok]
    n = len(e)
    if not n:
        return {"runs": 0, "honesty": math.nan, "bias_part": math.nan, "scatter_part": math.nan,
                "bias_floor": math.nan}
    med = float(np.median(s))
    scatter = float(e.std(ddof=1) / med) if n > 1 else math.nan
    return {"runs": n, "honesty": float(np.sqrt(np.mean((e / s) ** 2))), "bias_part": float(e.mean() / med),
            "scatter_part": scatter, "bias_floor": scatter / math.sqrt(n)}


def honesty_split(errors: dict, stds: dict) -> dict:
    """:func:`error_split` of each derivative (``errors``, ``stds``: {name: the runs' values})
    and over them all: ``honesty`` RMS(error/std) of every run and derivative, ``bias_part`` and
    ``scatter_part`` and ``bias_floor`` the RMS over the derivatives of theirs, ``largest_bias`` the three derivatives of the largest |bias part|, and ``derivatives``."""
    per = {k: error_split(errors[k], stds[k]) for k in errors if k in stds}
    per = {k: v for k, v in per.items() if v["runs"]}
    z = [np.asarray(errors[k], float).ravel() / np.asarray(stds[k], float).ravel() for k in per]
    z = np.concatenate(z) if z else np.array([])
    z = z[np.isfinite(z)]

    def rms(values):
        v = np.asarray([x for x in values if np.isfinite(x)], float)
        return float(np.sqrt(np.mean(v ** 2))) if len(v) else math.nan

    worst = sorted(per, key=lambda k: -abs(per[k]["bias_part"]))[:3]
    return {"derivatives": per, "runs": max((v["runs"] for v in per.values()), default=0),
            "honesty": rms(z), "bias_part": rms(v["bias_part"] for v in per.values()),
            "scatter_part": rms(v["scatter_part"] for v in per.values()),
            "bias_floor": rms(v["bias_floor"] for v in per.values()),
            "largest_bias": [(k, per[k]["bias_part"]) for k in worst]}
