"""The objective tests of 14 CFR Part 60 Appendix A, Table A2A (full flight simulator
objective tests) that a flight record of the dynamics can support, with their tolerances as
data (:data:`TESTS`), which tests a record supports (:func:`supported_tests`) and their
evaluation on a simulated record against the measured one (:func:`evaluate`).

A tolerance "A or B" (``+-1.5 deg pitch angle or +-2 deg/s pitch rate``) passes where either
does; "+-10 % or +-2 deg/s" is the wider of the two. Each criterion's ``margin`` is
``1 - error / tolerance``: 1 a perfect match, 0 at the tolerance, negative a failure; an
"or" takes its better alternative, a test its worst criterion.

Time-history tests (short period, roll response, spiral) compare the largest difference of
the model's and the record's channel over the test's window. The Dutch-roll and phugoid
tests compare the period, time to half (or double) amplitude and damping ratio of damped
sinusoids fitted to the free response after the input ends
(:mod:`flightid.proof.free_response`), for the model and the record alike. A test the record
cannot support (no input on its axis, too short, no free oscillation) is reported as not
supported with the reason, never as passed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..excitation import MANOEUVRE_EXCURSION, excited_axes
from ..records import FlightRecord
from ..units import DEG, G0
from .free_response import fit_oscillation

REFERENCE = "14 CFR Part 60, Appendix A, Table A2A"


@dataclass(frozen=True)
class Tolerance:
    """One quantity's tolerance: ``absolute`` (SI) and/or ``relative`` (of the record's value);
    with both, the wider applies. ``unit``/``scale``: how it is shown (value * scale)."""

    quantity: str
    absolute: float | None = None
    relative: float | None = None
    unit: str = ""
    scale: float = 1.0

    def of(self, reference: float) -> float:
        parts = [self.absolute or 0.0, (self.relative or 0.0) * abs(reference)]
        return max(parts)

    def text(self) -> str:
        parts = []
        if self.absolute is not None:
            parts.append(f"±{self.absolute * self.scale:g} {self.unit}".rstrip())
        if self.relative is not None:
            parts.append(f"±{100 * self.relative:g} %")
        return " or ".join(parts)


#: Each test: title, Table A2A entry, the derivatives that mainly set it (for a failure's
#: explanation), and its criteria as groups of alternatives (a test passes where every group
#: has one alternative within its tolerance).
TESTS = {
    "short_period": {
        "title": "Short-period dynamics", "entry": "2.c.10", "derivatives": "Cm_q, Cm_alpha, CL_alpha, Cm_de",
        "groups": [[Tolerance("theta", 1.5 * DEG, unit="deg", scale=1 / DEG),
                    Tolerance("q", 2.0 * DEG, unit="deg/s", scale=1 / DEG)],
                   [Tolerance("nz", 0.10, unit="g")]]},
    "phugoid": {
        "title": "Phugoid dynamics", "entry": "2.c.9", "derivatives": "CD_0, CD_alpha, CL_0 (drag and lift at trim)",
        "groups": [[Tolerance("period", relative=0.10, unit="s")],
                   [Tolerance("time_to_half", relative=0.10, unit="s"), Tolerance("damping_ratio", 0.02)]]},
    "roll_response": {
        "title": "Roll response (rate)", "entry": "2.d.2", "derivatives": "Cl_p, Cl_da",
        "groups": [[Tolerance("p", 2.0 * DEG, 0.10, unit="deg/s", scale=1 / DEG)]]},
    "dutch_roll": {
        "title": "Lateral-directional oscillations (Dutch roll)", "entry": "2.d.7",
        "derivatives": "Cn_beta, Cn_r (period, damping), Cl_beta (bank-sideslip ratio and timing)",
        "groups": [[Tolerance("period", 0.5, 0.10, unit="s")],
                   [Tolerance("time_to_half", relative=0.10, unit="s"), Tolerance("damping_ratio", 0.02)],
                   [Tolerance("bank_sideslip_lag", 1.0, 0.20, unit="s")]]},
    "spiral": {
        "title": "Spiral stability", "entry": "2.d.4", "derivatives": "Cl_beta, Cl_r, Cn_r, Cn_beta",
        "groups": [[Tolerance("phi", 2.0 * DEG, 0.10, unit="deg", scale=1 / DEG)]]},
}
#: Seconds of free flight after the lateral inputs the spiral test reads (Table A2A: 20 s).
SPIRAL_SECONDS = 20.0
#: Seconds after the input ends that the short-period and roll-response windows keep.
SETTLE_SECONDS = {"short_period": 4.0, "roll_response": 2.0}
#: Share of a control's peak excursion from its initial value above which it counts as moving
#: (the input's start and end).
ACTIVE_SHARE = 0.1
#: The channel whose free response gives each oscillatory mode, and the short period's.
MODE_CHANNEL = {"dutch_roll": "beta", "phugoid": "V", "short_period": "q"}


@dataclass
class Criterion:
    """One quantity compared: the record's and the model's value (a time history's peak
    difference is ``error`` with ``record`` its peak excursion), the tolerance, and where."""

    quantity: str
    record: float
    model: float
    error: float
    tolerance: float
    tolerance_text: str
    unit: str = ""
    scale: float = 1.0
    at_s: float | None = None

    @property
    def margin(self) -> float:
        return 1.0 - self.error / self.tolerance if self.tolerance > 0 else -math.inf

    @property
    def passed(self) -> bool:
        return self.error <= self.tolerance


@dataclass
class TestResult:
    """One Part 60 test on one record: supported or not (``reason``), its window (s), the
    criteria groups, pass/fail, margin and, where it fails, which channel where and why."""

    test: str
    supported: bool
    reason: str = ""
    window: tuple = (math.nan, math.nan)
    groups: list = field(default_factory=list)

    @property
    def title(self) -> str:
        return TESTS[self.test]["title"]

    @property
    def reference(self) -> str:
        return f"{REFERENCE}, {TESTS[self.test]['entry']}"

    @property
    def passed(self) -> bool | None:
        if not self.supported:
            return None
        return all(any(c.passed for c in g) for g in self.groups)

    @property
    def margin(self) -> float:
        if not self.supported or not self.groups:
            return math.nan
        return min(max(c.margin for c in g) for g in self.groups)

    def explanation(self) -> str:
        """Where a failed test fails: each group none of whose alternatives holds."""
        if not self.supported:
            return f"not supported: {self.reason}"
        bad = [g for g in self.groups if not any(c.passed for c in g)]
        if not bad:
            return ""
        parts = []
        for g in bad:
            c = min(g, key=lambda c: c.error / c.tolerance if c.tolerance > 0 else math.inf)
            where = f" at t = {c.at_s:.1f} s" if c.at_s is not None else ""
            parts.append(f"{c.quantity} off by {c.error * c.scale:.3g} {c.unit}{where} "
                         f"(tolerance {c.tolerance * c.scale:.3g} {c.unit}; record {c.record * c.scale:.3g}, "
                         f"model {c.model * c.scale:.3g})".replace("  ", " "))
        return "; ".join(parts) + f"; the derivatives that set it: {TESTS[self.test]['derivatives']}"


def input_span(record: FlightRecord, controls: tuple) -> tuple[float, float] | None:
    """(first, last) time any of ``controls`` moves by more than ACTIVE_SHARE of its peak
    excursion from its initial value, among those that move more than MANOEUVRE_EXCURSION; None
    where none does."""
    spans = []
    for c in controls:
        if not record.has(c):
            continue
        d = np.abs(record[c] - record[c][0])
        if np.max(d) <= MANOEUVRE_EXCURSION:
            continue
        on = np.nonzero(d > ACTIVE_SHARE * np.max(d))[0]
        spans.append((record.t[on[0]], record.t[on[-1]]))
    if not spans:
        return None
    return min(s[0] for s in spans), max(s[1] for s in spans)


def supported_tests(record: FlightRecord) -> dict:
    """{test: (start, end) of its window in s, or the reason it is not supported} from the
    record alone: the axes its controls excite (:func:`flightid.excitation.excited_axes`), the
    input's span, the free flight after it (the free oscillations are judged again on the
    record's fit in :func:`evaluate`)."""
    out = {}
    t_end = float(record.t[-1])
    axes = excited_axes(record)  # a pilot's corrections on the other axis are no test input
    lon = input_span(record, ("de",)) if "longitudinal" in axes else None
    lat = input_span(record, ("da", "dr")) if "lateral" in axes else None
    ail = input_span(record, ("da",)) if lat is not None else None
    need = {"short_period": ("q", "theta", "az"), "phugoid": ("V",), "roll_response": ("p",),
            "dutch_roll": ("beta", "phi"), "spiral": ("phi",)}
    span = {"short_period": lon, "phugoid": lon, "roll_response": ail, "dutch_roll": lat, "spiral": lat}
    axis = {"short_period": "elevator", "phugoid": "elevator", "roll_response": "aileron",
            "dutch_roll": "aileron or rudder", "spiral": "aileron or rudder"}
    for test in TESTS:
        missing = [c for c in need[test] if not record.has(c)]
        if missing:
            out[test] = f"the record has no {', '.join(missing)}"
        elif span[test] is None:
            out[test] = f"no {axis[test]} input"
        elif test in SETTLE_SECONDS:
            out[test] = (span[test][0], min(t_end, span[test][1] + SETTLE_SECONDS[test]))
        elif test == "spiral":
            free = t_end - span[test][1]
            out[test] = (span[test][1], span[test][1] + SPIRAL_SECONDS) if free >= SPIRAL_SECONDS else \
                f"{free:.1f} s of free flight after the lateral inputs (< {SPIRAL_SECONDS:g} s)"
        else:
            out[test] = (span[test][1], t_end) if t_end - span[test][1] > 1.0 else \
                "the input runs to the record's end: no free response"
    return out


