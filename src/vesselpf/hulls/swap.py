"""``vesselpf swap-hull``: a case-study system with a third-party hull FMU in place of our VesselPlant.

Why: a user's own hull model has its own port names, units and reference point. A mapping file (TOML, see
``docs/own-hull.md``) says which of their variables plays which signal of our plant interface
(``docs/fmu-interfaces.md``), and the hull matrices (an ``.ssv`` with ``m11 ... b32`` at the CG, SI) tell our
controller the model it controls. The result is an SSP 1.0 system (``SystemStructure.ssd`` + ``.ssv`` files, packed
with their FMU and our observer, controller and current FMUs) that ``vesselpf run`` runs like a built-in case.

- Unit differences become ``ssc:LinearTransformation`` on the connection: from an explicit ``factor``/``offset`` in
  the mapping, else from the unit definitions of their ``modelDescription.xml`` (FMI 2.0 ``BaseUnit`` factor and
  offset, dimensions checked against ours).
- A reference point ``ref_offset`` metres ahead of the CG: the observer runs on the kinematics of whatever point it
  is fed (``observer.py``), and the hull model keeps its form at any point on the centre line
  (``Vessel.moved``: H^T M H, H^T D H, H^T B), so the controller is given the hull expressed AT THAT POINT and
  treats the point as its measurement origin; its pivot point is then eps - ref_offset ahead of the measured point,
  i.e. the same physical point. The controller's [X, Y, N] output is then the force about that point.
- Every input of their FMU and every signal of our interface must be mapped; anything missing or misspelt is an
  error naming the port and listing what their model description offers (:class:`SwapError`).
"""

from __future__ import annotations

import math
import shutil
import sys
from dataclasses import dataclass, field
from pathlib import Path

from lxml import etree

from ..cases import CASES, CaseStudy, pivot_initial_to_cg
from ..model.hull import MATRIX_ENTRIES, Vessel, VesselError, cg_to_point
from ..ssp.standard import NS, SSD_NAME
from ..ssp.systems import CASES as SYSTEMS
from ..ssp.write import (
    BASE_UNITS,
    PARAMETER_SET,
    ComponentDoc,
    Connector,
    Unit,
    Wire,
    connectors_of,
    md_units,
    ssd_xml,
    ssv_xml,
    validate,
    variable_unit,
    write_archive,
)

#: their-hull component name in the generated system (it plays our "plant", so results read plant.<their name>)
HULL = "plant"
#: our signals that drive a hull, per input kind, and the signals a hull must provide
INPUT_SIGNALS = {"thrust_rudder": ("T_u", "T_r"), "force": ("X", "Y", "N")}
CURRENT_SIGNALS = ("V_x", "V_y")
OUTPUT_SIGNALS = ("x", "y", "psi", "u_r", "v_r", "r")
#: quantities a [parameters] entry may name, besides the hull matrices m11 ... b32
INITIAL = ("x0", "y0", "psi0", "u0", "v0", "r0")
QUANTITY_UNITS = {"x0": "m", "y0": "m", "psi0": "rad", "u0": "m/s", "v0": "m/s", "r0": "rad/s", "ref_offset": "m"}


class SwapError(ValueError):
    """The mapping, parameter file or FMU cannot make a system; the message names the file, table and port."""


def _dim_text(u: Unit) -> str:
    parts = [f"{d}^{e}" if e != 1 else d for d, e in zip(BASE_UNITS, u.exponents) if e]
    return ".".join(parts) or "1"


# -- the mapping file ----------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class PortMap:
    """One of our signals mapped to their variable; ``factor``/``offset`` explicit (None: from the units)."""

    signal: str
    name: str
    factor: float | None = None
    offset: float | None = None


@dataclass
class Mapping:
    """The parsed mapping file."""

    source: str
    input_kind: str = "thrust_rudder"
    ref_offset: float = 0.0
    inputs: dict[str, PortMap] = field(default_factory=dict)
    outputs: dict[str, PortMap] = field(default_factory=dict)
    parameters: dict[str, float | int | tuple[str, float | None]] = field(default_factory=dict)


