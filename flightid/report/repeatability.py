"""Flight-to-flight repeatability: one method's estimates on different flights of the same
aircraft judged against the stds the method reported.

A flight is the unit (:func:`plan_pairs`): a flight's estimate from all its manoeuvres together is
compared with another flight's where both hold the same kinds of manoeuvre, and a manoeuvre's
estimate alone with the same kind of manoeuvre of another flight (a flight: the records'
``flights`` in the estimate's diagnostics, their source file or a named group; a kind: the
controls the record moves); the pairs judged, and why the others were not, are listed.

For every pair judged (a, b) and every parameter both give: the difference d = a - b, its
std under the reported stds s = sqrt(std_a² + std_b²) (the flights' errors are independent)
and z = d / s. Per method the summary of the derivatives compared: RMS(z) (about 1 where the
stds are honest; above 1 they are too small by about that factor), the fraction with
|z| <= 2, the largest |z| and where, and a chi-square test. The test statistic is, per
parameter, Cochran's Q = sum_i (x_i - x_w)² / std_i² about the inverse-variance weighted mean
x_w of the K flights that give it, chi-square with K - 1 degrees of freedom (with two flights
Q = z²), summed over the parameters. The estimates carry stds, not covariances, so the test
treats a flight's derivatives as uncorrelated; where they are correlated (CL_alpha and CL_q in a
short period) the sum has the same mean but a wider spread, and the test rejects honest stds
more often than its level: RMS(z) is the figure to read, the test a guide. With more than two
flights also the scatter of the per-flight values (sample std) against their mean reported std,
per parameter.

What the differences are (:func:`difference_split`, per method and pair of flights, the derivatives
judged): the stds cover a share min(1, 1 / RMS(z)²) of sum z², the rest they do not describe.
Sum z² splits into a common relative difference, the inverse-variance weighted mean c of the
relative differences d / v (v the two flights' mean value; weights v² / s²: d = c v fitted by
weighted least squares), and the spread about it. One c on every derivative is what one factor
on all of them gives (a different flight condition, mass, inertia or dynamic pressure on one
flight, or a model-structure error that changes with the condition); the spread is derivative
by derivative (stds too small, or manoeuvres that excite what the model misses differently).
The verdict (:func:`verdict`) names the common factor instead of the stds where, on every pair of
the method's flights, it is beyond twice its std, takes most (over half) of sum z² and RMS(z)
about it is within 0.8-1.5 (:func:`common_factor`); otherwise it is the chi-square test's.
The plain mean of z is not used: the derivatives' signs differ, so one factor on all of them
moves their z both ways. Two flights without truth see only what differs between them: an
error both share (the same model-structure error at the same condition, a sensor's systematic
error on both) cancels in a - b, and no part of a difference is a bias in the sense of an error
against the truth; a simulation's truth (``flightid campaign``) or an independent method shows that.

Listed in the table but kept out of the summary, with the reason: parameters a flight marks
not identifiable (``identifiable: false``; the identifiable combination named where the
estimate holds one), fixed or not estimated, without a finite value or positive std, and the
offsets C_0, which hold each flight's trim and sensor biases and are not expected to repeat.

:func:`repeatability` is the computation (``flightid.repeatability``); :func:`summary`,
:func:`difference_split` and :func:`scatter` summarise its table; :func:`repeatability_section` is the report's section;
``flightid repeatability EST.json ... -o DIR`` (:func:`repeatability_cli`) writes the same as
repeatability.md, repeatability.csv, repeatability_summary.csv and repeatability_split.csv.
"""

from __future__ import annotations

import math
import os
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from ..errors import FlightIDError
from ..records import Estimate, atomic_write, check_estimate, check_writable, method_key, read_estimate
from ..statistics import HONEST_BAND
from .disagreement import usable_std, usable_value
from .formatting import fmt_std, fmt_value
from .markdown import Document, Section, Table, to_markdown

