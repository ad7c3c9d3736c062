"""Read an SSP 1.0 system structure from a ``.ssp`` archive or an unpacked folder into plain data.

``fmpy.ssp.ssd.read_ssd`` parses and schema-validates the SSD (and the referenced ``.ssv`` files); a second lxml
pass picks up what fmpy drops: connector types, ``ssc:LinearTransformation`` (fmpy looks for it in the wrong
namespace), the DefaultExperiment and the vesselpf experiment annotation (macro step, output interval).
"""

from __future__ import annotations

import io
import math
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

from lxml import etree

from ..ssp.standard import (
    EXCLUDED_INPUTS_ATTRIBUTE,
    EXPERIMENT_ANNOTATION,
    FEEDTHROUGH_ANNOTATION,
    INPUT_NOMINALS_ATTRIBUTE,
    NS,
    PREDICTED_INPUTS_ATTRIBUTE,
    RAMPED_INPUTS_ATTRIBUTE,
    SCHEMAS,
    SSD_NAME,
    STEP_CONTROL_ATTRIBUTES,
    schema_file,
)
from .errors import SystemStructureError
from .stepping import StepControl


@dataclass(frozen=True)
class ConnectorSpec:
    name: str
    kind: str  # input | output | parameter | calculatedParameter | inout
    type: str | None  # Real | Integer | Boolean | String | Enumeration | Binary | None
    unit: str | None = None


@dataclass(frozen=True)
class ParameterValue:
    """One parameter of a binding: ``origin`` names the .ssv file (or 'inline') it came from."""

    name: str
    type: str
    value: str
    origin: str
    unit: str | None = None


@dataclass
class ComponentSpec:
    name: str
    source: str
    connectors: list[ConnectorSpec]
    bindings: list[tuple[str, list[ParameterValue]]] = field(default_factory=list)  # (origin, values), in order
    #: the SSD declares that the outputs do not depend directly on the inputs (``FEEDTHROUGH_ANNOTATION``)
    no_feedthrough: bool = False


@dataclass(frozen=True)
class ConnectionSpec:
    start_element: str
    start_connector: str
    end_element: str
    end_connector: str
    factor: float = 1.0
    offset: float = 0.0

    def label(self) -> str:
        return f"{self.start_element}.{self.start_connector} -> {self.end_element}.{self.end_connector}"


@dataclass
class SystemSpec:
    """A flat SSP system: components, connections and default experiment."""

    location: str  # the .ssp archive or the folder, for messages
    name: str
    components: dict[str, ComponentSpec]
    connections: list[ConnectionSpec]
    start_time: float = 0.0
    stop_time: float | None = None
    step: float | None = None
    output_interval: float | None = None
    step_control: StepControl | None = None  # error-controlled steps by default (the experiment annotation)
    _archive: Path | None = None
    _folder: Path | None = None

    def ssd_bytes(self) -> bytes:
        """The ``SystemStructure.ssd`` this spec was read from."""
        if self._archive is not None:
            with zipfile.ZipFile(self._archive) as zf:
                return zf.read(SSD_NAME)
        return (self._folder / SSD_NAME).read_bytes()

    def fmu_bytes(self, component: str) -> bytes:
        """The FMU file of ``component`` (its ``source``, relative to the SSD)."""
        src = self.components[component].source
        if src.startswith("file:"):
            raise SystemStructureError(
                f"{self.location}: component '{component}': absolute source {src!r} "
                f"is not supported; use a path relative to the SSD (resources/X.fmu)"
            )
        try:
            if self._archive is not None:
                with zipfile.ZipFile(self._archive) as zf:
                    return zf.read(src)
            return (self._folder / src).read_bytes()
        except (KeyError, FileNotFoundError, IsADirectoryError):
            raise SystemStructureError(f"{self.location}: component '{component}': FMU {src!r} not found") from None


def _folder_as_zip(folder: Path) -> io.BytesIO:
    """The SSD and every non-FMU file of an unpacked folder as an in-memory zip (fmpy reads from zips only)."""
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as zf:
        for p in sorted(folder.rglob("*")):
            if p.is_file() and p.suffix.lower() != ".fmu":
                zf.write(p, p.relative_to(folder).as_posix())
    buf.seek(0)
    return buf


