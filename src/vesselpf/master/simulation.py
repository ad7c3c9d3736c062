"""Load a system structure, initialise its FMUs and run it with a fixed macro step (the scheme of docs/master.md).

At every communication point t_k the connected outputs are propagated in dependency order (get a batch of outputs,
apply the connection's linear transformation, set the inputs downstream), then every FMU steps from t_k to t_k + h
with its inputs held. Initialization: setupExperiment, parameter start values, enterInitializationMode, the same
propagation, exitInitializationMode, and one more propagation at t_0 before recording.
"""
from __future__ import annotations

import collections
import math
import signal
import tempfile
import threading
import time as _time
from pathlib import Path
from typing import Callable, Dict, List, Optional, Sequence, Tuple

from .component import ComponentInstance, FMICallFailed, write_fmu
from .errors import SimulationError, SystemStructureError, WallClockExceeded
from .graph import Batch, resolve_links, schedule
from .recording import Recorder, Result
from .ssd import check_parameter_values, read_system


def _steps(span: float, h: float, what: str) -> int:
    """Number of macro steps of length ``h`` in ``span``; error unless ``span`` is a whole number of steps."""
    if not (math.isfinite(h) and h > 0):
        raise ValueError(f"macro step {h!r} must be finite and positive")
    if not (math.isfinite(span) and span >= 0):
        raise ValueError(f"{what} {span!r} must be finite and non-negative")
    n = round(span / h)
    if abs(n * h - span) > 1e-9 * max(1.0, span):
        raise ValueError(f"{what} {span!r} s is not a whole number of macro steps of {h!r} s")
    return n


