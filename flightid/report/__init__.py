"""Comparison reports: which derivatives, how good, by which method, and does the model fly.

:func:`compare` takes estimates (objects or EST.json files), optionally the truth (a
simulation's sidecar) or reference values, finds each estimate's record through
``estimate.record``, and writes into one folder:

- ``report.md`` and a self-contained ``report.html`` (figures embedded as base64 PNG);
- ``parameters.csv`` (the parameter table, numeric) and ``summary.csv`` (one row per method);
- the figures as PNG: parameter overview, input time histories with the identifiability
  diagnosis, measured against model total coefficients, the output-error fit with
  residuals, and the Delta method's per-point histograms.

What cannot be drawn (no record, no per-point estimates, a method's module not installed) is
skipped with a note; every warning of every stage is listed in the report.
"""

from __future__ import annotations

import datetime as _dt
import os
import re
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from ..coefficients import coefficient_table, regressor_table, stacked_tables
from ..errors import FlightIDError
from ..estimators.identifiability import diagnose
from ..records import COEFFICIENTS, PARAMETERS, REGRESSORS, Estimate, FlightRecord, atomic_write, check_writable, read_json
from . import figures as F
from .html import to_html
from .markdown import Document, Figure, Section, Table, to_markdown
from .tables import RELATIVE_ERROR_FLOOR, format_table, method_labels, parameter_table, reference_values, report_rows

__all__ = ["ReportResult", "compare", "compare_cli", "format_table", "parameter_table", "model_coefficients",
           "load_truth", "load_reference"]

#: Outputs of the output-error model drawn in the fit figure, in this order.
OUTPUT_CHANNELS = ("beta", "p", "r", "phi", "ay", "pdot", "rdot")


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


# ---- inputs ------------------------------------------------------------------------------
def load_truth(truth) -> dict[str, float] | None:
    """True values from a dict, a FlightRecord, or a record sidecar / csv path (its ``truth``)."""
    if truth is None:
        return None
    if isinstance(truth, FlightRecord):
        if "truth" not in truth.meta:
            raise FlightIDError(f"record {truth.name} has no 'truth' section (only simulations have one)")
        return reference_values(truth.meta["truth"])
    if isinstance(truth, dict):
        return reference_values(truth)
    path = Path(truth)
    if path.suffix.lower() == ".csv" or path.suffix == "":
        path = path.with_suffix(".json")
    if not path.exists():
        raise FlightIDError(f"truth file not found: {path}")
    data = read_json(path, "truth file")
    if isinstance(data, dict) and isinstance(data.get("truth"), dict):
        return reference_values(data["truth"])
    raise FlightIDError(f"{path}: no 'truth' section (give the sidecar STEM.json of a simulated record)")


def load_reference(reference) -> tuple[dict[str, float] | None, str]:
    """Reference values and their label from an Estimate, a dict, or a JSON file (estimate
    format, or a plain {name: value} object)."""
    if reference is None:
        return None, "reference"
    if isinstance(reference, Estimate):
        return reference_values(reference), reference.method
    if isinstance(reference, dict):
        if "parameters" in reference:
            est = Estimate.from_dict(reference, "reference")
            return reference_values(est), est.method
        return reference_values(reference), "reference"
    path = Path(reference)
    if not path.exists():
        raise FlightIDError(f"reference file not found: {path}")
    data = read_json(path, "reference file")
    if isinstance(data, dict) and "parameters" in data:
        est = Estimate.from_dict(data, str(path))
        return reference_values(est), est.method if est.method != "unknown" else path.stem
    if isinstance(data, dict) and all(isinstance(v, (int, float)) for v in data.values()):
        return reference_values(data), path.stem
    raise FlightIDError(f"{path}: not a reference (expected an estimate file or an object of name: value)")


def _load_estimates(estimates) -> list[tuple[Estimate, Path | None]]:
    if isinstance(estimates, (Estimate, str, os.PathLike)):
        estimates = [estimates]
    out = []
    for e in estimates:
        if isinstance(e, Estimate):
            out.append((e, None))
        else:
            out.append((Estimate.read(e), Path(e).resolve().parent))
    if not out:
        raise FlightIDError("no estimates to compare")
    return out


def _record_keys(est: Estimate) -> list[str]:
    rec = est.record
    if not rec:
        return []
    return [str(r) for r in (rec if isinstance(rec, (list, tuple)) else [rec]) if r]