def _locate(path: Path) -> tuple[Path | None, Path | None, str]:
    """(archive, folder, label) of a .ssp file, a folder holding SystemStructure.ssd, or an .ssd file."""
    path = Path(path)
    if path.is_dir():
        if not (path / SSD_NAME).is_file():
            raise SystemStructureError(f"{path}: no {SSD_NAME} in this folder")
        return None, path, str(path / SSD_NAME)
    if path.suffix.lower() == ".ssd":
        if path.name != SSD_NAME:
            raise SystemStructureError(f"{path}: the system structure file must be named {SSD_NAME}")
        if not path.is_file():
            raise SystemStructureError(f"{path}: no such file")
        return None, path.parent, str(path)
    if not path.is_file():
        raise SystemStructureError(f"{path}: no such file")
    if not zipfile.is_zipfile(path):
        raise SystemStructureError(f"{path}: not an .ssp (zip) archive, an .ssd file or a folder")
    with zipfile.ZipFile(path) as zf:
        if SSD_NAME not in zf.namelist():
            raise SystemStructureError(f"{path}: the archive has no {SSD_NAME}")
    return path, None, str(path)


_SCHEMAS: dict[str, etree.XMLSchema] = {}


def _schema(name: str) -> etree.XMLSchema:
    """fmpy's copy of the SSP 1.0 schema ``name`` (loaded once)."""
    if name not in _SCHEMAS:
        _SCHEMAS[name] = etree.XMLSchema(file=str(schema_file(name)))
    return _SCHEMAS[name]


def _parse(data: bytes, what: str) -> etree._Element:
    """Parse XML ``data`` of the file ``what``; malformed XML -> :class:`SystemStructureError` with line/column."""
    try:
        return etree.fromstring(data, etree.XMLParser(resolve_entities=False, no_network=True))
    except etree.XMLSyntaxError as exc:
        raise SystemStructureError(f"{what}: malformed XML: {exc}") from None


def _validate(root, schema: str, what: str, expected_root: str) -> None:
    """Schema-validate ``root``; every violation is listed with its line, column and the schema's message."""
    if etree.QName(root).localname != expected_root:
        raise SystemStructureError(
            f"{what}: root element is <{root.tag}>, expected <{expected_root}> in namespace "
            f"{NS['ssd' if expected_root == 'SystemStructureDescription' else 'ssv']}"
        )
    s = _schema(schema)
    if not s.validate(root):
        lines = [f"line {e.line}, column {e.column}: {e.message}" for e in s.error_log]
        raise SystemStructureError(
            f"{what}: does not conform to the SSP 1.0 schema {SCHEMAS[schema]}:\n  " + "\n  ".join(lines)
        )


def _number(text: str | None, what: str, default: float | None = None) -> float | None:
    """A finite float from an attribute value, or an error naming the attribute."""
    if text is None:
        return default
    try:
        value = float(text)
    except ValueError:
        raise SystemStructureError(f"{what} = {text!r} is not a number") from None
    if not math.isfinite(value):
        raise SystemStructureError(f"{what} = {text!r} is not finite")
    return value


def read_system(path) -> SystemSpec:
    """Read and validate the system structure at ``path`` (.ssp archive, folder, or its SystemStructure.ssd)."""
    try:
        return _read_system(path)
    except SystemStructureError:
        raise
    except Exception as exc:  # anything fmpy or lxml did not foresee: still a named, catchable error
        raise SystemStructureError(f"{path}: cannot read the system structure: {type(exc).__name__}: {exc}") from None


def _read_system(path) -> SystemSpec:
    archive, folder, label = _locate(Path(path))
    source = archive if archive is not None else _folder_as_zip(folder)
    names, ssd_bytes, ssv_files = _archive_files(source, label)
    ssd_label = f"{label}: {SSD_NAME}" if archive is not None else label  # the file inside the archive
    root = _parse(ssd_bytes, ssd_label)
    _validate(root, "ssd", ssd_label, "SystemStructureDescription")
    _check_bindings(root, names, ssv_files, label, folder)
    system = _fmpy_system(source, label)
    xml_system = root.find("ssd:System", NS)
    spec = SystemSpec(
        location=label,
        name=root.get("name"),
        components=_components(system, xml_system, label),
        connections=_connections(xml_system, label),
        _archive=archive,
        _folder=folder,
    )
    _read_experiment(root, spec, label)
    return spec


def _archive_files(source, label: str) -> tuple[set, bytes, dict[str, bytes]]:
    """(every file name, the SSD's bytes, name -> bytes of every ``.ssv``) of an archive (or a folder's zip)."""
    try:
        with zipfile.ZipFile(source) as zf:
            names = set(zf.namelist())
            ssd_bytes = zf.read(SSD_NAME)
            files = {n: zf.read(n) for n in names if n.lower().endswith(".ssv")}
    except (zipfile.BadZipFile, OSError, EOFError) as exc:
        raise SystemStructureError(f"{label}: cannot read the archive: {exc}") from None
    if hasattr(source, "seek"):
        source.seek(0)
    return names, ssd_bytes, files


