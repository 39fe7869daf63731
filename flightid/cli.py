"""The ``flightid`` command line: simulate, design-inputs, import, reconstruct, estimate, compare,
validate, repeatability, proof-of-match, export, run, campaign, demo.

Every command prints one line ``flightid: error: ...`` and exits 2 on bad input; no
tracebacks (set FLIGHTID_DEBUG=1 to see one).
"""

from __future__ import annotations

import argparse
import os
import sys
import threading
import warnings
from pathlib import Path

from .errors import FlightIDError, construct
from .version import __version__

# Each command imports the modules it runs inside its own function (deferred: `flightid --help`
# and one command load only their own layers, not every command's numba kernels, matplotlib,
# JSBSim and scipy modules).


def _name_value(text: str) -> tuple[str, float]:
    name, sep, value = text.partition("=")
    if not sep:
        raise argparse.ArgumentTypeError(f"expected NAME=VALUE, got '{text}'")
    try:
        return name.strip(), float(value)
    except ValueError:
        raise argparse.ArgumentTypeError(f"value of {name} is not a number: '{value}'") from None


def _add_output(p: argparse.ArgumentParser, what: str, required: bool = True) -> None:
    p.add_argument("-o", "--output", required=required, help=what)
    p.add_argument("--force", action="store_true", help="replace existing output files")


class _Parser(argparse.ArgumentParser):
    """argparse with a usage error as one line (``flightid: error: ...``; --help gives the usage)."""

    def error(self, message):
        raise FlightIDError(f"{message} (see {self.prog} --help)")


OPTION_VALUES = ("Values are written as in a run file, without quotes: 3, 0.4, paper, a list ax,p ('none': "
                 "the empty list), a table NAME=VALUE once per entry (--fix bias_p=0.001 --fix delay_beta=0.1); "
                 "an option that is true or false is a switch, --name / --no-name.")


def _add_simulate(sub) -> None:
    p = sub.add_parser("simulate", help="fly a manoeuvre in a simulator and write a record",
                       description="Fly one of the paper's cases (or a preset manoeuvre) and write STEM.csv + STEM.json.")
    p.add_argument("--model", choices=("jsbsim", "lateral"), default="jsbsim",
                   help="jsbsim: 6-DOF ATTAS (default); lateral: the paper's decoupled 3-DOF model")
    p.add_argument("--case", required=True,
                   help="manoeuvre preset: 1-7 (the paper's cases); elevator (jsbsim model): elv3211, elvdoublet, "
                        "elvpulse (phugoid), combined (elevator, aileron and rudder); orthogonal multisines "
                        "on all surfaces at once: msine_ar (aileron, rudder), msine_aer (and elevator)")
    p.add_argument("--noise-pct", type=float, default=None, metavar="PCT",
                   help="measurement noise, %% of each signal's maximum amplitude (default: the case's own)")
    p.add_argument("--seed", type=int, default=0, help="noise seed")
    p.add_argument("--speed-kts", type=float, default=160.0, help="equivalent airspeed (EAS) of the trim, knots (default 160)")
    p.add_argument("--altitude-ft", type=float, default=16000.0, help="altitude, feet")
    p.add_argument("--duration", type=float, default=None, help="record length, s (default: the case's)")
    p.add_argument("--rate-hz", type=float, default=25.0, help="sample rate of the record, Hz")
    p.add_argument("--sensors", default=None, metavar="PRESET|FILE.json",
                   help="sensor errors to apply (biases, scale factors, delays, positions)")
    p.add_argument("--nonlinear", type=_name_value, action="append", default=[], metavar="NAME=K",
                   help="a known extra term, e.g. Cn_beta3=2.0 (C += K beta^3); jsbsim also squares and the "
                        "longitudinal coefficients, e.g. Cm_alpha2=-20 (Cm += K alpha^2), and products, "
                        "e.g. Cl_da*dr=-1 (Cl += K da dr)")
    p.add_argument("--turbulence", default=None, metavar="light|moderate|severe|SIGMA",
                   help="Dryden turbulence (MIL-F-8785C): a level, or the rms gust velocity in m/s (default: calm)")
    p.add_argument("--turbulence-scale", type=float, default=None, metavar="M",
                   help="turbulence scale length, m (default: MIL-F-8785C's 1,750 ft = 533 m)")
    p.add_argument("--turbulence-seed", type=int, default=None, help="turbulence seed (default: --seed)")
    p.add_argument("--stall", action="store_true",
                   help="jsbsim: Kirchhoff's flow separation on after the trim (fly --case qstall); the record "
                        "carries the separation point as the truth column x")
    _add_output(p, "output stem: writes STEM.csv and STEM.json")


