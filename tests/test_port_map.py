"""The port map's new tables and keys, and their errors: [constants], the polar current, [hull] options."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest
import tomllib

from vesselpf.cases import SINE
from vesselpf.hulls.mapping import MAX_CONSTANTS, SwapError, parse_mapping
from vesselpf.hulls.plan import plan_swap

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "third_party_hull"


@pytest.fixture(scope="module")
def ship(tmp_path_factory) -> Path:
    spec = importlib.util.spec_from_file_location("third_party_build", EXAMPLE / "build_fmu.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.build(tmp_path_factory.mktemp("transit") / "TransitShip.fmu")


@pytest.fixture(scope="module")
def mds(built_fmus):
    from vesselpf.ssp.systems import model_descriptions

    return model_descriptions(built_fmus)


def ports() -> dict:
    return tomllib.loads((EXAMPLE / "ports.toml").read_text())


def plan_error(ship, mds, data) -> str:
    with pytest.raises(SwapError) as exc:
        plan_swap(ship, parse_mapping(data, "ports.toml"), SINE.hull, SINE, mds)
    return str(exc.value)


def test_the_documented_map_parses_to_its_adapters():
    m = parse_mapping(ports(), "ports.toml")
    assert (m.reference, m.velocities, m.heading, m.feedthrough, m.warm_up) == (
        "adapter",
        "ground",
        "wrapped",
        "none",
        "auto",
    )
    assert m.current.speed.name == "current_speed" and m.current.direction.factor == pytest.approx(57.29577951308232)
    assert m.current.convention.toward and m.current.convention.sense == 1 and m.current.convention.zero == 0.0
    assert m.constants == {"wind_speed": 0.0, "wind_direction": 0.0}
    assert m.adapter_ref_offset == -2.0 and m.needs_adapter()


def test_a_wind_input_left_unfed_says_where_constants_go(ship, mds):
    data = ports()
    del data["constants"]["wind_speed"]
    msg = plan_error(ship, mds, data)
    assert "their input 'wind_speed' is not connected" in msg and "[constants]" in msg


def test_a_constant_is_not_a_parameter_nor_a_factor_0(ship, mds):
    data = ports()
    data["parameters"]["wind_speed"] = 3.0
    msg = plan_error(ship, mds, data)
    assert (
        "'wind_speed': TransitShip.fmu declares it input, not parameter (a constant input goes in [constants])" in msg
    )
    data = ports()
    data["inputs"]["T_u"] = {"name": "propeller_thrust", "factor": 0.0}
    with pytest.raises(SwapError, match=r"factor must not be 0 \(a constant input goes in \[constants\]\)"):
        parse_mapping(data, "ports.toml")


def test_constants_share_slots_and_are_limited(ship, mds):
    data = ports()
    data["constants"] = {"wind_speed": 7.0, "wind_direction": 7.0}
    plan = plan_swap(ship, parse_mapping(data, "p.toml"), SINE.hull, SINE, mds)
    assert plan.constant_slots == {"wind_speed": 1, "wind_direction": 1}
    too_many = {f"c{k}": float(k) for k in range(MAX_CONSTANTS + 1)}
    with pytest.raises(SwapError, match="distinct values"):
        parse_mapping({**ports(), "constants": too_many}, "p.toml")
    data = ports()
    data["constants"]["propeller_thrust"] = 1.0
    with pytest.raises(SwapError, match=r"\['propeller_thrust'\] are fed by more than one"):
        parse_mapping(data, "p.toml")


def test_polar_current_errors():
    data = ports()
    data["inputs"]["V_x"] = "current_speed"
    with pytest.raises(SwapError, match="either V_x and V_y or the polar current"):
        parse_mapping(data, "p.toml")
    for key, value, match in (
        ("convention", "towards", "'toward' or 'from'"),
        ("zero", "west", "zero = 'west'"),
        ("sense", "cw", "sense = 'cw'"),
        ("range", "0..360", "range = '0..360'"),
    ):
        data = ports()
        data["inputs"]["current"][key] = value
        with pytest.raises(SwapError, match=match):
            parse_mapping(data, "p.toml")
    data = ports()
    del data["inputs"]["current"]["direction"]
    with pytest.raises(SwapError, match="expected a table"):
        parse_mapping(data, "p.toml")


@pytest.mark.parametrize(
    ("key", "value", "match"),
    [
        ("reference", "cg", "reference = 'cg'"),
        ("velocities", "sog", "velocities = 'sog'"),
        ("heading", "0..360", "heading = '0..360'"),
        ("feedthrough", False, "feedthrough = False"),
        ("warm_up", -1, "warm_up = -1"),
        ("warm_up", True, "warm_up = True"),
        ("colour", 1, "unknown key"),
    ],
)
def test_hull_options_are_checked(key, value, match):
    data = ports()
    data["hull"][key] = value
    with pytest.raises(SwapError, match=match):
        parse_mapping(data, "p.toml")


def test_force_inputs_with_the_adapter_reference_are_refused():
    data = {"hull": {"inputs": "force", "ref_offset": 2.0, "reference": "adapter"}}
    with pytest.raises(SwapError, match="use reference = 'matrices'"):
        parse_mapping(data, "p.toml")


def test_start_quantities_over_ground(ship, mds):
    """ug0, vg0: the case's start (at rest in the water) over ground at their point, in the case's current."""
    import math

    plan = plan_swap(ship, parse_mapping(ports(), "p.toml"), SINE.hull, SINE, mds)
    p = {n: v for n, _, v in plan.hull_parameters}
    vx, vy = SINE.current1  # the sine starts heading east (psi0 = 90 deg)
    assert p["initial_surge"] == pytest.approx(vy) and p["initial_sway"] == pytest.approx(-vx)
    assert p["initial_heading"] == pytest.approx(90.0)
    assert p["current_speed"] == pytest.approx(math.hypot(vx, vy))  # start values of the inputs: the case's current
    assert p["current_direction"] == pytest.approx(math.degrees(math.atan2(vy, vx)))
    assert p["wind_speed"] == 0.0


def test_a_swapped_system_steps_no_longer_than_the_plain_hold_nor_its_case():
    """A hull without our sensitivity inputs holds the commands plainly: steps of at most 1.6 / (k1 + k1_boost),
    behind the limited cases' rate-limited gear at most HELD_RUDDER_MAX_STEP (0.25 s: it holds the rudder angle too),
    and never longer than the case's own longest step (docs/master.md); the excluded inputs and the system's
    nominals are only those still connected."""
    from vesselpf.cases import CASES
    from vesselpf.hulls.swap import _swapped_experiment
    from vesselpf.ssp.systems import CASES as SYSTEMS

    sine = dict(_swapped_experiment(SYSTEMS["sine"].experiment, CASES["sine"]).step_control)
    assert sine["max_step"] == pytest.approx(1.6 / 40.0) and sine["tolerance"] == 2e-3
    limited = dict(_swapped_experiment(SYSTEMS["sine-limited"].experiment, CASES["sine-limited"]).step_control)
    assert limited["max_step"] == 0.25 < 1.6 / (CASES["sine-limited"].gains.k1 + CASES["sine-limited"].gains.k1_boost)
    assert dict(SYSTEMS["sine-limited"].experiment.step_control)["max_step"] == 0.5  # our plant moves the rudder
    assert sine["excluded"] == () and limited["excluded"] == () == limited["nominals"]  # no wires: none connected
    wires = SYSTEMS["sine-limited"].topology.wires
    kept = dict(_swapped_experiment(SYSTEMS["sine-limited"].experiment, CASES["sine-limited"], wires).step_control)
    own = dict(SYSTEMS["sine-limited"].experiment.step_control)
    assert kept["excluded"] == own["excluded"] and kept["nominals"] == own["nominals"]