def _check_bindings(root, names: set, ssv_files: dict[str, bytes], label: str, folder: Path | None) -> None:
    """Every ParameterBinding refers to an existing, schema-valid ``.ssv`` (fmpy would fail with a bare KeyError);
    no ParameterMapping and no prefix."""
    for pb in root.iterfind(".//ssd:ParameterBinding", NS):
        src = pb.get("source")
        owner = pb.getparent().getparent().get("name")
        if src is not None and src not in names:
            raise SystemStructureError(f"{label}: ParameterBinding of '{owner}': parameter file {src!r} not found")
        if src is not None:
            if src not in ssv_files:
                raise SystemStructureError(
                    f"{label}: ParameterBinding of '{owner}': {src!r} is not an .ssv "
                    f"parameter file (only SSV bindings are supported)"
                )
            what = str(folder / src) if folder is not None else f"{label}: {src}"
            _validate(_parse(ssv_files[src], what), "ssv", what, "ParameterSet")
        if pb.find("ssd:ParameterMapping", NS) is not None:
            raise SystemStructureError(f"{label}: ParameterMapping is not supported (element '{owner}')")
        if pb.get("prefix"):
            raise SystemStructureError(f"{label}: ParameterBinding prefix is not supported (element '{owner}')")


def _fmpy_system(source, label: str):
    """The system as fmpy reads it (SSV values parsed), restricted to one flat system of FMU components."""
    from fmpy.ssp.ssd import Component, System, read_ssd

    try:
        ssd = read_ssd(source, validate=True)
    except SystemStructureError:
        raise
    except Exception as exc:  # fmpy raises a plain Exception listing the schema errors
        raise SystemStructureError(f"{label}: {exc}") from None
    system = ssd.system
    if system.connectors:
        raise SystemStructureError(
            f"{label}: system-level connectors are not supported "
            f"({', '.join(c.name for c in system.connectors)}); connect components directly"
        )
    if system.parameterBindings:
        raise SystemStructureError(
            f"{label}: system-level ParameterBindings are not supported; bind parameters on the components"
        )
    for el in system.elements:
        if isinstance(el, System):
            raise SystemStructureError(f"{label}: nested system '{el.name}' is not supported (flat systems only)")
        if not isinstance(el, Component):
            raise SystemStructureError(f"{label}: element '{el.name}' ({type(el).__name__}) is not supported")
    return system


def _connectors(xml_component, cname: str, label: str) -> list[ConnectorSpec]:
    """The connectors of one component with their SSC type and unit (fmpy drops both)."""
    connectors = []
    for c in xml_component.iterfind("ssd:Connectors/ssd:Connector", NS):
        ctype, unit = None, None
        for child in c:
            if child.tag.startswith(f"{{{NS['ssc']}}}"):
                ctype, unit = etree.QName(child).localname, child.get("unit")
                break
        connectors.append(ConnectorSpec(c.get("name"), c.get("kind"), ctype, unit))
    seen = set()
    for c in connectors:
        if c.name in seen:
            raise SystemStructureError(f"{label}: component '{cname}' declares connector '{c.name}' twice")
        seen.add(c.name)
    return connectors


def _components(system, xml_system, label: str) -> dict[str, ComponentSpec]:
    xml_components = {c.get("name"): c for c in xml_system.iterfind("ssd:Elements/ssd:Component", NS)}
    components: dict[str, ComponentSpec] = {}
    for el in system.elements:
        if el.name in components:
            raise SystemStructureError(f"{label}: two components named '{el.name}'")
        if el.type not in (None, "application/x-fmu-sharedlibrary"):
            raise SystemStructureError(f"{label}: component '{el.name}': type {el.type!r} is not an FMU")
        bindings = []
        for pb in el.parameterBindings:
            origin = pb.source or f"inline binding of '{el.name}'"
            values = [
                ParameterValue(p.name, p.type, p.value, origin, getattr(p, "unit", None))
                for ps in pb.parameterValues
                for p in ps.parameters
            ]
            bindings.append((origin, values))
        xml = xml_components[el.name]
        no_feedthrough = any(
            a.get("type") == FEEDTHROUGH_ANNOTATION for a in xml.iterfind("ssd:Annotations/ssc:Annotation", NS)
        )
        components[el.name] = ComponentSpec(
            el.name, el.source, _connectors(xml, el.name, label), bindings, no_feedthrough
        )
    return components


