"""Bad SSP/SSV input (docs/reliability.md): one SystemStructureError naming the file, the element and what was
expected, raised before any FMU is instantiated; ``vesselpf run`` exits 2 with the error in manifest.json and
writes no results.csv."""

from __future__ import annotations

import argparse
import json
import shutil
import zipfile
from pathlib import Path

import pytest
from helpers.master_fmus import build_fmu, edit_model_description, write_ssd, write_ssv
from lxml import etree

from vesselpf.master import Simulation, SystemStructureError
from vesselpf.runner import run_command

OUT, IN = "output", "input"


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    d = tmp_path_factory.mktemp("fmus")
    out = {kind: build_fmu(kind, d) for kind in ("clock", "gain", "integrator")}
    ranged, mid = build_fmu("gain", d)  # k declared in [0, 10] m, u in m
    patch_md(ranged, {"k": {"min": "0", "max": "10", "unit": "m"}, "u": {"unit": "m"}})
    out["ranged"] = (ranged, mid)
    return out


def patch_md(fmu: Path, attrs) -> None:
    """Set attributes of the type element (<Real>) of variables of ``fmu``'s model description."""

    def edit(root):
        for sv in root.find("ModelVariables"):
            for k, v in attrs.get(sv.get("name"), {}).items():
                sv[0].set(k, v)

    edit_model_description(fmu, edit)


def make(folder: Path, fmus, gain="gain", params=None, ssv=None, connections=None, g_connectors=None) -> Path:
    """clock -> g (a gain) with inline ``params`` on g and optional .ssv files bound to g."""
    res = folder / "resources"
    res.mkdir(parents=True, exist_ok=True)
    comps = {}
    for name, kind, connectors in (
        ("clock", "clock", [("y", OUT)]),
        ("g", gain, g_connectors or [("u", IN), ("y", OUT)]),
    ):
        path, model = fmus[kind]
        shutil.copy(path, res / f"{model}.fmu")
        comps[name] = (model, connectors)
    for fname, values in (ssv or {}).items():
        write_ssv(folder / fname, values)
    write_ssd(
        folder,
        comps,
        connections if connections is not None else [("clock", "y", "g", "u", None)],
        inline_params={"g": params} if params else None,
        ssv_bindings={"g": list(ssv)} if ssv else None,
        stop=1.0,
    )
    return folder


def ssd(folder: Path) -> Path:
    return folder / "SystemStructure.ssd"


def edit(path: Path, old: str, new: str) -> None:
    text = path.read_text()
    assert old in text, (old, text)
    path.write_text(text.replace(old, new, 1))


