"""The proof of match's report and command: :func:`proof_of_match` (the Python API: the
comparison of :func:`flightid.proof.match` and, given an output folder, its files) and
``flightid proof-of-match`` (:func:`proof_of_match_cli`).

Files: ``proof.md`` and ``proof.html`` (a pass/fail table per test with the margin, every
criterion's record and model values, the reason a test is not supported or where a failed one
fails, the Dutch-roll and short-period frequency and damping of model and record, Theil's U
per channel, overlay plots per channel with the tolerance band), ``proof.csv`` (one row per
record and test) and the figures as PNG."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..errors import FlightIDError
from ..proof import ProofResult, match
from ..proof.part60 import REFERENCE, TESTS
from ..records import atomic_write, check_writable
from ..units import G0
from . import figures as F
from .formatting import slug
from .html import to_html
from .markdown import Document, Figure, Section, Table, to_markdown

#: The files beside the figures.
PROOF_FILES = ("proof.md", "proof.html", "proof.csv")
#: Channels of each record's overlay figure: the lateral and the longitudinal motion.
PLOT_CHANNELS = ("p", "r", "beta", "phi", "ay", "q", "theta", "nz", "V", "alpha")
#: The channels with a time-history tolerance, and the test whose band they show.
BANDED = {"p": "roll_response", "phi": "spiral", "theta": "short_period", "q": "short_period",
          "nz": "short_period"}


def proof_of_match(model, records, output_dir=None, segments: float | None = None, force: bool = False,
                   figures: bool = True) -> ProofResult:
    """Fly each record's inputs open loop in the JSBSim model at ``model`` (a JSBSim root with
    ``aircraft/NAME/NAME.xml``, or the aircraft folder) and judge the match by the Part 60
    tests each record supports; ``segments``: seconds per re-trimmed segment (None: one
    flight). With ``output_dir`` the report is written there (checked writable first, not
    replaced without ``force``); its files are the result's ``files``."""
    out = Path(output_dir) if output_dir is not None else None
    if out is not None:
        if out.exists() and not out.is_dir():
            raise FlightIDError(f"output {out} exists and is not a folder")
        check_writable([out / f for f in PROOF_FILES], force)
    result = match(model, records, segments)
    if out is not None:
        result.files = write_proof(result, out, force, figures)
    return result


def _fmt(x, scale: float = 1.0, fmt: str = ".3g") -> str:
    return "–" if x is None or not math.isfinite(x) else format(x * scale, fmt)


def _verdict(r) -> str:
    return "not supported" if not r.supported else ("PASS" if r.passed else "FAIL")


def summary_table(result: ProofResult) -> Table:
    """Per record a row, per test its verdict and margin."""
    header = ["record"] + [TESTS[t]["title"] for t in TESTS]
    rows = []
    for lab, results in result.tests.items():
        by = {r.test: r for r in results}
        rows.append([lab] + [f"{_verdict(by[t])} ({by[t].margin:+.2f})" if by[t].supported else _verdict(by[t])
                             for t in TESTS])
    return Table(header, rows, [f"Tests and tolerances of {REFERENCE}; margin = 1 - error/tolerance of the "
                                "test's worst criterion (0 at the tolerance, negative: failed; an 'or' takes "
                                "the better alternative)."])


def criteria_table(results: list) -> Table:
    """Every criterion of every supported test of one record."""
    header = ["test", "quantity", "record", "model", "error", "tolerance", "margin", "within"]
    rows = []
    for r in results:
        if not r.supported:
            rows.append([r.title, "–", "–", "–", "–", "–", "–", f"not supported: {r.reason}"])
            continue
        for g in r.groups:
            for c in g:
                unit = f" {c.unit}" if c.unit else ""
                rows.append([r.title, c.quantity, _fmt(c.record, c.scale) + unit, _fmt(c.model, c.scale) + unit,
                             _fmt(c.error, c.scale) + unit, f"{_fmt(c.tolerance, c.scale)}{unit} ({c.tolerance_text})",
                             _fmt(c.margin, 1, "+.2f"), "yes" if c.passed else "no"])
    return Table(header, rows, ["Time histories: record = the record's peak excursion in the test's window, "
                                "error = the largest difference (at the time given in a failure's explanation)."])


