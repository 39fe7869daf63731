"""Running a campaign on Dask: the run store on disk, the cluster, collection and resume.

Each finished run is written at once, atomically, as ``DIR/runs/<run id>.json`` by the
client (so it works with a remote cluster that does not share the disk). ``resume``
submits only the run ids that have no file; the final ``DIR/results.parquet`` and
``DIR/summary.csv`` are always built from the run files in campaign order, so the table
is the same however the runs were scheduled, interrupted or resumed.

Without a scheduler address a ``LocalCluster`` of single-threaded worker processes is
started (one per core unless told), with BLAS/OpenMP/numba thread counts pinned to one so
that every worker computes bit-identical numbers. Failures inside a run are results;
failures of the machinery (a worker killed too often, a lost connection) leave the run
without a file, to be computed by the next ``--resume``.
"""

from __future__ import annotations

import functools
import io
import json
import logging
import os
import shutil
import threading
import time
import warnings
from dataclasses import dataclass, field
from importlib import import_module
from pathlib import Path

import numpy as np
import pandas as pd

from ..errors import FlightIDError
from ..estimators import make_estimator
from ..manoeuvres import preset
from ..records import atomic_write, check_folder_writable, to_json
from ..runs.config import Config, MethodSpec, read_config
from ..simulation import simulate
from .execute import execute_run, run_id, task
from .table import ALL_PARAMETERS, FLOAT_COLUMNS, PARTS_COLUMNS, build_table, honesty_overview, honesty_parts, summarize

#: Environment of local worker processes: one thread each, so that results do not depend on
#: how many threads a BLAS reduction was split over, and workers do not fight for the cores.
WORKER_ENV = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1",
              "NUMBA_NUM_THREADS": "1", "VECLIB_MAXIMUM_THREADS": "1", "NUMEXPR_NUM_THREADS": "1"}
#: The local cluster's periodic system and memory sampling, less often: with one worker per
#: core, every sample the scheduler, nannies and workers take is taken from the runs.
QUIET_MONITORS = {"distributed.admin.system-monitor.interval": "2s", "distributed.worker.memory.monitor-interval": "1s",
                  # the statistical profiler samples every worker's stack 100 times a second (taking
                  # the GIL from the run each time)
                  "distributed.worker.profile.enabled": False,
                  # one run per worker thread at a time (dask's default 1.1 hands each single-threaded
                  # worker a second run to queue): the runs, submitted longest first, go to whichever
                  # worker frees first, and no worker is left holding a queued run at the end
                  "distributed.scheduler.worker-saturation": 1.0,
                  # with one run per worker there is nothing to steal; and each server's
                  # event-loop health tick (every 20 ms by default) takes a worker's GIL as well
                  "distributed.scheduler.work-stealing": False, "distributed.admin.tick.interval": "500ms"}
RESULTS_FILE, RESULTS_CSV = "results.parquet", "results.csv"
SUMMARY_FILE, CAMPAIGN_FILE, RUNS_DIR = "summary.csv", "campaign.json", "runs"


@dataclass
class CampaignResult:
    """What a campaign produced: the table, its summary, and how this execution went."""

    table: pd.DataFrame
    summary: pd.DataFrame
    output_dir: Path
    computed: list = field(default_factory=list)   # run ids computed by this execution
    reused: list = field(default_factory=list)     # run ids found on disk (resume)
    incomplete: list = field(default_factory=list)  # run ids lost to the machinery (resume later)
    stale: list = field(default_factory=list)      # run files on disk that belong to no run of this campaign
    wall_time_s: float = 0.0      # the whole call, cluster start and table writing included
    compute_s: float = 0.0        # from the first submission to the last result (workers warm)
    startup_s: float = 0.0        # cluster start and warm-up of the workers
    results_file: Path | None = None   # results.parquet, or results.csv without pyarrow
    workers: int = 0

    @property
    def failed_runs(self) -> list:
        return sorted(self.table.loc[self.table["status"] == "failed", "run_id"].unique())

    def honesty(self) -> pd.DataFrame:
        return honesty_overview(self.summary)


class RunStore:
    """The ``runs/`` folder of a campaign output: one JSON file per finished run."""

    def __init__(self, output_dir: Path):
        self.dir = Path(output_dir) / RUNS_DIR

    def path(self, rid: str) -> Path:
        return self.dir / f"{rid}.json"

    def done(self) -> set:
        if not self.dir.exists():
            return set()
        return {p.stem for p in self.dir.glob("*.json")}

    def write(self, result: dict) -> None:
        self.dir.mkdir(parents=True, exist_ok=True)
        atomic_write({self.path(result["run_id"]): to_json(result)})

    def read(self, rid: str) -> dict:
        try:
            with open(self.path(rid), encoding="utf-8") as fh:
                return json.load(fh)
        except (OSError, json.JSONDecodeError) as exc:
            raise FlightIDError(f"cannot read run file {self.path(rid)}: {exc}") from None


