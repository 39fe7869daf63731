"""The report section of a flight-path reconstruction: each estimated sensor error with its
std, beside the true one where the records are simulations that carry ``sensor_truth``."""

from __future__ import annotations

import math

import numpy as np

from ..records import FlightRecord

UNITS = {"ax": "m/s²", "ay": "m/s²", "az": "m/s²", "p": "rad/s", "q": "rad/s", "r": "rad/s",
         "alpha": "rad", "beta": "rad", "V": "m/s", "phi": "rad", "theta": "rad", "psi": "rad", "h": "m"}
#: Sensor-error kinds of a reconstruction result, with the value that means "no error".
KINDS = (("bias", 0.0), ("scale", 1.0), ("delay", 0.0))
HOW = {"ml": "Maximum-likelihood (filter-error) fit with an EKF + RTS smoother",
       "ekf": "EKF + RTS smoother with the sensor errors as augmented states"}


def _mean_true(ch: str, measured: list[FlightRecord], truth: dict) -> float:
    """Mean of the true channel over the records (measured = scale * true + bias)."""
    vals = [r[ch] for r in measured if r.has(ch)]
    if not vals:
        return 0.0
    sc, bi = (truth.get("scale") or {}).get(ch, 1.0), (truth.get("bias") or {}).get(ch, 0.0)
    return (float(np.mean(np.concatenate(vals))) - bi) / sc


def _row(kind: str, ch: str, v: float, sd, held: dict, truth, neutral: float, measured) -> list[str]:
    unit = "-" if kind == "scale" else ("s" if kind == "delay" else UNITS.get(ch, "SI"))
    is_held = kind == "scale" and f"scale_{ch}" in held
    row = [f"{kind} {ch}", unit, f"{v:+.5g}" + (" (held)" if is_held else ""),
           f"{sd:.3g}" if isinstance(sd, (int, float)) and math.isfinite(sd) else "–"]
    if truth is not None:
        tv = (truth.get(kind) or {}).get(ch, neutral)
        if kind == "bias" and f"scale_{ch}" in held:
            # With the scale held at 1 the bias absorbs (scale - 1) * mean: compare like with like.
            tv = tv + ((truth.get("scale") or {}).get(ch, 1.0) - 1.0) * _mean_true(ch, measured, truth)
        row += [f"{tv:+.5g}", "–" if is_held else f"{v - tv:+.3g}"]
    return row


def reconstruction_section(recon, measured: list[FlightRecord] | None = None):
    """The section: a table of every estimated bias, scale factor and delay (true values and
    errors where the records carry ``sensor_truth``), and the parameters held."""
    from ..report.markdown import Section, Table

    measured = list(measured or [])
    truth = next((r.meta["sensor_truth"] for r in measured if isinstance(r.meta.get("sensor_truth"), dict)), None)
    held = getattr(recon, "held", {}) or {}
    rows = []
    for kind, neutral in KINDS:
        stds = (recon.std or {}).get(kind, {})
        for ch, v in (getattr(recon, kind) or {}).items():
            rows.append(_row(kind, ch, v, stds.get(ch), held, truth, neutral, measured))
    header = ["sensor error", "unit", "estimate", "std"] + (["true", "estimate − true"] if truth else [])
    sec = Section("Data-compatibility check (flight-path reconstruction)")
    est_method = (getattr(recon, "estimation", {}) or {}).get("method", "ekf")
    sec.add(HOW.get(est_method, est_method) + " over " + ", ".join(r.name for r in measured) +
            ": the sensor biases, scale factors and delays below were estimated and removed before the "
            "estimators ran (measured = scale × true(t − delay) + bias).")
    notes = ["Rows with a true value are simulations with known sensor errors."] if truth else []
    notes += [f"{k.replace('_', ' ')}: {why}" for k, why in held.items()]
    sec.add(Table(header, rows, notes))
    return sec