#: Two-sided level of the chi-square test behind the verdict "too small" / "too large".
SIGNIFICANCE = 0.01
#: |z| counted as within the stds.
WITHIN = 2.0
#: The files of ``flightid repeatability``.
REPEATABILITY_FILES = ("repeatability.md", "repeatability.csv", "repeatability_summary.csv",
                       "repeatability_split.csv")
OFFSET_REASON = "an offset (C_0): holds each flight's trim and sensor biases, not expected to repeat"
COLUMNS = ["method", "parameter", "flight_a", "value_a", "std_a", "flight_b", "value_b", "std_b",
           "difference", "combined_std", "z", "used", "reason"]


@dataclass
class Unit:
    """One estimate as repeatability sees it: ``name`` (the table's), its flight, and the kind
    of manoeuvre of each of its records (None where the estimate does not say)."""

    name: str
    est: Estimate
    flight: str
    kinds: tuple | None

    @property
    def records(self) -> list:
        return list(self.est.record) if isinstance(self.est.record, list) else [self.est.record]


def _unit(name, est: Estimate, src: str) -> Unit:
    """The flight of ``est`` (its diagnostics' ``flights``, else ``name`` or its records) and kinds."""
    diag = est.diagnostics or {}
    records = list(est.record) if isinstance(est.record, list) else [est.record]
    flights = {(diag.get("flights") or {}).get(r) for r in records} - {None}
    if len(flights) > 1:
        raise FlightIDError(f"{src}: an estimate of records of several flights ({', '.join(sorted(flights))}); "
                            "repeatability compares flight with flight: estimate each flight's records together")
    flight = flights.pop() if flights else str(name or "+".join(map(str, records)) or "")
    if not flight:
        raise FlightIDError(f"{src}: names no record or flight")
    kinds = diag.get("manoeuvres") or {}
    kinds = tuple(str(kinds[r]) for r in records) if all(r in kinds for r in records) else None
    return Unit(str(name) if name else flight, est, flight, kinds)


def _units(estimates) -> list[Unit]:
    """The units of a dict {name: Estimate} or a list of Estimates / EST.json paths, all of one
    method; a flight's estimates after the first whole-flight one named FLIGHT/RECORD."""
    items = list(estimates.items()) if isinstance(estimates, dict) else [(None, e) for e in estimates]
    units, seen = [], set()
    for name, e in items:
        src = str(e) if isinstance(e, (str, os.PathLike)) else f"estimate of {name or 'a flight'}"
        est = read_estimate(e) if isinstance(e, (str, os.PathLike)) else check_estimate(e, src)
        u = _unit(name, est, src)
        if name is None and len(u.records) == 1 and any(v.flight == u.flight for v in units):
            u.name = f"{u.flight}/{u.records[0]}" if u.flight != u.records[0] else u.flight
        key = (u.flight, tuple(u.records))
        if key in seen or u.name in {v.name for v in units}:
            raise FlightIDError(f"flight '{u.name}' given twice; repeatability compares different flights")
        seen.add(key)
        units.append(u)
    flights = list(dict.fromkeys(u.flight for u in units))
    if len(flights) < 2:
        raise FlightIDError(f"repeatability needs estimates on at least two flights, got {len(flights)}")
    keys = sorted({method_key(u.est) for u in units})
    if len(keys) > 1:
        raise FlightIDError(f"repeatability compares one method on different flights, got {', '.join(keys)}")
    return units


def _kinds(u: Unit) -> str:
    return ", ".join(sorted(set(u.kinds))) if u.kinds else "unknown"


