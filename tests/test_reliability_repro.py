"""Reproducibility (docs/reliability.md): two runs of one system write byte-identical results.csv, and the manifest
alone (system file and its hash, FMU hashes, parameters, step, stop, output interval, versions) reruns it exactly."""

from __future__ import annotations

import argparse
import hashlib
import json
import shutil
from pathlib import Path

import pytest
from helpers.master_fmus import build_fmu, write_ssd, write_ssv

from vesselpf.master import Simulation
from vesselpf.runner import file_sha256, run_command, simulate

OUT, IN = "output", "input"


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    """x' = k (x + clock): an integrator fed through a gain from a clock, parameters inline and from an .ssv."""
    d = tmp_path_factory.mktemp("sys")
    f = d / "system"
    (f / "resources").mkdir(parents=True)
    comps = {}
    for name, kind, connectors in (
        ("clock", "clock", [("y", OUT)]),
        ("g", "gain", [("u", IN), ("y", OUT)]),
        ("int", "integrator", [("u", IN), ("x", OUT)]),
    ):
        path, model = build_fmu(kind, d / "fmus")
        shutil.copy(path, f / "resources" / f"{model}.fmu")
        comps[name] = (model, connectors)
    write_ssv(f / "init.ssv", {"x0": 0.3})
    write_ssd(
        f,
        comps,
        [("clock", "y", "g", "u", None), ("g", "y", "int", "u", (1.0, 0.1))],
        inline_params={"g": {"k": 0.7}, "clock": {"offset": 0.05}},
        ssv_bindings={"int": ["init.ssv"]},
        stop=3.0,
    )
    return f


def cli(system, out: Path, **kw) -> dict:
    args = argparse.Namespace(
        system=str(system),
        step=kw.get("step", 0.01),
        stop=kw.get("stop"),
        output_interval=kw.get("output_interval", 0.1),
        out=str(out),
        no_plots=True,
        quiet=True,
        timeout=None,
    )
    assert run_command(args) == 0
    return json.loads((out / "manifest.json").read_text())


def test_two_runs_are_byte_identical_and_the_manifest_reruns_them(folder, tmp_path):
    m1 = cli(folder, tmp_path / "a")
    m2 = cli(folder, tmp_path / "b")
    a, b = (tmp_path / "a" / "results.csv").read_bytes(), (tmp_path / "b" / "results.csv").read_bytes()
    assert a == b and len(a.splitlines()) == 2 + 31
    for m in (m1, m2):
        m.pop("wall_time_s")
        assert set(m.pop("run")) == {"pid", "started", "finished"}
    assert m1 == m2 and m1["complete"] is True

    # everything needed to rerun is in the manifest
    ssd = folder / "SystemStructure.ssd"
    assert m1["system_sha256"] == file_sha256(folder) and len(m1["system_sha256"]) == 64
    assert set(m1["versions"]) >= {"vesselpf", "fmpy", "pythonfmu", "numpy", "python"}
    assert (m1["step"], m1["stop"], m1["output_interval"]) == (0.01, 3.0, 0.1)
    assert m1["parameters"] == {
        "clock.offset": {"value": "0.05", "unit": "", "origin": "inline binding of 'clock'", "file": str(ssd)},
        "g.k": {"value": "0.7", "unit": "", "origin": "inline binding of 'g'", "file": str(ssd)},
        "int.x0": {"value": "0.3", "unit": "", "origin": "init.ssv", "file": str(folder / "init.ssv")},
    }
    for comp, ident in m1["fmus"].items():
        fmu = folder / "resources" / ident["file"]
        assert hashlib.sha256(fmu.read_bytes()).hexdigest() == ident["sha256"], comp

    # a rerun from the manifest's values alone (parameters as overrides) gives the same bytes
    params = {k: v["value"] for k, v in m1["parameters"].items()}
    sim = Simulation(m1["system_file"], parameters=params)
    sim.run(m1["step"], m1["stop"], m1["output_interval"], tmp_path / "c.csv")
    assert (tmp_path / "c.csv").read_bytes() == a

    # the comparison can fail: another x0 gives other bytes (and the manifest records the override)
    res = simulate(folder, step=0.01, output_interval=0.1, out_dir=tmp_path / "d", parameters={"int.x0": 0.31})
    assert res.parameters["int.x0"] == {"value": "0.31", "unit": "", "origin": "override"}
    assert (tmp_path / "d" / "results.csv").read_bytes() != a
