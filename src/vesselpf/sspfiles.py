"""SSP 1.0 system structures (``SystemStructure.ssd`` + ``.ssv`` parameter sets) of the case studies.

Every number comes from :mod:`vesselpf.cases` (the single source); users edit the generated files in ``ssp/<case>/``
instead of code. The files stay within the interoperable subset of ``shared/paper/NOTES.md``: one flat
``ssd:System``, ``version="1.0"``, components with ``source="resources/<Model>.fmu"``, component-to-component
connections only, every declared input connected, ParameterBindings after the Connectors, no LinearTransformation.
"""
from __future__ import annotations

import inspect
import math
import zipfile
from dataclasses import fields
from pathlib import Path
from typing import Dict, Iterable, List, Sequence, Tuple

from lxml import etree

from . import __version__
from .cases import CASES, CaseStudy
from .paths import SinePath
from .vessel import MATRIX_ENTRIES

NS = {
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
}
#: annotation type that carries the macro step and output interval in the SSD's DefaultExperiment
EXPERIMENT_ANNOTATION = "org.vesselpf.experiment"
VPF_NS = "urn:vesselpf:experiment"
FMU_MIME = "application/x-fmu-sharedlibrary"

# -- the FMU interfaces of docs/fmu-interfaces.md: (name, kind, unit or "") ------------------------------------------
Connector = Tuple[str, str, str]


def _io(kind: str, unit: str, *names: str) -> List[Connector]:
    return [(n, kind, unit) for n in names]


#: component name -> (model identifier, connectors); only inputs and outputs (parameters are bound by .ssv files)
COMPONENTS: Dict[str, Tuple[str, List[Connector]]] = {
    "plant": ("VesselPlant", [
        *_io("input", "N", "T_u"), *_io("input", "rad", "T_r"), *_io("input", "m/s", "V_x", "V_y"),
        *_io("output", "m", "x", "y"), *_io("output", "rad", "psi"), *_io("output", "m/s", "u_r", "v_r"),
        *_io("output", "rad/s", "r"),
    ]),
    "observer": ("CurrentObserver", [
        *_io("input", "m", "x", "y"), *_io("input", "rad", "psi"), *_io("input", "m/s", "u_r", "v_r"),
        *_io("output", "m", "x_hat", "y_hat"), *_io("output", "m/s", "Vx_hat", "Vy_hat", "dx_hat", "dy_hat"),
        *_io("output", "m/s2", "dVx_hat", "dVy_hat"), *_io("output", "m/s3", "ddVx_known", "ddVy_known"),
    ]),
    "controller": ("GuidanceController", [
        *_io("input", "m", "x", "y"), *_io("input", "rad", "psi"), *_io("input", "m/s", "u_r", "v_r"),
        *_io("input", "rad/s", "r"),
        *_io("input", "m/s", "Vx_hat", "Vy_hat"), *_io("input", "m/s2", "dVx_hat", "dVy_hat"),
        *_io("input", "m/s3", "ddVx_known", "ddVy_known"),
        *_io("output", "N", "T_u"), *_io("output", "rad", "T_r"), *_io("output", "N", "X", "Y"),
        *_io("output", "N.m", "N"), *_io("output", "m", "theta"),
        *_io("output", "m", "x_bp", "y_bp"), *_io("output", "rad", "psi_d", "psi_tilde"),
        *_io("output", "rad/s", "r_d", "r_tilde"), *_io("output", "", "C_r", "g", "Delta", "tau_u", "tau_r"),
        *_io("output", "m", "x_path", "y_path"), *_io("output", "rad", "gamma_path"),
        *_io("output", "1/m", "kappa_path"),
    ]),
    "current": ("OceanCurrent", [
        *_io("input", "m", "theta"), *_io("output", "m/s", "V_x", "V_y"), *_io("output", "", "switched"),
    ]),
}

