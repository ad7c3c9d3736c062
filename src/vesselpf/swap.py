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
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Dict, List, Optional, Tuple, Union

from lxml import etree

from . import __version__
from .cases import CASES, CaseStudy
from .osp import PARAMETER_SET
from .sspfiles import (COMPONENTS, EXPERIMENT_ANNOTATION, NS, UNITS, VPF_NS, component_element, parameter_sets,
                       repository_ssp_dir, ssv_xml, validate)
from .vessel import MATRIX_ENTRIES, Vessel, VesselError, cg_to_point

#: their-hull component name in the generated system (it plays our "plant", so results read plant.<their name>)
HULL = "plant"
#: our signals that drive a hull, per input kind, and the signals a hull must provide
INPUT_SIGNALS = {"thrust_rudder": ("T_u", "T_r"), "force": ("X", "Y", "N")}
CURRENT_SIGNALS = ("V_x", "V_y")
OUTPUT_SIGNALS = ("x", "y", "psi", "u_r", "v_r", "r")
#: where each hull output goes (observer gets position, heading, velocity; the controller everything)
OBSERVER_INPUTS = ("x", "y", "psi", "u_r", "v_r")
#: quantities a [parameters] entry may name, besides the hull matrices m11 ... b32
INITIAL = ("x0", "y0", "psi0", "u0", "v0", "r0")
QUANTITY_UNITS = {"x0": "m", "y0": "m", "psi0": "rad", "u0": "m/s", "v0": "m/s", "r0": "rad/s", "ref_offset": "m"}


class SwapError(ValueError):
    """The mapping, parameter file or FMU cannot make a system; the message names the file, table and port."""


# -- units ---------------------------------------------------------------------------------------------------------
_DIMS = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")


@dataclass(frozen=True)
class UnitInfo:
    """An FMI unit: base-unit exponents and value_SI = factor * value + offset."""

    name: str
    exponents: Tuple[int, ...]
    factor: float = 1.0
    offset: float = 0.0


def _our_unit(name: str) -> UnitInfo:
    exps = UNITS.get(name, {}) if name else {}
    return UnitInfo(name, tuple(int(exps.get(d, 0)) for d in _DIMS))


def _units_of(md) -> Dict[str, UnitInfo]:
    out = {}
    for u in md.unitDefinitions:
        b = u.baseUnit
        if b is None:
            continue
        out[u.name] = UnitInfo(u.name, tuple(int(getattr(b, d)) for d in _DIMS), float(b.factor), float(b.offset))
    return out


def _dim_text(u: UnitInfo) -> str:
    parts = [f"{d}^{e}" if e != 1 else d for d, e in zip(_DIMS, u.exponents) if e]
    return ".".join(parts) or "1"


# -- the mapping file ----------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class PortMap:
    """One of our signals mapped to their variable; ``factor``/``offset`` explicit (None: from the units)."""

    signal: str
    name: str
    factor: Optional[float] = None
    offset: Optional[float] = None


@dataclass
class Mapping:
    """The parsed mapping file."""

    source: str
    input_kind: str = "thrust_rudder"
    ref_offset: float = 0.0
    inputs: Dict[str, PortMap] = field(default_factory=dict)
    outputs: Dict[str, PortMap] = field(default_factory=dict)
    parameters: Dict[str, Union[float, int, Tuple[str, Optional[float]]]] = field(default_factory=dict)


def _port(source: str, table: str, signal: str, value) -> PortMap:
    if isinstance(value, str):
        return PortMap(signal, value)
    if isinstance(value, dict):
        unknown = set(value) - {"name", "factor", "offset"}
        if unknown or "name" not in value:
            raise SwapError(f"{source}: [{table}] {signal}: expected a variable name or a table with keys name, "
                            f"factor, offset; got keys {sorted(value)}")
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
    raise SwapError(f"{source}: [{table}] {signal} = {value!r}: expected their variable name (a string) or "
                    f"{{ name = ..., factor = ..., offset = ... }}")


