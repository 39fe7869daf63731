"""The stepwise-regression report: per coefficient the steps, the kept model, its collinearity.

``structure.md`` (markdown, :mod:`.markdown`) and ``model.toml`` (the kept structure as a
model file, :mod:`flightid.models.model_file`) in one folder, written together or not at
all; :func:`structure_cli` is ``flightid structure``.
"""

from __future__ import annotations

import math
from pathlib import Path

from ..errors import FlightIDError
from ..estimators.stepwise import StepwiseRegression, StructureResult
from ..records import atomic_write, check_writable, read_records
from .formatting import fmt_std, fmt_value
from .markdown import Document, Table, to_markdown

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


def structure_document(result: StructureResult) -> Document:
    o = result.options
    doc = Document(f"Stepwise regression, {result.axis} axis",
                   [f"Records: {', '.join(result.records)} ({result.samples} samples). Pool: {len(result.pool)} "
                    f"candidate terms; F to enter {o['f_in']:g}, F to remove {o['f_out']:g}; held in: "
                    f"{'the linear terms' if o['keep'] == 'linear' else ', '.join(o['keep']) or 'none'}. The model "
                    "kept is the one of minimum predicted squared error PSE = SSE/N + sigma_max² p/N "
                    "(sigma_max² the coefficient's variance about its mean). Stds: the wider of the plain and "
                    f"the coloured-residual corrected standard error. {result.seconds:.2f} s."])
    for coef, s in result.coefficients.items():
        sec = doc.section(coef)
        sec.add(f"Kept: {', '.join(s.terms) or 'the intercept only'}.")
        sec.add(steps_table(s))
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


def structure_cli(a) -> None:
    """``flightid structure RECORD... --axis A -o DIR``."""
    out = Path(a.output)
    check_writable([out / f for f in STRUCTURE_FILES], a.force)  # before the work
    if a.pool == "given" and not a.term:
        raise FlightIDError("--pool given needs at least one --term")
    est = StepwiseRegression(axis=a.axis, f_in=a.f_in, f_out=a.f_out, terms=a.term, pool=a.pool,
                             keep="linear" if a.keep is None else [x for x in a.keep.split(",") if x and x != "none"],
                             pse_variance=a.pse_variance, criterion=a.criterion, level=a.level)
    result = est.fit(read_records(a.records))
    write_structure(result, out, a.force)
    for coef, s in result.coefficients.items():
        print(f"{coef}: {', '.join(s.terms)}")
    print(f"wrote {out / 'structure.md'} and {out / 'model.toml'}")