def plan_pairs(units: list[Unit]) -> tuple[list, list[str]]:
    """The pairs judged, (what, a, b) with what "flights" or "manoeuvre KIND", and one line for
    each pair not judged. Per flight its whole-flight estimate (the one of most records) is
    compared with each other flight's where both hold the same kinds of manoeuvre; each
    single-record estimate with the other flights' of the same kind; never two of one flight."""
    by_flight: dict[str, list[Unit]] = {}
    for u in units:
        by_flight.setdefault(u.flight, []).append(u)
    whole = {f: max(us, key=lambda u: len(u.records)) for f, us in by_flight.items()}
    parts = {f: [u for u in us if len(u.records) == 1] for f, us in by_flight.items()}
    judged, notes = [], []
    for f, us in by_flight.items():
        extra = [u.name for u in us if u is not whole[f] and len(u.records) > 1]
        if extra:
            notes.append(f"{', '.join(extra)}: another estimate of several records of {f} (its flight estimate is "
                         f"{whole[f].name}); not judged")
        if len(parts[f]) > 1:
            notes.append(f"{f}: its manoeuvres are not compared with each other (one flight)")
    flights = list(by_flight)
    for i, f in enumerate(flights):
        for g in flights[i + 1:]:
            a, b = whole[f], whole[g]
            if a.kinds is None or b.kinds is None or set(a.kinds) == set(b.kinds):
                judged.append(("flights", a, b))
            else:
                notes.append(f"{a.name} - {b.name}: not compared as flights, they hold different manoeuvres "
                             f"({_kinds(a)}; {_kinds(b)})")
            for m in parts[f]:
                for n in parts[g]:
                    if (m is a and n is b) or m.kinds is None or n.kinds is None:
                        continue
                    if m.kinds == n.kinds:
                        judged.append((f"manoeuvre {m.kinds[0]}", m, n))
                    else:
                        notes.append(f"{m.name} - {n.name}: different manoeuvres ({m.kinds[0]}; {n.kinds[0]}), "
                                     "not compared")
    return judged, notes


def _combination(est: Estimate, p: str) -> str:
    combos = (est.diagnostics or {}).get("combinations") or {}
    names = [k for k in combos if p in re.split(r"[^A-Za-z0-9_]+", str(k))]
    return f" (identifiable: {names[0]})" if names else ""


def exclusion(flight: str, est: Estimate, p: str) -> str | None:
    """Why ``est`` (on ``flight``) gives no usable ``p`` for the comparison; None: usable."""
    entry = est.parameters[p]
    if p in ((est.diagnostics or {}).get("not_estimated") or {}):
        return f"not estimated by {est.method}"
    if entry.get("fixed"):
        return f"fixed in {flight} (not estimated)"
    if not entry.get("identifiable", True):
        return f"not identifiable in {flight}{_combination(est, p)}"
    if usable_value(est, p) is None:
        return f"no finite value in {flight}"
    if usable_std(est, p) is None:
        return f"no positive std in {flight}"
    return None


def repeatability(estimates, label: str | None = None) -> pd.DataFrame:
    """The pair table of one method's estimates on different flights.

    ``estimates``: ``{flight: Estimate}`` (or EST.json paths), or a list of them (each flight
    named by ``estimate.record``); at least two, all of one method. One row per pair of flights
    (in the given order) and parameter both give, columns :data:`COLUMNS`: ``difference`` =
    value_a - value_b, ``combined_std`` = sqrt(std_a² + std_b²), ``z`` their ratio, ``used``
    (in the summary) and ``reason`` (why not). ``label``: the method column (default method[-mode]).
    """
    units = _units(estimates)
    label = label or method_key(units[0].est)
    judged, notes = plan_pairs(units)
    rows = []
    for what, a, b in judged:
        lab = label if what == "flights" else f"{label} [{what}]"
        rows += [_pair_row(lab, p, a.name, a.est, b.name, b.est) for p in a.est.parameters if p in b.est.parameters]
    if not rows:
        raise FlightIDError(f"{label}: no pair of flights to judge with a parameter in common "
                            f"({'; '.join(notes) or ', '.join(u.name for u in units)})")
    table = pd.DataFrame(rows, columns=COLUMNS)
    table.attrs["pairs"] = {label: [f"{a.name} - {b.name} ({what})" for what, a, b in judged]}
    table.attrs["not_paired"] = {label: notes}
    return table