def _add_design_inputs(sub) -> None:
    p = sub.add_parser("design-inputs", help="design orthogonal multisine inputs for several surfaces at once",
                       description="Mutually orthogonal multisines (each surface its own harmonics of the "
                                   "duration in the band), phases optimised for the minimum relative peak "
                                   "factor, each starting and ending at rest; writes STEM.csv (t and the "
                                   "inputs, rad) and STEM.json (harmonics, phases, peak factors, correlations).")
    p.add_argument("--surfaces", default="da,dr", metavar="da,dr[,de]", help="surfaces moved together (default da,dr)")
    p.add_argument("--band", default="0.1,1.5", metavar="F0,F1", help="frequency band, Hz (default 0.1,1.5)")
    p.add_argument("--duration", type=float, default=20.0, help="length of the inputs, s (default 20)")
    p.add_argument("--amplitude-deg", default="2", metavar="DEG[,DEG...]",
                   help="peak deflection of each input, deg: one for all, or one per surface (default 2)")
    p.add_argument("--power-exponent", type=float, default=0.0, metavar="X",
                   help="power spectrum shaping: each harmonic's power proportional to f^X (default 0, flat)")
    p.add_argument("--rate-hz", type=float, default=25.0, help="sample rate of the CSV time history, Hz (default 25)")
    _add_output(p, "output stem: writes STEM.csv and STEM.json")


def _add_import(sub) -> None:
    p = sub.add_parser("import", help="convert a flight record from another format into the contract",
                       description="Import real flight data: an ATTAS .mat or .asc record, or a CSV, MATLAB .mat "
                                   "(one vector per channel, or a struct of them; v7 or older) or Parquet file "
                                   "with a column map.")
    p.add_argument("file", help="input file")
    p.add_argument("--format", choices=("attas", "csv", "mat", "parquet"), default=None,
                   help="input format (default: by content and extension; a .mat without --map and an .asc are ATTAS)")
    p.add_argument("--map", default=None, metavar="FILE.json",
                   help="csv, mat, parquet: column map (channels, units, aircraft, sensors, engines)")
    p.add_argument("--start", type=float, default=None, metavar="T0", help="window start, s")
    p.add_argument("--end", type=float, default=None, metavar="T1", help="window end, s")
    _add_output(p, "output stem (several manoeuvres: STEM_1, STEM_2, ...)")


def _add_reconstruct(sub, generated: bool) -> None:
    """``reconstruct``: every option of the reconstruction, generated from its constructor."""
    p = sub.add_parser("reconstruct", help="data-compatibility check: flight-path reconstruction",
                       description="Estimate sensor biases, scale factors, delays (and, if asked, instrument "
                                   "misalignments) with an EKF and RTS smoother; write corrected records.",
                       epilog="The options are the [reconstruction] keys of a run file. " + OPTION_VALUES)
    p.add_argument("records", nargs="+", help="records (STEM.csv) of one flight, analysed together")
    _add_output(p, "output stem (several records: STEM_1, STEM_2, ...)")
    names = {}
    if generated:
        from .reconstruction import FlightPathReconstruction
        from .runs.options import add_options

        names = add_options(p, {"reconstruction": FlightPathReconstruction}, "reconstruction options")
    p.set_defaults(option_names=list(names))


def _add_estimate(sub, methods: list[str] | None) -> None:
    """``estimate``: every option of ``methods`` (None: of none), generated from their constructors."""
    from .estimators import REGISTRY

    p = sub.add_parser("estimate", help="estimate the derivatives from one or more records",
                       description="Estimate the 18 lateral-directional and/or the 12 longitudinal "
                                   "derivatives and write EST.json.",
                       epilog="The options are the keys of a run file's [[methods]] entry; `flightid estimate "
                              "--method M --help` lists those of M alone. " + OPTION_VALUES)
    p.add_argument("records", nargs="+", help="records (STEM.csv), analysed together")
    p.add_argument("--method", default="ls", metavar="METHOD", help=f"estimator: {', '.join(REGISTRY)} (default ls)")
    p.add_argument("--truth", action="store_true", help="print the record's true values beside the estimate")
    _add_output(p, "estimate file EST.json")
    names = {}
    if methods:
        from .estimators import estimator_class
        from .runs.options import add_options

        title = f"options of {methods[0]}" if len(methods) == 1 else "options ([methods] each applies to)"
        names = add_options(p, {m: estimator_class(m) for m in methods}, title)
    p.set_defaults(option_names=list(names))


