"""Writing SSP 1.0: parameter sets (``.ssv``), system structures (``.ssd``) and ``.ssp`` archives.

Everything vesselpf writes stays in the subset that fmpy, libcosim and ecos all load (docs/interoperability.md):
one flat ``ssd:System``, ``version="1.0"``, FMU components with ``source="resources/<file>.fmu"``,
component-to-component connections, ParameterBindings after the Connectors. Connectors and units are taken from the
FMUs' model descriptions, so an FMU interface is declared once, in its FMU.
"""

from __future__ import annotations

import math
import tempfile
import zipfile
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path

from lxml import etree

from .. import __version__
from .standard import (
    EXCLUDED_INPUTS_ATTRIBUTE,
    EXPERIMENT_ANNOTATION,
    FEEDTHROUGH_ANNOTATION,
    FEEDTHROUGH_NS,
    FMU_MIME,
    INPUT_NOMINALS_ATTRIBUTE,
    NS,
    PARAMETER_SET_MIME,
    PREDICTED_INPUTS_ATTRIBUTE,
    RAMPED_INPUTS_ATTRIBUTE,
    SSD_NAME,
    STEP_CONTROL_ATTRIBUTES,
    VPF_NS,
    schema_file,
)

#: (name, "Real" | "Integer", value) of one parameter of an ``.ssv`` file
Param = tuple[str, str, object]
#: SI base units of FMI 2.0 ``BaseUnit``, in the attribute order of the standard
BASE_UNITS = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")
#: name of the single parameter set of an archive with one binding per component (pass it to ecos' ``init``)
PARAMETER_SET = "parameters"


@dataclass(frozen=True)
class Unit:
    """An FMI/SSP unit: base-unit exponents and value_SI = factor * value + offset."""

    name: str
    exponents: tuple[int, ...]
    factor: float = 1.0
    offset: float = 0.0


@dataclass(frozen=True)
class Connector:
    """A connector of a component: variable name, ``input``/``output``, SSC type and unit name ('' for none)."""

    name: str
    kind: str
    type: str = "Real"
    unit: str = ""


@dataclass(frozen=True)
class Wire:
    """A connection ``start.start_connector -> end.end_connector``; end = factor * start + offset."""

    start: str
    start_connector: str
    end: str
    end_connector: str
    factor: float = 1.0
    offset: float = 0.0


@dataclass(frozen=True)
class Experiment:
    """The DefaultExperiment, with vesselpf's annotation of the macro step and the output interval [s], and, if
    ``step_control`` is given, the settings of error-controlled steps (``STEP_CONTROL_ATTRIBUTES`` field -> value)."""

    stop: float
    step: float
    output_interval: float
    start: float = 0.0
    step_control: tuple[tuple[str, object], ...] = ()

    def with_step_control(self, **settings) -> Experiment:
        """This experiment with the step-control settings updated (``StepControl`` field names)."""
        merged = dict(self.step_control)
        merged.update(settings)
        return replace(self, step_control=tuple(merged.items()))


@dataclass
class ComponentDoc:
    """One FMU component of a system document."""

    name: str
    source: str
    connectors: list[Connector]
    bindings: list[str]
    #: the outputs do not depend directly on the inputs (annotation ``FEEDTHROUGH_ANNOTATION``), and why
    no_feedthrough: str | None = None


def q(prefix: str, tag: str) -> str:
    """Clark name ``{namespace}tag`` of an SSP element."""
    return f"{{{NS[prefix]}}}{tag}"


def real_text(value: float) -> str:
    """A Real attribute value: ``repr`` precision, finite only."""
    if not math.isfinite(float(value)):
        raise ValueError(f"value {value!r} is not finite")
    return repr(float(value))


# -- from model descriptions ------------------------------------------------------------------------------------------
def md_units(md) -> dict[str, Unit]:
    """The unit definitions of an fmpy ``ModelDescription``."""
    out = {}
    for u in md.unitDefinitions:
        b = u.baseUnit
        if b is not None:
            out[u.name] = Unit(u.name, tuple(int(getattr(b, d)) for d in BASE_UNITS), float(b.factor), float(b.offset))
    return out


