"""Run a study on Dask: one task per run, rows written as runs finish, resumable, a failed run never stops it.

The client (this process) expands the runs, skips those already in the table, submits the rest to a
``dask.distributed`` scheduler (``scheduler="tcp://host:port"``) or to a ``LocalCluster`` of one single-threaded
worker process per core, and writes each finished run's row at once. FMUs are loaded only by the tasks.
"""

from __future__ import annotations

import contextlib
import os
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from .config import StudyConfig, check_against_fmus, load_config
from .metrics import FAILED, STATUSES
from .table import TableWriter, columns_for, read_table, rewrite
from .worker import execute

#: seconds between two looks at the cluster while runs are pending
POLL_S = 1.0
#: seconds a study waits with pending runs and no worker before it stops (``--worker-timeout``)
WORKER_TIMEOUT_S = 60.0


class ClusterLost(RuntimeError):
    """The Dask cluster has had no worker (or no scheduler) for longer than the study waits."""


@dataclass
class StudyOutcome:
    """What a call of :func:`run_study` left on disk and how the runs ended."""

    table: Path
    figure: Path | None
    manifest: Path
    runs: int  # runs in the study
    ran: int  # runs done by this call
    resumed: int  # runs found finished in the table
    counts: dict[str, int] = field(default_factory=dict)  # status -> runs, over the whole table
    wall_time: float = 0.0
    interrupted: bool = False
    #: why the study stopped before its runs were done (the cluster lost its workers), else None
    stopped: str | None = None

    @property
    def all_failed(self) -> bool:
        """Every run of the table failed (failed, crashed or timeout)."""
        total = sum(self.counts.values())
        return total > 0 and sum(self.counts.get(s, 0) for s in FAILED) == total


def default_out(cfg: StudyConfig) -> Path:
    return Path("results") / "sweeps" / cfg.name


def run_study(
    config,
    out_dir=None,
    scheduler: str | None = None,
    n_workers: int | None = None,
    progress: bool = True,
    retry_failed: bool = False,
    client=None,
    figure: bool = True,
    on_row: Callable[[dict[str, object]], None] | None = None,
    worker_timeout: float = WORKER_TIMEOUT_S,
) -> StudyOutcome:
    """Run (or resume) the study ``config`` (a :class:`StudyConfig`, a TOML path or a built-in study name).

    Writes ``<out>/<name>.csv`` (the table), ``<out>/<name>.png`` (the figure, if the study has one) and
    ``<out>/<name>.json`` (manifest). The study's lock ``<out>/.<name>.lock`` keeps a second call off the same
    table. Every FMU parameter a run sets is checked against the built FMUs before any run starts.
    ``client``: an existing ``distributed.Client`` to use (not closed here). ``on_row(row)`` is called after each
    row is on disk. Ctrl-C (KeyboardInterrupt) stops it with every finished row kept; running it again resumes.
    ``worker_timeout``: seconds to wait with runs pending and no worker before stopping (``outcome.stopped``).
    """
    from ..results_folder import ResultsFolder

    cfg = config if isinstance(config, StudyConfig) else load_config(config)
    out = Path(out_dir) if out_dir is not None else default_out(cfg)
    check_against_fmus(cfg, system_model_descriptions(cfg))
    folder = ResultsFolder(out, f"{cfg.name}.json", option="--out", lock_name=f".{cfg.name}.lock")
    with folder.lock(command=f"vesselpf sweep {cfg.source}"):
        folder.begin({"study": cfg.name, "config": cfg.source}, clear=False)
        return _run_locked(
            cfg, out, folder, scheduler, n_workers, progress, retry_failed, client, figure, on_row, worker_timeout
        )