def _port(source: str, table: str, signal: str, value) -> PortMap:
    if isinstance(value, str):
        return PortMap(signal, value)
    if isinstance(value, dict):
        unknown = set(value) - {"name", "factor", "offset"}
        if unknown or "name" not in value:
            raise SwapError(
                f"{source}: [{table}] {signal}: expected a variable name or a table with keys name, "
                f"factor, offset; got keys {sorted(value)}"
            )
        nums = {}
        for k in ("factor", "offset"):
            if k in value:
                v = value[k]
                if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                    raise SwapError(f"{source}: [{table}] {signal}.{k} = {v!r} is not a finite number")
                nums[k] = float(v)
        if nums.get("factor", 1.0) == 0.0:
            raise SwapError(f"{source}: [{table}] {signal}.factor must not be 0")
        return PortMap(signal, str(value["name"]), nums.get("factor"), nums.get("offset"))
    raise SwapError(
        f"{source}: [{table}] {signal} = {value!r}: expected their variable name (a string) or "
        f"{{ name = ..., factor = ..., offset = ... }}"
    )


def parse_mapping(data: dict, source: str = "mapping") -> Mapping:
    """A :class:`Mapping` from the TOML tables ``[hull]``, ``[inputs]``, ``[outputs]``, ``[parameters]``."""
    unknown = set(data) - {"hull", "inputs", "outputs", "parameters"}
    if unknown:
        raise SwapError(
            f"{source}: unknown table(s) {sorted(unknown)}; expected [hull], [inputs], [outputs], [parameters]"
        )
    hull = data.get("hull", {})
    bad = set(hull) - {"inputs", "ref_offset"}
    if bad:
        raise SwapError(f"{source}: [hull] has unknown key(s) {sorted(bad)}; expected inputs, ref_offset")
    m = Mapping(source)
    m.input_kind = hull.get("inputs", "thrust_rudder")
    if m.input_kind not in INPUT_SIGNALS:
        raise SwapError(f"{source}: [hull] inputs = {m.input_kind!r}; expected one of {sorted(INPUT_SIGNALS)}")
    ref = hull.get("ref_offset", 0.0)
    if isinstance(ref, bool) or not isinstance(ref, (int, float)) or not math.isfinite(ref):
        raise SwapError(f"{source}: [hull] ref_offset = {ref!r} is not a finite number of metres")
    m.ref_offset = float(ref)

    expected_in = INPUT_SIGNALS[m.input_kind] + CURRENT_SIGNALS
    for table, expected, target in (("inputs", expected_in, m.inputs), ("outputs", OUTPUT_SIGNALS, m.outputs)):
        entries = data.get(table, {})
        extra = [k for k in entries if k not in expected]
        if extra:
            hint = ""
            if table == "inputs" and any(
                k in INPUT_SIGNALS["force" if m.input_kind == "thrust_rudder" else "thrust_rudder"] for k in extra
            ):
                hint = f" (with [hull] inputs = {m.input_kind!r}; set inputs = 'force' for X, Y, N)"
            raise SwapError(
                f"{source}: [{table}] {', '.join(map(repr, extra))}: not a signal of ours here; "
                f"expected {', '.join(expected)}{hint}"
            )
        missing = [k for k in expected if k not in entries]
        if missing:
            raise SwapError(
                f"{source}: [{table}]: our signal(s) {', '.join(missing)} are not connected; map each to "
                f"one of their {table[:-1]} variables"
            )
        for k in expected:
            target[k] = _port(source, table, k, entries[k])
    names = [p.name for p in m.inputs.values()]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise SwapError(f"{source}: [inputs]: their input(s) {dup} are fed by more than one of our signals")

    allowed = set(MATRIX_ENTRIES) | set(QUANTITY_UNITS) | {f"cg_{q}" for q in INITIAL}
    for pname, value in data.get("parameters", {}).items():
        if isinstance(value, bool):
            raise SwapError(f"{source}: [parameters] {pname!r} = {value!r}: booleans are not supported")
        if isinstance(value, (int, float)):
            if not math.isfinite(value):
                raise SwapError(f"{source}: [parameters] {pname!r} = {value!r} is not finite")
            m.parameters[pname] = value
            continue
        factor = None
        if isinstance(value, dict):
            if set(value) - {"quantity", "factor"} or "quantity" not in value:
                raise SwapError(
                    f"{source}: [parameters] {pname!r}: expected a number, a quantity name or "
                    f"{{ quantity = ..., factor = ... }}"
                )
            factor = float(value.get("factor", 1.0))
            value = value["quantity"]
        if not isinstance(value, str) or value not in allowed:
            raise SwapError(
                f"{source}: [parameters] {pname!r} = {value!r}: not a number nor a known quantity; "
                f"quantities: {', '.join(MATRIX_ENTRIES)}, {', '.join(QUANTITY_UNITS)}, "
                f"{', '.join('cg_' + q for q in INITIAL)}"
            )
        m.parameters[pname] = (value, factor)
    return m


