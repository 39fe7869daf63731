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

import json
import logging
import os
import shutil
import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import pandas as pd

from ..errors import FlightIDError
from ..records import atomic_write, to_json
from .config import MethodSpec, RunSpec, check_unique, parse_methods, parse_runs, read_config, run_id
from .execute import execute_run
from .table import FLOAT_COLUMNS, build_table, honesty_overview, summarize

#: Environment of local worker processes: one thread each, so that results do not depend on
#: how many threads a BLAS reduction was split over, and workers do not fight for the cores.
WORKER_ENV = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1",
              "NUMBA_NUM_THREADS": "1", "VECLIB_MAXIMUM_THREADS": "1", "NUMEXPR_NUM_THREADS": "1"}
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
    """A Monte-Carlo campaign or fleet reduction: runs x methods, executed on Dask.

    Parameters
    ----------
    runs : run specs, or dicts of run fields (simulation: model, case, speed_kts, ...;
           record: path, window/windows, group, seed); lists in a dict expand as a grid.
    methods : method names or dicts {method, label, options}.
    name : campaign name (for the report).
    """

    def __init__(self, runs, methods=("ls",), name: str = "campaign", description: str = "", config: str = ""):
        self.runs: list[RunSpec] = parse_runs(list(runs))
        if not self.runs:
            raise FlightIDError("a campaign needs at least one run")
        check_unique(self.runs)
        self.methods: list[MethodSpec] = parse_methods(list(methods))
        self.name, self.description, self.config = name, description, config
        self.ids = [run_id(r, self.methods) for r in self.runs]

    @classmethod
    def from_toml(cls, path: str | os.PathLike) -> "Campaign":
        info, runs, methods = read_config(path)
        return cls(runs, methods, name=info["name"], description=info["description"], config=info["config"])

    def describe(self) -> dict:
        return {"name": self.name, "description": self.description, "config": self.config,
                "methods": [m.to_dict() for m in self.methods],
                "runs": [{"run_id": i, **r.to_dict()} for i, r in zip(self.ids, self.runs)]}

    # ---- output folder ------------------------------------------------------------
    def _prepare(self, out: Path, resume: bool, force: bool) -> RunStore:
        if resume and force:
            raise FlightIDError("--resume keeps the finished runs and --force discards them; give one of them")
        store = RunStore(out)
        existing = store.done() or (out / RESULTS_FILE).exists() or (out / RESULTS_CSV).exists()
        if existing and not resume:
            if not force:
                raise FlightIDError(f"output {out} already holds campaign results; use --resume to continue "
                                    "it or --force to start again")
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
        todo = [(i, r) for i, r in zip(self.ids, self.runs) if i not in done]
        reused = [i for i in self.ids if i in done]
        stale = sorted(done - set(self.ids))  # files of runs this campaign no longer has (config changed)
        computed, incomplete, n_workers = [], [], 0
        self.compute_s = self.startup_s = 0.0
        if todo:
            computed, incomplete, n_workers = self._compute(todo, store, scheduler, workers, progress)
        result = self.collect(out, store)
        result.computed, result.reused, result.incomplete, result.stale = computed, reused, incomplete, stale
        result.wall_time_s, result.workers = time.perf_counter() - t_start, n_workers
        result.compute_s = self.compute_s
        return result

    def _compute(self, todo, store: RunStore, scheduler, workers, progress):
        from distributed import Client, LocalCluster, as_completed

        _quiet_dask()
        method_dicts = [m.to_dict() for m in self.methods]
        cluster = None
        computed, incomplete = [], []
        try:
            if scheduler:
                try:
                    client = Client(scheduler, timeout="10s")
                except (OSError, TimeoutError) as exc:
                    raise FlightIDError(f"cannot reach the Dask scheduler at {scheduler}: {_one_line(exc)}") from None
            else:
                n = workers or default_workers()
                with warnings.catch_warnings():
                    # The dashboard is off; dask still serves /health on 8787 and warns when
                    # another cluster on the machine already has that port.
                    warnings.filterwarnings("ignore", message="Port .* is already in use")
                    cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                                           dashboard_address=None, silence_logs=logging.CRITICAL,
                                           env=dict(WORKER_ENV))
                client = Client(cluster)
            try:
                n_workers = len(client.scheduler_info(n_workers=-1).get("workers", {})) or (workers or 0)
            except TypeError:  # older distributed without the n_workers argument
                n_workers = len(client.scheduler_info().get("workers", {}))
            t_warm = time.perf_counter()
            # Import the toolkit (and load the compiled kernels) on every worker before the runs,
            # so that the first runs do not carry it and the time estimate is right from the start.
            try:
                client.run(warm_up, sorted({m.method for m in self.methods}),
                           sorted({r.fields["model"] for r in self.runs if r.kind == "simulation"}))
            except Exception as exc:  # e.g. a remote worker without flightid installed
                client.close()
                raise FlightIDError(f"the Dask workers cannot run flightid: {_one_line(exc)}") from None
            self.startup_s = time.perf_counter() - t_warm
            t_compute = time.perf_counter()
            futures = {}
            for rid, spec in todo:
                fut = client.submit(execute_run, rid, spec.to_dict(), method_dicts, key=f"flightid-run-{rid}",
                                    pure=False)
                futures[fut] = rid
            bar = _progress_bar(len(todo), len(self.ids) - len(todo), progress)
            failed = 0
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
                self.compute_s = time.perf_counter() - t_compute
                if bar is not None:
                    bar.close()
                for fut in futures:
                    if not fut.done():
                        fut.cancel()
                client.close()
        except KeyboardInterrupt:
            n = len(store.done())
            print(f"flightid: campaign interrupted; {n} of {len(self.ids)} runs are saved in {store.dir}; "
                  "run again with --resume to finish it", flush=True)
            raise
        finally:
            if cluster is not None:
                cluster.close()
        return computed, incomplete, n_workers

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
            files[out / RESULTS_FILE] = table_bytes(table)
        except ImportError:  # no pyarrow: the same table as CSV (full float precision)
            files[out / RESULTS_CSV] = table.to_csv(index=False, float_format="%.17g", lineterminator="\n")
        atomic_write(files)
        return CampaignResult(table, summary, out)


