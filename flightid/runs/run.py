"""``flightid run``: one data reduction carried out in this process, with its files and report.

Outputs go into one folder::

    OUT/records/NAME.csv + .json        records the estimators saw (corrected, if reconstructed)
    OUT/records/NAME_measured.csv       the same before the reconstruction
    OUT/estimates/LABEL.json            one estimate per method
    OUT/estimates/LABEL@RECORD.json     with [repeatability]: each method on each of its records alone
    OUT/report.md, report.html, *.png, parameters.csv, summary.csv   (flightid.report.comparison)
    OUT/validation.csv                  with [validation]: each model flown on the held-back records
    OUT/models/LABEL/                   with [proof_of_match]: each estimate exported as a JSBSim model
    OUT/proof/LABEL/proof.md, ...       its proof of match on the held-back records (flightid.report.proof)
    OUT/proof_of_match.csv              every method, record and Part 60 test: pass/fail, margin
    OUT/repeatability.csv, repeatability_summary.csv, repeatability_split.csv
                                        with [repeatability]: the flights' differences against
                                        their stds and what they are (flightid.report.repeatability)
    OUT/structure.md, model.toml        with [structure]: the model structure selected on the
                                        estimation records (flightid.report.structure); with its
                                        use = true (default) the methods that take a model file
                                        estimate that model.toml
    OUT/run.json                        the resolved configuration and the stage timings

Everything that can be judged before the work is judged first: the whole configuration
(:mod:`.config`), existing outputs, and, once the records are made (cheap), windows outside a
record and [repeatability] records that excite no axis in common. Only then do the
reconstruction and the estimators run.
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import pandas as pd

from ..errors import FlightIDError, construct
from ..estimators.frequency_domain import recursive_csv, recursive_path
from ..excitation import excited_axes
from ..records import (Estimate, FlightRecord, atomic_write, check_folder_writable, check_not_input, check_writable,
                       record_paths, to_json)
from ..report.repeatability import REPEATABILITY_FILES
from ..report.structure import STRUCTURE_FILES, write_structure
from ..report.tables import format_table
from .config import Config, Reduction, read_config, takes_model
from .reduce import collected_warnings, estimate_each, manoeuvre_kind, reconstruct, reduction_records

DEFAULT_OUTPUT = "flightid-run"


@dataclass
class RunResult:
    """Everything a run produced (the files are in ``output``)."""

    config: Config
    output: Path
    records: list[FlightRecord]                 # what the estimators saw
    measured: list[FlightRecord]                # before the reconstruction (all records)
    estimates: list[Estimate]
    labels: list[str]
    report: object                              # flightid.report.ReportResult
    reconstruction: object | None = None        # the reconstruction's result
    truth: dict | None = None
    warnings: list[str] = field(default_factory=list)
    timings: dict = field(default_factory=dict)
    #: with [repeatability]: {label: {record: Estimate}} and their pair table
    per_flight: dict | None = None
    repeatability: object | None = None          # pandas.DataFrame (flightid.report.repeatability)
    #: with [proof_of_match]: one row per method, record and Part 60 test (proof_of_match.csv)
    proof_of_match: object | None = None
    #: with [structure]: the selection's result (flightid.estimators.stepwise.StructureResult)
    structure: object | None = None


class _Stages:
    """A tqdm bar over the run's stages (stderr), with each stage's wall time."""

    def __init__(self, names: list[str], enabled: bool):
        self.timings: dict[str, float] = {}
        self.bar = None
        if enabled:
            from tqdm import tqdm  # deferred: tqdm is slow to import; only a progress bar needs it

            self.bar = tqdm(total=len(names), unit="stage", file=sys.stderr, dynamic_ncols=True,
                            bar_format="{desc:<34}{bar}| {n_fmt}/{total_fmt} [{elapsed}]")

    def __call__(self, name: str, func):
        if self.bar is not None:
            self.bar.set_description_str(name)
        t0 = time.perf_counter()
        try:
            return func()
        finally:
            self.timings[name] = time.perf_counter() - t0
            if self.bar is not None:
                self.bar.update(1)

    def close(self, finished: bool = True):
        if self.bar is not None:
            if finished:
                self.bar.set_description_str("done")
            self.bar.close()


def per_flight_label(label: str, record: str) -> str:
    """The name of a method's estimate on one record alone: ``LABEL@RECORD``."""
    return f"{label}@{record}"


