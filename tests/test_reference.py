"""Monolithic reference: accuracy, the pivot-point cross-check, restarts at the corner and the current switch."""

import math
from dataclasses import replace

import numpy as np
import pytest

from vesselpf.analysis.reference import STATE, ReferenceSolveError, path_pieces, solve_reference
from vesselpf.cases import SINE, ZIGZAG, ZIGZAG_CORNER
from vesselpf.model.paths import zigzag_path
from vesselpf.model.plant import STATE as PLANT_STATE

#: a zig-zag run that starts on P1 150 m before the corner, heading along it, and turns within a minute
NEAR_CORNER = replace(
    ZIGZAG.with_initial_pivot((1390.0, 1400.0, math.pi / 4, 5.0, 0.0, 0.0)).with_parameters(
        {"controller.theta0": 1970.0}
    ),
    stop_time=60.0,
)


@pytest.fixture(scope="module")
def sine60():
    return solve_reference(SINE, stop=60.0)


@pytest.fixture(scope="module")
def corner():
    return solve_reference(NEAR_CORNER)


@pytest.fixture(scope="module")
def sine60_tight():
    return solve_reference(SINE, stop=60.0, rtol=1e-12, atol=1e-12)


def test_columns_are_the_cosimulation_names(sine60, built_fmus):
    """Every output of every FMU of the case (component name = FMU key) is a column of the reference."""
    from fmpy import read_model_description

    from vesselpf.ssp.systems import CASES as SYSTEMS

    for inst, key in SYSTEMS["sine"].topology.components:
        fmu = built_fmus[key]
        outputs = [v.name for v in read_model_description(str(fmu)).modelVariables if v.causality == "output"]
        assert outputs
        for n in outputs:
            assert f"{inst}.{n}" in sine60.columns, f"{inst}.{n}"
            assert sine60.columns[f"{inst}.{n}"].shape == sine60.time.shape
    np.testing.assert_allclose(sine60.time, np.arange(121) * 0.5, rtol=0, atol=1e-12)
    assert sine60.complete and sine60.time[-1] == 60.0


def test_initial_samples_are_the_case_initial_state(sine60):
    cg = SINE.initial_cg()
    for i, n in enumerate(PLANT_STATE):
        assert sine60[f"plant.{n}"][0] == cg[i]
    # eq:estim: estimate at the measured position, current estimate zero
    assert sine60["observer.x_hat"][0] == cg[0] and sine60["observer.Vx_hat"][0] == 0.0
    # pivot point (10, 200) of the paper
    assert sine60["pivot.x"][0] == pytest.approx(10.0, abs=1e-12)
    assert sine60["pivot.y"][0] == pytest.approx(200.0, abs=1e-12)


@pytest.mark.slow
def test_tolerance_1e10_vs_1e12_agree(sine60, sine60_tight):
    """The stated accuracy of the reference: about 1e-9 m, 1e-10 rad, 1e-12 m/s over the transient."""
    tight = sine60_tight
    assert np.max(np.hypot(tight["plant.x"] - sine60["plant.x"], tight["plant.y"] - sine60["plant.y"])) < 1e-9
    assert np.max(np.abs(tight["plant.psi"] - sine60["plant.psi"])) < 1e-10
    assert np.max(np.abs(tight["observer.Vy_hat"] - sine60["observer.Vy_hat"])) < 1e-12
    assert np.max(np.abs(tight["controller.y_bp"] - sine60["controller.y_bp"])) < 1e-9
    # and not trivially: a loose solve is measurably different
    loose = solve_reference(SINE, stop=60.0, rtol=1e-5, atol=1e-5)
    assert np.max(np.abs(loose["plant.x"] - sine60["plant.x"])) > 1e-6


def test_lsoda_agrees_with_dop853(sine60_tight):
    """LSODA at rtol = 1e-12 (used where the reference must be cheap) against DOP853 at 1e-12."""
    lsoda = solve_reference(SINE, stop=60.0, method="LSODA", rtol=1e-12, atol=1e-12)
    assert (
        np.max(np.hypot(lsoda["plant.x"] - sine60_tight["plant.x"], lsoda["plant.y"] - sine60_tight["plant.y"])) < 1e-8
    )
    assert np.max(np.abs(lsoda["controller.y_bp"] - sine60_tight["controller.y_bp"])) < 1e-8


@pytest.mark.slow
def test_pivot_point_plant_gives_the_same_motion(sine60_tight):
    """COG-eq:dynsys at the pivot point vs the CG plant after cg_to_point: the frame transform, end to end.

    At rtol = 1e-12 both solves agree to ~1e-12 (at 1e-10 to ~1e-8 in r): an identity, not a resemblance."""
    cg = sine60_tight
    pivot = solve_reference(SINE, stop=60.0, plant="pivot", rtol=1e-12, atol=1e-12)
    assert pivot.time.shape == cg.time.shape
    for name, tol in (
        ("pivot.x", 1e-10),
        ("pivot.y", 1e-10),
        ("pivot.v_r", 1e-11),
        ("plant.v_r", 1e-10),
        ("plant.psi", 1e-11),
        ("plant.r", 1e-10),
        ("observer.Vx_hat", 1e-12),
        ("controller.theta", 1e-10),
    ):
        assert np.max(np.abs(pivot[name] - cg[name])) < tol, name
    # the pivot point really differs from the CG (eps ~ 1.665 m): not a vacuous comparison
    assert np.max(np.abs(cg["pivot.v_r"] - cg["plant.v_r"])) > 1e-2


