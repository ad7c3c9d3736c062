"""``vesselpf identify`` on our own VesselPlant: the integral-form fit recovers M, D, B to 1e-6 relative."""

from __future__ import annotations

import math

import numpy as np
import pytest

from vesselpf.cases import SINE
from vesselpf.hulls.identify import EXACT, fit, identify, simpson
from vesselpf.hulls.manoeuvres import ActuatorLimits, limits_of
from vesselpf.hulls.mapping import SwapError, parse_mapping
from vesselpf.hulls.plan import plan_swap
from vesselpf.model.hull import MATRIX_ENTRIES, SUPPLY_VESSEL
from vesselpf.model.plant import COMMAND_MOTION

#: our plant under its own names: the identity port map; its commands' sensitivity and rudder-ramp inputs held at 0
#: (the plain hold a third-party hull has)
OURS = {
    "inputs": {s: s for s in ("T_u", "T_r", "V_x", "V_y")},
    "constants": {s: 0.0 for s in COMMAND_MOTION},
    "outputs": {s: s for s in ("x", "y", "psi", "u_r", "v_r", "r")},
    "parameters": {"x0": "cg_x0", "y0": "cg_y0", "psi0": "cg_psi0"},
}


@pytest.fixture(scope="module")
def mds(built_fmus):
    from vesselpf.ssp.systems import model_descriptions

    return model_descriptions(built_fmus)


@pytest.fixture(scope="module")
def ours_identified(built_fmus, mds):
    plan = plan_swap(built_fmus["plant"], parse_mapping(OURS, "ours.toml"), SINE.hull, SINE, mds)
    return identify(plan, SINE, ActuatorLimits())


def test_identification_of_our_plant_recovers_its_matrices(ours_identified):
    got = ours_identified.hull
    rel = {n: abs(getattr(got, n) - getattr(SUPPLY_VESSEL, n)) / abs(getattr(SUPPLY_VESSEL, n)) for n in MATRIX_ENTRIES}
    assert max(rel.values()) < 1e-6, rel
    assert ours_identified.exact and ours_identified.equation_error is None  # no refinement needed
    assert max(ours_identified.relative.values()) < 1e-7
    assert ours_identified.eps == pytest.approx(SUPPLY_VESSEL.pivot_offset(), rel=1e-6)
    for s in ours_identified.simulation:  # the model re-run with the recorded inputs: the same motion
        assert s["psi"] < 1e-7 and s["u"] < 1e-6, s


def test_the_manoeuvres_respect_the_actuator_limits(ours_identified):
    rec, lim = ours_identified.record, ActuatorLimits()
    assert [name for _, name in rec.segments] == [
        "step thrust",
        "rudder steps",
        "10/10 zig-zag",
        "10/10 zig-zag, half speed",
        "turning circle",
    ]
    T, delta = rec.f[:, 0], rec.f[:, 1]
    assert T.min() >= lim.thrust_min and T.max() <= lim.thrust_max and T.min() == lim.thrust_min
    assert np.max(np.abs(delta)) == pytest.approx(lim.rudder_max)
    assert np.max(np.abs(np.diff(delta))) <= lim.rudder_rate * rec.h * rec.hold * (1 + 1e-12)
    u = rec.motion[:, 3]
    assert u.min() < -0.5 and u.max() > SINE.gains.u_rd  # the speed range of the conditions, [-V_max, u_rd]
    psi = rec.motion[:, 2]
    assert psi.max() - psi.min() > 2 * math.pi  # the turning circle turns a full circle


def test_simpson_is_exact_for_cubics():
    h, t = 0.1, np.arange(0, 41) * 0.1
    g = 3 * t**3 - t + 2
    got = simpson(g, h, 2)
    F = lambda x: 0.75 * x**4 - 0.5 * x**2 + 2 * x
    assert got == pytest.approx(F(t[2::2]) - F(t[:-2:2]), rel=1e-12)
    assert simpson(g, h, 1) == pytest.approx(0.5 * h * (g[1:] + g[:-1]))


def test_a_noisy_record_is_refined_only_when_the_equations_do_not_fit(ours_identified):
    rec = ours_identified.record
    noisy = type(rec)(
        rec.h, rec.hold, rec.t, rec.motion * (1 + 1e-3 * np.sin(np.arange(len(rec.t)))[:, None]), rec.f, rec.segments
    )
    assert not fit(noisy).exact and max(fit(noisy).relative.values()) > EXACT


def test_limits_come_from_the_case_when_it_has_actuators():
    case = SINE.with_parameters({})  # the paper's cases have none
    assert limits_of(case) == ActuatorLimits()
    values = {**case.values, "actuators": {"rudder_max": 0.5, "rudder_rate": 0.0, "thrust_max": 2e6}}
    limited = type(case)(case.name, values, case.stop_time, case.step, case.output_interval)
    got = limits_of(limited)
    assert (got.rudder_max, got.rudder_rate, got.thrust_max) == (0.5, ActuatorLimits().rudder_rate, 2e6)


def test_identify_refuses_force_inputs(built_fmus, mds):
    plan = plan_swap(built_fmus["plant"], parse_mapping(OURS, "ours.toml"), SINE.hull, SINE, mds)
    plan.mapping.input_kind = "force"
    with pytest.raises(SwapError, match="inputs = 'force'"):
        identify(plan, SINE, ActuatorLimits())
