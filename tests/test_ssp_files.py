"""The case-study system structures: schema-valid, equal to a fresh generation, wired as documented."""
from __future__ import annotations

import zipfile
from pathlib import Path

import pytest
from lxml import etree

from vesselpf import sspfiles
from vesselpf.cases import CASES
from vesselpf.master.ssd import read_system

REPO_SSP = sspfiles.repository_ssp_dir()


@pytest.mark.parametrize("case", sorted(CASES))
def test_generated_files_validate_against_the_ssp_schemas(case):
    for name, data in sspfiles.case_files(CASES[case]).items():
        sspfiles.validate(data, "ssd" if name.endswith(".ssd") else "ssv", f"{case}/{name}")


@pytest.mark.parametrize("case", sorted(CASES))
def test_checked_in_files_equal_a_fresh_generation(case):
    fresh = sspfiles.case_files(CASES[case])
    folder = REPO_SSP / case
    on_disk = {p.name for p in folder.iterdir() if p.suffix in (".ssd", ".ssv")}
    assert on_disk == set(fresh), "regenerate with: python -m vesselpf.sspfiles"
    for name, data in fresh.items():
        assert (folder / name).read_bytes() == data, f"ssp/{case}/{name} differs: python -m vesselpf.sspfiles"


def test_validation_rejects_a_broken_file():
    data = sspfiles.case_files(CASES["sine"])["SystemStructure.ssd"].replace(b'version="1.0"', b'version="9"', 1)
    with pytest.raises(ValueError, match="SSP 1.0 schema"):
        sspfiles.validate(data, "ssd")


@pytest.mark.parametrize("case", sorted(CASES))
def test_structure_is_in_the_interoperable_subset_and_wired(case):
    spec = read_system(REPO_SSP / case)
    root = etree.parse(str(REPO_SSP / case / "SystemStructure.ssd")).getroot()
    assert root.get("version") == "1.0"
    assert len(root.findall(".//{*}System")) == 1
    assert not root.findall(".//{*}LinearTransformation")
    assert set(spec.components) == {"plant", "observer", "controller", "current"}
    for name, comp in spec.components.items():
        assert comp.source == f"resources/{sspfiles.COMPONENTS[name][0]}.fmu"
        assert all(c.type == "Real" for c in comp.connectors)
    # every declared input connected exactly once, every connection component-to-component
    ends = [(c.end_element, c.end_connector) for c in spec.connections]
    inputs = [(n, c.name) for n, comp in spec.components.items() for c in comp.connectors if c.kind == "input"]
    assert sorted(ends) == sorted(inputs)
    wiring = {(c.start_element, c.start_connector, c.end_element, c.end_connector) for c in spec.connections}
    assert ("controller", "theta", "current", "theta") in wiring
    assert ("current", "V_x", "plant", "V_x") in wiring and ("controller", "T_r", "plant", "T_r") in wiring
    assert {v for s, v, e, _ in wiring if s == "observer" and e == "controller"} == {
        "Vx_hat", "Vy_hat", "dVx_hat", "dVy_hat", "ddVx_known", "ddVy_known"}
    assert {v for s, v, e, _ in wiring if s == "plant" and e == "observer"} == {"x", "y", "psi", "u_r", "v_r"}
    # ParameterBindings come after the Connectors in every component
    for comp in root.iter("{*}Component"):
        tags = [etree.QName(ch).localname for ch in comp]
        assert tags.index("ParameterBindings") > tags.index("Connectors")


@pytest.mark.parametrize("case", sorted(CASES))
def test_parameter_values_come_from_cases(case):
    c = CASES[case]
    spec = read_system(REPO_SSP / case)
    values = {(comp, p.name): p.value for comp, cs in spec.components.items() for _, ps in cs.bindings for p in ps}
    for i, name in enumerate(("x0", "y0", "psi0", "u0", "v0", "r0")):
        assert float(values[("plant", name)]) == c.initial_cg()[i]
    assert float(values[("controller", "theta0")]) == c.theta0
    assert float(values[("controller", "mu")]) == c.gains.mu
    assert float(values[("observer", "kx2")]) == c.observer.kx2
    assert float(values[("plant", "m23")]) == c.hull.m23 == float(values[("controller", "m23")])
    assert float(values[("current", "switch_theta")]) == c.switch_theta
    assert (float(values[("current", "Vx2")]), float(values[("current", "Vy2")])) == c.current2
    assert int(values[("controller", "path")]) == c.path
    assert spec.stop_time == c.stop_time and spec.step == c.step and spec.output_interval == c.output_interval


def test_pack_case_archives(built_fmus, tmp_path):
    """The archives carry the FMUs and one schema-valid parameter set per component, merged from ssp/<case>/."""
    from vesselpf.master.ssd import read_system

    out = sspfiles.pack_case_archives(tmp_path / "dist", built_fmus)
    assert [p.name for p in out] == [f"{c}.ssp" for c in CASES]
    for p in out:
        with zipfile.ZipFile(p) as zf:
            names = set(zf.namelist())
            assert {f"resources/{m}.fmu" for m, _ in sspfiles.COMPONENTS.values()} <= names
            assert {f"{c}.ssv" for c in sspfiles.COMPONENTS} <= names
            sspfiles.validate(zf.read("SystemStructure.ssd"), "ssd", p.name)
            for c in sspfiles.COMPONENTS:
                sspfiles.validate(zf.read(f"{c}.ssv"), "ssv", f"{p.name}/{c}.ssv")
        spec = read_system(p)
        for comp in spec.components.values():
            assert len(comp.bindings) == 1