def evaluate(record: FlightRecord, model: FlightRecord) -> list[TestResult]:
    """Every test of :data:`TESTS` on ``model`` (the simulated record, same time axis) against
    ``record``."""
    results = []
    for test, window in supported_tests(record).items():
        if isinstance(window, str):
            results.append(TestResult(test, False, window))
            continue
        sl = (record.t >= window[0] - 1e-9) & (record.t <= window[1] + 1e-9)
        if test in ("dutch_roll", "phugoid"):
            results.append(_free_response_test(test, record, model, sl, window))
        else:
            results.append(_time_history_test(test, record, model, sl, window))
    return results


def _channel(rec: FlightRecord, name: str) -> np.ndarray:
    return -rec["az"] / G0 if name == "nz" else rec[name]


def _time_history_test(test: str, record: FlightRecord, model: FlightRecord, sl: np.ndarray, window) -> TestResult:
    groups = []
    t = record.t[sl]
    for g in TESTS[test]["groups"]:
        crits = []
        for tol in g:
            z, y = _channel(record, tol.quantity)[sl], _channel(model, tol.quantity)[sl]
            diff = np.abs(y - z)
            k = int(np.argmax(diff))
            excursion = float(np.max(np.abs(z - z[0])))
            crits.append(Criterion(tol.quantity, excursion, float(np.max(np.abs(y - y[0]))), float(diff[k]),
                                   tol.of(excursion), tol.text(), tol.unit, tol.scale, float(t[k])))
        groups.append(crits)
    return TestResult(test, True, "", tuple(window), groups)