def set_connector_type(folder: Path, comp: str, conn: str, tag: str, **attrs) -> None:
    """Replace the type element of connector ``comp.conn`` in the SSD by ``<ssc:tag attrs/>``."""
    ns = {
        "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
        "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    }
    tree = etree.parse(str(ssd(folder)))
    c = tree.find(f".//ssd:Component[@name='{comp}']/ssd:Connectors/ssd:Connector[@name='{conn}']", ns)
    c.remove(c[0])
    etree.SubElement(c, f"{{{ns['ssc']}}}{tag}", **attrs)
    tree.write(str(ssd(folder)), xml_declaration=True, encoding="UTF-8")


def rejected(folder: Path, tmp_path: Path, *patterns: str) -> str:
    """The system fails to load with every pattern in the message; ``vesselpf run`` keeps the error on disk."""
    with pytest.raises(SystemStructureError) as info:
        Simulation(folder).close()
    msg = str(info.value)
    for p in patterns:
        assert p in msg, (p, msg)
    out = tmp_path / "run_out"
    args = argparse.Namespace(
        system=str(folder),
        step=0.1,
        stop=None,
        output_interval=None,
        out=str(out),
        no_plots=True,
        quiet=True,
        timeout=None,
    )
    assert run_command(args) == 2
    m = json.loads((out / "manifest.json").read_text())
    assert m["complete"] is False and m["error"] == msg and "rows" not in m
    assert not (out / "results.csv").exists()  # nothing ran
    return msg


# -- XML and schema -------------------------------------------------------------------------------------------------
def test_malformed_ssd(tmp_path, fmus):
    f = make(tmp_path / "s", fmus)
    edit(ssd(f), "</ssd:System>", "</ssd:Sys>")
    rejected(f, tmp_path, str(ssd(f)), "malformed XML", "line")


def test_malformed_ssv(tmp_path, fmus):
    f = make(tmp_path / "s", fmus, ssv={"g.ssv": {"k": 3.0}})
    edit(f / "g.ssv", "<ssv:Parameters>", "<ssv:Parameters><oops>")
    rejected(f, tmp_path, str(f / "g.ssv"), "malformed XML")


def test_ssd_schema_violation_names_line_and_element(tmp_path, fmus):
    f = make(tmp_path / "s", fmus)
    edit(ssd(f), 'kind="output"', 'kind="sideways"')
    rejected(f, tmp_path, str(ssd(f)), "does not conform to the SSP 1.0 schema", "line ", "kind", "sideways")


def test_ssv_schema_violation(tmp_path, fmus):
    f = make(tmp_path / "s", fmus, ssv={"g.ssv": {"k": 3.0}})
    edit(f / "g.ssv", "<ssv:Real ", "<ssv:Realistic ")
    rejected(f, tmp_path, str(f / "g.ssv"), "SystemStructureParameterValues.xsd", "Realistic")


def test_wrong_root_element(tmp_path, fmus):
    f = make(tmp_path / "s", fmus, ssv={"g.ssv": {"k": 3.0}})
    shutil.copy(ssd(f), f / "g.ssv")  # an SSD where the SSV should be
    rejected(f, tmp_path, "g.ssv", "expected <ParameterSet>")


# -- FMUs -----------------------------------------------------------------------------------------------------------
def test_missing_fmu(tmp_path, fmus):
    f = make(tmp_path / "s", fmus)
    model = fmus["gain"][1]
    (f / "resources" / f"{model}.fmu").unlink()
    rejected(f, tmp_path, str(ssd(f)), "component 'g'", f"FMU 'resources/{model}.fmu' not found")


@pytest.mark.parametrize(
    "how, words",
    [
        ("text", ["not an FMU (zip) file"]),
        ("no_md", ["has no modelDescription.xml"]),
        ("bad_md", ["cannot read the model description"]),
        ("no_binary", ["has no binaries/linux64/", "binaries for: none"]),
        ("crc", ["corrupt FMU (zip) file: bad CRC in"]),
    ],
)
def test_corrupt_fmu(tmp_path, fmus, how, words):
    f = make(tmp_path / "s", fmus)
    path = f / "resources" / f"{fmus['gain'][1]}.fmu"
    with zipfile.ZipFile(path) as zf:
        items = {n: zf.read(n) for n in zf.namelist()}
    if how == "text":
        path.write_text("this is not a zip file")
    elif how == "crc":  # flip bytes inside the stored (uncompressed) model description
        with zipfile.ZipFile(path, "w", zipfile.ZIP_STORED) as zf:
            for n, data in items.items():
                zf.writestr(n, data)
        raw = bytearray(path.read_bytes())
        i = raw.find(b"fmiModelDescription")
        raw[i : i + 5] = b"XXXXX"
        path.write_bytes(bytes(raw))
    else:
        if how == "no_md":
            items.pop("modelDescription.xml")
        elif how == "bad_md":
            items["modelDescription.xml"] = b"<fmiModelDescription fmiVersion='2.0'><unclosed>"
        else:
            items = {n: d for n, d in items.items() if not n.startswith("binaries/")}
        with zipfile.ZipFile(path, "w") as zf:
            for n, data in items.items():
                zf.writestr(n, data)
    rejected(f, tmp_path, str(ssd(f)), "component 'g'", *words)


# -- connections ----------------------------------------------------------------------------------------------------
def test_unknown_component_connector_and_variable(tmp_path, fmus):
    f = make(tmp_path / "a", fmus, connections=[("clock", "y", "h", "u", None)])
    rejected(f, tmp_path / "a", "connection clock.y -> h.u: unknown component 'h'")
    f = make(tmp_path / "b", fmus, connections=[("clock", "y", "g", "v", None)])
    rejected(f, tmp_path / "b", "connection clock.y -> g.v: component 'g' has no connector 'v'")
    f = make(
        tmp_path / "c",
        fmus,
        g_connectors=[("u", IN), ("y", OUT), ("v", IN)],
        connections=[("clock", "y", "g", "v", None), ("clock", "y", "g", "u", None)],
    )
    rejected(f, tmp_path / "c", "connection clock.y -> g.v: the FMU of 'g' has no variable 'v'")


def test_connector_type_and_kind_must_match_the_fmu(tmp_path, fmus):
    f = make(tmp_path / "a", fmus)
    set_connector_type(f, "g", "u", "Integer")
    rejected(f, tmp_path / "a", "component 'g': connector 'u' is declared Integer but the FMU variable is Real")
    f = make(tmp_path / "b", fmus, g_connectors=[("u", IN), ("y", IN)])
    rejected(f, tmp_path / "b", "component 'g': connector 'y' is declared input but the FMU variable is output")


def test_connection_needs_an_output_and_an_input(tmp_path, fmus):
    f = make(tmp_path / "s", fmus, connections=[("clock", "y", "g", "y", None), ("clock", "y", "g", "u", None)])
    rejected(
        f, tmp_path, "connection clock.y -> g.y: needs one output and one input, got clock.y (output) and g.y (output)"
    )


def test_a_reversed_connection_is_rejected(tmp_path, fmus):
    """Was accepted silently (oriented output -> input by the master): SSP connections run start -> end."""
    f = make(tmp_path / "s", fmus, connections=[("g", "u", "clock", "y", None)])
    rejected(f, tmp_path, "connection g.u -> clock.y: reversed: it starts at the input g.u", "swap start and end")


def test_a_truncated_ssd_inside_an_archive_names_the_file(tmp_path, fmus):
    folder = make(tmp_path / "s", fmus)
    data = ssd(folder).read_bytes()
    ssp = tmp_path / "sys.ssp"
    with zipfile.ZipFile(ssp, "w") as zf:
        zf.writestr("SystemStructure.ssd", data[: len(data) // 2])
        for p in (folder / "resources").iterdir():
            zf.write(p, f"resources/{p.name}")
    with pytest.raises(SystemStructureError) as info:
        Simulation(ssp).close()
    assert str(info.value).startswith(f"{ssp}: SystemStructure.ssd: malformed XML: "), str(info.value)


def test_input_connected_twice_or_not_at_all(tmp_path, fmus):
    f = make(tmp_path / "a", fmus, connections=[("clock", "y", "g", "u", None), ("g", "y", "g", "u", None)])
    rejected(f, tmp_path / "a", "input g.u is connected twice (clock.y -> g.u and g.y -> g.u)")
    f = make(tmp_path / "b", fmus, connections=[])
    rejected(f, tmp_path / "b", "input g.u is unconnected (declared as a connector but not connected)")


def test_connector_unit_must_match(tmp_path, fmus):
    f = make(tmp_path / "s", fmus, gain="ranged")
    set_connector_type(f, "g", "u", "Real", unit="ft")
    rejected(f, tmp_path, "component 'g': connector 'u' has unit 'ft', the FMU variable is in 'm'")


# -- parameters -----------------------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "value, words",
    [
        (11.0, ["inline binding of 'g'", "parameter 'g.k' = 11.0: outside the declared range [0, 10] m"]),
        (-0.5, ["parameter 'g.k' = -0.5: outside the declared range [0, 10] m"]),
        (float("nan"), ["parameter 'g.k' = 'nan': not a valid Real value (not finite)"]),
    ],
)
def test_parameter_outside_its_range(tmp_path, fmus, value, words):
    rejected(make(tmp_path / "s", fmus, gain="ranged", params={"k": value}), tmp_path, *words)


def test_parameter_range_in_an_ssv_and_in_an_override(tmp_path, fmus):
    f = make(tmp_path / "s", fmus, gain="ranged", ssv={"g.ssv": {"k": 12.0}})
    rejected(f, tmp_path, "g.ssv: parameter 'g.k' = 12.0: outside the declared range")
    f = make(tmp_path / "t", fmus, gain="ranged", ssv={"g.ssv": {"k": 2.0}})
    Simulation(f).close()  # in range: fine
    with pytest.raises(SystemStructureError, match=r"override: parameter 'g\.k' = 20\.0: outside the declared range"):
        Simulation(f, parameters={"g.k": 20.0})


def test_parameter_with_a_wrong_unit(tmp_path, fmus):
    f = make(tmp_path / "s", fmus, gain="ranged", ssv={"g.ssv": {"k": 2.0}})
    edit(f / "g.ssv", 'value="2.0"', 'value="2.0" unit="ft"')
    rejected(
        f,
        tmp_path,
        str(f / "SystemStructure.ssd"),
        "g.ssv: parameter 'g.k' is given in 'ft', the FMU variable is in 'm'",
    )
    edit(f / "g.ssv", 'unit="ft"', 'unit="m"')
    Simulation(f).close()


def test_parameter_of_the_wrong_type_or_unparsable(tmp_path, fmus):
    f = make(tmp_path / "s", fmus, ssv={"g.ssv": {"k": 2.0}})
    edit(f / "g.ssv", '<ssv:Real value="2.0"/>', '<ssv:Boolean value="true"/>')
    rejected(f, tmp_path / "a", "g.ssv: parameter 'g.k': a Boolean value for the Real variable 'k'")
    f = make(tmp_path / "t", fmus, ssv={"g.ssv": {"k": 2.0}})
    edit(f / "g.ssv", '<ssv:Real value="2.0"/>', '<ssv:Integer value="2"/>')
    Simulation(f).close()  # an Integer value for a Real is fine
    with pytest.raises(SystemStructureError, match=r"override: parameter 'g\.k' = 'fast': not a valid Real value"):
        Simulation(f, parameters={"g.k": "fast"})


def test_case_study_hull_with_a_wrong_unit(tmp_path, built_fmus):
    """The real sine system: a hull mass given in grams is rejected, naming vessel.ssv, plant.m11 and kg."""
    from vesselpf.fmu.build import build_fmus  # noqa: F401  (built_fmus fixture builds them)

    root = Path(__file__).resolve().parents[1]
    f = tmp_path / "sine"
    shutil.copytree(root / "ssp" / "sine", f)
    text = (f / "SystemStructure.ssd").read_text()
    (f / "resources").mkdir()
    from vesselpf.ssp.systems import CASES as SYSTEMS

    for _, key in SYSTEMS["sine"].topology.components:  # the case's FMUs (not the adapter of swapped hulls)
        path = built_fmus[key]
        name = Path(path).name
        assert f"resources/{name}" in text, name
        shutil.copy(path, f / "resources" / name)
    Simulation(f).close()
    edit(f / "vessel.ssv", '<ssv:Real value="7220000.0"/>', '<ssv:Real value="7220000000.0" unit="g"/>')
    rejected(f, tmp_path, "vessel.ssv: parameter 'plant.m11' is given in 'g', the FMU variable is in 'kg'")