def variable_unit(var) -> str:
    """The unit of an fmpy ``ScalarVariable`` ('' if none), from the variable or its declared type."""
    unit = var.unit or (var.declaredType.unit if var.declaredType is not None else None)
    return unit or ""


def connectors_of(md, names: Iterable[str] | None = None) -> list[Connector]:
    """The input and output connectors of an FMU (every one, or those in ``names``), in model-description order."""
    wanted = None if names is None else set(names)
    return [
        Connector(v.name, v.causality, v.type, variable_unit(v))
        for v in md.modelVariables
        if v.causality in ("input", "output") and (wanted is None or v.name in wanted)
    ]


# -- documents --------------------------------------------------------------------------------------------------------
def ssv_xml(name: str, params: Sequence[Param]) -> bytes:
    """One ``ssv:ParameterSet`` (SSP 1.0)."""
    root = etree.Element(
        q("ssv", "ParameterSet"),
        nsmap={"ssv": NS["ssv"], "ssc": NS["ssc"]},
        version="1.0",
        name=name,
        generationTool=f"vesselpf {__version__}",
    )
    ps = etree.SubElement(root, q("ssv", "Parameters"))
    for pname, ptype, value in params:
        p = etree.SubElement(ps, q("ssv", "Parameter"), name=pname)
        text = real_text(value) if ptype == "Real" else str(int(value))
        etree.SubElement(p, q("ssv", ptype), value=text)
    return etree.tostring(root, xml_declaration=True, encoding="UTF-8", pretty_print=True)


def _component(elements, comp: ComponentDoc) -> None:
    el = etree.SubElement(elements, q("ssd", "Component"), name=comp.name, type=FMU_MIME, source=comp.source)
    conns = etree.SubElement(el, q("ssd", "Connectors"))
    for c in comp.connectors:
        typed = etree.SubElement(
            etree.SubElement(conns, q("ssd", "Connector"), name=c.name, kind=c.kind), q("ssc", c.type)
        )
        if c.unit and c.type == "Real":
            typed.set("unit", c.unit)
    if comp.bindings:  # after the Connectors (SSP 1.0 sequence: Connectors, ConnectorGeometry?, ParameterBindings)
        pbs = etree.SubElement(el, q("ssd", "ParameterBindings"))
        for fname in comp.bindings:
            etree.SubElement(pbs, q("ssd", "ParameterBinding"), type=PARAMETER_SET_MIME, source=fname)
    if comp.no_feedthrough is not None:  # after the ParameterBindings (SSP 1.0: TComponent's Annotations)
        ann = etree.SubElement(
            etree.SubElement(el, q("ssd", "Annotations")), q("ssc", "Annotation"), type=FEEDTHROUGH_ANNOTATION
        )
        etree.SubElement(
            ann, f"{{{FEEDTHROUGH_NS}}}NoDirectFeedthrough", nsmap={"vpf": FEEDTHROUGH_NS}, reason=comp.no_feedthrough
        )


def _units(root, units: Mapping[str, Unit]) -> None:
    el = etree.SubElement(root, q("ssd", "Units"))
    for name in sorted(units):
        u = units[name]
        attrs = {d: str(e) for d, e in zip(BASE_UNITS, u.exponents) if e}
        if u.factor != 1.0:
            attrs["factor"] = real_text(u.factor)
        if u.offset != 0.0:
            attrs["offset"] = real_text(u.offset)
        etree.SubElement(etree.SubElement(el, q("ssc", "Unit"), name=name), q("ssc", "BaseUnit"), attrs)


