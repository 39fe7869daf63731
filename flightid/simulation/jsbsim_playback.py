"""Open-loop playback: a JSBSim aircraft model flown through a flight record's measured
control inputs, for the proof of match (:mod:`flightid.proof`).

The model is trimmed by JSBSim's full trim at the record's initial condition: its equivalent
airspeed (from ``V`` and ``rho``), altitude (``h``, else the sidecar's condition, else the ISA
altitude of ``rho``) and flight-path angle (from the attitude and flow angles), wings level.
The record's initial bank, sideslip and body rates are then set as the initial state (JSBSim's
full trim holds the wings level, so a banked or sideslipping start is a perturbation of that
trim, not a trimmed state). The record's controls about their initial values (the record's
trim) are added to the model's own trim as the surface commands ``fcs/aileron-cmd-rad``,
``fcs/rudder-cmd-rad``, ``fcs/elevator-cmd-rad``: the record's ``da``, ``dr``, ``de`` are
surface positions, so where the model's actuator is a first-order lag (read from its XML)
the command is led by the lag (u + u'/lag) for the surface to follow the record. The
stabiliser ih of a record that has it is set whole (not about its trim) before the trim and
then follows the record, where the model reads it (an exported model with CL_ih, Cm_ih:
``fcs/ih-rad``; the identified model read the record's ih whole). The
throttle is held at the model's trim unless the record's ``thrust`` moves by more than
:data:`THRUST_INPUT` of its initial value: then each engine's throttle is scaled by the
thrust the record asks of the model's trim thrust (no spool dynamics inverted).

Segments (``segments`` seconds, opt-in): the record is cut into pieces and each is flown
from a new trim at its own initial condition, so that a long record's drift does not carry
from one piece into the next; a piece starting mid-manoeuvre first runs its actuators to the
record's surfaces (ACTUATOR_SETTLE_S), then starts from the record's state. The accelerations of the result are at the record's
accelerometer position (``sensors.accel_position``), the airspeed and flow angles at its flow
sensor (``sensors.flow_position``), where the record measured them.
"""

from __future__ import annotations

import math
import time
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from ..atmosphere import RHO0
from ..errors import FlightIDError
from ..records import FlightRecord
from ..units import FT, KT
from .jsbsim import fly_commands
from .jsbsim_fdm import new_fdm, trim_level_flight
from .jsbsim_model import LBF, STABILISER_PROPERTY

#: Relative movement of the record's thrust ((max - min) / initial) above which the throttle
#: follows it; below it, the thrust changes only with speed and altitude at a fixed throttle.
THRUST_INPUT = 0.05
#: The switch of an exported model's Kirchhoff stall (flightid.exporting; off as loaded, for the
#: trim): an identified stall is part of the model flown. The package's ATTAS's own stall
#: (aero/attas/kirchhoff-on) is a simulation option and stays off.
EXPORTED_STALL = "aero/flightid/kirchhoff-on"
#: Seconds at a segment's start averaged for its initial condition and the record's trim
#: controls (a few samples: less noise than one, still the start).
INITIAL_SECONDS = 0.2
#: Seconds a segment's actuators are run to its first surface commands before it starts (ten
#: time constants of a 20 1/s actuator lag; 30 deg at 60 deg/s).
ACTUATOR_SETTLE_S = 0.5
#: Channels the playback needs in the record.
REQUIRED = ("t", "V", "alpha", "beta", "theta", "phi", "p", "q", "r")
CONTROL_COMMANDS = {"da": "fcs/aileron-cmd-rad", "dr": "fcs/rudder-cmd-rad", "de": "fcs/elevator-cmd-rad"}


@dataclass
class Playback:
    """The simulated record (the contract's channels, on the record's time axis), where each
    segment starts (s), the trim of each segment, and how the controls were flown."""

    record: FlightRecord
    model: Path
    segments: list
    trims: list = field(default_factory=list)
    mode: str = "one open-loop flight from the record's initial trim"
    timing_s: float = 0.0


def resolve_aircraft(path) -> Path:
    """The aircraft folder of a JSBSim model: ``path`` itself if it holds ``NAME/NAME.xml``
    as ``NAME.xml``, else the one aircraft in ``path/aircraft/`` or ``path/``."""
    p = Path(path)
    if not p.is_dir():
        raise FlightIDError(f"JSBSim model folder {p} not found")
    if (p / f"{p.name}.xml").is_file():
        return p
    for base in (p / "aircraft", p):
        found = sorted(d for d in base.iterdir() if d.is_dir() and (d / f"{d.name}.xml").is_file()) \
            if base.is_dir() else []
        if len(found) == 1:
            return found[0]
        if len(found) > 1:
            raise FlightIDError(f"{base} holds several aircraft ({', '.join(d.name for d in found)}); "
                                "name the aircraft folder")
    raise FlightIDError(f"{p} is not a JSBSim model: no NAME/NAME.xml in it, nor in {p / 'aircraft'}")


