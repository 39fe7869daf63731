"""The method-disagreement diagnosis: where two methods' estimates of a parameter differ by
more than their combined std, and the causes the data support.

Causes looked for, each from numbers the fits already hold:

- residual colour (each method's ``fit`` per coefficient, the output-error fit's
  ``outputs_fit`` per output): lag-1 autocorrelation rho and Durbin-Watson; with rho near 1
  the residuals are model-structure error or unmodelled process noise, and a std that
  assumes white residuals is too small by about sqrt((1 + rho) / (1 - rho));
- process noise in the reconstruction's innovations: their variance against the filter's
  prediction (normalised innovation squared), per channel, and their whiteness;
- a delay the likelihood prefers (the reconstruction's delay estimates and cost curves);
- regressor collinearity: the correlation and variance inflation of the parameter's regressor
  in the records the methods were fitted to (:func:`flightid.estimators.identifiability.diagnose`);

and, where the estimates were flown on held-back records, which method predicted them better.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import FlightIDError
from ..base import axis_diagnostics
from ..estimators.output_information import dominant_warning
from .axes import report_axis_of
from .formatting import fmt_std, fmt_value
from .markdown import Section, Table

#: Lag-1 autocorrelation of residuals above which they count as strongly coloured.
COLOURED_LAG1 = 0.5
#: Normalised innovation squared (variance over its prediction) above which the filter's
#: model misses process noise or dynamics.
INNOVATION_RATIO = 1.25
#: Variance inflation of a regressor above which its derivative trades with others.
HIGH_VIF = 10.0
#: |correlation| of two regressors above which their derivatives trade.
HIGH_REGRESSOR_CORRELATION = 0.8
#: Rows of the disagreement table shown (the largest ratios; the rest counted).
MAX_ROWS = 30


def disagreements(labels, estimates) -> list[dict]:
    """Every parameter two estimates both give with a std, where |a - b| > sqrt(sa² + sb²)."""
    out = []
    for i in range(len(estimates)):
        for j in range(i + 1, len(estimates)):
            a, b = estimates[i], estimates[j]
            for p in a.parameters:
                if p not in b.parameters or p.endswith("_0"):
                    continue
                va, vb, sa, sb = usable_value(a, p), usable_value(b, p), usable_std(a, p), usable_std(b, p)
                if None in (va, vb, sa, sb):
                    continue
                comb = math.hypot(sa, sb)
                if comb > 0 and abs(va - vb) > comb:
                    out.append({"parameter": p, "a": labels[i], "b": labels[j], "value_a": va, "value_b": vb,
                                "std_a": sa, "std_b": sb, "ratio": abs(va - vb) / comb})
    return sorted(out, key=lambda d: -d["ratio"])


def usable_value(est, p) -> float | None:
    """The parameter's value where it is a finite number the data determine (else None)."""
    v = est.parameters[p].get("value")
    ok = isinstance(v, (int, float)) and math.isfinite(v) and est.parameters[p].get("identifiable", True)
    return float(v) if ok else None


def usable_std(est, p) -> float | None:
    """The parameter's std where it is a finite positive number (else None)."""
    s = est.parameters[p].get("std")
    return float(s) if isinstance(s, (int, float)) and math.isfinite(s) and s > 0 else None


