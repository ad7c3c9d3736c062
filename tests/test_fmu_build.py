"""The built FMUs: valid modelDescription.xml, metadata, units, ModelStructure, bundled resources, build_all."""

import ast
import shutil
import xml.etree.ElementTree as ET
import zipfile

import pytest
from fmpy import read_model_description
from fmpy.validation import validate_fmu

import vesselpf
from vesselpf.fmu import build

MODEL_IDS = {
    "plant": "VesselPlant",
    "observer": "CurrentObserver",
    "controller": "GuidanceController",
    "current": "OceanCurrent",
    "actuators": "VesselActuators",
    "adapter": "HullAdapter",
}

#: output -> inputs it depends on (docs/fmu-interfaces.md: plant none, current on theta, ...)
EXPECTED_DEPENDENCIES = {
    "plant": {name: set() for name in ("x", "y", "psi", "u_r", "v_r", "r")},
    "observer": {
        "x_hat": set(),
        "y_hat": set(),
        "Vx_hat": set(),
        "Vy_hat": set(),
        "dx_hat": {"x", "psi", "u_r", "v_r"},
        "dy_hat": {"y", "psi", "u_r", "v_r"},
        "dVx_hat": {"x"},
        "dVy_hat": {"y"},
        "ddVx_known": {"x"},
        "ddVy_known": {"y"},
    },
    "current": {"V_x": {"theta"}, "V_y": {"theta"}, "switched": {"theta"}},
    # per channel: a static channel feeds its command through (the default), a dynamic one outputs its state
    "actuators": {
        **{n: {"T_u_cmd"} for n in ("T_u", "thrust_saturated", "thrust_deficit")},
        **{
            n: {"T_r_cmd"}
            for n in (
                "T_r",
                "T_r_rate",
                "T_r_ramp_time",
                "T_r_rate_2",
                "T_r_ramp_time_2",
                "rudder_saturated",
                "rudder_rate_limited",
                "rudder_deficit",
            )
        },
        # the sensitivities passed on: their own input and the channel's command (saturated or not)
        **{n: {f"{n}_cmd", "T_u_cmd"} for n in ("dT_u_du_r", "dT_u_dv_r", "dT_u_dr")},
        "dT_r_dr": {"dT_r_dr_cmd", "T_r_cmd"},
    },
    "adapter": {
        "x": {"x_hull", "psi_hull"},
        "y": {"y_hull", "psi_hull"},
        "psi": {"psi_hull"},
        "u_r": {"u_hull", "v_hull", "psi_hull", "V_x", "V_y"},
        "v_r": {"u_hull", "v_hull", "r_hull", "psi_hull", "V_x", "V_y"},
        "r": {"r_hull"},
        "current_speed": {"V_x", "V_y"},
        "current_direction": {"V_x", "V_y"},
        **{f"constant_{k}": set() for k in range(1, 9)},
    },
}


@pytest.mark.parametrize("key", MODEL_IDS)
def test_validate_and_metadata(built_fmus, key):
    path = built_fmus[key]
    assert path.name == MODEL_IDS[key] + ".fmu"
    assert validate_fmu(str(path)) == []
    md = read_model_description(str(path))
    assert md.coSimulation.modelIdentifier == MODEL_IDS[key]
    assert md.version == vesselpf.__version__ and md.license == "MIT"
    assert md.author and md.copyright and md.description
    cs = md.coSimulation
    assert cs.needsExecutionTool is False
    assert cs.canGetAndSetFMUstate is True and cs.canSerializeFMUstate is True
    assert float(md.defaultExperiment.stopTime) == 100.0 and float(md.defaultExperiment.stepSize) == 0.02
    units = {u.name for u in md.unitDefinitions}
    for v in md.modelVariables:
        assert v.description, v.name
        if v.type == "Real":
            assert v.unit in units, v.name
    # every output is an initial unknown (initial="calculated"), the standard's requirement
    outputs = [v for v in md.modelVariables if v.causality == "output"]
    assert {u.variable.name for u in md.initialUnknowns} == {v.name for v in outputs}


@pytest.mark.parametrize("key", ["plant", "observer", "current", "actuators", "adapter"])
def test_output_dependencies(built_fmus, key):
    md = read_model_description(str(built_fmus[key]))
    deps = {u.variable.name: {d.name for d in u.dependencies} for u in md.outputs}
    assert deps == EXPECTED_DEPENDENCIES[key]