def test_pivot_point_plant_through_the_corner(corner):
    pivot = solve_reference(NEAR_CORNER, plant="pivot")
    assert [e[1] for e in pivot.events] == [e[1] for e in corner.events]
    assert pivot.events[-1][0] == pytest.approx(corner.events[-1][0], abs=1e-6)
    for name, tol in (("pivot.x", 1e-7), ("pivot.y", 1e-7), ("plant.psi", 1e-8), ("plant.r", 1e-7)):
        assert np.max(np.abs(pivot[name] - corner[name])) < tol, name


def test_corner_and_switch_restart_together(corner):
    kinds = [e[1] for e in corner.events]
    # unsettled at the corner, theta' on P2 points back: theta slides on the corner until the vessel has turned
    assert kinds == ["corner+", "switch", "slide", "leave+"]
    t_e, _, theta_e = corner.events[0]
    assert corner.events[1][0] == corner.events[2][0] == t_e
    assert theta_e == pytest.approx(ZIGZAG_CORNER, abs=1e-9)
    t_leave = corner.events[3][0]
    assert 0.01 < t_leave - t_e < 1.0
    t = corner.time
    before, after = t < t_e, t > t_leave
    assert before.any() and after.any()
    # gamma_p jumps from +45 to -45 degrees, the current from current1 to current2, both at the event
    assert np.all(corner["controller.gamma_path"][before] == pytest.approx(math.pi / 4))
    assert np.all(corner["controller.gamma_path"][after] == pytest.approx(-math.pi / 4))
    assert np.all(corner["current.V_x"][before] == ZIGZAG.current1[0])
    assert np.all(corner["current.V_x"][t > t_e] == ZIGZAG.current2[0])
    assert np.all(corner["controller.theta"][after] >= ZIGZAG_CORNER)


def test_the_wait_on_the_corner_is_the_limit_of_the_cosimulation(corner):
    """Started near the corner, theta waits on it for 0.13 s in the reference; halving the zero-order-hold loop's
    step halves its distance to the reference (first order)."""
    from vesselpf.analysis.verify import compare, zoh_loop

    e = [compare(zoh_loop(NEAR_CORNER, h, NEAR_CORNER.stop_time), corner)["position"] for h in (0.02, 0.01, 0.005)]
    assert e[0] > e[1] > e[2]
    assert e[2] < 0.15
    assert math.log2(e[0] / e[2]) / 2 > 0.8


def test_restart_matches_a_solve_started_at_the_event(corner):
    """Splitting is consistent: restarting from a sampled state after the corner reproduces the tail."""
    t = corner.time
    i = int(np.flatnonzero(t > corner.events[-1][0])[0])
    s = np.array(
        [corner[f"plant.{n}"][i] for n in PLANT_STATE]
        + [corner[f"observer.{n}"][i] for n in ("x_hat", "y_hat", "Vx_hat", "Vy_hat")]
        + [corner["controller.theta"][i]]
    )
    # a case that starts there (time shifted to 0) with the switched current from the start
    rest = solve_reference(
        NEAR_CORNER.with_parameters(dict(zip(("current.Vx1", "current.Vy1"), ZIGZAG.current2))),
        stop=t[-1] - t[i],
        initial=s,
    )
    assert rest.events == []
    np.testing.assert_allclose(rest["plant.x"], corner["plant.x"][i:], rtol=0, atol=1e-7)
    np.testing.assert_allclose(rest["controller.y_bp"], corner["controller.y_bp"][i:], rtol=0, atol=1e-7)


def test_paper_zigzag_passes_its_corner_without_sliding_for_long():
    """Settled on P1, theta' on P2 is ~0 at the corner (the course is normal to P2): at most a brief slide."""
    r = solve_reference(ZIGZAG, stop=420.0, method="LSODA", rtol=1e-12, atol=1e-12)
    kinds = [e[1] for e in r.events]
    assert kinds[:2] == ["corner+", "switch"]
    assert r.events[0][0] == pytest.approx(391.22, abs=0.01)
    if "slide" in kinds:
        assert r.events[-1][1] == "leave+" and r.events[-1][0] - r.events[0][0] < 0.01


def test_path_pieces_are_extended_segments():
    path = zigzag_path()
    p0, p1 = path_pieces(path)
    beyond = ZIGZAG_CORNER + 10.0
    assert p0.point(beyond).gamma == pytest.approx(math.pi / 4)  # segment 0 continued past the corner
    assert p1.point(ZIGZAG_CORNER - 10.0).gamma == pytest.approx(-math.pi / 4)
    for th in (0.0, 1000.0, ZIGZAG_CORNER - 1e-6):
        assert p0.point(th) == pytest.approx(path.point(th))
    for th in (ZIGZAG_CORNER, 3000.0, 3600.0):
        assert p1.point(th) == pytest.approx(path.point(th))


def test_undefined_control_law_keeps_the_computed_part():
    """A current stronger than u_rd: V_N_hat reaches u_td and g is undefined; the error names it and the time."""
    strong = SINE.with_parameters({"current.Vx1": 0.0, "current.Vy1": 9.0, "current.Vx2": 0.0, "current.Vy2": 9.0})
    with pytest.raises(ReferenceSolveError, match=r"after t = [0-9.]+ s.*VN_hat") as info:
        solve_reference(strong, stop=100.0, rtol=1e-8, atol=1e-8)
    part = info.value.result
    assert not part.complete and part.time.size > 2 and part.time[-1] < 100.0
    assert np.max(np.abs(part["controller.VN_hat"])) < math.hypot(5.0, 0.0) + 1.0


def test_bad_arguments():
    with pytest.raises(ValueError, match="initial state must have 11"):
        solve_reference(SINE, stop=1.0, initial=np.zeros(6))
    with pytest.raises(ValueError, match="stop"):
        solve_reference(SINE, stop=-1.0)
    with pytest.raises(ValueError, match="plant"):
        solve_reference(SINE, stop=1.0, plant="bow")
    assert len(STATE) == 11