def _pair_row(label: str, p: str, fa: str, a: Estimate, fb: str, b: Estimate) -> dict:
    va, vb = a.parameters[p].get("value"), b.parameters[p].get("value")
    sa, sb = usable_std(a, p), usable_std(b, p)
    reason = OFFSET_REASON if p.endswith("_0") else (exclusion(fa, a, p) or exclusion(fb, b, p))
    d = float(va) - float(vb) if usable_value(a, p) is not None and usable_value(b, p) is not None else math.nan
    s = math.hypot(sa, sb) if sa is not None and sb is not None else math.nan
    return {"method": label, "parameter": p, "flight_a": fa, "value_a": _number(va), "std_a": _number(sa),
            "flight_b": fb, "value_b": _number(vb), "std_b": _number(sb), "difference": d, "combined_std": s,
            "z": d / s if s > 0 else math.nan, "used": reason is None, "reason": reason or ""}


def _number(x) -> float:
    return float(x) if isinstance(x, (int, float)) and not isinstance(x, bool) else math.nan


def method_tables(by_label: dict) -> pd.DataFrame:
    """:func:`repeatability` of each method: ``{label: {flight: Estimate}}`` (or a list of
    estimates per label) -> one table; ``attrs`` "pairs" and "not_paired" by label."""
    tables = [repeatability(flights, label) for label, flights in by_label.items()]
    table = pd.concat(tables, ignore_index=True)
    for key in ("pairs", "not_paired"):
        table.attrs[key] = {k: v for t in tables for k, v in t.attrs.get(key, {}).items()}
    return table


def flight_values(rows: pd.DataFrame) -> pd.DataFrame:
    """The per-flight value and std of each parameter in the used rows (one method's)."""
    a = rows[["parameter", "flight_a", "value_a", "std_a"]].set_axis(["parameter", "flight", "value", "std"], axis=1)
    b = rows[["parameter", "flight_b", "value_b", "std_b"]].set_axis(["parameter", "flight", "value", "std"], axis=1)
    return pd.concat([a, b]).drop_duplicates(["parameter", "flight"])


def cochran_q(values: pd.DataFrame) -> tuple[float, int]:
    """Sum over parameters of Q = sum_i (x_i - x_w)² / std_i² and its degrees of freedom."""
    q, dof = 0.0, 0
    for _, g in values.groupby("parameter", sort=False):
        w = 1.0 / g["std"].to_numpy() ** 2
        x = g["value"].to_numpy()
        q += float(np.sum(w * (x - np.sum(w * x) / np.sum(w)) ** 2))
        dof += len(g) - 1
    return q, dof


def summary(table: pd.DataFrame) -> pd.DataFrame:
    """One row per method of a :func:`repeatability` table: the derivatives compared (used rows)."""
    from scipy import stats  # deferred: heavy, and only this summary of the report needs it

    out = []
    for label, rows in table.groupby("method", sort=False):
        used = rows[rows["used"]]
        flights = list(dict.fromkeys([*rows["flight_a"], *rows["flight_b"]]))
        row = {"method": label, "flights": len(flights), "parameters": used["parameter"].nunique(),
               "pairs": len(used), "excluded": int(rows.loc[~rows["used"], "parameter"].nunique())}
        if len(used):
            z = used["z"].to_numpy()
            worst = used.iloc[int(np.argmax(np.abs(z)))]
            q, dof = cochran_q(flight_values(used))
            row.update(rms_z=float(np.sqrt(np.mean(z ** 2))), within_2=float(np.mean(np.abs(z) <= WITHIN)),
                       max_abs_z=float(abs(worst["z"])),
                       max_at=f"{worst['parameter']} ({worst['flight_a']} - {worst['flight_b']})",
                       chi2=q, dof=dof, p_value=float(stats.chi2.sf(q, dof)), p_lower=float(stats.chi2.cdf(q, dof)))
        out.append(row)
    frame = pd.DataFrame(out)
    split = difference_split(table)
    frame["verdict"] = [verdict(r, split[split["method"] == r["method"]]) for r in frame.to_dict("records")]
    return frame


