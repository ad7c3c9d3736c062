"""``simulate`` (Python API) and ``vesselpf run``: run a case study or any .ssp/.ssd with the fmpy master.

Outputs of ``vesselpf run`` (docs/master.md): ``results.csv`` (header row of names, second header row of units),
``manifest.json`` (versions, FMU identities, applied parameters, experiment, wall time, complete flag; written
atomically) and, unless ``--no-plots``, the PNG figures of :mod:`vesselpf.analysis.plots`. On failure the partial
CSV and the manifest (complete = false, the error) are kept and the exit code is non-zero.
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
import os
import signal
import sys
import threading
from dataclasses import dataclass
from pathlib import Path

from . import __version__
from .cases import CASES, CaseStudy
from .master import SimulationError, SystemStructureError
from .master.recording import Result
from .master.simulation import Experiment, Simulation
from .master.stepping import StepControl
from .model.sampled_motion import PREDICT_BY_TREND
from .resources import data_dir
from .results_folder import write_json_atomic  # noqa: F401 - the sweep's manifest writes with it

CSV_NAME = "results.csv"
MANIFEST_NAME = "manifest.json"
#: what a build cache folder holds (part of the cache key): the FMUs and per-topic case archives (built_case)
CACHE_LAYOUT = "fmus + case archives with the per-topic .ssv files"


def source_hash() -> str:
    """sha256 over what goes into the built FMUs and archives (the build cache key): the FMU scripts, the bundled
    package, the build and SSP writing code, and the case folders ``ssp/<case>/``."""
    from .fmu.build import BUNDLED_MODULES, BUNDLED_PACKAGES, package_dir

    pkg = package_dir()
    files = {f"fmus/{p.relative_to(data_dir('fmus')).as_posix()}": p for p in data_dir("fmus").glob("*/*.py")}
    files.update({f"ssp/{p.relative_to(data_dir('ssp')).as_posix()}": p for p in data_dir("ssp").glob("*/*.ss?")})
    code = [
        *(p for n in BUNDLED_PACKAGES for p in (pkg / n).glob("*.py")),
        *(pkg / m for m in BUNDLED_MODULES),
        pkg / "__init__.py",
        *(pkg / "fmu").glob("*.py"),
        *(pkg / "ssp").glob("*.py"),
    ]
    files.update({f"vesselpf/{p.relative_to(pkg).as_posix()}": p for p in code})
    h = hashlib.sha256(CACHE_LAYOUT.encode())
    for name in sorted(files):
        h.update(name.encode())
        h.update(b"\0")
        h.update(files[name].read_bytes())
    return h.hexdigest()[:16]


def cache_dir() -> Path:
    return Path(os.environ.get("VESSELPF_CACHE", Path.home() / ".cache" / "vesselpf"))


def case_archive_path(name: str) -> Path:
    """Where :func:`built_case` keeps the archive of the built-in case ``name`` for the current sources."""
    return cache_dir() / source_hash() / f"{name}.ssp"


def built_case(name: str) -> Path:
    """The .ssp archive of a built-in case, built (``vesselpf.ssp.systems.build_all``) once per source hash."""
    from .ssp.systems import build_all

    ssp = case_archive_path(name)
    dest = ssp.parent
    if not ssp.is_file():
        tmp = dest.with_name(dest.name + f".tmp{os.getpid()}")
        build_all(tmp, ssp=True, merged=False)  # the per-topic .ssv files: each value names the file to edit
        try:
            os.replace(tmp, dest)
        except OSError:  # another process built it meanwhile
            import shutil

            shutil.rmtree(tmp, ignore_errors=True)
    if not ssp.is_file():
        raise FileNotFoundError(f"building the FMUs did not produce {ssp}")
    import zipfile

    for fmu in sorted(dest.glob("*.fmu")):
        with zipfile.ZipFile(fmu) as zf:
            if not any(n.startswith("binaries/") for n in zf.namelist()):
                raise FileNotFoundError(
                    f"{fmu}: built without binaries/ (was pythonfmu imported from an FMU's "
                    f"resources/ in this process?); delete {dest} and rebuild"
                )
    return ssp


def _resolve(system) -> tuple:
    """(path to run, case or None, label) of a built-in name, a :class:`CaseStudy` or a system path (nothing is
    built for a name that is none of them)."""
    if isinstance(system, CaseStudy):
        builtin = system.name in CASES and system.source == CASES[system.name].source
        return (built_case(system.name) if builtin else Path(system.source)), system, system.name
    if isinstance(system, str) and system in CASES:
        return built_case(system), CASES[system], system
    path = Path(system)
    if not path.exists():
        raise SystemStructureError(
            f"{system}: not a built-in case ({', '.join(CASES)}) nor an existing .ssp/.ssd/folder"
        )
    return path, None, path.stem if path.suffix else path.name


def experiment_defaults(case, spec) -> tuple[float | None, float | None, float | None]:
    """(step, stop, output interval) a run uses when none is given: the case's (its system's DefaultExperiment,
    read by :mod:`vesselpf.cases`), else the SSD's."""
    if case is not None:
        return case.step, case.stop_time, case.output_interval
    return spec.step, spec.stop_time, spec.output_interval


