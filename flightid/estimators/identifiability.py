"""Identifiability diagnosis shared by every estimator.

Before any parameter is reported, the regressors are checked: inputs that do not move
(no excitation), inputs that move together (aileron and rudder applied identically, the
paper's case 4), the conditioning of the whole regressor set, each regressor's variance
inflation factor, and the near-null directions of the scaled regressors (combinations of
more than two inputs that the data cannot see). Parameters the data
cannot determine are marked ``"identifiable": false`` and the combination that *is*
determined (e.g. ``Cl_da + Cl_dr``) is named, so that no number is passed off as an estimate.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from ..errors import FlightIDError
from ..records import FlightRecord, as_records
from ..units import DEG

#: |correlation| above which two regressors cannot be told apart.
INSEPARABLE_CORRELATION = 0.98
#: |correlation| above which estimates of the pair are to be read with care.
HIGH_CORRELATION = 0.90
#: Regressor standard deviation below which it counts as not excited (radians, or the
#: non-dimensional rates).
MIN_EXCITATION = 1e-5
#: The two axes an estimator fits, the control inputs of each, and the ``axis`` option's values.
AXES = ("lateral", "longitudinal")
AXIS_INPUTS = {"lateral": ("da", "dr"), "longitudinal": ("de",)}
AXIS_CHOICES = ("auto",) + AXES + ("both",)
#: Standard deviation of a control input above which the record counts as a manoeuvre of its
#: axis (``axis="auto"``): the pilot's corrections on the other axis stay below it (ATTAS:
#: 0.13 deg of elevator during the aileron and rudder inputs, 0.13 deg of aileron during the
#: elevator's), a flight-test input is well above it.
MANOEUVRE_INPUT_STD = 0.25 * DEG


@dataclass
class Identifiability:
    """What the regressors allow: correlations, conditioning, and what cannot be separated."""

    correlation: pd.DataFrame
    #: Condition number of the centred, scaled regressors with each inseparable group merged
    #: into one column: the conditioning of what is actually estimated.
    condition_number: float
    unexcited: list[str] = field(default_factory=list)
    groups: list[dict] = field(default_factory=list)  # {"members": [...], "ratios": {member: k}}
    warnings: list[str] = field(default_factory=list)
    variance_inflation: dict = field(default_factory=dict)  # regressor -> VIF = 1 / (1 - R^2 on the others)
    near_dependencies: list[dict] = field(default_factory=list)  # {"singular_ratio", "direction": {x: w}}
    #: The same before merging (infinite or huge where inputs move together).
    condition_number_unmerged: float = float("nan")
    #: Regressors that are functions of another (alpha2 of alpha): left out of the diagnosis,
    #: they share their base regressor's fate.
    derived: dict = field(default_factory=dict)

    def unidentifiable(self) -> dict[str, str]:
        """Regressor name -> reason, for every regressor whose derivatives cannot be estimated alone."""
        out = {x: "input not excited (no variation in the record)" for x in self.unexcited}
        for g in self.groups:
            names = " and ".join(g["members"])
            for x in g["members"]:
                out[x] = f"{names} move together (|correlation| > {INSEPARABLE_CORRELATION}); only their combination is identifiable"
        for x, base in self.derived.items():
            if base in out:
                out[x] = f"a function of {base}: " + out[base]
        return out

    def combination_name(self, coefficient: str, group: dict) -> str:
        terms = []
        for x in group["members"]:
            k = group["ratios"][x]
            terms.append(f"{coefficient}_{x}" if abs(k - 1) < 1e-3 else f"{k:.4g}*{coefficient}_{x}")
        return " + ".join(terms)

    def to_dict(self) -> dict:
        return {
            "correlation": {k: {kk: float(vv) for kk, vv in row.items()} for k, row in self.correlation.to_dict("index").items()},
            "condition_number": float(self.condition_number),
            "condition_number_unmerged": float(self.condition_number_unmerged),
            "unexcited": list(self.unexcited),
            "inseparable_groups": [{"members": g["members"], "ratios": g["ratios"]} for g in self.groups],
            "variance_inflation": {k: float(v) for k, v in self.variance_inflation.items()},
            "near_dependencies": [dict(d) for d in self.near_dependencies],
            "warnings": list(self.warnings),
        }


def diagnose(regressors: pd.DataFrame, derived: dict | None = None) -> Identifiability:
    """Diagnose a regressor table (columns beta, p, r, da, dr, ... or alpha, q, de, ...).
    ``derived`` names columns that are functions of another ({"alpha2": "alpha"}): they are
    left out and share the other's diagnosis."""
    derived = {x: base for x, base in (derived or {}).items() if x in regressors.columns}
    regressors = regressors.drop(columns=list(derived))
    X = regressors.to_numpy(dtype=float)
    names = list(regressors.columns)
    std = X.std(axis=0)
    unexcited = [n for n, s in zip(names, std) if s < MIN_EXCITATION]
    live = [i for i, n in enumerate(names) if n not in unexcited]
    corr = pd.DataFrame(np.eye(len(names)), index=names, columns=names)
    if len(live) > 1:
        c = np.corrcoef(X[:, live], rowvar=False)
        corr.iloc[live, live] = c
    warnings = [f"input {n} is not excited: its derivatives cannot be estimated" for n in unexcited]
    # Condition number of the centred, scaled regressors (the intercept is separate).
    Z = (X[:, live] - X[:, live].mean(axis=0)) / np.where(std[live] > 0, std[live], 1.0)
    cond_unmerged = condition_number(Z)

    groups = _inseparable_groups(regressors, [names[i] for i in live], corr, warnings)
    cond = condition_number(merge_groups(Z, [names[i] for i in live], groups)) if groups else cond_unmerged
    if np.isfinite(cond) and cond > 30:
        merged = (f" with {', '.join(' + '.join(g['members']) for g in groups)} merged into one column"
                  f" ({cond_unmerged:.3g} before merging)") if groups else ""
        warnings.append(f"regressor condition number {cond:.0f}{merged}: estimates are strongly correlated")
    vif = variance_inflation(Z, [names[i] for i in live])
    near = near_dependencies(Z, [names[i] for i in live])
    grouped = {m for g in groups for m in g["members"]}
    for dep in near:
        members = [x for x, w in dep["direction"].items() if abs(w) > 0.2]
        if len(members) > 2 or not set(members) <= grouped:
            warnings.append(
                "near-linear dependence among " + ", ".join(members)
                + f" (singular value ratio {dep['singular_ratio']:.0f}): their derivatives trade off against each other"
            )
    return Identifiability(corr, cond, unexcited, groups, warnings, vif, near, cond_unmerged, derived)


