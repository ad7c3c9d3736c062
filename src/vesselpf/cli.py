"""``vesselpf`` command line: build the FMUs, run and check the case studies, verify against a monolithic solve."""

from __future__ import annotations

import argparse
import sys

from . import __version__


def _build(args) -> int:
    from .results_folder import FolderError, describe_os_error, usable_folder
    from .ssp.systems import build_all

    try:
        usable_folder(args.dest, "--dest")
        paths = build_all(args.dest, ssp=not args.fmus_only)
    except FolderError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        print(f"error: --dest {args.dest}: {describe_os_error(exc)} ({exc.filename or exc})", file=sys.stderr)
        return 2
    for path in paths:
        print(path)
    return 0


def _run(args) -> int:
    from .runner import run_command

    return run_command(args)


def _check(args) -> int:
    from .analysis.conditions import check_command

    return check_command(args)


def _verify(args) -> int:
    from .analysis.verify import verify_command

    return verify_command(args)


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="vesselpf", description=__doc__)
    p.add_argument("--version", action="version", version=f"vesselpf {__version__}")
    sub = p.add_subparsers(dest="command", required=True)

    b = sub.add_parser("build", help="build the FMUs (and the case-study .ssp archives) into dist/")
    b.add_argument("--dest", default="dist", help="output folder (default: dist)")
    b.add_argument("--fmus-only", action="store_true", help="build the .fmu files only")
    b.set_defaults(func=_build)

    r = sub.add_parser("run", help="run a case study (sine, zigzag, ...-limited) or an .ssp/.ssd with the fmpy master")
    r.add_argument(
        "system",
        help="sine | zigzag | sine-limited | zigzag-limited | path/to/system.ssp | path/to/SystemStructure.ssd",
    )
    r.add_argument(
        "--step",
        type=float,
        default=None,
        help="fixed macro step [s] (default: the system's error-controlled steps, or its fixed step if it has none)",
    )
    r.add_argument(
        "--tol",
        type=float,
        default=None,
        help="tolerance of the hold error per nominal value of each coupling signal (error-controlled steps)",
    )
    r.add_argument("--rtol", type=float, default=None, help="relative tolerance of the hold error (default: --tol)")
    r.add_argument("--max-step", type=float, default=None, help="longest error-controlled macro step [s]")
    r.add_argument("--stop", type=float, default=None, help="stop time [s] (default: the case's)")
    r.add_argument("--output-interval", type=float, default=None, help="recording interval [s]")
    r.add_argument("--out", default=None, help="output folder (default: results/<name>)")
    r.add_argument("--no-plots", action="store_true", help="do not draw the figures")
    r.add_argument("--quiet", action="store_true", help="no progress bar")
    r.add_argument(
        "--timeout",
        type=float,
        default=None,
        help="wall-clock limit of the run [s]: stop, keep the partial results (docs/reliability.md)",
    )
    r.set_defaults(func=_run)

    c = sub.add_parser("check", help="print the paper's conditions computed from a case's parameters")
    c.add_argument(
        "case",
        help="a built-in case (sine, zigzag, sine-limited, ...) or a system: .ssp, folder or SystemStructure.ssd",
    )
    c.add_argument("--results", default=None, help="results CSV of a run, for min C_r (Condition 1)")
    c.add_argument("--hull", default=None, help=".ssv with the hull matrices m11 ... b32 at the CG (your own hull)")
    c.set_defaults(func=_check)

    v = sub.add_parser("verify", help="compare the co-simulation with a monolithic solve_ivp of the same loop")
    v.add_argument("case", help="sine | zigzag | sine-limited | zigzag-limited")
    v.add_argument("--step", type=float, default=None, help="macro step [s] (default: the case's)")
    v.add_argument("--stop", type=float, default=None, help="stop time [s]")
    v.add_argument("--convergence", action="store_true", help="also run the macro-step convergence study")
    v.set_defaults(func=_verify)

    from .hulls.swap import add_swap_parser

    add_swap_parser(sub)

    from .hulls.identify import add_identify_parser

    add_identify_parser(sub)

    from .sweep import add_sweep_parser

    add_sweep_parser(sub)
    return p


def main(argv=None) -> int:
    args = parser().parse_args(argv)
    return args.func(args)


def console_main() -> None:
    """The ``vesselpf`` command."""
    sys.exit(main())


if __name__ == "__main__":
    console_main()