def residual_colour(label: str, est) -> list[str]:
    """A line on the estimate's most coloured residual (coefficient fit, output fit)."""
    worst = []
    for coef, f in (est.fit or {}).items():
        if isinstance(f, dict) and isinstance(f.get("lag1_autocorrelation"), (int, float)):
            worst.append((f["lag1_autocorrelation"], f.get("durbin_watson"), f"the {coef} fit"))
    for part in _axis_parts(est):
        for o, f in (part.get("outputs_fit") or {}).items():
            if isinstance(f, dict) and isinstance(f.get("lag1_autocorrelation"), (int, float)):
                worst.append((f["lag1_autocorrelation"], f.get("durbin_watson"), f"output {o}"))
    worst = [w for w in worst if math.isfinite(w[0])]
    if not worst:
        return []
    rho, dw, where = max(worst, key=lambda w: w[0])
    if rho <= COLOURED_LAG1:
        return [f"{label}: residuals close to white (lag-1 autocorrelation at most {rho:.2f}, {where})."]
    factor = math.sqrt((1 + rho) / max(1 - rho, 1e-6))
    dw_text = f", Durbin-Watson {dw:.3f}" if isinstance(dw, (int, float)) and math.isfinite(dw) else ""
    return [f"{label}: coloured residuals (lag-1 autocorrelation {rho:.3f}{dw_text}, {where}): model-structure "
            f"error or process noise the model does not hold; a std that assumes white residuals is too small "
            f"by about {factor:.0f}x there."]


def dominant_output_lines(label: str, est) -> list[str]:
    """A line per output the estimate's rule marked as outweighing the others
    (:mod:`flightid.estimators.output_information`), with the refit without it."""
    lines = []
    for part in _axis_parts(est):
        fit = part.get("outputs_fit") or {}
        for o in part.get("dominant_outputs") or []:
            if isinstance(fit.get(o), dict) and isinstance(fit[o].get("information_share"), (int, float)):
                lines.append(f"{label}: {dominant_warning(o, fit)}.")
    return lines


def _axis_parts(est) -> list[dict]:
    d = est.diagnostics or {}
    return [axis_diagnostics(d, a) for a in (d.get("axes") or ["lateral"])]


def innovation_lines(recon) -> list[str]:
    """The reconstruction's innovations against their predicted variance, and its delays."""
    if recon is None:
        return []
    lines = []
    inn = (recon.diagnostics or {}).get("innovation") or {}
    ratio = inn.get("nis_ratio")
    if isinstance(ratio, (int, float)):
        chans = inn.get("channels") or {}
        worst = sorted(chans, key=lambda c: -chans[c].get("normalised_ms", 0))[:3]
        per = ", ".join(f"{c} {chans[c]['normalised_ms']:.2f} (lag-1 {chans[c].get('lag1', float('nan')):.2f})"
                        for c in worst)
        verdict = ("larger than predicted: process noise (turbulence) or dynamics the kinematic model "
                   "does not hold, which output error (no process noise) absorbs into its derivatives"
                   if ratio > INNOVATION_RATIO else "as predicted: no sign of process noise in the kinematics")
        lines.append(f"reconstruction: innovations {ratio:.2f} x their predicted variance ({per}): {verdict}.")
    lines += delay_lines(recon)
    return lines


def delay_lines(recon) -> list[str]:
    """The delays the likelihood chose (one line), naming those at the end of the search."""
    chosen, edge = [], []
    for ch, c in (getattr(recon, "delay_cost", None) or {}).items():
        d, cost = np.asarray(c.get("delay", []), float), np.asarray(c.get("cost", []), float)
        if len(d) < 2:
            continue
        value = recon.parameters.get(f"delay_{ch}", {}).get("value", d[int(np.argmin(cost))])
        chosen.append(f"{ch} {value:+.3f} s")
        if int(np.argmin(cost)) == len(d) - 1:
            edge.append(ch)
    if not chosen:
        return []
    tail = (f"; {', '.join(edge)} at the end of the search: a longer delay is preferred" if edge else "")
    return [f"delays the reconstruction's likelihood prefers: {', '.join(chosen)}{tail}."]