def _experiment(root, exp: Experiment) -> None:
    de = etree.SubElement(
        root, q("ssd", "DefaultExperiment"), startTime=real_text(exp.start), stopTime=real_text(exp.stop)
    )
    ann = etree.SubElement(
        etree.SubElement(de, q("ssd", "Annotations")), q("ssc", "Annotation"), type=EXPERIMENT_ANNOTATION
    )
    el = etree.SubElement(
        ann,
        f"{{{VPF_NS}}}Experiment",
        nsmap={"vpf": VPF_NS},
        stepSize=real_text(exp.step),
        outputInterval=real_text(exp.output_interval),
    )
    fields = {f: a for a, f in STEP_CONTROL_ATTRIBUTES.items()}
    for name, value in exp.step_control:
        if name == "excluded":
            el.set(EXCLUDED_INPUTS_ATTRIBUTE, " ".join(value))
        elif name == "predicted":
            el.set(PREDICTED_INPUTS_ATTRIBUTE, " ".join(value))
        elif name == "nominals":
            el.set(INPUT_NOMINALS_ATTRIBUTE, " ".join(f"{n}={real_text(v)}" for n, v in value))
        elif name == "ramped":
            if value:
                el.set(RAMPED_INPUTS_ATTRIBUTE, " ".join(f"{n}={','.join(pieces)}" for n, pieces in value))
        else:
            el.set(fields[name], real_text(value))


def ssd_xml(
    name: str,
    description: str,
    components: Sequence[ComponentDoc],
    wires: Sequence[Wire],
    units: Mapping[str, Unit],
    experiment: Experiment,
    tool: str = "",
) -> bytes:
    """A schema-valid ``SystemStructure.ssd`` with one flat system ``vesselpf_<name>``."""
    root = etree.Element(
        q("ssd", "SystemStructureDescription"),
        nsmap={"ssd": NS["ssd"], "ssc": NS["ssc"], "ssv": NS["ssv"]},
        version="1.0",
        name=name,
        generationTool=f"vesselpf {__version__}{' ' + tool if tool else ''}",
        description=description,
    )
    system = etree.SubElement(root, q("ssd", "System"), name=f"vesselpf_{name}")
    elements = etree.SubElement(system, q("ssd", "Elements"))
    for comp in components:
        _component(elements, comp)
    connections = etree.SubElement(system, q("ssd", "Connections"))
    for w in wires:
        c = etree.SubElement(
            connections,
            q("ssd", "Connection"),
            startElement=w.start,
            startConnector=w.start_connector,
            endElement=w.end,
            endConnector=w.end_connector,
        )
        if (w.factor, w.offset) != (1.0, 0.0):
            etree.SubElement(
                c, q("ssc", "LinearTransformation"), factor=real_text(w.factor), offset=real_text(w.offset)
            )
    used = {c.unit for comp in components for c in comp.connectors if c.unit}
    _units(root, {n: u for n, u in units.items() if n in used})
    _experiment(root, experiment)
    data = etree.tostring(root, xml_declaration=True, encoding="UTF-8", pretty_print=True)
    validate(data, "ssd", f"generated {SSD_NAME} of {name}")
    return data


_SCHEMAS: dict[str, etree.XMLSchema] = {}


def validate(data: bytes, kind: str, label: str = "") -> None:
    """Validate SSD/SSV bytes against the SSP 1.0 schema; ValueError listing every schema error."""
    if kind not in _SCHEMAS:
        _SCHEMAS[kind] = etree.XMLSchema(file=str(schema_file(kind)))
    schema = _SCHEMAS[kind]
    if not schema.validate(etree.fromstring(data)):
        errs = "\n".join(f"  line {e.line}: {e.message}" for e in schema.error_log)
        raise ValueError(f"{label or kind} does not validate against the SSP 1.0 schema:\n{errs}")


