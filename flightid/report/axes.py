"""The two axes a report knows, from the contract's tables in :mod:`flightid.records`: per axis
its coefficients, each with the regressors of its model, and every name that follows from them
(parameters, offsets, derivatives), the channels its sections need and the records that have them.

A report shows the axes its estimates carry parameters of; a record without an axis's channels
(a longitudinal-only record has no beta, p, r, ay, da, dr) leaves that axis's figures out with a
note.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from ..coefficients import COEFFICIENT_CHANNELS, coefficient_table, regressor_table
from ..errors import FlightIDError
from ..records import (LATERAL_COEFFICIENTS, LATERAL_REGRESSORS, LONGITUDINAL_MODELS, LONGITUDINAL_OPTIONAL,
                       STAGE_CHANNELS, FlightRecord)

#: Regressors that are functions of alpha alone: a plot against alpha follows them, and holds
#: the others (q cbar/(2V), de) at their means.
ALPHA_TERMS = ("alpha", "alpha2")


@dataclass(frozen=True)
class Axis:
    """One axis: ``models`` coefficient -> its regressors (CONVENTIONS.md); ``optional``
    coefficient -> regressors a model may add (Cm_alphadot); ``channels``: what the regressors
    need; ``controls``, ``responses``: the channels its inputs figure draws; ``pair``: the two
    regressors whose correlation the diagnosis states, and how it names them."""

    name: str
    models: dict
    channels: tuple
    controls: tuple
    responses: tuple
    pair: tuple
    optional: dict = field(default_factory=dict)

    @property
    def title(self) -> str:
        return self.name.capitalize()

    @property
    def coefficients(self) -> tuple[str, ...]:
        return tuple(self.models)

    def names(self, coefficient: str) -> tuple[str, ...]:
        """The coefficient's parameters: offset, model derivatives, optional ones."""
        terms = ("0",) + tuple(self.models[coefficient]) + tuple(self.optional.get(coefficient, ()))
        return tuple(f"{coefficient}_{x}" for x in terms)

    @property
    def known(self) -> tuple[str, ...]:
        """Every parameter name of the axis, the optional ones included, in table order."""
        return tuple(n for c in self.models for n in self.names(c))

    @property
    def parameters(self) -> tuple[str, ...]:
        """The contract's parameters of the axis (without the optional ones)."""
        return tuple(f"{c}_{x}" for c, xs in self.models.items() for x in ("0",) + tuple(xs))

    @property
    def offsets(self) -> tuple[str, ...]:
        return tuple(f"{c}_0" for c in self.models)

    @property
    def derivatives(self) -> tuple[str, ...]:
        return tuple(n for n in self.known if n not in self.offsets)

    def carried_by(self, parameters) -> bool:
        return any(n in parameters for n in self.known)

    def missing_channels(self, record: FlightRecord) -> list[str]:
        """Channels the record lacks for this axis's regressors and coefficients."""
        coefs = all(record.has(c) for c in self.coefficients)
        need = list(self.channels) + ([] if coefs else list(COEFFICIENT_CHANNELS[self.name]) + ["qbar"])
        return [c for c in dict.fromkeys(need) if not record.has(c)]


LATERAL = Axis("lateral", {c: LATERAL_REGRESSORS for c in LATERAL_COEFFICIENTS}, STAGE_CHANNELS["regressors"], ("da", "dr"),
               ("beta", "p", "r"), ("da", "dr", "aileron and rudder"))
LONGITUDINAL = Axis("longitudinal", LONGITUDINAL_MODELS, STAGE_CHANNELS["longitudinal regressors"], ("de",),
                    ("alpha", "q"), ("alpha", "q", "α and q c̄/(2V)"), LONGITUDINAL_OPTIONAL)
REPORT_AXES = (LATERAL, LONGITUDINAL)

OFFSETS = tuple(n for a in REPORT_AXES for n in a.offsets)
DERIVATIVES = tuple(n for a in REPORT_AXES for n in a.derivatives)


def parameter_groups(names, axes=REPORT_AXES) -> dict[str, list[str]]:
    """The figures' grid: per coefficient of ``axes`` that any of ``names`` belongs to, a row of
    its parameters in table order (offset first; an optional one only where among ``names``),
    so that a column is the same regressor in every row of an axis."""
    have = set(names)
    groups = {c: [n for n in a.names(c) if n in a.parameters or n in have] for a in axes for c in a.coefficients}
    return {c: ns for c, ns in groups.items() if have & set(ns)}


def report_axis_of(name: str) -> Axis | None:
    return next((a for a in REPORT_AXES if name in a.known), None)


def carried_axes(parameter_sets) -> list[Axis]:
    """The axes any of the parameter sets (dicts or name lists) has a parameter of."""
    sets = list(parameter_sets)
    return [a for a in REPORT_AXES if any(a.carried_by(p) for p in sets)]


def report_axes(estimates) -> list[Axis]:
    """The axes a report shows: those its estimates carry parameters of (lateral if none does)."""
    return carried_axes(e.parameters for e in estimates) or [LATERAL]


def record_axes(record: FlightRecord, axes=REPORT_AXES) -> tuple[list[Axis], dict[str, list[str]]]:
    """Of ``axes``, those the record has the channels of, and per other axis what it lacks."""
    have, lacking = [], {}
    for a in axes:
        miss = a.missing_channels(record) or (_chord_missing(record) if a is LONGITUDINAL else [])
        if miss:
            lacking[a.name] = miss
        else:
            have.append(a)
    return have, lacking


def _chord_missing(record: FlightRecord) -> list[str]:
    try:
        return [] if math.isfinite(record.aircraft.cbar) else ["the mean chord cbar (sidecar)"]
    except FlightIDError:
        return ["the sidecar's aircraft constants"]


def optional_regressors(estimates) -> dict[str, tuple[str, ...]]:
    """Per axis, the optional regressors (alphadot) some estimate carries a parameter of."""
    carried = {n for e in estimates for n in e.parameters}
    return {a.name: tuple(dict.fromkeys(x for c, xs in a.optional.items() for x in xs if f"{c}_{x}" in carried))
            for a in REPORT_AXES}


def axis_tables(record: FlightRecord, axis: Axis, extra: dict | None = None):
    """Regressors and measured coefficients of ``axis`` on the record, with the optional
    regressors ``extra[axis.name]`` (alphadot cbar/(2V) where an estimate carries Cm_alphadot)."""
    X = regressor_table(record, (extra or {}).get(axis.name, ()), axis=axis.name)
    return X, coefficient_table(record, axis.name)