class _RecordFinder:
    """Finds the records estimates name: among those given, else as files (as written, or
    relative to the estimate file's folder)."""

    def __init__(self, records):
        if records is None:
            records = []
        if isinstance(records, FlightRecord):
            records = [records]
        self.given = dict(records) if isinstance(records, dict) else {r.name: r for r in records}
        self.cache: dict[str, FlightRecord] = {}
        self.notes: list[str] = []

    def find(self, key: str, base: Path | None) -> FlightRecord | None:
        stem = Path(key).with_suffix("").name if Path(key).suffix.lower() in (".csv", ".json") else Path(key).name
        for name, rec in self.given.items():
            if key == name or stem == name or Path(name).name == stem:
                return rec
        candidates = [Path(key)]
        if base is not None:
            if not Path(key).is_absolute():
                candidates.append(base / key)
            # a run folder moved or opened from elsewhere: beside the estimate, or OUT/records/
            candidates += [base / Path(key).name, base.parent / "records" / Path(key).name]
        for c in candidates:
            c = c if c.suffix.lower() == ".csv" else c.with_name(c.name + ".csv")
            if c.exists():
                ck = str(c.resolve())
                if ck not in self.cache:
                    try:
                        self.cache[ck] = FlightRecord.read(c)
                    except FlightIDError as exc:
                        self.notes.append(f"record {c} could not be read ({exc}): its figures are skipped")
                        return None
                return self.cache[ck]
        self.notes.append(f"record '{key}' not found: its time-history figures are skipped")
        return None

    def for_estimate(self, est: Estimate, base: Path | None) -> list[FlightRecord]:
        keys = _record_keys(est)
        if not keys:
            return list(self.given.values())  # hand-written estimate: the records the caller gave
        found = [self.find(k, base) for k in keys]
        return [r for r in found if r is not None]


# ---- numbers -------------------------------------------------------------------------------
def model_coefficients(parameters: dict, regressors: pd.DataFrame) -> tuple[pd.DataFrame, list[str]]:
    """Cy, Cl, Cn of the linear model of CONVENTIONS.md with the given parameters on a
    regressor table; also the parameter names that were missing (taken as 0)."""
    values = reference_values(parameters)
    missing = []
    out = {}
    for c in COEFFICIENTS:
        names = [f"{c}_{x}" for x in ("0",) + REGRESSORS]
        if not any(n in values for n in names):
            continue  # the estimate says nothing about this coefficient
        y = np.full(len(regressors), values.get(f"{c}_0", 0.0))
        for x in REGRESSORS:
            n = f"{c}_{x}"
            if n not in values:
                missing.append(n)
                continue
            y = y + values[n] * regressors[x].to_numpy(dtype=float)
        out[c] = y
    return pd.DataFrame(out), missing


def _fit_r2(measured: np.ndarray, model: np.ndarray) -> float:
    res = measured - model
    tot = measured - measured.mean()
    ss_tot = float(tot @ tot)
    return 1.0 - float(res @ res) / ss_tot if ss_tot > 0 else float("nan")


def _slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", str(text)).strip("_") or "x"


def _warnings_of(est: Estimate) -> list[str]:
    d = est.diagnostics or {}
    out = list(d.get("warnings") or [])
    ident = d.get("identifiability")
    if isinstance(ident, dict):
        out += [w for w in ident.get("warnings") or [] if w not in out]
    return [str(w) for w in out]


def _record_warnings(rec: FlightRecord) -> list[str]:
    out = []
    for src in (rec.meta, rec.meta.get("reconstruction") if isinstance(rec.meta.get("reconstruction"), dict) else {}):
        w = src.get("warnings") if isinstance(src, dict) else None
        if isinstance(w, str):
            out.append(w)
        elif isinstance(w, (list, tuple)):
            out += [str(x) for x in w]
    return out


def _unique(items):
    seen, out = set(), []
    for i in items:
        if i not in seen:
            seen.add(i)
            out.append(i)
    return out