def parse_mapping(data: dict, source: str = "mapping") -> Mapping:
    """A :class:`Mapping` from the TOML tables ``[hull]``, ``[inputs]``, ``[outputs]``, ``[parameters]``."""
    unknown = set(data) - {"hull", "inputs", "outputs", "parameters"}
    if unknown:
        raise SwapError(f"{source}: unknown table(s) {sorted(unknown)}; expected [hull], [inputs], [outputs], "
                        f"[parameters]")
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
            if table == "inputs" and any(k in INPUT_SIGNALS["force" if m.input_kind == "thrust_rudder"
                                                            else "thrust_rudder"] for k in extra):
                hint = f" (with [hull] inputs = {m.input_kind!r}; set inputs = 'force' for X, Y, N)"
            raise SwapError(f"{source}: [{table}] {', '.join(map(repr, extra))}: not a signal of ours here; "
                            f"expected {', '.join(expected)}{hint}")
        missing = [k for k in expected if k not in entries]
        if missing:
            raise SwapError(f"{source}: [{table}]: our signal(s) {', '.join(missing)} are not connected; map each to "
                            f"one of their {table[:-1]} variables")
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
                raise SwapError(f"{source}: [parameters] {pname!r}: expected a number, a quantity name or "
                                f"{{ quantity = ..., factor = ... }}")
            factor = float(value.get("factor", 1.0))
            value = value["quantity"]
        if not isinstance(value, str) or value not in allowed:
            raise SwapError(f"{source}: [parameters] {pname!r} = {value!r}: not a number nor a known quantity; "
                            f"quantities: {', '.join(MATRIX_ENTRIES)}, {', '.join(QUANTITY_UNITS)}, "
                            f"{', '.join('cg_' + q for q in INITIAL)}")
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
def read_ssv(path) -> Dict[str, float]:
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
    out: Dict[str, float] = {}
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
        raise SwapError(f"{path}: hull parameter(s) {', '.join(missing)} missing (need {', '.join(MATRIX_ENTRIES)} "
                        f"at the CG, SI units)")
    try:
        return Vessel(**{n: values[n] for n in MATRIX_ENTRIES}).validate()
    except VesselError as exc:
        raise SwapError(f"{path}: {exc}") from None


# -- the system ----------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Wire:
    """A connection of the generated system; ``factor``/``offset`` of an ssc:LinearTransformation (end = f*start+o)."""

    start: str
    start_connector: str
    end: str
    end_connector: str
    factor: float = 1.0
    offset: float = 0.0


@dataclass
class SwapPlan:
    """Everything the generated system needs, resolved against their model description."""

    model_identifier: str
    fmu_name: str
    hull_cg: Vessel
    hull_ref: Vessel
    mapping: Mapping
    connectors: List[Tuple[str, str, str]]          # their (name, kind, unit or "")
    wires: List[Wire]
    hull_parameters: List[Tuple[str, str, object]]  # their (name, type, value)
    units: Dict[str, UnitInfo]                      # their unit definitions used by connectors
    notes: List[str] = field(default_factory=list)


def _transform(m: PortMap, theirs, their_units: Dict[str, UnitInfo], our_unit: str, to_theirs: bool,
               fmu_label: str, notes: List[str]) -> Tuple[float, float]:
    """(factor, offset) of the connection: explicit in the mapping, else from the two units."""
    if m.factor is not None or m.offset is not None:
        return (1.0 if m.factor is None else m.factor), (0.0 if m.offset is None else m.offset)
    ours = _our_unit(our_unit)
    uname = theirs.unit if theirs.unit is not None else (
        theirs.declaredType.unit if theirs.declaredType is not None else None)
    if uname is None:
        notes.append(f"{fmu_label}: {theirs.name} declares no unit; taken as {our_unit or '1'} (SI) for {m.signal}")
        return 1.0, 0.0
    u = their_units.get(uname)
    if u is None:
        if uname == our_unit:
            return 1.0, 0.0
        raise SwapError(f"{fmu_label}: {theirs.name} has unit {uname!r} without a UnitDefinition; give factor and "
                        f"offset for {m.signal} in the mapping")
    if u.exponents != ours.exponents:
        raise SwapError(f"{fmu_label}: {theirs.name} has unit {uname!r} ({_dim_text(u)}) but our {m.signal} is "
                        f"{our_unit or '1'} ({_dim_text(ours)}): not the same quantity; check the mapping or give "
                        f"an explicit factor")
    if to_theirs:      # theirs = (ours_SI - offset) / factor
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


