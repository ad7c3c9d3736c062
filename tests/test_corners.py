"""Path corners as waypoint switches: theta does not go back over a corner it has passed, and waits on it while
theta' of the new leg points back; the monolithic reference follows the same rule, and the co-simulation of
``zigzag-limited`` converges to it (docs/verification.md, "Corners")."""

import math

import numpy as np
import pytest

from vesselpf.analysis.reference import solve_reference
from vesselpf.analysis.verify import compare
from vesselpf.cases import CASES, ZIGZAG
from vesselpf.model.control import Controller
from vesselpf.model.paths import zigzag_path
from vesselpf.model.sampled_motion import MotionTrend

PATH = zigzag_path()
CORNER = PATH.corners[0]  # 1500 sqrt(2) m, where the heading turns from +45 deg to -45 deg
#: the vessel on the first leg 20 m before the corner, heading along it at 5 m/s: across the second leg its course
#: is normal to it, and a current of 0.5 m/s against the second leg makes theta' there negative
ON_FIRST_LEG = (1500.0 - 20 / math.sqrt(2), 1500.0 - 20 / math.sqrt(2), math.pi / 4, 5.0, 0.0, 0.0)
AGAINST_SECOND_LEG = (-0.5 / math.sqrt(2), 0.5 / math.sqrt(2))
ALONG_SECOND_LEG = (0.5 / math.sqrt(2), -0.5 / math.sqrt(2))


@pytest.fixture(scope="module")
def controller():
    return Controller(ZIGZAG.controller_hull, PATH, ZIGZAG.gains)


def test_the_second_leg_extends_back_over_the_corner():
    """Below the corner, the point of the second leg is that leg's line continued backwards."""
    p = PATH.point_on(CORNER - 10.0, 1)
    assert (p.x, p.y) == pytest.approx((1500.0 - 10 / math.sqrt(2), 1500.0 + 10 / math.sqrt(2)), abs=1e-9)
    assert p.gamma == pytest.approx(-math.pi / 4)
    assert PATH.point_on(CORNER + 5.0, 1) == PATH.point(CORNER + 5.0)


@pytest.mark.parametrize("predict", ["held velocities", "trend"])
def test_theta_waits_on_a_passed_corner_while_the_new_leg_points_back(controller, predict):
    trend = MotionTrend(0.0, 0.0, 0.0, *AGAINST_SECOND_LEG) if predict == "trend" else None
    theta = CORNER + 1e-3
    assert controller.theta_rate(CORNER, ON_FIRST_LEG, *AGAINST_SECOND_LEG, piece=1) < 0
    assert controller.theta_rate(CORNER - 1e-3, ON_FIRST_LEG, *AGAINST_SECOND_LEG, piece=0) > 0
    for dt in (0.02, 0.5):
        new = controller.advance_theta(theta, ON_FIRST_LEG, *AGAINST_SECOND_LEG, dt, 0.5, True, trend)
        assert new == CORNER  # not back onto the first leg, and not chattering across the corner
    assert controller.evaluate(CORNER, ON_FIRST_LEG, _estimate(AGAINST_SECOND_LEG)).path.gamma == -math.pi / 4


def test_theta_leaves_the_corner_where_the_new_leg_points_forward(controller):
    assert controller.theta_rate(CORNER, ON_FIRST_LEG, *ALONG_SECOND_LEG, piece=1) > 0
    new = controller.advance_theta(CORNER, ON_FIRST_LEG, *ALONG_SECOND_LEG, 0.5, 0.5, True)
    assert new > CORNER


def test_theta_before_a_corner_passes_it_as_before(controller):
    """On the first leg (no corner passed yet) theta advances across the corner as it always did."""
    new = controller.advance_theta(CORNER - 1.0, ON_FIRST_LEG, *AGAINST_SECOND_LEG, 0.5, 0.5, True)
    assert new > CORNER - 1.0


def _estimate(current):
    from vesselpf.model.observer import CurrentEstimate

    return CurrentEstimate(*current, 0.0, 0.0, 0.0, 0.0)


@pytest.fixture(scope="module")
def limited_reference():
    return solve_reference(CASES["zigzag-limited"], stop=500.0)


def test_the_reference_waits_on_the_corner_and_never_goes_back(limited_reference):
    kinds = [e[1] for e in limited_reference.events if e[1] not in ("reach", "leave")]
    assert kinds == ["corner+", "switch", "slide", "leave+"]
    start, end = (e[0] for e in limited_reference.events if e[1] in ("slide", "leave+"))
    assert 10.0 < end - start < 14.0  # the vessel turns at 3 deg/s of rudder meanwhile
    theta = limited_reference["controller.theta"]
    waiting = (limited_reference.time > start + 0.5) & (limited_reference.time < end)
    assert np.all(theta[waiting] == CORNER)


@pytest.mark.slow
def test_the_limited_zigzag_converges_to_the_reference_through_the_corner(limited_reference):
    """Default steps within 0.1 m of the reference over 500 s (the corner at 412 s); fixed steps converge to it."""
    from vesselpf.runner import simulate

    case = "zigzag-limited"
    assert compare(simulate(case, stop=500.0), limited_reference)["position"] < 0.1
    e = [compare(simulate(case, step=h, stop=500.0), limited_reference)["position"] for h in (0.02, 0.01)]
    assert e[1] < 0.6 * e[0] < 0.1