def _quiet_dask() -> None:
    for name in ("distributed", "distributed.nanny", "distributed.worker", "distributed.scheduler",
                 "distributed.core", "distributed.comm", "tornado", "bokeh"):
        logging.getLogger(name).setLevel(logging.CRITICAL)


def default_workers() -> int:
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not on Linux
        return max(1, os.cpu_count() or 1)


class Campaign:
    """A Monte-Carlo campaign or fleet reduction: the data reductions of a config (one per
    grid point), each estimated by every method, executed on Dask.

    Build it from a file (:meth:`from_toml`), a dict of the same schema (:meth:`from_dict`)
    or a checked :class:`~flightid.runs.config.Config`.
    """

    def __init__(self, config: Config):
        if config.validation is not None:  # a campaign's table has no place for it: refuse, don't ignore
            raise FlightIDError(f"{config.source}: [validation] is for flightid run (one data reduction and its "
                                "report); a campaign does not validate")
        if config.repeatability is not None:  # the same: its per-flight estimates have no place in the table
            raise FlightIDError(f"{config.source}: [repeatability] is for flightid run (one data reduction and its "
                                "report); a campaign's runs are the flights of its own Monte-Carlo")
        if config.proof_of_match is not None:  # the same: its exported models have no place in the table
            raise FlightIDError(f"{config.source}: [proof_of_match] is for flightid run (one data reduction and its "
                                "report); a campaign does not export its estimates")
        if config.structure is not None:  # the same: its structure.md and model.toml have no place in the table
            raise FlightIDError(f"{config.source}: [structure] is for flightid run (one data reduction and its "
                                "report); in a campaign name the model file in each method (model = \"FILE\")")
        self.config = config
        self.reductions = config.reductions
        self.methods = config.methods
        self.name = config.title or (Path(config.source).stem if config.source.endswith(".toml") else "campaign")
        reference = (config.reference or {}).get("values")
        self.ids = [run_id(r, self.methods, config.reconstruction, reference) for r in self.reductions]

    @classmethod
    def from_toml(cls, path: str | os.PathLike) -> "Campaign":
        return cls(read_config(path))

    @classmethod
    def from_dict(cls, data: dict, base_dir: str | os.PathLike = ".") -> "Campaign":
        return cls(Config.from_dict(data, base_dir, "campaign"))

    def task(self, i: int) -> dict:
        reference = (self.config.reference or {}).get("values")
        return task(self.reductions[i], self.methods, self.config.reconstruction, self.config.truth, reference)

    def describe(self) -> dict:
        return {"name": self.name, "description": " ".join(self.config.description), "config": self.config.source,
                "methods": [m.to_dict() for m in self.methods], "reconstruction": self.config.reconstruction,
                "runs": [{"run_id": i, **r.to_dict()} for i, r in zip(self.ids, self.reductions)]}

    # ---- output folder ------------------------------------------------------------
    @staticmethod
    def check_output(out: Path, resume: bool, force: bool) -> bool:
        """Refuse, before any work, an output folder that cannot be written or that holds
        results neither ``resume`` nor ``force`` allows; whether it holds results."""
        if resume and force:
            raise FlightIDError("--resume keeps the finished runs and --force discards them; give one of them")
        check_folder_writable(out)
        existing = bool(RunStore(out).done()) or (out / RESULTS_FILE).exists() or (out / RESULTS_CSV).exists()
        if existing and not resume and not force:
            raise FlightIDError(f"output {out} already holds campaign results; use --resume to continue "
                                "it or --force to start again")
        return existing

    def _prepare(self, out: Path, resume: bool, force: bool) -> RunStore:
        existing = self.check_output(out, resume, force)
        store = RunStore(out)
        if existing and not resume:
            if store.dir.exists():
                shutil.rmtree(store.dir)
            for f in (RESULTS_FILE, RESULTS_CSV, SUMMARY_FILE):
                (out / f).unlink(missing_ok=True)
        out.mkdir(parents=True, exist_ok=True)
        atomic_write({out / CAMPAIGN_FILE: to_json(self.describe())})
        return store

    # ---- execution -------------------------------------------------------------------
    def run(self, output_dir: str | os.PathLike, scheduler: str | None = None, workers: int | None = None,
            resume: bool = False, force: bool = False, progress: bool = True) -> CampaignResult:
        """Compute every run that has no result file yet and write the table and summary.

        ``scheduler``: address of an existing Dask scheduler (its workers need flightid
        installed, and the record files for record runs); otherwise a local cluster with
        ``workers`` processes (default one per core).
        """
        t_start = time.perf_counter()
        out = Path(output_dir)
        if workers is not None and workers < 1:
            raise FlightIDError(f"--workers must be at least 1, got {workers}")
        if workers is not None and scheduler:
            raise FlightIDError("--workers sizes the local cluster; with --scheduler the cluster's own workers run")
        store = self._prepare(out, resume, force)
        done = store.done()
        todo = [(i, k) for k, i in enumerate(self.ids) if i not in done]
        reused = [i for i in self.ids if i in done]
        stale = sorted(done - set(self.ids))  # files of runs this campaign no longer has (config changed)
        computed, incomplete, n_workers, closing = [], [], 0, None
        self.compute_s = self.startup_s = 0.0
        if todo:
            computed, incomplete, n_workers, closing = self._compute(todo, store, scheduler, workers, progress)
        try:
            result = self.collect(out, store)
        finally:
            if closing is not None:
                closing.join()
        result.computed, result.reused, result.incomplete, result.stale = computed, reused, incomplete, stale
        result.wall_time_s, result.workers = time.perf_counter() - t_start, n_workers
        result.compute_s, result.startup_s = self.compute_s, self.startup_s
        return result

    def _compute(self, todo, store: RunStore, scheduler, workers, progress):
        """Run ``todo`` [(run id, index)] on the cluster; (computed, incomplete, number of
        workers, the thread closing the cluster)."""
        _quiet_dask()
        t_start = time.perf_counter()
        client, cluster = _connect(scheduler, workers)
        try:
            n_workers = _worker_count(client, workers)
            self._warm(client)
            self.startup_s = time.perf_counter() - t_start
            t_compute = time.perf_counter()
            try:
                computed, incomplete = self._gather(client, todo, store, progress)
            finally:
                self.compute_s = time.perf_counter() - t_compute
        except BaseException as exc:
            _close(client, cluster)
            if isinstance(exc, KeyboardInterrupt):
                print(f"flightid: campaign interrupted; {len(store.done())} of {len(self.ids)} runs are saved in "
                      f"{store.dir}; run again with --resume to finish it", flush=True)
            raise
        # Stopping the workers takes a second or two of waiting: done while the table is built.
        closing = threading.Thread(target=_close, args=(client, cluster), daemon=True)
        closing.start()
        return computed, incomplete, n_workers, closing

    def _warm(self, client) -> None:
        """Import the toolkit and load the compiled kernels on every worker before the runs, so
        that no run carries it and the first runs are as fast as the others."""
        simulated = [r.source for red in self.reductions for r in red.records if r.simulated]
        models, cases = sorted({s["model"] for s in simulated}), sorted({s["case"] for s in simulated})
        try:
            client.run(warm_up, [m.to_dict() for m in self.methods], models,
                       self.config.reconstruction is not None, cases)
        except Exception as exc:  # e.g. a remote worker without flightid installed
            raise FlightIDError(f"the Dask workers cannot run flightid: {_one_line(exc)}") from None

    def _gather(self, client, todo, store: RunStore, progress: bool):
        """Submit the runs, longest first (so that no long run is left alone at the end), and
        write each result as it arrives."""
        from distributed import as_completed  # deferred: dask.distributed is heavy and only a campaign run needs it

        order = sorted(todo, key=lambda item: -expected_cost(self.reductions[item[1]]))
        futures = {client.submit(execute_run, rid, self.task(k), key=f"flightid-run-{rid}", pure=False): rid
                   for rid, k in order}
        bar = _progress_bar(len(todo), len(self.ids) - len(todo), progress)
        computed, incomplete, failed = [], [], 0
        try:
            for fut in as_completed(futures):
                rid = futures[fut]
                try:
                    res = fut.result()
                except Exception as exc:  # the machinery failed (e.g. KilledWorker): leave it for --resume
                    incomplete.append(rid)
                    if bar is not None:
                        bar.write(f"run {rid} not completed ({type(exc).__name__}); --resume will retry it")
                    continue
                finally:
                    fut.release()
                store.write(res)
                computed.append(rid)
                failed += res["status"] != "ok"
                if bar is not None:
                    bar.set_postfix(failed=failed, refresh=False)
                    bar.update(1)
        finally:
            if bar is not None:
                bar.close()
            for fut in futures:
                if not fut.done():
                    fut.cancel()
        return computed, incomplete

    # ---- results -------------------------------------------------------------------
    def collect(self, output_dir: str | os.PathLike, store: RunStore | None = None) -> CampaignResult:
        """Build (and write) the table and summary from the run files present, in campaign order."""
        out = Path(output_dir)
        store = store or RunStore(out)
        done = store.done()
        results = [store.read(i) for i in self.ids if i in done]
        table = build_table(results)
        summary = summarize(table)
        files = {out / SUMMARY_FILE: summary.to_csv(index=False, float_format="%.10g", lineterminator="\n")}
        try:
            results_file = out / RESULTS_FILE
            files[results_file] = table_bytes(table)
        except ImportError:  # no pyarrow: the same table as CSV (full float precision)
            results_file = out / RESULTS_CSV
            files[results_file] = table.to_csv(index=False, float_format="%.17g", lineterminator="\n")
        atomic_write(files)
        return CampaignResult(table, summary, out, results_file=results_file)