def checked_experiment(
    start: float, defaults, step=None, stop=None, output_interval=None, timeout=None, control=None
) -> Experiment:
    """The :class:`~vesselpf.master.simulation.Experiment` of the given values and ``defaults`` (with ``control``, a
    :class:`StepControl`: error-controlled steps); ValueError naming the option (``--step``, ``--stop``, ...)
    otherwise. Nothing is created."""
    d_step, d_stop, d_out = defaults
    step = d_step if step is None else step
    stop = d_stop if stop is None else stop
    if (step is None and control is None) or stop is None:
        raise SystemStructureError(
            f"give the {'step' if stop is not None else 'stop time'}: the SSD's DefaultExperiment has none"
        )
    output_interval = output_interval if output_interval is not None else (d_out or step)
    for option, value in (("--step", step), ("--output-interval", output_interval), ("--timeout", timeout)):
        if value is not None and not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
            raise ValueError(f"{option} {value!r}: must be a finite number of seconds above 0")
    if not (isinstance(stop, (int, float)) and math.isfinite(stop) and stop > start):
        raise ValueError(f"--stop {stop!r}: must be a finite time after the start time {start:g} s")
    if isinstance(control, StepControl):
        if output_interval is None:
            raise ValueError("error-controlled steps need an --output-interval (the system gives none)")
        return Experiment.check(start, control, float(stop), float(output_interval), timeout)
    try:
        return Experiment.check(start, float(step), float(stop), float(output_interval), timeout)
    except ValueError as exc:
        raise ValueError(f"--step {step:g}, --stop {stop:g}, --output-interval {output_interval:g}: {exc}") from None


def _check_tolerances(tolerance=None, rtol=None, max_step=None) -> None:
    """ValueError naming the option unless each given error-control setting is a finite number above 0."""
    for option, value in (("--tol", tolerance), ("--rtol", rtol), ("--max-step", max_step)):
        if value is not None and not (
            isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value) and value > 0
        ):
            raise ValueError(f"{option} {value!r}: must be a finite number above 0")


def _progress_bar(system, start: float, stop: float):
    """A tqdm bar over simulated time and its callback ``progress(t)``."""
    from tqdm import tqdm

    bar = tqdm(
        total=float(stop) - start,
        unit="s",
        desc=f"simulating {Path(str(system)).name}",
        bar_format="{l_bar}{bar}| {n:.0f}/{total:.0f} s [{elapsed}<{remaining}]",
        mininterval=0.5,
    )

    def callback(t):
        bar.update((t - start) - bar.n)  # tqdm throttles the redraws (mininterval)

    return bar, callback


