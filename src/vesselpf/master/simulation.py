"""Load a system structure, initialise its FMUs and run it with a fixed macro step (the scheme of docs/master.md).

At every communication point t_k the connected outputs are propagated in dependency order (get a batch of outputs,
apply the connection's linear transformation, set the inputs downstream), then every FMU steps from t_k to t_k + h
with its inputs held. Initialization: setupExperiment, parameter start values, enterInitializationMode, the same
propagation, exitInitializationMode, and one more propagation at t_0 before recording.
"""
from __future__ import annotations

import math
import tempfile
import time as _time
from pathlib import Path
from typing import Callable, Dict, List, Optional, Tuple

from .component import ComponentInstance, FMICallFailed, write_fmu
from .errors import SimulationError, SystemStructureError
from .graph import Batch, resolve_links, schedule
from .recording import Recorder, Result
from .ssd import read_system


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
                fmu = write_fmu(self.spec.fmu_bytes(name), root / "fmus" / name / Path(comp.source).name)
                self.components[name] = ComponentInstance(name, fmu, root / "unzipped")
            self.models = {n: c.info for n, c in self.components.items()}
            self.links = resolve_links(self.spec, self.models)
            self.batches: List[Batch] = schedule(self.models, self.links, list(self.spec.components))
            self.order = list(dict.fromkeys([b.component for b in self.batches] + list(self.spec.components)))
            self.parameters = self._collect_parameters(parameters or {})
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

    # -- run --------------------------------------------------------------------------------------------------------
    def run(self, step: float, stop: float, output_interval: Optional[float] = None,
            csv_path: Optional[Path] = None, progress: Optional[Callable[[float], None]] = None) -> Result:
        """Run from the SSD's start time to ``stop``; raise :class:`SimulationError` (with partial results) on failure."""
        if self._used:
            raise RuntimeError("a Simulation runs once; create a new one")
        self._used = True
        t0 = self.spec.start_time
        h = float(step)
        n = _steps(float(stop) - t0, h, "simulated time")
        every = _steps(float(output_interval if output_interval is not None else h), h, "output interval")
        if every == 0:
            raise ValueError("output interval must be at least one macro step")

        comps = [self.components[c] for c in self.order]
        names, units = [], []
        for c in comps:
            outs = c.info.outputs
            names += [f"{c.name}.{o}" for o in outs]
            units += [c.info.variables[o].unit or "" for o in outs]
        rec = Recorder(names, units, csv_path)
        wall0 = _time.perf_counter()
        where = {"component": None, "call": "", "time": t0}

        def finish(complete: bool, error: Optional[str]) -> Result:
            rec.close()
            res = rec.result(complete, error)
            res.parameters = self.applied_parameters()
            res.fmus = {c.name: c.identity() for c in comps}
            res.step, res.stop, res.output_interval = h, float(stop), every * h
            res.wall_time = _time.perf_counter() - wall0
            return res

        try:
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
            record_getters = [c.getter(c.info.outputs) for c in comps if c.info.outputs]

            def propagate_batch(t, cname, get, sets) -> None:
                where.update(component=cname, call="fmi2GetReal", time=t)
                vals = get()
                for dst, set_, arr, maps in sets:
                    for i, j, f, o in maps:
                        arr[i] = f * vals[j] + o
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
                if (k + 1) % every == 0:
                    record(tn)
                    if progress is not None:
                        progress(tn)
        except FMICallFailed as exc:
            res = finish(False, str(exc))
            self.close()
            raise SimulationError(str(exc), res, exc.component, exc.call, exc.time) from None
        except (SystemStructureError, KeyboardInterrupt) as exc:
            msg = str(exc) if not isinstance(exc, KeyboardInterrupt) else f"interrupted at t = {where['time']:.6g} s"
            res = finish(False, msg)
            self.close()
            raise SimulationError(msg, res, where["component"], where["call"], where["time"]) from None
        except Exception as exc:  # an fmpy get/set failure: name the component being handled
            msg = (f"component '{where['component']}': {where['call']} failed at t = {where['time']:.6g} s: "
                   f"{exc}")
            comp = self.components.get(where["component"])
            if comp is not None and comp.messages:
                msg += " FMU log: " + " | ".join(comp.messages)
            res = finish(False, msg)
            self.close()
            raise SimulationError(msg, res, where["component"], where["call"], where["time"]) from None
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


def run(system, step: Optional[float] = None, stop: Optional[float] = None, output_interval: Optional[float] = None,
        csv_path: Optional[Path] = None, parameters: Optional[Dict[str, object]] = None,
        progress: Optional[Callable[[float], None]] = None) -> Result:
    """Load and run ``system`` (.ssp, folder or .ssd); step/stop/output interval default to the SSD's experiment."""
    sim = Simulation(system, parameters)
    step = step if step is not None else sim.spec.step
    stop = stop if stop is not None else sim.spec.stop_time
    if step is None or stop is None:
        sim.close()
        raise SystemStructureError(f"{sim.spec.location}: no {'macro step' if step is None else 'stop time'} given "
                                   f"and none in the SSD's DefaultExperiment")
    interval = output_interval if output_interval is not None else (sim.spec.output_interval or step)
    return sim.run(step, stop, interval, csv_path, progress)