class Simulation:
    """One system structure with its FMUs loaded, connections resolved and propagation order fixed; run once."""

    def __init__(self, system, parameters: Optional[Dict[str, object]] = None):
        self.spec = read_system(system)
        self._tmp = tempfile.TemporaryDirectory(prefix="vesselpf_master_")
        root = Path(self._tmp.name)
        self.components: Dict[str, ComponentInstance] = {}
        try:
            for name, comp in self.spec.components.items():
                fmu = write_fmu(self.spec.fmu_bytes(name), root / "fmus" / name / Path(comp.source).name, name)
                self.components[name] = ComponentInstance(name, fmu, root / "unzipped")
            self.models = {n: c.info for n, c in self.components.items()}
            self.links = resolve_links(self.spec, self.models)
            self.batches: List[Batch] = schedule(self.models, self.links, list(self.spec.components))
            self.order = list(dict.fromkeys([b.component for b in self.batches] + list(self.spec.components)))
            self.parameters = self._collect_parameters(parameters or {})
            check_parameter_values(self.spec, self.parameters, {n: c.md for n, c in self.components.items()})
        except SystemStructureError as exc:  # every structure error names the system file first
            self._tmp.cleanup()
            msg = str(exc)
            raise SystemStructureError(msg if msg.startswith(self.spec.location) else
                                       f"{self.spec.location}: {msg}") from None
        except Exception:
            self._tmp.cleanup()
            raise
        self._used = False

    # -- parameters -------------------------------------------------------------------------------------------------
    def _collect_parameters(self, overrides: Dict[str, object]) -> Dict[str, Dict[str, Tuple[str, str, str]]]:
        """component -> variable -> (type, value text, origin); checks every SSV parameter lands somewhere."""
        out: Dict[str, Dict[str, Tuple[str, str, str]]] = {n: {} for n in self.components}
        landed: Dict[Tuple[str, str], bool] = {}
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
                        raise SystemStructureError(f"{self.spec.location}: {origin}: parameter '{p.name}' is not a "
                                                   f"variable of component '{cname}'")
        for (origin, pname), ok in landed.items():
            if not ok:
                bound = [c for c, comp in self.spec.components.items() if any(o == origin for o, _ in comp.bindings)]
                raise SystemStructureError(f"{origin}: parameter '{pname}' is not a variable of any component it is "
                                           f"bound to ({', '.join(bound)})")
        for key, value in overrides.items():
            cname, _, var = str(key).partition(".")
            if cname not in self.components or not var:
                raise SystemStructureError(f"parameter override '{key}': expected '<component>.<variable>' with a "
                                           f"component of {sorted(self.components)}")
            if var not in self.models[cname].variables:
                raise SystemStructureError(f"parameter override '{key}': component '{cname}' has no variable '{var}'")
            vtype = "Integer" if isinstance(value, int) and not isinstance(value, bool) else None
            out[cname][var] = (vtype, str(value), "override")
        return out

    def applied_parameters(self) -> Dict[str, dict]:
        """'<component>.<variable>' -> {value, origin} of every parameter the run applies."""
        return {f"{c}.{v}": {"value": val, "origin": origin}
                for c, params in self.parameters.items() for v, (_, val, origin) in params.items()}

    # -- propagation plan -------------------------------------------------------------------------------------------
    def _plan(self):
        """[(component, get, [(set, array, [(i, j, factor, offset)])])] for the batches, in order."""
        plan = []
        for b in self.batches:
            get = self.components[b.component].real_getter(b.outputs)
            by_dst: Dict[str, list] = {}
            for ln in b.links:
                by_dst.setdefault(ln.dst, []).append(ln)
            sets = []
            for dst, lns in by_dst.items():
                set_, arr = self.components[dst].real_setter([ln.dst_var for ln in lns])
                maps = [(i, b.outputs.index(ln.src_var), ln.factor, ln.offset) for i, ln in enumerate(lns)]
                sets.append((dst, set_, arr, maps))
            plan.append((b.component, get, sets))
        return plan

    def _extrapolation(self, plan, extrapolate) -> Dict[int, Dict[int, list]]:
        """id(input array) -> {index in the array: [previous value]} of the inputs selected by ``extrapolate``."""
        wanted = set(extrapolate or ())
        found, out = set(), {}
        for b, (_, _, sets) in zip(self.batches, plan):
            by_dst: Dict[str, list] = {}
            for ln in b.links:  # the grouping of _plan: the i-th link into dst fills arr[i]
                by_dst.setdefault(ln.dst, []).append(ln.dst_var)
            for dst, _, arr, _ in sets:
                for i, var in enumerate(by_dst[dst]):
                    for key in (dst, f"{dst}.{var}"):
                        if key in wanted:
                            found.add(key)
                            out.setdefault(id(arr), {})[i] = [None]
        return out

    def _check_extrapolate(self, extrapolate) -> None:
        """ValueError unless every entry names a component with a connected input or a connected input."""
        if isinstance(extrapolate, str):
            raise ValueError(f"extrapolate = {extrapolate!r}: give a list of names, e.g. [{extrapolate!r}]")
        known = {ln.dst for ln in self.links} | {f"{ln.dst}.{ln.dst_var}" for ln in self.links}
        bad = sorted(set(extrapolate or ()) - known)
        if bad:
            raise ValueError(f"extrapolate: {bad} name no connected input (connected: {sorted(known)})")

    # -- run --------------------------------------------------------------------------------------------------------
    def run(self, step: float, stop: float, output_interval: Optional[float] = None,
            csv_path: Optional[Path] = None, progress: Optional[Callable[[float], None]] = None,
            extrapolate: Optional[Sequence[str]] = None, timeout: Optional[float] = None,
            keep_rows: bool = True) -> Result:
        """Run from the SSD's start time to ``stop``; raise :class:`SimulationError` (with partial results) on failure.

        ``timeout``: wall-clock limit [s] for the whole run (see :class:`_Watchdog` for what can be interrupted).

        ``keep_rows=False``: rows go to ``csv_path`` only (long runs; the returned Result holds the last row).
        ``extrapolate``: inputs (``"plant.T_u"``) or whole components (``"plant"``) whose connected inputs get the
        extrapolated midpoint hold instead of the zero-order hold (off by default; docs/performance.md): over the
        step from t_k they hold u_k + (u_k - u_k-1) / 2, the first-order extrapolation of the connected value to
        t_k + h/2 (plain u_k on the first step).
        """
        if self._used:
            raise RuntimeError("a Simulation runs once; create a new one")
        self._used = True
        t0 = self.spec.start_time
        h = float(step)
        n = _steps(float(stop) - t0, h, "simulated time")
        every = _steps(float(output_interval if output_interval is not None else h), h, "output interval")
        if every == 0:
            raise ValueError("output interval must be at least one macro step")
        self._check_extrapolate(extrapolate)

        comps = [self.components[c] for c in self.order]
        names, units = [], []
        for c in comps:
            outs = c.info.outputs
            names += [f"{c.name}.{o}" for o in outs]
            units += [c.info.variables[o].unit or "" for o in outs]
        if timeout is not None and not (math.isfinite(float(timeout)) and float(timeout) > 0):
            raise ValueError(f"wall-clock timeout {timeout!r} must be finite and positive (seconds)")
        rec = Recorder(names, units, csv_path)
        if not keep_rows:  # stream to the CSV only: memory flat in run length; the Result holds the last row
            rec.rows = collections.deque(maxlen=1)
        wall0 = _time.perf_counter()
        where = {"component": None, "call": "", "time": t0}
        watchdog = _Watchdog(float(timeout)) if timeout is not None else None
        deadline = wall0 + float(timeout) if timeout is not None else math.inf

        def timed_out(msg: str) -> str:
            """The message of a failure, rewritten if the watchdog caused it."""
            if watchdog is None or not watchdog.fired:
                return msg
            return (f"component '{where['component']}': {where['call']} exceeded the wall-clock limit of "
                    f"{watchdog.limit:g} s at t = {where['time']:.6g} s (run stopped; last recorded row kept)")

        def not_finite(cname: str, outputs, vals, t: float) -> None:
            """Raise naming the first non-finite output (a sum overflowing to inf is not an error)."""
            bad = [(o, v) for o, v in zip(outputs, vals) if not math.isfinite(v)]
            if bad:
                listed = ", ".join(f"{o} = {v!r}" for o, v in bad)
                raise FMICallFailed(cname, "fmi2GetReal", t, f"output {listed} is not finite; the run stops at the "
                                    f"last good communication point (t = {t - h:.6g} s)" if t > t0 else
                                    f"output {listed} is not finite at the start")

        def finish(complete: bool, error: Optional[str]) -> Result:
            rec.close()
            res = rec.result(complete, error)
            res.parameters = self.applied_parameters()
            res.fmus = {c.name: c.identity() for c in comps}
            res.step, res.stop, res.output_interval = h, float(stop), every * h
            res.wall_time = _time.perf_counter() - wall0
            return res

        try:
            if watchdog is not None:
                watchdog.start()
            for c in comps:
                where.update(component=c.name, call="fmi2Instantiate")
                c.instantiate()
            for c in comps:
                c.setup(t0, float(stop))
                for var, (vtype, text, origin) in self.parameters[c.name].items():
                    c.set_start(var, vtype, text, origin)
            for c in comps:
                c.enter_initialization()
            plan = self._plan()
            foh = self._extrapolation(plan, extrapolate)
            foh_on = [False]  # on from the first communication point after initialization
            outputs_of = {id(p[1]): b.outputs for b, p in zip(self.batches, plan)}
            record_getters = [c.getter(c.info.outputs) for c in comps if c.info.outputs]
            record_owner = [c.name for c in comps for _ in c.info.outputs]

            def propagate_batch(t, cname, get, sets) -> None:
                where.update(component=cname, call="fmi2GetReal", time=t)
                vals = get()
                if not math.isfinite(sum(vals)):
                    not_finite(cname, outputs_of[id(get)], vals, t)
                for dst, set_, arr, maps in sets:
                    for i, j, f, o in maps:
                        arr[i] = f * vals[j] + o
                    ext = foh.get(id(arr)) if foh_on[0] else None
                    if ext is not None:  # extrapolated midpoint hold of the selected inputs
                        for i, prev in ext.items():
                            v = arr[i]
                            if prev[0] is not None:
                                arr[i] = v + 0.5 * (v - prev[0])
                            prev[0] = v
                    where.update(component=dst, call="fmi2SetReal")
                    set_()

            def propagate(t: float) -> None:
                for cname, get, sets in plan:
                    propagate_batch(t, cname, get, sets)

            def record(t: float) -> None:
                row: List[float] = []
                where.update(call="fmi2GetReal (recording)", time=t)
                for g in record_getters:
                    row += g()
                if not math.isfinite(sum(row)):
                    for i, v in enumerate(row):
                        if not math.isfinite(v):
                            not_finite(record_owner[i], [names[i].partition(".")[2]], [v], t)
                rec.record(t, row)

            # initialization: each component leaves initialization mode just before its first outputs are
            # fetched, i.e. after every upstream output it depends on has been set on its inputs (the observer
            # initialises its estimate from its inputs at exit), so outputs are read from initialised FMUs only
            exited = set()
            for cname, get, sets in plan:
                if cname not in exited:
                    where.update(component=cname, call="fmi2ExitInitializationMode")
                    self.components[cname].exit_initialization()
                    exited.add(cname)
                propagate_batch(t0, cname, get, sets)
            for c in comps:
                if c.name not in exited:
                    c.exit_initialization()
            foh_on[0] = bool(foh)
            propagate(t0)
            record(t0)
            for k in range(n):
                t = t0 + k * h
                for c in comps:
                    c.do_step(t, h)
                tn = t0 + (k + 1) * h
                for c in comps:
                    c.time = tn
                propagate(tn)
                if _time.perf_counter() > deadline:
                    where.update(component="*", call="the macro step", time=t)
                    watchdog.fired = True
                    raise WallClockExceeded(watchdog.limit)
                if (k + 1) % every == 0:
                    record(tn)
                    if progress is not None:
                        progress(tn)
        except FMICallFailed as exc:
            if watchdog is not None:
                watchdog.stop()
            where.update(component=exc.component, call=exc.call, time=exc.time)
            msg = timed_out(str(exc))
            res = finish(False, msg)
            self.close()
            raise SimulationError(msg, res, exc.component, exc.call, exc.time) from None
        except (SystemStructureError, KeyboardInterrupt, WallClockExceeded) as exc:
            if watchdog is not None:
                watchdog.stop()
            msg = str(exc) if not isinstance(exc, KeyboardInterrupt) else f"interrupted at t = {where['time']:.6g} s"
            msg = timed_out(msg)
            res = finish(False, msg)
            self.close()
            raise SimulationError(msg, res, where["component"], where["call"], where["time"]) from None
        except Exception as exc:  # an fmpy get/set failure: name the component being handled
            if watchdog is not None:
                watchdog.stop()
            msg = (f"component '{where['component']}': {where['call']} failed at t = {where['time']:.6g} s: "
                   f"{exc}")
            comp = self.components.get(where["component"])
            if comp is not None and comp.messages:
                msg += " FMU log: " + " | ".join(comp.messages)
            msg = timed_out(msg)
            res = finish(False, msg)
            self.close()
            raise SimulationError(msg, res, where["component"], where["call"], where["time"]) from None
        if watchdog is not None:
            watchdog.stop()
        res = finish(True, None)
        self.close()
        return res

    def close(self) -> None:
        for c in self.components.values():
            c.close()
        self._tmp.cleanup()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