def collinearity_lines(cmp, parameters) -> list[str]:
    """For each disagreeing derivative: its regressor's variance inflation and strongest
    correlation among the regressors of its own coefficient's model (Cm has no alpha², CD has
    no q), in the records the estimates were fitted to; without those records, a line saying
    that this evidence is left out."""
    # deferred: the axis models load numba kernels, which a report without its records does not need
    from ..estimators import identifiability as ident
    from ..models.axis import AXIS_MODELS

    recs = [r for rs in cmp.est_records for r in rs]
    recs = [r for k, r in enumerate(recs) if all(r is not q for q in recs[:k])]
    if not recs:
        return ["regressor collinearity not examined: no record of these estimates is available "
                "(the report has the estimates alone)."] if parameters else []
    lines, fine, tables, diagnoses = [], [], {}, {}
    for p in parameters:
        axis, (coef, _, reg) = report_axis_of(p), p.partition("_")
        if axis is None or axis.name not in AXIS_MODELS:
            continue
        if axis.name not in tables:
            try:
                tables[axis.name] = AXIS_MODELS[axis.name].regressors(recs)
            except FlightIDError:  # records without the axis's channels: no line
                tables[axis.name] = None
        table = tables[axis.name]
        own = tuple(x for x in tuple(axis.models[coef]) + tuple(axis.optional.get(coef, ())) if table is not None
                    and x in table.columns)
        if reg not in own or len(own) < 2:
            continue
        if own not in diagnoses:
            diagnoses[own] = ident.diagnose(table[list(own)], derived=AXIS_MODELS[axis.name].derived)
        diag = diagnoses[own]
        corr = diag.correlation[reg].drop(reg)
        other = corr.abs().idxmax()
        vif = float(diag.variance_inflation.get(reg, float("nan")))
        if vif > HIGH_VIF or abs(corr[other]) > HIGH_REGRESSOR_CORRELATION:
            lines.append(f"{p}: regressor {reg} correlates {corr[other]:+.2f} with {other} in the {coef} model "
                         f"(variance inflation {vif:.1f}): {p} trades with {coef}_{other}, a direction the "
                         "methods weigh differently")
        else:
            fine.append(f"{p} {vif:.1f}")
    if fine:
        lines.append(f"no collinearity behind {'the others' if lines else 'them'}: variance inflation of the "
                     f"regressors in their own coefficients' models {', '.join(dict.fromkeys(fine))} (above "
                     f"{HIGH_VIF:g} would be).")
    return lines


def disagreement_section(cmp) -> Section:
    sec = Section("Method disagreement")
    rows = disagreements(cmp.labels, cmp.estimates)
    dominant = [x for lab, est in zip(cmp.labels, cmp.estimates) for x in dominant_output_lines(lab, est)]
    if not rows:
        sec.add("No two methods differ by more than their combined std on any derivative.")
        if dominant:
            sec.add("Yet a method's stds may rest on one output:")
            sec.add(dominant)
        return sec
    score = cmp.validation.method_score() if cmp.validation is not None else {}
    sec.add(f"{len(rows)} derivative estimate(s) where two methods differ by more than their combined std "
            "(sqrt(std_a² + std_b²)), the largest first" + (", with each method's mean Theil U on the "
                                                             "held-back records (lower predicts better):"
                                                             if score else ":"))
    head = ["parameter", "method a", "method b", "difference / combined std"] + (["validation U a / b"] if score else [])
    table = []
    for r in rows:
        row = [r["parameter"], f"{r['a']} {fmt_value(r['value_a'])} ({fmt_std(r['std_a'])})",
               f"{r['b']} {fmt_value(r['value_b'])} ({fmt_std(r['std_b'])})", f"{r['ratio']:.1f}"]
        if score:
            ua, ub = score.get(r["a"]), score.get(r["b"])
            row.append("–" if ua is None or ub is None else
                       f"{ua:.3f} / {ub:.3f} ({r['a'] if ua < ub else r['b']} better)")
        table.append(row)
    more = [f"{len(table) - MAX_ROWS} more with smaller ratios not shown."] if len(table) > MAX_ROWS else []
    sec.add(Table(head, table[:MAX_ROWS], more))
    causes = dominant + [x for lab, est in zip(cmp.labels, cmp.estimates) for x in residual_colour(lab, est)]
    causes += innovation_lines(cmp.reconstruction)
    causes += collinearity_lines(cmp, list(dict.fromkeys(r["parameter"] for r in rows)))
    if causes:
        sec.add("What the data say about the causes:")
        sec.add(causes)
    return sec
