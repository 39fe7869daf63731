"""Sensor model: what the instruments make of the true motion (noise, and the errors a test meets)."""

from __future__ import annotations

import numpy as np

from .errors import FlightIDError
from .records import FlightRecord

#: The measured channels the paper's pseudo-noise goes on (motion variables and the
#: accelerations the coefficients are computed from).
NOISE_CHANNELS = ("beta", "p", "r", "phi", "ay", "pdot", "rdot")


def add_noise(record: FlightRecord, pct: float, seed: int = 0, channels=NOISE_CHANNELS) -> FlightRecord:
    """The paper's measurement noise: uncorrelated Gaussian, std = pct % of each channel's
    maximum amplitude. The std used per channel goes into ``sensor_truth.noise_std``."""
    if pct < 0 or pct > 100:
        raise FlightIDError(f"noise level must be a percentage between 0 and 100, got {pct:g}")
    rng = np.random.default_rng(seed)
    out = record.copy()
    stds = {}
    for ch in channels:
        if ch not in out.data:
            continue
        x = out.data[ch].to_numpy(dtype=float)
        std = pct / 100.0 * float(np.max(np.abs(x)))
        out.data[ch] = x + rng.normal(0.0, std, size=x.shape) if std > 0 else x
        stds[ch] = std
    st = out.meta.setdefault("sensor_truth", {})
    st.setdefault("noise_std", {}).update(stds)
    st["noise_pct"] = pct
    st["noise_seed"] = seed
    return out