class _Watchdog:
    """Wall-clock limit of a run. The master checks it after every macro step; in the main thread of a POSIX process
    a SIGALRM timer also interrupts Python code that runs inside an FMU call (a pythonfmu ``do_step`` that sleeps or
    loops: the handler's exception makes pythonfmu return fmi2Fatal, and the master stops). A call into native code
    that never returns cannot be interrupted in-process: run such FMUs in a subprocess with a kill timeout."""

    def __init__(self, limit: float):
        self.limit = limit
        self.fired = False
        self._armed = False
        self._old = None

    def start(self) -> None:
        if hasattr(signal, "setitimer") and threading.current_thread() is threading.main_thread():
            self._old = signal.signal(signal.SIGALRM, self._handler)
            self._armed = True
            signal.setitimer(signal.ITIMER_REAL, self.limit)

    def _handler(self, signum, frame) -> None:
        if self._armed:
            self.fired = True
            raise WallClockExceeded(self.limit)

    def stop(self) -> None:
        if self._armed:
            self._armed = False
            signal.setitimer(signal.ITIMER_REAL, 0)
            signal.signal(signal.SIGALRM, self._old if self._old is not None else signal.SIG_DFL)


def run(system, step: Optional[float] = None, stop: Optional[float] = None, output_interval: Optional[float] = None,
        csv_path: Optional[Path] = None, parameters: Optional[Dict[str, object]] = None,
        progress: Optional[Callable[[float], None]] = None, timeout: Optional[float] = None) -> Result:
    """Load and run ``system`` (.ssp, folder or .ssd); step/stop/output interval default to the SSD's experiment."""
    sim = Simulation(system, parameters)
    step = step if step is not None else sim.spec.step
    stop = stop if stop is not None else sim.spec.stop_time
    if step is None or stop is None:
        sim.close()
        raise SystemStructureError(f"{sim.spec.location}: no {'macro step' if step is None else 'stop time'} given "
                                   f"and none in the SSD's DefaultExperiment")
    interval = output_interval if output_interval is not None else (sim.spec.output_interval or step)
    return sim.run(step, stop, interval, csv_path, progress, timeout=timeout)