def simulate(
    system,
    step=None,
    stop=None,
    output_interval=None,
    out_dir=None,
    progress=False,
    parameters: dict[str, object] | None = None,
    timeout: float | None = None,
    tolerance: float | None = None,
    rtol: float | None = None,
    max_step: float | None = None,
) -> Result:
    """Run ``system`` ('sine' | 'zigzag' | a :class:`~vesselpf.cases.CaseStudy` | path to .ssp / .ssd / folder)
    and return its :class:`Result`.

    Defaults: the case's (:mod:`vesselpf.cases`, read from its ``.ssv`` files and SSD) for a built-in name or a
    case, the SSD's DefaultExperiment otherwise. ``parameters``: '<component>.<variable>' -> value overrides; for a
    case they go through :meth:`CaseStudy.with_parameters` (the one way to change a case), and a case's own
    overrides are applied too. ``out_dir``: also stream ``results.csv`` there. ``timeout``: wall-clock limit [s]
    of the run (docs/reliability.md). Every argument is checked before anything is built or shown.
    Stepping: ``step`` [s] gives a fixed macro step; without it the system's error-controlled steps (its experiment
    annotation; the built-in cases have them), with ``tolerance``, ``rtol`` and ``max_step`` overriding its settings
    (``tolerance`` alone turns error control on for a system without). ``Result.step_log`` lists the steps taken.
    Raises :class:`vesselpf.master.SimulationError` (``.result`` holds the partial results) if a call fails.
    """
    if isinstance(system, str) and system not in CASES and not Path(system).exists():
        _resolve(system)  # the error naming the built-in cases, before anything is built
    case = system if isinstance(system, CaseStudy) else CASES.get(system) if isinstance(system, str) else None
    if case is not None:
        case = case.with_parameters(parameters)
        parameters = case.overrides
        checked_experiment(0.0, experiment_defaults(case, None), step, stop, output_interval, timeout)
        _check_tolerances(tolerance, rtol, max_step)
    path, _, _ = _resolve(case if case is not None else system)
    sim = Simulation(path, parameters)
    try:
        control = predictions_in_force(stepping_of(sim.spec, step, tolerance, rtol, max_step), sim)
        exp = checked_experiment(
            sim.spec.start_time, experiment_defaults(case, sim.spec), step, stop, output_interval, timeout, control
        )
    except Exception:
        sim.close()
        raise
    csv_path = Path(out_dir) / CSV_NAME if out_dir is not None else None
    label = system if case is None else case.name
    bar, callback = _progress_bar(label, exp.start, exp.stop) if progress else (None, None)
    try:
        step_arg, interval = (exp.control, exp.interval) if exp.control is not None else (exp.h, exp.every * exp.h)
        return sim.run(step_arg, exp.stop, interval, csv_path, callback, timeout=timeout)
    finally:
        if bar is not None:
            bar.close()


def stepping_of(spec, step=None, tolerance=None, rtol=None, max_step=None):
    """The ``step`` argument of ``Simulation.run``: the fixed ``step`` if given, else the system's ``StepControl``
    with the given settings overriding it, else its fixed stepSize (None if it has none)."""
    _check_tolerances(tolerance, rtol, max_step)
    if step is not None:
        return float(step)
    control = spec.step_control
    if control is None and tolerance is None:
        return spec.step
    settings = {"tolerance": tolerance, "relative_tolerance": rtol, "max_step": max_step}
    settings = {k: float(v) for k, v in settings.items() if v is not None}
    return dataclasses.replace(control or StepControl(), **settings).check()


def predictions_in_force(control, sim):
    """``control`` without the predicted inputs of a component that does not extrapolate them as set: an observer or
    controller whose ``predict_pose`` an SSV or override set to another mode than the trend (``PREDICT_BY_TREND``), an
    actuators component whose rudder channel is not a pure rate limit or whose ``command_extrapolation`` is off. It
    holds or carries them on otherwise, and the hold's change is their error (``StepControl.predicted``,
    docs/master.md)."""
    if not isinstance(control, StepControl) or not control.predicted:
        return control

    def value(component: str, name: str) -> float:
        """The parameter as the run sets it: an SSV or override, else the FMU's start value."""
        given = sim.parameters.get(component, {})
        if name in given:
            return float(given[name][1])
        var = sim.components[component].info.variables.get(name)
        return float(var.start) if var is not None and var.start is not None else math.nan

    def extrapolates(component: str) -> bool:
        info = sim.components[component].info if component in sim.components else None
        if info is None:
            return False
        if "predict_pose" in info.variables:  # (a value without a start is NaN: equal to no mode)
            return value(component, "predict_pose") == PREDICT_BY_TREND
        if "command_extrapolation" in info.variables:  # the gear extrapolates only as a pure rate limit
            return (
                value(component, "command_extrapolation") == 1
                and value(component, "rudder_rate") > 0
                and not value(component, "rudder_time_constant") > 0
            )
        return True

    kept = tuple(n for n in control.predicted if extrapolates(n.partition(".")[0]))
    return control if kept == control.predicted else dataclasses.replace(control, predicted=kept)