def verdict(row: dict, split: pd.DataFrame | None = None) -> str:
    """One sentence on a method's stds from its summary row and its pairs' :func:`difference_split`:
    the common factor where :func:`common_factor` holds, else the chi-square test (two-sided)."""
    lab = row["method"]
    if not row.get("pairs"):
        return f"{lab}: no derivative both flights determine with a std; nothing to judge."
    rms, p, lower = row["rms_z"], row["p_value"], row["p_lower"]
    test = f"RMS(z) {rms:.2f}, chi-square {row['chi2']:.1f} on {row['dof']} degrees of freedom"
    if split is not None and common_factor(split):
        return _factor_verdict(lab, split, rms)
    if p < SIGNIFICANCE / 2:
        return (f"{lab}: the stds are too small by about {rms:.1f}x: the flights differ by more than they "
                f"allow ({test}, p = {p:.2g}).")
    if lower < SIGNIFICANCE / 2:
        return (f"{lab}: the stds are too large by about {1 / max(rms, 1e-12):.1f}x: the flights agree better "
                f"than they say ({test}, lower-tail p = {lower:.2g}).")
    return f"{lab}: the stds are consistent with the flight-to-flight differences ({test}, p = {p:.2f})."


#: Derivatives a pair needs before its common relative difference is told apart from the spread.
SPLIT_MIN = 3
#: |c| / std(c) beyond which the common relative difference is stated as one.
COMMON_Z = 2.0
#: RMS(z) of the spread from and up to which the stds describe it (:data:`~flightid.statistics.HONEST_BAND`).
SPREAD_LOW, SPREAD_OK = HONEST_BAND
#: Share of sum z² beyond which the common relative difference, not the stds, is the verdict's.
COMMON_MOST = 0.5


def common_factor(split: pd.DataFrame) -> bool:
    """Whether one factor explains a method's differences: on every pair (:func:`difference_split`
    rows) the common relative difference is beyond :data:`COMMON_Z` stds, takes over
    :data:`COMMON_MOST` of sum z², and RMS(z) about it is within SPREAD_LOW-SPREAD_OK."""
    if not len(split):
        return False
    c, sc = split["common"].to_numpy(float), split["common_std"].to_numpy(float)
    share, spread = split["common_share"].to_numpy(float), split["spread_rms_z"].to_numpy(float)
    with np.errstate(invalid="ignore"):
        return bool(np.all((np.abs(c) > COMMON_Z * sc) & (share > COMMON_MOST)
                           & (spread >= SPREAD_LOW) & (spread <= SPREAD_OK)))


def _factor_verdict(lab: str, split: pd.DataFrame, rms: float) -> str:
    """The verdict where :func:`common_factor` holds: the factor of each pair, then the stds about it."""
    parts = [f"{r['flight_a']}'s derivatives {100 * abs(r['common']):.1f} % (± {100 * r['common_std']:.1f} %) "
             f"{'larger' if r['common'] > 0 else 'smaller'} in magnitude than {r['flight_b']}'s "
             f"({100 * r['common_share']:.0f} % of sum z²)" for r in split.to_dict("records")]
    spread = ", ".join(f"{r:.2f}" for r in split["spread_rms_z"])
    return (f"{lab}: the flights differ by a common factor, {'; '.join(parts)}: a difference of condition or "
            "scale between the flights (airspeed, mass, CG position, or a calibration that differs between "
            f"them); about it the stds hold (RMS(z) {spread} about it, {rms:.2f} without it).")