# ---- the report ------------------------------------------------------------------------------
def compare(estimates, truth=None, reference=None, records=None, output_dir: str | Path = "flightid-report",
            force: bool = False, labels: list[str] | None = None, title: str | None = None,
            notes: list[str] | None = None, description: list[str] | None = None,
            figures: bool = True, reference_label: str | None = None,
            sections: list[Section] | None = None) -> ReportResult:
    """Write the comparison report of ``estimates`` into ``output_dir``.

    Parameters
    ----------
    estimates : Estimate objects or EST.json paths.
    truth : true values: a dict, a simulated FlightRecord, or its sidecar STEM.json.
    reference : reference values: an Estimate, a dict, or a JSON file (estimate format or name: value).
    records : FlightRecords (list or {name: record}) the estimates came from; records named
        by ``estimate.record`` that are not given are read from disk.
    force : replace an existing report (otherwise refuse, before any work).
    labels : column label per estimate (default method[-mode]).
    notes : warnings of earlier stages (simulation, reconstruction) to list in the report.
    description : paragraphs for the report's introduction (what was run).
    figures : draw the figures (False: tables and text only, much faster).
    reference_label : name of the reference values in the report (default: the reference
        estimate's method, or "reference").
    sections : extra report sections (e.g. the reconstruction's results), after the parameters.
    """
    out = Path(output_dir)
    if out.exists() and not out.is_dir():
        raise FlightIDError(f"output {out} exists and is not a folder")
    md_path, html_path = out / "report.md", out / "report.html"
    csv_path, summary_path = out / "parameters.csv", out / "summary.csv"
    check_writable([md_path, html_path, csv_path, summary_path], force)  # before any work

    loaded = _load_estimates(estimates)
    ests = [e for e, _ in loaded]
    labs = method_labels(ests, labels)
    truth_v = load_truth(truth)
    ref_v, ref_label = load_reference(reference)
    ref_label = reference_label or ref_label
    base_v, base_label = (truth_v, "truth") if truth_v is not None else (ref_v, ref_label)
    colour = F.colours(labs)
    finder = _RecordFinder(records)
    skipped: list[str] = []
    debug = bool(os.environ.get("FLIGHTID_DEBUG"))

    def attempt(what: str, func):
        """Draw one figure; a failure skips it with a note instead of losing the report."""
        try:
            return func()
        except FlightIDError as exc:
            skipped.append(f"{what} not drawn: {exc}")
        except Exception as exc:  # noqa: BLE001 - an internal failure must not cost the whole report
            if debug:
                raise
            skipped.append(f"{what} not drawn (internal error {type(exc).__name__}: {' '.join(str(exc).split())})")
        return None

    # Which records each estimate came from; records in first-seen order.
    est_records: list[list[FlightRecord]] = [finder.for_estimate(e, b) for e, b in loaded]
    uniq: list[FlightRecord] = []
    for recs in est_records:
        for r in recs:
            if all(r is not u for u in uniq):
                uniq.append(r)
    rec_labels = _unique_names([r.name for r in uniq])

    # ---- tables
    table = parameter_table(ests, truth_v, ref_v, labs)
    header, rows, table_notes = report_rows(ests, truth_v, ref_v, labs)
    summary_rows = []
    fit_by_label: dict[str, dict] = {lab: {} for lab in labs}
    model_notes: list[str] = []
    for lab, est, recs in zip(labs, ests, est_records):
        meas, model = [], []
        for rec in recs:
            try:
                X = regressor_table(rec)
                Y = coefficient_table(rec)
            except FlightIDError as exc:
                model_notes.append(f"{lab}: no model fit on record {rec.name} ({exc})")
                continue
            M, missing = model_coefficients(est.parameters, X)
            if missing:
                model_notes.append(f"{lab}: parameters {', '.join(missing)} missing from the estimate, taken as 0 "
                                   "in the model coefficients")
            meas.append(Y)
            model.append(M)
        if meas:
            Ym, Mm = pd.concat(meas, ignore_index=True), pd.concat(model, ignore_index=True)
            for c in COEFFICIENTS:
                if c in Mm:
                    fit_by_label[lab][c] = _fit_r2(Ym[c].to_numpy(), Mm[c].to_numpy())
        summary_rows.append(_summary_row(lab, est, recs, table, base_v, fit_by_label[lab]))
    summary = pd.DataFrame(summary_rows).set_index("method")

    # ---- document
    doc = Document(title or "flightid comparison report")
    doc.intro += list(description or [])
    doc.intro.append(_provenance(loaded, labs, truth, reference, ref_label, rec_labels, uniq))
    doc.intro.append(f"Generated by flightid {__import__('flightid').__version__} on "
                     f"{_dt.datetime.now(_dt.timezone.utc):%Y-%m-%d %H:%M} UTC.")

    sec = doc.section("Summary")
    sec.add(_summary_table(summary, base_v is not None, base_label))
    sec = doc.section("Parameter estimates")
    sec.add(Table(header, rows, table_notes))
    combos = _combination_lines(labs, ests, base_v, base_label)
    if combos:
        sec.add("Identifiable combinations (where single parameters are not):")
        sec.add(combos)
    fig = figures and attempt("parameter overview", lambda: F.parameter_figure(
        list(table.index), {lab: _entries(e) for lab, e in zip(labs, ests)}, base_v, base_label, colour))
    if fig:
        sec.add(Figure("parameters.png", F.png_bytes(fig),
                       "Each parameter on its own scale: estimates with ± 2 std bars (crosses: not identifiable)"
                       + (f"; dashed: {base_label}." if base_v else ".")))

    doc.sections += list(sections or [])
    warn_sec = doc.section("Warnings and notes")  # filled at the end, shown before the figures

    # ---- inputs and identifiability, per record
    sec = doc.section("Inputs and identifiability")
    if not uniq:
        sec.add("No record available: the input time histories and the identifiability diagnosis are not shown.")
    for rec, rname in zip(uniq, rec_labels):
        diag = attempt(f"identifiability diagnosis of record {rname}", lambda rec=rec: diagnose(regressor_table(rec)))
        if diag is None:
            continue
        sec.add(f"Record {rname} ({len(rec)} samples, t = {rec.t[0]:g}–{rec.t[-1]:g} s"
                + (f"; {rec.meta['source']}" if rec.meta.get("source") else "") + ").")
        sec.add(_diagnosis_lines(diag))
        ch = {c: rec[c] for c in ("da", "dr", "de", "beta", "p", "r") if rec.has(c)}
        fig = figures and attempt(f"inputs of record {rname}", lambda rec=rec, rname=rname, diag=diag, ch=ch: F.inputs_figure(
            rec.t, ch, diag.correlation, diag.condition_number, f"{rname}: inputs and response"))
        if fig:
            sec.add(Figure(f"inputs_{_slug(rname)}.png", F.png_bytes(fig),
                           f"{rname}: control inputs, response and regressor correlation."))
    joint_sets: dict[tuple, list[str]] = {}  # records analysed together -> the methods that did
    for lab, recs in zip(labs, est_records):
        if len(recs) > 1:
            joint_sets.setdefault(tuple(id(r) for r in recs), []).append(lab)
    for key, users in joint_sets.items():
        recs = [r for r in uniq if id(r) in key]
        d = attempt(f"joint diagnosis of records {', '.join(r.name for r in recs)}",
                    lambda recs=recs: diagnose(stacked_tables(recs)[0]))
        if d is not None:
            sec.add(f"{', '.join(users)} analysed {' and '.join(r.name for r in recs)} together: condition number "
                    f"{d.condition_number:.1f}" + ("; " + "; ".join(d.warnings) if d.warnings else "; no warnings."))

    # ---- total coefficients, per record
    sec = doc.section("Total coefficients: measured against model")
    sec.add("Measured: Cy, Cl, Cn from the record by eq. 3 of the paper (accelerations, rates and "
            "angular accelerations). Model: the linear model C = C_0 + C_β β + C_p ps/V + C_r rs/V "
            "+ C_δa δa + C_δr δr with each method's parameters on the record's regressors.")
    drawn = False
    for rec, rname in zip(uniq, rec_labels):
        users = [(lab, est) for lab, est, recs in zip(labs, ests, est_records) if any(r is rec for r in recs)]

        def draw_coef(rec=rec, rname=rname, users=users):
            X, Y = regressor_table(rec), coefficient_table(rec)
            models = {lab: model_coefficients(est.parameters, X)[0] for lab, est in users}
            return F.coefficient_figure(rec.t, Y, models, colour, f"{rname}: total coefficients")
        fig = figures and attempt(f"total coefficients of record {rname}", draw_coef)
        if fig:
            drawn = True
            sec.add(Figure(f"coefficients_{_slug(rname)}.png", F.png_bytes(fig),
                           f"{rname}: measured (eq. 3) against model total coefficients; rms of measured − model."))
    if not drawn:
        sec.add("Not drawn: " + ("figures were not asked for." if not figures else "no estimate's record is available."))

    # ---- output-error fit
    sec = doc.section("Output-error fit")
    oem = [(lab, est, recs) for lab, est, recs in zip(labs, ests, est_records) if str(est.method).startswith("oem")]
    if not oem:
        sec.add("No output-error estimate among the compared ones.")
    else:
        try:
            from ..estimators.output_error import simulate_outputs
        except ImportError as exc:
            simulate_outputs = None
            skipped.append(f"output-error fit not drawn: method oem not available in this installation ({exc})")
            sec.add("Not drawn: the output-error module is not available in this installation.")
        for rec, rname in zip(uniq, rec_labels) if simulate_outputs else ():
            users = [(lab, est) for lab, est, recs in oem if any(r is rec for r in recs)]
            if not users:
                continue

            def draw_fit(rec=rec, rname=rname, users=users):
                models = {}
                for lab, est in users:
                    df = simulate_outputs(est, rec)
                    models[lab] = {c: df[c].to_numpy(dtype=float) for c in OUTPUT_CHANNELS if c in df}
                measured = {c: rec[c] for c in OUTPUT_CHANNELS if rec.has(c) and any(c in m for m in models.values())}
                if not measured:
                    raise FlightIDError("the record has none of the model's outputs")
                stats = []
                for lab, m in models.items():
                    for c in measured:
                        if c in m:
                            res = measured[c] - m[c]
                            stats.append((lab, c, float(np.sqrt(np.mean(res ** 2))), _fit_r2(measured[c], m[c])))
                return measured, models, stats
            res = attempt(f"output-error fit on record {rname}", draw_fit)
            if res is None:
                continue
            measured, models, stats = res
            sec.add(Table(["method", "output", "rms residual", "unit", "R²"],
                          [[lab, c, f"{rms * F.CHANNEL_DISPLAY.get(c, ('', '', 1.0))[2]:.4g}",
                            F.CHANNEL_DISPLAY.get(c, ("", "SI", 1.0))[1], f"{r2:.4f}"] for lab, c, rms, r2 in stats]))
            fig = figures and attempt(f"output-error fit figure of record {rname}", lambda rec=rec, rname=rname, m=measured, mo=models:
                                      F.output_fit_figure(rec.t, m, mo, colour, f"{rname}: output-error fit"))
            if fig:
                sec.add(Figure(f"output_fit_{_slug(rname)}.png", F.png_bytes(fig),
                               f"{rname}: measured outputs against the output-error model, and residuals."))

    # ---- Delta method histograms
    sec = doc.section("Delta method: per-point estimates")
    deltas = [(lab, est) for lab, est in zip(labs, ests) if str(est.method).startswith("delta")]
    if not deltas:
        sec.add("No Delta-method estimate among the compared ones.")
    for lab, est in deltas:
        d = est.diagnostics or {}
        per_point, band = d.get("per_point"), d.get("trimmed_band") or {}
        if not isinstance(per_point, dict) or not per_point:
            msg = f"{lab}: histograms not drawn: the estimate carries no per-point estimates (diagnostics.per_point)"
            sec.add(msg + ".")
            skipped.append(msg)
            continue
        values = {n: e.get("value") for n, e in est.parameters.items()}
        for c in COEFFICIENTS if figures else ():
            if not any(n.startswith(c + "_") for n in per_point):
                continue
            fig = attempt(f"{lab} {c} histograms", lambda c=c: F.delta_histograms(
                c, per_point, band, values, base_v, base_label, f"{lab}: per-point estimates of the {c} derivatives"))
            if fig is not None:
                sec.add(Figure(f"delta_{_slug(lab)}_{c}.png", F.png_bytes(fig),
                               f"{lab}: per-point {c} estimates; shaded: the trimmed band whose mean is the estimate."))
        if d.get("local"):
            sec.add(f"{lab} also reports local derivatives (diagnostics.local) over {', '.join(map(str, d['local']))}.")

    # ---- warnings: every stage's, each text once with the stages that raised it
    raised: list[tuple[str | None, str]] = []
    for n in notes or []:
        m = re.match(r"^\[([^\]]+)\] (.*)$", str(n))
        raised.append((m.group(1), m.group(2)) if m else (None, str(n)))
    for rec, rname in zip(uniq, rec_labels):
        raised += [(f"record {rname}", w) for w in _record_warnings(rec)]
    for lab, est in zip(labs, ests):
        raised += [(lab, w) for w in _warnings_of(est)]
    by_text: dict[str, list[str]] = {}
    for src, text in raised:
        by_text.setdefault(text, [])
        if src and src not in by_text[text]:
            by_text[text].append(src)
    all_warnings = [(f"[{', '.join(srcs)}] " if srcs else "") + text for text, srcs in by_text.items()]
    report_notes = _unique(finder.notes + model_notes + skipped)
    if all_warnings:
        warn_sec.add(all_warnings)
    else:
        warn_sec.add("No stage raised a warning.")
    if report_notes:
        warn_sec.add("What this report could not show:")
        warn_sec.add(report_notes)

    # ---- write
    figs = doc.figures()
    fig_paths = [out / f.name for f in figs]
    check_writable([md_path, html_path, csv_path, summary_path] + fig_paths, force)
    files = {f_path: f.png for f_path, f in zip(fig_paths, figs)}
    files[csv_path] = table.to_csv(float_format="%.6g", lineterminator="\n")
    files[summary_path] = summary.to_csv(float_format="%.6g", lineterminator="\n")
    files[md_path] = to_markdown(doc)
    files[html_path] = to_html(doc)
    atomic_write(files)
    return ReportResult(out, md_path, html_path, csv_path, summary_path, fig_paths, table, summary, labs,
                        all_warnings, report_notes)


