"""Sensor model: what the instruments make of the true motion (noise, and the errors a test meets).

Two entry points:

* :func:`flightid.noise.add_noise` -- the paper's pseudo-noise (Gaussian, a percentage of each
  channel's maximum amplitude) on the paper's channels, which the simulators add themselves;
* :func:`apply_sensors` -- a full instrumentation model applied to a *true* record, seeded and
  configured per channel by a named preset (:data:`PRESETS`) or a JSON file of the same form:
  accelerometer away from the CG (lever-arm terms), flow-angle vanes and airspeed probe on a
  nose boom (kinematic position errors), optionally sensor positions given in an experimental
  axis system with a shifted reference point, then per channel a time delay (fractional delays
  by linear interpolation), a scale factor, a bias and noise, in that order, so that
  ``x_measured(t) = scale * x_true_at_sensor(t - delay) + bias + noise`` (CONVENTIONS.md).

Instrument misalignment: the accelerometer triad and the rate-gyro triad may each be mounted
a small angle off the body axes, ``accel_misalignment`` / ``gyro_misalignment`` = [phi, theta,
psi] in radians. The instrument axes are the body axes turned by the 3-2-1 sequence (psi about
z, then theta about the new y, then phi about the new x), as the Euler angles turn the earth
axes into the body axes; the triad reads the components of the true vector in its own axes,

    [ax, ay, az]_measured = R(phi, theta, psi) @ [ax, ay, az]_true_at_sensor

(:func:`misalignment_matrix`; to first order ax_m = ax + psi ay - theta az, ay_m = ay - psi ax
+ phi az, az_m = az + theta ax - phi ay, and the same for p, q, r), applied before the per-channel
errors above; the gyro's angular accelerations pdot, qdot, rdot turn with it. The corrected
value is R^T (measured - bias).

The true errors are written to ``meta["sensor_truth"]`` (no estimator reads it), the sensor
positions (metres from the CG, body axes) to ``meta["sensors"]``.

Specification (preset or JSON file)::

    {
      "accel_position": [x, y, z],      # m; from the CG, or from reference_point if given
      "flow_position": [x, y, z],       # alpha/beta vanes and airspeed probe
      "reference_point": [x, y, z],     # optional: origin of the experimental axis system, m from the CG
      "accel_misalignment": [phi, theta, psi],  # optional: rad, accelerometer triad against the body axes
      "gyro_misalignment": [phi, theta, psi],   # optional: rad, rate-gyro triad
      "noise_pct": 1.0,                 # optional: % of max |x| on every channel in noise_channels
      "noise_channels": ["beta", ...],  # optional (default: the paper's channels)
      "channels": {"beta": {"bias": 0.004, "scale": 1.05, "delay": 0.12,
                            "noise_std": 0.0005 | "noise_pct": 1.0}, ...}
    }
"""

from __future__ import annotations

import copy
import math
from pathlib import Path

import numpy as np
from numba import njit

from .aircraft import ATTAS_GEOMETRY
from .errors import FlightIDError
from .kinematics import accel_at, angular_accelerations, rates
from .noise import NOISE_CHANNELS
from .records import CHANNELS, FlightRecord, read_json

#: Channels a specification may give errors for (everything measured; not time, not qbar, not
#: coefficients). ``da``/``dr``/``de`` are measured too (control-surface position transducers).
SENSOR_CHANNELS = tuple(c for c in CHANNELS if c not in ("t", "qbar", "Cy", "Cl", "Cn"))

_SPEC_KEYS = {"name", "description", "accel_position", "flow_position", "reference_point", "noise_pct",
              "noise_channels", "channels", "accel_misalignment", "gyro_misalignment"}
#: The instrument triads that may be misaligned, with the channels each one measures.
TRIADS = {"accel": ("ax", "ay", "az"), "gyro": ("p", "q", "r")}
#: A misalignment larger than this (rad, about 6 deg) is a wrong sign or unit, not a mounting error.
MAX_MISALIGNMENT = 0.1
_CHANNEL_KEYS = {"bias", "scale", "delay", "noise_std", "noise_pct"}