def actuator_lags(aircraft: Path) -> dict:
    """{control: first-order lag (1/s)} of the actuators whose outputs are ``fcs/da-rad``,
    ``fcs/dr-rad``, ``fcs/de-rad`` in the model's XML (absent: no lag to lead)."""
    try:
        root = ET.parse(aircraft / f"{aircraft.name}.xml").getroot()
    except ET.ParseError as exc:
        raise FlightIDError(f"malformed JSBSim model {aircraft}: {exc}") from None
    lags = {}
    for act in root.iter("actuator"):
        out, lag = act.find("output"), act.find("lag")
        if out is not None and lag is not None and out.text:
            ch = out.text.strip().rsplit("/", 1)[-1].replace("-rad", "")
            if ch in CONTROL_COMMANDS:
                lags[ch] = float(lag.text)
    return lags


def playback(model, record: FlightRecord, segments: float | None = None, integration_hz: float = 120.0) -> Playback:
    """Fly ``record``'s controls open loop in the JSBSim model at ``model`` (a JSBSim root
    with ``aircraft/NAME/NAME.xml``, or the aircraft folder); ``segments``: seconds per
    re-trimmed segment (None: one flight). Returns a :class:`Playback`."""
    t_start = time.perf_counter()
    aircraft = resolve_aircraft(model)
    _check_record(record)
    bounds = _segment_bounds(record, segments)
    lags = actuator_lags(aircraft)
    pieces, trims = [], []
    reference = initial_condition(record, 0)  # the record's trim: controls and alpha about it
    for i0, i1 in bounds:
        data, trim = _fly_segment(aircraft, record, i0, i1, lags, integration_hz, reference)
        pieces.append(data)
        trims.append(trim)
    data = pd.concat(pieces, ignore_index=True)
    data["t"] = record.t[: len(data)]
    data = _at_sensors(data, record.sensor_position("accel_position"), record.sensor_position("flow_position"))
    meta = {"aircraft": record.meta["aircraft"], "sensors": dict(record.meta.get("sensors") or {}),
            "source": f"open-loop playback of {record.name} in the JSBSim model {aircraft}",
            "playback": {"model": str(aircraft), "segment_starts_s": [float(record.t[i]) for i, _ in bounds],
                         "trims": trims}}
    if "engines" in record.meta:
        meta["engines"] = record.meta["engines"]
    mode = (f"{len(bounds)} segment(s) of {segments:g} s, each re-trimmed at its own start" if segments
            else "one open-loop flight from the record's initial trim")
    sim = FlightRecord(data, meta, f"{record.name}@{aircraft.name}")
    return Playback(sim, aircraft, [float(record.t[i]) for i, _ in bounds], trims, mode,
                    time.perf_counter() - t_start)


def _check_record(record: FlightRecord) -> None:
    missing = [c for c in REQUIRED if not record.has(c)]
    if not record.has("rho") and not record.has("qbar"):
        missing.append("rho (or qbar)")
    if missing:
        raise FlightIDError(f"{record.name}: playback needs the channel(s) {', '.join(missing)}")
    if not any(record.has(c) for c in CONTROL_COMMANDS):
        raise FlightIDError(f"{record.name}: no control inputs to fly (da, dr or de)")
    if len(record) < 3:
        raise FlightIDError(f"{record.name}: too short to fly ({len(record)} samples)")


def _segment_bounds(record: FlightRecord, segments: float | None) -> list[tuple[int, int]]:
    """(first sample, one past the last) of each segment; the last reaches the record's end."""
    n = len(record)
    if segments is None:
        return [(0, n)]
    if not (math.isfinite(segments) and segments > 0):
        raise FlightIDError(f"--segments must be a positive number of seconds, got {segments:g}")
    step = max(int(round(segments / record.dt)), 2)
    starts = list(range(0, n, step))
    if len(starts) > 1 and n - starts[-1] < 2:
        starts.pop()
    return [(s, starts[k + 1] if k + 1 < len(starts) else n) for k, s in enumerate(starts)]