def _unique_names(names: list[str]) -> list[str]:
    out, seen = [], {}
    for n in names:
        seen[n] = seen.get(n, 0) + 1
        out.append(n if seen[n] == 1 else f"{n}#{seen[n]}")
    return out


def _entries(est: Estimate) -> dict:
    out = {}
    for n, e in est.parameters.items():
        v, s = e.get("value"), e.get("std")
        out[n] = (None if v is None else float(v), None if s is None else float(s), bool(e.get("identifiable", True)))
    return out


def _summary_row(lab, est, recs, table, base_v, fit) -> dict:
    d = est.diagnostics or {}
    row = {"method": lab, "records": ", ".join(r.name for r in recs) or "-"}
    for c in COEFFICIENTS:
        row[f"R2 {c}"] = fit.get(c)
    row["unidentifiable"] = int(sum(1 for e in est.parameters.values() if e.get("identifiable", True) is False))
    row["missing"] = int(sum(1 for p in PARAMETERS if p not in est.parameters))
    if base_v is not None:
        rel = table[f"{lab} error %"].dropna().abs() if f"{lab} error %" in table else pd.Series(dtype=float)
        row["median |error| %"] = float(rel.median()) if len(rel) else None
        err, std = table.get(f"{lab} error"), table.get(f"{lab} std")
        if err is not None and std is not None:
            ok = err.notna() & std.notna() & (std > 0)
            row["within 2 std"] = f"{int((err[ok].abs() <= 2 * std[ok]).sum())}/{int(ok.sum())}"
    row["time s"] = _timing(d)
    row["warnings"] = len(_warnings_of(est))
    return row