def difference_split(table: pd.DataFrame) -> pd.DataFrame:
    """Per method and pair of flights, over the derivatives judged: RMS(z), the share of sum z²
    the stds cover, the common relative difference ``common`` (a over b, a fraction) and its std,
    the part of sum z² it takes (``common_chi2``, 1 degree of freedom; ``common_share`` of sum z²), the RMS(z) of the spread
    about it (K - 1 degrees of freedom) and a sentence (module docstring)."""
    out = []
    for (label, fa, fb), rows in table[table["used"]].groupby(["method", "flight_a", "flight_b"], sort=False):
        d, s = rows["difference"].to_numpy(float), rows["combined_std"].to_numpy(float)
        v = 0.5 * (rows["value_a"].to_numpy(float) + rows["value_b"].to_numpy(float))
        z2, k = float(np.sum((d / s) ** 2)), len(d)
        row = {"method": label, "flight_a": fa, "flight_b": fb, "derivatives": k, "rms_z": math.sqrt(z2 / k),
               "covered": min(1.0, k / z2) if z2 > 0 else 1.0}
        info = float(np.sum(v * v / s ** 2))
        if k >= SPLIT_MIN and info > 0:
            c = float(np.sum(d * v / s ** 2)) / info
            common = c * c * info
            row.update(common=c, common_std=1.0 / math.sqrt(info), common_chi2=common,
                       common_share=common / z2 if z2 > 0 else 0.0,
                       spread_rms_z=math.sqrt(max(z2 - common, 0.0) / (k - 1)))
        out.append(row)
    cols = ["method", "flight_a", "flight_b", "derivatives", "rms_z", "covered", "common", "common_std",
            "common_chi2", "common_share", "spread_rms_z"]
    frame = pd.DataFrame(out).reindex(columns=cols)
    frame["sentence"] = [split_sentence(r) for r in frame.to_dict("records")]
    return frame


def split_sentence(row: dict) -> str:
    """What one pair's differences are, in words true without truth (:func:`difference_split`)."""
    head = (f"{row['method']}, {row['flight_a']} - {row['flight_b']}: RMS(z) {row['rms_z']:.2f} over "
            f"{row['derivatives']} derivatives; the stds cover {100 * row['covered']:.0f} % of sum z²")
    if row["covered"] >= 1.0:
        head += ", all of the differences"
    if not np.isfinite(row.get("common", math.nan)):
        return head + f" (fewer than {SPLIT_MIN} derivatives: no common part told apart)."
    c, sc, share = row["common"], row["common_std"], row["common_share"]
    spread = row["spread_rms_z"]
    if abs(c) > COMMON_Z * sc:
        head += (f". A common relative difference, {100 * share:.0f} % of sum z²: {row['flight_a']}'s derivatives "
                 f"{100 * abs(c):.1f} % (± {100 * sc:.1f} %) {'larger' if c > 0 else 'smaller'} in magnitude than "
                 f"{row['flight_b']}'s: one factor on all of them, as a different flight condition, mass, inertia "
                 "or dynamic pressure gives, or a model-structure error that changes with the condition")
    else:
        head += f". No common relative difference beyond its std ({100 * c:+.1f} % ± {100 * sc:.1f} %)"
    if spread <= SPREAD_OK:
        return head + f"; derivative by derivative the stds describe the rest (RMS(z) {spread:.2f} about it)."
    return (head + f"; derivative by derivative the rest is {spread:.1f}x the stds: they are too small, or the "
            "flights' manoeuvres differ in what the model misses.")


def scatter(table: pd.DataFrame) -> pd.DataFrame:
    """Per method and parameter given by more than two flights: the sample std of the
    per-flight values against their mean reported std."""
    out = []
    for label, rows in table[table["used"]].groupby("method", sort=False):
        for p, g in flight_values(rows).groupby("parameter", sort=False):
            if len(g) > 2:
                sd, mean_std = float(g["value"].std(ddof=1)), float(g["std"].mean())
                out.append({"method": label, "parameter": p, "flights": len(g), "mean": float(g["value"].mean()),
                            "scatter_std": sd, "mean_reported_std": mean_std, "ratio": sd / mean_std})
    return pd.DataFrame(out, columns=["method", "parameter", "flights", "mean", "scatter_std",
                                      "mean_reported_std", "ratio"])


