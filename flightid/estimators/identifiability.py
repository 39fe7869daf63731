"""Identifiability diagnosis shared by every estimator.

Before any parameter is reported, the regressors are checked: inputs that do not move
(no excitation), inputs that move together (aileron and rudder applied identically, the
paper's case 4), the conditioning of the whole regressor set, each regressor's variance
inflation factor, and the near-null directions of the scaled regressors (combinations of
more than two inputs that the data cannot see). Parameters the data
cannot determine are marked ``"identifiable": false`` and the combination that *is*
determined (e.g. ``Cl_da + Cl_dr``) is named, so that no number is passed off as an estimate.

On the longitudinal side (a table with alpha, q = q cbar/(2V) and de) three more checks:

- alpha and q moving together (the short period ties them): when the variance inflation of q
  exceeds ``SHORT_PERIOD_VIF`` (or their correlation ``HIGH_CORRELATION``), CL_q and Cm_q are
  flagged as poorly determined, with the VIF and the condition number;
- alphadot (alphadot cbar/(2V), the optional Cm_alphadot) follows q and alpha in any
  conventional manoeuvre: when its variance inflation exceeds ``ALPHADOT_VIF`` the pair q,
  alphadot is an inseparable group whose identifiable combination is ``Cm_q + k*Cm_alphadot``
  (k about 1: alphadot = q - (lift slope) alpha + ..., the rest going into Cm_alpha, Cm_de);
- an elevator that leaves its trim one way only (a pulse) barely excites the short period:
  flagged, with what to fly instead.

alpha2 (alpha^2) is a function of alpha, not an input (``derived``): the pair is never merged,
however closely alpha^2 follows alpha over a small range (their correlation is warned about:
CD_alpha and CD_alpha2 trade off), and alpha2 shares alpha's fate where alpha is unexcited.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pandas as pd

#: |correlation| above which two regressors cannot be told apart.
INSEPARABLE_CORRELATION = 0.98
#: |correlation| above which estimates of the pair are to be read with care.
HIGH_CORRELATION = 0.90
#: Regressor standard deviation below which it counts as not excited (radians, or the
#: non-dimensional rates).
MIN_EXCITATION = 1e-5
#: Regressors that are functions of another ({column: base}): never merged with it into a
#: group, and sharing its fate where it is unexcited or inseparable.
DERIVED_REGRESSORS = {"alpha2": "alpha"}
#: Variance inflation of q cbar/(2V) above which CL_q and Cm_q are flagged poorly determined.
SHORT_PERIOD_VIF = 10.0
#: Variance inflation of alphadot above which Cm_q and Cm_alphadot count as inseparable.
ALPHADOT_VIF = 100.0
#: An elevator whose excursions to the other side of trim stay below this fraction of its
#: largest excursion left trim one way only (a pulse).
ONE_SIDED = 0.1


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
    #: The longitudinal checks (short period, alphadot, elevator pulse); empty for lateral tables.
    longitudinal: dict = field(default_factory=dict)
    #: The derived regressors of the table ({column: base}, e.g. alpha2 of alpha).
    derived: dict = field(default_factory=dict)

    def unidentifiable(self) -> dict[str, str]:
        """Regressor name -> reason, for every regressor whose derivatives cannot be estimated alone."""
        out = {x: "input not excited (no variation in the record)" for x in self.unexcited}
        for g in self.groups:
            names = " and ".join(g["members"])
            why = g.get("reason") or f"move together (|correlation| > {INSEPARABLE_CORRELATION})"
            for x in g["members"]:
                out[x] = f"{names} {why}; only their combination is identifiable"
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
            **({"longitudinal": dict(self.longitudinal)} if self.longitudinal else {}),
        }


def diagnose(regressors: pd.DataFrame, derived: dict | None = None) -> Identifiability:
    """Diagnose a regressor table (columns beta, p, r, da, dr, ... or alpha, alpha2, q, de, ...).
    ``derived`` ({column: base}; default :data:`DERIVED_REGRESSORS`) names columns that are
    functions of another: never merged with it, they share its fate."""
    derived = {x: b for x, b in (DERIVED_REGRESSORS if derived is None else derived).items()
               if x in regressors.columns and b in regressors.columns}
    X = regressors.to_numpy(dtype=float)
    names = list(regressors.columns)
    std = X.std(axis=0)
    # A derived column (a model term such as p**3 of a normalised rate) has values on its own
    # scale: it is excited where its base variable is and it varies at all.
    level = dict(zip(names, std))
    unexcited = [n for n, s in zip(names, std)
                 if (s == 0 or level[derived[n]] < MIN_EXCITATION if n in derived else s < MIN_EXCITATION)]
    live = [i for i, n in enumerate(names) if n not in unexcited]
    corr = pd.DataFrame(np.eye(len(names)), index=names, columns=names)
    if len(live) > 1:
        c = np.corrcoef(X[:, live], rowvar=False)
        corr.iloc[live, live] = c
    warnings = [f"input {n} is not excited: its derivatives cannot be estimated" for n in unexcited]
    # Condition number of the centred, scaled regressors (the intercept is separate).
    Z = (X[:, live] - X[:, live].mean(axis=0)) / np.where(std[live] > 0, std[live], 1.0)
    cond_unmerged = condition_number(Z)

    groups = _inseparable_groups(regressors, [names[i] for i in live], corr, warnings, derived)
    longitudinal = _longitudinal_checks(regressors, [names[i] for i in live], Z, groups, warnings, derived)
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
    return Identifiability(corr, cond, unexcited, groups, warnings, vif, near, cond_unmerged, longitudinal, derived)


def _inseparable_groups(regressors: pd.DataFrame, live: list[str], corr: pd.DataFrame, warnings: list,
                        derived: dict) -> list[dict]:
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
            if derived.get(a) == b or derived.get(b) == a:
                if abs(rho) > HIGH_CORRELATION:
                    warnings.append(f"{a} and {b} are highly correlated ({rho:+.3f}) over the range flown: "
                                    f"the derivatives of {a} and {b} trade off")
            elif abs(rho) > INSEPARABLE_CORRELATION:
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
        example = "Cm" if "alpha" in live else "Cl"
        warnings.append(f"inputs {' and '.join(members)} cannot be told apart: only combinations such as "
                        f"{Identifiability(corr, float('nan')).combination_name(example, groups[-1])} are identifiable")
    return groups


def _longitudinal_checks(regressors: pd.DataFrame, live: list[str], Z: np.ndarray, groups: list, warnings: list,
                         derived: dict) -> dict:
    """The longitudinal checks of the module docstring on a table with alpha, q (and de,
    alphadot): a record of what was found (empty for other tables); warnings and, for an
    inseparable alphadot, its group (q, alphadot) appended in place."""
    if not {"alpha", "q"} <= set(live):
        return {}
    out = {}
    core = [x for x in live if x != "alphadot" and x not in derived]
    Zc = Z[:, [live.index(x) for x in core]]
    vif = variance_inflation(Zc, core)
    rho = float(np.corrcoef(regressors["alpha"], regressors["q"])[0, 1])
    out["short_period"] = {"alpha_q_correlation": rho, "variance_inflation_q": vif["q"],
                           "condition_number": condition_number(Zc)}
    if vif["q"] > SHORT_PERIOD_VIF or abs(rho) > HIGH_CORRELATION:
        out["short_period"]["poorly_determined"] = ["CL_q", "Cm_q"]
        warnings.append(f"alpha and q cbar/(2V) move together (correlation {rho:+.3f}, variance inflation of q "
                        f"{vif['q']:.0f}, condition number {out['short_period']['condition_number']:.0f}): "
                        "CL_q and Cm_q are poorly determined; fly elevator inputs of several widths (3-2-1-1)")
    if "alphadot" in live and not any("alphadot" in g["members"] for g in groups):
        out["alphadot"] = _alphadot_group(regressors, live, Z, groups, warnings)
    if "de" in live:
        out["elevator"] = _elevator_shape(regressors["de"].to_numpy(dtype=float), warnings)
    return out


def _alphadot_group(regressors, live, Z, groups, warnings) -> dict:
    """alphadot's variance inflation; above ALPHADOT_VIF the group (q, alphadot) with k the
    coefficient of q in the regression of alphadot on the other regressors."""
    vif = variance_inflation(Z, live)["alphadot"]
    out = {"variance_inflation": vif}
    if vif <= ALPHADOT_VIF:
        return out
    others = [x for x in live if x != "alphadot"]
    A = np.column_stack([np.ones(len(regressors))] + [regressors[x].to_numpy(dtype=float) for x in others])
    coef, *_ = np.linalg.lstsq(A, regressors["alphadot"].to_numpy(dtype=float), rcond=None)
    k = float(coef[1 + others.index("q")])
    group = {"members": ["q", "alphadot"], "ratios": {"q": 1.0, "alphadot": k},
             "reason": f"are tied by the kinematics (variance inflation of alphadot {vif:.0f})"}
    groups.append(group)
    combination = Identifiability(pd.DataFrame(), float("nan")).combination_name("Cm", group)
    out["combination"] = combination
    warnings.append(f"Cm_q and Cm_alphadot cannot be told apart (alphadot follows q and alpha: variance inflation "
                    f"{vif:.0f}); only {combination} is identifiable, separating them needs a special manoeuvre "
                    "(alpha changed without pitch rate, e.g. vertical gusts or direct lift)")
    return out


def _elevator_shape(de: np.ndarray, warnings: list) -> dict:
    """Whether the elevator left trim (its median) one way only; a warning if so."""
    dev = de - np.median(de)
    up, down = float(np.max(dev)), float(-np.min(dev))
    big, small = max(up, down), min(up, down)
    one_sided = big > 0 and small < ONE_SIDED * big
    out = {"one_sided": bool(one_sided), "largest_excursion": big, "opposite_excursion": small}
    if one_sided:
        warnings.append("the elevator left trim one way only (a pulse): it barely excites the short period, so "
                        "CL_q, Cm_q and Cm_de rest on the phugoid; fly an elevator 3-2-1-1 or doublet")
    return out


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


def diagnose_models(regressors: pd.DataFrame, models: dict, derived: dict | None = None) -> dict:
    """{coefficient: diagnosis of its own regressors} for ``models`` ({coefficient: regressor
    names}); coefficients with the same regressors share one diagnosis. ``derived``: more
    columns that are functions of another (:func:`diagnose`), besides the default ones."""
    done, out = {}, {}
    for coef, names in models.items():
        key = tuple(names)
        if key not in done:
            done[key] = diagnose(regressors[list(key)], None if derived is None else {**DERIVED_REGRESSORS, **derived})
        out[coef] = done[key]
    return out


def diagnoses_to_dict(diagnoses: dict) -> dict:
    """The diagnoses of :func:`diagnose_models` for an estimate's ``diagnostics["identifiability"]``:
    the one diagnosis as it is where every coefficient shares it, else keyed by the
    coefficients sharing each ("CL, Cm", "CD")."""
    shared = {}
    for coef, d in diagnoses.items():
        shared.setdefault(id(d), ([], d))[0].append(coef)
    if len(shared) == 1:
        return next(iter(shared.values()))[1].to_dict()
    return {", ".join(coefs): d.to_dict() for coefs, d in shared.values()}


def diagnosis_warnings(diagnoses: dict) -> list[str]:
    """The warnings of several diagnoses, each once, in order."""
    return list(dict.fromkeys(w for d in diagnoses.values() for w in d.warnings))


def mark_unidentifiable(parameters: dict, diagnosis: Identifiability) -> dict:
    """Flag the parameters of every unidentifiable regressor (std set to None) in place."""
    bad = diagnosis.unidentifiable()
    for name, entry in parameters.items():
        _, _, x = name.partition("_")
        if x in bad:
            entry["identifiable"] = False
            entry["std"] = None
    return parameters
