"""The case-study system structures: generated from the FMUs and the .ssv files, schema-valid, wired as documented."""

from __future__ import annotations

import shutil
import zipfile

import pytest
from lxml import etree

from vesselpf.cases import CASES, load_case
from vesselpf.master.ssd import read_system
from vesselpf.model.plant import RUDDER_RAMP, SENSITIVITIES
from vesselpf.ssp import systems, write
from vesselpf.ssp.standard import SSD_NAME


@pytest.fixture(scope="module")
def mds(built_fmus):
    return systems.model_descriptions(built_fmus)


@pytest.mark.parametrize("case", sorted(systems.CASES))
def test_checked_in_ssd_equals_a_fresh_generation(case, mds):
    folder = systems.case_folder(case)
    fresh = systems.case_ssd(systems.CASES[case], mds, folder)
    write.validate(fresh, "ssd", case)
    assert (folder / SSD_NAME).read_bytes() == fresh, f"ssp/{case}/{SSD_NAME} is stale: python -m vesselpf.ssp.systems"
    for ssv in folder.glob("*.ssv"):
        write.validate(ssv.read_bytes(), "ssv", str(ssv))


def test_validation_rejects_a_broken_file():
    data = (systems.case_folder("sine") / SSD_NAME).read_bytes().replace(b'version="1.0"', b'version="9"', 1)
    with pytest.raises(ValueError, match="SSP 1.0 schema"):
        write.validate(data, "ssd")


@pytest.mark.parametrize("case", sorted(systems.CASES))
def test_connectors_are_the_fmu_interfaces(case, mds):
    """Every output and every connected input of each FMU is a connector, with the unit its model description
    declares; only the plant's RUDDER_RAMP of the cases without actuators is left out (it keeps its start value)."""
    spec = read_system(systems.case_folder(case))
    actuated = systems.CASES[case].topology is systems.ACTUATED_LOOP
    for cname, key in systems.CASES[case].topology.components:
        md = mds[key]
        left_out = set(RUDDER_RAMP) if cname == "plant" and not actuated else set()
        declared = {
            v.name: (v.causality, write.variable_unit(v))
            for v in md.modelVariables
            if v.causality in ("input", "output") and v.name not in left_out
        }
        got = {c.name: (c.kind, c.unit or "") for c in spec.components[cname].connectors}
        assert got == declared, cname
        assert spec.components[cname].source == f"resources/{md.coSimulation.modelIdentifier}.fmu"
    units = {c.unit for comp in spec.components.values() for c in comp.connectors}
    assert {"m", "m/s2", "rad/s2", "1"} <= units  # g, Delta, tau_u, tau_r, C_r keep their units


@pytest.mark.parametrize("case", sorted(systems.CASES))
def test_structure_is_in_the_interoperable_subset_and_wired(case):
    folder = systems.case_folder(case)
    spec = read_system(folder)
    root = etree.parse(str(folder / SSD_NAME)).getroot()
    assert root.get("version") == "1.0"
    assert len(root.findall(".//{*}System")) == 1
    assert not root.findall(".//{*}LinearTransformation")
    actuated = systems.CASES[case].topology is systems.ACTUATED_LOOP
    extra = {"actuators"} if actuated else set()
    assert set(spec.components) == {"plant", "observer", "controller", "current"} | extra
    ends = [(c.end_element, c.end_connector) for c in spec.connections]
    inputs = [(n, c.name) for n, comp in spec.components.items() for c in comp.connectors if c.kind == "input"]
    if not actuated:  # the controller's commands do not ramp: the plant holds its rudder angle (their default 0)
        inputs = [i for i in inputs if i not in {("plant", n) for n in RUDDER_RAMP}]
    assert sorted(ends) == sorted(inputs)  # every declared input connected exactly once
    wiring = {(c.start_element, c.start_connector, c.end_element, c.end_connector) for c in spec.connections}
    assert ("controller", "theta", "current", "theta") in wiring
    assert ("current", "V_x", "plant", "V_x") in wiring
    if actuated:  # the commands go through the actuators; the hull gets their actual values and the rudder's ramp
        assert {("controller", "T_r", "actuators", "T_r_cmd"), ("controller", "T_u", "actuators", "T_u_cmd")} < wiring
        assert {("actuators", "T_r", "plant", "T_r"), ("actuators", "T_u", "plant", "T_u")} < wiring
        assert {("actuators", n, "plant", n) for n in RUDDER_RAMP} < wiring
    else:
        assert ("controller", "T_r", "plant", "T_r") in wiring
    assert {v for s, v, e, _ in wiring if s == "observer" and e == "controller"} == {
        "Vx_hat",
        "Vy_hat",
        "dVx_hat",
        "dVy_hat",
        "ddVx_known",
        "ddVy_known",
    }
    assert {v for s, v, e, _ in wiring if s == "plant" and e == "observer"} == {"x", "y", "psi", "u_r", "v_r", "r"}
    to_plant = {v for s, v, e, _ in wiring if s == ("actuators" if actuated else "controller") and e == "plant"}
    assert to_plant == {"T_u", "T_r", *SENSITIVITIES} | (set(RUDDER_RAMP) if actuated else set())
    for comp in root.iter("{*}Component"):  # ParameterBindings after the Connectors
        tags = [etree.QName(ch).localname for ch in comp]
        assert tags.index("ParameterBindings") > tags.index("Connectors")