# ---- the report's section ---------------------------------------------------------------------
def _cell(x, fmt=".2f") -> str:
    return "–" if x is None or (isinstance(x, float) and not math.isfinite(x)) else format(x, fmt)


def summary_table(frame: pd.DataFrame) -> Table:
    head = ["method", "flights", "derivatives", "RMS(z)", f"|z| <= {WITHIN:g}", "largest |z|", "chi-square / dof",
            "p"]
    rows = []
    for r in frame.to_dict("records"):
        if not r.get("pairs"):
            rows.append([r["method"], str(r["flights"]), "0"] + ["–"] * 5)
            continue
        rows.append([r["method"], str(r["flights"]), str(r["parameters"]), _cell(r["rms_z"]),
                     f"{100 * r['within_2']:.0f} %", f"{r['max_abs_z']:.2f} {r['max_at']}",
                     f"{r['chi2']:.1f} / {r['dof']}", _cell(r["p_value"], ".2g")])
    return Table(head, rows, ["z = (a - b) / sqrt(std_a² + std_b²) per derivative and pair of flights; "
                              "p: the chi-square test's upper tail (small: the stds are too small). The test "
                              "knows the stds only: correlated derivatives of one flight make it reject honest "
                              "stds more often than its level."])


def pair_table(rows: pd.DataFrame) -> Table:
    head = ["parameter", "flights (a - b)", "a ± std", "b ± std", "d", "s", "z", "note"]
    body = []
    for r in rows.to_dict("records"):
        body.append([r["parameter"], f"{r['flight_a']} - {r['flight_b']}", _value_std(r["value_a"], r["std_a"]),
                     _value_std(r["value_b"], r["std_b"]), fmt_value(r["difference"]), fmt_std(r["combined_std"]),
                     _cell(r["z"]) if r["used"] else "–", _note(r)])
    notes = [f"offset: {OFFSET_REASON.split(': ', 1)[1]}; not judged."] if (rows["reason"] == OFFSET_REASON).any() else []
    return Table(head, body, notes)


def _note(row: dict) -> str:
    if row["used"]:
        return ""
    return "offset" if row["reason"] == OFFSET_REASON else f"not judged: {row['reason']}"


def _value_std(v, s) -> str:
    return f"{fmt_value(v)} ± {fmt_std(s)}" if math.isfinite(s) else fmt_value(v)


def split_table(frame: pd.DataFrame) -> Table:
    """The numbers of :func:`difference_split`, a row per method and pair of flights."""
    rows = []
    for r in frame.to_dict("records"):
        has = np.isfinite(r.get("common", math.nan))
        rows.append([r["method"], f"{r['flight_a']} - {r['flight_b']}", str(r["derivatives"]), _cell(r["rms_z"]),
                     f"{100 * r['covered']:.0f} %",
                     f"{100 * r['common']:+.1f} % ± {100 * r['common_std']:.1f} %" if has else "–",
                     f"{100 * r['common_share']:.0f} %" if has else "–",
                     _cell(r["spread_rms_z"]) if has else "–"])
    return Table(["method", "flights (a - b)", "derivatives", "RMS(z)", "the stds cover", "common relative difference",
                  "its share of sum z²", "RMS(z) about it"], rows,
                 ["the stds cover min(1, 1/RMS(z)²) of sum z²; common relative difference: the weighted mean of "
                  "(a - b) / mean(a, b) over the derivatives (weights mean(a, b)² / s²); RMS(z) about it: the rest, "
                  f"on K - 1 degrees of freedom (from {SPLIT_MIN} derivatives)."])


def scatter_table(frame: pd.DataFrame) -> Table:
    rows = [[r["parameter"], str(r["flights"]), fmt_value(r["mean"]), fmt_std(r["scatter_std"]),
             fmt_std(r["mean_reported_std"]), f"{r['ratio']:.2f}"] for r in frame.to_dict("records")]
    return Table(["parameter", "flights", "mean", "scatter (sample std)", "mean reported std", "ratio"], rows,
                 ["ratio about 1: the reported stds describe the scatter; above 1: too small."])


