"""Load a system structure, initialise its FMUs and run it with a fixed or an error-controlled macro step
(the scheme of docs/master.md; the error control is :mod:`vesselpf.master.stepping`).

At every communication point t_k the connected outputs are propagated in dependency order (get a batch of outputs,
apply the connection's linear transformation, set the inputs downstream), then every FMU steps from t_k to t_k + h
with its inputs held. Initialization: setupExperiment, parameter start values, enterInitializationMode, the same
propagation, exitInitializationMode, and one more propagation at t_0 before recording.
"""

from __future__ import annotations

import collections
import math
import tempfile
import time as _time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

from .adaptive import AdaptiveStepper
from .component import ComponentInstance, FMICallFailed, write_fmu
from .errors import SimulationError, SystemStructureError, WallClockExceeded
from .graph import Batch, resolve_links, schedule
from .propagation import CallSite, Propagation, check_extrapolate, check_input_names
from .recording import Recorder, RecordingError, Result
from .signals import RunSignals
from .ssd import check_parameter_values, read_system
from .stepping import StepControl

#: most macro steps of one run: more is refused before anything starts (1e9 steps of the case studies' four FMUs
#: would take about a day; docs/master.md)
MAX_STEPS = 10**9


def _steps(span: float, h: float, what: str) -> int:
    """Number of macro steps of length ``h`` in ``span``; error unless ``span`` is a whole number of steps, at most
    :data:`MAX_STEPS`."""
    if not (math.isfinite(h) and h > 0):
        raise ValueError(f"macro step {h!r} must be finite and positive")
    if not (math.isfinite(span) and span >= 0):
        raise ValueError(f"{what} {span!r} must be finite and non-negative")
    if h > span > 0:
        raise ValueError(f"the macro step {h:g} s is longer than the {what} {span:g} s")
    if span / h > MAX_STEPS:
        raise ValueError(
            f"{what} {span:g} s is {span / h:.3g} macro steps of {h:g} s: more than the bound of {MAX_STEPS:.0e}"
        )
    n = round(span / h)
    if abs(n * h - span) > 1e-9 * max(1.0, span):
        raise ValueError(f"{what} {span!r} s is not a whole number of macro steps of {h!r} s")
    return n


@dataclass(frozen=True)
class Experiment:
    """A checked experiment: ``n`` macro steps of ``h`` from ``start``, a row every ``every`` steps; or, with
    ``control``, error-controlled steps and a row every ``interval`` seconds (``h``, ``n``, ``every`` unused)."""

    start: float
    stop: float
    h: float
    n: int
    every: int
    timeout: float | None
    control: StepControl | None = None
    interval: float = 0.0

    @classmethod
    def check(
        cls,
        start: float,
        step: float | StepControl,
        stop: float,
        output_interval: float | None,
        timeout: float | None,
    ) -> Experiment:
        if timeout is not None and not (math.isfinite(float(timeout)) and float(timeout) > 0):
            raise ValueError(f"wall-clock timeout {timeout!r} must be finite and positive (seconds)")
        timeout = None if timeout is None else float(timeout)
        if isinstance(step, StepControl):
            interval = float(output_interval) if output_interval is not None else math.nan
            if not (math.isfinite(interval) and interval > 0):
                raise ValueError(f"error-controlled steps need a finite, positive output interval, not {interval!r}")
            if not (math.isfinite(float(stop)) and float(stop) > start):
                raise ValueError(f"stop time {stop!r} must be finite and after the start time {start!r}")
            return cls(start, float(stop), math.nan, 0, 0, timeout, step.check(), interval)
        h = float(step)
        n = _steps(float(stop) - start, h, "simulated time")
        every = _steps(float(output_interval if output_interval is not None else h), h, "output interval")
        if every == 0:
            raise ValueError("output interval must be at least one macro step")
        return cls(start, float(stop), h, n, every, timeout)

    def time(self, k: int) -> float:
        """The k-th communication point, t_0 + k h (computed, not accumulated)."""
        return self.start + k * self.h