def _timing(diagnostics: dict) -> float | None:
    """The estimator's wall time from its diagnostics (timing_s, or timings/timing_s.total_s)."""
    for key in ("timing_s", "timings"):
        t = diagnostics.get(key)
        if isinstance(t, dict):
            t = t.get("total_s")
        if isinstance(t, (int, float)) and not isinstance(t, bool):
            return float(t)
    return None


def _summary_table(summary: pd.DataFrame, with_base: bool, base_label: str) -> Table:
    cols = ["records", "R2 Cy", "R2 Cl", "R2 Cn", "unidentifiable", "missing"]
    if with_base:
        cols += ["median |error| %", "within 2 std"]
    cols += ["time s", "warnings"]
    names = {"R2 Cy": "R² Cy", "R2 Cl": "R² Cl", "R2 Cn": "R² Cn", "missing": "not estimated",
             "median |error| %": f"median |error vs {base_label}| %", "within 2 std": f"|error vs {base_label}| ≤ 2 std"}
    rows = []
    for lab, r in summary.iterrows():
        cells = [lab]
        for c in cols:
            v = r.get(c)
            if v is None or (isinstance(v, float) and np.isnan(v)):
                cells.append("–")
            elif c.startswith("R2"):
                cells.append(f"{v:.4f}")
            elif c in ("median |error| %", "time s"):
                cells.append(f"{v:.2f}" if c == "time s" else f"{v:.1f}")
            else:
                cells.append(str(v))
        rows.append(cells)
    notes = ["R²: fit of the model total coefficients to the measured ones over the estimate's records "
             "(1 = perfect)."]
    if with_base:
        notes.append(f"median |error| % over the parameters whose |{base_label}| ≥ {RELATIVE_ERROR_FLOOR:g}.")
    return Table(["method"] + [names.get(c, c) for c in cols], rows, notes)


