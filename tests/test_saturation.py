"""Saturation-aware design (analysis/saturation.py): the gains in ssp/<case>-limited/gains.ssv are the design for
the limits in actuators.ssv, the loop analysis, the check of ``vesselpf check``, the controller's boost option."""

import math
import random
import struct
from dataclasses import replace

import numpy as np
import pytest

from vesselpf.analysis.conditions import evaluate_conditions
from vesselpf.analysis.saturation import (
    CROSSOVER_PER_OMEGA,
    closed_loop_poles,
    compatibility,
    design,
    far_gains,
    los_turn_in_demand,
    rate_limiter_df,
    rate_limiter_lag,
    yaw_model,
)
from vesselpf.cases import CASES, SINE, SINE_LIMITED, ZIGZAG
from vesselpf.model.actuators import ActuatorLimits
from vesselpf.model.control import Controller, _sech2_layer, yaw_feedback
from vesselpf.model.observer import CurrentEstimate
from vesselpf.model.paths import make_path

LIMITED_CASES = {n: CASES[n] for n in ("sine-limited", "zigzag-limited")}
SUPPLY_VESSEL_LIMITS = SINE_LIMITED.actuator_limits
LIMITED_GAINS = SINE_LIMITED.gains
HULL = SINE.hull
R, DMAX = math.radians(3.0), math.radians(35.0)


def test_limited_gains_are_the_design():
    """gains.ssv of each limited case holds design(...) for its actuators.ssv, from the paper's case's gains."""
    assert (
        ActuatorLimits(
            rudder_max=math.radians(35.0), rudder_rate=math.radians(3.0), thrust_min=-0.5e6, thrust_max=1.0e6
        )
        == SUPPLY_VESSEL_LIMITS
    )
    for base, case in ((SINE, LIMITED_CASES["sine-limited"]), (ZIGZAG, LIMITED_CASES["zigzag-limited"])):
        assert case.actuator_limits == SUPPLY_VESSEL_LIMITS
        assert design(case.hull, case.actuator_limits, base.gains).gains == case.gains
        # the rest of the case is the paper's: path, currents, start, hull, observer
        assert case.values["plant"] == base.values["plant"] and case.values["current"] == base.values["current"]
        assert case.observer == base.observer and case.build_path().__dict__ == base.build_path().__dict__
    assert SINE.actuator_limits.ideal and ZIGZAG.actuator_limits.ideal


def test_far_and_near_pairs_are_critically_damped_at_their_design_frequencies():
    d = design(HULL, SUPPLY_VESSEL_LIMITS, SINE.gains)
    model = yaw_model(HULL, 5.0)
    w0 = R / (CROSSOVER_PER_OMEGA * DMAX)
    assert d.omega_far == pytest.approx(w0)
    far = closed_loop_poles(model, far_gains(d.gains))
    near = closed_loop_poles(model, d.gains)
    # each pole set holds the double pole of the yaw-error pair, the path pole -u/sqrt(mu), the sway-yaw pole
    assert np.sum(np.abs(far + w0) < 1e-6) == 2 and np.sum(np.abs(near + 0.6) < 1e-6) == 2
    assert np.any(np.abs(far + 5.0 / math.sqrt(2000.0)) < 1e-9)
    # the heading-loop crossover of L0 = (2 w0 s + w0^2)/s^2 is the full-scale rate-limit onset R/delta_max
    assert CROSSOVER_PER_OMEGA * w0 * DMAX == pytest.approx(R)


def test_los_turn_in_demand_decides_mu():
    model = yaw_model(HULL, 5.0)
    d1000, r1000 = los_turn_in_demand(model, 1000.0)
    d2000, r2000 = los_turn_in_demand(model, 2000.0)
    assert r1000 > R  # the paper's sine mu asks more than the steering gear gives
    assert d2000 <= DMAX / 2 and r2000 <= R / 2
    assert los_turn_in_demand(model, 1500.0)[1] > R / 2  # so 2000 is the smallest multiple of 500 with margin 2
    mus = [500.0, 1000.0, 2000.0, 4000.0, 8000.0]
    rates = [los_turn_in_demand(model, m)[1] for m in mus]
    assert all(a > b for a, b in zip(rates, rates[1:]))


