"""Units of the angle and rate channels, checked by kinematic consistency whatever their magnitude.

A record's attitudes, flow angles, rates and angular accelerations are tied together by
kinematics that hold in radians and not otherwise: each *relation* says that a measured channel
``y`` changes as the integral of a rate computed from other channels (the Euler kinematics of
phi, theta and psi from p, q, r; p, q, r from pdot, qdot, rdot; alpha and beta from the
accelerations, the rates and the attitudes). Under a unit *hypothesis* (the channels as
recorded, in radians; one angle or rate channel in degrees, deg/s, deg/s^2; one 57 times too
small, degrees converted twice; one of the wrong sign; every angle and rate in degrees) a relation leaves the residual
``y - integral(rate)``, in ``y``'s recorded units, averaged over :data:`SMOOTH_SECONDS` (white
sensor noise) and less a straight line per stretch of :data:`SEGMENT_SECONDS` (sensor biases,
the drift of integrated noise). One relation cannot tell "q in deg/s" from "theta 57 times too
small"; the record's relations together can: the hypothesis chosen is the one whose residuals,
over every relation it touches, are smallest (the sum of their logarithms against radians).
A hypothesis touches a relation through its measured channel or a channel its rate
integrates, not through an attitude inside a small trigonometric term (the relation of that
attitude judges it).

The record is refused when the chosen hypothesis is not radians and decides at least one
relation against the noise level, the residual RMS that hypothesis leaves: it explains the
measured channel well above that level (:data:`MIN_EXPLAINED` of its variance) and radians
leave a residual at least :data:`MIN_MARGIN` times that level. The one-line error names the
channel and its likely unit (or its wrong sign).

A relation the record does not excite above its noise (a channel that does not move, the
constant pitch attitude of a lateral 3-DOF record) decides nothing. Controls (da, dr, de) have
no kinematics: only their magnitude is checked (:mod:`.checks`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np
import pandas as pd

from ..errors import FlightIDError
from ..units import DEG, G0

#: The angle and rate channels a unit hypothesis may put in degrees, with their radian unit.
ANGULAR = {"alpha": "rad", "beta": "rad", "phi": "rad", "theta": "rad", "psi": "rad",
           "p": "rad/s", "q": "rad/s", "r": "rad/s", "pdot": "rad/s^2", "qdot": "rad/s^2", "rdot": "rad/s^2"}
DEGREE_UNIT = {"rad": "deg", "rad/s": "deg/s", "rad/s^2": "deg/s^2"}
#: Length of the stretches whose own straight line is removed from each residual: long enough to
#: hold several short-period and Dutch-roll cycles, short enough that integrated sensor noise and
#: slowly changing biases do not build up.
SEGMENT_SECONDS = 20.0
#: A step of a heading between two samples beyond this (rad) is a wrap, not motion.
WRAP_STEP = np.pi / 4
#: Span of the moving average applied to every residual: white sensor noise is averaged down,
#: the motion of the short period and the Dutch roll is kept.
SMOOTH_SECONDS = 0.4
#: Share of the measured channel's variance (after the straight lines) the best hypothesis must
#: explain before it is believed: its residual, the noise level, is then at most
#: sqrt(1 - MIN_EXPLAINED) of the channel's motion.
MIN_EXPLAINED = 0.8
#: How many times larger than the noise level (the best hypothesis's residual RMS) the radian
#: hypothesis's residual must be for a record to be refused.
MIN_MARGIN = 3.0


def moving_mean(y: np.ndarray, width: int) -> np.ndarray:
    """The mean of ``width`` samples about each sample, the ends padded with the end values
    (scipy.ndimage.uniform_filter1d's "nearest", by cumulative sums: reading a record need not
    load scipy.ndimage)."""
    lo = width // 2
    padded = np.pad(np.asarray(y, dtype=float), (lo, width - 1 - lo), mode="edge")
    sums = np.concatenate(([0.0], np.cumsum(padded)))
    return (sums[width:] - sums[:-width]) / width


@dataclass(frozen=True)
class Relation:
    """``measured`` changes as the integral of ``rate(columns)``; ``uses``: the channels the
    rate reads (those that must be present; the attitudes default to 0 where absent)."""

    measured: str
    uses: tuple[str, ...]
    rate: Callable[[Callable[[str], np.ndarray]], np.ndarray]
    says: str
    wraps: bool = False


def _phi_rate(c):
    return c("p") + np.tan(c("theta")) * (c("q") * np.sin(c("phi")) + c("r") * np.cos(c("phi")))


def _theta_rate(c):
    return c("q") * np.cos(c("phi")) - c("r") * np.sin(c("phi"))


def _psi_rate(c):
    return (c("q") * np.sin(c("phi")) + c("r") * np.cos(c("phi"))) / np.cos(c("theta"))


def _beta_rate(c):
    alpha, theta, phi = c("alpha"), c("theta"), c("phi")
    return (c("ay") + G0 * np.cos(theta) * np.sin(phi)) / c("V") + c("p") * np.sin(alpha) - c("r") * np.cos(alpha)


def _alpha_rate(c):
    alpha, beta, theta, phi = c("alpha"), c("beta"), c("theta"), c("phi")
    gravity = G0 * (np.cos(alpha) * np.cos(theta) * np.cos(phi) + np.sin(alpha) * np.sin(theta))
    specific = c("az") * np.cos(alpha) - c("ax") * np.sin(alpha)
    return (c("q") + (specific + gravity) / (c("V") * np.cos(beta))
            - np.tan(beta) * (c("p") * np.cos(alpha) + c("r") * np.sin(alpha)))


RELATIONS = (
    Relation("phi", ("p",), _phi_rate, "the Euler kinematics of phi (p, q, r, theta)"),
    Relation("theta", ("q",), _theta_rate, "the Euler kinematics of theta (q, r, phi)"),
    Relation("psi", ("r",), _psi_rate, "the Euler kinematics of psi (q, r, phi, theta)", wraps=True),
    Relation("p", ("pdot",), lambda c: c("pdot"), "pdot against the change of p"),
    Relation("q", ("qdot",), lambda c: c("qdot"), "qdot against the change of q"),
    Relation("r", ("rdot",), lambda c: c("rdot"), "rdot against the change of r"),
    Relation("beta", ("ay", "V", "p", "r", "phi"), _beta_rate, "the side-force kinematics of beta (ay, phi, p, r)"),
    Relation("alpha", ("ax", "az", "V", "q"), _alpha_rate,
             "the normal-force kinematics of alpha (ax, az, q, theta, phi)"),
)


#: A unit hypothesis: the channels it rescales and the factor that turns their recorded values
#: into radians (DEG: recorded in degrees; 1/DEG: 57 times too small, degrees converted twice;
#: -1: the wrong sign for the contract's axes).
Hypothesis = tuple
RADIANS: Hypothesis = ((), 1.0)


@dataclass
class Diagnosis:
    """The record's unit diagnosis: the hypothesis chosen, and for each relation the record
    excites ({measured channel: ...}) the variance of its measured channel (``motion``) and
    the residual RMS each hypothesis leaves (``rms[relation][hypothesis]``)."""

    best: Hypothesis
    motion: dict
    rms: dict
    relations: dict

    def explained(self, measured: str, hyp: Hypothesis) -> float:
        return 1.0 - self.rms[measured][hyp] ** 2 / self.motion[measured]

    def margin(self, measured: str, hyp: Hypothesis) -> float:
        """The radian residual over ``hyp``'s in one relation (> 1: ``hyp`` fits better)."""
        r = self.rms[measured]
        return float(r[RADIANS] / r[hyp]) if r[hyp] > 0 else np.inf

    def decided(self, hyp: Hypothesis) -> list[str]:
        """The relations ``hyp`` decides against radians (see the module docstring)."""
        return [m for m in self.rms if hyp in self.rms[m] and hyp != RADIANS
                and self.explained(m, hyp) >= MIN_EXPLAINED and self.margin(m, hyp) >= MIN_MARGIN]

    @property
    def refuses(self) -> bool:
        return bool(self.decided(self.best))

    def largest_alternative_margin(self) -> float:
        """The largest margin any other hypothesis reaches in a relation it explains to
        MIN_EXPLAINED (on a record whose units are right, how near a false alarm came)."""
        m = [self.margin(r, h) for r, hs in self.rms.items() for h in hs
             if h != RADIANS and self.explained(r, h) >= MIN_EXPLAINED]
        return max(m, default=0.0)