def plan_swap(fmu, mapping: Mapping, hull_cg: Vessel, case: CaseStudy) -> SwapPlan:
    """Resolve ``mapping`` against the FMU's model description; raise :class:`SwapError` on any mismatch."""
    from fmpy import read_model_description

    fmu = Path(fmu)
    label = fmu.name
    try:
        md = read_model_description(str(fmu))
    except Exception as exc:  # noqa: BLE001 - fmpy raises plain Exceptions (bad zip, schema errors)
        raise SwapError(f"{fmu}: cannot read modelDescription.xml: {exc}") from None
    vs = _their_variables(md, label)
    units = _units_of(md)
    notes: List[str] = []
    ours = {n: u for n, _, u in COMPONENTS["plant"][1]}
    ours.update({"X": "N", "Y": "N", "N": "N.m"})

    problems: List[str] = []
    for table, want in (("inputs", "input"), ("outputs", "output")):
        for sig, pm in getattr(mapping, table).items():
            v = vs.get(pm.name)
            if v is None:
                problems.append(f"[{table}] {sig} = {pm.name!r}: no such variable in {label}; its {want}s are: "
                                f"{_listing(vs, want)}")
            elif v.causality != want:
                problems.append(f"[{table}] {sig} = {pm.name!r}: {label} declares it {v.causality}, not {want}")
            elif v.type != "Real":
                problems.append(f"[{table}] {sig} = {pm.name!r}: {label} declares it {v.type}; only Real is connected")
    fed = {pm.name for pm in mapping.inputs.values()}
    for n, v in vs.items():
        if v.causality == "input" and n not in fed:
            problems.append(f"their input {n!r} is not connected by [inputs] (every input must be fed; our signals "
                            f"are {', '.join(mapping.inputs)})")
    for pname in mapping.parameters:
        v = vs.get(pname)
        if v is None:
            problems.append(f"[parameters] {pname!r}: no such variable in {label}; its parameters are: "
                            f"{_listing(vs, 'parameter')}")
        elif v.causality != "parameter":
            problems.append(f"[parameters] {pname!r}: {label} declares it {v.causality}, not parameter")
    if problems:
        raise SwapError(f"{mapping.source}: does not fit {fmu}:\n  " + "\n  ".join(problems))

    hull_ref = hull_cg.moved(mapping.ref_offset) if mapping.ref_offset else hull_cg
    try:
        hull_ref.validate()
        hull_ref.pivot_offset()
    except VesselError as exc:
        raise SwapError(f"the hull moved to ref_offset = {mapping.ref_offset} m cannot be controlled: {exc}") from None

    wires: List[Wire] = []
    connectors: List[Tuple[str, str, str]] = []
    used_units: Dict[str, UnitInfo] = {}

    def add_connector(pm: PortMap, kind: str) -> None:
        v = vs[pm.name]
        unit = v.unit or (v.declaredType.unit if v.declaredType is not None else None) or ""
        connectors.append((pm.name, kind, unit))
        if unit in units:
            used_units[unit] = units[unit]

    for sig, pm in mapping.inputs.items():
        f, o = _transform(pm, vs[pm.name], units, ours[sig], True, label, notes)
        src = "current" if sig in CURRENT_SIGNALS else "controller"
        wires.append(Wire(src, sig, HULL, pm.name, f, o))
        add_connector(pm, "input")
    for sig, pm in mapping.outputs.items():
        f, o = _transform(pm, vs[pm.name], units, ours[sig], False, label, notes)
        if sig in OBSERVER_INPUTS:
            wires.append(Wire(HULL, pm.name, "observer", sig, f, o))
        wires.append(Wire(HULL, pm.name, "controller", sig, f, o))
        add_connector(pm, "output")

    # their parameters: numbers as given, quantities converted from SI to their unit
    cg0 = case.with_(hull=hull_cg).initial_cg()
    ref0 = cg_to_point(cg0, mapping.ref_offset)
    quantity = dict(hull_cg.as_dict())
    quantity.update(zip(INITIAL, ref0))
    quantity.update({f"cg_{q}": v for q, v in zip(INITIAL, cg0)})
    quantity["ref_offset"] = mapping.ref_offset
    hull_parameters: List[Tuple[str, str, object]] = []
    for pname, value in mapping.parameters.items():
        v = vs[pname]
        ptype = "Integer" if v.type == "Integer" else "Real"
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
            else:                # theirs = f * SI + o, from their unit definition
                f, o = _transform(PortMap(qname, pname), v, units, qunit, True, label, notes)
                value = f * si + o
        if ptype == "Integer":
            if float(value) != int(value):
                raise SwapError(f"{mapping.source}: [parameters] {pname!r} is Integer but the value is {value!r}")
            value = int(value)
        hull_parameters.append((pname, ptype, value))
    return SwapPlan(md.coSimulation.modelIdentifier, fmu.name, hull_cg, hull_ref, mapping, connectors, wires,
                    hull_parameters, used_units, notes)


