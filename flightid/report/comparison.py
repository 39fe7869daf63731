"""The comparison report in three steps: :func:`collect` what is compared, build one section per
question (:mod:`flightid.report.sections`), :func:`write` the files."""

from __future__ import annotations

import os
import sys
from dataclasses import dataclass, field
from pathlib import Path

import pandas as pd

from ..errors import FlightIDError
from ..records import FlightRecord, atomic_write, check_writable, load_estimates, method_key, read_estimate, unique_labels
from . import figures as F
from . import sections as S
from .axes import Axis, axis_tables, optional_regressors, report_axes
from .compute import unique, warning_lines
from ..records.condition import Condition, record_condition, reference_at_condition, truth_condition, truth_notes
from .html import to_html
from .inputs import RecordFinder, load_reference, load_truth
from .markdown import Document, Section, to_markdown
from .repeatability import repeatability_files
from .tables import format_table, parameter_table

#: The files of a report, beside its figures.
REPORT_FILES = ("report.md", "report.html", "parameters.csv", "summary.csv")


@dataclass
class ReportResult:
    """What :func:`compare` wrote, and the numbers behind it."""

    output_dir: Path
    markdown: Path
    html: Path
    table_csv: Path
    summary_csv: Path
    figures: list[Path]
    table: pd.DataFrame
    summary: pd.DataFrame
    labels: list[str]
    warnings: list[str] = field(default_factory=list)
    skipped: list[str] = field(default_factory=list)
    #: the reference as compared (a built-in table brought to the records' speed) and its label
    reference: dict | None = None
    reference_label: str | None = None


@dataclass
class Comparison:
    """Everything the sections draw on, collected once."""

    labels: list[str]
    estimates: list
    bases: list                      # each estimate file's folder (None for objects)
    est_records: list                # per estimate, the records it came from
    records: list                    # the records, each once, in first-seen order
    record_labels: list
    truth: dict | None
    truth_source: object
    reference: dict | None
    reference_label: str
    reference_source: object
    colour: dict
    conditions: list                 # of the records
    truth_conditions: list
    reference_condition: Condition | None
    condition_notes: list
    reconstruction: object = None    # the upstream reconstruction result
    measured: list | None = None     # the records the reconstruction was fitted to
    reconstructed: bool = False      # the records went through a reconstruction
    figures: bool = True
    notes: list = field(default_factory=list)     # earlier stages' warnings
    skipped: list = field(default_factory=list)   # what the report could not show
    table: pd.DataFrame | None = None
    axes: list = field(default_factory=list)      # the axes the estimates carry parameters of
    validation: object = None        # flightid.validation.ValidationResult on held-back records
    repeatability: pd.DataFrame | None = None    # flightid.report.repeatability's pair table
    _tables: dict = field(default_factory=dict)

    def tables(self, rec: FlightRecord, axis: Axis):
        """Regressors and measured coefficients of ``axis`` on ``rec``, computed once."""
        key = (id(rec), axis.name)
        if key not in self._tables:
            try:
                self._tables[key] = axis_tables(rec, axis, optional_regressors(self.estimates))
            except FlightIDError as exc:
                self._tables[key] = exc
        got = self._tables[key]
        if isinstance(got, FlightIDError):
            raise got
        return got

    @property
    def base(self) -> dict | None:
        return self.truth if self.truth is not None else self.reference

    @property
    def base_label(self) -> str:
        return "truth" if self.truth is not None else self.reference_label

    def attempt(self, what: str, func):
        """Draw one figure; a failure skips it with a note instead of losing the report."""
        try:
            return func()
        except FlightIDError as exc:
            self.skipped.append(f"{what} not drawn: {exc}")
        except Exception as exc:  # noqa: BLE001 - an internal failure must not cost the whole report
            if os.environ.get("FLIGHTID_DEBUG"):
                raise
            self.skipped.append(f"{what} not drawn (internal error {type(exc).__name__}: {' '.join(str(exc).split())})")
        return None

    def users(self, rec: FlightRecord) -> list[tuple[str, object]]:
        """(label, estimate) of the methods estimated from ``rec``."""
        return [(lab, est) for lab, est, recs in zip(self.labels, self.estimates, self.est_records)
                if any(r is rec for r in recs)]


def _was_reconstructed(reconstruction, records) -> bool:
    return reconstruction is not None or any(isinstance(r.meta.get("reconstruction"), dict) for r in records)


def collect(results, truth=None, reference=None, records=None, reconstruction=None, measured=None,
            labels=None, notes=None, figures=True, reference_label=None) -> Comparison:
    """Read and check every input; find the records; bring the reference to their condition."""
    labs, ests, bases = load_estimates(results, labels)
    finder = RecordFinder(records)
    est_records = [finder.for_estimate(e, b) for e, b in zip(ests, bases)]
    uniq: list[FlightRecord] = []
    for recs in est_records:
        uniq += [r for r in recs if all(r is not u for u in uniq)]
    rec_labels = unique_labels(r.name for r in uniq)
    conditions = [record_condition(r, f"record {n}") for r, n in zip(uniq, rec_labels)]
    truth_v = load_truth(truth)
    truth_conds = [c for c in (truth_condition(r) for r in uniq) if c is not None] if truth_v is not None else []
    ref_v, ref_label = load_reference(reference)
    aircraft = {str(r.meta.get("aircraft", {}).get("name", "")).lower() for r in uniq
                if isinstance(r.meta.get("aircraft"), dict)} - {""}
    ref_used, interpolated_label, ref_cond, cond_notes = reference_at_condition(ref_v, ref_label, conditions, aircraft)
    if ref_used is not ref_v:
        ref_label = interpolated_label  # a label naming the table's own speed would now be wrong
    else:
        ref_label = reference_label or ref_label
    cmp = Comparison(labs, ests, bases, est_records, uniq, rec_labels, truth_v, truth, ref_used, ref_label,
                     reference, F.colours(labs, [method_key(e) for e in ests]), conditions, truth_conds, ref_cond,
                     (truth_notes(uniq, conditions) if truth_v is not None else []) + cond_notes,
                     reconstruction, measured,
                     _was_reconstructed(reconstruction, uniq), figures, list(notes or []))
    cmp.skipped += finder.notes
    cmp.table = parameter_table(ests, truth_v, ref_used, labs)
    cmp.axes = report_axes(ests)
    return cmp