def versions() -> dict[str, str]:
    import fmpy
    import numpy

    try:
        from importlib.metadata import version

        pfmu = version("pythonfmu")
    except Exception:  # pragma: no cover
        pfmu = "unknown"
    return {
        "vesselpf": __version__,
        "fmpy": getattr(fmpy, "__version__", "unknown"),
        "pythonfmu": pfmu,
        "numpy": numpy.__version__,
        "python": sys.version.split()[0],
    }


#: a run whose min C_r falls below this warns that Condition 1 (C_r > 0) is close to failing (C_r ~ 0.43 on the
#: case studies; at C_r <= 0 the controller cannot evaluate and the run stops)
C_R_WARN = 0.1


def assumption_warnings(case, parameters: dict[str, object] | None = None) -> dict[str, str]:
    """The paper's assumptions and lemma conditions that ``case`` (with overrides) violates: name -> numbers
    (``vesselpf.conditions.evaluate_conditions``). A case the conditions cannot be evaluated for gives one warning."""
    from .analysis.conditions import evaluate_conditions

    try:
        return dict(evaluate_conditions(case.with_parameters(parameters)).warnings)
    except Exception as exc:  # e.g. a singular hull: the run itself will report the FMU's error
        return {"conditions": f"cannot evaluate the paper's conditions: {type(exc).__name__}: {exc}"}


def c_r_warning(result: Result | None, threshold: float = C_R_WARN) -> str | None:
    """A warning if a recorded ``<component>.C_r`` column falls below ``threshold`` (Condition 1: C_r > 0)."""
    if result is None or not len(result.time):
        return None
    for name, col in result.columns.items():
        if name.endswith(".C_r") and len(col):
            i = int(col.argmin())
            if not col[i] > threshold:
                return (
                    f"C_r approaches zero: min {name} = {col[i]:.6g} at t = {result.time[i]:.6g} s is not above "
                    f"{threshold:g} (the yaw-rate reference needs C_r > 0; the controller stops at C_r <= 0)"
                )
    return None


def file_sha256(path) -> str | None:
    """sha256 of a system file (.ssp, or the folder's SystemStructure.ssd and .ssv files) for the manifest."""
    path = Path(path)
    h = hashlib.sha256()
    if path.is_file():
        h.update(path.read_bytes())
    elif path.is_dir():
        for p in sorted([*path.glob("*.ssd"), *path.glob("*.ssv")]):
            h.update(p.name.encode() + b"\0" + p.read_bytes())
    else:
        return None
    return h.hexdigest()


def manifest(
    result: Result | None,
    system: str,
    error: str | None = None,
    warnings: dict[str, str] | None = None,
    extra: dict | None = None,
) -> dict:
    """The manifest of one run (``result`` may be partial or None if nothing ran)."""
    doc = {
        "system": system,
        "versions": versions(),
        "complete": bool(result is not None and result.complete),
        "error": error if error is not None else (result.error if result is not None else None),
        "warnings": dict(warnings or {}),
    }
    doc.update(extra or {})
    if result is not None:
        doc.update(
            {
                "step": result.step,
                "stop": result.stop,
                "output_interval": result.output_interval,
                "wall_time_s": result.wall_time,
                "rows": int(len(result.time)),
                "last_time": float(result.time[-1]) if len(result.time) else None,
                "results": result.csv_path.name if result.csv_path else None,
                "fmus": result.fmus,
                "parameters": result.parameters,
            }
        )
        if result.step_log is not None:
            doc["step_control"] = {**dataclasses.asdict(result.step_control), **result.step_log.summary()}
    return doc