def _q(prefix: str, tag: str) -> str:
    return f"{{{NS[prefix]}}}{tag}"


def _num(value: float) -> str:
    return repr(float(value))


def _case_values(case: CaseStudy, name: str, source: Optional[Path]) -> Dict[str, float]:
    """Values of a case parameter file: the checked-in ``ssp/<case>/<name>`` (user-editable), else generated."""
    folder = (repository_ssp_dir() if source is None else Path(source)) / case.name
    if (folder / name).is_file():
        return read_ssv(folder / name)
    params, _ = parameter_sets(case)[name]
    return {n: float(v) for n, _, v in params}


def our_variable_types(fmus: Dict[str, Path]) -> Dict[str, Dict[str, str]]:
    """'observer'/'controller'/'current' -> variable name -> FMI type, from the built FMUs."""
    from fmpy import read_model_description

    return {k: {v.name: v.type for v in read_model_description(str(p), validate=False).modelVariables}
            for k, p in fmus.items()}


def system_files(plan: SwapPlan, case: CaseStudy, our_types: Dict[str, Dict[str, str]],
                 ssp_source: Optional[Path] = None) -> Dict[str, bytes]:
    """file name -> content: the SSD and one parameter file per component (FMUs not included).

    One ParameterBinding per component, every set named :data:`PARAMETER_SET`: libcosim applies only the first
    binding of a component and ecos only the set named in its ``init`` (``docs/interoperability.md``).
    """
    case_values: Dict[str, float] = {}
    for fname in ("gains.ssv", "path.ssv", "current.ssv"):
        case_values.update(_case_values(case, fname, ssp_source))
    case_values.update({n: float(getattr(plan.hull_ref, n)) for n in MATRIX_ENTRIES})
    case_values["theta0"] = _case_values(case, "initial.ssv", ssp_source).get("theta0", float(case.theta0))
    files: Dict[str, bytes] = {}
    bindings: Dict[str, List[str]] = {HULL: [], "observer": [], "controller": [], "current": []}
    for comp in ("observer", "controller", "current"):
        types = our_types[comp]
        params = [(n, "Integer" if types[n] == "Integer" else "Real",
                   int(v) if types[n] == "Integer" else float(v))
                  for n, v in case_values.items() if n in types]
        files[f"{comp}.ssv"] = ssv_xml(PARAMETER_SET, params)
        bindings[comp].append(f"{comp}.ssv")
    if plan.hull_parameters:
        files[f"{HULL}.ssv"] = ssv_xml(PARAMETER_SET, plan.hull_parameters)
        bindings[HULL].append(f"{HULL}.ssv")

    root = etree.Element(_q("ssd", "SystemStructureDescription"),
                         nsmap={"ssd": NS["ssd"], "ssc": NS["ssc"], "ssv": NS["ssv"]},
                         version="1.0", name=f"{case.name}_{plan.model_identifier}",
                         generationTool=f"vesselpf {__version__} swap-hull",
                         description=f"vesselpf case study '{case.name}' with the hull {plan.fmu_name} "
                                     f"(ref_offset = {plan.mapping.ref_offset} m, inputs = {plan.mapping.input_kind})")
    system = etree.SubElement(root, _q("ssd", "System"), name=f"vesselpf_{case.name}_swapped")
    elements = etree.SubElement(system, _q("ssd", "Elements"))
    for cname, model, connectors in [(HULL, Path(plan.fmu_name).stem, plan.connectors)] + [
            (c, COMPONENTS[c][0], COMPONENTS[c][1]) for c in ("observer", "controller", "current")]:
        source = f"resources/{plan.fmu_name}" if cname == HULL else f"resources/{model}.fmu"
        component_element(elements, cname, source, connectors, bindings[cname])
    connections = etree.SubElement(system, _q("ssd", "Connections"))
    ours_wires = [Wire("observer", v, "controller", v)
                  for v in ("Vx_hat", "Vy_hat", "dVx_hat", "dVy_hat", "ddVx_known", "ddVy_known")]
    ours_wires.append(Wire("controller", "theta", "current", "theta"))
    for w in plan.wires + ours_wires:
        c = etree.SubElement(connections, _q("ssd", "Connection"), startElement=w.start,
                             startConnector=w.start_connector, endElement=w.end, endConnector=w.end_connector)
        if (w.factor, w.offset) != (1.0, 0.0):
            etree.SubElement(c, _q("ssc", "LinearTransformation"), factor=_num(w.factor), offset=_num(w.offset))
    units = etree.SubElement(root, _q("ssd", "Units"))
    all_units = {n: UnitInfo(n, _our_unit(n).exponents) for n in UNITS}
    all_units.update(plan.units)
    for uname, u in all_units.items():
        el = etree.SubElement(units, _q("ssc", "Unit"), name=uname)
        attrs = {d: str(e) for d, e in zip(_DIMS, u.exponents) if e}
        if u.factor != 1.0:
            attrs["factor"] = _num(u.factor)
        if u.offset != 0.0:
            attrs["offset"] = _num(u.offset)
        etree.SubElement(el, _q("ssc", "BaseUnit"), attrs)
    de = etree.SubElement(root, _q("ssd", "DefaultExperiment"), startTime="0.0", stopTime=_num(case.stop_time))
    ann = etree.SubElement(etree.SubElement(de, _q("ssd", "Annotations")), _q("ssc", "Annotation"),
                           type=EXPERIMENT_ANNOTATION)
    etree.SubElement(ann, f"{{{VPF_NS}}}Experiment", nsmap={"vpf": VPF_NS},
                     stepSize=_num(case.step), outputInterval=_num(case.output_interval))
    ssd = etree.tostring(root, xml_declaration=True, encoding="UTF-8", pretty_print=True)
    validate(ssd, "ssd", "generated SystemStructure.ssd")
    for fname, data in files.items():
        validate(data, "ssv", fname)
    return {"SystemStructure.ssd": ssd, **files}