#: Named sensor specifications. ``default`` is what ``flightid demo`` flies with.
PRESETS = {
    "clean": {
        "description": "ideal instruments at the CG: no errors, no noise",
        "channels": {},
    },
    "default": {
        "description": "realistic flight-test instrumentation: biases on the rates, accelerations and "
                       "flow angles, flow-vane scale factors, a 0.12 s sideslip delay, 1 % noise, "
                       "ATTAS accelerometer and nose-boom positions",
        "accel_position": list(ATTAS_GEOMETRY["accel_position"]),
        "flow_position": list(ATTAS_GEOMETRY["flow_position"]),
        "noise_pct": 1.0,
        "noise_channels": ["alpha", "beta", "p", "q", "r", "phi", "theta", "ax", "ay", "az",
                           "pdot", "qdot", "rdot"],
        "channels": {
            "p": {"bias": 0.0020}, "q": {"bias": 0.0015}, "r": {"bias": -0.0015},
            "ax": {"bias": 0.05}, "ay": {"bias": -0.04}, "az": {"bias": 0.08},
            "alpha": {"bias": 0.006, "scale": 1.05},
            "beta": {"bias": -0.004, "scale": 1.04, "delay": 0.12},
            "V": {"noise_std": 0.2}, "psi": {"noise_std": 0.002}, "h": {"noise_std": 1.0},
        },
    },
    "attas": {
        "description": "the ATTAS installation: accelerometer and nose-boom positions of the aircraft, "
                       "the sensor biases published for its flight-path reconstruction, small noise",
        "accel_position": list(ATTAS_GEOMETRY["accel_position"]),
        "flow_position": list(ATTAS_GEOMETRY["flow_position"]),
        "channels": {
            "ax": {"bias": 6.76e-3, "noise_std": 0.01}, "ay": {"bias": -1.51e-3, "noise_std": 0.01},
            "az": {"bias": 8.40e-2, "noise_std": 0.02},
            "p": {"bias": 1.03e-3, "noise_std": 2e-4}, "q": {"bias": 3.41e-3, "noise_std": 2e-4},
            "r": {"bias": 9.96e-4, "noise_std": 2e-4},
            "alpha": {"noise_std": 3e-4}, "beta": {"noise_std": 3e-4}, "V": {"noise_std": 0.1},
            "phi": {"noise_std": 3e-4}, "theta": {"noise_std": 3e-4}, "psi": {"noise_std": 3e-4},
            "h": {"noise_std": 0.5},
        },
    },
}
PRESETS["attas-like"] = PRESETS["attas"]