def output_files(config: Config, out: Path) -> list[Path]:
    """The files a run writes whose names are known before it starts."""
    files = [out / n for n in ("report.md", "report.html", "parameters.csv", "summary.csv", "run.json")]
    files += [out / "validation.csv"] if config.validation else []
    files += [out / "proof_of_match.csv"] if config.proof_of_match else []
    files += [out / f for f in STRUCTURE_FILES] if config.structure else []
    files += [out / f for f in REPEATABILITY_FILES[1:]] if config.repeatability else []
    for name in config.single().record_names():
        files += list(record_paths(out / "records" / name))
        if config.reconstruction is not None:
            files += list(record_paths(out / "records" / f"{name}_measured"))
    files += [out / "estimates" / f"{m.label}.json" for m in config.methods]
    return files + [out / "estimates" / f"{per_flight_label(m.label, u)}.json"
                    for u in repeatability_units(config) for m in config.methods]


def repeatability_units(config: Config) -> list[str]:
    """The names of the [repeatability] estimates that may be made: each flight, each record."""
    names = (config.repeatability or {}).get("records", ())
    return list(dict.fromkeys([*config.single().flights(names), *names])) if names else []


def _refuse_existing(out: Path, paths, force: bool) -> None:
    """check_writable without creating folders: a run that fails its checks leaves nothing behind."""
    check_not_input([out, *paths])
    if out.exists() and not out.is_dir():
        raise FlightIDError(f"output {out} exists and is not a folder")
    check_folder_writable(out)
    if not force:
        for p in paths:
            if Path(p).exists():
                raise FlightIDError(f"output {p} exists; use --force to replace it")


def _record_files(rec: FlightRecord, stem: Path) -> dict:
    csv_path, json_path = record_paths(stem)
    cols = ["t"] + [c for c in rec.data.columns if c != "t"]
    return {csv_path: rec.data[cols].to_csv(index=False, float_format="%.12g", lineterminator="\n"),
            json_path: to_json(rec.meta)}


def common_truth(records: list[FlightRecord], warnings: list[str]) -> dict | None:
    """The records' true derivatives (the first record's, with a warning where they differ)."""
    truths = [r.meta.get("truth") for r in records]
    if not all(isinstance(t, dict) for t in truths):
        return None
    if any(t != truths[0] for t in truths[1:]):
        warnings.append(f"the records' true derivatives differ; the report compares against those of {records[0].name}")
    return truths[0]


def _write_outputs(out: Path, corrected, measured, est_records, estimates: dict, reconstructed: bool,
                   force: bool, per_flight: dict | None = None) -> None:
    """Records (corrected and measured), one estimate file per method and, with
    [repeatability], one per method and record alone, all at once."""
    files, rec_paths = {}, {}
    for rec, raw in zip(corrected, measured):
        files.update(_record_files(rec, out / "records" / rec.name))
        rec_paths[rec.name] = str(record_paths(out / "records" / rec.name)[0])
        if reconstructed:
            files.update(_record_files(raw, out / "records" / f"{raw.name}_measured"))
    paths = [rec_paths[r.name] for r in est_records]
    for label, est in estimates.items():
        files.update(_estimate_files(out, label, est, paths if len(paths) > 1 else paths[0]))
    for label, flights in (per_flight or {}).items():
        for name, est in flights.items():
            mine = [rec_paths[r] for r in (est.record if isinstance(est.record, list) else [est.record])]
            files.update(_estimate_files(out, per_flight_label(label, name), est, mine if len(mine) > 1 else mine[0]))
    check_writable(list(files), force)
    atomic_write(files)