OUR_FMUS = {"observer": "CurrentObserver", "controller": "GuidanceController", "current": "OceanCurrent"}


def find_our_fmus(folder) -> Dict[str, Path]:
    """'observer'/'controller'/'current' -> the built .fmu in ``folder`` (as ``vesselpf build`` names them)."""
    folder = Path(folder)
    out, missing = {}, []
    for key, model in OUR_FMUS.items():
        p = folder / f"{model}.fmu"
        (out.__setitem__(key, p) if p.is_file() else missing.append(p.name))
    if missing:
        raise SwapError(f"{folder}: {', '.join(missing)} not found; run 'vesselpf build --dest {folder}' first "
                        f"(or pass --fmus with the folder that holds them)")
    return out


def swap_hull(fmu, mapping, params, out, case: Union[str, CaseStudy] = "sine",
              fmus: Optional[Dict[str, Path]] = None, ssp_source: Optional[Path] = None,
              notes: Optional[List[str]] = None) -> Path:
    """Write the case-study system with their hull ``fmu`` to ``out`` and return ``out``.

    ``mapping``: TOML file or :class:`Mapping`; ``params``: ``.ssv`` with the hull matrices at the CG (for the
    controller, and the quantities m11 ... b32 of the mapping's [parameters]); ``out``: an ``.ssp`` archive, or a
    folder (SystemStructure.ssd, the .ssv files and resources/*.fmu); ``fmus``: our built FMUs
    ('observer'/'controller'/'current' -> path, default: those in ``dist/``); ``notes``: a list that receives
    remarks on assumed units (a variable of theirs without a unit is taken as SI).
    """
    fmu, out = Path(fmu), Path(out)
    if not fmu.is_file():
        raise SwapError(f"{fmu}: hull FMU not found")
    if isinstance(case, str):
        if case not in CASES:
            raise SwapError(f"unknown case {case!r}; choose one of {', '.join(CASES)}")
        case = CASES[case]
    mp = mapping if isinstance(mapping, Mapping) else read_mapping(mapping)
    hull_cg = hull_from_ssv(params)
    plan = plan_swap(fmu, mp, hull_cg, case)
    ours = find_our_fmus("dist") if fmus is None else {k: Path(fmus[k]) for k in OUR_FMUS}
    for k, p in ours.items():
        if not p.is_file():
            raise SwapError(f"our {k} FMU {p} not found")
    files = system_files(plan, case, our_variable_types(ours), ssp_source)
    resources = {f"resources/{plan.fmu_name}": fmu}
    resources.update({f"resources/{OUR_FMUS[k]}.fmu": p for k, p in ours.items()})
    if out.suffix.lower() == ".ssp":
        out.parent.mkdir(parents=True, exist_ok=True)
        tmp = out.with_suffix(".ssp.tmp")
        with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as zf:
            for name, data in files.items():
                zf.writestr(name, data)
            for name, p in resources.items():
                zf.write(p, name)
        tmp.replace(out)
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
        fmus = find_our_fmus(args.fmus) if not _needs_build(args.fmus) else _build_ours(args.fmus)
        notes: List[str] = []
        out = swap_hull(args.fmu, args.map, args.params, args.out, args.case, fmus, notes=notes)
    except SwapError as exc:
        print(f"vesselpf swap-hull: {exc}", file=sys.stderr)
        return 2
    for note in notes:
        print(f"note: {note}")
    print(out)
    return 0