# ---- specification ------------------------------------------------------------------------
def load_spec(spec: str | dict) -> dict:
    """A checked sensor specification from a preset name, a JSON file path or a dict."""
    if isinstance(spec, dict):
        out, where = copy.deepcopy(spec), "sensor specification"
    elif isinstance(spec, (str, Path)) and str(spec).lower() in PRESETS:
        out, where = copy.deepcopy(PRESETS[str(spec).lower()]), f"sensor preset '{spec}'"
        out.setdefault("name", str(spec).lower())
    else:
        path = Path(spec)
        if not path.exists():
            raise FlightIDError(f"sensor specification '{spec}' is neither a preset "
                                f"({', '.join(sorted(PRESETS))}) nor an existing JSON file")
        out = read_json(path, "sensor specification")
        where = f"sensor specification {path}"
        if not isinstance(out, dict):
            raise FlightIDError(f"{where}: expected a JSON object")
        out.setdefault("name", str(path))
    unknown = set(out) - _SPEC_KEYS
    if unknown:
        raise FlightIDError(f"{where}: unknown key(s) {', '.join(sorted(unknown))} (known: {', '.join(sorted(_SPEC_KEYS))})")
    for key in ("accel_position", "flow_position", "reference_point", "accel_misalignment", "gyro_misalignment"):
        if key in out:
            what = "[phi, theta, psi] in radians" if key.endswith("misalignment") else "[x, y, z] in metres"
            try:
                vec = [float(v) for v in out[key]]
                assert len(vec) == 3 and all(np.isfinite(vec))
            except Exception:
                raise FlightIDError(f"{where}: '{key}' must be {what}") from None
            if key.endswith("misalignment") and max(abs(v) for v in vec) > MAX_MISALIGNMENT:
                raise FlightIDError(f"{where}: '{key}' {vec} is more than {MAX_MISALIGNMENT} rad: "
                                    "degrees where radians are expected?")
            out[key] = vec
    chans = out.get("channels", {}) or {}
    if not isinstance(chans, dict):
        raise FlightIDError(f"{where}: 'channels' must be an object keyed by channel name")
    for ch, errs in chans.items():
        if ch not in SENSOR_CHANNELS:
            raise FlightIDError(f"{where}: unknown channel '{ch}' (known: {', '.join(SENSOR_CHANNELS)})")
        if not isinstance(errs, dict) or set(errs) - _CHANNEL_KEYS:
            bad = sorted(set(errs) - _CHANNEL_KEYS) if isinstance(errs, dict) else errs
            raise FlightIDError(f"{where}: channel '{ch}': unknown error(s) {bad} (known: {', '.join(sorted(_CHANNEL_KEYS))})")
        for k, v in errs.items():
            try:
                errs[k] = float(v)
                assert np.isfinite(errs[k])
            except Exception:
                raise FlightIDError(f"{where}: channel '{ch}' {k} is not a number: {v!r}") from None
        if errs.get("scale", 1.0) == 0:
            raise FlightIDError(f"{where}: channel '{ch}' scale factor must not be zero")
        if errs.get("delay", 0.0) < 0 or errs.get("noise_std", 0.0) < 0 or errs.get("noise_pct", 0.0) < 0:
            raise FlightIDError(f"{where}: channel '{ch}': delay and noise must not be negative")
        if "noise_std" in errs and "noise_pct" in errs:
            raise FlightIDError(f"{where}: channel '{ch}': give noise_std or noise_pct, not both")
    out["channels"] = chans
    pct = float(out.get("noise_pct", 0.0))
    if not 0 <= pct <= 100:
        raise FlightIDError(f"{where}: noise_pct must be between 0 and 100, got {pct:g}")
    out["noise_pct"] = pct
    out["noise_channels"] = list(out.get("noise_channels", NOISE_CHANNELS))
    return out


# ---- kinematics of sensors away from the CG -------------------------------------------------
def angular_motion(record: FlightRecord) -> tuple[np.ndarray, np.ndarray]:
    """(omega, omega_dot), each (n, 3): the record's rates and angular accelerations
    (differentiated where the record has none; a missing q is zero)."""
    p, q, r = rates(record)
    return np.column_stack([p, q, r]), np.column_stack(angular_accelerations(record))


def flow_at(V, alpha, beta, omega: np.ndarray, displacement):
    """Airspeed, angle of attack and sideslip seen at a point displaced by ``displacement`` (m)
    from where V, alpha, beta are given: the local air velocity is v + omega x d.

    For a nose boom (d = (x_f, y_f, z_f)) this gives, to first order,
    alpha_f = alpha - q x_f / V + p y_f / V and beta_f = beta + r x_f / V - p z_f / V.
    """
    V, alpha, beta = (np.asarray(a, dtype=float) for a in (V, alpha, beta))
    vel = np.column_stack([V * np.cos(alpha) * np.cos(beta), V * np.sin(beta), V * np.sin(alpha) * np.cos(beta)])
    vel = vel + np.cross(omega, np.broadcast_to(np.asarray(displacement, dtype=float), vel.shape))
    Vf = np.sqrt(np.sum(vel * vel, axis=1))
    return Vf, np.arctan2(vel[:, 2], vel[:, 0]), np.arcsin(vel[:, 1] / Vf)


