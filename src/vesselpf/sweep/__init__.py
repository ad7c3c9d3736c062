"""Parameter sweeps and Monte Carlo studies of the closed loop on Dask (``vesselpf sweep``, docs/sweeps.md).

Python API: ``run_study(config, out_dir=None, scheduler=None, n_workers=None, ...)`` with ``config`` a
:class:`StudyConfig`, a TOML file or a built-in study name (``studies/*.toml``). Command line: register
:func:`add_sweep_parser` on the ``vesselpf`` subparsers.
"""

from __future__ import annotations

import sys

from .config import ConfigError, RunSpec, StudyConfig, builtin_studies, load_config, parse_config
from .study import StudyOutcome, run_study

__all__ = [
    "ConfigError",
    "RunSpec",
    "StudyConfig",
    "StudyOutcome",
    "add_sweep_parser",
    "builtin_studies",
    "load_config",
    "parse_config",
    "run_study",
    "sweep_command",
]


def sweep_command(args) -> int:
    """``vesselpf sweep CONFIG``: 0 if the study finished with at least one run that did not fail (failed runs are
    rows, not errors), 1 if every run failed or the cluster lost its workers, 2 on a bad study or a folder in use,
    130 if interrupted."""
    from ..results_folder import FolderError
    from .table import TableError

    try:
        cfg = load_config(args.config)
        if args.list:
            for spec in cfg.runs():
                print(spec.run_id, spec.key, spec.values)
            return 0
        outcome = run_study(
            cfg,
            out_dir=args.out,
            scheduler=args.scheduler,
            n_workers=args.workers,
            progress=not args.quiet,
            retry_failed=args.retry_failed,
            figure=not args.no_figure,
            worker_timeout=args.worker_timeout,
        )
    except (ConfigError, TableError, FolderError) as exc:
        print(f"vesselpf sweep: {exc}", file=sys.stderr)
        return 2
    counts = ", ".join(f"{n} {s}" for s, n in outcome.counts.items() if n)
    print(
        f"{outcome.table}: {outcome.runs} runs ({outcome.resumed} already in the table, {outcome.ran} run now): "
        f"{counts}; wall time {outcome.wall_time:.1f} s"
    )
    if outcome.figure:
        print(outcome.figure)
    print(outcome.manifest)
    if outcome.interrupted:
        print("interrupted: the finished runs are in the table; run the same command again to resume", file=sys.stderr)
        return 130
    if outcome.stopped:
        print(f"vesselpf sweep: {outcome.stopped}", file=sys.stderr)
        return 1
    if outcome.all_failed:
        print("vesselpf sweep: every run failed; see the status and error columns of the table", file=sys.stderr)
        return 1
    return 0


def add_sweep_parser(subparsers):
    """Add ``sweep`` to the ``vesselpf`` command's subparsers (``argparse`` ``add_subparsers()`` object)."""
    s = subparsers.add_parser(
        "sweep",
        help="run a parameter sweep / Monte Carlo study on Dask (docs/sweeps.md)",
        description="Run a study: each run is a Dask task; rows are written as runs finish, "
        "so running the same command again resumes an interrupted study.",
    )
    s.add_argument("config", help=f"study TOML file, or a built-in study: {', '.join(builtin_studies())}")
    s.add_argument(
        "--scheduler",
        default=None,
        help="Dask scheduler address tcp://host:port (default: a LocalCluster with one worker process per core)",
    )
    s.add_argument("--workers", type=int, default=None, help="LocalCluster worker processes (default: cores)")
    s.add_argument("--out", default=None, help="output folder (default: results/sweeps/<study name>)")
    s.add_argument("--retry-failed", action="store_true", help="run again the runs recorded as failed/crashed/timeout")
    s.add_argument("--no-figure", action="store_true", help="do not draw the figure")
    s.add_argument("--list", action="store_true", help="print the runs of the study and exit")
    s.add_argument("--quiet", action="store_true", help="no progress bar")
    s.add_argument(
        "--worker-timeout",
        type=float,
        default=60.0,
        help="seconds to wait with runs pending and no Dask worker before stopping (default 60)",
    )
    s.set_defaults(func=sweep_command)
    return s


def main(argv=None) -> int:
    """``python -m vesselpf.sweep CONFIG ...`` (the same as ``vesselpf sweep``)."""
    import argparse

    p = argparse.ArgumentParser(prog="vesselpf")
    add_sweep_parser(p.add_subparsers(dest="command", required=True))
    args = p.parse_args(["sweep", *(argv if argv is not None else sys.argv[1:])])
    return args.func(args)
