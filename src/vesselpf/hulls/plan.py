"""A port map resolved against their model description: connections with unit factors, adapter settings, checks.

:func:`plan_swap` checks every mapped port (exists, causality, type, dimension), that every input of theirs is fed,
and that the loop hull -> controller -> hull is not algebraic; it derives each connection's linear transformation
(explicit in the map, else from the FMI ``BaseUnit`` definitions) and their parameter values. The result, a
:class:`SwapPlan`, is what the system writer (``swap.py``) and the Python-side driver (``driver.py``) both use.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from ..cases import CaseStudy, pivot_initial_to_cg
from ..model.adapters import current_in_body, polar_from_current
from ..model.hull import Vessel, VesselError, cg_to_point
from ..ssp.write import BASE_UNITS, Connector, Unit, Wire, md_units, variable_unit
from .mapping import (
    INITIAL,
    INPUT_SIGNALS,
    QUANTITY_UNITS,
    Mapping,
    PortMap,
    SwapError,
)

#: their-hull component name in the generated system (it plays our "plant", so results read plant.<their name>)
HULL = "plant"
#: the adapter component (``fmus/adapter``), when the map needs one
ADAPTER = "adapter"
#: our unit of the adapter's polar-current outputs
POLAR_UNITS = {"speed": "m/s", "direction": "rad"}


def _dim_text(u: Unit) -> str:
    parts = [f"{d}^{e}" if e != 1 else d for d, e in zip(BASE_UNITS, u.exponents) if e]
    return ".".join(parts) or "1"


@dataclass
class SwapPlan:
    """Everything the generated system needs, resolved against their model description."""

    fmu: Path
    model_identifier: str
    hull_cg: Vessel
    hull_ref: Vessel  # the hull the controller is given (at their point, or at the CG with the adapter)
    mapping: Mapping
    connectors: list[Connector]  # their mapped ports
    #: (kind, our signal) -> the connection to/from theirs; kind: input | output | current (speed, direction)
    wires: dict[tuple[str, str], Wire]
    hull_parameters: list[tuple[str, str, object]]  # their (name, type, value)
    units: dict[str, Unit]  # their unit definitions used by connectors
    constant_slots: dict[str, int]  # their input -> the adapter's constant output number
    initial: tuple[float, ...]  # our motion at the start, as the controller sees it (adapter hold, trial)
    notes: list[str] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    warm_up_steps: int = 0

    @property
    def fmu_name(self) -> str:
        return self.fmu.name

    @property
    def uses_adapter(self) -> bool:
        return self.mapping.needs_adapter(self.warm_up_steps)


class Units:
    """Our units (from our FMUs' model descriptions) and theirs, and the linear map between a port pair."""

    def __init__(self, ours: dict[str, Unit], theirs: dict[str, Unit], label: str, notes: list[str]):
        self.ours, self.theirs, self.label, self.notes = ours, theirs, label, notes

    def our(self, name: str) -> Unit:
        return self.ours.get(name, Unit(name, (0,) * len(BASE_UNITS)))

    def transform(self, m: PortMap, theirs, our_unit: str, to_theirs: bool) -> tuple[float, float]:
        """(factor, offset) of the connection: explicit in the mapping, else from the two units."""
        if m.factor is not None or m.offset is not None:
            return (1.0 if m.factor is None else m.factor), (0.0 if m.offset is None else m.offset)
        ours = self.our(our_unit)
        uname = variable_unit(theirs) or None
        if uname is None:
            self.notes.append(
                f"{self.label}: {theirs.name} declares no unit; taken as {our_unit or '1'} (SI) for {m.signal}"
            )
            return 1.0, 0.0
        u = self.theirs.get(uname)
        if u is None:
            if uname == our_unit:
                return 1.0, 0.0
            raise SwapError(
                f"{self.label}: {theirs.name} has unit {uname!r} without a UnitDefinition; give factor "
                f"and offset for {m.signal} in the mapping"
            )
        if u.exponents != ours.exponents:
            raise SwapError(
                f"{self.label}: {theirs.name} has unit {uname!r} ({_dim_text(u)}) but our {m.signal} is "
                f"{our_unit or '1'} ({_dim_text(ours)}): not the same quantity; check the mapping or give "
                f"an explicit factor"
            )
        if to_theirs:  # theirs = (ours_SI - offset) / factor
            return 1.0 / u.factor, -u.offset / u.factor
        return u.factor, u.offset  # ours_SI = factor * theirs + offset


def their_variables(md, fmu_label: str):
    """name -> fmpy ScalarVariable of an FMI 2.0 co-simulation model description."""
    if md.coSimulation is None:
        raise SwapError(f"{fmu_label}: not a co-simulation FMU (no <CoSimulation> in modelDescription.xml)")
    if not md.fmiVersion.startswith("2."):
        raise SwapError(f"{fmu_label}: FMI {md.fmiVersion}; vesselpf connects FMI 2.0 FMUs")
    return {v.name: v for v in md.modelVariables}


def _listing(vs, causality: str) -> str:
    names = [n for n, v in vs.items() if v.causality == causality]
    return ", ".join(names) if names else "(none)"


def _mapped_ports(mapping: Mapping):
    """(table, port, causality) of every mapped port of theirs."""
    for pm in mapping.inputs.values():
        yield "inputs", pm, "input"
    if mapping.current is not None:
        yield "inputs", mapping.current.speed, "input"
        yield "inputs", mapping.current.direction, "input"
    for name in mapping.constants:
        yield "constants", PortMap(name, name), "input"
    for pm in mapping.outputs.values():
        yield "outputs", pm, "output"


def _port_problems(vs, mapping: Mapping, label: str) -> list[str]:
    """Every mapped port that is missing, of the wrong causality or type; every input of theirs left unfed."""
    problems: list[str] = []
    for table, pm, want in _mapped_ports(mapping):
        v = vs.get(pm.name)
        if v is None:
            problems.append(
                f"[{table}] {pm.signal} = {pm.name!r}: no such variable in {label}; its {want}s are: "
                f"{_listing(vs, want)}"
            )
        elif v.causality != want:
            hint = " (a parameter goes in [parameters])" if v.causality == "parameter" and want == "input" else ""
            problems.append(f"[{table}] {pm.signal} = {pm.name!r}: {label} declares it {v.causality}, not {want}{hint}")
        elif v.type != "Real":
            problems.append(
                f"[{table}] {pm.signal} = {pm.name!r}: {label} declares it {v.type}; only Real is connected"
            )
    fed = set(mapping.their_inputs())
    for n, v in vs.items():
        if v.causality == "input" and n not in fed:
            problems.append(
                f"their input {n!r} is not connected by [inputs] (every input must be fed; our signals "
                f"are {', '.join(mapping.inputs)}; an input nothing of ours drives, such as wind, takes a "
                f"value in [constants])"
            )
    for pname in mapping.parameters:
        v = vs.get(pname)
        if v is None:
            problems.append(
                f"[parameters] {pname!r}: no such variable in {label}; its parameters are: {_listing(vs, 'parameter')}"
            )
        elif v.causality != "parameter":
            hint = " (a constant input goes in [constants])" if v.causality == "input" else ""
            problems.append(f"[parameters] {pname!r}: {label} declares it {v.causality}, not parameter{hint}")
    return problems


def _feedthrough(md, mapping: Mapping, label: str, warnings: list[str]) -> None:
    """With [hull] feedthrough = 'none' on a model description that gives no dependencies, warn why the declaration
    is needed (whether the loop would be algebraic without it depends on the case: ``swap.check_loops``)."""
    mapped = {pm.name for pm in mapping.outputs.values()}
    undeclared = [u.variable.name for u in md.outputs if u.variable.name in mapped and u.dependencies is None]
    if mapping.feedthrough == "none" and undeclared:
        warnings.append(
            f"{label}: its modelDescription.xml gives no 'dependencies' for {', '.join(undeclared)}; FMI 2.0 "
            f"then means each depends on every input, which would make hull -> controller -> hull an "
            f"algebraic loop. [hull] feedthrough = 'none' declares that their outputs do not react to an input "
            f"within a step (true of a hull that integrates its motion): written as an SSD annotation that our "
            f"master reads. If their hull did react at once, our master would feed it last step's controls."
        )


def _hull_at_reference(hull_cg: Vessel, offset: float) -> Vessel:
    hull_ref = hull_cg.moved(offset) if offset else hull_cg
    try:
        hull_ref.validate()
        hull_ref.pivot_offset()
    except VesselError as exc:
        raise SwapError(f"the hull moved to ref_offset = {offset} m cannot be controlled: {exc}") from None
    return hull_ref


def start_quantities(hull_cg: Vessel, case: CaseStudy, mapping: Mapping) -> dict[str, float]:
    """Every quantity a [parameters] entry may name, for ``case``: the hull matrices, the case's start at their
    point (x0 ... r0), at the CG (cg_x0 ...), over ground at their point (ug0, vg0: body axes), ref_offset."""
    cg0 = pivot_initial_to_cg(hull_cg, case.initial_pivot)  # the case's start is a pose of the pivot point
    theirs = cg_to_point(cg0, mapping.ref_offset)
    quantity = dict(hull_cg.as_dict())
    quantity.update(zip(INITIAL, theirs))
    quantity.update({f"cg_{q}": v for q, v in zip(INITIAL, cg0)})
    cu, cv = current_in_body(*case.current1, theirs[2])
    quantity.update({"ug0": theirs[3] + cu, "vg0": theirs[4] + cv, "ref_offset": mapping.ref_offset})
    return quantity


def _their_parameters(vs, mapping: Mapping, units: Units, hull_cg: Vessel, case: CaseStudy):
    """Their parameters: numbers as given, quantities converted from SI to their unit."""
    quantity = start_quantities(hull_cg, case, mapping)
    out: list[tuple[str, str, object]] = []
    for pname, value in mapping.parameters.items():
        v = vs[pname]
        if v.type not in ("Real", "Integer"):
            raise SwapError(f"{mapping.source}: [parameters] {pname!r} is {v.type}; only Real and Integer")
        if isinstance(value, tuple):
            qname, factor = value
            si = quantity[qname]
            qunit = QUANTITY_UNITS.get(qname.removeprefix("cg_"))
            if factor is not None:
                value = si * factor
            elif qunit is None:  # hull matrices: SI in the .ssv, taken as SI in their FMU
                value = si
            else:  # theirs = f * SI + o, from their unit definition
                f, o = units.transform(PortMap(qname, pname), v, qunit, True)
                value = f * si + o
        if v.type == "Integer":
            if float(value) != int(value):
                raise SwapError(f"{mapping.source}: [parameters] {pname!r} is Integer but the value is {value!r}")
            value = int(value)
        out.append((pname, v.type, value))
    return out


def _input_starts(mapping: Mapping, wires, case: CaseStudy) -> list[tuple[str, str, object]]:
    """Start values of their current and constant inputs: the case's initial current and the constants, so that a
    hull that reads them when it initialises (its start over ground, say) sees them in any master's order."""
    vx, vy = case.current1
    if mapping.current is not None:
        pair = polar_from_current(vx, vy, mapping.current.convention)
        keys = [("current", "speed"), ("current", "direction")]
    else:
        pair, keys = (vx, vy), [("input", "V_x"), ("input", "V_y")]
    out = [(wires[k].end_connector, "Real", wires[k].factor * v + wires[k].offset) for k, v in zip(keys, pair)]
    return out + [(name, "Real", value) for name, value in mapping.constants.items()]


def our_units(our_mds: dict[str, object]) -> tuple[dict[str, Unit], dict[str, str]]:
    """(unit name -> Unit, our plant-interface signal -> unit name), from our FMUs' model descriptions."""
    units: dict[str, Unit] = {}
    for md in our_mds.values():
        units.update(md_units(md))
    signal_units = {
        v.name: variable_unit(v) for v in our_mds["plant"].modelVariables if v.causality in ("input", "output")
    }
    signal_units.update(
        {v.name: variable_unit(v) for v in our_mds["controller"].modelVariables if v.name in INPUT_SIGNALS["force"]}
    )
    return units, signal_units


def _wires(vs, mapping: Mapping, units: Units, signal_units: dict[str, str]):
    """(wires, their connectors): every mapped port with the linear transformation of its connection."""
    wires: dict[tuple[str, str], Wire] = {}
    connectors: list[Connector] = []
    for kind, table, to_theirs in (("input", mapping.inputs, True), ("output", mapping.outputs, False)):
        for sig, pm in table.items():
            f, o = units.transform(pm, vs[pm.name], signal_units[sig], to_theirs)
            wires[(kind, sig)] = Wire("", sig, HULL, pm.name, f, o) if to_theirs else Wire(HULL, pm.name, "", sig, f, o)
            connectors.append(Connector(pm.name, kind, "Real", variable_unit(vs[pm.name])))
    if mapping.current is not None:
        for part in ("speed", "direction"):
            pm = getattr(mapping.current, part)
            f, o = units.transform(pm, vs[pm.name], POLAR_UNITS[part], True)
            wires[("current", part)] = Wire(ADAPTER, f"current_{part}", HULL, pm.name, f, o)
            connectors.append(Connector(pm.name, "input", "Real", variable_unit(vs[pm.name])))
    for name in mapping.constants:
        connectors.append(Connector(name, "input", "Real", variable_unit(vs[name])))
    return wires, connectors


def plan_swap(fmu, mapping: Mapping, hull_cg: Vessel, case: CaseStudy, our_mds: dict[str, object]) -> SwapPlan:
    """Resolve ``mapping`` against the FMU's model description; raise :class:`SwapError` on any mismatch.

    ``our_mds``: model descriptions of our FMUs by key (for our units)."""
    from fmpy import read_model_description

    fmu = Path(fmu)
    label = fmu.name
    try:
        md = read_model_description(str(fmu))
    except Exception as exc:
        raise SwapError(f"{fmu}: cannot read modelDescription.xml: {exc}") from None
    vs = their_variables(md, label)
    problems = _port_problems(vs, mapping, label)
    if problems:
        raise SwapError(f"{mapping.source}: does not fit {fmu}:\n  " + "\n  ".join(problems))
    warnings: list[str] = []
    _feedthrough(md, mapping, label, warnings)
    hull_ref = _hull_at_reference(hull_cg, mapping.ref_offset - mapping.adapter_ref_offset)
    notes: list[str] = []
    ours, signal_units = our_units(our_mds)
    units = Units(ours, md_units(md), label, notes)
    wires, connectors = _wires(vs, mapping, units, signal_units)
    parameters = _their_parameters(vs, mapping, units, hull_cg, case) + _input_starts(mapping, wires, case)
    slots = {v: k + 1 for k, v in enumerate(dict.fromkeys(mapping.constants.values()))}
    quantity = start_quantities(hull_cg, case, mapping)
    initial = tuple(quantity[("cg_" if mapping.reference == "adapter" else "") + q] for q in INITIAL)
    used = {c.unit for c in connectors if c.unit in units.theirs}
    return SwapPlan(
        fmu,
        md.coSimulation.modelIdentifier,
        hull_cg,
        hull_ref,
        mapping,
        connectors,
        wires,
        parameters,
        {u: units.theirs[u] for u in used},
        {name: slots[value] for name, value in mapping.constants.items()},
        initial,
        notes,
        warnings,
    )
