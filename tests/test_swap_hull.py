"""``vesselpf swap-hull`` with the native C hull (examples/native_hull/): mapping, units, reference point, runs.

The closed-loop runs stop at 300 s (the case runs 1200 s): the transient is over by ~150 s and the path errors
then stay at the co-simulation's steady level (~0.05 m at the 0.02 s macro step), so a shorter run shows nothing new.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest
from fmpy.fmi1 import FMICallException

sys.path.insert(0, str(Path(__file__).resolve().parent / "native"))
import native_tools as nt

from vesselpf.cases import SINE
from vesselpf.hulls.swap import (
    SwapError,
    add_swap_parser,
    hull_from_ssv,
    parse_mapping,
    read_mapping,
    swap_hull,
)
from vesselpf.model.hull import SUPPLY_VESSEL, Vessel, cg_to_point
from vesselpf.model.integrate import integrate
from vesselpf.model.plant import generalized_force, plant_rhs

pytestmark = pytest.mark.skipif(not nt.have_gcc(), reason="needs gcc to build the native hull")

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples" / "native_hull"
VESSEL_SSV = ROOT / "ssp" / "sine" / "vessel.ssv"
STOP = 300.0


@pytest.fixture(scope="module")
def hulls(tmp_path_factory):
    """The three native builds: thrust+rudder, [X, Y, N], and the quarter-scale vessel."""
    b = nt.hull_builder()
    d = tmp_path_factory.mktemp("native_hulls")
    return {
        "tr": b.build(d / "TheirHull.fmu", "TheirHull"),
        "xyn": b.build(d / "TheirHullXYN.fmu", "TheirHullXYN", force_input=True),
        "small": b.build(d / "SmallHull.fmu", "SmallHull", b.small_vessel()),
    }


@pytest.fixture(scope="module")
def ours(built_fmus):
    return dict(built_fmus)


def _mapping(**changes) -> dict:
    import tomllib

    data = tomllib.loads((EXAMPLES / "their_hull.toml").read_text())
    for path, value in changes.items():
        table, _, key = path.partition("__")
        if value is None:
            data[table].pop(key)
        else:
            data[table][key] = value
    return data


# -- the C hull itself ---------------------------------------------------------------------------------------------
def test_native_hull_matches_the_core_model(hulls):
    """An independent implementation: the same trajectory as vessel.integrate, ports at ref point, degrees."""
    from fmpy import simulate_fmu

    a, T, rudder_deg = 5.0, 2e5, 10.0
    init = {
        "init.x": 10.0,
        "init.y": 200.0,
        "init.heading": 90.0,
        "init.surge": 1.0,
        "init.sway": 0.1,
        "init.yaw_rate": 0.5,
    }
    res = simulate_fmu(
        str(hulls["tr"]),
        stop_time=50.0,
        step_size=0.5,
        output_interval=0.5,
        start_values={
            **init,
            "ref_offset": a,
            "propulsion.thrust": T,
            "rudder.angle": rudder_deg,
            "current.vx": -0.4,
            "current.vy": 1.0,
        },
    )
    ref0 = (10.0, 200.0, math.pi / 2, 1.0, 0.1, math.radians(0.5))
    force = generalized_force(SUPPLY_VESSEL, T, math.radians(rudder_deg))
    s = integrate(lambda st: plant_rhs(SUPPLY_VESSEL, st, force, (-0.4, 1.0)), cg_to_point(ref0, -a), 50.0, 0.01)
    want = cg_to_point(s, a)
    got = [res[n][-1] for n in ("pos.x", "pos.y", "heading", "vel.surge", "vel.sway", "vel.yaw_rate")]
    got[2], got[5] = math.radians(got[2]), math.radians(got[5])
    assert np.allclose(got, want, rtol=1e-9, atol=1e-9)
    assert abs(want[0] - 10.0) > 1.0 and abs(want[2] - math.pi / 2) > 0.1  # it did move and turn


def test_force_build_equals_thrust_build_with_B_f(hulls):
    """[X, Y, N] = B f about the reference point (N_ref = N_cg - a Y) gives the thrust build's motion."""
    from fmpy import simulate_fmu

    a, T, d = 5.0, 3e5, -7.0
    X, Y, N = generalized_force(SUPPLY_VESSEL, T, math.radians(d))
    kw = dict(stop_time=40.0, step_size=0.5, output_interval=0.5)
    r1 = simulate_fmu(str(hulls["tr"]), start_values={"ref_offset": a, "propulsion.thrust": T, "rudder.angle": d}, **kw)
    r2 = simulate_fmu(
        str(hulls["xyn"]), start_values={"ref_offset": a, "force.X": X, "force.Y": Y, "force.N": N - a * Y}, **kw
    )
    for name in ("pos.x", "pos.y", "heading", "vel.sway"):
        assert np.allclose(r1[name], r2[name], rtol=1e-12, atol=1e-9), name