def warm_up(methods=(), models=()) -> int:
    """Import what the runs need (run on each worker before the first task); returns the pid."""
    from importlib import import_module

    from ..estimators import estimator_class

    for m in methods:
        estimator_class(m)
    for model in models:
        import_module(f"flightid.simulation.{model}")
    return os.getpid()


def table_bytes(table: pd.DataFrame) -> bytes:
    import io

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
    from tqdm import tqdm

    return tqdm(total=todo, desc=f"runs ({already} done before)" if already else "runs", unit="run",
                dynamic_ncols=True, postfix={"failed": 0})


def campaign_cli(args) -> None:
    """``flightid campaign CONFIG.toml -o DIR [--scheduler ADDRESS] [--workers N] [--resume] [--force]``."""
    campaign = Campaign.from_toml(args.config)
    out = Path(args.output)
    print(f"campaign '{campaign.name}': {len(campaign.runs)} runs x {len(campaign.methods)} methods "
          f"({', '.join(m.label for m in campaign.methods)})", flush=True)
    result = campaign.run(out, scheduler=args.scheduler, workers=args.workers, resume=args.resume,
                          force=args.force)
    failed = result.failed_runs
    if result.stale:
        print(f"note: {len(result.stale)} run files in {out / RUNS_DIR} belong to no run of this campaign "
              "(runs or methods changed); they are left out of the table")
    print(f"{len(result.computed)} runs computed, {len(result.reused)} reused, {len(failed)} failed, "
          f"in {result.wall_time_s:.1f} s" + (f" on {result.workers} workers (runs {result.compute_s:.1f} s)"
                                           if result.workers else ""))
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
    print(f"wrote {out / RESULTS_FILE} ({len(result.table)} rows) and {out / SUMMARY_FILE}")
    if result.incomplete:
        raise FlightIDError(f"{len(result.incomplete)} runs were lost to worker failures; "
                            "run again with --resume to compute them")