def _diagnosis_lines(diag) -> list[str]:
    C = diag.correlation
    lines = [f"condition number of the scaled regressors: {diag.condition_number:.1f}"]
    if "da" in C and "dr" in C:
        lines.append(f"correlation of aileron and rudder: {C.loc['da', 'dr']:+.3f}")
    pairs = []
    names = list(C.columns)
    for i, a in enumerate(names):
        for b in names[i + 1:]:
            pairs.append((abs(C.loc[a, b]), a, b, C.loc[a, b]))
    pairs.sort(reverse=True)
    if pairs:
        _, a, b, v = pairs[0]
        lines.append(f"most correlated regressors: {F.REGRESSOR_DISPLAY.get(a, a)} and "
                     f"{F.REGRESSOR_DISPLAY.get(b, b)} ({v:+.3f})")
    lines += [f"warning: {w}" for w in diag.warnings] or ["no identifiability warning: every input is excited "
                                                          "and no two regressors move together"]
    return lines


def _combination_lines(labs, ests, base_v, base_label) -> list[str]:
    out = []
    for lab, est in zip(labs, ests):
        for name, c in ((est.diagnostics or {}).get("combinations") or {}).items():
            if not isinstance(c, dict) or c.get("value") is None:
                continue
            std = f" ± {c['std']:.4f}" if c.get("std") is not None else ""
            line = f"{lab}: {name} = {c['value']:+.4f}{std}"
            if base_v:
                bv = _evaluate_combination(name, base_v)
                if bv is not None:
                    line += f" ({base_label} {bv:+.4f})"
            out.append(line)
    return out