#: (start component, connector) -> (end component, connector): the closed loop
CONNECTIONS: List[Tuple[str, str, str, str]] = [
    *[("plant", v, "observer", v) for v in ("x", "y", "psi", "u_r", "v_r")],
    *[("plant", v, "controller", v) for v in ("x", "y", "psi", "u_r", "v_r", "r")],
    *[("observer", v, "controller", v)
      for v in ("Vx_hat", "Vy_hat", "dVx_hat", "dVy_hat", "ddVx_known", "ddVy_known")],
    ("controller", "T_u", "plant", "T_u"), ("controller", "T_r", "plant", "T_r"),
    ("controller", "theta", "current", "theta"),
    ("current", "V_x", "plant", "V_x"), ("current", "V_y", "plant", "V_y"),
]

#: SI base-unit exponents of every unit used by a connector
UNITS: Dict[str, Dict[str, int]] = {
    "m": {"m": 1}, "m/s": {"m": 1, "s": -1}, "m/s2": {"m": 1, "s": -2}, "m/s3": {"m": 1, "s": -3},
    "rad": {"rad": 1}, "rad/s": {"rad": 1, "s": -1}, "N": {"kg": 1, "m": 1, "s": -2},
    "N.m": {"kg": 1, "m": 2, "s": -2}, "1/m": {"m": -1},
}

# -- parameter sets ---------------------------------------------------------------------------------------------------
Param = Tuple[str, str, object]  # (name, "Real" | "Integer", value)


def _sine_defaults() -> Dict[str, float]:
    """The sine path's shape: the defaults of :class:`vesselpf.paths.SinePath` (its single source)."""
    sig = inspect.signature(SinePath.__init__).parameters
    return {f"sine_{k}": float(sig[k].default) for k in ("amplitude", "half_wavelength", "x_end")}


def parameter_sets(case: CaseStudy) -> Dict[str, Tuple[List[Param], Tuple[str, ...]]]:
    """file name -> (parameters, components it is bound to), for one case study."""
    cg = case.initial_cg()
    hull = [(n, "Real", float(getattr(case.hull, n))) for n in MATRIX_ENTRIES]
    gains = [(f.name, "Real", float(getattr(case.gains, f.name))) for f in fields(case.gains)]
    gains += [(f.name, "Real", float(getattr(case.observer, f.name))) for f in fields(case.observer)]
    path: List[Param] = [("path", "Integer", int(case.path))]
    if case.path == SinePath.code:
        path += [(k, "Real", v) for k, v in _sine_defaults().items()]
    initial = [(n, "Real", float(v)) for n, v in zip(("x0", "y0", "psi0", "u0", "v0", "r0"), cg)]
    initial.append(("theta0", "Real", float(case.theta0)))
    current = [("Vx1", "Real", float(case.current1[0])), ("Vy1", "Real", float(case.current1[1])),
               ("Vx2", "Real", float(case.current2[0])), ("Vy2", "Real", float(case.current2[1])),
               ("switch_theta", "Real", float(case.switch_theta))]
    return {
        "vessel.ssv": (hull, ("plant", "controller")),
        "gains.ssv": (gains, ("observer", "controller")),
        "path.ssv": (path, ("controller",)),
        "initial.ssv": (initial, ("plant", "controller")),
        "current.ssv": (current, ("current",)),
    }


def _q(prefix: str, tag: str) -> str:
    return f"{{{NS[prefix]}}}{tag}"


def _real(value: float) -> str:
    if not math.isfinite(value):
        raise ValueError(f"parameter value {value!r} is not finite")
    return repr(float(value))


def ssv_xml(name: str, params: Sequence[Param]) -> bytes:
    """One ``ssv:ParameterSet`` (SSP 1.0)."""
    root = etree.Element(_q("ssv", "ParameterSet"), nsmap={"ssv": NS["ssv"], "ssc": NS["ssc"]},
                         version="1.0", name=name, generationTool=f"vesselpf {__version__}")
    ps = etree.SubElement(root, _q("ssv", "Parameters"))
    for pname, ptype, value in params:
        p = etree.SubElement(ps, _q("ssv", "Parameter"), name=pname)
        text = _real(value) if ptype == "Real" else str(int(value))
        etree.SubElement(p, _q("ssv", ptype), value=text)
    return etree.tostring(root, xml_declaration=True, encoding="UTF-8", pretty_print=True)



