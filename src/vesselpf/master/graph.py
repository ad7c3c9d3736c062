"""Connections resolved to value references, and the order in which outputs are propagated at a communication point.

The graph has one node per connected variable: output -> input along each connection, and input -> output inside
a component when the output depends on that input (the model description's ``dependencies``; an output without the
attribute depends on every input, as FMI 2.0 says). Outputs are fetched in batches, one component at a time, as soon
as every input they depend on has been set; a cycle of direct feedthroughs is an algebraic loop, reported by name.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from .errors import SystemStructureError
from .ssd import SystemSpec


@dataclass(frozen=True)
class Variable:
    name: str
    vr: int
    causality: str
    variability: str
    type: str
    unit: str | None
    start: str | None
    nominal: float = 1.0  # FMI ``nominal`` (1 if undeclared): the scale of the step control's absolute tolerance


@dataclass
class ModelInfo:
    """What the master needs of one model description."""

    variables: dict[str, Variable]
    #: output name -> names of the inputs it depends on (None: all inputs)
    output_deps: dict[str, frozenset[str] | None]

    @property
    def inputs(self) -> list[str]:
        return [n for n, v in self.variables.items() if v.causality == "input"]

    @property
    def outputs(self) -> list[str]:
        return [n for n, v in self.variables.items() if v.causality == "output"]

    def depends_on(self, output: str) -> frozenset[str]:
        deps = self.output_deps.get(output)
        return frozenset(self.inputs) if deps is None else deps

    def without_feedthrough(self) -> ModelInfo:
        """The same model with no output depending directly on an input (an SSD annotation says so)."""
        return ModelInfo(self.variables, {o: frozenset() for o in self.outputs})


def model_info(md) -> ModelInfo:
    """:class:`ModelInfo` of an fmpy ``ModelDescription``."""
    variables = {}
    for v in md.modelVariables:
        unit = v.declaredType.unit if (v.unit is None and v.declaredType is not None) else v.unit
        nominal = v.nominal if v.nominal is not None else getattr(v.declaredType, "nominal", None)
        variables[v.name] = Variable(
            v.name, v.valueReference, v.causality, v.variability, v.type, unit, v.start, _nominal(nominal)
        )
    deps = {}
    for u in md.outputs:
        deps[u.variable.name] = (
            None if u.dependencies is None else frozenset(d.name for d in u.dependencies if d.causality == "input")
        )
    return ModelInfo(variables, deps)


def _nominal(text) -> float:
    """A model description's ``nominal`` as a positive float; 1 (FMI's default) if absent or unusable."""
    try:
        value = abs(float(text))
    except (TypeError, ValueError):
        return 1.0
    return value if 0.0 < value < float("inf") else 1.0


@dataclass(frozen=True)
class Link:
    """One connection: dst = factor * src + offset."""

    src: str
    src_var: str
    dst: str
    dst_var: str
    factor: float = 1.0
    offset: float = 0.0


@dataclass
class Batch:
    """Outputs of one component fetched together, and the connections they feed."""

    component: str
    outputs: list[str]
    links: list[Link] = field(default_factory=list)


def resolve_links(spec: SystemSpec, models: dict[str, ModelInfo]) -> list[Link]:
    """Check every connection against the SSD connectors and the model descriptions; orient it output -> input."""
    loc = spec.location
    links: list[Link] = []
    fed: dict[tuple[str, str], str] = {}
    for c in spec.connections:
        ends = []
        for elem, conn in ((c.start_element, c.start_connector), (c.end_element, c.end_connector)):
            if elem not in spec.components:
                raise SystemStructureError(f"{loc}: connection {c.label()}: unknown component '{elem}'")
            declared = {k.name: k for k in spec.components[elem].connectors}
            if conn not in declared:
                raise SystemStructureError(
                    f"{loc}: connection {c.label()}: component '{elem}' has no connector '{conn}'"
                )
            var = models[elem].variables.get(conn)
            if var is None:
                raise SystemStructureError(
                    f"{loc}: connection {c.label()}: the FMU of '{elem}' has no variable '{conn}'"
                )
            ends.append((elem, conn, var))
        (a, av, avar), (b, bv, bvar) = ends
        if avar.causality == "output" and bvar.causality == "input":
            src, dst = ends[0], ends[1]
        elif avar.causality == "input" and bvar.causality == "output":
            raise SystemStructureError(
                f"{loc}: connection {c.label()}: reversed: it starts at the input {a}.{av} and ends at the output "
                f"{b}.{bv}; an SSP connection runs from startElement/startConnector (an output) to "
                f"endElement/endConnector (an input): swap start and end"
            )
        else:
            raise SystemStructureError(
                f"{loc}: connection {c.label()}: needs one output and one input, got "
                f"{a}.{av} ({avar.causality}) and {b}.{bv} ({bvar.causality})"
            )
        for elem, conn, var in (src, dst):
            if var.type != "Real":
                raise SystemStructureError(
                    f"{loc}: connection {c.label()}: {elem}.{conn} is {var.type}; only Real connections are supported"
                )
        key = (dst[0], dst[1])
        if key in fed:
            raise SystemStructureError(
                f"{loc}: input {dst[0]}.{dst[1]} is connected twice ({fed[key]} and {c.label()})"
            )
        fed[key] = c.label()
        links.append(Link(src[0], src[1], dst[0], dst[1], c.factor, c.offset))
    for name, m in models.items():
        declared = {k.name for k in spec.components[name].connectors}
        for inp in m.inputs:  # an FMU input the SSD does not declare keeps its start value (SSP: not in the system)
            if inp in declared and (name, inp) not in fed:
                raise SystemStructureError(
                    f"{loc}: input {name}.{inp} is unconnected (declared as a connector but not connected); every "
                    "declared input must be connected"
                )
        for k in spec.components[name].connectors:
            if k.name not in m.variables:
                raise SystemStructureError(
                    f"{loc}: component '{name}': connector '{k.name}' is not a variable of its FMU"
                )
            var = m.variables[k.name]
            if k.kind in ("input", "output") and var.causality != k.kind:
                raise SystemStructureError(
                    f"{loc}: component '{name}': connector '{k.name}' is declared "
                    f"{k.kind} but the FMU variable is {var.causality}"
                )
            if k.type is not None and k.type != var.type:
                raise SystemStructureError(
                    f"{loc}: component '{name}': connector '{k.name}' is declared {k.type} "
                    f"but the FMU variable is {var.type}"
                )
    return links


def schedule(models: dict[str, ModelInfo], links: list[Link], order: list[str]) -> list[Batch]:
    """Batches of connected outputs in an order where every output is fetched after the inputs it depends on are set.

    ``order`` (the SSD's component order) breaks ties. Raises :class:`SystemStructureError` naming an algebraic
    loop (a cycle of direct feedthroughs).
    """
    feeds: dict[tuple[str, str], list[Link]] = {}
    source_of: dict[tuple[str, str], tuple[str, str]] = {}
    for ln in links:
        feeds.setdefault((ln.src, ln.src_var), []).append(ln)
        source_of[(ln.dst, ln.dst_var)] = (ln.src, ln.src_var)
    pending = {comp: [o for o in models[comp].outputs if (comp, o) in feeds] for comp in order}
    fetched: set = set()
    batches: list[Batch] = []

    def ready(comp: str, out: str) -> bool:
        return all(source_of.get((comp, i)) in fetched for i in models[comp].depends_on(out) if (comp, i) in source_of)

    while any(pending.values()):
        progress = False
        for comp in order:
            now = [o for o in pending[comp] if ready(comp, o)]
            if not now:
                continue
            batch = Batch(comp, now, [ln for o in now for ln in feeds[(comp, o)]])
            batches.append(batch)
            fetched.update((comp, o) for o in now)
            pending[comp] = [o for o in pending[comp] if o not in now]
            progress = True
            break  # restart from the first component: keeps the schedule short and deterministic
        if not progress:
            undeclared = [
                f"{c}.{o}" for c, outs in pending.items() for o in outs if models[c].output_deps.get(o) is None
            ]
            why = (
                f"; no 'dependencies' in the model description for {', '.join(undeclared)}: FMI 2.0 reads that as "
                f"'depends on every input' (a hull that integrates its motion can declare otherwise, "
                f"docs/own-hull.md)"
                if undeclared
                else ""
            )
            raise SystemStructureError(
                f"algebraic loop (cycle of direct feedthroughs): {_find_cycle(models, pending, source_of)}{why}"
            )
    return batches


def _find_cycle(models, pending, source_of) -> str:
    """A cycle among the outputs that cannot be fetched, as 'a.y -> b.u -> b.y -> a.u -> a.y'."""

    def preds(node):
        comp, out = node
        for i in sorted(models[comp].depends_on(out)):
            src = source_of.get((comp, i))
            if src is not None and src[1] in pending.get(src[0], ()):
                yield (comp, i), src

    start = next((c, o) for c, outs in pending.items() for o in outs)
    path, seen, node = [start], {start: 0}, start
    while True:
        step = next(preds(node), None)
        if step is None:  # cannot happen when no output is ready; be explicit anyway
            return ", ".join(f"{c}.{o}" for c, outs in pending.items() for o in outs)
        inp, src = step
        path.append(inp)
        if src in seen:
            cyc = path[seen[src] :] + [src]
            cyc.reverse()
            comps = sorted({c for c, _ in cyc})
            return " -> ".join(f"{c}.{v}" for c, v in cyc) + f" (components: {', '.join(comps)})"
        seen[src] = len(path)
        path.append(src)
        node = src