def test_native_hull_rejects_a_singular_mass_matrix(hulls, open_fmu):
    fmu = open_fmu(hulls["tr"])
    fmu.fmu.setupExperiment(startTime=0.0)
    fmu.fmu.enterInitializationMode()
    fmu.set(**{"hull.M33": 0.0})
    with pytest.raises(FMICallException):
        fmu.fmu.exitInitializationMode()
    assert any("hull.M22/hull.M23/hull.M32/hull.M33" in m for m in fmu.errors())


# -- closed loop -----------------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def our_run():
    """The sine case with our plant under the plain interface (commands held, no sensitivities) at the fixed step,
    as the co-simulation runs it (``zoh_loop`` is that loop over our core, bit for bit with the FMUs), RK4
    substeps of 0.01 s as their hull's default ``solver.max_step``."""
    from vesselpf.analysis.verify import zoh_loop

    return zoh_loop(SINE, SINE.step, STOP, sensitivities=False, plant_substep=0.01)


def _converged(res, prefix="controller"):
    x_bp, y_bp = res.columns[f"{prefix}.x_bp"][-1], res.columns[f"{prefix}.y_bp"][-1]
    assert res.complete
    assert abs(x_bp) < 0.1 and abs(y_bp) < 0.1, (x_bp, y_bp)
    assert abs(res.columns["observer.Vx_hat"][-1] - SINE.current1[0]) < 1e-3
    assert abs(res.columns["observer.Vy_hat"][-1] - SINE.current1[1]) < 1e-3


@pytest.mark.slow
def test_swapped_native_hull_runs_the_sine_like_our_plant(hulls, ours, our_run, tmp_path):
    from vesselpf.master import run

    ssp = swap_hull(hulls["tr"], EXAMPLES / "their_hull.toml", VESSEL_SSV, tmp_path / "theirs.ssp", "sine", ours)
    res = run(ssp, step=SINE.step, stop=STOP)
    _converged(res)
    # the same model in another implementation: the same closed loop up to rounding
    assert np.allclose(res.columns["plant.pos.x"], our_run.columns["plant.x"], atol=1e-6)
    assert np.allclose(res.columns["plant.pos.y"], our_run.columns["plant.y"], atol=1e-6)
    assert np.allclose(np.radians(res.columns["plant.heading"]), our_run.columns["plant.psi"], atol=1e-8)
    for k in ("controller.x_bp", "controller.y_bp", "controller.theta"):
        assert np.allclose(res.columns[k], our_run.columns[k], atol=1e-6), k
    # the rudder angle reaches their FMU in degrees
    with __import__("zipfile").ZipFile(ssp) as zf:
        ssd = zf.read("SystemStructure.ssd").decode()
    assert 'endConnector="rudder.angle"' in ssd and repr(180 / math.pi) in ssd