def component_element(elements, name: str, source: str, connectors, binding_files) -> "etree._Element":
    """Append an FMU ``ssd:Component`` with its Real connectors (name, kind, unit) and parameter-set bindings."""
    comp = etree.SubElement(elements, _q("ssd", "Component"), name=name, type=FMU_MIME, source=source)
    conns = etree.SubElement(comp, _q("ssd", "Connectors"))
    for cname, kind, unit in connectors:
        c = etree.SubElement(conns, _q("ssd", "Connector"), name=cname, kind=kind)
        real = etree.SubElement(c, _q("ssc", "Real"))
        if unit:
            real.set("unit", unit)
    if binding_files:
        pbs = etree.SubElement(comp, _q("ssd", "ParameterBindings"))
        for fname in binding_files:
            etree.SubElement(pbs, _q("ssd", "ParameterBinding"), type="application/x-ssp-parameter-set",
                             source=fname)
    return comp

def ssd_xml(case: CaseStudy) -> bytes:
    """``SystemStructure.ssd`` of one case study."""
    root = etree.Element(_q("ssd", "SystemStructureDescription"),
                         nsmap={"ssd": NS["ssd"], "ssc": NS["ssc"], "ssv": NS["ssv"]},
                         version="1.0", name=case.name, generationTool=f"vesselpf {__version__}",
                         description=f"vesselpf case study '{case.name}' (docs/master.md)")
    system = etree.SubElement(root, _q("ssd", "System"), name=f"vesselpf_{case.name}")
    elements = etree.SubElement(system, _q("ssd", "Elements"))
    bindings: Dict[str, List[str]] = {c: [] for c in COMPONENTS}
    for fname, (_, comps) in parameter_sets(case).items():
        for c in comps:
            bindings[c].append(fname)
    for cname, (model, connectors) in COMPONENTS.items():
        component_element(elements, cname, f"resources/{model}.fmu", connectors, bindings[cname])
    connections = etree.SubElement(system, _q("ssd", "Connections"))
    for se, sc, ee, ec in CONNECTIONS:
        etree.SubElement(connections, _q("ssd", "Connection"), startElement=se, startConnector=sc,
                         endElement=ee, endConnector=ec)
    units = etree.SubElement(root, _q("ssd", "Units"))
    for uname, exps in UNITS.items():
        u = etree.SubElement(units, _q("ssc", "Unit"), name=uname)
        etree.SubElement(u, _q("ssc", "BaseUnit"), {k: str(v) for k, v in exps.items()})
    de = etree.SubElement(root, _q("ssd", "DefaultExperiment"), startTime="0.0", stopTime=_real(case.stop_time))
    ann = etree.SubElement(etree.SubElement(de, _q("ssd", "Annotations")), _q("ssc", "Annotation"),
                           type=EXPERIMENT_ANNOTATION)
    etree.SubElement(ann, f"{{{VPF_NS}}}Experiment", nsmap={"vpf": VPF_NS},
                     stepSize=_real(case.step), outputInterval=_real(case.output_interval))
    return etree.tostring(root, xml_declaration=True, encoding="UTF-8", pretty_print=True)


def case_files(case: CaseStudy) -> Dict[str, bytes]:
    """file name -> content of the system structure of one case (SSD first)."""
    files = {"SystemStructure.ssd": ssd_xml(case)}
    for fname, (params, _) in parameter_sets(case).items():
        files[fname] = ssv_xml(fname[:-4], params)
    return files