def modes_table(modes: dict) -> Table:
    """Period, natural frequency, damping ratio and time to half amplitude of each mode."""
    header = ["mode", "of", "period [s]", "ω_n [rad/s]", "ζ", "T½ [s]", "R²", "window [s]"]
    rows = []
    for mode, m in modes.items():
        if m["window"] is None:
            rows.append([mode, "–", "–", "–", "–", "–", "–", f"none: {m['reason']}"])
            continue
        for who in ("record", "model"):
            o = m[who]
            w = f"{m['window'][0]:.1f}-{m['window'][1]:.1f}"
            if o is None:
                rows.append([mode, who, "–", "–", "–", "–", "–", w])
                continue
            rows.append([mode, who, _fmt(o.period), _fmt(o.omega_n), _fmt(o.damping_ratio), _fmt(o.time_to_half),
                         _fmt(o.r2, 1, ".3f"), w + ("" if o.supported else f" ({o.reason})")])
    return Table(header, rows, ["From a damped sinusoid fitted to the free response after the input "
                                "(sideslip for the Dutch roll, pitch rate for the short period); T½ < 0: time to "
                                "double amplitude."])


def theil_table(theil: dict) -> Table:
    chans = list(next(iter(theil.values()), {}))
    rows = [[lab] + [_fmt(u.get(c), 1, ".3f") for c in chans] for lab, u in theil.items()]
    return Table(["record"] + chans, rows, ["Theil's U of the deviations from the record's initial values "
                                            "(0 a perfect match, 1 none)."])


def _series(rec, ch: str) -> np.ndarray | None:
    if ch == "nz":
        return -rec["az"] / G0 if rec.has("az") else None
    return rec[ch] if rec.has(ch) else None


def overlay_figure(result: ProofResult, k: int):
    """Per channel the record, the model and, over a test's window, the record +- the tolerance."""
    rec, sim, lab = result.records[k], result.playbacks[k].record, result.labels[k]
    by = {r.test: r for r in result.tests[lab]}
    panels = {}
    for ch in PLOT_CHANNELS:
        z, y = _series(rec, ch), _series(sim, ch)
        if z is None or y is None or np.ptp(z) == 0:
            continue
        band = None
        test = by.get(BANDED.get(ch, ""))
        if test is not None and test.supported:
            tol = next(c for g in test.groups for c in g if c.quantity == ch)
            band = (test.window, tol.tolerance)
        panels[ch] = (z, y, band)
    return F.tolerance_figure(rec.t, panels, f"{lab}: record and model ({result.playbacks[k].mode})")


def proof_document(result: ProofResult, figures: bool = True) -> Document:
    """The report as a :class:`Document`."""
    doc = Document("flightid proof of match")
    doc.intro.append(f"Model {result.model} flown open loop through the measured control inputs of "
                     f"{', '.join(result.labels)}: {result.playbacks[0].mode if result.playbacks else ''}. "
                     f"Verdict: {'every supported test within its tolerances' if result.passed else 'not matched'}.")
    doc.sections.append(Section("Summary").add(summary_table(result)))
    for k, lab in enumerate(result.labels):
        sec = Section(f"Record {lab}")
        sec.add(criteria_table(result.tests[lab]))
        failed = [f"{r.title}: {r.explanation()}" for r in result.tests[lab] if r.supported and not r.passed]
        if failed:
            sec.add(failed)
        sec.add(modes_table(result.modes[lab]))
        if figures:
            sec.add(Figure(slug(f"proof_{lab}.png"), F.png_bytes(overlay_figure(result, k)),
                           f"{lab}: record against the model; grey: the record +- the Part 60 tolerance over the "
                           "test's window."))
        doc.sections.append(sec)
    doc.sections.append(Section("Theil's U").add(theil_table(result.theil)))
    return doc


def write_proof(result: ProofResult, output_dir, force: bool = False, figures: bool = True) -> list[Path]:
    """proof.md, proof.html, proof.csv and the figures into ``output_dir``, all or nothing."""
    out = Path(output_dir)
    doc = proof_document(result, figures)
    files = {out / f.name: f.png for f in doc.figures()}
    files[out / "proof.md"] = to_markdown(doc)
    files[out / "proof.html"] = to_html(doc)
    files[out / "proof.csv"] = result.table.to_csv(index=False, float_format="%.6g", lineterminator="\n")
    check_writable(list(files), force)
    atomic_write(files, force=force)
    return list(files)


def proof_of_match_cli(args) -> None:
    """``flightid proof-of-match MODEL_DIR RECORD... -o DIR [--segments S] [--force]``."""
    result = proof_of_match(args.model, args.records, args.output, segments=args.segments, force=args.force)
    print(result.summary())
    print(f"{'matched' if result.passed else 'not matched'}: {result.playbacks[0].mode}; "
          f"{result.timing_s:.2f} s; wrote {Path(args.output) / 'proof.md'}, proof.html, proof.csv and "
          f"{len(result.files) - len(PROOF_FILES)} figures")


__all__ = ["PROOF_FILES", "proof_of_match", "proof_of_match_cli", "write_proof"]
