"""The signal adapters (``vesselpf.model.adapters``) and the adapter FMU that carries them (``fmus/adapter``)."""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from vesselpf.model.adapters import (
    MotionAdapter,
    PolarConvention,
    current_from_polar,
    ground_from_water,
    polar_from_current,
    unwrap,
    water_from_ground,
    wrap,
)
from vesselpf.model.hull import cg_to_point

DEG = math.pi / 180
finite = st.floats(-5.0, 5.0, allow_nan=False)
angle = st.floats(-20.0, 20.0, allow_nan=False)


# -- polar current ------------------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("convention", "expected_deg"),
    [
        (PolarConvention.named(True, "north", "clockwise"), 90.0),  # flows toward the east: 90 deg nautical
        (PolarConvention.named(False, "north", "clockwise"), 270.0),  # comes from the west
        (PolarConvention.named(True, "east", "counterclockwise"), 0.0),  # mathematical angle from east
        (PolarConvention.named(True, "north", "counterclockwise"), 270.0),
        (PolarConvention.named(False, "east", "counterclockwise"), 180.0),
        (PolarConvention.named(True, "north", "counterclockwise", "signed"), -90.0),
    ],
)
def test_polar_current_of_a_current_toward_the_east(convention, expected_deg):
    speed, direction = polar_from_current(0.0, 1.5, convention)  # V = (north 0, east 1.5)
    assert speed == pytest.approx(1.5)
    assert direction == pytest.approx(expected_deg * DEG)


def test_polar_current_toward_north_east_in_degrees_clockwise():
    speed, direction = polar_from_current(1.0, 1.0, PolarConvention())
    assert (speed, direction / DEG) == pytest.approx((math.sqrt(2), 45.0))
    assert polar_from_current(0.0, 0.0, PolarConvention()) == (0.0, 0.0)


@given(
    finite,
    finite,
    st.booleans(),
    st.sampled_from(["north", "east"]),
    st.sampled_from(["clockwise", "counterclockwise"]),
    st.sampled_from(["positive", "signed"]),
)
def test_polar_current_inverts(vx, vy, toward, zero, sense, rng):
    c = PolarConvention.named(toward, zero, sense, rng)
    speed, direction = polar_from_current(vx, vy, c)
    lo = -math.pi if rng == "signed" else 0.0
    assert lo <= direction < lo + 2 * math.pi
    back = current_from_polar(speed, direction, c)
    assert back == pytest.approx((vx, vy), abs=1e-12)


def test_polar_convention_rejects_unknown_names():
    with pytest.raises(ValueError, match="zero"):
        PolarConvention.named(True, "south")
    with pytest.raises(ValueError, match="sense"):
        PolarConvention(sense=2)


# -- heading ------------------------------------------------------------------------------------------------------
@given(angle, angle)
def test_unwrap_finds_the_nearest_branch(psi, previous):
    got = unwrap(wrap(psi), previous)
    assert abs(got - previous) <= math.pi + 1e-12
    assert math.isclose(math.cos(got), math.cos(psi), abs_tol=1e-9) and math.isclose(
        math.sin(got), math.sin(psi), abs_tol=1e-9
    )


def test_a_heading_in_0_360_crossing_north_stays_continuous():
    headings = [350.0, 355.0, 359.0, 2.0, 7.0, 358.0]  # degrees, as a [0, 360) hull reports them
    out, prev = [], 0.0
    for h in headings:
        prev = unwrap(h * DEG, prev)
        out.append(prev / DEG)
    assert out == pytest.approx([-10.0, -5.0, -1.0, 2.0, 7.0, -2.0])
    assert (
        unwrap(1.0, None) == 1.0 and wrap(-0.5, signed=True) == -0.5 and wrap(-0.5) == pytest.approx(2 * math.pi - 0.5)
    )


# -- speeds over ground -------------------------------------------------------------------------------------------
@given(finite, finite, angle, finite, finite)
def test_ground_and_water_velocities_invert(u, v, psi, vx, vy):
    assert ground_from_water(*water_from_ground(u, v, psi, vx, vy), psi, vx, vy) == pytest.approx((u, v), abs=1e-9)


def test_a_speed_log_in_a_following_current():
    # heading north in a 1 m/s current toward north: over ground 6 m/s, through the water 5 m/s
    assert water_from_ground(6.0, 0.0, 0.0, 1.0, 0.0) == pytest.approx((5.0, 0.0))
    # heading east, the same current from the ship's port side: it sets the ship to port (v < 0 over ground)
    assert water_from_ground(5.0, -1.0, math.pi / 2, 1.0, 0.0) == pytest.approx((5.0, 0.0))