def compare(results, truth=None, reference=None, *, reconstruction=None, measured=None, records=None,
            output_dir: str | Path = "flightid-report", force: bool = False, title: str | None = None,
            notes: list[str] | None = None, description: list[str] | None = None, figures: bool = True,
            reference_label: str | None = None, sections: list[Section] | None = None,
            labels: list[str] | None = None, validation=None,
            repeatability: pd.DataFrame | None = None) -> ReportResult:
    """Write the comparison report of ``results`` into ``output_dir``.

    Parameters
    ----------
    results : ``{label: result}``, a result being an Estimate or an EST.json path (a list of
        results is labelled method[-mode]; ``labels`` then names them).
    truth : true values: a dict, a simulated FlightRecord, or its sidecar STEM.json.
    reference : reference values: an Estimate, a dict, or a JSON file (estimate format or
        name: value). A built-in ATTAS table is interpolated to the records' speed.
    reconstruction : the flight-path reconstruction the records went through: its warnings and
        its section (estimated sensor errors, beside the true ones of simulated records).
    measured : the records the reconstruction was fitted to (default: the corrected ones).
    records : FlightRecords (list or {name: record}) the estimates came from; records named
        by ``estimate.record`` that are not given are read from disk.
    force : replace an existing report (otherwise refuse, before any work).
    notes : warnings of earlier stages (``"[stage] text"``) to list in the report.
    description : paragraphs for the report's introduction (what was run).
    figures : draw the figures (False: tables and text only, much faster).
    reference_label : name of the reference values in the report.
    sections : extra report sections, after the parameters.
    validation : the estimates flown on held-back records (:func:`flightid.validation.validate`):
        its section, beside the method-disagreement diagnosis, and ``validation.csv``.
    repeatability : the pair table of estimates on single flights
        (:func:`flightid.report.repeatability.repeatability`, one method's, or ``method_tables``):
        the "Flight-to-flight repeatability" section, ``repeatability.csv``,
        ``repeatability_summary.csv`` and ``repeatability_split.csv``.
    """
    out = Path(output_dir)
    if out.exists() and not out.is_dir():
        raise FlightIDError(f"output {out} exists and is not a folder")
    if not force:  # before any work, and without creating the folder
        for p in (out / f for f in REPORT_FILES):
            if p.exists():
                raise FlightIDError(f"output {p} exists; use --force to replace it")
    cmp = collect(results, truth, reference, records, reconstruction, measured, labels, notes, figures,
                  reference_label)
    cmp.validation, cmp.repeatability = validation, repeatability
    doc, summary = S.build(cmp, title, description, sections)
    return write(out, doc, cmp, summary, force)


def write(out: Path, doc: Document, cmp: Comparison, summary: pd.DataFrame, force: bool) -> ReportResult:
    """Write the document, its figures and the two CSV tables in one go (all or nothing)."""
    md_path, html_path, csv_path, summary_path = (out / f for f in REPORT_FILES)
    figs = doc.figures()
    fig_paths = [out / f.name for f in figs]
    check_writable([md_path, html_path, csv_path, summary_path] + fig_paths, force)
    files = {f_path: f.png for f_path, f in zip(fig_paths, figs)}
    files[csv_path] = cmp.table.to_csv(float_format="%.6g", lineterminator="\n")
    files[summary_path] = summary.to_csv(float_format="%.6g", lineterminator="\n")
    if cmp.validation is not None:
        files[out / "validation.csv"] = cmp.validation.table.to_csv(index=False, float_format="%.6g",
                                                                    lineterminator="\n")
    if cmp.repeatability is not None:
        files.update(repeatability_files(cmp.repeatability, out))
    files[md_path] = to_markdown(doc)
    files[html_path] = to_html(doc)
    atomic_write(files, force=force)
    return ReportResult(out, md_path, html_path, csv_path, summary_path, fig_paths, cmp.table, summary, cmp.labels,
                        warning_lines(cmp), unique(cmp.skipped), cmp.reference,
                        cmp.reference_label if cmp.reference is not None else None)


def compare_cli(args) -> ReportResult:
    """``flightid compare``: args.estimates (paths), .truth, .reference, .output, .force."""
    result = compare(list(args.estimates), truth=args.truth, reference=args.reference, output_dir=args.output,
                     force=args.force)
    ests = [read_estimate(p) for p in args.estimates]
    print(format_table(ests, truth=load_truth(args.truth), reference=result.reference, labels=result.labels))
    if result.reference is not None:
        print(f"(reference: {result.reference_label})")
    for w in result.warnings:
        print(f"flightid: warning: {w}", file=sys.stderr)
    for n in result.skipped:
        print(f"note: {n}", file=sys.stderr)
    print(f"wrote {result.markdown}, {result.html} and {len(result.figures)} figures")
    return result