def _add_reports(sub) -> None:
    p = sub.add_parser("compare", help="comparison report of estimates (markdown, HTML, figures)",
                       description="Compare estimates against each other and against truth or reference values.")
    p.add_argument("estimates", nargs="+", help="estimate files EST.json (written by flightid, or by hand: "
                                                "{\"method\": ..., \"parameters\": {\"Cl_p\": {\"value\": ..., \"std\": ...}}})")
    p.add_argument("--truth", default=None, metavar="STEM.json", help="record sidecar with the true values")
    p.add_argument("--reference", default=None, metavar="FILE.json",
                   help="reference values: an estimate file, or an object of parameter: number")
    _add_output(p, "output folder")

    p = sub.add_parser("validate", help="fly identified models on records they were not fitted to",
                       description="Fly each estimate's model (the output-error model of its axis with the "
                                   "estimate's derivatives, any method) through the inputs of each record, from "
                                   "its measured initial state, output biases refit; Theil's U, R² and residual "
                                   "plots per output, for every method in one table.")
    p.add_argument("files", nargs="+", metavar="FILE",
                   help="estimate files EST.json, then the records STEM.csv to validate on")
    p.add_argument("--biases", choices=("default", "all", "none"), default="default",
                   help="output biases refit by least squares: default (the accelerations), all, none")
    p.add_argument("--model", default=None, metavar="FILE",
                   help="model file whose terms the estimates are flown with (default: each estimate's own terms)")
    p.add_argument("--segments", default=None, metavar="SECONDS|T0,T1,...",
                   help="re-initialise the model from the measured state at each segment's start: seconds per "
                        "segment (as oem's --segments cuts), or the starts in record seconds, e.g. 0,40,80 "
                        "(default: each record flown whole); Theil's U per segment in validation_segments.csv")
    _add_output(p, "output folder")

    p = sub.add_parser("proof-of-match", help="fly a JSBSim model through records' inputs: the Part 60 tests",
                       description="Trim the JSBSim model at each record's initial condition, fly the record's "
                                   "measured control inputs open loop and judge the match by the objective tests "
                                   "of 14 CFR Part 60 Appendix A (Table A2A) the record supports: short period, "
                                   "phugoid, roll response, Dutch roll, spiral stability; Theil's U per channel.")
    p.add_argument("model", metavar="MODEL_DIR", help="JSBSim root with aircraft/NAME/NAME.xml, or the aircraft folder")
    p.add_argument("records", nargs="+", metavar="RECORD", help="records STEM.csv to fly")
    p.add_argument("--segments", type=float, default=None, metavar="SECONDS",
                   help="re-trim at the start of every segment of this many seconds (default: one flight)")
    _add_output(p, "output folder: proof.md, proof.html, proof.csv, figures")

    p = sub.add_parser("repeatability", help="judge the stds against the differences between flights",
                       description="Estimates of one method on different flights (a flight's from all its "
                                   "manoeuvres together, or one manoeuvre's; several methods are grouped by "
                                   "method[-mode]): flight against flight, manoeuvre against the same kind of "
                                   "manoeuvre of another flight; per pair and parameter the "
                                   "difference, its std sqrt(std_a² + std_b²) and their ratio z; per method "
                                   "RMS(z), the fraction within 2 and a chi-square test. Offsets and parameters "
                                   "a flight does not determine are listed, not judged.")
    p.add_argument("estimates", nargs="+", metavar="EST.json", help="estimate files of flights or manoeuvres")
    _add_output(p, "output folder: repeatability.md, repeatability.csv, repeatability_summary.csv, "
                   "repeatability_split.csv")