def _evaluate_combination(label: str, values: dict) -> float | None:
    """Value of 'Cl_da + 0.95*Cl_dr' (the identifiability module's names) from a value table."""
    total = 0.0
    for term in label.split(" + "):
        k, _, name = term.rpartition("*")
        name = name.strip()
        if name not in values:
            return None
        try:
            total += (float(k) if k else 1.0) * values[name]
        except ValueError:
            return None
    return total


def _provenance(loaded, labs, truth, reference, ref_label, rec_labels, uniq) -> str:
    groups: dict[str, list[str]] = {}  # record files -> the methods estimated from them
    for (est, _), lab in zip(loaded, labs):
        keys = ", ".join(Path(k).name for k in _record_keys(est))
        groups.setdefault(keys, []).append(lab)
    parts = []
    for keys, users in groups.items():
        names = ", ".join(users)
        parts.append(f"{names} (from {keys})" if keys else names)
    text = "Compared: " + "; ".join(parts) + "."
    if truth is not None:
        where = f" in {Path(truth).name}" if isinstance(truth, (str, os.PathLike)) else " of the simulation"
        text += f" Against the true values{where}."
    if reference is not None:
        text += f" Reference: {ref_label}" + (f" ({Path(reference).name})" if isinstance(reference, (str, os.PathLike)) else "") + "."
    return text


def compare_cli(args) -> ReportResult:
    """``flightid compare``: args.estimates (paths), .truth, .reference, .output, .force."""
    result = compare(args.estimates, truth=args.truth, reference=args.reference, output_dir=args.output,
                     force=args.force)
    ests = [Estimate.read(p) for p in args.estimates]
    print(format_table(ests, truth=load_truth(args.truth), reference=load_reference(args.reference)[0],
                       labels=result.labels))
    for w in result.warnings:
        print(f"warning: {w}", file=sys.stderr)
    for n in result.skipped:
        print(f"note: {n}", file=sys.stderr)
    print(f"wrote {result.markdown}, {result.html} and {len(result.figures)} figures")
    return result