def initial_condition(record: FlightRecord, i0: int, mean: bool = True) -> dict:
    """The record's state at sample ``i0`` (``mean``: averaged over INITIAL_SECONDS from it):
    EAS (kn), altitude (ft), flight-path angle (deg), and the channels (SI)."""
    n = max(1, int(round(INITIAL_SECONDS / record.dt))) if mean else 1
    sl = slice(i0, min(i0 + n, len(record)))
    m = {c: float(np.mean(record[c][sl])) for c in REQUIRED[1:] + ("rho", "psi", "h", "da", "dr", "de", "ih", "thrust")
         if record.has(c)}
    cond = record.meta.get("condition") or {}
    if "h" in m:
        alt_ft = m["h"] / FT
    elif "altitude_ft" in cond:
        alt_ft = float(cond["altitude_ft"])
    else:  # the ISA altitude of the density (troposphere)
        alt_ft = (1.0 - (m["rho"] / RHO0) ** (1 / 4.25588)) / 2.25577e-5 / FT
    a, b, th, ph = m["alpha"], m["beta"], m["theta"], m["phi"]
    sin_gamma = (math.cos(a) * math.cos(b) * math.sin(th)
                 - (math.sin(ph) * math.sin(b) + math.cos(ph) * math.sin(a) * math.cos(b)) * math.cos(th))
    return {**m, "speed_kts": m["V"] * math.sqrt(m["rho"] / RHO0) / KT, "altitude_ft": alt_ft,
            "gamma_deg": math.degrees(math.asin(max(-1.0, min(1.0, sin_gamma))))}


def _fly_segment(aircraft: Path, record: FlightRecord, i0: int, i1: int, lags: dict, integration_hz: float,
                 reference: dict):
    """Trim at the record's condition at sample ``i0``, start from its bank, sideslip, rates
    and angle of attack about its trim (``reference``: the record's initial condition), fly its
    controls about their trim values to sample ``i1`` (exclusive): (channel table, the trim)."""
    rate_hz = 1.0 / record.dt
    sub = max(1, math.ceil(integration_hz / rate_hz - 1e-9))
    ic = initial_condition(record, i0, mean=i0 == 0)  # a later segment starts mid-manoeuvre: its sample
    fdm = new_fdm(1.0 / (rate_hz * sub), [], aircraft)
    stabiliser = "ih" in ic and fdm.get_property_manager().hasNode(STABILISER_PROPERTY)
    if stabiliser:  # the model trims at the record's stabiliser
        fdm[STABILISER_PROPERTY] = ic["ih"]
    trim_level_flight(fdm, ic["speed_kts"], ic["altitude_ft"], ic["gamma_deg"])
    if fdm.get_property_manager().hasNode(EXPORTED_STALL):  # an identified stall flies, after the trim
        fdm[EXPORTED_STALL] = 1.0
    trim = {"t_s": float(record.t[i0]), "speed_kts": ic["speed_kts"], "altitude_ft": ic["altitude_ft"],
            "gamma_deg": ic["gamma_deg"], "alpha": fdm["aero/alpha-rad"], "theta": fdm["attitude/theta-rad"],
            "de": fdm["fcs/de-rad"], "da": fdm["fcs/da-rad"], "dr": fdm["fcs/dr-rad"],
            "thrust": fdm["forces/fbx-prop-lbs"] * LBF}
    state = _start_from_record(fdm, ic, ic["alpha"] - reference["alpha"])
    n_out = i1 - i0
    steps = np.arange(1, (n_out - 1) * sub + 1) / (rate_hz * sub)
    commands = _control_commands(record, i0, i1, steps, lags, reference)
    commands.update(_throttle_commands(fdm, record, i0, i1, steps, reference, trim["thrust"]))
    if stabiliser:
        commands[STABILISER_PROPERTY] = np.interp(steps, record.t[i0:i1] - record.t[i0], record["ih"][i0:i1])
    if i0 > 0:
        _settle_actuators(fdm, commands, state, int(round(ACTUATOR_SETTLE_S * rate_hz * sub)))
    data = fly_commands(fdm, commands, rate_hz, sub, n_out, record.name)[0]
    if not np.all(np.isfinite(data.to_numpy())):
        raise FlightIDError(f"JSBSim diverged flying {record.name}'s inputs from t = {record.t[i0]:.2f} s")
    return data, trim


