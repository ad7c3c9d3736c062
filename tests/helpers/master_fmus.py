"""Small pythonfmu FMUs (integrator, gain, source, failing step) and SSD writers for the master's unit tests.

Helper module (no tests). Each FMU gets a unique script/class name: pythonfmu imports scripts by file name into the
host and the first one loaded wins. Outputs get explicit ``dependencies`` (pythonfmu writes none, which FMI 2.0 reads
as "depends on every input").
"""

from __future__ import annotations

import itertools
import os
import uuid
import zipfile
from collections.abc import Iterable, Sequence
from pathlib import Path

import pythonfmu.builder as _builder  # the installed one, before any FMU's bundled copy can shadow it
from lxml import etree

assert (Path(_builder.__file__).parent / "resources" / "binaries").is_dir(), _builder.__file__

_counter = itertools.count()
_TAG = uuid.uuid4().hex[:6]

_HEADER = """
from pythonfmu import Fmi2Slave, Fmi2Causality, Fmi2Variability, Real


class {cls}(Fmi2Slave):
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
"""

BODIES = {
    # x' = u (explicit Euler inside doStep: exact for a held input); output x has no feedthrough
    "integrator": (
        """
        self.u = 0.0
        self.x = 0.0
        self.x0 = 0.0
        self.register_variable(Real("x0", causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed))
        self.register_variable(Real("u", causality=Fmi2Causality.input))
        self.register_variable(Real("x", causality=Fmi2Causality.output, getter=lambda: self.x))

    def exit_initialization_mode(self):
        self.x = self.x0

    def do_step(self, t, dt):
        self.x += dt * self.u
        return True
""",
        {"x": ""},
    ),
    # y = k u (direct feedthrough)
    "gain": (
        """
        self.k = 2.0
        self.u = 0.0
        self.register_variable(Real("k", causality=Fmi2Causality.parameter, variability=Fmi2Variability.tunable))
        self.register_variable(Real("u", causality=Fmi2Causality.input))
        self.register_variable(Real("y", causality=Fmi2Causality.output, getter=lambda: self.k * self.u))

    def do_step(self, t, dt):
        return True
""",
        {"y": "u"},
    ),
    # y = time at the start of the step (no inputs)
    "clock": (
        """
        self.t = 0.0
        self.offset = 0.0
        self.register_variable(Real("offset", causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed))
        self.register_variable(Real("y", causality=Fmi2Causality.output, getter=lambda: self.t + self.offset))

    def do_step(self, t, dt):
        self.t = t + dt
        return True
""",
        {"y": ""},
    ),
    # passes u through and raises in doStep once t >= fail_time
    "failing": (
        """
        self.u = 0.0
        self.fail_time = 1.0
        self.register_variable(Real("fail_time", causality=Fmi2Causality.parameter,
                                    variability=Fmi2Variability.fixed))
        self.register_variable(Real("u", causality=Fmi2Causality.input))
        self.register_variable(Real("y", causality=Fmi2Causality.output, getter=lambda: self.u))

    def do_step(self, t, dt):
        if t >= self.fail_time - 1e-12:
            raise ValueError(f"deliberate failure at t = {t}")
        return True
""",
        {"y": "u"},
    ),
}


def build_fmu(kind: str, dest: Path, deps: dict[str, str] | None = None, state: bool = False) -> tuple[Path, str]:
    """Build one test FMU of ``kind`` into ``dest``; returns (path, model identifier).

    ``deps`` overrides the outputs' ``dependencies`` (output name -> space-separated input names, or None to omit);
    ``state``: declare canGetAndSetFMUstate (pythonfmu saves the registered variables).
    """
    from pythonfmu import FmuBuilder

    body, default_deps = BODIES[kind]
    cls = f"T{kind.capitalize()}{_TAG}{next(_counter)}"
    src = Path(dest) / "src" / cls
    src.mkdir(parents=True, exist_ok=True)
    script = src / f"{cls.lower()}.py"
    script.write_text(_HEADER.format(cls=cls) + body)
    options = {"canGetAndSetFMUstate": "true"} if state else {}
    fmu = FmuBuilder.build_FMU(script, dest=Path(dest), needsExecutionTool="false", **options)
    set_dependencies(fmu, default_deps if deps is None else deps)
    return Path(fmu), cls


def edit_model_description(fmu: Path, edit) -> None:
    """Rewrite ``fmu`` in place with ``edit(root)`` applied to its modelDescription.xml (an lxml element)."""
    with zipfile.ZipFile(fmu) as zf:
        items = {n: zf.read(n) for n in zf.namelist()}
    root = etree.fromstring(items["modelDescription.xml"])
    edit(root)
    items["modelDescription.xml"] = etree.tostring(root, xml_declaration=True, encoding="UTF-8")
    tmp = Path(str(fmu) + ".tmp")
    with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as zf:
        for n, data in items.items():
            zf.writestr(n, data)
    os.replace(tmp, fmu)


