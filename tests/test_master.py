"""The fmpy master on small pythonfmu FMUs: propagation order, no one-step delay, transformations, errors."""

from __future__ import annotations

import csv
import shutil
import zipfile
from pathlib import Path

import numpy as np
import pytest
from helpers.master_fmus import BODIES, build_fmu, write_ssd, write_ssv

from vesselpf.master import Simulation, SimulationError, SystemStructureError, run

# x' = u, and the input it integrates as a second output: x has no feedthrough, u_seen depends on u
BODIES["probe"] = (
    """
        self.u = 0.0
        self.x = 1.0
        self.register_variable(Real("u", causality=Fmi2Causality.input))
        self.register_variable(Real("x", causality=Fmi2Causality.output, getter=lambda: self.x))
        self.register_variable(Real("u_seen", causality=Fmi2Causality.output, getter=lambda: self.u))

    def do_step(self, t, dt):
        self.x += dt * self.u
        return True
""",
    {"x": "", "u_seen": "u"},
)


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    d = tmp_path_factory.mktemp("fmus")
    out = {}
    for kind in ("clock", "gain", "integrator", "failing", "probe"):
        out[kind] = build_fmu(kind, d)
    out["integrator_nodeps"] = build_fmu("integrator", d, deps={"x": None})
    return out


def make_system(folder: Path, fmus, components, connections, **kw) -> Path:
    """components: name -> (fmu kind, [(connector, kind)])."""
    res = folder / "resources"
    res.mkdir(parents=True, exist_ok=True)
    comps = {}
    for name, (kind, connectors) in components.items():
        path, model = fmus[kind]
        shutil.copy(path, res / f"{model}.fmu")
        comps[name] = (model, connectors)
    write_ssd(folder, comps, connections, **kw)
    return folder


OUT, IN = "output", "input"


def chain(tmp_path, fmus, reverse=False, lt=None):
    comps = {
        "clock": ("clock", [("y", OUT)]),
        "g1": ("gain", [("u", IN), ("y", OUT)]),
        "g2": ("gain", [("u", IN), ("y", OUT)]),
    }
    if reverse:
        comps = dict(reversed(list(comps.items())))
    return make_system(
        tmp_path / "chain",
        fmus,
        comps,
        [("clock", "y", "g1", "u", lt), ("g1", "y", "g2", "u", None)],
        inline_params={"g2": {"k": 3.0}},
    )


@pytest.mark.parametrize("reverse", [False, True])
def test_gain_chain_passes_value_in_the_same_step(tmp_path, fmus, reverse):
    """clock -> g1 (k=2) -> g2 (k=3): g2.y = 6 t at every recorded t, whatever the SSD's component order."""
    system = chain(tmp_path, fmus, reverse=reverse)
    sim = Simulation(system)
    assert [b.component for b in sim.batches] == ["clock", "g1"] and sim.order == ["clock", "g1", "g2"]
    res = sim.run(step=0.1, stop=1.0, output_interval=0.1)
    assert res.complete
    np.testing.assert_allclose(res.time, np.linspace(0, 1, 11), atol=1e-12)
    np.testing.assert_allclose(res.columns["clock.y"], res.time, atol=1e-12)
    np.testing.assert_allclose(res.columns["g1.y"], 2 * res.time, atol=1e-12)
    np.testing.assert_allclose(res.columns["g2.y"], 6 * res.time, atol=1e-12)


def test_linear_transformation_applied(tmp_path, fmus):
    system = chain(tmp_path, fmus, lt=(0.5, 1.0))
    res = run(system, step=0.25, stop=1.0, output_interval=0.25)
    np.testing.assert_allclose(res.columns["g1.y"], 2 * (0.5 * res.time + 1.0), atol=1e-12)
    np.testing.assert_allclose(res.columns["g2.y"], 3 * 2 * (0.5 * res.time + 1.0), atol=1e-12)


def feedback(tmp_path, fmus, integrator="integrator", archive=False, name="fb"):
    """x' = -x through a gain: the integrator has no feedthrough, so no algebraic loop."""
    folder = tmp_path / name
    folder.mkdir()
    write_ssv(folder / "init.ssv", {"x0": 1.0})
    make_system(
        folder,
        fmus,
        {"int": (integrator, [("u", IN), ("x", OUT)]), "k": ("gain", [("u", IN), ("y", OUT)])},
        [("int", "x", "k", "u", None), ("k", "y", "int", "u", None)],
        inline_params={"k": {"k": -1.0}},
        ssv_bindings={"int": ["init.ssv"]},
        stop=1.0,
    )
    if not archive:
        return folder
    ssp = tmp_path / f"{name}.ssp"
    with zipfile.ZipFile(ssp, "w") as zf:
        for p in folder.rglob("*"):
            if p.is_file():
                zf.write(p, p.relative_to(folder).as_posix())
    return ssp