def test_rate_limiter_describing_function():
    assert rate_limiter_df(0.5) == 1.0 and rate_limiter_df(1.0) == 1.0
    for x in (3.0, 4.0, 8.0):  # triangle regime (the default 2000 samples per period are good to ~0.3 %)
        N = rate_limiter_df(x, samples=20000)
        assert abs(N) == pytest.approx(4 / (math.pi * x), rel=5e-4)
        assert abs(rate_limiter_df(x)) == pytest.approx(4 / (math.pi * x), rel=5e-3)
        assert rate_limiter_lag(x) == pytest.approx(math.degrees(math.acos(math.pi / (2 * x))), abs=0.5)
    lags = [rate_limiter_lag(x) for x in (1.1, 1.5, 2.0, 3.0, 10.0)]
    assert all(a < b for a, b in zip(lags, lags[1:])) and lags[-1] < 90


def test_check_flags_the_paper_gains_and_passes_the_design():
    paper = compatibility(HULL, SINE.gains, SUPPLY_VESSEL_LIMITS, 0.004626, 1.077, 0.02)
    assert "Actuators: far-field bandwidth" in paper.warnings and "Actuators: look-ahead" in paper.warnings
    assert paper.numbers["far_df_phase_margin"] < 0
    ours = compatibility(HULL, LIMITED_GAINS, SUPPLY_VESSEL_LIMITS, 0.004626, 1.077, 0.02)
    assert ours.warnings == {}
    assert ours.numbers["far_df_phase_margin"] >= 30 and ours.numbers["near_df_phase_margin"] >= 30
    # the mu of the paper with the far gains: the LOS turn-in outruns the gear
    assert (
        "Actuators: look-ahead" in compatibility(HULL, replace(LIMITED_GAINS, mu=1000.0), SUPPLY_VESSEL_LIMITS).warnings
    )
    # without a rate limit the bandwidth item cannot fail
    mag_only = ActuatorLimits(rudder_max=DMAX, thrust_min=-0.5e6, thrust_max=1e6)
    assert "Actuators: far-field bandwidth" not in compatibility(HULL, SINE.gains, mag_only).warnings
    # evaluate_conditions: the paper's cases have no actuator items, the limited ones carry the numbers
    assert evaluate_conditions(SINE).actuators is None
    c = evaluate_conditions(LIMITED_CASES["sine-limited"])
    assert c.actuators is not None and not any(k.startswith("Actuators") for k in c.warnings)


def test_vesselpf_check_warns_for_the_paper_gains_under_the_limits(tmp_path, capsys):
    """The limited case with the paper's gains (an edited gains.ssv, as a user would) warns before any run."""
    from vesselpf.analysis.conditions import check_command

    paper = {f"controller.{n}": getattr(SINE.gains, n) for n in ("k1", "k2", "mu")}
    paper.update({f"controller.{n}": 0.0 for n in ("k1_boost", "k2_boost")})
    case = SINE_LIMITED.with_parameters(paper)
    warned = evaluate_conditions(case).warnings
    assert {"Actuators: far-field bandwidth", "Actuators: look-ahead"} <= set(warned)

    class Args:
        case, results, hull = "sine-limited", None, None

    assert check_command(Args()) == 0
    out = capsys.readouterr().out
    assert "describing-function margin 44 deg" in out and "warning [Actuators" not in out


def test_thrust_budget_item():
    low = replace(SUPPLY_VESSEL_LIMITS, thrust_max=4e5)
    assert "Actuators: thrust" in compatibility(HULL, LIMITED_GAINS, low).warnings


# -- the controller option ------------------------------------------------------------------------------------------
def bits(x):
    return struct.pack("<d", x)


