"""Fit statistics shared by every estimator, the validation and the report: one definition of
R^2, of the residual checks (whiteness, largest residual), of Theil's inequality coefficient
and of a channel's white-noise level."""

from __future__ import annotations

import math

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


def white_noise_std(x: np.ndarray) -> float:
    """Std of the white noise on a smooth signal, from the robust spread (MAD) of its third
    differences (variance 20 sigma^2 for white noise; a smooth signal contributes little)."""
    x = np.asarray(x, dtype=float)
    if len(x) < 8:
        return 0.0
    d = np.diff(x, 3)
    return float(1.4826 * np.median(np.abs(d - np.median(d))) / math.sqrt(20.0))