def _estimate_files(out: Path, name: str, est: Estimate, record_path) -> dict:
    """estimates/NAME.json (the estimate naming ``record_path``) and its recursive history."""
    est.record_path = record_path
    files = {out / "estimates" / f"{name}.json": to_json(est.to_dict())}
    history = recursive_csv(est)
    if history is not None:
        files[recursive_path(out / "estimates" / f"{name}.json")] = history
    return files


def run(config: Config, output: str | Path | None = None, force: bool = False, progress: bool = True,
        notes: list[str] | None = None) -> RunResult:
    """Carry out a checked one-reduction config: records, reconstruction, estimation, files, report.

    ``output`` replaces the config's output folder; ``notes``: warnings from before the run,
    listed in the report. Progress bars go to stderr when ``progress``.
    """
    reduction: Reduction = config.single()
    out = Path(output if output is not None else (config.output or DEFAULT_OUTPUT))
    _refuse_existing(out, output_files(config, out), force)
    warnings: list[str] = list(notes or [])
    t0 = time.perf_counter()
    measured, use = reduction_records(reduction)  # cheap: a window outside a record fails here
    repeat = (config.repeatability or {}).get("records", [])
    warnings += repeatability_axes([r for r in measured if r.name in repeat]) if repeat else []
    plan = repeatability_plan(config, measured) if repeat else {}
    stages = (["reconstruction"] if config.reconstruction is not None else [])
    stages += ["structure"] if config.structure else []
    stages += [f"estimate: {m.label}" for m in config.methods] + (["validation"] if config.validation else [])
    stages += ["proof of match"] if config.proof_of_match else []
    stages += [f"estimate: {per_flight_label(m.label, u)}" for u in plan for m in config.methods]
    bar = _Stages(stages + ["report"], progress)
    bar.timings["records"] = time.perf_counter() - t0
    ok = False
    try:
        recon, corrected = None, measured
        if config.reconstruction is not None:
            recon, corrected = bar("reconstruction", lambda: reconstruct(measured, config.reconstruction))
            warnings += [f"[reconstruction] {x}" for x in recon.warnings]
        held = set((config.validation or {}).get("records", ()))
        proof_held = set((config.proof_of_match or {}).get("records", ()))
        est_records = [r for r, u in zip(corrected, use) if u and r.name not in held | proof_held]
        structure = None
        if config.structure:
            config, structure = bar("structure", lambda: select_structure(config, est_records, out, force))
        estimates = estimate_each(est_records, config.methods, reduction.seed, stage=bar)
        per_flight = per_flight_estimates(config, corrected, plan, reduction.seed, bar) if repeat else None
        truth = common_truth(est_records, warnings) if config.truth else None
        _write_outputs(out, corrected, measured, est_records, estimates, recon is not None, force, per_flight)
        validation = bar("validation", lambda: _validation(config, estimates, corrected)) if held else None
        proof = bar("proof of match", lambda: _proof_of_match(config, estimates, corrected, est_records, out,
                                                               force)) if proof_held else None
        table = _pair_table(per_flight) if repeat else None
        report = bar("report", lambda: _report(config, out, estimates, truth, est_records, recon, measured,
                                               warnings, force, validation, table))
        ok = True
    finally:
        bar.close(ok)
    _write_run_info(config, out, bar.timings, warnings, force)
    return RunResult(config, out, est_records, measured, list(estimates.values()), list(estimates), report,
                     recon, truth, warnings, dict(bar.timings), per_flight, table, proof, structure)