def mode_of(rec: FlightRecord, test: str, sl: np.ndarray):
    """The damped sinusoid of the mode's channel (:data:`MODE_CHANNEL`) over the window."""
    return fit_oscillation(rec.t[sl], rec[MODE_CHANNEL[test]][sl])


def _free_response_test(test: str, record: FlightRecord, model: FlightRecord, sl: np.ndarray, window) -> TestResult:
    z, y = mode_of(record, test, sl), mode_of(model, test, sl)
    if z is None or not z.supported:
        why = "too few samples" if z is None else z.reason
        return TestResult(test, False, f"no free oscillation in the record's {MODE_CHANNEL[test]} after the "
                                       f"input ({why})", tuple(window))
    values = {"period": (z.period, y.period if y else math.inf),
              "time_to_half": (z.time_to_half, y.time_to_half if y else math.inf),
              "damping_ratio": (z.damping_ratio, y.damping_ratio if y else math.inf)}
    if test == "dutch_roll":
        values["bank_sideslip_lag"] = (_bank_sideslip_lag(record, sl, z),
                                       _bank_sideslip_lag(model, sl, y) if y else math.inf)
    groups = []
    for g in TESTS[test]["groups"]:
        crits = []
        for tol in g:
            zr, ym = values[tol.quantity]
            err = _difference(tol.quantity, zr, ym)
            crits.append(Criterion(tol.quantity, zr, ym, err, tol.of(zr), tol.text(), tol.unit, tol.scale))
        groups.append(crits)
    return TestResult(test, True, "", tuple(window), groups)


def _difference(quantity: str, record: float, model: float) -> float:
    """|model - record|; times to half amplitude of opposite signs (one decays, one grows)
    differ infinitely."""
    if not (math.isfinite(record) and math.isfinite(model)):
        return 0.0 if record == model else math.inf
    if quantity == "time_to_half" and record * model < 0:
        return math.inf
    return abs(model - record)


def _bank_sideslip_lag(rec: FlightRecord, sl: np.ndarray, beta_mode) -> float:
    """Time from a sideslip peak to the nearest bank peak of the Dutch roll (s, within half a
    period either side: positive, the bank peaks later)."""
    phi = fit_oscillation(rec.t[sl], rec["phi"][sl], beta_mode.omega_d, beta_mode.sigma)
    if phi is None:
        return math.nan
    period = beta_mode.period
    return (phi.peak_time() - beta_mode.peak_time() + 0.5 * period) % period - 0.5 * period