def write_case(case: CaseStudy, folder: Path) -> List[Path]:
    """Write the SSD and SSV files of ``case`` into ``folder`` (created)."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    out = []
    for fname, data in case_files(case).items():
        (folder / fname).write_bytes(data)
        out.append(folder / fname)
    return out


def write_all(root: Path) -> List[Path]:
    """Regenerate ``root/<case>/`` for every built-in case (``ssp/`` of the repository)."""
    out: List[Path] = []
    for name, case in CASES.items():
        out += write_case(case, Path(root) / name)
    return out


def repository_ssp_dir() -> Path:
    """``ssp/`` of the source tree (the checked-in, user-editable system structures)."""
    return Path(__file__).resolve().parents[2] / "ssp"


def _fmu_for(model: str, fmus: Dict[str, Path]) -> Path:
    for key, path in fmus.items():
        if key == model or Path(path).stem == model or COMPONENTS.get(key, ("",))[0] == model:
            return Path(path)
    raise KeyError(f"no FMU for model {model!r} in {sorted(fmus)}")


def pack_archive(folder: Path, fmus: Dict[str, Path], dest: Path) -> Path:
    """Zip the system structure of ``folder`` (SSD + SSV files) and the FMUs (under ``resources/``) into ``dest``."""
    folder, dest = Path(folder), Path(dest)
    dest.parent.mkdir(parents=True, exist_ok=True)
    tmp = dest.with_suffix(dest.suffix + ".tmp")
    with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as zf:
        files = sorted(p for p in folder.iterdir() if p.suffix in (".ssd", ".ssv"))
        for p in files:
            zf.write(p, p.name)
        for model, _ in COMPONENTS.values():
            zf.write(_fmu_for(model, fmus), f"resources/{model}.fmu")
    tmp.replace(dest)
    return dest


def pack_case_archives(dest: Path, fmus: Dict[str, Path], source: Path | None = None) -> List[Path]:
    """Write ``dest/sine.ssp`` and ``dest/zigzag.ssp`` from the checked-in ``ssp/<case>/`` files and the FMUs.

    The archives carry one ``<component>.ssv`` per component, merged from the per-topic files of ``ssp/<case>/``.

    ``fmus`` maps 'plant'/'observer'/'controller'/'current' (or model identifiers) to built .fmu files.
    ``source`` defaults to the repository's ``ssp/`` folder, falling back to a fresh generation if absent.
    """
    import tempfile

    from .osp import single_binding_ssp

    source = repository_ssp_dir() if source is None else Path(source)
    out = []
    for name, case in CASES.items():
        folder = source / name
        with tempfile.TemporaryDirectory() as td:
            if not (folder / "SystemStructure.ssd").is_file():
                folder = Path(td) / "case"
                write_case(case, folder)
            editable = pack_archive(folder, fmus, Path(td) / f"{name}.ssp")
            # one binding per component in the archive: libcosim applies only a component's first binding and ecos
            # one parameter set (docs/interoperability.md); the editable per-topic files stay in ssp/<case>/
            out.append(single_binding_ssp(editable, Path(dest) / f"{name}.ssp"))
    return out


def schema_file(kind: str) -> Path:
    """Path of fmpy's bundled SSP 1.0 schema for 'ssd' or 'ssv'."""
    import fmpy.ssp.ssd

    name = {"ssd": "SystemStructureDescription.xsd", "ssv": "SystemStructureParameterValues.xsd"}[kind]
    return Path(fmpy.ssp.ssd.__file__).parent / "schema" / name


def validate(data: bytes, kind: str, label: str = "") -> None:
    """Validate SSD/SSV bytes against the SSP 1.0 schema; raise ValueError listing every schema error."""
    schema = etree.XMLSchema(file=str(schema_file(kind)))
    root = etree.fromstring(data)
    if not schema.validate(root):
        errs = "\n".join(f"  line {e.line}: {e.message}" for e in schema.error_log)
        raise ValueError(f"{label or kind} does not validate against the SSP 1.0 schema:\n{errs}")


def main(argv: Iterable[str] | None = None) -> int:
    """``python -m vesselpf.sspfiles [root]``: regenerate the checked-in ``ssp/`` files."""
    import sys

    args = list(sys.argv[1:] if argv is None else argv)
    for p in write_all(Path(args[0]) if args else repository_ssp_dir()):
        print(p)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