class _Lines:
    """A moving average over SMOOTH_SECONDS, then the removal of a straight line per stretch of
    SEGMENT_SECONDS (closed form, vectorised)."""

    def __init__(self, t: np.ndarray):
        dt = (t[-1] - t[0]) / max(len(t) - 1, 1)
        self.width = max(int(round(SMOOTH_SECONDS / dt)), 1) if dt > 0 else 1
        per = max(int(round(SEGMENT_SECONDS / dt)), 2) if dt > 0 else len(t)
        starts = np.arange(0, len(t), per)
        if len(starts) > 1 and len(t) - starts[-1] < per // 2:
            starts = starts[:-1]  # a short last stretch joins the one before
        self.starts = starts
        self.counts = np.diff(np.append(starts, len(t)))
        self.label = np.repeat(np.arange(len(starts)), self.counts)
        self.x = t - self._mean(t)[self.label]
        self.xx = np.add.reduceat(self.x * self.x, starts)

    def _mean(self, y):
        return np.add.reduceat(y, self.starts) / self.counts

    def residual(self, y: np.ndarray) -> np.ndarray:
        y = moving_mean(y, self.width)
        mean = self._mean(y)[self.label]
        slope = np.divide(np.add.reduceat(self.x * y, self.starts), self.xx,
                          out=np.zeros(len(self.starts)), where=self.xx > 0)
        return y - mean - slope[self.label] * self.x