def select_structure(config: Config, records: list[FlightRecord], out: Path, force: bool):
    """[structure]: the structure selected on the estimation ``records``, structure.md and
    model.toml written into ``out``; (the config, the selection's result). With ``use`` the
    config's methods that take a model file estimate that model.toml."""
    from ..estimators.structure import selection_class  # deferred: the selection imports scipy's FFT (its Fourier smoother)

    spec = config.structure
    with collected_warnings():
        result = construct(selection_class(spec["method"]), spec["options"], "[structure]").fit(records)
    model = write_structure(result, out, force)["model.toml"].resolve()
    if not spec["use"]:
        return config, result
    methods = [replace(m, options={**m.options, "model": str(model)}) if takes_model(m.method) else m
               for m in config.methods]
    return replace(config, methods=methods), result


def _pair_table(per_flight: dict):
    from ..report.repeatability import method_tables  # deferred: scipy.stats is slow to import

    return method_tables(per_flight)


def repeatability_axes(records: list[FlightRecord]) -> list[str]:
    """Before any work: the [repeatability] records must excite an axis in common (the controls
    they move, :func:`flightid.excitation.excited_axes`); a record that moves no control is
    an error, and records exciting different axes are compared where both give a parameter (a
    note says so)."""
    axes = {r.name: excited_axes(r) for r in records}
    idle = [n for n, a in axes.items() if not a]
    if idle:
        raise FlightIDError(f"[repeatability]: record {idle[0]} moves no control (da, dr, de): it excites no axis "
                            "to compare")
    common = set.intersection(*(set(a) for a in axes.values()))
    excite = "; ".join(f"{n}: {' and '.join(a)}" for n, a in axes.items())
    if not common:
        raise FlightIDError(f"[repeatability]: the records excite no axis in common ({excite}); compare flights "
                            "of the same axis")
    if len({a for a in axes.values()}) > 1:
        return [f"[repeatability] the records excite different axes ({excite}); each pair is compared on the "
                "parameters both estimates give"]
    return []


def repeatability_plan(config: Config, records: list[FlightRecord]) -> dict[str, list[str]]:
    """{name: record names} of the [repeatability] estimates: each flight's records together
    (named by the flight), and each record alone where its flight has several and another
    flight holds a record of the same kind of manoeuvre (named by the record)."""
    by_name = {r.name: r for r in records}
    flights = config.single().flights(config.repeatability["records"])
    kind = {n: manoeuvre_kind(by_name[n]) for names in flights.values() for n in names}
    plan = {f: list(names) for f, names in flights.items()}
    for f, names in flights.items():
        others = {kind[n] for g, ns in flights.items() if g != f for n in ns}
        plan.update({n: [n] for n in names if kind[n] in others and len(names) > 1})
    return plan


def per_flight_estimates(config: Config, corrected: list[FlightRecord], plan: dict, seed: int, stage) -> dict:
    """{label: {name: Estimate}}: every method on each estimate of the :func:`repeatability_plan`
    (the records as the joint estimation saw them: corrected)."""
    by_name = {r.name: r for r in corrected}
    out: dict[str, dict] = {m.label: {} for m in config.methods}
    for name, names in plan.items():
        named = (lambda what, func, name=name: stage(f"{what}@{name}", func))  # "estimate: LABEL@NAME"
        for label, est in estimate_each([by_name[n] for n in names], config.methods, seed, stage=named).items():
            out[label][name] = est
    return out


def _validation(config: Config, estimates: dict, corrected: list[FlightRecord]):
    """Every estimate flown on the held-back records (as the estimators saw records: corrected)."""
    from ..validation import validate  # deferred: the models it flies load numba

    names = config.validation["records"]
    held = [next(r for r in corrected if r.name == n) for n in names]
    return validate(estimates, held, biases=config.validation["biases"], strict=False)