#: exit codes of ``vesselpf run`` by the manifest's status (2: the arguments or the system could not be used)
EXIT_CODES = {"complete": 0, "failed": 1, "timeout": 1, "interrupted": 130, "terminated": 143}


def motion_columns(system) -> dict[str, tuple[str, float, float]]:
    """'plant.x' ... -> (recorded column, factor, offset) of what feeds the controller's measured motion, for a
    system whose plant is not ours (``vesselpf swap-hull``); empty if the controller is fed by our plant's outputs."""
    from .master.ssd import read_system
    from .model.plant import STATE

    spec = read_system(system)
    out = {}
    for c in spec.connections:
        if c.end_element == "controller" and c.end_connector in STATE:
            source = f"{c.start_element}.{c.start_connector}"
            if (source, c.factor, c.offset) != (f"plant.{c.end_connector}", 1.0, 0.0):
                out[f"plant.{c.end_connector}"] = (source, c.factor, c.offset)
    return out


def case_of_system(path) -> CaseStudy | None:
    """The :class:`CaseStudy` of a system file that is a case study (it has a controller with hull matrices and
    gains, e.g. a ``swap-hull`` system), else None."""
    from .cases import load_case
    from .model.hull import MATRIX_ENTRIES

    try:
        case = load_case(path)
        if all(n in case.values.get("controller", {}) for n in MATRIX_ENTRIES):
            case.gains  # noqa: B018 - every gain present
            return case
    except (KeyError, ValueError, SystemStructureError):
        pass
    return None


def owned_files() -> list[str]:
    """The files ``vesselpf run`` writes into its folder besides the manifest: removed before a rerun writes."""
    from .analysis.plots import FIGURES

    return [CSV_NAME, *(name for name, *_ in FIGURES)]


def editable_files(parameters: dict[str, dict], path: Path, case_name: str | None) -> dict[str, dict]:
    """``parameters`` (``Result.parameters``) with, per value, ``file``: the file a user edits to change it
    (``ssp/<case>/<file>.ssv`` of a built-in case; the folder's file; the SSD for an inline binding; None for an
    override) and, for a value inside an ``.ssp``, ``archive``."""
    from .ssp.systems import case_folder

    out = {}
    for key, entry in parameters.items():
        entry = dict(entry)
        origin = str(entry.get("origin", ""))
        inline = origin.startswith("inline")
        if origin == "override":
            entry["file"] = None
        elif case_name is not None:
            folder = case_folder(case_name)
            entry["file"] = str(folder / ("SystemStructure.ssd" if inline else origin))
        elif path.is_dir() or path.suffix.lower() == ".ssd":
            folder = path if path.is_dir() else path.parent
            entry["file"] = str(folder / ("SystemStructure.ssd" if inline else origin))
        else:
            entry["file"], entry["archive"] = ("SystemStructure.ssd" if inline else origin), str(path)
        out[key] = entry
    return out


def check_csv(result: Result | None) -> str | None:
    """Why the results CSV does not hold exactly the run's rows, whole (None if it does)."""
    if result is None or result.csv_path is None:
        return None
    from .master.recording import TornFileError, read_csv

    try:
        read_csv(result.csv_path, rows=len(result.time))
    except (TornFileError, OSError, ValueError, StopIteration) as exc:
        return f"{result.csv_path.name} does not hold the run's rows: {exc}"
    return None