def repeatability_section(table: pd.DataFrame, title: str = "Flight-to-flight repeatability",
                          notes: list[str] | None = None) -> Section:
    """The summary of every method, a sentence each, then per method the pair table (and the
    scatter with more than two flights)."""
    sec = Section(title)
    frame = summary(table)
    flights = list(dict.fromkeys([*table["flight_a"], *table["flight_b"]]))
    sec.add(f"Each method estimated on each of {', '.join(flights)}: a flight from all its manoeuvres "
            "together, a manoeuvre alone where another flight holds one of the same kind; the differences "
            "judged against the stds the method reported (offsets and parameters a flight does not "
            "determine are listed, not judged). A flight is its source file or a named group of records; "
            "manoeuvres of different kinds (the controls they move) are never paired.")
    sec.add(list(notes or []) + list(frame["verdict"]) + pairing_lines(table))
    sec.add(summary_table(frame))
    split = difference_split(table)
    if len(split):
        sec.add("What the differences are: the share the stds cover, a common relative difference (one factor "
                "on every derivative) and the spread about it. Only what differs between the flights shows: an "
                "error both flights share (the same model-structure error at the same condition, a sensor's "
                "systematic error on both) cancels in a - b, and without the truth no part of a difference is "
                "called a bias.")
        sec.add(list(split["sentence"]))
        sec.add(split_table(split))
    spread = scatter(table)
    for label, rows in table.groupby("method", sort=False):
        sec.add(f"{label}:")
        sec.add(pair_table(rows))
        mine = spread[spread["method"] == label]
        if len(mine):
            sec.add(scatter_table(mine))
    return sec


def pairing_lines(table: pd.DataFrame) -> list[str]:
    """One line per method: the pairs judged, and why the others were not paired."""
    lines = []
    for label, pairs in (table.attrs.get("pairs") or {}).items():
        lines.append(f"{label}: pairs judged: {'; '.join(pairs) or 'none'}")
        lines += [f"{label}: {why}" for why in (table.attrs.get("not_paired") or {}).get(label, [])]
    return lines


# ---- flightid repeatability ---------------------------------------------------------------------
def repeatability_files(table: pd.DataFrame, out: Path) -> dict:
    """{path: text} of repeatability.csv, repeatability_summary.csv and repeatability_split.csv
    (:func:`difference_split`; the report writes them too)."""
    frames = {"repeatability.csv": table, "repeatability_summary.csv": summary(table),
              "repeatability_split.csv": difference_split(table)}
    return {out / name: f.to_csv(index=False, float_format="%.6g", lineterminator="\n") for name, f in frames.items()}


def repeatability_cli(args) -> pd.DataFrame:
    """``flightid repeatability EST.json ... -o DIR``: estimates of one flight each, grouped by
    method[-mode] (each group: one method on different flights)."""
    out = Path(args.output)
    if out.exists() and not out.is_dir():
        raise FlightIDError(f"output {out} exists and is not a folder")
    files = [out / f for f in REPEATABILITY_FILES]
    if not args.force:  # before any work
        for f in files:
            if f.exists():
                raise FlightIDError(f"output {f} exists; use --force to replace it")
    groups: dict[str, list] = {}
    for p in args.estimates:
        groups.setdefault(method_key(read_estimate(p)), []).append(p)
    table = method_tables(groups)
    doc = Document("flightid flight-to-flight repeatability")
    doc.sections.append(repeatability_section(table))
    texts = {files[0]: to_markdown(doc), **repeatability_files(table, out)}
    check_writable(list(texts), args.force)
    atomic_write(texts, force=args.force)
    for line in list(summary(table)["verdict"]) + list(difference_split(table)["sentence"]) + pairing_lines(table):
        print(line)
    print(f"wrote {', '.join(str(f) for f in files)}")
    return table