def _integral(rate: np.ndarray, t: np.ndarray) -> np.ndarray:
    return np.concatenate([[0.0], np.cumsum(0.5 * (rate[1:] + rate[:-1]) * np.diff(t))])


def _integral(rate: np.ndarray, t: np.ndarray) -> np.ndarray:
    return np.concatenate([[0.0], np.cumsum(0.5 * (rate[1:] + rate[:-1]) * np.diff(t))])


def _without_wraps(x: np.ndarray) -> np.ndarray:
    """A heading with its wraps taken out, whatever their period (360 deg, or 180 deg as some
    records fold it): a step between samples beyond WRAP_STEP and far beyond the channel's
    usual step is a wrap, not motion."""
    d = np.diff(x)
    usual = float(np.median(np.abs(d))) if len(d) else 0.0
    d = np.where(np.abs(d) > max(WRAP_STEP, 50.0 * usual), 0.0, d)
    return np.concatenate([x[:1], x[0] + np.cumsum(d)])


def _hypotheses(present: set) -> list[Hypothesis]:
    """Radians; each angle or rate channel in degrees, then 57 times too small, then of the wrong
    sign; every angle and
    rate in degrees (degrees first: the likelier where two explain a record alike)."""
    have = [c for c in ANGULAR if c in present]
    singles = [((c,), f) for f in (DEG, 1.0 / DEG, -1.0) for c in have]
    return [RADIANS] + singles + ([(tuple(have), DEG)] if len(have) > 1 else [])


def _touches(hyp: Hypothesis, relation: Relation) -> bool:
    """Whether ``hyp`` changes ``relation``'s residual other than by rescaling it: through its
    measured channel or a channel its rate integrates; every channel at once only where the
    rate also reads a channel of another kind (an acceleration)."""
    channels, _ = hyp
    if len(channels) > 1:
        return any(c not in ANGULAR for c in relation.uses)
    return bool(channels) and channels[0] in (relation.measured, *relation.uses)