def read_mapping(path) -> Mapping:
    """Parse a mapping TOML file (errors name the file and line)."""
    import tomllib

    path = Path(path)
    try:
        data = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise SwapError(f"{path}: mapping file not found") from None
    except tomllib.TOMLDecodeError as exc:
        raise SwapError(f"{path}: not valid TOML: {exc}") from None
    return parse_mapping(data, str(path))


# -- the hull parameters -------------------------------------------------------------------------------------------
def read_ssv(path) -> dict[str, float]:
    """name -> value of every Real/Integer parameter of an ``ssv:ParameterSet`` file."""
    path = Path(path)
    try:
        root = etree.parse(str(path)).getroot()
    except OSError:
        raise SwapError(f"{path}: parameter file not found") from None
    except etree.XMLSyntaxError as exc:
        raise SwapError(f"{path}: not well-formed XML: {exc}") from None
    if etree.QName(root).localname != "ParameterSet":
        raise SwapError(f"{path}: root element is {etree.QName(root).localname!r}, not ssv:ParameterSet")
    out: dict[str, float] = {}
    for p in root.iterfind("ssv:Parameters/ssv:Parameter", NS):
        name = p.get("name")
        typed = [c for c in p if etree.QName(c).localname in ("Real", "Integer")]
        if not typed:
            raise SwapError(f"{path}, line {p.sourceline}: parameter {name!r} is not Real or Integer")
        text = typed[0].get("value")
        try:
            out[name] = float(text)
        except (TypeError, ValueError):
            raise SwapError(f"{path}, line {p.sourceline}: parameter {name!r} value {text!r} is not a number") from None
    return out


def hull_from_ssv(path) -> Vessel:
    """The hull (at the CG) of a ``.ssv`` holding ``m11 ... b32``; errors name the file and the entry."""
    values = read_ssv(path)
    missing = [n for n in MATRIX_ENTRIES if n not in values]
    if missing:
        raise SwapError(
            f"{path}: hull parameter(s) {', '.join(missing)} missing (need {', '.join(MATRIX_ENTRIES)} "
            f"at the CG, SI units)"
        )
    try:
        return Vessel(**{n: values[n] for n in MATRIX_ENTRIES}).validate()
    except VesselError as exc:
        raise SwapError(f"{path}: {exc}") from None


# -- the system ----------------------------------------------------------------------------------------------------
@dataclass
class SwapPlan:
    """Everything the generated system needs, resolved against their model description."""

    model_identifier: str
    fmu_name: str
    hull_cg: Vessel
    hull_ref: Vessel
    mapping: Mapping
    connectors: list[Connector]  # their mapped ports
    wires: dict[tuple[str, str], Wire]  # (our component, our signal) -> the connection to/from theirs
    hull_parameters: list[tuple[str, str, object]]  # their (name, type, value)
    units: dict[str, Unit]  # their unit definitions used by connectors
    notes: list[str] = field(default_factory=list)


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


def _their_variables(md, fmu_label: str):
    if md.coSimulation is None:
        raise SwapError(f"{fmu_label}: not a co-simulation FMU (no <CoSimulation> in modelDescription.xml)")
    if not md.fmiVersion.startswith("2."):
        raise SwapError(f"{fmu_label}: FMI {md.fmiVersion}; vesselpf connects FMI 2.0 FMUs")
    return {v.name: v for v in md.modelVariables}


def _listing(vs, causality: str) -> str:
    names = [n for n, v in vs.items() if v.causality == causality]
    return ", ".join(names) if names else "(none)"