def _run_locked(cfg, out, folder, scheduler, n_workers, progress, retry_failed, client, figure, on_row, patience):
    table = out / f"{cfg.name}.csv"
    columns = columns_for(cfg.parameter_names())
    runs = cfg.runs()
    done = read_table(table, columns)
    if retry_failed and any(r["status"] in FAILED for r in done.values()):
        done = {k: r for k, r in done.items() if r["status"] not in FAILED}
        rewrite(table, columns, [[r[c] for c in columns] for r in done.values()])
    pending = [r for r in runs if r.key not in done]
    start = time.perf_counter()
    ran, interrupted, stopped = 0, False, None
    if pending:
        ctx = _Pending(cfg, pending, len(runs), len(runs) - len(pending), table, columns, on_row, patience)
        ran, interrupted, stopped = _run_pending(ctx, scheduler, n_workers, progress, client)
    wall = time.perf_counter() - start
    from .table import load_rows

    rows = load_rows(table) if table.exists() else []
    counts = {s: sum(1 for r in rows if r["status"] == s) for s in STATUSES}
    fig = None
    if figure and rows and cfg.figure != "none":
        from .figures import make_figure

        fig = make_figure(cfg, rows, out / f"{cfg.name}.png")
    outcome = StudyOutcome(
        table, fig, folder.manifest, len(runs), ran, len(runs) - len(pending), counts, wall, interrupted, stopped
    )
    _write_manifest(cfg, folder, outcome, scheduler, n_workers)
    return outcome


def system_model_descriptions(cfg: StudyConfig) -> dict[str, object]:
    """component -> fmpy ModelDescription of the study's system (a built-in case is built once here)."""
    import tempfile

    from fmpy import read_model_description

    from ..master.ssd import read_system
    from ..runner import built_case
    from .config import ConfigError

    try:
        spec = read_system(built_case(cfg.system) if cfg.case is not None else cfg.system)
        out = {}
        with tempfile.TemporaryDirectory(prefix="vesselpf_study_") as td:
            for name in spec.components:
                p = Path(td) / f"{name}.fmu"
                p.write_bytes(spec.fmu_bytes(name))
                out[name] = read_model_description(str(p), validate=False)
        return out
    except (ValueError, OSError) as exc:
        raise ConfigError(f"{cfg.source}: [study] system = {cfg.system!r}: {exc}") from None


@dataclass
class _Pending:
    """The runs one call still has to do, and where their rows go."""

    cfg: StudyConfig
    runs: list
    total: int
    initial: int
    table: Path
    columns: list
    on_row: Callable | None
    patience: float


def _client(cfg, scheduler, n_workers):
    """(client, cluster or None) of a scheduler address or a new LocalCluster (one worker process per core)."""
    from distributed import Client, LocalCluster

    if scheduler is not None:
        return Client(scheduler), None
    cluster = LocalCluster(
        n_workers=n_workers or os.cpu_count() or 1, threads_per_worker=1, processes=True, dashboard_address=None
    )
    return Client(cluster), cluster


def _run_pending(ctx: _Pending, scheduler, n_workers, progress, client) -> tuple[int, bool, str | None]:
    """(runs done, interrupted, why the cluster was given up or None)."""
    cluster, own = None, None
    if client is None:
        own, cluster = _client(ctx.cfg, scheduler, n_workers)
        client = own
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=ctx.total, initial=ctx.initial, unit="run", desc=f"study {ctx.cfg.name}", smoothing=0)
    ran, futures = 0, {}
    try:
        with TableWriter(ctx.table, ctx.columns) as writer:
            futures = {client.submit(execute, spec, pure=False): spec for spec in ctx.runs}
            for fut, spec in _finished(client, futures, ctx.patience):
                row = _row(spec, fut)
                writer.write(row)
                ran += 1
                if bar is not None:
                    bar.update(1)
                    bar.set_postfix_str(f"last: {row.get('status')}", refresh=False)
                if ctx.on_row is not None:
                    ctx.on_row(row)
    except KeyboardInterrupt:
        _cancel(futures)
        return ran, True, None
    except ClusterLost as exc:
        _cancel(futures)
        return ran, False, str(exc)
    finally:
        if bar is not None:
            bar.close()
        if own is not None:
            own.close()
        if cluster is not None:
            cluster.close()
    return ran, False, None


def _cancel(futures) -> None:
    for fut in futures:
        with contextlib.suppress(Exception):
            fut.cancel()


