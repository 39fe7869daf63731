"""Each output's share of output error's Fisher information, and the rule on an output that
outweighs the others.

The Fisher information of output error is the sum over the outputs k of S_k' R_k^-1 S_k (S_k the
sensitivities of output k, R_k its residual variance). An output measured far more cleanly than
the model fits the others (a good altimeter beside a model a little off) gets a tiny R_k and
with it nearly all the information: the stds and which derivatives count as identifiable then
rest on that one output, and its residual is the model's slow error integrated, not noise.
Strongly coloured residuals alone do not mark such an output (open-loop attitudes and
turbulence colour them too, the information spread over the outputs), nor does a large share
alone (the speed or height carries half of it on clean records): the rule takes both.

Rule: output error warns about an output that carries at least :data:`DOMINANT_SHARE` of the
Fisher information of the axis's derivatives (the mean over the free derivatives of its share of
each one's) while its residuals' lag-1 autocorrelation is at least :data:`DOMINANT_LAG1`, and
names the refit without it (``--outputs`` the others). The output is kept: without it the
values moved further from the truth on the records where the rule fires (docs/studies/output_information.md).
"""

from __future__ import annotations

import numpy as np

#: Mean share of the derivatives' Fisher information from which an output dominates the fit.
DOMINANT_SHARE = 0.75
#: Lag-1 autocorrelation of a dominant output's residuals from which they are the model's slow
#: error rather than noise.
DOMINANT_LAG1 = 0.9


def information_share(S: np.ndarray, R: np.ndarray, fnames: list[str], parameters, out_names) -> dict:
    """{output: {derivative: share}}: each output's share of each free derivative's Fisher
    information, the diagonal of its own part sum_t S_k' (R^-1 S)_k over that of S' R^-1 S (the
    shares of a derivative sum to 1 over the outputs; with a full R an output's part may be
    negative). ``S`` the sensitivities (samples, outputs, free parameters named ``fnames``), of
    which those in ``parameters`` are taken."""
    idx = [i for i, n in enumerate(fnames) if n in parameters]
    WS = np.einsum("ij,tjp->tip", np.linalg.inv(R), S[:, :, idx])
    part = np.einsum("tip,tip->ip", S[:, :, idx], WS)
    total = part.sum(axis=0)
    return {o: {fnames[i]: float(part[k, j] / total[j]) for j, i in enumerate(idx) if total[j] > 0}
            for k, o in enumerate(out_names)}


def dominant_outputs(outputs_fit: dict) -> list[str]:
    """The outputs of ``outputs_fit`` (per output its ``information_share`` and residual
    statistics) that the rule of the module docstring marks."""
    return [o for o, f in outputs_fit.items()
            if (f.get("information_share") or 0.0) >= DOMINANT_SHARE
            and (f.get("lag1_autocorrelation") or 0.0) >= DOMINANT_LAG1]


def dominant_output_warnings(diagnostics: dict, share: dict) -> list[str]:
    """Adds each output's mean information share to ``diagnostics["outputs_fit"]`` and the
    per-derivative shares as ``diagnostics["information_share"]``; marks the dominant outputs
    (``diagnostics["dominant_outputs"]``) and returns a warning for each."""
    fit = diagnostics["outputs_fit"]
    for o, f in fit.items():
        values = list((share.get(o) or {}).values())
        f["information_share"] = float(np.mean(values)) if values else None
    diagnostics["information_share"] = share
    marked = dominant_outputs(fit)
    if marked:
        diagnostics["dominant_outputs"] = marked
    return [dominant_warning(o, fit) for o in marked]


def dominant_warning(output: str, outputs_fit: dict) -> str:
    """The warning on one dominant output, naming the refit without it."""
    f, rest = outputs_fit[output], ",".join(o for o in outputs_fit if o != output)
    return (f"output {output} carries {f['information_share']:.0%} of the derivatives' Fisher information and its "
            f"residuals are coloured (lag-1 autocorrelation {f['lag1_autocorrelation']:.3f}): the model's slow "
            f"error on {output} outweighs every other output, so the stds and identifiability rest on it; "
            f"compare the fit without it (--outputs {rest})")