def _port_problems(vs, mapping: Mapping, label: str) -> list[str]:
    """Every mapped port that is missing, of the wrong causality or type; every input of theirs left unfed."""
    problems: list[str] = []
    for table, want in (("inputs", "input"), ("outputs", "output")):
        for sig, pm in getattr(mapping, table).items():
            v = vs.get(pm.name)
            if v is None:
                problems.append(
                    f"[{table}] {sig} = {pm.name!r}: no such variable in {label}; its {want}s are: {_listing(vs, want)}"
                )
            elif v.causality != want:
                problems.append(f"[{table}] {sig} = {pm.name!r}: {label} declares it {v.causality}, not {want}")
            elif v.type != "Real":
                problems.append(f"[{table}] {sig} = {pm.name!r}: {label} declares it {v.type}; only Real is connected")
    fed = {pm.name for pm in mapping.inputs.values()}
    for n, v in vs.items():
        if v.causality == "input" and n not in fed:
            problems.append(
                f"their input {n!r} is not connected by [inputs] (every input must be fed; our signals "
                f"are {', '.join(mapping.inputs)})"
            )
    for pname in mapping.parameters:
        v = vs.get(pname)
        if v is None:
            problems.append(
                f"[parameters] {pname!r}: no such variable in {label}; its parameters are: {_listing(vs, 'parameter')}"
            )
        elif v.causality != "parameter":
            problems.append(f"[parameters] {pname!r}: {label} declares it {v.causality}, not parameter")
    return problems


def _hull_at_reference(hull_cg: Vessel, ref_offset: float) -> Vessel:
    hull_ref = hull_cg.moved(ref_offset) if ref_offset else hull_cg
    try:
        hull_ref.validate()
        hull_ref.pivot_offset()
    except VesselError as exc:
        raise SwapError(f"the hull moved to ref_offset = {ref_offset} m cannot be controlled: {exc}") from None
    return hull_ref


def _their_parameters(vs, mapping: Mapping, units: Units, hull_cg: Vessel, case: CaseStudy):
    """Their parameters: numbers as given, quantities converted from SI to their unit."""
    cg0 = pivot_initial_to_cg(hull_cg, case.initial_pivot)  # the case's start is a pose of the pivot point
    quantity = dict(hull_cg.as_dict())
    quantity.update(zip(INITIAL, cg_to_point(cg0, mapping.ref_offset)))
    quantity.update({f"cg_{q}": v for q, v in zip(INITIAL, cg0)})
    quantity["ref_offset"] = mapping.ref_offset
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
    vs = _their_variables(md, label)
    problems = _port_problems(vs, mapping, label)
    if problems:
        raise SwapError(f"{mapping.source}: does not fit {fmu}:\n  " + "\n  ".join(problems))
    hull_ref = _hull_at_reference(hull_cg, mapping.ref_offset)
    notes: list[str] = []
    ours, signal_units = our_units(our_mds)
    units = Units(ours, md_units(md), label, notes)
    wires: dict[tuple[str, str], Wire] = {}
    connectors: list[Connector] = []
    for kind, table, to_theirs in (("input", mapping.inputs, True), ("output", mapping.outputs, False)):
        for sig, pm in table.items():
            f, o = units.transform(pm, vs[pm.name], signal_units[sig], to_theirs)
            wires[(kind, sig)] = Wire("", sig, HULL, pm.name, f, o) if to_theirs else Wire(HULL, pm.name, "", sig, f, o)
            connectors.append(Connector(pm.name, kind, "Real", variable_unit(vs[pm.name])))
    used = {c.unit for c in connectors if c.unit in units.theirs}
    return SwapPlan(
        md.coSimulation.modelIdentifier,
        fmu.name,
        hull_cg,
        hull_ref,
        mapping,
        connectors,
        wires,
        _their_parameters(vs, mapping, units, hull_cg, case),
        {u: units.theirs[u] for u in used},
        notes,
    )


def _swapped_wires(plan: SwapPlan, topology) -> list[Wire]:
    """The case's connections with every end at our plant moved to their port (and its unit transformation)."""
    out: list[Wire] = []
    force = plan.mapping.input_kind == "force"
    for w in topology.wires:
        if w.end == HULL:
            if force and w.end_connector in INPUT_SIGNALS["thrust_rudder"]:
                continue  # their hull takes the generalized force instead (below)
            t = plan.wires[("input", w.end_connector)]
            out.append(Wire(w.start, w.start_connector, HULL, t.end_connector, t.factor, t.offset))
        elif w.start == HULL:
            t = plan.wires[("output", w.start_connector)]
            out.append(Wire(HULL, t.start_connector, w.end, w.end_connector, t.factor, t.offset))
        else:
            out.append(w)
    if force:
        for sig in INPUT_SIGNALS["force"]:
            t = plan.wires[("input", sig)]
            out.append(Wire("controller", sig, HULL, t.end_connector, t.factor, t.offset))
    return out