def _connect(scheduler: str | None, workers: int | None):
    """(client, cluster): a client of the scheduler at ``scheduler``, or of a new local cluster
    of ``workers`` single-threaded processes (the cluster None with a scheduler)."""
    from distributed import Client, LocalCluster  # deferred: dask.distributed is heavy and only a campaign run needs it

    if scheduler:
        try:
            return Client(scheduler, timeout="10s"), None
        except (OSError, TimeoutError) as exc:
            raise FlightIDError(f"cannot reach the Dask scheduler at {scheduler}: {_one_line(exc)}") from None
    import dask  # deferred: as distributed, only when a local cluster is started

    with warnings.catch_warnings(), dask.config.set(QUIET_MONITORS):
        # The dashboard is off; dask still serves /health on 8787 and warns when another
        # cluster on the machine already has that port.
        warnings.filterwarnings("ignore", message="Port .* is already in use")
        cluster = LocalCluster(n_workers=workers or default_workers(), threads_per_worker=1, processes=True,
                               dashboard_address=None, silence_logs=logging.CRITICAL, env=dict(WORKER_ENV))
    return Client(cluster), cluster


def _close(client, cluster) -> None:
    client.close()
    if cluster is not None:
        cluster.close()


def _worker_count(client, workers: int | None) -> int:
    try:
        return len(client.scheduler_info(n_workers=-1).get("workers", {})) or (workers or 0)
    except TypeError:  # older distributed without the n_workers argument
        return len(client.scheduler_info().get("workers", {}))