@pytest.mark.slow
def test_force_inputs_and_reference_point_offset(hulls, ours, our_run, tmp_path):
    """[X, Y, N] inputs, ports 5 m ahead of the CG: the controller gets the hull moved there, same pivot point."""
    import tomllib

    from vesselpf.master import run

    data = tomllib.loads((EXAMPLES / "their_hull_xyn.toml").read_text())
    data["hull"]["ref_offset"] = 5.0
    ssp = swap_hull(hulls["xyn"], parse_mapping(data, "xyn"), VESSEL_SSV, tmp_path / "xyn.ssp", "sine", ours)
    res = run(ssp, step=SINE.step, stop=STOP)
    _converged(res)
    # the reported point is 5 m ahead of the CG: the CG trajectory is the one of our plant
    psi = np.radians(res.columns["plant.heading"])
    x_cg = np.asarray(res.columns["plant.pos.x"]) - 5.0 * np.cos(psi)
    assert np.max(np.abs(x_cg - our_run.columns["plant.x"])) < 0.05
    # x_b/p differs in the transient, where the held velocities of the two measured points differ (0.098 m at most;
    # 1e-6 m at the end)
    assert np.max(np.abs(np.asarray(res.columns["controller.x_bp"]) - our_run.columns["controller.x_bp"])) < 0.15
    # what the controller was told: the supply vessel expressed at the reference point
    hull = hull_from_ssv(VESSEL_SSV)
    assert hull.moved(5.0).pivot_offset() == pytest.approx(hull.pivot_offset() - 5.0)


def test_reference_point_moved_to_the_cg_by_the_adapter(hulls, ours, our_run, tmp_path):
    """reference = 'adapter': ports 5 m ahead of the CG, the adapter moves the motion to the CG and the controller
    gets the CG matrices: the CG follows our plant's run to 1e-6 m (our master propagates through the adapter within
    the communication point)."""
    from vesselpf.master import run

    data = _mapping(hull__ref_offset=5.0, hull__reference="adapter")
    notes: list[str] = []
    ssp = swap_hull(hulls["tr"], parse_mapping(data, "ref.toml"), VESSEL_SSV, tmp_path / "ref.ssp", "sine", ours, notes)
    assert not any("not defined after initialization" in n for n in notes)  # the C hull defines them in init
    res = run(ssp, step=SINE.step, stop=STOP)  # our_run's fixed step
    _converged(res)
    assert np.allclose(res.columns["adapter.x"], our_run.columns["plant.x"], atol=1e-6)
    assert np.allclose(res.columns["adapter.v_r"], our_run.columns["plant.v_r"], atol=1e-8)
    psi = np.radians(res.columns["plant.heading"])
    assert np.allclose(
        np.asarray(res.columns["plant.pos.x"]) - 5.0 * np.cos(psi), our_run.columns["plant.x"], atol=1e-6
    )


@pytest.mark.slow
def test_smaller_vessel_with_its_own_parameters(hulls, ours, tmp_path):
    """The quarter-scale hull (its own .ssv) follows the sine; its conditions are computed from its matrices."""
    from vesselpf.analysis.conditions import evaluate_conditions
    from vesselpf.master import run

    ssv = EXAMPLES / "small_vessel.ssv"
    small = hull_from_ssv(ssv)
    assert small.as_dict() == pytest.approx({k.lower(): v for k, v in nt.hull_builder().small_vessel().items()})
    assert small.pivot_offset() == pytest.approx(SUPPLY_VESSEL.pivot_offset() / 4)
    ssp = swap_hull(hulls["small"], EXAMPLES / "their_hull.toml", ssv, tmp_path / "small.ssp", "sine", ours)
    res = run(ssp, stop=STOP)
    _converged(res)
    big = evaluate_conditions(SINE)
    c = evaluate_conditions(SINE.with_hull(small))
    assert c.Y_min != pytest.approx(big.Y_min) and c.mu_bound_consistent < big.mu_bound_consistent
    assert ("Lemma 3" in c.warnings) == (not SINE.gains.mu > c.mu_bound_consistent)


def test_condition_warning_for_a_hull_that_breaks_assumption_2():
    """A hull with almost no sway damping: Y(u) >= 0 somewhere on [-V_max, u_rd], and check says so."""
    from vesselpf.analysis.conditions import evaluate_conditions

    weak = Vessel(**{**SUPPLY_VESSEL.as_dict(), "d22": 1e3})
    c = evaluate_conditions(SINE.with_hull(weak))
    assert "Assumption 2" in c.warnings and c.Y_max >= 0


