"""The validation's report: its section (one table for every method, residual figures) and the
files of ``flightid validate`` (validation.md, validation.csv, validation_summary.csv, PNGs).
The numbers come from :func:`flightid.validation.validate`; :func:`validate_cli` is ``flightid validate``."""

from __future__ import annotations

import math
import sys
from pathlib import Path

from ..errors import FlightIDError
from ..records import atomic_write, check_writable, method_key
from ..validation import validate
from . import figures as F
from .formatting import slug
from .markdown import Document, Figure, Section, Table, to_markdown

#: The files of ``flightid validate`` beside its figures.
VALIDATION_FILES = ("validation.md", "validation.csv", "validation_summary.csv")
#: The per-segment table, written when ``--segments`` is given.
SEGMENT_FILE = "validation_segments.csv"


def _cell(x, fmt: str) -> str:
    return "–" if x is None or not math.isfinite(x) else format(x, fmt)


def validation_table(result) -> Table:
    """Per record, axis and output a row; per method its Theil U and R²; last, each method's mean."""
    labs = [lab for lab in result.labels if (result.table["method"] == lab).any()]
    header = ["record", "output"] + [f"{lab} {k}" for lab in labs for k in ("U", "R²")]
    rows = []
    for (rec, axis, out), grp in result.table.groupby(["record", "axis", "output"], sort=False):
        by = {r.method: r for r in grp.itertuples()}
        cells = []
        for lab in labs:
            r = by.get(lab)
            cells += [_cell(r.theil_u, ".3f"), _cell(r.R2, ".3f")] if r is not None else ["–", "–"]
        rows.append([rec, out] + cells)
    means = result.table.groupby("method", sort=False)[["theil_u", "R2"]].mean()
    rows.append(["mean", ""] + [c for lab in labs for c in (_cell(means.loc[lab, "theil_u"], ".3f"),
                                                                 _cell(means.loc[lab, "R2"], ".3f"))])
    notes = ["U: Theil's inequality coefficient (0 a perfect prediction, 1 none); R²: of the measured output "
             "by the model's. Every model flown from the record's measured initial state; only the output "
             "biases refit (validation.csv has them)."]
    return Table(header, rows, notes)


def segment_pivot(result):
    """Theil's U per method, record, axis and segment (rows) and output (columns)."""
    t = result.segment_table
    return t.pivot_table(index=["method", "record", "axis", "segment", "start", "end"], columns="output",
                         values="theil_u", sort=False)


def segment_table(result) -> Table:
    """Theil's U per segment (rows) and output (columns), each method and record."""
    p = segment_pivot(result)
    header = ["method", "record", "segment (s)"] + list(p.columns)
    rows = [[m, r, f"{a:g}-{b:g}"] + [_cell(x, ".3f") for x in vals]
            for (m, r, _, _, a, b), vals in zip(p.index, p.to_numpy())]
    return Table(header, rows, ["Each segment flown from the measured state at its start; the output biases "
                                "those of the whole record."])


def validation_section(result, colour: dict | None = None, figures: bool = True, title: str = "Validation") -> Section:
    """The validation table, its warnings, and per record and axis the outputs against every
    method's model with the residuals."""
    sec = Section(title)
    recs = ", ".join(result.record_labels)
    sec.add(f"Each identified model flown through the inputs of {recs}, records it was not fitted to "
            "(the output-error model of each axis with the method's derivatives).")
    sec.add(validation_table(result))
    if not result.segment_table.empty:
        sec.add(segment_table(result))
    score = result.method_score()
    if len(score) > 1:
        best = min(score, key=score.get)
        sec.add(f"Best prediction of the held-back data: {best} (mean U {score[best]:.3f}; "
                + ", ".join(f"{lab} {u:.3f}" for lab, u in score.items() if lab != best) + ").")
    if result.warnings:
        sec.add(list(result.warnings))
    if not figures:
        return sec
    colour = colour or F.colours(result.labels, [method_key(e) for e in result.estimates])
    for (rlab, axis), models in result.models.items():
        rec = result.records[result.record_labels.index(rlab)]
        measured = {c: rec[c] for c in next(iter(models.values()))}
        fig = F.output_fit_figure(rec.t, measured, models, colour, f"{rlab}: validation, {axis} outputs")
        name = f"validation_{rlab}.png" if axis == "lateral" else f"validation_{rlab}_{axis}.png"
        sec.add(Figure(slug(name), F.png_bytes(fig), f"{rlab}: measured {axis} outputs against each model "
                                                       "flown on them, and residuals."))
    return sec


def write_validation(result, output_dir, force: bool = False, figures: bool = True) -> list[Path]:
    """validation.md, the two CSV tables and the figures into ``output_dir``, all or nothing."""
    out = Path(output_dir)
    if out.exists() and not out.is_dir():
        raise FlightIDError(f"output {out} exists and is not a folder")
    doc = Document("flightid validation")
    doc.sections.append(validation_section(result, figures=figures))
    files = {out / f.name: f.png for f in doc.figures()}
    files[out / "validation.md"] = to_markdown(doc)
    files[out / "validation.csv"] = result.table.to_csv(index=False, float_format="%.6g", lineterminator="\n")
    files[out / "validation_summary.csv"] = result.summary.to_csv(index=False, float_format="%.6g",
                                                                  lineterminator="\n")
    if not result.segment_table.empty:
        files[out / SEGMENT_FILE] = result.segment_table.to_csv(index=False, float_format="%.6g", lineterminator="\n")
    check_writable(list(files), force)
    atomic_write(files, force=force)
    return list(files)


def segments_arg(text: str | None):
    """``--segments``: None, seconds per segment ("40"), or segment starts ("0,40,80")."""
    if text is None:
        return None
    try:
        values = [float(x) for x in str(text).split(",")]
    except ValueError:
        raise FlightIDError(f"--segments must be seconds or comma-separated starts in seconds, got {text!r}") from None
    return values if "," in str(text) else values[0]


def validate_cli(args) -> None:
    """``flightid validate EST.json ... RECORD.csv ... -o DIR``: .json files are estimates, the
    rest records."""
    ests = [p for p in args.files if Path(p).suffix.lower() == ".json"]
    recs = [p for p in args.files if Path(p).suffix.lower() != ".json"]
    if not ests:
        raise FlightIDError("no estimate given (EST.json files, then the records to validate on)")
    if not recs:
        raise FlightIDError("no record given to validate on (STEM.csv files after the estimates)")
    out = Path(args.output)
    if not args.force:  # before any work
        for f in VALIDATION_FILES + ((SEGMENT_FILE,) if args.segments is not None else ()):
            if (out / f).exists():
                raise FlightIDError(f"output {out / f} exists; use --force to replace it")
    result = validate(ests, recs, biases=args.biases, model=args.model, segments=segments_arg(args.segments))
    paths = write_validation(result, out, args.force)
    print(result.summary.to_string(index=False, float_format=lambda x: f"{x:.4f}"))
    if not result.segment_table.empty:
        print(segment_pivot(result).to_string(float_format=lambda x: f"{x:.4f}"))
    for w in result.warnings:
        print(f"flightid: warning: {w}", file=sys.stderr)
    extra = 0 if result.segment_table.empty else 1
    print(f"wrote {out / 'validation.md'}, validation.csv, validation_summary.csv"
          f"{', ' + SEGMENT_FILE if extra else ''} and {len(paths) - len(VALIDATION_FILES) - extra} figures")
