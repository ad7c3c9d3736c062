"""The parameter files are the source of truth (docs/master.md): an edited ``ssp/<case>/*.ssv`` is what ``run``,
``check``, ``verify``, ``sweep`` and ``runner.simulate`` use; a case is changed one way (``CaseStudy.with_parameters``);
the manifest names, per parameter, the file a user edits and the unit."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

import vesselpf
from vesselpf.cases import CASES

#: the checkout of the vesselpf under test (copied with its data folders)
ROOT = Path(vesselpf.__file__).resolve().parents[2]
EDITED_MU = 2500.0


@pytest.fixture(scope="module")
def edited_tree(tmp_path_factory):
    """A copy of the project with ``ssp/sine/gains.ssv`` edited as the README says (mu = 2500)."""
    tree = tmp_path_factory.mktemp("tree")
    for name in ("src", "fmus", "ssp", "studies"):
        shutil.copytree(ROOT / name, tree / name, ignore=shutil.ignore_patterns("__pycache__", "*.egg-info"))
    gains = tree / "ssp" / "sine" / "gains.ssv"
    text = gains.read_text()
    old = 'name="mu">\n      <ssv:Real value="1000.0"/>'
    assert old in text
    gains.write_text(text.replace(old, f'name="mu">\n      <ssv:Real value="{EDITED_MU}"/>'))
    return tree


def vesselpf(tree: Path, *argv: str, cwd: Path) -> subprocess.CompletedProcess:
    env = dict(os.environ, PYTHONPATH=str(tree / "src"), VESSELPF_CACHE=str(tree / "cache"))
    return subprocess.run(
        [sys.executable, "-m", "vesselpf.cli", *argv], env=env, cwd=cwd, capture_output=True, text=True, timeout=600
    )


def test_every_command_uses_the_edited_file(edited_tree, tmp_path):
    run = vesselpf(edited_tree, "run", "sine", "--stop", "1", "--no-plots", "--quiet", cwd=tmp_path)
    assert run.returncode == 0, run.stderr
    assert f"mu = {EDITED_MU:g} m^2 is not above" in run.stderr  # the pre-run warning
    m = json.loads((tmp_path / "results" / "sine" / "manifest.json").read_text())
    assert f"mu = {EDITED_MU:g}" in m["warnings"]["Lemma 3"]
    gains = edited_tree / "ssp" / "sine" / "gains.ssv"
    assert m["parameters"]["controller.mu"] == {
        "value": repr(EDITED_MU),
        "unit": "m2",
        "origin": "gains.ssv",
        "file": str(gains),
    }
    assert m["parameters"]["plant.m11"]["file"] == str(edited_tree / "ssp" / "sine" / "vessel.ssv")
    assert m["parameters"]["plant.m11"]["unit"] == "kg"

    check = vesselpf(edited_tree, "check", "sine", cwd=tmp_path)
    assert f"(case mu = {EDITED_MU:g})" in check.stdout, check.stdout

    script = (
        "from vesselpf.runner import simulate; from vesselpf.cases import CASES\n"
        "from vesselpf.analysis.verify import cosimulate\n"
        "from vesselpf.sweep import parse_config\n"
        "r = simulate('sine', stop=1.0)\n"
        "print(r.parameters['controller.mu']['value'], CASES['sine'].gains.mu)\n"
        "print(cosimulate(CASES['sine'], 0.02, 1.0).parameters['controller.mu']['value'])\n"
        "cfg = parse_config({'study': {'name': 's', 'system': 'sine', 'stop': 1.0}, 'grid': {'k1': [40.0]}})\n"
        "print(cfg.case.gains.mu)\n"
    )
    env = dict(os.environ, PYTHONPATH=str(edited_tree / "src"), VESSELPF_CACHE=str(edited_tree / "cache"))
    py = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True, text=True, timeout=600)
    assert py.returncode == 0, py.stderr
    assert py.stdout.split() == [repr(EDITED_MU), repr(EDITED_MU), repr(EDITED_MU), repr(EDITED_MU)]


def test_a_case_is_changed_one_way(tmp_path):
    """simulate(case.with_parameters(...)), simulate(name, parameters=...) and verify.cosimulate agree; an override
    of an unknown component is rejected by CaseStudy.with_parameters, before anything is built."""
    from vesselpf.analysis.verify import cosimulate
    from vesselpf.runner import simulate

    changed = CASES["sine"].with_parameters({"controller.mu": EDITED_MU})
    a = simulate(changed, stop=0.5)
    b = simulate("sine", stop=0.5, parameters={"controller.mu": EDITED_MU})
    c = cosimulate(changed, 0.02, 0.5)
    for r in (a, b, c):
        assert r.parameters["controller.mu"] == {"value": repr(EDITED_MU), "unit": "m2", "origin": "override"}
    assert (a.columns["controller.T_r"] == b.columns["controller.T_r"]).all()
    with pytest.raises(ValueError, match="parameter override 'ctrl.mu': expected '<component>.<variable>'"):
        simulate("sine", stop=0.5, parameters={"ctrl.mu": 1.0})