@pytest.mark.parametrize("case", sorted(systems.CASES))
def test_each_parameter_file_binds_to_the_components_that_have_its_parameters(case, mds):
    spec = read_system(systems.case_folder(case))
    bound = {c: {o.split("/")[-1] for o, _ in comp.bindings} for c, comp in spec.components.items()}
    assert bound["plant"] == {"vessel.ssv", "initial.ssv"}
    assert bound["controller"] == {"vessel.ssv", "gains.ssv", "path.ssv", "initial.ssv"}
    assert bound["observer"] == {"gains.ssv"} and bound["current"] == {"current.ssv"}
    assert bound.get("actuators", {"actuators.ssv"}) == {"actuators.ssv"}


def test_an_edited_ssv_file_is_the_case_for_every_reader(tmp_path):
    """The issue's reproduction: edit gains.ssv; the case read by check/verify/sweep follows the file."""
    folder = tmp_path / "sine"
    shutil.copytree(systems.case_folder("sine"), folder)
    gains = folder / "gains.ssv"
    shipped = CASES["sine"].gains.mu  # whatever ssp/sine/gains.ssv holds now (a user may have edited it)
    old = f'name="mu">\n      <ssv:Real value="{shipped!r}"/>'
    assert old in gains.read_text()
    gains.write_text(gains.read_text().replace(old, f'name="mu">\n      <ssv:Real value="{2.5 * shipped!r}"/>'))
    case = load_case(folder, "sine")
    assert case.gains.mu == 2.5 * shipped and CASES["sine"].gains.mu == shipped
    assert case.origins["controller.mu"].endswith("gains.ssv")
    from vesselpf.analysis.conditions import evaluate_conditions

    assert evaluate_conditions(case).mu == 2.5 * shipped


def test_pack_case_archives(built_fmus, tmp_path):
    """The archives carry the FMUs and one schema-valid parameter set per component, merged from ssp/<case>/."""
    out = systems.pack_case_archives(tmp_path / "dist", built_fmus)
    assert [p.name for p in out] == [f"{c}.ssp" for c in systems.CASES]
    for p in out:
        spec = read_system(p)
        with zipfile.ZipFile(p) as zf:
            names = set(zf.namelist())
            assert {comp.source for comp in spec.components.values()} <= names
            write.validate(zf.read(SSD_NAME), "ssd", p.name)
            for c in spec.components:
                write.validate(zf.read(f"{c}.ssv"), "ssv", f"{p.name}/{c}.ssv")
        for comp in spec.components.values():
            assert len(comp.bindings) == 1
        packed, case = load_case(p), CASES[p.stem]
        for comp, values in packed.values.items():
            assert values == {n: case.values[comp][n] for n in values}, comp