def _needs_build(folder) -> bool:
    return not all((Path(folder) / f"{m}.fmu").is_file() for m in OUR_FMUS.values())


def _build_ours(folder) -> Dict[str, Path]:
    from .build import build_fmus

    print(f"building our FMUs into {folder}/ (vesselpf build --fmus-only)")
    built = build_fmus(folder)
    return {k: built[k] for k in OUR_FMUS}


def add_swap_parser(subparsers) -> None:
    """Register ``swap-hull`` on the CLI's subparsers (``vesselpf.cli.parser``)."""
    s = subparsers.add_parser("swap-hull", help="make a case-study system (.ssp) with your own hull FMU "
                                                "(docs/own-hull.md)")
    s.add_argument("--fmu", required=True, help="your hull FMU (FMI 2.0 co-simulation)")
    s.add_argument("--map", required=True, help="port mapping, TOML ([hull], [inputs], [outputs], [parameters])")
    s.add_argument("--params", required=True, help=".ssv with the hull matrices m11 ... b32 at the CG (SI)")
    s.add_argument("--out", required=True, help="the .ssp archive (or a folder) to write")
    s.add_argument("--case", default="sine", choices=sorted(CASES), help="case study (default: sine)")
    s.add_argument("--fmus", default="dist", help="folder with our built FMUs (built there if missing; default dist)")
    s.set_defaults(func=swap_command)
