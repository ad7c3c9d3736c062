"""Read an SSP 1.0 system structure from a ``.ssp`` archive or an unpacked folder into plain data.

``fmpy.ssp.ssd.read_ssd`` parses and schema-validates the SSD (and the referenced ``.ssv`` files); a second lxml
pass picks up what fmpy drops: connector types, ``ssc:LinearTransformation`` (fmpy looks for it in the wrong
namespace), the DefaultExperiment and the vesselpf experiment annotation (macro step, output interval).
"""
from __future__ import annotations

import io
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Dict, List, Optional, Tuple

from lxml import etree

from .errors import SystemStructureError

NS = {
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
}
EXPERIMENT_ANNOTATION = "org.vesselpf.experiment"
SSD_NAME = "SystemStructure.ssd"


@dataclass(frozen=True)
class ConnectorSpec:
    name: str
    kind: str                  # input | output | parameter | calculatedParameter | inout
    type: Optional[str]        # Real | Integer | Boolean | String | Enumeration | Binary | None
    unit: Optional[str] = None


@dataclass(frozen=True)
class ParameterValue:
    """One parameter of a binding: ``origin`` names the .ssv file (or 'inline') it came from."""

    name: str
    type: str
    value: str
    origin: str


@dataclass
class ComponentSpec:
    name: str
    source: str
    connectors: List[ConnectorSpec]
    bindings: List[Tuple[str, List[ParameterValue]]] = field(default_factory=list)  # (origin, values), in order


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

    location: str                      # the .ssp archive or the folder, for messages
    name: str
    components: Dict[str, ComponentSpec]
    connections: List[ConnectionSpec]
    start_time: float = 0.0
    stop_time: Optional[float] = None
    step: Optional[float] = None
    output_interval: Optional[float] = None
    _archive: Optional[Path] = None
    _folder: Optional[Path] = None

    def fmu_bytes(self, component: str) -> bytes:
        """The FMU file of ``component`` (its ``source``, relative to the SSD)."""
        src = self.components[component].source
        if src.startswith("file:"):
            raise SystemStructureError(f"{self.location}: component '{component}': absolute source {src!r} "
                                       f"is not supported; use a path relative to the SSD (resources/X.fmu)")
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


def _locate(path: Path) -> Tuple[Optional[Path], Optional[Path], str]:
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