@functools.lru_cache(maxsize=None)
def _case_duration(case: str) -> float:
    return float(preset(case).duration)


def expected_cost(reduction) -> float:
    """A run's relative cost, for scheduling the long ones first: its number of samples."""
    total = 0.0
    for r in reduction.records:
        s = r.source
        if r.simulated:
            duration = s["duration"] if s["duration"] is not None else _case_duration(s["case"])
            total += duration * s["rate_hz"]
        else:
            try:
                total += os.path.getsize(s["path"]) / 100.0  # about 100 bytes a sample
            except OSError:
                pass
    return total


#: Length of the record each worker fits once before the runs (s of the case-5 inputs).
WARM_UP_SECONDS = 3.0


def warm_up(methods=(), models=(), reconstruction: bool = False, cases=()) -> int:
    """Run on each worker before the first task: import what the runs need and call every
    compiled kernel once (build each preset the runs fly, a short simulation in each model, a
    fit by each method with its own options), so that imports and loading the numba cache are
    part of the start-up, not of the first runs. Returns the pid. Nothing it computes is kept."""
    specs = [MethodSpec.from_dict(m) if isinstance(m, dict) else MethodSpec(m, m) for m in methods]
    if reconstruction:
        import_module("flightid.reconstruction")
    for case in cases:
        preset(case).evaluate(np.zeros(1))  # random inputs draw and filter on first use
    record = None
    for model in sorted(set(models) | {"lateral"}):
        try:
            rec = simulate(preset("case5"), model, duration=WARM_UP_SECONDS, noise_pct=1.0)
            record = rec if model == "lateral" else record
        except Exception:  # a warm-up only: the runs report their own failures
            pass
    for m in specs:
        try:
            make_estimator(m.method, **m.options_for(0)).fit(record)
        except Exception:
            pass
    return os.getpid()


def table_bytes(table: pd.DataFrame) -> bytes:
    buf = io.BytesIO()
    table.to_parquet(buf, index=False)
    return buf.getvalue()