class StopSignals:
    """SIGTERM and SIGHUP handled like Ctrl-C while :attr:`raising` (the master stops at the next communication
    point and the manifest says why); recorded only otherwise (while the manifest is written)."""

    HANDLED = tuple(getattr(signal, n) for n in ("SIGTERM", "SIGHUP") if hasattr(signal, n))

    def __init__(self):
        self.caught: int | None = None
        self.raising = True
        self._old: dict = {}

    def _handler(self, signum, frame) -> None:
        self.caught = signum
        if not self.raising:
            return
        interrupt = signal.getsignal(signal.SIGINT)
        if callable(interrupt):  # whatever Ctrl-C does now: Python's default raises, a master's handler may defer it
            interrupt(signal.SIGINT, frame)
            return
        raise KeyboardInterrupt

    @property
    def name(self) -> str:
        return signal.Signals(self.caught).name if self.caught is not None else ""

    def __enter__(self) -> StopSignals:
        if threading.current_thread() is threading.main_thread():
            self._old = {s: signal.signal(s, self._handler) for s in self.HANDLED}
        return self

    def __exit__(self, *exc) -> None:
        for s, old in self._old.items():
            signal.signal(s, old if old is not None else signal.SIG_DFL)


@dataclass
class RunPlan:
    """The checked arguments of ``vesselpf run``: label, case (None for a system path), system path, out folder."""

    label: str
    case: CaseStudy | None
    path: Path | None
    out: Path
    #: the case whose conditions are checked and drawn: the built-in one, or that of a case-study system file
    #: (``case_of_system``: a swap-hull system)
    analysed: CaseStudy | None = None


def plan_run(args) -> RunPlan:
    """Check every argument of ``vesselpf run`` before anything is created or printed; ValueError naming the
    option. A system file that cannot be read is left to the run (its error goes into the manifest)."""
    from .master.ssd import read_system
    from .results_folder import usable_folder

    label = str(args.system)
    case = CASES.get(label)
    path = None
    if case is None:
        path = Path(label)
        if not path.exists():
            raise ValueError(f"{label}: not a built-in case ({', '.join(CASES)}) nor an existing .ssp/.ssd/folder")
    out = Path(args.out) if args.out else Path("results") / (label if case is not None else path.stem or path.name)
    usable_folder(out, "--out")
    spec = None
    if case is None:
        try:
            spec = read_system(path)
        except SystemStructureError:
            spec = None  # reported by the run, into the manifest
    if case is not None or spec is not None:
        start = spec.start_time if spec is not None else 0.0
        checked_experiment(
            start,
            experiment_defaults(case, spec),
            args.step,
            args.stop,
            args.output_interval,
            getattr(args, "timeout", None),
        )
    return RunPlan(label, case, path, out)


def _simulate_for(plan: RunPlan, args, stop: StopSignals) -> tuple[Result | None, str | None, str, int]:
    """(result, error, status, exit code) of the run itself."""
    try:
        result = simulate(
            args.system,
            step=args.step,
            stop=args.stop,
            output_interval=args.output_interval,
            out_dir=plan.out,
            progress=not args.quiet,
            timeout=getattr(args, "timeout", None),
            tolerance=getattr(args, "tol", None),
            rtol=getattr(args, "rtol", None),
            max_step=getattr(args, "max_step", None),
        )
        return result, None, "complete", 0
    except SimulationError as exc:
        return exc.result, str(exc), exc.kind, EXIT_CODES.get(exc.kind, 1)
    except (SystemStructureError, ValueError, FileNotFoundError) as exc:
        return None, str(exc), "failed", 2
    except KeyboardInterrupt:  # before the master ran (building the FMUs, loading the system)
        return None, "interrupted before the run started", "interrupted", 130
    finally:
        stop.raising = False


def _figures(result: Result | None, plan: RunPlan, args, warnings: dict) -> list[Path]:
    """The figures of a run with more than one row (a failure to write them is a warning, not a traceback)."""
    if result is None or len(result.time) < 2 or args.no_plots:
        return []
    from .analysis.plots import make_figures

    try:
        motion = motion_columns(plan.path) if plan.case is None else {}
        return make_figures(result, plan.out, plan.analysed, motion=motion)
    except (OSError, KeyboardInterrupt) as exc:
        from .results_folder import describe_os_error

        why = describe_os_error(exc) if isinstance(exc, OSError) else "interrupted"
        warnings["figures"] = f"the figures were not all written: {why}"
        return [plan.out / n for n in owned_files() if n.endswith(".png") and (plan.out / n).exists()]