def read_system(path) -> SystemSpec:
    """Read and validate the system structure at ``path`` (.ssp archive, folder, or its SystemStructure.ssd)."""
    from fmpy.ssp.ssd import Component, System, read_ssd, validate_tree

    archive, folder, label = _locate(Path(path))
    source = archive if archive is not None else _folder_as_zip(folder)
    # the referenced .ssv files must exist: fmpy would fail with a bare KeyError
    with zipfile.ZipFile(source) as zf:
        names = set(zf.namelist())
        root = etree.fromstring(zf.read(SSD_NAME))
    if hasattr(source, "seek"):
        source.seek(0)
    try:
        validate_tree(root, "SystemStructureDescription.xsd")
    except Exception as exc:
        raise SystemStructureError(f"{label}: {exc}") from None
    for pb in root.iterfind(".//ssd:ParameterBinding", NS):
        src = pb.get("source")
        if src is not None and src not in names:
            owner = pb.getparent().getparent()
            raise SystemStructureError(f"{label}: ParameterBinding of '{owner.get('name')}': "
                                       f"parameter file {src!r} not found")
        if pb.find("ssd:ParameterMapping", NS) is not None:
            raise SystemStructureError(f"{label}: ParameterMapping is not supported (element "
                                       f"'{pb.getparent().getparent().get('name')}')")
        if pb.get("prefix"):
            raise SystemStructureError(f"{label}: ParameterBinding prefix is not supported (element "
                                       f"'{pb.getparent().getparent().get('name')}')")
    try:
        ssd = read_ssd(source, validate=True)
    except SystemStructureError:
        raise
    except Exception as exc:  # fmpy raises a plain Exception listing the schema errors
        raise SystemStructureError(f"{label}: {exc}") from None

    system = ssd.system
    if system.connectors:
        raise SystemStructureError(f"{label}: system-level connectors are not supported "
                                   f"({', '.join(c.name for c in system.connectors)}); connect components directly")
    if system.parameterBindings:
        raise SystemStructureError(f"{label}: system-level ParameterBindings are not supported; bind parameters "
                                   f"on the components")
    for el in system.elements:
        if isinstance(el, System):
            raise SystemStructureError(f"{label}: nested system '{el.name}' is not supported (flat systems only)")
        if not isinstance(el, Component):
            raise SystemStructureError(f"{label}: element '{el.name}' ({type(el).__name__}) is not supported")

    xml_system = root.find("ssd:System", NS)
    xml_components = {c.get("name"): c for c in xml_system.iterfind("ssd:Elements/ssd:Component", NS)}
    components: Dict[str, ComponentSpec] = {}
    for el in system.elements:
        if el.name in components:
            raise SystemStructureError(f"{label}: two components named '{el.name}'")
        if el.type not in (None, "application/x-fmu-sharedlibrary"):
            raise SystemStructureError(f"{label}: component '{el.name}': type {el.type!r} is not an FMU")
        connectors = []
        for c in xml_components[el.name].iterfind("ssd:Connectors/ssd:Connector", NS):
            ctype, unit = None, None
            for child in c:
                if child.tag.startswith(f"{{{NS['ssc']}}}"):
                    ctype = etree.QName(child).localname
                    unit = child.get("unit")
                    break
            connectors.append(ConnectorSpec(c.get("name"), c.get("kind"), ctype, unit))
        seen = set()
        for c in connectors:
            if c.name in seen:
                raise SystemStructureError(f"{label}: component '{el.name}' declares connector '{c.name}' twice")
            seen.add(c.name)
        bindings = []
        xml_bindings = list(xml_components[el.name].iterfind("ssd:ParameterBindings/ssd:ParameterBinding", NS))
        for pb, xpb in zip(el.parameterBindings, xml_bindings):
            origin = pb.source or f"inline binding of '{el.name}'"
            values = [ParameterValue(p.name, p.type, p.value, origin)
                      for ps in pb.parameterValues for p in ps.parameters]
            bindings.append((origin, values))
        components[el.name] = ComponentSpec(el.name, el.source, connectors, bindings)

    connections = []
    for xc in xml_system.iterfind("ssd:Connections/ssd:Connection", NS):
        se, sc, ee, ec = (xc.get(a) for a in ("startElement", "startConnector", "endElement", "endConnector"))
        if se is None or ee is None:
            raise SystemStructureError(f"{label}: connection {se}.{sc} -> {ee}.{ec}: connections to the system's "
                                       f"own connectors are not supported")
        factor, offset = 1.0, 0.0
        for child in xc:
            local = etree.QName(child).localname
            if local == "LinearTransformation":
                factor = float(child.get("factor", 1.0))
                offset = float(child.get("offset", 0.0))
            elif local in ("BooleanMappingTransformation", "IntegerMappingTransformation",
                           "EnumerationMappingTransformation"):
                raise SystemStructureError(f"{label}: connection {se}.{sc} -> {ee}.{ec}: {local} is not supported")
        connections.append(ConnectionSpec(se, sc, ee, ec, factor, offset))

    spec = SystemSpec(location=label, name=root.get("name"), components=components, connections=connections,
                      _archive=archive, _folder=folder)
    de = root.find("ssd:DefaultExperiment", NS)
    if de is not None:
        spec.start_time = float(de.get("startTime", 0.0))
        spec.stop_time = float(de.get("stopTime")) if de.get("stopTime") is not None else None
        for ann in de.iterfind("ssd:Annotations/ssc:Annotation", NS):
            if ann.get("type") == EXPERIMENT_ANNOTATION and len(ann):
                exp = ann[0]
                if exp.get("stepSize") is not None:
                    spec.step = float(exp.get("stepSize"))
                if exp.get("outputInterval") is not None:
                    spec.output_interval = float(exp.get("outputInterval"))
    return spec
