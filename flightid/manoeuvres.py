"""Manoeuvre library: control-input time histories for flight tests and simulations.

A :class:`Signal` is a function of time (seconds) returning a deflection in radians;
a :class:`Manoeuvre` bundles the aileron, rudder and elevator signals of one test point
(deflections about the trim setting). ``preset("case5")`` gives the Delta-method paper's
simulated cases 1-7; ``preset("elv3211")``, ``"elvdoublet"``, ``"elvpulse"``, ``"combined"`` and
``"qstall"`` (the quasi-steady stall) the elevator manoeuvres of the longitudinal axis; ``"msine_ar"`` and ``"msine_aer"`` orthogonal
multisines on all surfaces at once (designed by :mod:`flightid.input_design`).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field
from typing import Callable, Sequence

import numpy as np

from .errors import FlightIDError
from .input_design import (SURFACES, MultisineDesign, band_harmonics, cached_design, deal_harmonics,
                           multisine_label)
from .units import DEG



class Signal:
    """A control input u(t); add, scale and delay signals to build combinations."""

    def __init__(self, func: Callable[[np.ndarray], np.ndarray], end: float = 0.0, label: str = ""):
        self._func = func
        self.end = float(end)  # time after which the signal is back to rest (0 if it never moves)
        self.label = label

    def __call__(self, t) -> np.ndarray:
        t = np.asarray(t, dtype=float)
        return np.asarray(self._func(t), dtype=float) * np.ones_like(t)

    def __add__(self, other: "Signal") -> "Signal":
        return Signal(lambda t: self(t) + other(t), max(self.end, other.end), f"{self.label}+{other.label}")

    def __mul__(self, k: float) -> "Signal":
        return Signal(lambda t: k * self(t), self.end, f"{k:g}*{self.label}")

    __rmul__ = __mul__

    def delayed(self, seconds: float) -> "Signal":
        return Signal(lambda t: self(t - seconds), self.end + seconds, f"{self.label} delayed {seconds:g}s")


def zero() -> Signal:
    return Signal(lambda t: np.zeros_like(t), 0.0, "0")


def _ramp_step(t: np.ndarray, t0: float, rise: float) -> np.ndarray:
    """0 before t0, 1 after t0 + rise, linear in between (rise = 0: a clean step)."""
    if rise <= 0:
        return (t >= t0).astype(float)
    return np.clip((t - t0) / rise, 0.0, 1.0)


def parse_pattern(pattern: str | Sequence[int]) -> list[int]:
    """'3-2-1-1' or (3, 2, 1, 1) -> signed step lengths with alternating signs.

    Signed integers are taken as given: (2, -1, -1, 2) keeps its own signs.
    """
    if isinstance(pattern, str):
        try:
            steps = [int(s) for s in pattern.replace(" ", "").split("-") if s]
        except ValueError:
            raise FlightIDError(f"multistep pattern '{pattern}' must look like 3-2-1-1") from None
        return [n if i % 2 == 0 else -n for i, n in enumerate(steps)]
    steps = [int(s) for s in pattern]
    if all(s > 0 for s in steps):
        return [n if i % 2 == 0 else -n for i, n in enumerate(steps)]
    return steps


def multistep(pattern="3-2-1-1", time_unit: float = 0.7, amplitude: float = 2 * DEG,
              start: float = 1.0, rise_time: float = 0.0) -> Signal:
    """A multistep input: each step lasts n time units at +/-amplitude (3-2-1-1 by default)."""
    steps = parse_pattern(pattern)
    if time_unit <= 0 or not steps:
        raise FlightIDError("multistep needs a positive time unit and at least one step")
    edges = [start]
    for n in steps:
        edges.append(edges[-1] + abs(n) * time_unit)
    levels = [np.sign(n) * amplitude for n in steps]

    def f(t):
        u = np.zeros_like(t)
        prev = 0.0
        for t0, lvl in zip(edges[:-1] + [edges[-1]], levels + [0.0]):
            u = u + (lvl - prev) * _ramp_step(t, t0, rise_time)
            prev = lvl
        return u

    name = "-".join(str(abs(n)) for n in steps)
    return Signal(f, edges[-1] + rise_time, f"{name} multistep")


def doublet(width: float = 1.0, amplitude: float = 2 * DEG, start: float = 1.0, rise_time: float = 0.0) -> Signal:
    return multistep((1, 1), width, amplitude, start, rise_time)


def pulse(width: float = 1.0, amplitude: float = 2 * DEG, start: float = 1.0, rise_time: float = 0.0) -> Signal:
    return multistep((1,), width, amplitude, start, rise_time)


def step(amplitude: float = 2 * DEG, start: float = 1.0, rise_time: float = 0.0) -> Signal:
    return Signal(lambda t: amplitude * _ramp_step(t, start, rise_time), np.inf, "step")


def sinusoid(amplitude: float = 2 * DEG, frequency_hz: float = 0.25, start: float = 1.0,
             cycles: float = 3.0, phase: float = 0.0) -> Signal:
    """A sine burst of a whole number of cycles (or any count), zero outside it."""
    if frequency_hz <= 0 or cycles <= 0:
        raise FlightIDError("sinusoid needs a positive frequency and number of cycles")
    end = start + cycles / frequency_hz

    def f(t):
        inside = (t >= start) & (t <= end)
        return np.where(inside, amplitude * np.sin(2 * np.pi * frequency_hz * (t - start) + phase), 0.0)

    return Signal(f, end, f"sine {frequency_hz:g} Hz")


def random_input(amplitude: float = 2 * DEG, bandwidth_hz: float = 1.0, duration: float = 10.0,
                 start: float = 1.0, seed: int = 0) -> Signal:
    """Band-limited Gaussian noise (low-pass filtered white noise), std = amplitude, seeded.
    The noise is drawn and filtered on the signal's first evaluation, so that building a
    manoeuvre (e.g. for its duration) costs nothing."""
    fs = max(50.0, 20 * bandwidth_hz)
    n = int(np.ceil(duration * fs)) + 1
    grid = start + np.arange(n) / fs

    @functools.lru_cache(maxsize=1)
    def shaped() -> np.ndarray:
        from scipy.signal import butter, sosfiltfilt  # deferred: scipy.signal is slow to import

        white = np.random.default_rng(seed).standard_normal(n + 200)
        sos = butter(4, bandwidth_hz / (fs / 2), output="sos")
        x = sosfiltfilt(sos, white)[100:100 + n]
        x *= np.hanning(n) ** 0.25  # start and end at rest without a jump
        return x * (amplitude / max(np.std(x), 1e-12))

    def f(t):
        return np.interp(t, grid, shaped(), left=0.0, right=0.0)

    return Signal(f, start + duration, f"random {bandwidth_hz:g} Hz")


@dataclass
class Manoeuvre:
    """The control inputs of one test point, as deflections about the trim setting."""

    da: Signal = field(default_factory=zero)
    dr: Signal = field(default_factory=zero)
    de: Signal = field(default_factory=zero)
    duration: float = 20.0
    name: str = "manoeuvre"
    noise_pct: float = 0.0  # measurement noise the case prescribes (the paper's case 7: 5 %)

    def evaluate(self, t) -> dict[str, np.ndarray]:
        return {"da": self.da(t), "dr": self.dr(t), "de": self.de(t)}

    def describe(self) -> str:
        parts = [f"{k}: {s.label}" for k, s in (("da", self.da), ("dr", self.dr), ("de", self.de)) if s.label != "0"]
        return f"{self.name} ({'; '.join(parts)}; {self.duration:g} s)"


def combination(da: Signal | None = None, dr: Signal | None = None, de: Signal | None = None,
                rudder_delay: float = 0.0, duration: float | None = None, name: str = "combination") -> Manoeuvre:
    """Aileron and rudder (and elevator) inputs together, the rudder delayed by ``rudder_delay`` s."""
    da = da or zero()
    dr = (dr or zero()).delayed(rudder_delay) if rudder_delay else (dr or zero())
    de = de or zero()
    ends = [s.end for s in (da, dr, de) if np.isfinite(s.end)]
    if duration is None:
        duration = (max(ends) if ends else 0.0) + 8.0
    return Manoeuvre(da, dr, de, duration, name)


def replay(record, name: str = "recorded surfaces") -> Manoeuvre:
    """The surface deflections a record flew, about their first (trim) sample, as a manoeuvre
    (linear between samples): to fly one model's or one flight's inputs in another model."""
    t = record.t

    def recorded(ch):
        x = record[ch] - record[ch][0] if record.has(ch) else np.zeros(len(t))
        return Signal(lambda tt: np.interp(tt, t, x), t[-1], ch)

    return Manoeuvre(recorded("da"), recorded("dr"), recorded("de"), float(t[-1] - t[0]), name)


def _case6_inputs() -> tuple[Signal, Signal]:
    """Near-3-2-1-1 aileron and rudder applied almost together, as a pilot flies them:
    rounded edges, the rudder 0.04 s late with slower edges and a smaller amplitude, a little
    unsteadiness of its own on each. They correlate like the paper's real inputs, strongly but
    not perfectly: the small lag and the common time unit keep them together (a lag of a tenth
    of the 0.7 s time unit, or a different time unit, would decorrelate them far more)."""
    da = multistep("3-2-1-1", 0.70, 2.0 * DEG, start=1.0, rise_time=0.15) + random_input(
        0.15 * DEG, 1.5, 6.0, 1.0, seed=61)
    dr = multistep("3-2-1-1", 0.70, 1.8 * DEG, start=1.04, rise_time=0.2) + random_input(
        0.15 * DEG, 1.5, 6.0, 1.04, seed=62)
    return da, dr


#: Elevator inputs: trailing edge up first (nose up), 1.5 deg, the 3-2-1-1's time unit 0.7 s
#: near 1.6/omega of the ATTAS short period; small enough that the angle of attack stays within
#: the linear range of the derivative tables over the speeds the presets are flown at.
ELEVATOR_AMPLITUDE = -1.5 * DEG
ELEVATOR_TIME_UNIT = 0.7


def _elevator_preset(key: str) -> Manoeuvre | None:
    """The longitudinal presets: 'elv3211' (short period), 'elvdoublet', 'elvpulse' (a 2 s
    pulse and a minute of free response: the phugoid), 'combined' (elevator, aileron and
    rudder 3-2-1-1s one after the other, as one flight-test run) and 'qstall' (the
    quasi-steady stall, :func:`quasi_steady_stall`)."""
    e, tu = ELEVATOR_AMPLITUDE, ELEVATOR_TIME_UNIT
    if key == "elv3211":
        return combination(de=multistep("3-2-1-1", tu, e, 1.0), duration=15.0)
    if key == "elvdoublet":
        return combination(de=doublet(1.2, e, 1.0), duration=12.0)
    if key == "elvpulse":
        return combination(de=pulse(2.0, e, 1.0), duration=60.0)
    if key == "qstall":
        return quasi_steady_stall()
    if key == "combined":
        a = 2.0 * DEG
        return combination(de=multistep("3-2-1-1", tu, e, 1.0), da=multistep("3-2-1-1", 0.7, a, 8.0),
                           dr=multistep("3-2-1-1", 0.7, a, 15.0), duration=28.0)
    return None


#: The quasi-steady stall: the elevator's slow pull (deg, over s), the recovery's push, and
#: the 1 deg 3-2-1-1s at the start and near the top that excite the short period.
QSTALL_PULL_DEG, QSTALL_PULL_S, QSTALL_SECONDS = -8.0, 22.0, 45.0


def quasi_steady_stall(pull_deg: float = QSTALL_PULL_DEG) -> Manoeuvre:
    """A 3-2-1-1, then the elevator pulled slowly (``pull_deg``, default QSTALL_PULL_DEG, over
    QSTALL_PULL_S from 3 s): the speed decays and alpha rises through the stall at constant
    thrust, with a second 3-2-1-1 near the top; the recovery pushes to 30 % beyond the trim
    setting in 3 s, then back to the trim's in 3 s, and the free response to QSTALL_SECONDS.
    A smaller pull decelerates less and ends at a lower angle of attack (the 'qstall' preset
    is the default pull)."""
    if not np.isfinite(pull_deg) or pull_deg >= 0:
        raise FlightIDError(f"quasi_steady_stall: pull_deg must be negative (trailing edge up), got {pull_deg}")
    pull = pull_deg * DEG
    end = 3.0 + QSTALL_PULL_S
    de = (step(pull, 3.0, QSTALL_PULL_S) + step(-1.3 * pull, end + 2.0, 3.0) + step(0.3 * pull, end + 8.0, 3.0)
          + multistep("3-2-1-1", ELEVATOR_TIME_UNIT, 1.0 * DEG, 0.5)
          + multistep("3-2-1-1", ELEVATOR_TIME_UNIT, 1.0 * DEG, end - 7.0))
    return combination(de=Signal(de, end + 11.0, "quasi-steady stall"), duration=QSTALL_SECONDS)


def multisine_manoeuvre(design: MultisineDesign, start: float = 1.0, duration: float | None = None,
                        name: str = "multisine") -> Manoeuvre:
    """The design's inputs flown together from ``start`` s, in a record of ``duration`` s
    (default: the inputs and as long again as ``start`` at rest after them)."""
    def signal(surface):
        return Signal(lambda t: design.evaluate(t - start, surface), start + design.duration,
                      multisine_label(design.band_hz, len(design.harmonics[surface])))

    signals = {s: signal(s) for s in design.surfaces}
    return _manoeuvre(signals, 2 * start + design.duration if duration is None else duration, name)


def _manoeuvre(signals: dict, duration: float, name: str) -> Manoeuvre:
    da, dr, de = (signals.get(s) or zero() for s in SURFACES)
    return Manoeuvre(da, dr, de, float(duration), name)


def deferred_multisine_manoeuvre(surfaces: tuple, band_hz: tuple, duration: float, peaks: dict,
                                 start: float, record_seconds: float, name: str) -> Manoeuvre:
    """:func:`multisine_manoeuvre` of ``design_multisines(surfaces, band_hz, duration, peaks)``,
    the design made on the first evaluation of an input (once per process for the same
    arguments), so that building the manoeuvre (e.g. for its duration) costs nothing."""
    sets = deal_harmonics(band_harmonics(band_hz, duration), len(surfaces))
    key = (tuple(surfaces), tuple(band_hz), float(duration), tuple(sorted(peaks.items())))

    def signal(surface, harmonics):
        return Signal(lambda t: cached_design(*key).evaluate(t - start, surface), start + duration,
                      multisine_label(band_hz, len(harmonics)))

    return _manoeuvre({s: signal(s, k) for s, k in zip(surfaces, sets)}, record_seconds, name)


#: The multisine presets: the surfaces each moves at once, orthogonal multisines over
#: MULTISINE_BAND_HZ for MULTISINE_SECONDS from 1 s (a 20 s record, the flight time of case 5's
#: two 3-2-1-1s and their free response), each at the peak deflection of the 3-2-1-1 presets.
MULTISINE_PRESETS = {"msine_ar": ("da", "dr"), "msine_aer": ("da", "dr", "de")}
MULTISINE_BAND_HZ = (0.1, 1.5)
MULTISINE_SECONDS = 18.0


def _multisine_preset(key: str) -> Manoeuvre | None:
    """'msine_ar' (aileron and rudder) and 'msine_aer' (and elevator): the surfaces' orthogonal
    multisines flown together (designed on the first evaluation, once per process)."""
    if key not in MULTISINE_PRESETS:
        return None
    surfaces = MULTISINE_PRESETS[key]
    peaks = {"da": 2.0 * DEG, "dr": 2.0 * DEG, "de": abs(ELEVATOR_AMPLITUDE)}
    return deferred_multisine_manoeuvre(surfaces, MULTISINE_BAND_HZ, MULTISINE_SECONDS,
                                        {s: peaks[s] for s in surfaces}, 1.0, 20.0, key)


def preset(name: str) -> Manoeuvre:
    """The Delta-method paper's simulated cases ('case1' .. 'case7'), the elevator
    manoeuvres ('elv3211', 'elvdoublet', 'elvpulse', 'combined', 'qstall') and the multisines
    ('msine_ar', 'msine_aer')."""
    key = str(name).lower().replace(" ", "")
    if key.isdigit():
        key = "case" + key
    other = _elevator_preset(key) or _multisine_preset(key)
    if other is not None:
        other.name = key
        return other
    a = 2.0 * DEG
    if key == "case1":  # multistep 3-2-1-1 aileron
        m = combination(da=multistep("3-2-1-1", 0.7, a, 1.0), duration=15.0)
    elif key == "case2":  # arbitrarily varying aileron
        m = combination(da=random_input(a, 0.8, 10.0, 1.0, seed=2), duration=15.0)
    elif key == "case3":  # sinusoidal aileron
        m = combination(da=sinusoid(a, 0.2, 1.0, 2.0), duration=15.0)
    elif key == "case4":  # identical 3-2-1-1 aileron and rudder at once
        s = multistep("3-2-1-1", 0.7, a, 1.0)
        m = combination(da=s, dr=s, duration=15.0)
    elif key == "case5":  # aileron 3-2-1-1, then 1 s after it ends, rudder 3-2-1-1
        s = multistep("3-2-1-1", 0.7, a, 1.0)
        # the rudder's 3-2-1-1 starts 1 s after the aileron's ends (s.end), i.e. s.end after its own start
        m = combination(da=s, dr=s, rudder_delay=s.end, duration=20.0)
    elif key in ("case6", "case7"):
        da, dr = _case6_inputs()
        # 10 s: the 3-2-1-1s and about one Dutch-roll period of free response. A long quiet
        # tail would add nothing but noise to a record whose noise is scaled to its peak.
        m = combination(da=da, dr=dr, duration=10.0)
        if key == "case7":
            m.noise_pct = 5.0
    else:
        raise FlightIDError(f"unknown manoeuvre preset '{name}' (known: case1 .. case7, "
                            f"{', '.join(ELEVATOR_PRESETS + tuple(MULTISINE_PRESETS))})")
    m.name = key
    return m


#: The paper's cases, and the elevator manoeuvres beside them.
PRESETS = tuple(f"case{i}" for i in range(1, 8))
ELEVATOR_PRESETS = ("elv3211", "elvdoublet", "elvpulse", "combined", "qstall")