def _inseparable_groups(regressors: pd.DataFrame, live: list[str], corr: pd.DataFrame, warnings: list) -> list[dict]:
    """Groups of excited regressors that move together (the union of pairs with |correlation|
    above INSEPARABLE_CORRELATION), each with its members' ratios to the lead (first) member;
    a warning for each group and for each merely highly correlated pair."""
    parent = {n: n for n in live}

    def find(n):
        while parent[n] != n:
            n = parent[n]
        return n

    for i, a in enumerate(live):
        for b in live[i + 1:]:
            rho = corr.loc[a, b]
            if abs(rho) > INSEPARABLE_CORRELATION:
                parent[find(b)] = find(a)
            elif abs(rho) > HIGH_CORRELATION:
                warnings.append(f"{a} and {b} are highly correlated ({rho:+.3f}): their derivatives are poorly separated")
    groups = []
    for root in dict.fromkeys(find(n) for n in live):  # in regressor order, not hash order
        members = [n for n in live if find(n) == root]
        if len(members) < 2:
            continue
        x0 = regressors[members[0]].to_numpy(dtype=float)
        x0 = x0 - x0.mean()
        ratios = {}
        for m in members:
            xm = regressors[m].to_numpy(dtype=float)
            ratios[m] = float((xm - xm.mean()) @ x0 / (x0 @ x0))  # x_m ~ k x_lead
        groups.append({"members": members, "ratios": ratios})
        warnings.append(f"inputs {' and '.join(members)} cannot be told apart: only combinations such as "
                        f"{Identifiability(corr, float('nan')).combination_name('Cl', groups[-1])} are identifiable")
    return groups


def condition_number(Z: np.ndarray) -> float:
    """Ratio of the largest to the smallest singular value of Z (1 for no columns)."""
    if Z.shape[1] == 0:
        return 1.0
    sv = np.linalg.svd(Z, compute_uv=False)
    return float(sv[0] / sv[-1]) if sv[-1] > 0 else float("inf")


def merge_groups(Z: np.ndarray, names: list[str], groups: list[dict]) -> np.ndarray:
    """Scaled regressors Z with each inseparable group replaced by one column: the mean of its
    members' scaled columns, each signed as it moves with the group's lead (what an estimator
    that fits the group through one combination actually sees)."""
    grouped = {m for g in groups for m in g["members"]}
    cols = [Z[:, j] for j, n in enumerate(names) if n not in grouped]
    for g in groups:
        members = [names.index(m) for m in g["members"]]
        cols.append(np.mean([np.sign(g["ratios"][names[j]] or 1.0) * Z[:, j] for j in members], axis=0))
    return np.column_stack(cols) if cols else np.zeros((Z.shape[0], 0))