class Simulation:
    """One system structure with its FMUs loaded, connections resolved and propagation order fixed; run once."""

    def __init__(self, system, parameters: dict[str, object] | None = None):
        self.spec = read_system(system)
        self._tmp = tempfile.TemporaryDirectory(prefix="vesselpf_master_")
        root = Path(self._tmp.name)
        self.components: dict[str, ComponentInstance] = {}
        try:
            for name, comp in self.spec.components.items():
                fmu = write_fmu(self.spec.fmu_bytes(name), root / "fmus" / name / Path(comp.source).name, name)
                self.components[name] = ComponentInstance(name, fmu, root / "unzipped")
            self.models = {
                n: c.info.without_feedthrough() if self.spec.components[n].no_feedthrough else c.info
                for n, c in self.components.items()
            }
            self.links = resolve_links(self.spec, self.models)
            self.batches: list[Batch] = schedule(self.models, self.links, list(self.spec.components))
            self.order = list(dict.fromkeys([b.component for b in self.batches] + list(self.spec.components)))
            self.parameters = self._collect_parameters(parameters or {})
            check_parameter_values(self.spec, self.parameters, {n: c.md for n, c in self.components.items()})
        except SystemStructureError as exc:  # every structure error names the system file first
            self._tmp.cleanup()
            msg = str(exc)
            raise SystemStructureError(
                msg if msg.startswith(self.spec.location) else f"{self.spec.location}: {msg}"
            ) from None
        except Exception:
            self._tmp.cleanup()
            raise
        self._used = False
        self.step_log = None  # the StepLog of an error-controlled run

    # -- parameters -------------------------------------------------------------------------------------------------
    def _collect_parameters(self, overrides: dict[str, object]) -> dict[str, dict[str, tuple[str, str, str]]]:
        """component -> variable -> (type, value text, origin); checks every SSV parameter lands somewhere."""
        out: dict[str, dict[str, tuple[str, str, str]]] = {n: {} for n in self.components}
        landed: dict[tuple[str, str], bool] = {}
        for cname, comp in self.spec.components.items():
            variables = self.models[cname].variables
            for origin, values in comp.bindings:
                inline = origin.startswith("inline")
                for p in values:
                    key = (origin, p.name)
                    landed.setdefault(key, False)
                    if p.name in variables:
                        out[cname][p.name] = (p.type, p.value, origin)
                        landed[key] = True
                    elif inline:
                        raise SystemStructureError(
                            f"{self.spec.location}: {origin}: parameter '{p.name}' is not a "
                            f"variable of component '{cname}'"
                        )
        for (origin, pname), ok in landed.items():
            if not ok:
                bound = [c for c, comp in self.spec.components.items() if any(o == origin for o, _ in comp.bindings)]
                raise SystemStructureError(
                    f"{origin}: parameter '{pname}' is not a variable of any component it is "
                    f"bound to ({', '.join(bound)})"
                )
        for key, value in overrides.items():
            cname, _, var = str(key).partition(".")
            if cname not in self.components or not var:
                raise SystemStructureError(
                    f"parameter override '{key}': expected '<component>.<variable>' with a "
                    f"component of {sorted(self.components)}"
                )
            if var not in self.models[cname].variables:
                raise SystemStructureError(f"parameter override '{key}': component '{cname}' has no variable '{var}'")
            vtype = "Integer" if isinstance(value, int) and not isinstance(value, bool) else None
            out[cname][var] = (vtype, str(value), "override")
        return out

    def applied_parameters(self) -> dict[str, dict]:
        """'<component>.<variable>' -> {value, unit, origin} of every parameter the run applies (the unit from the
        FMU's model description, '' if it declares none; origin: the .ssv file, 'inline binding of ...' or
        'override')."""
        return {
            f"{c}.{v}": {"value": val, "unit": self.models[c].variables[v].unit or "", "origin": origin}
            for c, params in self.parameters.items()
            for v, (_, val, origin) in params.items()
        }

    # -- run --------------------------------------------------------------------------------------------------------
    def run(
        self,
        step: float | StepControl,
        stop: float,
        output_interval: float | None = None,
        csv_path: Path | None = None,
        progress: Callable[[float], None] | None = None,
        extrapolate: Sequence[str] | None = None,
        timeout: float | None = None,
        keep_rows: bool = True,
    ) -> Result:
        """Run from the SSD's start time to ``stop``; raise :class:`SimulationError` (with partial results) on failure.

        ``step``: a fixed macro step [s], or a :class:`StepControl` for error-controlled steps (``extrapolate`` then
        unavailable); the steps taken are in ``Result.step_log``.
        ``timeout``: wall-clock limit [s] for the whole run. Ctrl-C and the limit are handled between FMI calls
        (:mod:`vesselpf.master.signals`: a call that hangs is interrupted after a grace time).
        ``keep_rows=False``: rows go to ``csv_path`` only (long runs; the returned Result holds the last row).
        ``extrapolate``: inputs (``"plant.T_u"``) or whole components (``"plant"``) whose connected inputs get the
        extrapolated midpoint hold instead of the zero-order hold (off by default; docs/performance.md): over the
        step from t_k they hold u_k + (u_k - u_k-1) / 2, the first-order extrapolation of the connected value to
        t_k + h/2 (plain u_k on the first step).
        """
        if self._used:
            raise RuntimeError("a Simulation runs once; create a new one")
        self._used = True
        exp = Experiment.check(self.spec.start_time, step, stop, output_interval, timeout)
        check_extrapolate(extrapolate, self.links)
        if exp.control is not None and extrapolate:
            raise ValueError("extrapolate works with a fixed macro step only")
        if exp.control is not None:
            check_input_names("step control: excluded", exp.control.excluded, self.links)
            check_input_names("step control: predicted", exp.control.predicted, self.links)
            check_input_names("step control: nominals", [n for n, _ in exp.control.nominals], self.links)
            ramped = [n for name, pieces in exp.control.ramped for n in (name, *pieces)]
            check_input_names("step control: ramped", ramped, self.links)
        comps = [self.components[c] for c in self.order]
        try:
            rec = Recorder(*self._columns(comps), csv_path)
        except RecordingError as exc:
            self.close()
            raise SimulationError(str(exc), None, None, "writing the results", exp.start) from None
        if not keep_rows:  # stream to the CSV only: memory flat in run length; the Result holds the last row
            rec.rows = collections.deque(maxlen=1)
        site = CallSite(time=exp.start)
        signals = RunSignals(exp.timeout)
        wall0 = _time.perf_counter()
        try:
            signals.__enter__()
            prop = self._initialize(comps, exp, site, extrapolate, signals)
            self._step_all(comps, exp, prop, rec, site, progress, signals)
        except (KeyboardInterrupt, Exception) as exc:  # the one failure path: partial results kept, cause named
            if isinstance(exc, KeyboardInterrupt):
                signals.interrupted = True
            msg, where = self._failure_message(exc, site, signals)
            res = self._finish(rec, comps, exp, wall0, False, msg)
            self.close()
            timed_out = isinstance(exc, WallClockExceeded) or signals.fired
            kind = "interrupted" if signals.interrupted else "timeout" if timed_out else "failed"
            raise SimulationError(msg, res, *where, kind=kind) from None
        else:
            res = self._finish(rec, comps, exp, wall0, True, None)
            self.close()
            if signals.interrupted:  # Ctrl-C while the complete run was being closed: deliver it now
                raise KeyboardInterrupt
            return res
        finally:  # the FMUs are closed (terminate, free) with Ctrl-C still deferred; then the old handlers return
            signals.__exit__(None, None, None)

    @staticmethod
    def _columns(comps: Sequence[ComponentInstance]) -> tuple[list[str], list[str]]:
        """Names ('<component>.<output>') and units of the recorded columns."""
        names, units = [], []
        for c in comps:
            names += [f"{c.name}.{o}" for o in c.info.outputs]
            units += [c.info.variables[o].unit or "" for o in c.info.outputs]
        return names, units

    def _initialize(self, comps, exp: Experiment, site: CallSite, extrapolate, signals: RunSignals) -> Propagation:
        """Instantiate, set up, set the parameters, enter and leave initialization in dependency order."""
        for c in comps:
            site.at(c.name, "fmi2Instantiate")
            c.instantiate()
            _checkpoint(signals, site, f"instantiating '{c.name}'")
        for c in comps:
            site.at(c.name, "fmi2SetupExperiment")
            c.setup(exp.start, exp.stop)
            for var, (vtype, text, origin) in self.parameters[c.name].items():
                c.set_start(var, vtype, text, origin)
        for c in comps:
            site.at(c.name, "fmi2EnterInitializationMode")
            c.enter_initialization()
        _checkpoint(signals, site, "entering initialization")
        prop = Propagation(self.components, self.batches, site, extrapolate, exp.start)
        prop.initialize(exp.start, self.components)
        for c in comps:  # an output an FMU could not compute while initializing (logged, fmi2OK returned)
            c.raise_logged_errors("fmi2GetReal (initialization)")
        return prop

    def _recorder_of(self, comps, rec: Recorder, prop: Propagation, site: CallSite):
        """``record(t)``: every output of every component into the recorder (non-finite values fail, named)."""
        getters = [(c.name, c.getter(c.info.outputs)) for c in comps if c.info.outputs]
        owners = [c.name for c in comps for _ in c.info.outputs]

        def record(t: float) -> None:
            """The row at t: the values the propagation at t fetched for it (``prop(t, record=True)``), the rest now."""
            row: list[float] = []
            fetched, prop.row = prop.row or {}, None
            site.at(site.component, "fmi2GetReal (recording)", t)
            for name, g in getters:
                values = fetched.get(name)
                row += values if values is not None else g()
            if not math.isfinite(sum(row)):
                for i, v in enumerate(row):
                    if not math.isfinite(v):
                        prop.not_finite(owners[i], [rec.names[i].partition(".")[2]], [v], t)
            rec.record(t, row)

        return record

    def _step_all(
        self, comps, exp: Experiment, prop: Propagation, rec: Recorder, site: CallSite, progress, signals: RunSignals
    ) -> None:
        """Propagate and record at t_0, then every macro step: step all FMUs (inputs held), propagate, record."""
        record = self._recorder_of(comps, rec, prop, site)
        prop(exp.start, record=True)
        for c in comps:
            c.raise_logged_errors("fmi2GetReal (initialization)")
        record(exp.start)
        _checkpoint(signals, site, "initialization")
        prop.last_good = exp.start
        if exp.control is not None:
            stepper = AdaptiveStepper(exp.control, comps, prop, site, signals)
            self.step_log = stepper.log
            stepper.run(exp.start, exp.stop, exp.interval, record, progress, lambda t: _between_steps(signals, site, t))
            return
        for k in range(exp.n):
            t, tn = exp.time(k), exp.time(k + 1)
            for c in comps:
                c.do_step(t, exp.h)
            for c in comps:
                c.time = tn
            prop(tn, record=(k + 1) % exp.every == 0)
            _between_steps(signals, site, t)
            if (k + 1) % exp.every == 0:
                record(tn)
                if progress is not None:
                    progress(tn)
            prop.last_good = tn

    def _failure_message(self, exc: BaseException, site: CallSite, signals: RunSignals) -> tuple[str, tuple]:
        """(message, (component, call, time)) of the failure that stopped a run."""
        if isinstance(exc, FMICallFailed):
            site.at(exc.component, exc.call, exc.time)
            msg = str(exc)
        elif isinstance(exc, KeyboardInterrupt):
            msg = f"interrupted at t = {site.time:.6g} s"
        elif isinstance(exc, RecordingError):  # the disk, not a component: the row of t was not written
            msg = f"{exc} (t = {site.time:.6g} s)"
            site.at(None, "writing the results")
        elif isinstance(exc, (SystemStructureError, WallClockExceeded)):
            msg = str(exc)
        else:  # an fmpy get/set failure: name the component being handled
            msg = f"component '{site.component}': {site.call} failed at t = {site.time:.6g} s: {exc}"
            comp = self.components.get(site.component)
            if comp is not None and comp.messages:
                msg += " FMU log: " + " | ".join(comp.messages)
        return signals.describe(msg, site), (site.component, site.call, site.time)

    def _finish(self, rec: Recorder, comps, exp: Experiment, wall0: float, complete: bool, error: str | None) -> Result:
        rec.close()
        res = rec.result(complete, error)
        res.parameters = self.applied_parameters()
        res.fmus = {c.name: c.identity() for c in comps}
        res.step, res.stop, res.output_interval = exp.h, exp.stop, exp.every * exp.h
        if exp.control is not None:
            res.step, res.output_interval = None, exp.interval
            res.step_control, res.step_log = exp.control, self.step_log
        res.wall_time = _time.perf_counter() - wall0
        return res

    def close(self) -> None:
        for c in self.components.values():
            c.close()
        self._tmp.cleanup()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def _between_steps(signals: RunSignals, site: CallSite, t: float) -> None:
    """After the macro step from ``t``: raise a deferred Ctrl-C or an exceeded wall-clock limit."""
    if signals.pending():
        site.at("*", "the macro step", t)
        _checkpoint(signals, site, "the macro step")