def _residual_rms(relation: Relation, data: dict, hyp: Hypothesis, lines: _Lines, t: np.ndarray) -> float:
    """RMS of the relation's residual under ``hyp``, in the measured channel's recorded units."""
    channels, scale = hyp

    def column(c):
        if c not in data:
            return np.zeros(len(t))
        return data[c] * scale if c in channels else data[c]

    own = scale if relation.measured in channels else 1.0  # recorded value -> radians
    with np.errstate(all="ignore"):
        predicted = _integral(relation.rate(column), t)
        measured = column(relation.measured)
        if relation.wraps:
            measured = _without_wraps(measured)
        res = lines.residual((measured - predicted) / own)
    return float(np.sqrt(np.mean(res * res))) if np.all(np.isfinite(res)) else np.inf  # no BLAS call: cheap


def _motion(relation: Relation, data: dict, lines: _Lines) -> float | None:
    """Mean square of the relation's measured channel after the straight lines; None where the
    record lacks the relation's channels or the channel does not move but for rounding."""
    if relation.measured not in data or any(c not in data for c in relation.uses):
        return None
    recorded = data[relation.measured]
    y = lines.residual(recorded)
    ms = float(np.mean(y * y))
    return ms if np.sqrt(ms) > 1e-9 * max(1.0, float(np.max(np.abs(recorded)))) else None


def diagnose(data: pd.DataFrame) -> Diagnosis:
    """The unit diagnosis of a channel table (see the module docstring)."""
    data = {c: data[c].to_numpy(dtype=float) for c in data.columns}
    t = data["t"]
    lines = _Lines(t)
    motion, rms, relations = {}, {}, {}
    hyps = _hypotheses(set(data))
    for rel in RELATIONS:
        ms = _motion(rel, data, lines)
        if ms is None:
            continue
        motion[rel.measured], relations[rel.measured] = ms, rel
        rms[rel.measured] = {h: _residual_rms(rel, data, h, lines, t) for h in hyps if h == RADIANS or _touches(h, rel)}

    def score(h):
        return sum(np.log(r[h] / r[RADIANS]) for r in rms.values() if h in r and r[RADIANS] > 0 and h != RADIANS)

    best = min(hyps, key=lambda h: (score(h), hyps.index(h)))
    return Diagnosis(best if score(best) < 0 else RADIANS, motion, rms, relations)


def check_units_by_kinematics(data: pd.DataFrame, name: str = "record") -> None:
    """Raise a one-line FlightIDError naming the channel (or channels) the record's kinematics
    find in degrees, 57 times too small or of the wrong sign, where radians are expected (see the module
    docstring); silent otherwise."""
    d = diagnose(data)
    decided = d.decided(d.best)
    if decided:
        m = max(decided, key=lambda r: d.margin(r, d.best))
        raise FlightIDError(f"{name}: {_phrase(d.best)}: {d.relations[m].says} fits only so "
                            f"(residual {d.margin(m, d.best):.0f} times smaller than in radians)")


def _phrase(hyp: Hypothesis) -> str:
    """"channel 'q' is in deg/s, not rad/s" / "channels 'alpha', 'q' are in degrees (deg, deg/s)"
    / "channel 'q' is 57 times too small for rad/s (degrees converted twice?)" / "channel 'p'
    has the wrong sign ..."."""
    channels, scale = hyp
    if len(channels) > 1:
        units = ", ".join(dict.fromkeys(DEGREE_UNIT[ANGULAR[c]] for c in channels))
        return f"channels {', '.join(repr(c) for c in channels)} are in degrees ({units}), not radians"
    c = channels[0]
    if scale == DEG:
        return f"channel '{c}' is in {DEGREE_UNIT[ANGULAR[c]]}, not {ANGULAR[c]}"
    if scale == -1.0:
        return f"channel '{c}' has the wrong sign for the contract's axes (CONVENTIONS.md)"
    return (f"channel '{c}' is 57 times too small for {ANGULAR[c]} (radians converted from degrees "
            f"once more?)")