def _start_from_record(fdm, ic: dict, dalpha: float) -> dict:
    """The trimmed state with the record's bank, sideslip and body rates, and its angle of
    attack's departure ``dalpha`` from the record's trim added to the model's trim alpha and
    theta (the flight-path angle kept; the airspeed the model's trim); returns the state set."""
    V = fdm["velocities/vt-fps"]
    a, b = fdm["aero/alpha-rad"] + dalpha, ic["beta"]
    values = {"ic/h-sl-ft": fdm["position/h-sl-ft"], "ic/psi-true-rad": 0.0,
              "ic/theta-rad": fdm["attitude/theta-rad"] + dalpha, "ic/phi-rad": ic["phi"],
              "ic/u-fps": V * math.cos(a) * math.cos(b), "ic/v-fps": V * math.sin(b),
              "ic/w-fps": V * math.sin(a) * math.cos(b),
              "ic/p-rad_sec": ic["p"], "ic/q-rad_sec": ic["q"], "ic/r-rad_sec": ic["r"]}
    _apply_state(fdm, values)
    return values


def _apply_state(fdm, values: dict) -> None:
    for k, v in values.items():  # the attitude before the body velocities: those are set in it
        fdm[k] = v
    fdm.run_ic()


def _settle_actuators(fdm, commands: dict, state: dict, steps: int) -> None:
    """A segment starting mid-manoeuvre: the surfaces brought to their first commands (the
    actuators' states survive ``run_ic``), then the state set back to the record's."""
    for prop, values in commands.items():
        fdm[prop] = float(values[0])
    for _ in range(steps):
        fdm.run()
    _apply_state(fdm, state)


def _control_commands(record: FlightRecord, i0: int, i1: int, steps: np.ndarray, lags: dict, ic: dict) -> dict:
    """{command property: value at each integration step}: the record's controls about their
    trim values (``ic``), led by the actuator lag where the model has one."""
    t = record.t[i0:i1] - record.t[i0]
    out = {}
    for ch, prop in CONTROL_COMMANDS.items():
        if not record.has(ch):
            out[prop] = np.zeros(len(steps))
            continue
        delta = record[ch][i0:i1] - ic[ch]
        cmd = np.interp(steps, t, delta)
        if ch in lags and lags[ch] > 0 and len(t) > 2:
            cmd = cmd + np.interp(steps, t, np.gradient(delta, t)) / lags[ch]
        out[prop] = cmd
    return out


def _throttle_commands(fdm, record: FlightRecord, i0: int, i1: int, steps: np.ndarray, ic: dict,
                       model_thrust: float) -> dict:
    """{throttle property: value per step} where the record's thrust moves (THRUST_INPUT),
    else {} (the trim throttle held)."""
    if not record.has("thrust") or model_thrust <= 0:
        return {}
    thrust = record["thrust"][i0:i1]
    if np.ptp(thrust) <= THRUST_INPUT * max(abs(ic["thrust"]), 1.0):
        return {}
    wanted = np.interp(steps, record.t[i0:i1] - record.t[i0], model_thrust + thrust - ic["thrust"])
    out, i = {}, 0
    while fdm.get_property_manager().get_node(f"fcs/throttle-cmd-norm[{i}]", False) is not None:
        trim_throttle = fdm[f"fcs/throttle-cmd-norm[{i}]"]
        out[f"fcs/throttle-cmd-norm[{i}]"] = np.clip(trim_throttle * wanted / model_thrust, 0.0, 1.0)
        i += 1
    return out


def _at_sensors(data: pd.DataFrame, accel: np.ndarray, flow: np.ndarray) -> pd.DataFrame:
    """The CG's accelerations and flow moved to the record's sensors (m from the CG, body axes):
    a_s = a + omega_dot x r + omega x (omega x r) at ``accel``; the air velocity v + omega x r
    at ``flow`` gives its V, alpha, beta (no upwash or sidewash: the model has none)."""
    out = data.copy()
    w = data[["p", "q", "r"]].to_numpy()
    if np.any(accel):
        wdot = data[["pdot", "qdot", "rdot"]].to_numpy()
        extra = np.cross(wdot, accel) + np.cross(w, np.cross(w, accel))
        for k, a in enumerate(("ax", "ay", "az")):
            out[a] = data[a] + extra[:, k]
    if np.any(flow):
        V, a, b = (data[c].to_numpy() for c in ("V", "alpha", "beta"))
        uvw = np.column_stack([V * np.cos(a) * np.cos(b), V * np.sin(b), V * np.sin(a) * np.cos(b)])
        uvw = uvw + np.cross(w, flow)
        out["V"] = np.linalg.norm(uvw, axis=1)
        out["alpha"] = np.arctan2(uvw[:, 2], uvw[:, 0])
        out["beta"] = np.arcsin(uvw[:, 1] / out["V"].to_numpy())
    return out