def test_interface_names_match_the_spec(built_fmus):
    """Every variable name of docs/fmu-interfaces.md, with its causality."""
    spec = {
        "plant": {
            "input": "T_u T_r V_x V_y dT_u_du_r dT_u_dv_r dT_u_dr dT_r_dr T_r_rate T_r_ramp_time T_r_rate_2 "
            "T_r_ramp_time_2",
            "output": "x y psi u_r v_r r",
            "parameter": "m11 m22 m23 m32 m33 d11 d22 d23 d32 d33 b11 b22 b32 x0 y0 psi0 u0 v0 r0 max_substep",
        },
        "observer": {
            "input": "x y psi u_r v_r r",
            "parameter": "kx1 ky1 kx2 ky2 predict_pose transfer_delay",
            "output": "x_hat y_hat Vx_hat Vy_hat dx_hat dy_hat dVx_hat dVy_hat ddVx_known ddVy_known",
        },
        "controller": {
            "input": "x y psi u_r v_r r Vx_hat Vy_hat dVx_hat dVy_hat ddVx_known ddVy_known",
            "output": "T_u T_r X Y N theta x_bp y_bp psi_d psi_tilde r_d r_tilde C_r g Delta tau_u tau_r "
            "x_path y_path gamma_path kappa_path dT_u_du_r dT_u_dv_r dT_u_dr dT_r_dr",
            "parameter": "u_rd k_u k1 k2 k_delta mu k1_boost k2_boost r_layer psi_layer "
            "m11 m22 m23 m32 m33 d11 d22 d23 d32 d33 b11 b22 b32 "
            "path sine_amplitude sine_half_wavelength sine_x_end theta0 max_substep predict_pose transfer_delay",
        },
        "current": {"input": "theta", "output": "V_x V_y switched", "parameter": "Vx1 Vy1 Vx2 Vy2 switch_theta"},
        "actuators": {
            "input": "T_u_cmd T_r_cmd dT_u_du_r_cmd dT_u_dv_r_cmd dT_u_dr_cmd dT_r_dr_cmd",
            "output": "T_u T_r T_r_rate T_r_ramp_time T_r_rate_2 T_r_ramp_time_2 rudder_saturated "
            "rudder_rate_limited thrust_saturated "
            "rudder_deficit thrust_deficit dT_u_du_r dT_u_dv_r dT_u_dr dT_r_dr",
            "parameter": "rudder_max rudder_rate rudder_time_constant thrust_min thrust_max thrust_time_constant "
            "rudder0 thrust0 command_extrapolation",
        },
        "adapter": {
            "input": "x_hull y_hull psi_hull u_hull v_hull r_hull V_x V_y",
            "output": "x y psi u_r v_r r current_speed current_direction "
            + " ".join(f"constant_{k}" for k in range(1, 9)),
            "parameter": "unwrap_heading velocities ref_offset current_toward current_zero current_sense "
            "current_signed hold_steps x0 y0 psi0 u0 v0 r0 " + " ".join(f"value_{k}" for k in range(1, 9)),
        },
    }
    for key, kinds in spec.items():
        md = read_model_description(str(built_fmus[key]))
        got = {}
        for v in md.modelVariables:
            got.setdefault(v.causality, set()).add(v.name)
        assert got == {c: set(names.split()) for c, names in kinds.items()}, key
    md = read_model_description(str(built_fmus["controller"]))
    assert {v.name: v.type for v in md.modelVariables}["path"] == "Integer"