# -- archives ---------------------------------------------------------------------------------------------------------
def write_archive(dest: Path, files: Mapping[str, bytes], fmus: Mapping[str, Path]) -> Path:
    """Write the ``.ssp`` ``dest`` (atomically): documents ``files`` (name -> bytes) and ``fmus`` (name -> file)."""
    dest = Path(dest)
    dest.parent.mkdir(parents=True, exist_ok=True)
    tmp = dest.with_name(dest.name + ".tmp")
    with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as zf:
        for name in sorted(files):
            zf.writestr(
                zipfile.ZipInfo(name, date_time=(1980, 1, 1, 0, 0, 0)), files[name], compress_type=zipfile.ZIP_DEFLATED
            )
        for name in sorted(fmus):
            zf.writestr(
                zipfile.ZipInfo(name, date_time=(1980, 1, 1, 0, 0, 0)),
                Path(fmus[name]).read_bytes(),
                compress_type=zipfile.ZIP_DEFLATED,
            )
    tmp.replace(dest)
    return dest


def merged_parameters(spec, mds) -> dict[str, list[Param]]:
    """component -> its parameters (bindings merged in order, later ones winning, as the master applies them;
    only the component's own Real and Integer variables)."""
    out: dict[str, list[Param]] = {}
    for name, comp in spec.components.items():
        types = {v.name: v.type for v in mds[name].modelVariables}
        values: dict[str, str] = {}
        for _, pvs in comp.bindings:
            for p in pvs:
                if types.get(p.name) in ("Real", "Integer"):
                    values[p.name] = p.value
        out[name] = [(n, types[n], int(float(v)) if types[n] == "Integer" else float(v)) for n, v in values.items()]
    return out


def single_binding_ssp(src, dst, overrides: Mapping[str, float] | None = None) -> Path:
    """Copy the system ``src`` (.ssp, folder or .ssd) to the archive ``dst`` with one binding per component.

    Each component gets ``<component>.ssv`` (parameter set :data:`PARAMETER_SET`): libcosim applies only the first
    binding of a component and ecos one named parameter set (docs/interoperability.md). The SSD is otherwise
    unchanged. ``overrides``: '<component>.<variable>' -> value, written into those files (for hosts that take no
    overrides of their own).
    """
    from fmpy import read_model_description

    from ..master.ssd import read_system

    spec = read_system(src)
    with tempfile.TemporaryDirectory(prefix="vesselpf_ssp_") as td:
        mds = {}
        for name in spec.components:
            p = Path(td) / f"{name}.fmu"
            p.write_bytes(spec.fmu_bytes(name))
            mds[name] = read_model_description(str(p), validate=False)
        params = merged_parameters(spec, mds)
        for key, value in (overrides or {}).items():
            cname, _, var = key.partition(".")
            vtype = {v.name: v.type for v in mds[cname].modelVariables}.get(var) if cname in mds else None
            if vtype not in ("Real", "Integer"):
                raise ValueError(f"override {key!r}: not a Real or Integer variable of a component of {src}")
            params[cname] = [p for p in params[cname] if p[0] != var] + [
                (var, vtype, int(value) if vtype == "Integer" else float(value))
            ]
        root = etree.fromstring(spec.ssd_bytes())
        files: dict[str, bytes] = {}
        for comp in root.iterfind("ssd:System/ssd:Elements/ssd:Component", NS):
            name = comp.get("name")
            old = comp.find("ssd:ParameterBindings", NS)
            if old is not None:
                comp.remove(old)
            if not params[name]:
                continue
            files[f"{name}.ssv"] = ssv_xml(PARAMETER_SET, params[name])
            pbs = etree.Element(q("ssd", "ParameterBindings"))
            etree.SubElement(pbs, q("ssd", "ParameterBinding"), type=PARAMETER_SET_MIME, source=f"{name}.ssv")
            conns = comp.find("ssd:Connectors", NS)
            comp.insert(list(comp).index(conns) + 1 if conns is not None else 0, pbs)
        files[SSD_NAME] = etree.tostring(root, xml_declaration=True, encoding="UTF-8", pretty_print=True)
        fmus = {}
        for name, comp in spec.components.items():
            p = Path(td) / "src" / comp.source
            p.parent.mkdir(parents=True, exist_ok=True)
            p.write_bytes(spec.fmu_bytes(name))
            fmus[comp.source] = p
        return write_archive(dst, files, fmus)