@njit(cache=True)
def misalignment_matrix(phi: float, theta: float, psi: float) -> np.ndarray:
    """R(phi, theta, psi): components in the body axes -> in the axes of an instrument triad
    turned by the 3-2-1 sequence psi, theta, phi (measured = R @ true; the inverse is R.T)."""
    sf, cf, st, ct, sp, cp = math.sin(phi), math.cos(phi), math.sin(theta), math.cos(theta), math.sin(psi), math.cos(psi)
    R = np.empty((3, 3))
    R[0, 0], R[0, 1], R[0, 2] = ct * cp, ct * sp, -st
    R[1, 0], R[1, 1], R[1, 2] = sf * st * cp - cf * sp, sf * st * sp + cf * cp, sf * ct
    R[2, 0], R[2, 1], R[2, 2] = cf * st * cp + sf * sp, cf * st * sp - sf * cp, cf * ct
    return R


def misaligned(vectors: np.ndarray, angles, inverse: bool = False) -> np.ndarray:
    """Rows of ``vectors`` (n, 3) as a triad misaligned by ``angles`` reads them (R @ v), or with
    ``inverse`` the body-axis vectors such a triad's readings stand for (R.T @ v)."""
    R = misalignment_matrix(*(float(a) for a in angles))
    return vectors @ (R if inverse else R.T)


def _misalign(record: FlightRecord, data, spec: dict) -> dict:
    """Turn the accelerometer and rate-gyro readings (and pdot, qdot, rdot with the gyro) into the
    misaligned triads' axes; the angles used, by triad."""
    used = {}
    for triad, chans in TRIADS.items():
        angles = spec.get(f"{triad}_misalignment")
        if angles is None or not any(angles):
            continue
        groups = [chans] + ([("pdot", "qdot", "rdot")] if triad == "gyro" else [])
        for group in groups:
            if not all(c in data for c in group):
                if group is chans:
                    record.require(chans, f"{triad} misalignment")
                continue
            v = misaligned(np.column_stack([data[c].to_numpy(dtype=float) for c in group]), angles)
            for i, c in enumerate(group):
                data[c] = v[:, i]
        used[f"{triad}_misalignment"] = [float(a) for a in angles]
    return used


def delayed(t: np.ndarray, x: np.ndarray, delay: float) -> np.ndarray:
    """x(t - delay) by linear interpolation (fractional delays); the first value is held before
    the record starts."""
    if delay == 0:
        return x.copy()
    return np.interp(t - delay, t, x)


# ---- the model --------------------------------------------------------------------------
def _move_sensors(record: FlightRecord, data, s: dict, ref: np.ndarray) -> tuple[dict, dict]:
    """The accelerometer and the flow sensors moved to their positions in ``s`` (readings of
    ``data`` changed in place); the record's new ``sensors`` section and the positions for the truth."""
    sensors = dict(record.meta.get("sensors") or {})
    truth_pos = {}
    if "accel_position" in s:
        new = ref + np.asarray(s["accel_position"])
        old = record.sensor_position("accel_position")
        missing = [c for c in ("ax", "ay", "az") if c not in data]
        if missing and np.any(new != old):
            raise FlightIDError(f"{record.name}: accelerometer position needs channels ax, ay, az (missing {', '.join(missing)})")
        if np.any(new != old):
            omega, omega_dot = angular_motion(record)
            a = accel_at(np.column_stack([record["ax"], record["ay"], record["az"]]), omega, omega_dot, new - old)
            data["ax"], data["ay"], data["az"] = a[:, 0], a[:, 1], a[:, 2]
        sensors["accel_position"] = new.tolist()
        truth_pos["accel_position"] = new.tolist()
    if "flow_position" in s:
        new = ref + np.asarray(s["flow_position"])
        old = record.sensor_position("flow_position")
        if np.any(new != old):
            record.require(("V", "alpha", "beta", "p", "r"), "flow sensors away from the CG")
            omega, _ = angular_motion(record)
            Vf, af, bf = flow_at(record["V"], record["alpha"], record["beta"], omega, new - old)
            data["V"], data["alpha"], data["beta"] = Vf, af, bf  # a qbar channel stays the CG's
        sensors["flow_position"] = new.tolist()
        truth_pos["flow_position"] = new.tolist()
    if "reference_point" in s:
        sensors["reference_point"] = ref.tolist()
    return sensors, truth_pos


