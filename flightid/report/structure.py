"""The structure report: per coefficient the steps (stepwise) or the ranking (orthogonal functions),
the kept model, its collinearity.

``structure.md`` (markdown, :mod:`.markdown`) and ``model.toml`` (the kept structure as a
model file, :mod:`flightid.models.model_file`) in one folder, written together or not at
all (``flightid structure``).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING

from ..errors import FlightIDError
from ..records import atomic_write, check_writable
from .formatting import fmt_std, fmt_value
from .markdown import Document, Table, to_markdown

if TYPE_CHECKING:  # the result's module imports scipy's FFT (its Fourier smoother): a run without [structure] need not
    from ..estimators.stepwise import StructureResult

#: The files of a structure report.
STRUCTURE_FILES = ("structure.md", "model.toml")


def _num(x, prec=4) -> str:
    return "–" if x is None or (isinstance(x, float) and not math.isfinite(x)) else f"{x:.{prec}g}"


def steps_table(s) -> Table:
    """The search of one coefficient step by step; the kept step marked."""
    rows = [[str(i), s_.action, s_.term or "–", _num(s_.F, 4), f"{s_.R2:.5f}", f"{s_.PSE:.4e}", str(len(s_.terms)),
             "**kept**" if i == s.chosen_step else ""] for i, s_ in enumerate(s.steps)]
    return Table(["step", "action", "term", "partial F", "R²", "PSE", "terms", ""], rows)


def model_table(s) -> Table:
    rows = [[name, fmt_value(p["value"]), fmt_std(p["std"]), fmt_std(p["plain_std"]),
             _num(s.vif.get(name.partition("_")[2]), 3)] for name, p in s.parameters.items()]
    return Table(["parameter", "value", "std", "plain std", "VIF"], rows,
                 [f"R² {s.fit['R2']:.5f}, residual std {s.fit['residual_std']:.3e}, {s.fit['n']} samples; "
                  f"condition number of the kept regressors' correlation matrix {s.condition_number:.3g}"])


def ranking_table(s) -> Table:
    """The orthogonal functions of one coefficient by their reduction of the residual; the
    last retained marked."""
    rows = [[str(r.rank), "start (held in)" if r.rank == 0 else r.term, str(r.position) if r.rank else "–",
             f"{100 * r.reduction:.4g} %", f"{r.R2:.5f}", f"{r.PSE:.4e}", "**kept**" if i == s.chosen_step else ""]
            for i, r in enumerate(s.steps)]
    d = s.details
    notes = [f"{d['functions']} orthogonal functions, largest |q_i'q_j| {d['orthogonality']:.1e}; the retained "
             f"ones decomposed into ordinary terms, of which dropped (below the rms threshold): "
             f"{', '.join(d['dropped']) or 'none'}"]
    return Table(["rank", "orthogonal function of", "generated", "reduction of SSE", "R²", "PSE", ""], rows, notes)


def _method_text(result: StructureResult) -> tuple[str, str]:
    """The report's title and the sentence saying how the model was chosen."""
    o = result.options
    if result.method == "mof":
        return ("Multivariate orthogonal functions",
                f"Candidates orthogonalised by Gram-Schmidt in the order {o['order']}, the orthogonal functions "
                "ranked by their reduction of the residual sum of squares, as many kept as minimise the predicted "
                "squared error PSE = SSE/N + sigma_max² p/N (sigma_max² the coefficient's variance about its mean), "
                f"decomposed into ordinary terms (dropped below {o['drop']:g} of the coefficient's std) and refitted.")
    return ("Stepwise regression",
            f"F to enter {o['f_in']:g}, F to remove {o['f_out']:g}. The model kept is the one of minimum predicted "
            "squared error PSE = SSE/N + sigma_max² p/N (sigma_max² the coefficient's variance about its mean).")


def _smoothing_text(result: StructureResult) -> str:
    """The sentence saying which measured channels were smoothed for the candidate terms, and
    the terms the exchange and the elimination on the measured channels replaced and dropped."""
    swaps = [f"{c} {was} by {now}" for c, s in result.coefficients.items()
             for was, now in s.details.get("exchanged", {}).items()]
    dropped = [f"{c} {t}" for c, s in result.coefficients.items() for t in s.details.get("eliminated", [])]
    exchanged = (f"Replaced by the exchange on the measured channels: {'; '.join(swaps)}. " if swaps else "") + \
        (f"Dropped by the elimination on the measured channels: {', '.join(dropped)}. " if dropped else "")
    if not result.smoothed:
        return "No channel smoothed for the candidate terms. " + exchanged
    how = "global Fourier smoother" if str(result.options.get("smoothing", "")).startswith("fourier") else "Savitzky-Golay"
    return (f"Smoothed for the candidate terms ({how}, the coefficients as measured): "
            + "; ".join(f"{rec}: {', '.join(chans)}" for rec, chans in result.smoothed.items()) + ". " + exchanged)


def structure_document(result: StructureResult) -> Document:
    o = result.options
    title, how = _method_text(result)
    doc = Document(f"{title}, {result.axis} axis",
                   [f"Records: {', '.join(result.records)} ({result.samples} samples). Pool: {len(result.pool)} "
                    f"candidate terms; held in: "
                    f"{'the linear terms' if o['keep'] == 'linear' else ', '.join(o['keep']) or 'none'}. {how} "
                    "Stds: the wider of the plain and the coloured-residual corrected standard error. "
                    f"{_smoothing_text(result)}{result.seconds:.2f} s."])
    table = ranking_table if result.method == "mof" else steps_table
    for coef, s in result.coefficients.items():
        sec = doc.section(coef)
        sec.add(f"Kept: {', '.join(s.terms) or 'the intercept only'}.")
        sec.add(table(s))
        sec.add(model_table(s))
        if s.excluded:
            sec.add([f"{t}: {why}" for t, why in s.excluded.items()])
    doc.section("Model file").add("```toml\n" + result.model.to_toml() + "```")
    return doc


def write_structure(result: StructureResult, output_dir, force: bool = False) -> dict:
    """Write structure.md and model.toml into ``output_dir``; {name: path}."""
    out = Path(output_dir)
    paths = {f: out / f for f in STRUCTURE_FILES}
    check_writable(paths.values(), force)
    atomic_write({paths["structure.md"]: to_markdown(structure_document(result)),
                  paths["model.toml"]: result.model.to_toml()}, force=force)
    return paths