def variance_inflation(Z: np.ndarray, names: list[str]) -> dict:
    """VIF of each column of the centred, scaled regressors Z: 1 / (1 - R^2) of the column
    regressed on all the others (inf where it is a combination of them). A parameter's
    variance is VIF times what it would be with uncorrelated regressors."""
    out = {}
    if Z.shape[1] < 2:
        return {n: 1.0 for n in names}
    for j, n in enumerate(names):
        others = np.delete(Z, j, axis=1)
        coef, *_ = np.linalg.lstsq(others, Z[:, j], rcond=None)
        res = Z[:, j] - others @ coef
        ss = float(Z[:, j] @ Z[:, j])
        r2 = 1.0 - float(res @ res) / ss if ss > 0 else 1.0
        out[n] = float(1.0 / (1.0 - r2)) if r2 < 1.0 - 1e-12 else float("inf")
    return out


def near_dependencies(Z: np.ndarray, names: list[str], ratio: float = 30.0) -> list[dict]:
    """Directions w (unit, in scaled regressors) along which Z w is nearly zero: the right
    singular vectors whose singular value is below the largest / ``ratio``. Each says which
    combination of inputs the data cannot see, beyond pairwise correlation."""
    if Z.shape[1] < 2 or Z.shape[0] < Z.shape[1]:
        return []
    _, sv, Vt = np.linalg.svd(Z, full_matrices=False)
    out = []
    for k in range(len(sv)):
        r = sv[0] / sv[k] if sv[k] > 0 else float("inf")
        if r > ratio:
            w = Vt[k] / np.max(np.abs(Vt[k]))
            out.append({"singular_ratio": float(r), "direction": {n: float(x) for n, x in zip(names, w)}})
    return out


def mark_unidentifiable(parameters: dict, diagnosis: Identifiability) -> dict:
    """Flag the parameters of every unidentifiable regressor (std set to None) in place."""
    bad = diagnosis.unidentifiable()
    for name, entry in parameters.items():
        _, _, x = name.partition("_")
        if x in bad:
            entry["identifiable"] = False
            entry["std"] = None
    return parameters


# ---- which axis a record is a manoeuvre of -----------------------------------------------------
def excited_axes(record: FlightRecord) -> tuple[str, ...]:
    """The axes whose control inputs the record moves (std above :data:`MANOEUVRE_INPUT_STD`)."""
    return tuple(a for a in AXES if any(record.has(c) and float(np.std(record[c])) > MANOEUVRE_INPUT_STD
                                        for c in AXIS_INPUTS[a]))


def axis_stage(method: str, axis: str) -> str:
    """The record-validation stage of ``method`` on ``axis`` ("oem", "oem longitudinal", ...)."""
    return method if axis == "lateral" else f"{method} {axis}"


def records_by_axis(records, axis: str, method: str) -> tuple[dict, str, list[str]]:
    """The records each axis is fitted on, validated for it, a sentence saying why, and warnings.

    ``axis``: "lateral", "longitudinal", "both" (every record on the axes asked) or "auto":
    each record on the axes whose inputs it moves (:func:`excited_axes`); a record that moves
    none goes to the lateral axis if it has the aileron and rudder, else to the longitudinal
    one, with a warning.
    """
    if axis not in AXIS_CHOICES:
        raise FlightIDError(f"axis must be one of {', '.join(AXIS_CHOICES)}; got {axis!r}")
    recs = list(records) if isinstance(records, (list, tuple)) else [records]
    if not recs:
        raise FlightIDError(f"no records given for {method}")
    warnings = []
    if axis != "auto":
        axes = AXES if axis == "both" else (axis,)
        chosen = {a: list(recs) for a in axes}
        statement = f"axis {axis}, as asked"
    else:
        chosen = {a: [] for a in AXES}
        why = []
        for r in recs:
            axes = excited_axes(r)
            if not axes:
                axes = ("lateral",) if r.has("da", "dr") else ("longitudinal",)
                warnings.append(f"{r.name}: no control input moves by more than {MANOEUVRE_INPUT_STD / DEG:g} deg (std): "
                                f"fitted as {axes[0]}")
            for a in axes:
                chosen[a].append(r)
            why.append(f"{r.name}: {' and '.join(axes)}")
        chosen = {a: rs for a, rs in chosen.items() if rs}
        statement = ("axis auto, by the control inputs each record moves (std above "
                     f"{MANOEUVRE_INPUT_STD / DEG:g} deg): " + "; ".join(why))
    return {a: as_records(rs, axis_stage(method, a)) for a, rs in chosen.items()}, statement, warnings