def set_dependencies(fmu: Path, deps: dict[str, str | None]) -> None:
    """Rewrite the FMU's ModelStructure/Outputs with ``dependencies`` given by variable names."""

    def edit(root):
        names = [v.get("name") for v in root.find("ModelVariables")]
        index = {n: str(i + 1) for i, n in enumerate(names)}
        for u in root.find("ModelStructure").find("Outputs"):
            d = deps.get(names[int(u.get("index")) - 1])
            if d is None:
                u.attrib.pop("dependencies", None)
            else:
                u.set("dependencies", " ".join(index[n] for n in d.split()))

    edit_model_description(fmu, edit)


# -- SSD writer for the tests ------------------------------------------------------------------------------------------
SSD_NS = "http://ssp-standard.org/SSP1/SystemStructureDescription"
SSC_NS = "http://ssp-standard.org/SSP1/SystemStructureCommon"
SSV_NS = "http://ssp-standard.org/SSP1/SystemStructureParameterValues"


def write_ssd(
    folder: Path,
    components: dict[str, tuple[str, Sequence[tuple[str, str]]]],
    connections: Iterable[tuple[str, str, str, str, tuple[float, float] | None]],
    inline_params: dict[str, dict[str, float]] | None = None,
    ssv_bindings: dict[str, list[str]] | None = None,
    stop: float | None = None,
) -> Path:
    """Write ``folder/SystemStructure.ssd``: components name -> (model identifier, [(connector, kind)]).

    The FMUs must be at ``folder/resources/<model>.fmu``. A connection's fifth item is an optional
    (factor, offset) LinearTransformation.
    """
    q = lambda ns, tag: f"{{{ns}}}{tag}"
    root = etree.Element(
        q(SSD_NS, "SystemStructureDescription"),
        nsmap={"ssd": SSD_NS, "ssc": SSC_NS, "ssv": SSV_NS},
        version="1.0",
        name="test",
    )
    system = etree.SubElement(root, q(SSD_NS, "System"), name="test")
    elements = etree.SubElement(system, q(SSD_NS, "Elements"))
    for name, (model, connectors) in components.items():
        comp = etree.SubElement(
            elements,
            q(SSD_NS, "Component"),
            name=name,
            type="application/x-fmu-sharedlibrary",
            source=f"resources/{model}.fmu",
        )
        cs = etree.SubElement(comp, q(SSD_NS, "Connectors"))
        for cname, kind in connectors:
            c = etree.SubElement(cs, q(SSD_NS, "Connector"), name=cname, kind=kind)
            etree.SubElement(c, q(SSC_NS, "Real"))
        pbs_needed = (inline_params or {}).get(name) or (ssv_bindings or {}).get(name)
        if pbs_needed:
            pbs = etree.SubElement(comp, q(SSD_NS, "ParameterBindings"))
            for src in (ssv_bindings or {}).get(name, []):
                etree.SubElement(pbs, q(SSD_NS, "ParameterBinding"), source=src)
            if (inline_params or {}).get(name):
                pb = etree.SubElement(pbs, q(SSD_NS, "ParameterBinding"))
                pv = etree.SubElement(pb, q(SSD_NS, "ParameterValues"))
                ps = etree.SubElement(pv, q(SSV_NS, "ParameterSet"), version="1.0", name="inline")
                params = etree.SubElement(ps, q(SSV_NS, "Parameters"))
                for pname, value in inline_params[name].items():
                    p = etree.SubElement(params, q(SSV_NS, "Parameter"), name=pname)
                    etree.SubElement(p, q(SSV_NS, "Real"), value=repr(float(value)))
    conns = list(connections)
    if conns:
        ce = etree.SubElement(system, q(SSD_NS, "Connections"))
        for se, sc, ee, ec, lt in conns:
            c = etree.SubElement(
                ce, q(SSD_NS, "Connection"), startElement=se, startConnector=sc, endElement=ee, endConnector=ec
            )
            if lt is not None:
                etree.SubElement(c, q(SSC_NS, "LinearTransformation"), factor=repr(lt[0]), offset=repr(lt[1]))
    if stop is not None:
        etree.SubElement(root, q(SSD_NS, "DefaultExperiment"), startTime="0.0", stopTime=repr(stop))
    path = Path(folder) / "SystemStructure.ssd"
    path.write_bytes(etree.tostring(root, xml_declaration=True, encoding="UTF-8", pretty_print=True))
    return path


def write_ssv(path: Path, params: dict[str, float]) -> Path:
    q = lambda ns, tag: f"{{{ns}}}{tag}"
    root = etree.Element(q(SSV_NS, "ParameterSet"), nsmap={"ssv": SSV_NS}, version="1.0", name=Path(path).stem)
    ps = etree.SubElement(root, q(SSV_NS, "Parameters"))
    for pname, value in params.items():
        p = etree.SubElement(ps, q(SSV_NS, "Parameter"), name=pname)
        etree.SubElement(p, q(SSV_NS, "Real"), value=repr(float(value)))
    Path(path).write_bytes(etree.tostring(root, xml_declaration=True, encoding="UTF-8", pretty_print=True))
    return Path(path)