def _noise_stds(record: FlightRecord, s: dict) -> dict:
    """Noise std by channel: amplitudes from the true signals, before any error is applied."""
    noise_std = {}
    for ch in s["noise_channels"]:
        if ch in record.data and s["noise_pct"] > 0:
            noise_std[ch] = s["noise_pct"] / 100.0 * float(np.max(np.abs(record[ch])))
    for ch, errs in s["channels"].items():
        if "noise_std" in errs:
            noise_std[ch] = errs["noise_std"]
        elif "noise_pct" in errs and ch in record.data:
            noise_std[ch] = errs["noise_pct"] / 100.0 * float(np.max(np.abs(record[ch])))
    return noise_std


def apply_sensors(record: FlightRecord, spec: str | dict, seed: int = 0) -> FlightRecord:
    """What the instruments described by ``spec`` record of the true ``record``.

    ``spec`` is a preset name (:data:`PRESETS`: clean, default, attas), a JSON file path or a
    dict of the form in the module docstring. Sensor positions are relative to the positions
    the record already has (a true record has its sensors at the CG). Returns a new record;
    the true errors are in ``meta["sensor_truth"]`` (bias/scale/delay/noise_std keyed by channel,
    accel_misalignment / gyro_misalignment as [phi, theta, psi] where given).
    """
    s = load_spec(spec)
    out = record.copy()
    data = out.data
    t = record.t
    n = len(t)
    if n < 2:
        raise FlightIDError(f"{record.name}: too few samples ({n}) for a sensor model")
    ref = np.asarray(s.get("reference_point", [0.0, 0.0, 0.0]))
    sensors, truth_pos = _move_sensors(record, data, s, ref)
    truth_pos.update(_misalign(record, data, s))
    noise_std = _noise_stds(record, s)

    bias, scale, delay = {}, {}, {}
    absent = [ch for ch in s["channels"] if ch not in data]
    if absent:
        raise FlightIDError(f"{record.name}: sensor specification has errors for channel(s) "
                            f"{', '.join(absent)} that the record does not have")
    for ch, errs in s["channels"].items():
        x = data[ch].to_numpy(dtype=float)
        d, k, b = errs.get("delay", 0.0), errs.get("scale", 1.0), errs.get("bias", 0.0)
        if d:
            x = delayed(t, x, d)
            delay[ch] = d
        if k != 1.0:
            x = k * x
            scale[ch] = k
        if b:
            x = x + b
            bias[ch] = b
        data[ch] = x
    rng = np.random.default_rng(seed)
    for ch in sorted(noise_std):  # sorted: the same seed gives the same noise whatever the spec order
        if ch in data and noise_std[ch] > 0:
            data[ch] = data[ch].to_numpy(dtype=float) + rng.normal(0.0, noise_std[ch], n)

    if sensors:
        out.meta["sensors"] = sensors
    st = out.meta.setdefault("sensor_truth", {})
    prev_noise = st.get("noise_std", {})
    combined = {ch: float(np.hypot(prev_noise.get(ch, 0.0), noise_std.get(ch, 0.0)))
                for ch in set(prev_noise) | set(noise_std)}
    st.update({"bias": bias, "scale": scale, "delay": delay, "noise_std": combined,
               "sensor_seed": seed, "sensor_spec": s.get("name", "custom")})
    st.update(truth_pos)
    if "reference_point" in s:
        st["reference_point"] = ref.tolist()
    out.meta["source"] = (str(out.meta.get("source", "")) + f"; sensors: {s.get('name', 'custom')} (seed {seed})").lstrip("; ")
    return out