@pytest.mark.parametrize("archive", [False, True])
def test_feedback_loop_with_ssv_and_inline_parameters(tmp_path, fmus, archive):
    res = run(feedback(tmp_path, fmus, archive=archive), step=0.1, output_interval=0.5)  # stop from the SSD
    np.testing.assert_allclose(res.time, [0.0, 0.5, 1.0])
    np.testing.assert_allclose(res.columns["int.x"], 0.9 ** np.array([0, 5, 10]), rtol=1e-12)
    np.testing.assert_allclose(res.columns["k.y"], -res.columns["int.x"], rtol=1e-12)
    assert res.parameters["int.x0"] == {"value": "1.0", "unit": "", "origin": "init.ssv"}
    assert res.parameters["k.k"]["value"] == "-1.0"


def test_parameter_override(tmp_path, fmus):
    res = run(feedback(tmp_path, fmus), step=0.1, stop=0.1, parameters={"int.x0": 2.0})
    np.testing.assert_allclose(res.columns["int.x"], [2.0, 1.8], rtol=1e-12)
    with pytest.raises(SystemStructureError, match="int.*no variable 'nope'"):
        Simulation(feedback(tmp_path, fmus, name="fb2"), parameters={"int.nope": 1.0})


def test_output_without_dependencies_is_a_feedthrough_and_makes_a_loop(tmp_path, fmus):
    """FMI 2.0: no ``dependencies`` attribute = depends on every input; the loop is named."""
    with pytest.raises(SystemStructureError, match=r"algebraic loop.*int\.x -> k\.u -> k\.y -> int\.u -> int\.x"):
        Simulation(feedback(tmp_path, fmus, integrator="integrator_nodeps"))


def test_algebraic_loop_names_components(tmp_path, fmus):
    system = make_system(
        tmp_path / "loop",
        fmus,
        {"a": ("gain", [("u", IN), ("y", OUT)]), "b": ("gain", [("u", IN), ("y", OUT)])},
        [("a", "y", "b", "u", None), ("b", "y", "a", "u", None)],
    )
    with pytest.raises(SystemStructureError, match=r"algebraic loop.*components: a, b"):
        Simulation(system)


def test_fmu_error_stops_run_and_keeps_partial_results(tmp_path, fmus):
    folder = make_system(
        tmp_path / "fail",
        fmus,
        {"clock": ("clock", [("y", OUT)]), "bad": ("failing", [("u", IN), ("y", OUT)])},
        [("clock", "y", "bad", "u", None)],
        inline_params={"bad": {"fail_time": 0.5}},
    )
    csv_path = tmp_path / "out" / "results.csv"
    with pytest.raises(SimulationError) as info:
        run(folder, step=0.1, stop=2.0, output_interval=0.1, csv_path=csv_path)
    e = info.value
    msg = str(e)
    assert "'bad'" in msg and "fmi2DoStep" in msg and "t = 0.5" in msg and "deliberate failure" in msg
    assert (e.component, e.call) == ("bad", "fmi2DoStep") and e.time == pytest.approx(0.5)
    assert e.result is not None and not e.result.complete
    np.testing.assert_allclose(e.result.time, np.arange(6) * 0.1, atol=1e-12)
    np.testing.assert_allclose(e.result.columns["bad.y"], e.result.time, atol=1e-12)
    rows = list(csv.reader(csv_path.read_text().splitlines()))
    assert rows[0] == ["time", "clock.y", "bad.y"] and rows[1][0] == "s"
    assert len(rows) == 2 + 6 and float(rows[-1][0]) == pytest.approx(0.5)


def test_unconnected_input_is_named(tmp_path, fmus):
    system = make_system(
        tmp_path / "u", fmus, {"clock": ("clock", [("y", OUT)]), "g": ("gain", [("u", IN), ("y", OUT)])}, []
    )
    with pytest.raises(SystemStructureError, match=r"input g\.u is unconnected \(declared as a connector"):
        Simulation(system)


def test_undeclared_input_keeps_its_start_value(tmp_path, fmus):
    """An FMU input the SSD does not declare as a connector is not part of the system: it keeps its start value."""
    system = make_system(tmp_path / "s", fmus, {"clock": ("clock", [("y", OUT)]), "g": ("gain", [("y", OUT)])}, [])
    res = Simulation(system).run(step=0.1, stop=0.3, output_interval=0.1)
    assert res.complete and np.all(res.columns["g.y"] == res.columns["g.y"][0])


def test_unknown_connector_is_named(tmp_path, fmus):
    system = make_system(
        tmp_path / "c",
        fmus,
        {"clock": ("clock", [("y", OUT)]), "g": ("gain", [("u", IN), ("y", OUT)])},
        [("clock", "y", "g", "nope", None)],
    )
    with pytest.raises(SystemStructureError, match=r"clock\.y -> g\.nope: component 'g' has no connector 'nope'"):
        Simulation(system)
    system = make_system(
        tmp_path / "d",
        fmus,
        {"clock": ("clock", [("y", OUT)]), "g": ("gain", [("u", IN), ("y", OUT), ("w", IN)])},
        [("clock", "y", "g", "u", None)],
    )
    with pytest.raises(SystemStructureError, match=r"connector 'w' is not a variable of its FMU"):
        Simulation(system)