def _row(spec, fut) -> dict[str, object]:
    try:
        metrics = fut.result()
    except Exception as exc:  # the task itself failed (e.g. its worker died): recorded, never fatal
        metrics = {"status": "crashed", "error": f"Dask task failed: {type(exc).__name__}: {exc}"}
    return {
        "run_id": spec.run_id,
        "key": spec.key,
        **spec.values,
        "step": spec.step,
        **metrics,
        "parameters": spec.parameters,
    }


def _finished(client, futures: dict, patience: float):
    """Yield (future, spec) as runs finish; :class:`ClusterLost` once runs are pending and the cluster has had no
    worker for ``patience`` seconds (a killed ``dask worker`` would otherwise leave the study waiting forever)."""
    from distributed import wait

    pending = dict(futures)
    watch = _WorkerWatch(client, patience)
    while pending:
        try:
            done = wait(list(pending), timeout=POLL_S, return_when="FIRST_COMPLETED").done
        except TimeoutError:
            done = set()
        for fut in done:
            yield fut, pending.pop(fut)
        if pending:
            watch.check(len(pending))


class _WorkerWatch:
    """The scheduler's workers, looked at between finished runs: a lost worker is named; no worker (or no
    scheduler) for ``patience`` seconds with runs pending raises :class:`ClusterLost`."""

    def __init__(self, client, patience: float):
        self.client, self.patience = client, float(patience)
        self.seen: set[str] = set()
        self.lost: list[str] = []
        self.since: float | None = None

    def workers(self) -> set[str] | None:
        try:
            return set(self.client.run_on_scheduler(_worker_addresses))
        except Exception:  # the scheduler is gone (or not answering)
            return None

    def check(self, pending: int) -> None:
        now = self.workers()
        if now is not None:
            for addr in sorted(self.seen - now):
                self.lost.append(addr)
                print(f"warning: lost Dask worker {addr} ({pending} runs pending)", file=sys.stderr)
            self.seen = now
        if now:
            self.since = None
            return
        self.since = self.since if self.since is not None else time.perf_counter()
        if time.perf_counter() - self.since >= self.patience:
            what = "no Dask scheduler answering" if now is None else "no Dask worker"
            lost = f" (lost: {', '.join(self.lost)})" if self.lost else ""
            raise ClusterLost(
                f"{what} for {self.patience:g} s with {pending} runs pending{lost}; the finished runs are in the "
                f"table: start a worker (or the scheduler) and run the same command again to resume"
            )


def _worker_addresses(dask_scheduler=None) -> list[str]:
    return list(dask_scheduler.workers)


def _write_manifest(cfg, folder, outcome: StudyOutcome, scheduler, n_workers) -> None:
    import dask
    import distributed

    from ..runner import source_hash, versions

    if outcome.interrupted:
        status, reason = "interrupted", "Ctrl-C: the finished runs are in the table"
    elif outcome.stopped:
        status, reason = "failed", outcome.stopped
    elif outcome.all_failed:
        status, reason = "failed", "every run failed (see the table's status and error columns)"
    else:
        status, reason = "complete", None
    doc = {
        "study": cfg.name,
        "status": status,
        "reason": reason,
        "config": cfg.source,
        "system": cfg.system,
        "step": cfg.step,
        "stop": cfg.stop,
        "output_interval": cfg.output_interval,
        "settle_tolerance_m": cfg.settle_tolerance,
        "isolation": cfg.isolation,
        "table": outcome.table.name,
        "figure": outcome.figure.name if outcome.figure else None,
        "runs": outcome.runs,
        "ran_this_call": outcome.ran,
        "resumed_from_table": outcome.resumed,
        "interrupted": outcome.interrupted,
        "counts": outcome.counts,
        "wall_time_s_this_call": outcome.wall_time,
        "scheduler": scheduler or f"LocalCluster({n_workers or os.cpu_count()})",
        "versions": {**versions(), "dask": dask.__version__, "distributed": distributed.__version__},
        "fmu_source_hash": source_hash(),
    }  # the build the client would use (workers build their own)
    folder.finish(doc, files=(), list_files=False)