def _add_export(sub) -> None:
    p = sub.add_parser("export", help="write estimates as a flight dynamics model (a JSBSim aircraft)",
                       description="Write the estimates as one JSBSim aircraft: DIR/aircraft/NAME/NAME.xml, its "
                                   "engines in DIR/aircraft/NAME/Engines, DIR/flightid_model.json (what made it). "
                                   "Mass, inertia and geometry from the estimates' records; estimates at one flight "
                                   "condition combine, several conditions become tables against equivalent airspeed "
                                   "(or Mach). JSBSim loads it as FGFDMExec(DIR).load_model(NAME).")
    p.add_argument("estimates", nargs="+", metavar="EST.json", help="estimate files")
    p.add_argument("--format", choices=("jsbsim",), default="jsbsim", help="model format (jsbsim)")
    p.add_argument("--base", default=None, metavar="MODEL",
                   help="take derivatives no estimate determines from this model (ATTAS, or a model folder "
                        "flightid wrote) at each estimate's condition; without it they are an error")
    p.add_argument("--name", default=None, help="the aircraft's name (default: AIRCRAFT_METHOD)")
    p.add_argument("--record", dest="records", action="append", default=None, metavar="STEM.csv",
                   help="a record of the estimates, where their record_path does not lead to it (repeatable)")
    _add_output(p, "output folder DIR")


def _add_structure(sub, generated: bool) -> None:
    """``structure``: every option of the selection methods, generated from their constructors."""
    p = sub.add_parser("structure", help="which terms each coefficient needs: stepwise regression or orthogonal "
                                         "functions",
                       description="Select the terms of each measured coefficient's model from a pool of candidates "
                                   "(--method stepwise: forward selection and backward elimination by partial F; "
                                   "mof: multivariate orthogonal functions ranked by their reduction of the "
                                   "residual), the model of minimum predicted squared error kept: structure.md (the "
                                   "steps or the ranking, the kept model with stds, its collinearity) and "
                                   "model.toml (the model file ls, oem, fem and validate take).",
                       epilog="Options a method does not take are an error. " + OPTION_VALUES)
    p.add_argument("records", nargs="+", help="records (STEM.csv), stacked")
    p.add_argument("--method", default="stepwise", metavar="METHOD",
                   help="selection method: stepwise or mof (default stepwise)")
    _add_output(p, "output folder")
    names = {}
    if generated:
        from .estimators.structure import SELECTION_METHODS
        from .runs.options import add_options

        names = add_options(p, SELECTION_METHODS, "options ([methods] each applies to)")
    p.set_defaults(option_names=list(names))


def _add_runs(sub) -> None:
    p = sub.add_parser("run", help="one data reduction described in a TOML file",
                       description="Records, reconstruction, methods, reference values and output folder from "
                                   "CONFIG.toml (the schema campaigns use too, with one data reduction); the "
                                   "whole file is checked before any work starts.")
    p.add_argument("config", help="CONFIG.toml")
    _add_output(p, "output folder (default: the config's 'output')", required=False)

    p = sub.add_parser("campaign", help="Monte-Carlo campaign or fleet reduction on Dask",
                       description="Every data reduction of CONFIG.toml ([grid] and [[runs]] points, or the "
                                   "[[records]] of a run config) by every method, on Dask, into one table.")
    p.add_argument("config", help="CONFIG.toml")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS", help="existing Dask scheduler")
    p.add_argument("--workers", type=int, default=None, help="local workers (default: one per core)")
    p.add_argument("--resume", action="store_true", help="compute only the runs that are missing")
    _add_output(p, "output folder (default: the config's 'output')", required=False)

    p = sub.add_parser("campaign-report", help="figures and summary of a finished campaign")
    p.add_argument("results", help="campaign folder (or its results table)")
    _add_output(p, "output folder")

    p = sub.add_parser("demo", help="the whole chain on the embedded default case",
                       description="Simulate, reconstruct, estimate by every method and write a comparison report.")
    p.add_argument("-o", "--output", default="flightid-demo", help="output folder (default flightid-demo)")
    p.add_argument("--force", action="store_true", help="replace an existing report")


