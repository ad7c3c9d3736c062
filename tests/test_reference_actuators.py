"""The monolithic reference with actuators (analysis/reference.py + analysis/actuated.py): the limits hold, the
rate-limit modes switch, a servo lag and a thrust lag integrate, the sampled loop is the FMU co-simulation's scheme
and converges to the reference at first order."""

import numpy as np
import pytest

from vesselpf.analysis.reference import ClosedLoop, solve_reference
from vesselpf.analysis.verify import zoh_loop
from vesselpf.cases import SINE, SINE_LIMITED

LIM = SINE_LIMITED.actuator_limits


@pytest.fixture(scope="module")
def limited80():
    return solve_reference(SINE_LIMITED, stop=80.0)


def test_paper_cases_have_no_actuator_states():
    loop = ClosedLoop(SINE)
    assert loop.act is None and len(loop.initial_state()) == 11
    loop = ClosedLoop(SINE_LIMITED)
    assert loop.act.names == ("rudder",) and loop.act.pure_rate and len(loop.initial_state()) == 12
    with pytest.raises(ValueError, match="CG plant"):
        ClosedLoop(SINE_LIMITED, plant="pivot")


def test_columns_are_the_actuator_fmu_outputs(limited80, built_fmus):
    from fmpy import read_model_description

    md = read_model_description(str(built_fmus["actuators"]))
    outputs = [v.name for v in md.modelVariables if v.causality == "output"]
    assert len(outputs) == 15 and all(f"actuators.{n}" in limited80.columns for n in outputs)


def test_limits_hold_over_the_run(limited80):
    r = limited80
    assert r.complete
    assert np.abs(r["actuators.T_r"]).max() <= LIM.rudder_max
    assert np.abs(r["actuators.T_r_rate"]).max() <= LIM.rudder_rate * (1 + 1e-12)
    assert r["actuators.T_u"].min() >= LIM.thrust_min and r["actuators.T_u"].max() <= LIM.thrust_max
    # the command saturates at the start (thrust) and the rudder ramps, then tracks its target
    assert r["actuators.thrust_saturated"][0] == 1.0 and r["actuators.rudder_rate_limited"][0] == 1.0
    kinds = [kind for _, kind, _ in r.events]
    assert kinds[0] == "reach" and "leave" in kinds
    # between samples the rudder moves no faster than the gear
    dt = np.diff(r.time)
    assert np.all(np.abs(np.diff(r["actuators.T_r"])) <= LIM.rudder_rate * dt * (1 + 1e-9))
    # the thrust saturates until the vessel is nearly up to speed
    assert r["actuators.thrust_deficit"][0] > 2e6 and r["plant.u_r"][-1] == pytest.approx(5.0, abs=0.1)


def test_servo_and_thrust_lags_integrate_with_the_loop():
    case = SINE_LIMITED.with_parameters({"actuators.rudder_time_constant": 1.0, "actuators.thrust_time_constant": 5.0})
    loop = ClosedLoop(case)
    assert loop.act.names == ("rudder", "thrust") and not loop.act.pure_rate
    r = solve_reference(case, stop=60.0, rtol=1e-8, atol=1e-8)
    assert r.complete and not r.events  # a Lipschitz servo: no modes, no restarts
    assert np.abs(r["actuators.T_r_rate"]).max() <= LIM.rudder_rate * (1 + 1e-12)
    assert r["actuators.T_u"].max() <= LIM.thrust_max and r["actuators.T_u"][0] == 0.0  # starts from no thrust


def test_sampled_loop_converges_to_the_reference(limited80):
    """The zero-order-hold loop's position approaches the monolithic one at first order in the macro step."""
    ref = limited80
    errs = []
    for h in (0.02, 0.01, 0.005):
        s = zoh_loop(SINE_LIMITED, h, 80.0)
        assert s.complete and np.abs(s["actuators.T_r_rate"]).max() <= LIM.rudder_rate * (1 + 1e-12)
        errs.append(max(np.abs(s["plant.x"] - ref["plant.x"]).max(), np.abs(s["plant.y"] - ref["plant.y"]).max()))
    print(f"\nmax position difference at h = 0.02, 0.01, 0.005 s: {errs}")
    assert errs[0] > errs[1] > errs[2]
    assert errs[1] / errs[2] > 1.6  # first order in h