def system_files(plan: SwapPlan, case: CaseStudy, our_mds: dict[str, object]) -> dict[str, bytes]:
    """file name -> content: the SSD and one parameter file per component (FMUs not included).

    One ParameterBinding per component, every set named :data:`PARAMETER_SET`: libcosim applies only the first
    binding of a component and ecos only the set named in its ``init`` (``docs/interoperability.md``).
    """
    system = SYSTEMS[case.name]
    hull_values = {n: float(getattr(plan.hull_ref, n)) for n in MATRIX_ENTRIES}
    files: dict[str, bytes] = {}
    components: list[ComponentDoc] = []
    units = dict(plan.units)
    for cname, key in system.topology.components:
        if cname == HULL:
            if plan.hull_parameters:
                files[f"{HULL}.ssv"] = ssv_xml(PARAMETER_SET, plan.hull_parameters)
            components.append(
                ComponentDoc(
                    HULL, f"resources/{plan.fmu_name}", plan.connectors, [f"{HULL}.ssv"] if plan.hull_parameters else []
                )
            )
            continue
        md = our_mds[key]
        types = {v.name: v.type for v in md.modelVariables}
        values = dict(case.values.get(cname, {}))
        if cname == "controller":
            values.update(hull_values)
        params = [
            (n, types[n], int(v) if types[n] == "Integer" else float(v))
            for n, v in values.items()
            if types.get(n) in ("Real", "Integer")
        ]
        files[f"{cname}.ssv"] = ssv_xml(PARAMETER_SET, params)
        components.append(
            ComponentDoc(cname, f"resources/{md.coSimulation.modelIdentifier}.fmu", connectors_of(md), [f"{cname}.ssv"])
        )
        units.update(md_units(md))
    description = (
        f"vesselpf case study '{case.name}' with the hull {plan.fmu_name} (ref_offset = "
        f"{plan.mapping.ref_offset} m, inputs = {plan.mapping.input_kind})"
    )
    ssd = ssd_xml(
        f"{case.name}_{plan.model_identifier}",
        description,
        components,
        _swapped_wires(plan, system.topology),
        units,
        system.experiment,
        tool="swap-hull",
    )
    for fname, data in files.items():
        validate(data, "ssv", fname)
    return {SSD_NAME: ssd, **files}


def find_our_fmus(folder, keys) -> dict[str, Path]:
    """key -> our built .fmu in ``folder`` (as ``vesselpf build`` names them), for the FMU keys ``keys``."""
    from fmpy import read_model_description

    folder = Path(folder)
    by_key: dict[str, Path] = {}
    for p in sorted(folder.glob("*.fmu")):
        try:
            md = read_model_description(str(p), validate=False)
        except Exception:
            continue
        key = _OUR_KEYS.get(md.coSimulation.modelIdentifier if md.coSimulation else "")
        if key is not None:
            by_key[key] = p
    missing = [k for k in keys if k not in by_key]
    if missing:
        raise SwapError(
            f"{folder}: our FMU(s) {', '.join(missing)} not found; run 'vesselpf build --dest {folder}' "
            f"first (or pass --fmus with the folder that holds them)"
        )
    return {k: by_key[k] for k in keys}


#: our FMUs' model identifiers -> FMU key
_OUR_KEYS = {
    "VesselPlant": "plant",
    "CurrentObserver": "observer",
    "GuidanceController": "controller",
    "OceanCurrent": "current",
}