# -- the motion adapter -------------------------------------------------------------------------------------------
def test_motion_adapter_moves_a_reference_point_to_the_cg():
    cg = (10.0, 20.0, 0.7, 5.0, 0.3, 0.02)
    ref = cg_to_point(cg, -2.0)  # a point 2 m behind the CG (midships)
    got = MotionAdapter(ref_offset=-2.0).convert(ref, (0.0, 0.0), None)
    assert got == pytest.approx(cg, abs=1e-12)


def test_motion_adapter_chain_is_the_composition():
    a = MotionAdapter(unwrap_heading=True, velocities=1, ref_offset=3.0)
    theirs = (1.0, 2.0, 6.2, 4.0, 0.5, 0.01)
    got = a.convert(theirs, (0.3, -0.2), 0.0)
    psi = 6.2 - 2 * math.pi
    u, v = water_from_ground(4.0, 0.5, psi, 0.3, -0.2)
    assert got == pytest.approx(cg_to_point((1.0, 2.0, psi, u, v, 0.01), -3.0))
    assert MotionAdapter(velocities=-1).convert((0, 0, 0.0, 5.0, 0.0, 0), (1.0, 0.0), None)[3] == pytest.approx(6.0)
    with pytest.raises(ValueError, match="velocities"):
        MotionAdapter(velocities=2)


# -- the adapter FMU ----------------------------------------------------------------------------------------------
def test_adapter_fmu_converts_like_the_model(built_fmus, open_fmu):
    fmu = open_fmu(built_fmus["adapter"])
    params = {"unwrap_heading": 1, "velocities": 1, "ref_offset": -2.0, "current_toward": 0, "current_sense": -1}
    params.update({"current_zero": math.pi / 2, "value_3": 42.5, "psi0": 0.0})
    theirs = dict(zip(("x_hull", "y_hull", "psi_hull", "u_hull", "v_hull", "r_hull"), (1.0, 2.0, 6.2, 4.0, 0.5, 0.01)))
    fmu.initialize(**params, **theirs, V_x=0.3, V_y=-0.2)
    want = MotionAdapter(True, 1, -2.0).convert(tuple(theirs.values()), (0.3, -0.2), 0.0)
    assert fmu.get("x", "y", "psi", "u_r", "v_r", "r") == pytest.approx(want, abs=1e-12)
    polar = polar_from_current(0.3, -0.2, PolarConvention(False, math.pi / 2, -1))
    assert fmu.get("current_speed", "current_direction") == pytest.approx(polar)
    assert fmu.get("constant_3", "constant_1") == [42.5, 0.0]
    # unwrapping across steps: the heading goes on past 2 pi instead of jumping back
    assert fmu.step(0.1) == 0
    fmu.set(psi_hull=0.05)
    assert fmu.get("psi")[0] == pytest.approx(0.05)  # nearest to the last heading 6.2 - 2 pi = -0.083
    fmu.set(psi_hull=6.0)
    assert fmu.step(0.1) == 0
    fmu.set(psi_hull=0.1)
    assert fmu.get("psi")[0] == pytest.approx(0.1)  # after 6.0 - 2 pi = -0.28, not 0.1 - 2 pi


def test_adapter_fmu_reverse_velocities_and_hold(built_fmus, open_fmu):
    fmu = open_fmu(built_fmus["adapter"])
    init = {"x0": 10.0, "y0": 198.0, "psi0": 1.5, "u0": 0.0, "v0": 0.0, "r0": 0.0}
    fmu.initialize(velocities=-1, hold_steps=2, **init, u_hull=5.0, V_x=0.0, V_y=1.0)
    assert fmu.get("x", "y", "psi", "u_r") == [10.0, 198.0, 1.5, 0.0]  # held: the hull is not defined yet
    assert fmu.step(0.02) == 0
    assert fmu.get("x")[0] == 10.0
    assert fmu.step(0.02) == 0
    u, v = ground_from_water(5.0, 0.0, 0.0, 0.0, 1.0)
    assert fmu.get("x", "psi", "u_r", "v_r") == pytest.approx([0.0, 0.0, u, v])  # passed on (heading near 0)


def test_adapter_fmu_rejects_a_negative_hold(built_fmus, open_fmu):
    fmu = open_fmu(built_fmus["adapter"])
    fmu.initialize(hold_steps=-1)
    assert fmu.step(0.02) != 0
    assert any("hold_steps" in m for m in fmu.errors())