@pytest.mark.parametrize("key", MODEL_IDS)
def test_bundled_resources(built_fmus, key):
    """Only the hashed model package and shell (no analysis, derivation, cli, ...) and one hashed script."""
    with zipfile.ZipFile(built_fmus[key]) as z:
        names = z.namelist()
        module = z.read("resources/slavemodule.txt").decode().strip()
        md = ET.fromstring(z.read("modelDescription.xml"))
        script = z.read(f"resources/{module}_shell.py").decode()
        stub = z.read(f"resources/{module}.py").decode()
    resources = {n.split("/")[1] for n in names if n.startswith("resources/")} - {"pythonfmu", "slavemodule.txt"}
    packages = {r for r in resources if r.startswith("vesselpf_core_")}
    assert len(packages) == 1 and resources == packages | {module + ".py", module + "_shell.py"}
    package = packages.pop()
    bundled = {n[len(f"resources/{package}/") :] for n in names if n.startswith(f"resources/{package}/")}
    model = {f"model/{p.name}" for p in (build.package_dir() / "model").glob("*.py")}
    assert bundled == model | {"__init__.py", "fmu/__init__.py", "fmu/shell.py", "fmu/pythonfmu_quirks.py"}
    assert not any(w in n for n in names for w in ("derivation", "analysis", "cli.py", "cases.py", "__pycache__"))
    assert "from vesselpf." not in script and f"from {package}." in script
    # the slave script only imports the class (pythonfmu re-executes it at every instantiation)
    assert not [n for n in ast.parse(stub).body if isinstance(n, ast.ClassDef)]
    assert f"from {module}_shell import " in stub
    assert md.find("UnitDefinitions") is not None


def test_same_core_hash_in_all_fmus_and_names_depend_on_sources(built_fmus):
    hashes = set()
    for path in built_fmus.values():
        with zipfile.ZipFile(path) as z:
            hashes |= {n.split("/")[1] for n in z.namelist() if n.startswith("resources/vesselpf_core_")}
    assert len(hashes) == 1
    core = build.core_bundle(build.package_dir())
    changed = dict(core, **{"model/hull.py": core["model/hull.py"] + "\n# changed\n"})
    a = build.digest(*(f"{n}\n{s}" for n, s in sorted(core.items())))
    b = build.digest(*(f"{n}\n{s}" for n, s in sorted(changed.items())))
    assert a != b and hashes == {f"vesselpf_core_{a}"}


def test_builds_are_reproducible(built_fmus, tmp_path):
    """The same sources give byte-identical FMUs (and GUIDs); a changed source changes the GUID."""
    again = build.build_fmus(tmp_path / "again")
    for key, path in built_fmus.items():
        assert again[key].read_bytes() == path.read_bytes(), key
    guids = {read_model_description(str(p)).guid for p in again.values()}
    assert len(guids) == len(again)


def test_bundle_rejects_unbundled_imports(tmp_path):
    src = build.package_dir()
    pkg = tmp_path / "vesselpf"
    shutil.copytree(src / "model", pkg / "model", ignore=shutil.ignore_patterns("__pycache__"))
    (pkg / "fmu").mkdir()
    for rel in build.BUNDLED_MODULES:
        shutil.copyfile(src / rel, pkg / rel)
    (pkg / "__init__.py").write_text('__version__ = "9.9"\n')
    assert "__version__ = '9.9'\n" in build.core_bundle(pkg)["__init__.py"]
    paths = (src / "model" / "paths.py").read_text()
    (pkg / "model" / "paths.py").write_text(paths + "\nfrom ..runner import x\n")
    with pytest.raises(build.BuildError, match=r"paths\.py: line \d+ imports \.\.runner"):
        build.core_bundle(pkg)
    (pkg / "model" / "paths.py").write_text(paths + "\nimport numpy\n")
    with pytest.raises(build.BuildError, match="imports numpy"):
        build.core_bundle(pkg)


def test_build_all_writes_the_fmus_and_the_case_archives(tmp_path):
    from vesselpf.ssp.systems import CASES, build_all

    paths = build_all(tmp_path / "dist", ssp=True)
    assert sorted(p.name for p in paths) == sorted(
        [m + ".fmu" for m in MODEL_IDS.values()] + [f"{c}.ssp" for c in CASES]
    )
    assert all(p.is_file() for p in paths)


def test_the_interface_document_is_generated_from_the_fmus(built_fmus):
    """docs/fmu-interfaces.md is the model descriptions, rendered (python -m vesselpf.fmu.interfaces)."""
    from vesselpf.fmu.interfaces import interfaces_markdown, target

    assert target().read_text() == interfaces_markdown(built_fmus), "stale: python -m vesselpf.fmu.interfaces"


@pytest.mark.parametrize("key", MODEL_IDS)
def test_each_fmu_folder_has_a_readme_with_its_equations(key):
    from vesselpf.resources import data_dir

    text = (data_dir("fmus") / key / "README.md").read_text()
    assert MODEL_IDS[key] in text and "COG" in text
