"""Isolation: an FMU runs the code it was built from, whatever the host process or another FMU has imported.

An FMU is built from a temporary copy of the sources in which the plant's physics is deliberately altered
(the thrust acts twice as strongly); it and the FMU of the current sources run side by side in this process (which
has imported the current ``vesselpf``) and in a subprocess that has imported the altered copy as ``vesselpf``.
"""

import json
import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from vesselpf.fmu import build
from vesselpf.model.hull import SUPPLY_VESSEL
from vesselpf.model.integrate import integrate
from vesselpf.model.plant import generalized_force, plant_rhs
from vesselpf.resources import data_dir

HERE = Path(__file__).resolve().parent
#: the held commands' force in ``plant.held_rhs``, which the plant FMU steps
ORIGINAL = "        X, Y, N = b11 * thrust, b22 * rudder, b32 * rudder\n"
ALTERED = "        X, Y, N = 2.0 * b11 * thrust, b22 * rudder, b32 * rudder\n"


@pytest.fixture(scope="module")
def altered(tmp_path_factory):
    """(root of the altered source copy, its VesselPlant.fmu)."""
    root = tmp_path_factory.mktemp("altered")
    shutil.copytree(build.package_dir(), root / "src" / "vesselpf", ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copytree(data_dir("fmus"), root / "fmus", ignore=shutil.ignore_patterns("__pycache__"))
    vessel = root / "src" / "vesselpf" / "model" / "plant.py"
    text = vessel.read_text()
    assert text.count(ORIGINAL) == 1
    vessel.write_text(text.replace(ORIGINAL, ALTERED))
    fmus = build.build_fmus(root / "dist", root=root)
    return root, fmus["plant"]


def expected_u(gain: float) -> float:
    f = generalized_force(SUPPLY_VESSEL, 3e5, 0.0)
    force = (gain * f[0], f[1], f[2])
    return integrate(lambda s: plant_rhs(SUPPLY_VESSEL, s, force, (0.0, 0.0)), (0.0,) * 6, 2.0, 0.1)[
        3
    ]  # max_substep 0.1 s


def test_module_names_differ(built_fmus, altered):
    names = [zipfile.ZipFile(p).read("resources/slavemodule.txt").decode() for p in (built_fmus["plant"], altered[1])]
    assert names[0] != names[1] and all(n.startswith("vessel_plant_") for n in names)


def test_two_versions_in_a_process_that_imported_vesselpf(built_fmus, altered, open_fmu):
    assert "vesselpf.model.plant" in sys.modules  # the host's own core, imported by this test module
    new, old = open_fmu(built_fmus["plant"], "new"), open_fmu(altered[1], "old")
    for fmu in (new, old):
        fmu.initialize(T_u=3e5, T_r=0.0)
    for fmu in (old, new, old, new):  # interleaved, each instance runs its own code
        assert fmu.step(1.0) == 0
    assert new.get("u_r") == [expected_u(1.0)]
    assert old.get("u_r") == [expected_u(2.0)]
    assert expected_u(2.0) != expected_u(1.0)


def test_host_with_the_altered_package_runs_both_correctly(built_fmus, altered):
    """Vice versa: a host process whose ``vesselpf`` is the altered copy."""
    script = f"""
import json, sys
sys.path.insert(0, {str(altered[0] / "src")!r})
sys.path.insert(0, {str(HERE)!r})
import vesselpf.model.plant as v
from vesselpf.model.hull import SUPPLY_VESSEL
assert v.__file__.startswith({str(altered[0])!r}), v.__file__
assert abs(v.held_rhs(SUPPLY_VESSEL, 1.0, 0.0, (0.0, 0.0))((0.0,) * 6)[3] * SUPPLY_VESSEL.m11 - 2.0) < 1e-12
from conftest import FmuHarness
out = {{}}
for name, path in (("new", {str(built_fmus["plant"])!r}), ("old", {str(altered[1])!r})):
    fmu = FmuHarness(path, name)
    fmu.initialize(T_u=3e5, T_r=0.0)
    fmu.step(1.0); fmu.step(1.0)
    out[name] = fmu.get("u_r")[0]
    fmu.close()
print(json.dumps(out))
"""
    env = dict(os.environ, PYTHONDONTWRITEBYTECODE="1")
    run = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, env=env, timeout=120)
    assert run.returncode == 0, run.stderr
    got = json.loads(run.stdout.strip().splitlines()[-1])
    assert got == {"new": expected_u(1.0), "old": expected_u(2.0)}


def test_shared_core_survives_the_first_fmu_folder_being_deleted(built_fmus, open_fmu):
    """The four FMUs share the hashed core package; the first one to import it is closed and its extracted
    folder deleted (as fmpy.simulate_fmu does) before the others are instantiated."""
    first = open_fmu(built_fmus["plant"], "first")
    first.initialize()
    first.close()
    assert not Path(first.unzipdir).exists()
    for key in ("current", "observer", "controller", "plant"):
        fmu = open_fmu(built_fmus[key], key)
        fmu.initialize()
        assert fmu.step(0.1) == 0, key