def _proof_of_match(config: Config, estimates: dict, corrected: list[FlightRecord], fitted: list[FlightRecord],
                    out: Path, force: bool):
    """Each estimate exported as a JSBSim model (OUT/models/LABEL) and flown on the held-back
    records (OUT/proof/LABEL); their tests (a DataFrame) also in OUT/proof_of_match.csv."""
    from ..exporting import export  # deferred: the exporter and the report's figures load on use
    from ..report.proof import proof_of_match

    spec = config.proof_of_match
    held = [next(r for r in corrected if r.name == n) for n in spec["records"]]
    tables = []
    for label, est in estimates.items():
        model = export(est, out / "models" / label, base=spec["base"], records=fitted, force=force)
        result = proof_of_match(model.root, held, out / "proof" / label, segments=spec["segments"], force=force)
        tables.append(result.table.assign(method=label))
    table = pd.concat(tables, ignore_index=True)[["method", "record", "test", "supported", "passed", "margin", "detail"]]
    path = out / "proof_of_match.csv"
    check_writable([path], force)
    atomic_write({path: table.to_csv(index=False, float_format="%.6g", lineterminator="\n")}, force=force)
    return table


def _report(config: Config, out: Path, estimates: dict, truth, records, recon, measured, warnings, force,
            validation=None, repeatability=None):
    from ..report import compare  # deferred: the report's figures load matplotlib

    ref = config.reference or {}
    return compare(estimates, truth=truth, reference=ref.get("values"), reconstruction=recon, measured=measured,
                   records=records, output_dir=out, force=force, title=config.title, notes=warnings,
                   description=list(config.description), reference_label=ref.get("label"), validation=validation,
                   repeatability=repeatability)


def _write_run_info(config: Config, out: Path, timings: dict, warnings: list, force: bool) -> None:
    info = {"config": config.to_dict(), "source": config.source, "output": str(out), "timings_s": timings,
            "warnings": warnings, "reference_label": (config.reference or {}).get("label")}
    run_json = out / "run.json"
    check_writable([run_json], force)
    atomic_write({run_json: to_json(info)})


def print_result(result: RunResult) -> None:
    """The console summary of a run: the parameter table, the fit summary, the report's path.
    The reference is the report's (a built-in table brought to the records' speed), so that
    the console and the report show the same numbers."""
    reference, label = result.report.reference, result.report.reference_label
    print(format_table(result.estimates, truth=result.truth, reference=reference, labels=result.labels))
    if result.truth is not None:
        print("(truth: the simulation's true derivatives)")
    if reference:
        print(f"(reference: {label})")
    s = result.report.summary
    cols = [c for c in ("R2 Cy", "R2 Cl", "R2 Cn", "median |error| %", "within 2 std", "time s") if c in s]
    print("")
    print(s[cols].to_string(float_format=lambda x: f"{x:.4g}"))
    for w in result.report.warnings:
        print(f"flightid: warning: {w}", file=sys.stderr)
    if result.proof_of_match is not None:
        print("\nproof of match (Part 60 tests on the held-back records; margin 1 - error/tolerance):")
        for (label, rec), grp in result.proof_of_match.groupby(["method", "record"], sort=False):
            print(f"  {label} on {rec}: " + ", ".join(
                f"{r.test} {'PASS' if r.passed else 'FAIL'} {r.margin:+.2f}" if r.supported else f"{r.test} n/s"
                for r in grp.itertuples()))
    if result.structure is not None:
        s = result.structure
        print(f"\nstructure ({s.method}, {s.axis}): " + "; ".join(
            f"{c}: {', '.join(cs.terms) or 'intercept only'}" for c, cs in s.coefficients.items())
              + f" — {result.output / 'structure.md'}")
    total = sum(result.timings.values())
    print(f"\nreport: {result.report.html} (and report.md, {len(result.report.figures)} figures) — {total:.0f} s")


def run_config(path: str | Path, force: bool = False, progress: bool = True,
               output: str | Path | None = None) -> RunResult:
    """``flightid run CONFIG.toml``: check the whole file, run it and print the summary."""
    config = read_config(path)
    config.single()
    result = run(config, output=output, force=force, progress=progress)
    print_result(result)
    return result
