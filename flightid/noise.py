"""The paper's pseudo-noise: uncorrelated Gaussian measurement noise, a percentage of each
channel's amplitude, on the channels the paper puts it on. The simulators add it (``noise_pct``);
the full instrumentation model, biases, delays and sensors away from the CG, is
:func:`flightid.sensors.apply_sensors`."""

from __future__ import annotations

import numpy as np

from .errors import FlightIDError
from .excitation import excited_axes
from .records import FlightRecord

#: The measured channels the paper's pseudo-noise goes on (motion variables and the
#: accelerations the coefficients are computed from).
NOISE_CHANNELS = ("beta", "p", "r", "phi", "ay", "pdot", "rdot")
#: The same for the longitudinal motion (elevator manoeuvres): the output-error model's outputs.
LONGITUDINAL_NOISE_CHANNELS = ("V", "alpha", "q", "theta", "ax", "az", "qdot", "h")


def add_noise(record: FlightRecord, pct: float, seed: int = 0, channels=None) -> FlightRecord:
    """The paper's measurement noise: uncorrelated Gaussian, std = pct % of each channel's
    maximum amplitude: max |x| for the lateral channels (motion about wings level), max |x - x_0|
    about the first sample (the trim) for the longitudinal ones, which sit on large trim values
    (the airspeed's excursion, not its 100 m/s; az's, not g). ``channels`` None: :data:`NOISE_CHANNELS`, and
    :data:`LONGITUDINAL_NOISE_CHANNELS` after them where the record is an elevator manoeuvre
    (its elevator moves; the inputs stay noiseless). The std used per channel goes into
    ``sensor_truth.noise_std``."""
    if pct < 0 or pct > 100:
        raise FlightIDError(f"noise level must be a percentage between 0 and 100, got {pct:g}")
    if channels is None:
        longitudinal = "longitudinal" in excited_axes(record)
        channels = NOISE_CHANNELS + (LONGITUDINAL_NOISE_CHANNELS if longitudinal else ())
    rng = np.random.default_rng(seed)
    out = record.copy()
    stds = {}
    for ch in channels:
        if ch not in out.data:
            continue
        x = out.data[ch].to_numpy(dtype=float)
        amplitude = x - x[0] if ch in LONGITUDINAL_NOISE_CHANNELS else x
        std = pct / 100.0 * float(np.max(np.abs(amplitude)))
        out.data[ch] = x + rng.normal(0.0, std, size=x.shape) if std > 0 else x
        stds[ch] = std
    st = out.meta.setdefault("sensor_truth", {})
    st.setdefault("noise_std", {}).update(stds)
    st["noise_pct"] = pct
    st["noise_seed"] = seed
    return out
