"""A hull that is not ours (examples/third_party_hull: TransitShip, pythonfmu with raw habits) through
``docs/own-hull.md`` only: identify it, swap it in, probe it, run both case paths.

Numbers measured here (docs/own-hull.md quotes them): identification residuals and check, the closed-loop settled
cross-track error. Short runs stop at 300 s; the full-length runs of the criterion are ``slow``.
"""

from __future__ import annotations

import importlib.util
import math
import re
from pathlib import Path

import numpy as np
import pytest
import tomllib

from vesselpf.cases import CASES, SINE
from vesselpf.hulls.mapping import SwapError, hull_from_ssv, parse_mapping
from vesselpf.hulls.probe import ProbeError
from vesselpf.hulls.swap import prepare, swap_hull, system_files
from vesselpf.ssp.systems import CASES as SYSTEMS

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "third_party_hull"
DEG = 180 / math.pi
#: the limited cases (an actuators component between controller and hull, issue #11), when they exist
LIMITED = sorted(c for c in SYSTEMS if any(k == "actuators" for _, k in SYSTEMS[c].topology.components))


def _builder():
    spec = importlib.util.spec_from_file_location("third_party_build", EXAMPLE / "build_fmu.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def ship(tmp_path_factory) -> Path:
    return _builder().build(tmp_path_factory.mktemp("transit") / "TransitShip.fmu")


@pytest.fixture(scope="module")
def ours(built_fmus):
    return dict(built_fmus)


def ports(**changes) -> dict:
    """The documented map, with ``table__key = value`` changes (``inputs__current__convention`` one level down)."""
    data = tomllib.loads((EXAMPLE / "ports.toml").read_text())
    for path, value in changes.items():
        keys = path.split("__")
        target = data
        for k in keys[:-1]:
            target = target.setdefault(k, {})
        target[keys[-1]] = value
    return data


@pytest.fixture(scope="module")
def identified(ship, ours, tmp_path_factory):
    """``vesselpf identify`` on the ship with the documented map: (printed report, hull.ssv)."""
    import contextlib
    import io

    from vesselpf.cli import parser

    out = tmp_path_factory.mktemp("identify") / "hull.ssv"
    fmus = out.parent / "dist"
    fmus.mkdir()
    for p in ours.values():
        (fmus / Path(p).name).write_bytes(Path(p).read_bytes())
    args = parser().parse_args(
        ["identify", "--fmu", str(ship), "--map", str(EXAMPLE / "ports.toml"), "--out", str(out), "--fmus", str(fmus)]
    )
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        assert args.func(args) == 0
    return buf.getvalue(), out


# -- its habits ---------------------------------------------------------------------------------------------------
def test_the_ship_has_the_habits_of_a_third_party_hull(ship):
    from fmpy import read_model_description, simulate_fmu

    md = read_model_description(str(ship))
    assert md.generationTool.startswith("PythonFMU") and not md.unitDefinitions
    assert all(v.unit is None for v in md.modelVariables)
    assert all(u.dependencies is None for u in md.outputs)  # no dependencies attribute at all
    inputs = {v.name for v in md.modelVariables if v.causality == "input"}
    assert {"wind_speed", "wind_direction", "current_speed", "current_direction"} <= inputs
    res = simulate_fmu(
        str(ship),
        stop_time=1.0,
        step_size=0.1,
        output_interval=0.1,
        start_values={"initial_north": 10.0, "initial_heading": 350.0, "propeller_thrust": 500.0, "rudder_angle": 90.0},
    )
    assert res["north"][0] == 0.0 and res["heading"][0] == 0.0  # outputs only after the first step
    assert res["north"][1] == pytest.approx(10.0, abs=0.1) and 0.0 <= res["heading"][-1] < 360.0


def test_its_rudder_is_limited_to_35_degrees(ship):
    from fmpy import simulate_fmu

    kw = dict(stop_time=20.0, step_size=0.1, output_interval=20.0)
    a = simulate_fmu(str(ship), start_values={"propeller_thrust": 500.0, "rudder_angle": 35.0}, **kw)
    b = simulate_fmu(str(ship), start_values={"propeller_thrust": 500.0, "rudder_angle": 80.0}, **kw)
    assert a["heading"][-1] == b["heading"][-1] > 0.0


# -- swap-hull with the documented map ----------------------------------------------------------------------------
def test_swap_with_the_documented_map(ship, ours, identified, tmp_path):
    notes: list[str] = []
    out = swap_hull(ship, EXAMPLE / "ports.toml", identified[1], tmp_path / "transit.ssp", "sine", ours, notes)
    text = "\n".join(notes)
    assert "not defined after initialization" in text and "holds the case's initial state for the first 1" in text
    assert "probe: position and heading follow the velocities" in text
    assert "gives no 'dependencies'" in text and "feedthrough = 'none'" in text
    import zipfile

    with zipfile.ZipFile(out) as zf:
        ssd = zf.read("SystemStructure.ssd").decode()
        adapter = zf.read("adapter.ssv").decode()
        names = zf.namelist()
    assert "resources/HullAdapter.fmu" in names and "resources/TransitShip.fmu" in names
    assert "org.vesselpf.feedthrough" in ssd and 'endConnector="wind_speed"' in ssd
    assert 'startElement="adapter" startConnector="current_direction"' in ssd
    for name, value in (("hold_steps", "1"), ("velocities", "1"), ("unwrap_heading", "1"), ("ref_offset", "-2.0")):
        assert f'name="{name}">\n      <ssv:{"Real" if "." in value else "Integer"} value="{value}"' in adapter, name


def test_without_the_feedthrough_declaration_the_loop_is_explained(ship, ours, identified, tmp_path):
    from vesselpf.master import Simulation, SystemStructureError
    from vesselpf.ssp.systems import model_descriptions

    loop = r"algebraic loop.*no 'dependencies' in the model description for plant\.north.*feedthrough = 'none'"
    with pytest.raises(SwapError, match=loop):
        prepare(ship, parse_mapping(ports(hull__feedthrough="declared"), "ports.toml"), identified[1], SINE, ours)
    # the master itself says why, for a system written without the annotation
    plan, mds = prepare(ship, parse_mapping(ports(), "ports.toml"), identified[1], SINE, ours, probe=False)
    files = system_files(plan, SINE, model_descriptions(ours))
    ssd = files["SystemStructure.ssd"].decode()
    start = ssd.index("<ssd:Annotations>", ssd.index('name="plant"'))
    files["SystemStructure.ssd"] = (ssd[:start] + ssd[ssd.index("</ssd:Annotations>", start) + 18 :]).encode()
    folder = tmp_path / "loop"
    (folder / "resources").mkdir(parents=True)
    for name, data in files.items():
        (folder / name).write_bytes(data)
    for p in (ship, *(ours[k] for k in ("adapter", "observer", "controller", "current"))):
        (folder / "resources" / Path(p).name).write_bytes(Path(p).read_bytes())
    with pytest.raises(
        SystemStructureError, match=r"algebraic loop.*no 'dependencies' in the model description for plant\.north"
    ):
        Simulation(folder)


def test_outputs_undefined_after_initialization_need_the_warm_up(ship, ours, identified, tmp_path):
    from vesselpf.master import SimulationError, run
    from vesselpf.ssp.write import write_archive

    with pytest.raises(SwapError, match="not defined after initialization.*warm_up = 'auto'"):
        prepare(ship, parse_mapping(ports(hull__warm_up=0), "ports.toml"), identified[1], SINE, ours, probe=False)
    # without the hold (no trial) the controller starts from the pose (0, 0, 0) the hull reads before its first step
    plan, mds = prepare(ship, parse_mapping(ports(), "ports.toml"), identified[1], SINE, ours, check=False, probe=False)
    assert plan.warm_up_steps == 0
    files = system_files(plan, SINE, mds)
    resources = {f"resources/{Path(p).name}": Path(p) for k, p in ours.items() if k != "plant"}
    resources["resources/TransitShip.fmu"] = ship
    with pytest.raises(SimulationError, match="controller") as exc:
        run(write_archive(tmp_path / "no_hold.ssp", files, resources), stop=20.0)
    assert exc.value.result.time[-1] < 2.0  # it stops within two seconds


@pytest.mark.parametrize(
    ("mistake", "change", "expected"),
    [
        ("a mirrored axis", {"outputs__y": {"name": "east", "factor": -1.0}}, "the y axis mirrored"),
        ("x and y swapped", {"outputs__x": "east", "outputs__y": "north"}, "x and y swapped"),
        ("a mirrored sway", {"outputs__v_r": {"name": "sway_speed", "factor": -1.0}}, "sway velocity mirrored"),
        ("heading in degrees as radians", {"outputs__psi": "heading"}, "heading in degrees read as radians"),
        ("yaw rate in deg/s as rad/s", {"outputs__r": "yaw_rate"}, "yaw rate in deg/s read as rad/s"),
        ("ground speeds as water speeds", {"hull__velocities": "water"}, "velocities = 'ground'"),
        ("current 'from' as 'toward'", {"inputs__current__convention": "from"}, "the current reversed"),
        ("current sense", {"inputs__current__sense": "counterclockwise"}, "the current mirrored"),
        ("thrust in kN as N", {"inputs__T_u": "propeller_thrust"}, "a unit off by 1000"),
        (
            "rudder sign",
            {"inputs__T_r": {"name": "rudder_angle", "factor": -57.29577951308232}},
            "rudder counts the other way",
        ),
        ("rudder in deg as rad", {"inputs__T_r": "rudder_angle"}, "a unit off by 57.3"),
    ],
)
def test_the_probe_names_the_mistake(ship, ours, identified, mistake, change, expected):
    with pytest.raises(ProbeError, match="probe") as exc:
        prepare(ship, parse_mapping(ports(**change), "ports.toml"), identified[1], SINE, ours)
    assert expected in str(exc.value), (mistake, str(exc.value))


def test_the_probe_sees_a_heading_that_wraps():
    from vesselpf.hulls.probe import Recording, _heading_mistakes
    from vesselpf.model.adapters import MotionAdapter

    t = np.arange(10) * 0.1
    psi = np.radians([350, 352, 354, 356, 358, 0, 2, 4, 6, 8])
    raw = np.column_stack([t, t, psi, t * 0 + 1, t * 0, t * 0 + math.radians(20)])
    rec = Recording(t, raw, (0.0, 0.0), np.zeros((10, 2)), 0, MotionAdapter(), psi[0])
    assert "set [hull] heading = 'wrapped'" in _heading_mistakes(rec, rec.motion())[0]
    rec = Recording(t, raw, (0.0, 0.0), np.zeros((10, 2)), 0, MotionAdapter(unwrap_heading=True), psi[0])
    assert _heading_mistakes(rec, rec.motion()) == []


# -- identify ------------------------------------------------------------------------------------------------------
def test_identification_of_the_ship(identified):
    """The fit of a hull with quadratic damping: what the report says, as measured (docs/own-hull.md)."""
    report, ssv = identified
    hull = hull_from_ssv(ssv)
    assert "refined by output error" in report and "pivot point: eps" in report
    for line in ("Assumption 2", "Assumption 3", "Lemma 2 "):
        assert any(line in r and "holds" in r for r in report.splitlines()), line
    found = re.findall(r"^  (surge|sway|yaw) +\S+  \((\S+) %\)$", report, re.MULTILINE)
    residuals = {name: float(value) for name, value in found}
    assert 0.5 < residuals["surge"] < 10 and 1 < residuals["sway"] < 30 and 1 < residuals["yaw"] < 20, residuals
    # its linear part, at the CG, in the scale b11 = 1: the supply vessel / (1 - t); the fit stays near it where
    # the data pin it (surge, rudder in sway) and drifts in the yaw row's scale (docs/own-hull.md)
    from vesselpf.model.hull import SUPPLY_VESSEL

    assert hull.m11 == pytest.approx(SUPPLY_VESSEL.m11 / 0.92, rel=0.02)
    assert hull.b22 == pytest.approx(SUPPLY_VESSEL.b22 / 0.92, rel=0.15)
    assert 0 < hull.pivot_offset() < 10
    sim = [r for r in report.splitlines() if "turning circle" in r and "heading" in r][0]
    assert float(sim.split("heading")[1].split()[0]) < 15.0  # degrees over the full circle


@pytest.mark.slow
def test_identification_with_the_munk_moment_left_out(ship, ours):
    """The same ship without the added-mass Coriolis terms (a habit of some manoeuvring models): the integral fit
    alone gives no usable hull (M not positive definite); the refined one predicts the motion."""
    from vesselpf.hulls.identify import identify
    from vesselpf.hulls.manoeuvres import ActuatorLimits
    from vesselpf.hulls.plan import plan_swap
    from vesselpf.ssp.systems import model_descriptions

    data = ports(parameters__added_mass_coriolis=0.0)
    plan = plan_swap(ship, parse_mapping(data, "ports.toml"), SINE.hull, SINE, model_descriptions(ours))
    ident = identify(plan, SINE, ActuatorLimits())
    from vesselpf.model.hull import VesselError

    with pytest.raises(VesselError, match="not positive definite"):
        ident.equation_error.validate()
    ident.hull.validate()
    assert max(s["psi"] for s in ident.simulation) * DEG < 30.0


# -- the closed loop ------------------------------------------------------------------------------------------------
def _settled(res, last=100.0) -> float:
    t, y = res.time, np.asarray(res.columns["controller.y_bp"])
    return float(np.max(np.abs(y[t > t[-1] - last])))


@pytest.mark.parametrize("case", ["sine", "zigzag"])
def test_both_case_paths_with_the_identified_ship(ship, ours, identified, case, tmp_path):
    from vesselpf.master import run

    ssp = swap_hull(ship, EXAMPLE / "ports.toml", identified[1], tmp_path / f"{case}.ssp", case, ours)
    res = run(ssp, stop=300.0)
    assert res.complete
    assert abs(res.columns["controller.y_bp"][-1]) < 1.0 and abs(res.columns["controller.x_bp"][-1]) < 0.1
    assert abs(res.columns["observer.Vx_hat"][-1] - CASES[case].current1[0]) < 0.01  # the current through the
    assert abs(res.columns["observer.Vy_hat"][-1] - CASES[case].current1[1]) < 0.01  # ground-speed adapter


@pytest.mark.slow
@pytest.mark.parametrize(("case", "wind"), [("sine", 0.0), ("sine", 15.0), ("zigzag", 0.0), ("zigzag", 15.0)])
def test_full_length_settled_cross_track_error(ship, ours, identified, case, wind, tmp_path):
    """Measured: sine 0.035 m (15 m/s beam wind: 0.094 m), zig-zag 0.0052 m (0.077 m), max |y_b/p| of the last
    100 s (docs/own-hull.md); the paper's (unlimited) controller, the ship's own rudder limit of 35 deg."""
    from vesselpf.master import run

    m = parse_mapping(ports(constants={"wind_speed": wind, "wind_direction": 90.0}), "ports.toml")
    res = run(swap_hull(ship, m, identified[1], tmp_path / "s.ssp", case, ours))
    assert res.complete and _settled(res) < 1.0


@pytest.mark.slow
@pytest.mark.parametrize(
    "case", LIMITED or [pytest.param("limited", marks=pytest.mark.skip(reason="no limited case yet (#11)"))]
)
def test_limited_case_with_the_identified_ship(ship, ours, case, tmp_path):
    """The issue's criterion: identify with the case's actuator limits, swap in, settled |y_b/p| < 1 m."""
    from vesselpf.hulls.identify import identify, write_hull_ssv
    from vesselpf.hulls.manoeuvres import limits_of
    from vesselpf.hulls.plan import plan_swap
    from vesselpf.master import run
    from vesselpf.ssp.systems import model_descriptions

    c = CASES[case]
    plan = plan_swap(ship, parse_mapping(ports(), "ports.toml"), c.hull, c, model_descriptions(ours))
    ssv = write_hull_ssv(identify(plan, c, limits_of(c)).hull, tmp_path / "hull.ssv")
    res = run(swap_hull(ship, EXAMPLE / "ports.toml", ssv, tmp_path / "l.ssp", c, ours))
    assert res.complete and _settled(res) < 1.0, _settled(res)


def test_libcosim_runs_the_swapped_ship(ship, ours, identified, tmp_path):
    """The adapter keeps the system a plain SSP: libcosim runs it (its Jacobi steps add a macro step of delay)."""
    pytest.importorskip("libcosimpy")
    from vesselpf import osp

    ssp = swap_hull(ship, EXAMPLE / "ports.toml", identified[1], tmp_path / "t.ssp", "sine", ours)
    tr = osp.run_libcosim(ssp, SINE.step, 300.0, 10.0, ["controller.y_bp", "observer.Vy_hat"])
    assert abs(tr.columns["controller.y_bp"][-1]) < 0.1 and abs(tr.columns["observer.Vy_hat"][-1] - 1.0) < 1e-3


def test_cli_swap_then_run_makes_the_figures_and_checks_the_conditions(ship, ours, identified, tmp_path):
    import json

    from vesselpf.cli import parser

    dist = tmp_path / "dist"
    dist.mkdir()
    for p in ours.values():
        (dist / Path(p).name).write_bytes(Path(p).read_bytes())
    out = tmp_path / "transit.ssp"
    cli = parser()
    args = cli.parse_args(
        ["swap-hull", "--fmu", str(ship), "--map", str(EXAMPLE / "ports.toml"), "--params", str(identified[1])]
        + ["--out", str(out), "--fmus", str(dist)]
    )
    assert args.func(args) == 0
    args = cli.parse_args(["run", str(out), "--stop", "60", "--quiet", "--out", str(tmp_path / "res")])
    assert args.func(args) == 0
    names = {p.name for p in (tmp_path / "res").iterdir()}
    assert {"path.png", "errors.png", "current.png", "sway_yaw.png", "surge.png", "C_r.png", "manifest.json"} <= names
    manifest = json.loads((tmp_path / "res" / "manifest.json").read_text())
    assert manifest["complete"] and "Lemma 3" in manifest["warnings"]  # the paper's conditions, on its hull
    assert manifest["fmus"]["plant"]["modelIdentifier"] == "TransitShip"


def test_the_docs_walk_through_this_example():
    doc = (ROOT / "docs" / "own-hull.md").read_text()
    for text in ("examples/third_party_hull/ports.toml", "vesselpf identify", "vesselpf swap-hull", "vesselpf run"):
        assert text in doc, text
    blocks = re.findall(r"```toml\n(.*?)```", doc, re.DOTALL)
    assert len(blocks) >= 3
    parse_mapping(tomllib.loads(blocks[0]), "docs/own-hull.md")  # the map of the reference section is valid
    polar = tomllib.loads("[inputs]\nT_u = 'a'\nT_r = 'b'\n" + blocks[2])
    assert parse_mapping({**polar, "outputs": ports()["outputs"]}, "doc").current.convention.toward