def build_parser(command: str | None = None, methods: list[str] | None = None) -> argparse.ArgumentParser:
    """The parser of every command. The estimator options are generated (importing the
    estimators) only for the command that takes them: ``command`` None means every command;
    ``methods``: the methods whose options ``estimate`` takes (None: every registered one)."""
    from .estimators import REGISTRY

    parser = _Parser(prog="flightid",
                     description="Flight-test data reduction: aerodynamic derivatives by the Delta method, "
                                 "output error and least squares.")
    parser.add_argument("--version", action="version", version=f"flightid {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    _add_simulate(sub)
    _add_design_inputs(sub)
    _add_import(sub)
    _add_reconstruct(sub, command in (None, "reconstruct"))
    _add_estimate(sub, (list(REGISTRY) if methods is None else methods) if command in (None, "estimate") else None)
    _add_reports(sub)
    _add_structure(sub, command in (None, "structure"))
    _add_export(sub)
    _add_runs(sub)
    return parser


def parse_args(argv: list[str]) -> argparse.Namespace:
    """The command line read; a usage error, an unknown method or an option the method does not
    take is a one-line FlightIDError. ``estimate`` imports only the estimator it runs."""
    from .estimators import estimator_class

    command = next((a for a in argv if not a.startswith("-")), None)
    methods = None
    if command == "estimate":
        method = _flag_value(argv, "--method")
        if method is not None:
            estimator_class(method)  # an unknown method: one line naming the known ones
        helping = "-h" in argv or "--help" in argv
        methods = [method or "ls"] if method or not helping else None
    args, extra = build_parser(command, methods).parse_known_args(argv)
    if extra:
        raise FlightIDError(_unrecognised(args, extra))
    return args


def _flag_value(argv: list[str], flag: str) -> str | None:
    for i, a in enumerate(argv):
        if a == flag and i + 1 < len(argv):
            return argv[i + 1]
        if a.startswith(flag + "="):
            return a.split("=", 1)[1]
    return None


def _unrecognised(args, extra: list[str]) -> str:
    """The message for arguments the command does not take: an option of another method says so."""
    flags = [e.split("=", 1)[0] for e in extra if e.startswith("--")]
    if args.command == "estimate" and flags:
        from .estimators import REGISTRY, estimator_class
        from .runs.options import options_of

        owners: dict[str, list[str]] = {}
        for m in REGISTRY:
            for o in options_of(estimator_class(m)):
                for flag in (o.flag, "--no-" + o.flag[2:]) if o.switch else (o.flag,):
                    owners.setdefault(flag, []).append(m)
        known = [f for f in flags if f in owners]
        if known:
            return "; ".join(f"{f} does not apply to --method {args.method} (an option of "
                             f"{', '.join(owners[f])})" for f in known)
    return f"unrecognised arguments: {' '.join(extra)} (see flightid {args.command} --help)"


# ---- commands ---------------------------------------------------------------------------
def cmd_simulate(a) -> None:
    from .manoeuvres import preset
    from .sensors import apply_sensors, load_spec
    from .simulation import simulate

    manoeuvre = preset(a.case)
    if a.sensors:
        load_spec(a.sensors)  # a bad specification is refused before the flight
    opts = dict(speed_kts=a.speed_kts, altitude_ft=a.altitude_ft, rate_hz=a.rate_hz, duration=a.duration,
                noise_pct=a.noise_pct, seed=a.seed)
    if a.nonlinear:
        opts["nonlinear"] = dict(a.nonlinear)
    if a.stall:
        if a.model != "jsbsim":
            raise FlightIDError(f"--stall needs --model jsbsim (the {a.model} model has no stall)")
        opts["stall"] = True
    if a.model == "jsbsim" and a.noise_pct is None:
        opts["noise_pct"] = manoeuvre.noise_pct
    if a.turbulence is None and (a.turbulence_scale is not None or a.turbulence_seed is not None):
        raise FlightIDError("--turbulence-scale and --turbulence-seed need --turbulence")
    if a.turbulence is not None:
        opts.update(turbulence=a.turbulence, turbulence_scale=a.turbulence_scale, turbulence_seed=a.turbulence_seed)
    record = simulate(manoeuvre, a.model, **opts)
    if a.sensors:
        record = apply_sensors(record, a.sensors, seed=a.seed)
    csv_path, _ = record.write(a.output, force=a.force)
    print(f"wrote {csv_path} ({len(record)} samples, {record.t[-1]:g} s) and its sidecar")
    excursion, withheld = record.meta.get("excursion") or {}, record.meta.get("truth_withheld") or []
    if excursion.get("left_linear_range"):
        warnings.warn(f"{record.name} left its trim condition: {'; '.join(excursion['reasons'])}")
    if withheld:
        lo, hi = record.meta["condition"]["speed_range_kts"]
        warnings.warn(f"{record.name}: no single true value of {', '.join(withheld)}: their tables vary by more "
                      f"than {100 * record.meta['truth_tolerance']:g} % over the record's {lo:.1f}-{hi:.1f} kn EAS "
                      "(the sidecar's truth_spread and truth_at_trim give them)")


def _numbers(text: str, what: str) -> list[float]:
    try:
        return [float(v) for v in text.replace(" ", "").split(",") if v]
    except ValueError:
        raise FlightIDError(f"{what} must be numbers separated by commas, got '{text}'") from None


def cmd_design_inputs(a) -> None:
    from .input_design import design_multisines, write_design
    from .units import DEG

    surfaces = [s for s in a.surfaces.replace(" ", "").split(",") if s]
    band = _numbers(a.band, "--band")
    if len(band) != 2:
        raise FlightIDError(f"--band is two frequencies F0,F1 in Hz, got '{a.band}'")
    peaks = _numbers(a.amplitude_deg, "--amplitude-deg")
    if len(peaks) not in (1, len(surfaces)):
        raise FlightIDError(f"--amplitude-deg gives {len(peaks)} amplitudes for {len(surfaces)} surfaces")
    if not all(0 < v < 90 for v in peaks):
        raise FlightIDError(f"--amplitude-deg must be between 0 and 90 deg, got '{a.amplitude_deg}'")
    amplitude = {s: v * DEG for s, v in zip(surfaces, peaks * len(surfaces) if len(peaks) == 1 else peaks)}
    if not a.rate_hz > 0:
        raise FlightIDError(f"--rate-hz must be positive, got {a.rate_hz:g}")
    power = None if a.power_exponent == 0 else (lambda f: f ** a.power_exponent)
    design = design_multisines(surfaces, band, a.duration, amplitude, power=power, rate_hz=a.rate_hz)
    csv_path, json_path = write_design(design, a.output, a.rate_hz, force=a.force)
    report = design.report()
    for s in design.surfaces:
        r = report["inputs"][s]
        f = r["frequencies_hz"]
        print(f"{s}: {len(f)} harmonics {f[0]:.3f}-{f[-1]:.3f} Hz, relative peak factor "
              f"{r['relative_peak_factor']:.3f}, peak {r['peak_rad'] / DEG:.2f} deg")
    print(f"largest correlation between inputs {report['max_abs_correlation']:.1e}")
    print(f"wrote {csv_path} and {json_path}")


def cmd_import(a) -> None:
    from .importers import import_file

    records = import_file(a.file, format=a.format, column_map=a.map, start=a.start, end=a.end)
    from .records import write_records

    stems = [a.output] if len(records) == 1 else [f"{a.output}_{i + 1}" for i in range(len(records))]
    written = write_records(zip(records, stems), force=a.force)  # all parts or none
    for rec, (csv_path, _) in zip(records, written):
        print(f"wrote {csv_path} ({len(rec)} samples, t = {rec.t[0]:g}-{rec.t[-1]:g} s)")


def cmd_reconstruct(a) -> None:
    """``flightid reconstruct IN.csv [IN2.csv ...] -o STEM``: reconstruct, write, summarise."""
    from .records import check_writable, read_records, record_paths
    from .runs.config import read_reconstruction
    from .runs.options import given_options
    from .runs.reduce import reconstruct

    options = read_reconstruction(given_options(a, a.option_names))  # checked before any work
    records = read_records(a.records)
    stems = [a.output] if len(records) == 1 else [f"{a.output}_{i + 1}" for i in range(len(records))]
    for s in stems:  # check every output before any work
        check_writable(record_paths(s), a.force)
    result, corrected = reconstruct(records, options)
    print(result.summary())
    if result.delay_cost:
        print("")
        print("delay search (cost above its minimum, by delay):")
        for ch, c in result.delay_cost.items():
            pts = "  ".join(f"{d:.2f}:{v:.0f}" for d, v in zip(c["delay"], c["cost"]))
            print(f"  {ch:<6} {pts}")
    for w in result.warnings:
        _print_warning(w)
    for rec, s in zip(corrected, stems):
        csv_path, _ = rec.write(s, force=a.force)
        print(f"wrote {csv_path} ({len(rec)} samples)")
    print(f"time {result.timing_s:.2f} s")


def cmd_estimate(a) -> None:
    """``flightid estimate IN.csv ... --method M [options] -o EST.json``: the options read as a
    run file's [[methods]] entry is, by the same reader."""
    from .estimators.frequency_domain import recursive_csv, recursive_path
    from .records import atomic_write, check_writable, read_records
    from .report.tables import format_table
    from .runs.config import read_method
    from .runs.options import given_options
    from .runs.reduce import estimate_each

    spec = read_method({"method": a.method, **given_options(a, a.option_names)}, Path.cwd())
    records = read_records(a.records)
    check_writable([Path(a.output)], a.force)  # fail before the work, not after
    estimate = estimate_each(records, [spec], seed=0)[spec.label]
    history = recursive_csv(estimate)
    if history is not None:
        check_writable([recursive_path(a.output)], a.force)
    estimate.write(a.output, force=a.force)
    if history is not None:
        atomic_write({recursive_path(a.output): history}, force=a.force)
    truth = records[0].meta.get("truth") if a.truth else None
    print(format_table([estimate], truth=truth))
    if estimate.diagnostics.get("axis_selection"):
        print(estimate.diagnostics["axis_selection"])
    for w in estimate.warnings:
        _print_warning(w)
    for label, c in (estimate.diagnostics.get("combinations") or {}).items():
        std = f" (std {c['std']:.4f})" if c.get("std") is not None else ""
        print(f"identifiable combination: {label} = {c['value']:+.4f}{std}")
    print(f"wrote {a.output}")
    if history is not None:
        print(f"wrote {recursive_path(a.output)} (estimates every {estimate.options.get('every', 1.0):g} s of data)")


def cmd_compare(a) -> None:
    from .report import compare_cli

    compare_cli(a)


def cmd_validate(a) -> None:
    from .report.validation import validate_cli

    validate_cli(a)


def cmd_structure(a) -> None:
    """``flightid structure RECORD... --method M [options] -o DIR``: the options read from the
    flags generated from the selection methods' constructors; one a method does not take is an error."""
    from .estimators.structure import selection_class
    from .records import check_writable, read_records
    from .report.structure import STRUCTURE_FILES, write_structure
    from .runs.options import given_options, normalise, options_of

    cls = selection_class(a.method)
    given = given_options(a, a.option_names)
    alien = [n for n in given if n not in {o.name for o in options_of(cls)}]
    if alien:
        raise FlightIDError("; ".join(f"--{n.replace('_', '-')} does not apply to --method {a.method}" for n in alien))
    selection = construct(cls, normalise(cls, given), f"structure --method {a.method}", check=True)
    out = Path(a.output)
    check_writable([out / f for f in STRUCTURE_FILES], a.force)  # before the work
    result = selection.fit(read_records(a.records))
    write_structure(result, out, a.force)
    for coef, s in result.coefficients.items():
        print(f"{coef}: {', '.join(s.terms)}")
    print(f"wrote {out / 'structure.md'} and {out / 'model.toml'}")


def cmd_repeatability(a) -> None:
    from .report.repeatability import repeatability_cli

    repeatability_cli(a)


def cmd_export(a) -> None:
    from .exporting import export

    model = export(a.estimates, a.output, base=a.base, name=a.name, force=a.force, records=a.records,
                   format=a.format)
    print(f"wrote {model.xml} (JSBSim root {model.root}, model {model.name}) and {model.root / 'flightid_model.json'}")


def cmd_proof_of_match(a) -> None:
    from .report.proof import proof_of_match_cli

    proof_of_match_cli(a)


def cmd_run(a) -> None:
    from .runs import run_config

    run_config(a.config, force=a.force, output=a.output)


def cmd_campaign(a) -> None:
    from .campaign import campaign_cli

    campaign_cli(a)


def cmd_campaign_report(a) -> None:
    from .campaign.report import campaign_report_cli

    campaign_report_cli(a)


def cmd_demo(a) -> None:
    from .runs import run_demo

    run_demo(a.output, force=a.force)


COMMANDS = {"simulate": cmd_simulate, "design-inputs": cmd_design_inputs, "import": cmd_import,
            "reconstruct": cmd_reconstruct, "estimate": cmd_estimate, "compare": cmd_compare, "validate": cmd_validate,
            "structure": cmd_structure, "repeatability": cmd_repeatability, "export": cmd_export,
            "proof-of-match": cmd_proof_of_match, "run": cmd_run, "campaign": cmd_campaign,
            "campaign-report": cmd_campaign_report, "demo": cmd_demo}


def _print_warning(message) -> None:
    """Every warning the CLI shows: one line on stderr, ``flightid: warning: ...``."""
    print(f"flightid: warning: {' '.join(str(message).split())}", file=sys.stderr)


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:
    _print_warning(message)


def command() -> None:
    """The ``flightid`` program: :func:`main`, then the process ends without the interpreter's
    teardown, which for a short command costs a large share of its CPU (freeing numba's compiled
    libraries and type registries, object by object). Everything a command writes is closed
    when it returns; the streams are flushed here. With a child process or a thread still alive
    (a campaign's cluster not yet gone) the interpreter ends as usual, waiting for them."""
    code = main()
    sys.stdout.flush()
    sys.stderr.flush()
    children = False
    if "multiprocessing" in sys.modules:  # only a command that started processes imported it
        import multiprocessing  # deferred: already loaded here; importing it otherwise costs every command

        children = bool(multiprocessing.active_children())
    if children or threading.active_count() > 1:
        sys.exit(code)
    os._exit(code)


def main(argv=None) -> int:
    """Run one command; returns the exit code (0, 2 for bad input, 1 for an internal error)."""
    argv = sys.argv[1:] if argv is None else [str(x) for x in argv]
    with warnings.catch_warnings():
        # a library warning (an unknown column, a held delay) is shown once, in one line
        warnings.simplefilter("once", UserWarning)
        warnings.showwarning = _show_warning
        return _run(argv)


#: The arguments that name input files: "record" (STEM.csv and its sidecar; a .csv among
#: ``files``) or "file"; and the commands whose output is a record stem (STEM.csv, STEM.json).
INPUT_ARGUMENTS = {"records": "record", "truth": "record", "estimates": "file", "files": "file", "config": "file",
                   "results": "file", "file": "file", "map": "file", "sensors": "file", "reference": "file",
                   "start": "file"}
STEM_OUTPUTS = ("simulate", "design-inputs", "import", "reconstruct")


def _refuse_output_over_input(a) -> None:
    """Before any work: note every input the command line names (records with their sidecars)
    and refuse an output that is one of them (the readers note what they read too, and every
    write checks again: :func:`flightid.records.check_not_input`)."""
    from .records import check_not_input, note_input, record_paths

    for key, kind in INPUT_ARGUMENTS.items():
        given = getattr(a, key, None)
        for item in (given if isinstance(given, list) else [given]):
            if not isinstance(item, str) or not Path(item).exists():
                continue  # not a file: a preset name, "ls" as start values
            if kind == "record" or item.lower().endswith(".csv"):
                csv_path, json_path = record_paths(item)
                note_input(csv_path, f"record {csv_path}")
                note_input(json_path, f"the sidecar {json_path} of record {csv_path}")
            else:
                note_input(item)
    out = getattr(a, "output", None)
    if out:
        check_not_input(record_paths(out) if a.command in STEM_OUTPUTS else [out])


def _run(argv: list[str]) -> int:
    from .records import command_inputs

    try:
        args = parse_args(argv)
        with command_inputs():  # no output may overwrite a file the command reads
            _refuse_output_over_input(args)
            COMMANDS[args.command](args)
    except FlightIDError as exc:
        print(f"flightid: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:  # the file system said no (a folder where a file goes, no permission, disk full)
        if os.environ.get("FLIGHTID_DEBUG"):
            raise
        where = f"{exc.filename}: " if exc.filename else ""
        print(f"flightid: error: {where}{exc.strerror or exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("flightid: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:  # an internal failure still gets one line, not a traceback
        if os.environ.get("FLIGHTID_DEBUG"):
            raise
        msg = " ".join(str(exc).split()) or type(exc).__name__
        print(f"flightid: internal error ({type(exc).__name__}): {msg} (FLIGHTID_DEBUG=1 shows the traceback)",
              file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