def _checkpoint(signals: RunSignals, site: CallSite, call: str) -> None:
    """Between FMI calls: raise a deferred Ctrl-C or an exceeded wall-clock limit (named after ``call``)."""
    if signals.pending():
        site.call = call
        signals.check()


def run(
    system,
    step: float | StepControl | None = None,
    stop: float | None = None,
    output_interval: float | None = None,
    csv_path: Path | None = None,
    parameters: dict[str, object] | None = None,
    progress: Callable[[float], None] | None = None,
    timeout: float | None = None,
) -> Result:
    """Load and run ``system`` (.ssp, folder or .ssd); step/stop/output interval default to the SSD's experiment
    (its error-controlled steps if it declares them, else its fixed stepSize)."""
    sim = Simulation(system, parameters)
    step = step if step is not None else (sim.spec.step_control or sim.spec.step)
    stop = stop if stop is not None else sim.spec.stop_time
    if step is None or stop is None:
        sim.close()
        raise SystemStructureError(
            f"{sim.spec.location}: no {'macro step' if step is None else 'stop time'} given "
            f"and none in the SSD's DefaultExperiment"
        )
    fixed = step if not isinstance(step, StepControl) else None
    interval = output_interval if output_interval is not None else (sim.spec.output_interval or fixed)
    return sim.run(step, stop, interval, csv_path, progress, timeout=timeout)