def swap_hull(
    fmu,
    mapping,
    params,
    out,
    case: str | CaseStudy = "sine",
    fmus: dict[str, Path] | None = None,
    notes: list[str] | None = None,
) -> Path:
    """Write the case-study system with their hull ``fmu`` to ``out`` and return ``out``.

    ``mapping``: TOML file or :class:`Mapping`; ``params``: ``.ssv`` with the hull matrices at the CG (for the
    controller, and the quantities m11 ... b32 of the mapping's [parameters]); ``out``: an ``.ssp`` archive, or a
    folder (SystemStructure.ssd, the .ssv files and resources/*.fmu); ``fmus``: our built FMUs (key -> path,
    default: those in ``dist/``); ``notes``: a list that receives remarks on assumed units (a variable of theirs
    without a unit is taken as SI).
    """
    from ..ssp.systems import model_descriptions

    fmu, out = Path(fmu), Path(out)
    if not fmu.is_file():
        raise SwapError(f"{fmu}: hull FMU not found")
    if isinstance(case, str):
        if case not in CASES:
            raise SwapError(f"unknown case {case!r}; choose one of {', '.join(CASES)}")
        case = CASES[case]
    keys = [k for _, k in SYSTEMS[case.name].topology.components]
    ours = find_our_fmus("dist", keys) if fmus is None else {k: Path(fmus[k]) for k in keys}
    for k, p in ours.items():
        if not p.is_file():
            raise SwapError(f"our {k} FMU {p} not found")
    mds = model_descriptions(ours)
    mp = mapping if isinstance(mapping, Mapping) else read_mapping(mapping)
    plan = plan_swap(fmu, mp, hull_from_ssv(params), case, mds)
    files = system_files(plan, case, mds)
    resources = {f"resources/{plan.fmu_name}": fmu}
    resources.update({f"resources/{mds[k].coSimulation.modelIdentifier}.fmu": p for k, p in ours.items() if k != HULL})
    if out.suffix.lower() == ".ssp":
        write_archive(out, files, resources)
    else:
        (out / "resources").mkdir(parents=True, exist_ok=True)
        for name, data in files.items():
            (out / name).write_bytes(data)
        for name, p in resources.items():
            shutil.copyfile(p, out / name)
    if notes is not None:
        notes.extend(plan.notes)
    return out


# -- command line ----------------------------------------------------------------------------------------------------
def swap_command(args) -> int:
    """``vesselpf swap-hull``: write the system, print its path and any unit notes; exit 2 on a bad input."""
    try:
        check_swap_inputs(args)
        case = CASES[args.case]
        keys = [k for _, k in SYSTEMS[case.name].topology.components]
        try:
            fmus = find_our_fmus(args.fmus, keys)
        except SwapError:
            fmus = _build_ours(args.fmus)
        notes: list[str] = []
        out = swap_hull(args.fmu, args.map, args.params, args.out, case, fmus, notes=notes)
    except SwapError as exc:
        print(f"vesselpf swap-hull: {exc}", file=sys.stderr)
        return 2
    for note in notes:
        print(f"note: {note}")
    print(out)
    return 0


def check_swap_inputs(args) -> None:
    """Every input file of ``vesselpf swap-hull`` exists and ``--out`` can be written, before anything is built."""
    for option, value in (("--fmu", args.fmu), ("--map", args.map), ("--params", args.params)):
        p = Path(value)
        if not p.is_file():
            raise SwapError(f"{option} {value}: {'is a folder, not a file' if p.is_dir() else 'no such file'}")
    out = Path(args.out)
    if out.suffix.lower() == ".ssp" and out.is_dir():
        raise SwapError(f"--out {out}: is a folder; give a new .ssp file (or a folder path without .ssp)")
    if out.suffix.lower() != ".ssp" and out.exists() and not out.is_dir():
        raise SwapError(f"--out {out}: is a file, not a folder")
    for parent in out.parents:
        if parent.exists():
            if not parent.is_dir():
                raise SwapError(f"--out {out}: {parent} is a file, not a folder")
            break
    fmus = Path(args.fmus)
    if fmus.exists() and not fmus.is_dir():
        raise SwapError(f"--fmus {fmus}: is a file, not a folder")


def _build_ours(folder) -> dict[str, Path]:
    from ..fmu.build import build_fmus

    print(f"building our FMUs into {folder}/ (vesselpf build --fmus-only)")
    return build_fmus(folder)


def add_swap_parser(subparsers) -> None:
    """Register ``swap-hull`` on the CLI's subparsers (``vesselpf.cli.parser``)."""
    s = subparsers.add_parser(
        "swap-hull", help="make a case-study system (.ssp) with your own hull FMU (docs/own-hull.md)"
    )
    s.add_argument("--fmu", required=True, help="your hull FMU (FMI 2.0 co-simulation)")
    s.add_argument("--map", required=True, help="port mapping, TOML ([hull], [inputs], [outputs], [parameters])")
    s.add_argument("--params", required=True, help=".ssv with the hull matrices m11 ... b32 at the CG (SI)")
    s.add_argument("--out", required=True, help="the .ssp archive (or a folder) to write")
    s.add_argument("--case", default="sine", choices=sorted(CASES), help="case study (default: sine)")
    s.add_argument("--fmus", default="dist", help="folder with our built FMUs (built there if missing; default dist)")
    s.set_defaults(func=swap_command)
