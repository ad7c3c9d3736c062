"""Propagating outputs to inputs at a communication point: the plan of batches, and the optional input extrapolation.

A :class:`Propagation` holds, for each batch of the schedule (``graph.schedule``), a fast getter of the batch's
outputs and, per downstream component, a fast setter with the (index, output, factor, offset) of every connection it
feeds. Calling it at time t fetches every batch in order and sets the inputs downstream (zero-order hold), or, for
the inputs selected by ``extrapolate``, their extrapolated midpoint value (docs/performance.md). At an output time
(``record=True``) the last batch of a component fetches all its outputs in the same fmi2GetReal call, where they
are all up to date, and :attr:`Propagation.row` holds them for the recorder (one call per component fewer).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from .component import ComponentInstance, FMICallFailed
from .graph import Batch, Link


@dataclass
class CallSite:
    """Where the master is: the component, FMI call and simulation time of the call in progress (for messages)."""

    component: str | None = None
    call: str = ""
    time: float = 0.0

    def at(self, component: str | None, call: str, time: float | None = None) -> None:
        self.component, self.call = component, call
        if time is not None:
            self.time = time


@dataclass
class _Target:
    """The inputs of one component fed by one batch: setter, its ctypes array, and (i, j, factor, offset) per input
    (array[i] = factor * outputs[j] + offset); ``held``: index in the array -> previous value, for extrapolation."""

    component: str
    set: object
    values: object
    maps: list[tuple[int, int, float, float]]
    held: dict[int, list[float | None]]
    inputs: list[str]
    scales: list[float]


@dataclass
class _Step:
    component: str
    get: object
    outputs: list[str]
    targets: list[_Target]
    #: the component's last batch, where every output is up to date: a getter of its batch outputs followed by its
    #: other outputs, and the position of each of its outputs (recording order) in those values; None: not merged
    get_all: object = None
    order: list[int] | None = None


def check_extrapolate(extrapolate, links: Sequence[Link]) -> None:
    """ValueError unless every entry names a component with a connected input, or a connected input."""
    check_input_names("extrapolate", extrapolate, links, components=True)


def check_input_names(option: str, names, links: Sequence[Link], components: bool = False) -> None:
    """ValueError unless every entry of ``names`` is a connected input '<component>.<input>' (or, with
    ``components``, a component with one); ``option`` names the setting in the message."""
    if isinstance(names, str):
        raise ValueError(f"{option} = {names!r}: give a list of names, e.g. [{names!r}]")
    known = {f"{ln.dst}.{ln.dst_var}" for ln in links} | ({ln.dst for ln in links} if components else set())
    bad = sorted(set(names or ()) - known)
    if bad:
        raise ValueError(f"{option}: {bad} name no connected input (connected: {sorted(known)})")


class Propagation:
    """The propagation plan of one run (see the module docstring)."""

    def __init__(
        self,
        components: dict[str, ComponentInstance],
        batches: Sequence[Batch],
        site: CallSite,
        extrapolate: Sequence[str] | None = None,
        start: float = 0.0,
    ):
        wanted = set(extrapolate or ())
        self.site, self.start = site, start
        self.last_good: float | None = None  # the last communication point completed (set by the stepping loop)
        self.extrapolating = False  # switched on after initialization
        self.steps: list[_Step] = []
        for b in batches:
            by_dst: dict[str, list[Link]] = {}
            for ln in b.links:
                by_dst.setdefault(ln.dst, []).append(ln)
            targets = []
            for dst, lns in by_dst.items():
                set_, arr = components[dst].real_setter([ln.dst_var for ln in lns])
                maps = [(i, b.outputs.index(ln.src_var), ln.factor, ln.offset) for i, ln in enumerate(lns)]
                held = {i: [None] for i, ln in enumerate(lns) if dst in wanted or f"{dst}.{ln.dst_var}" in wanted}
                info, src = components[dst].info, components[b.component].info
                scales = [
                    max(abs(ln.factor) * src.variables[ln.src_var].nominal, info.variables[ln.dst_var].nominal)
                    for ln in lns
                ]
                targets.append(_Target(dst, set_, arr, maps, held, [ln.dst_var for ln in lns], scales))
            self.steps.append(_Step(b.component, components[b.component].real_getter(b.outputs), b.outputs, targets))
        #: component -> its outputs (recording order) fetched by the last propagation with ``record=True``
        self.row: dict[str, list[float]] | None = None
        self._merge_recording(components)

    def _merge_recording(self, components: dict[str, ComponentInstance]) -> None:
        """Give the last batch of each component a getter of all its outputs where they are all Real and up to date
        there: every input they depend on is unconnected or set by an earlier batch."""
        last = {step.component: k for k, step in enumerate(self.steps)}
        connected = {(tg.component, name) for step in self.steps for tg in step.targets for name in tg.inputs}
        set_so_far: set[tuple[str, str]] = set()
        for k, step in enumerate(self.steps):
            info = components[step.component].info
            outputs = info.outputs
            up_to_date = all(
                (step.component, i) not in connected or (step.component, i) in set_so_far
                for o in outputs
                for i in info.depends_on(o)
            )
            if last[step.component] == k and up_to_date and all(info.variables[o].type == "Real" for o in outputs):
                full = step.outputs + [o for o in outputs if o not in step.outputs]
                step.get_all = components[step.component].real_getter(full)
                step.order = [full.index(o) for o in outputs]
            set_so_far.update((tg.component, name) for tg in step.targets for name in tg.inputs)

    def values(self) -> list[float]:
        """Every connected input's value as last set, in plan order (:meth:`input_names`)."""
        return [v for step in self.steps for tg in step.targets for v in tg.values]

    def input_names(self) -> list[str]:
        """'<component>.<input>' of :meth:`values`."""
        return [f"{tg.component}.{name}" for step in self.steps for tg in step.targets for name in tg.inputs]

    def input_scales(self) -> list[float]:
        """Per input of :meth:`values`: the larger FMI nominal of its source output (times |factor|) and itself."""
        return [scale for step in self.steps for tg in step.targets for scale in tg.scales]

    @property
    def extrapolates(self) -> bool:
        return any(t.held for s in self.steps for t in s.targets)

    def batch(self, t: float, step: _Step, record: bool = False) -> None:
        """Fetch one batch at time ``t`` (with ``record``, all of a merged component's outputs, into :attr:`row`) and
        set the inputs it feeds."""
        site = self.site
        site.at(step.component, "fmi2GetReal", t)
        if record and step.get_all is not None:
            vals = step.get_all()
            self.row[step.component] = [vals[i] for i in step.order]
        else:
            vals = step.get()
        if not math.isfinite(sum(vals)):
            self.not_finite(step.component, step.outputs, vals, t)
        for tg in step.targets:
            arr = tg.values
            for i, j, f, o in tg.maps:
                arr[i] = f * vals[j] + o
            if tg.held and self.extrapolating:  # extrapolated midpoint hold of the selected inputs
                for i, prev in tg.held.items():
                    v = arr[i]
                    if prev[0] is not None:
                        arr[i] = v + 0.5 * (v - prev[0])
                    prev[0] = v
            site.at(tg.component, "fmi2SetReal")
            tg.set()

    def __call__(self, t: float, record: bool = False) -> None:
        """Propagate every batch in order at time ``t``; ``record``: an output time (:attr:`row`)."""
        self.row = {} if record else None
        for step in self.steps:
            self.batch(t, step, record)

    def initialize(self, t0: float, components: dict[str, ComponentInstance]) -> None:
        """Leave initialization mode component by component, each just before its first outputs are fetched (after
        every upstream output it depends on has been set), then the components without connected outputs."""
        exited = set()
        for step in self.steps:
            if step.component not in exited:
                self.site.at(step.component, "fmi2ExitInitializationMode")
                components[step.component].exit_initialization()
                exited.add(step.component)
            self.batch(t0, step)
        for name, c in components.items():
            if name not in exited:
                self.site.at(name, "fmi2ExitInitializationMode")
                c.exit_initialization()
        self.extrapolating = self.extrapolates

    def not_finite(self, component: str, outputs, vals, t: float) -> None:
        """Raise naming the first non-finite output (a sum overflowing to inf alone is not an error)."""
        bad = [(o, v) for o, v in zip(outputs, vals) if not math.isfinite(v)]
        if not bad:
            return
        listed = ", ".join(f"{o} = {v!r}" for o, v in bad)
        if t > self.start and self.last_good is not None:
            raise FMICallFailed(
                component,
                "fmi2GetReal",
                t,
                f"output {listed} is not finite; the run stops at the "
                f"last good communication point (t = {self.last_good:.6g} s)",
            )
        raise FMICallFailed(component, "fmi2GetReal", t, f"output {listed} is not finite at the start")