def test_boost_off_is_the_paper_law_bit_for_bit():
    path = make_path(1)
    est = CurrentEstimate(-0.3, 0.9, 0.01, -0.02, 0.001, 0.002)
    a = Controller(HULL, path, SINE.gains)
    b = Controller(HULL, path, replace(SINE.gains, r_layer=1e-4, psi_layer=2e-4))  # layers without a boost
    rng = random.Random(3)
    for _ in range(50):
        meas = (
            rng.uniform(-50, 300),
            rng.uniform(-50, 300),
            rng.uniform(-3, 3),
            rng.uniform(0, 6),
            rng.uniform(-1, 1),
            rng.uniform(-0.1, 0.1),
        )
        theta = rng.uniform(0, 500)
        oa, ob = a.evaluate(theta, meas, est), b.evaluate(theta, meas, est)
        assert all(bits(p) == bits(q) for p, q in zip(oa[:-1], ob[:-1]))
        assert not b.gains.boosted


def test_boost_near_the_origin_is_a_gain_increase():
    G = LIMITED_GAINS
    for r_t, p_t in ((1e-7, 2e-7), (-3e-7, 1e-7)):
        fb = yaw_feedback(G, r_t, p_t, 0.43)
        lin = (G.k1 + G.k1_boost) * r_t + (G.k2 + G.k2_boost) * 0.43 * p_t
        assert fb == pytest.approx(lin, rel=1e-5)
    # far from it: the far gains plus a bounded term
    big = yaw_feedback(G, 0.05, 0.5, 0.43)
    bound = G.k1_boost * G.r_layer + G.k2_boost * 0.43 * G.psi_layer
    assert abs(big - (G.k1 * 0.05 + G.k2 * 0.43 * 0.5)) <= bound * (1 + 1e-12)
    assert _sech2_layer(math.pi, 1e-6) == 0.0 and _sech2_layer(0.0, 1e-6) == 1.0


def test_lyapunov_function_decreases_on_the_nominal_error_dynamics():
    """V = r~^2/2 + k2 psi~^2/2 + k2_boost w^2 ln cosh(psi~/w); psi~' = C r~, r~' = -feedback: V' <= -k1 r~^2.

    V' = dV/dr~ r~' + dV/dpsi~ psi~' with dV/dpsi~ = k2 psi~ + k2_boost w tanh(psi~/w): the cross terms cancel.
    """
    G = LIMITED_GAINS
    w = G.psi_layer
    rng = random.Random(7)
    for _ in range(2000):
        r_t = rng.choice([1e-5, 1e-4, 1e-3, 0.05]) * rng.uniform(-1, 1)
        p_t = rng.choice([1e-5, 1e-4, 1e-3, 1.0]) * rng.uniform(-1, 1)
        C = rng.uniform(0.4, 1.0)
        fb = yaw_feedback(G, r_t, p_t, C)
        dV_dpsi = G.k2 * p_t + G.k2_boost * w * math.tanh(p_t / w)
        Vdot = r_t * (-fb) + dV_dpsi * C * r_t
        damping = G.k1 * r_t**2 + G.k1_boost * _sech2_layer(p_t, w) * r_t * G.r_layer * math.tanh(r_t / G.r_layer)
        assert Vdot == pytest.approx(-damping, rel=1e-9, abs=1e-22)
        assert -damping <= -G.k1 * r_t**2


def test_the_sampling_item_uses_the_case_s_longest_macro_step():
    """The limited cases run on error-controlled steps of at most 0.5 s: that, not the fixed stepSize of 0.02 s, is
    the sampling the check tests."""
    from vesselpf.analysis.conditions import evaluate_conditions
    from vesselpf.cases import CASES

    case = CASES["sine-limited"]
    assert (case.step, case.longest_step) == (0.02, 0.5)
    got = evaluate_conditions(case).actuators["sampling"]
    assert got == pytest.approx((case.gains.k1 + case.gains.k1_boost) * 0.5)