def read_results(path: str | os.PathLike) -> pd.DataFrame:
    """A campaign's results table from its folder or its ``results.parquet`` (or a CSV export)."""
    p = Path(path)
    if p.is_dir():
        p = p / RESULTS_FILE if (p / RESULTS_FILE).exists() or not (p / RESULTS_CSV).exists() else p / RESULTS_CSV
    if not p.exists():
        raise FlightIDError(f"campaign results not found: {p}")
    try:
        if p.suffix == ".csv":
            return _typed(pd.read_csv(p, keep_default_na=False, na_values={c: [""] for c in FLOAT_COLUMNS}))
        return pd.read_parquet(p)
    except Exception as exc:
        raise FlightIDError(f"cannot read campaign results {p}: {str(exc).splitlines()[0]}") from None


def _typed(table: pd.DataFrame) -> pd.DataFrame:
    """A CSV-read table with the dtypes :func:`build_table` gives (strings stay strings)."""
    for c in table.columns:
        if c in FLOAT_COLUMNS:
            table[c] = table[c].astype(float)
        elif c == "identifiable":
            table[c] = table[c].map({"True": True, "False": False, True: True, False: False}).astype("boolean")
        elif c != "seed":
            table[c] = table[c].astype(str)
    return table


def _one_line(exc: BaseException) -> str:
    return f"{type(exc).__name__}: {' '.join(str(exc).split())}"


def _progress_bar(todo: int, already: int, enabled: bool):
    if not enabled:
        return None
    from tqdm import tqdm  # deferred: tqdm is slow to import; only a progress bar needs it

    return tqdm(total=todo, desc=f"runs ({already} done before)" if already else "runs", unit="run",
                dynamic_ncols=True, postfix={"failed": 0})


def campaign_cli(args) -> CampaignResult:
    """``flightid campaign CONFIG.toml [-o DIR] [--scheduler ADDRESS] [--workers N] [--resume] [--force]``."""
    campaign = Campaign.from_toml(args.config)
    if args.output is None and campaign.config.output is None:
        raise FlightIDError(f"{args.config}: no output folder: give -o DIR or output = \"DIR\" in the file")
    out = Path(args.output if args.output is not None else campaign.config.output)
    campaign.check_output(out, args.resume, args.force)  # before the banner and any work
    print(f"campaign '{campaign.name}': {len(campaign.reductions)} runs x {len(campaign.methods)} methods "
          f"({', '.join(m.label for m in campaign.methods)})", flush=True)
    result = campaign.run(out, scheduler=args.scheduler, workers=args.workers, resume=args.resume,
                          force=args.force)
    _print_outcome(result, out)
    if result.incomplete:
        raise FlightIDError(f"{len(result.incomplete)} runs were lost to worker failures; "
                            "run again with --resume to compute them")
    return result


def _print_verdicts(table: pd.DataFrame) -> None:
    """Per condition and method, the sentence on what its remaining error is (bias or scatter)."""
    parts = honesty_parts(table)
    rows = parts[parts["parameter"] == ALL_PARAMETERS]
    if not len(rows):
        return
    print("what the remaining error is (RMS(error/std) split into bias and scatter parts):")
    conds = [c for c in parts.columns if c not in ("method", *PARTS_COLUMNS)]
    for r in rows.to_dict("records"):
        where = ", ".join(f"{c} {r[c]:.3g}" if isinstance(r[c], float) else f"{c} {r[c]}" for c in conds)
        print(f"  {'[' + where + '] ' if where else ''}{r['verdict']}")


def _print_outcome(result: CampaignResult, out: Path) -> None:
    failed = result.failed_runs
    if result.stale:
        print(f"note: {len(result.stale)} run files in {out / RUNS_DIR} belong to no run of this campaign "
              "(runs or methods changed); they are left out of the table")
    print(f"{len(result.computed)} runs computed, {len(result.reused)} reused, {len(failed)} failed, "
          f"in {result.wall_time_s:.1f} s" + (f" on {result.workers} workers (start-up {result.startup_s:.1f} s, "
                                           f"runs {result.compute_s:.1f} s)" if result.workers else ""))
    for rid in failed[:5]:
        msg = result.table.loc[(result.table["run_id"] == rid) & (result.table["status"] == "failed"), "message"]
        print(f"  failed: {rid}: {msg.iloc[0]}")
    if len(failed) > 5:
        print(f"  ... and {len(failed) - 5} more (see the 'message' column)")
    overview = result.honesty()
    if len(overview):
        with pd.option_context("display.width", 160, "display.max_columns", 20):
            print("honesty ratio (mean reported std / actual spread) over the parameters:")
            print(overview.to_string(index=False, float_format=lambda x: f"{x:.3g}"))
    _print_verdicts(result.table)
    print(f"wrote {result.results_file} ({len(result.table)} rows) and {out / SUMMARY_FILE}")