def _conclude(plan: RunPlan, args, outcome, warnings: dict, stop: StopSignals) -> tuple[dict, list[Path], int]:
    """The final manifest and files of a run and its exit code (after the run: C_r warning, figures, CSV check)."""
    result, error, status, code = outcome
    if stop.caught is not None and status in ("interrupted", "failed"):
        status, code = "terminated", EXIT_CODES["terminated"]
        error = f"stopped by {stop.name}: {error}"
    cr = c_r_warning(result)
    if cr is not None:
        warnings["Condition 1"] = cr
        print(f"warning [Condition 1]: {cr}", file=sys.stderr)
    files = [*_figures(result, plan, args, warnings)]
    bad_csv = check_csv(result)
    if bad_csv is not None:
        error = f"{error}; {bad_csv}" if error else bad_csv
        status, code = ("failed", code or 1) if status == "complete" else (status, code)
    if result is not None and result.csv_path is not None and result.csv_path.exists():
        files.append(result.csv_path)
    path = plan.path if plan.case is None else case_archive_path(plan.label)
    extra = {
        "status": status,
        "reason": error,
        "timeout_s": getattr(args, "timeout", None),
        "system_file": str(path),
        "system_sha256": file_sha256(path),
    }
    doc = manifest(result, plan.label, error, warnings, extra)
    doc["complete"] = status == "complete" and bool(doc["complete"])
    if "parameters" in doc:
        doc["parameters"] = editable_files(doc["parameters"], Path(path), plan.label if plan.case else None)
    return doc, files, code


def _command_line(args) -> str:
    """``vesselpf run ...`` as given (for the lock file)."""
    opts = [(f"--{k.replace('_', '-')}", getattr(args, k, None)) for k in ("step", "stop", "output_interval", "out")]
    return " ".join(["vesselpf run", str(args.system), *(f"{o} {v}" for o, v in opts if v is not None)])


def run_command(args) -> int:
    """``vesselpf run``: check the arguments, lock and clear the results folder, simulate, write results.csv and
    the figures, then the manifest (last, atomically, with the status and its reason). Exit code: 0 complete, 1
    the run stopped (a failure or the wall-clock limit), 2 bad arguments or a system that cannot be loaded, 130
    interrupted (Ctrl-C), 143 terminated (SIGTERM/SIGHUP); docs/reliability.md."""
    from .results_folder import FolderError, ResultsFolder, print_notes

    try:
        plan = plan_run(args)
    except (ValueError, FolderError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    folder = ResultsFolder(plan.out, MANIFEST_NAME, owned_files())
    try:
        folder.lock(command=_command_line(args))
        folder.begin({"system": plan.label, "versions": versions()})
    except FolderError as exc:
        folder.unlock()
        print(f"error: {exc}", file=sys.stderr)
        return 2
    with folder, StopSignals() as stop:
        print_notes(folder)
        warnings: dict[str, str] = {}
        plan.analysed = plan.case if plan.case is not None else case_of_system(plan.path)
        if plan.analysed is not None:  # the paper's assumptions for the case's own parameters (its controller's hull)
            warnings.update(assumption_warnings(plan.analysed))
            for name, msg in warnings.items():
                print(f"warning [{name}]: {msg}", file=sys.stderr)
        outcome = _simulate_for(plan, args, stop)
        doc, files, code = _conclude(plan, args, outcome, warnings, stop)
        try:
            folder.finish(doc, files)
        except FolderError as exc:
            print(f"error: {exc}", file=sys.stderr)
            code = code or 1
        if doc["reason"]:
            print(f"error: {doc['reason']}", file=sys.stderr)
        result = outcome[0]
        if not args.quiet:
            for p in files:
                print(p)
            print(plan.out / MANIFEST_NAME)
            if result is not None and result.wall_time is not None:
                print(f"{len(result.time)} rows, wall time {result.wall_time:.1f} s, status: {doc['status']}")
    return code