def _connections(xml_system, label: str) -> list[ConnectionSpec]:
    """Component-to-component connections with their ``ssc:LinearTransformation`` (fmpy misses its namespace)."""
    connections = []
    for xc in xml_system.iterfind("ssd:Connections/ssd:Connection", NS):
        se, sc, ee, ec = (xc.get(a) for a in ("startElement", "startConnector", "endElement", "endConnector"))
        if se is None or ee is None:
            raise SystemStructureError(
                f"{label}: connection {se}.{sc} -> {ee}.{ec}: connections to the system's "
                f"own connectors are not supported"
            )
        factor, offset = 1.0, 0.0
        for child in xc:
            local = etree.QName(child).localname
            if local == "LinearTransformation":
                where = f"{label}: connection {se}.{sc} -> {ee}.{ec}: LinearTransformation"
                factor = _number(child.get("factor"), f"{where} factor", 1.0)
                offset = _number(child.get("offset"), f"{where} offset", 0.0)
            elif local in (
                "BooleanMappingTransformation",
                "IntegerMappingTransformation",
                "EnumerationMappingTransformation",
            ):
                raise SystemStructureError(f"{label}: connection {se}.{sc} -> {ee}.{ec}: {local} is not supported")
        connections.append(ConnectionSpec(se, sc, ee, ec, factor, offset))
    return connections


def _read_experiment(root, spec: SystemSpec, label: str) -> None:
    """The DefaultExperiment and vesselpf's annotation of the macro step and output interval, into ``spec``."""
    de = root.find("ssd:DefaultExperiment", NS)
    if de is None:
        return
    spec.start_time = _number(de.get("startTime"), f"{label}: DefaultExperiment startTime", 0.0)
    spec.stop_time = _number(de.get("stopTime"), f"{label}: DefaultExperiment stopTime")
    for ann in de.iterfind("ssd:Annotations/ssc:Annotation", NS):
        if ann.get("type") == EXPERIMENT_ANNOTATION and len(ann):
            exp = ann[0]
            where = f"{label}: DefaultExperiment annotation {EXPERIMENT_ANNOTATION}"
            spec.step = _number(exp.get("stepSize"), f"{where} stepSize", spec.step)
            spec.output_interval = _number(exp.get("outputInterval"), f"{where} outputInterval", spec.output_interval)
            if exp.get("tolerance") is not None:
                settings = {
                    field: _number(exp.get(attr), f"{where} {attr}")
                    for attr, field in STEP_CONTROL_ATTRIBUTES.items()
                    if exp.get(attr) is not None
                }
                for attr, field in ((EXCLUDED_INPUTS_ATTRIBUTE, "excluded"), (PREDICTED_INPUTS_ATTRIBUTE, "predicted")):
                    if exp.get(attr) is not None:
                        settings[field] = tuple(exp.get(attr).split())
                if exp.get(INPUT_NOMINALS_ATTRIBUTE) is not None:
                    settings["nominals"] = tuple(
                        _nominal_pair(item, f"{where} {INPUT_NOMINALS_ATTRIBUTE}")
                        for item in exp.get(INPUT_NOMINALS_ATTRIBUTE).split()
                    )
                if exp.get(RAMPED_INPUTS_ATTRIBUTE) is not None:
                    settings["ramped"] = tuple(
                        _ramped_entry(item, f"{where} {RAMPED_INPUTS_ATTRIBUTE}")
                        for item in exp.get(RAMPED_INPUTS_ATTRIBUTE).split()
                    )
                try:
                    spec.step_control = StepControl(**settings).check()
                except ValueError as exc:
                    raise SystemStructureError(f"{where}: {exc}") from None
                connected = {f"{c.end_element}.{c.end_connector}" for c in spec.connections}
                named = {EXCLUDED_INPUTS_ATTRIBUTE: settings.get("excluded", ())}
                named[PREDICTED_INPUTS_ATTRIBUTE] = settings.get("predicted", ())
                named[INPUT_NOMINALS_ATTRIBUTE] = [n for n, _ in settings.get("nominals", ())]
                ramped = settings.get("ramped", ())
                named[RAMPED_INPUTS_ATTRIBUTE] = [n for name, pieces in ramped for n in (name, *pieces)]
                for attr, names in named.items():
                    bad = sorted(set(names) - connected)
                    if bad:
                        raise SystemStructureError(f"{where} {attr}: {bad} name no connected input")