# -- errors ------------------------------------------------------------------------------------------------------------
def _plan_error(hulls, ours, data, fmu="tr") -> str:
    from vesselpf.hulls.swap import plan_swap
    from vesselpf.ssp.systems import model_descriptions

    mds = model_descriptions(ours)
    with pytest.raises(SwapError) as exc:
        plan_swap(hulls[fmu], parse_mapping(data, "ports.toml"), hull_from_ssv(VESSEL_SSV), SINE, mds)
    return str(exc.value)


def test_unconnected_signal_is_named():
    with pytest.raises(SwapError, match=r"\[outputs\]: our signal\(s\) r are not connected"):
        parse_mapping(_mapping(outputs__r=None), "ports.toml")


def test_misspelt_port_is_named_with_the_alternatives(hulls, ours):
    msg = _plan_error(hulls, ours, _mapping(outputs__psi="heading_deg"))
    assert "'heading_deg': no such variable in TheirHull.fmu" in msg and "vel.yaw_rate" in msg


def test_their_input_left_unfed_is_named(hulls, ours):
    data = _mapping(inputs__T_u="force.X", inputs__T_r="force.Y")  # the [X, Y, N] build: force.N left over
    data["parameters"] = {}
    msg = _plan_error(hulls, ours, data, fmu="xyn")
    assert "their input 'force.N' is not connected" in msg
    with pytest.raises(SwapError, match="fed by more than one"):
        parse_mapping(_mapping(inputs__V_y="current.vx"), "ports.toml")


def test_input_kind_mismatch_and_unit_dimension(hulls, ours):
    data = _mapping()
    data["inputs"]["X"] = "propulsion.thrust"
    with pytest.raises(SwapError, match="set inputs = 'force'"):
        parse_mapping(data, "ports.toml")
    msg = _plan_error(hulls, ours, _mapping(outputs__x="heading"))  # deg is not m
    assert "heading has unit 'deg' (rad) but our x is m (m)" in msg
    msg = _plan_error(hulls, ours, _mapping(inputs__T_u="pos.x"))
    assert "declares it output, not input" in msg and "'propulsion.thrust' is not connected" in msg


def test_unknown_parameter_and_bad_params_file(hulls, ours, tmp_path):
    msg = _plan_error(hulls, ours, {**_mapping(), "parameters": {"hull.M99": "m11"}})
    assert "'hull.M99': no such variable" in msg
    bad = tmp_path / "bad.ssv"
    bad.write_text(VESSEL_SSV.read_text().replace('name="m33"', 'name="m33x"'))
    with pytest.raises(SwapError, match="m33 missing"):
        hull_from_ssv(bad)
    with pytest.raises(SwapError, match="not valid TOML"):
        (tmp_path / "x.toml").write_text("[hull\n")
        read_mapping(tmp_path / "x.toml")


def test_cli_swap_then_run(hulls, ours, tmp_path):
    """``vesselpf swap-hull`` (via add_swap_parser) then ``vesselpf run`` on the result, a short run."""
    import argparse
    import shutil

    from vesselpf.runner import run_command

    fmus = tmp_path / "dist"
    fmus.mkdir()
    for p in ours.values():
        shutil.copy(p, fmus / Path(p).name)
    p = argparse.ArgumentParser()
    add_swap_parser(p.add_subparsers(dest="command"))
    args = p.parse_args(
        [
            "swap-hull",
            "--fmu",
            str(hulls["tr"]),
            "--map",
            str(EXAMPLES / "their_hull.toml"),
            "--params",
            str(VESSEL_SSV),
            "--out",
            str(tmp_path / "theirs.ssp"),
            "--fmus",
            str(fmus),
        ]
    )
    assert args.func(args) == 0
    bad = p.parse_args(
        [
            "swap-hull",
            "--fmu",
            str(tmp_path / "none.fmu"),
            "--map",
            "x",
            "--params",
            "y",
            "--out",
            str(tmp_path / "o.ssp"),
            "--fmus",
            str(fmus),
        ]
    )
    assert bad.func(bad) == 2
    run_args = argparse.Namespace(
        system=str(tmp_path / "theirs.ssp"),
        step=None,
        stop=20.0,
        output_interval=None,
        out=str(tmp_path / "res"),
        no_plots=True,
        quiet=True,
    )
    assert run_command(run_args) == 0
    assert (tmp_path / "res" / "results.csv").is_file()