def test_unknown_parameter_in_ssv_is_named(tmp_path, fmus):
    folder = feedback(tmp_path, fmus)
    write_ssv(folder / "init.ssv", {"x0": 1.0, "x00": 2.0})
    with pytest.raises(SystemStructureError, match=r"init\.ssv: parameter 'x00' is not a variable of any component"):
        Simulation(folder)


def test_missing_ssv_and_schema_error_are_named(tmp_path, fmus):
    folder = feedback(tmp_path, fmus)
    (folder / "init.ssv").unlink()
    with pytest.raises(SystemStructureError, match=r"'int': parameter file 'init.ssv' not found"):
        Simulation(folder)
    ssd = folder / "SystemStructure.ssd"
    ssd.write_text(ssd.read_text().replace('version="1.0"', 'version="1.0" bogus="1"', 1))
    with pytest.raises(SystemStructureError, match=r"(?s)SystemStructure\.ssd.*bogus"):
        Simulation(folder)


def test_step_must_divide_stop(tmp_path, fmus):
    with pytest.raises(ValueError, match="not a whole number of macro steps"):
        run(chain(tmp_path, fmus), step=0.3, stop=1.0)


def test_run_command_keeps_partial_csv_and_manifest_on_failure(tmp_path, fmus):
    import argparse
    import json

    from vesselpf.runner import run_command

    folder = make_system(
        tmp_path / "fail",
        fmus,
        {"clock": ("clock", [("y", OUT)]), "bad": ("failing", [("u", IN), ("y", OUT)])},
        [("clock", "y", "bad", "u", None)],
        inline_params={"bad": {"fail_time": 0.3}},
        stop=1.0,
    )
    out = tmp_path / "out"
    args = argparse.Namespace(
        system=str(folder), step=0.1, stop=None, output_interval=None, out=str(out), no_plots=True, quiet=True
    )
    assert run_command(args) == 1
    m = json.loads((out / "manifest.json").read_text())
    assert m["complete"] is False and "fmi2DoStep" in m["error"] and "'bad'" in m["error"]
    assert m["rows"] == 4 and m["last_time"] == pytest.approx(0.3) and m["step"] == 0.1 and m["stop"] == 1.0
    assert m["parameters"]["bad.fail_time"] == {
        "value": "0.3",
        "unit": "",
        "origin": "inline binding of 'bad'",
        "file": str(folder / "SystemStructure.ssd"),  # the file a user edits to change it
    }
    assert set(m["fmus"]) == {"clock", "bad"} and len(m["fmus"]["bad"]["sha256"]) == 64
    assert m["versions"]["fmpy"] and m["versions"]["pythonfmu"]
    rows = list(csv.reader((out / "results.csv").read_text().splitlines()))
    assert len(rows) == 2 + 4
    assert not list(out.glob("*.tmp*"))


def test_a_recorded_output_is_fetched_after_the_inputs_it_depends_on(tmp_path, fmus):
    """At an output time the propagation fetches a component's whole row in its last batch only where every output is
    up to date there. The probe's x is fetched first (no feedthrough), the input its u_seen shows is set after that
    (from the gain, fed by x): u_seen is fetched for the row after it, and shows the same step's -x."""
    system = make_system(
        tmp_path / "probe",
        fmus,
        {"p": ("probe", [("u", IN), ("x", OUT)]), "k": ("gain", [("u", IN), ("y", OUT)])},
        [("p", "x", "k", "u", None), ("k", "y", "p", "u", None)],
        inline_params={"k": {"k": -1.0}},
    )
    res = Simulation(system).run(0.1, 1.0, 0.2)
    assert np.array_equal(res.columns["p.u_seen"], -res.columns["p.x"])
    assert np.array_equal(res.columns["p.u_seen"], res.columns["k.y"])


@pytest.mark.parametrize("step", [0.02, None], ids=["fixed", "error-controlled"])
def test_the_rows_fetched_with_the_propagation_are_the_rows_fetched_after_it(step, monkeypatch):
    """The sine case's rows, fetched with the propagation at each output time, are bit for bit those of separate
    fmi2GetReal calls after it (the merge switched off)."""
    from vesselpf.master import propagation
    from vesselpf.runner import built_case, stepping_of

    def run():
        sim = Simulation(built_case("sine"))
        return sim.run(step if step is not None else stepping_of(sim.spec), 20.0, 0.5)

    merged = run()
    monkeypatch.setattr(propagation.Propagation, "_merge_recording", lambda self, components: None)
    separate = run()
    assert list(merged.columns) == list(separate.columns)
    for name, column in merged.columns.items():
        assert column.tolist() == separate.columns[name].tolist(), name