def _ramped_entry(item: str, where: str) -> tuple[str, tuple[str, ...]]:
    """``'<component>.<input>=<rate>,<duration>,...'`` -> (name, (rate, duration, ...)); SystemStructureError naming the
    item otherwise (the names themselves are checked with the step control)."""
    name, sep, text = item.partition("=")
    if not sep or not text:
        raise SystemStructureError(f"{where}: {item!r} is not '<component>.<input>=<rate>,<duration>,...'")
    return name, tuple(text.split(","))


def _nominal_pair(item: str, where: str) -> tuple[str, float]:
    """``'<component>.<input>=<nominal>'`` -> (name, nominal); SystemStructureError naming the item otherwise."""
    name, sep, text = item.partition("=")
    if not sep:
        raise SystemStructureError(f"{where}: {item!r} is not '<component>.<input>=<nominal>'")
    return name, _number(text, f"{where} {name}")


# -- parameter values against the FMUs' model descriptions (before anything is instantiated) ---------------------------
_ACCEPTS = {
    "Real": ("Real", "Integer", None),
    "Integer": ("Integer", None),
    "Enumeration": ("Enumeration", "Integer", None),
    "Boolean": ("Boolean", None),
    "String": ("String", None),
}


def _attr(var, name: str):
    """``var.<name>`` or, if unset, its declared type's (fmpy keeps both)."""
    value = getattr(var, name, None)
    if value is None and getattr(var, "declaredType", None) is not None:
        value = getattr(var.declaredType, name, None)
    return value


def parse_value(var, vtype: str | None, text: str, what: str):
    """The value of ``text`` for the FMU variable ``var`` (fmpy ScalarVariable); an error names ``what`` and the
    expectation: type, finiteness and the variable's declared [min, max]."""
    if vtype not in _ACCEPTS.get(var.type, ()):
        raise SystemStructureError(f"{what}: a {vtype} value for the {var.type} variable '{var.name}'")
    try:
        if var.type == "Real":
            value = float(text)
            if not math.isfinite(value):
                raise ValueError("not finite")
        elif var.type in ("Integer", "Enumeration"):
            value = int(str(text).strip())
        elif var.type == "Boolean":
            t = str(text).strip().lower()
            if t not in ("true", "false", "1", "0"):
                raise ValueError("expected true, false, 1 or 0")
            return t in ("true", "1")
        else:
            return str(text)
    except ValueError as exc:
        raise SystemStructureError(f"{what} = {text!r}: not a valid {var.type} value ({exc})") from None
    lo, hi = _attr(var, "min"), _attr(var, "max")
    lo = float(lo) if lo is not None else -math.inf
    hi = float(hi) if hi is not None else math.inf
    if not lo <= value <= hi:
        unit = _attr(var, "unit")
        raise SystemStructureError(
            f"{what} = {text}: outside the declared range [{lo:g}, {hi:g}]"
            f"{' ' + unit if unit else ''} of the FMU variable '{var.name}'"
        )
    return value


def check_parameter_values(
    spec: SystemSpec, parameters: dict[str, dict[str, tuple[str, str, str]]], model_descriptions: dict[str, object]
) -> None:
    """Before any FMU is instantiated: every applied parameter (``component -> variable -> (type, text, origin)``)
    parses as its FMU variable's type, is finite and within the variable's [min, max]; every unit given in an SSV,
    an inline binding or a connector equals the FMU variable's unit (no unit conversion is done)."""
    loc = spec.location
    for cname, params in parameters.items():
        variables = {v.name: v for v in model_descriptions[cname].modelVariables}
        for name, (vtype, text, origin) in params.items():
            var = variables.get(name)
            if var is None:
                raise SystemStructureError(f"{loc}: {origin}: '{name}' is not a variable of component '{cname}'")
            parse_value(var, vtype, text, f"{loc}: {origin}: parameter '{cname}.{name}'")
        comp = spec.components[cname]

        def same_unit(var, given, what):
            unit = _attr(var, "unit") if var is not None and given is not None else None
            if unit is not None and given != unit:
                raise SystemStructureError(
                    f"{loc}: {what} '{given}', the FMU variable is in '{unit}' (units must "
                    f"match; no conversion is done)"
                )

        for origin, values in comp.bindings:
            for pv in values:
                same_unit(variables.get(pv.name), pv.unit, f"{origin}: parameter '{cname}.{pv.name}' is given in")
        for k in comp.connectors:
            same_unit(variables.get(k.name), k.unit, f"component '{cname}': connector '{k.name}' has unit")
