"""Actuator law (model/actuators.py): identity with the limits off (bit for bit), exact advance against a fine
numerical integration, the rate bound, the parameters with 0 meaning off."""

import math
import random
import struct

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from vesselpf.model.actuators import (
    INF,
    NO_LIMITS,
    ActuatorLimits,
    Actuators,
    limits_from_parameters,
    ramp_time,
    saturate,
    servo_advance,
    servo_rate,
)

RUDDER = ActuatorLimits(rudder_max=math.radians(35), rudder_rate=math.radians(3), thrust_min=-0.5e6, thrust_max=1.0e6)


def bits(x: float) -> bytes:
    return struct.pack("<d", x)


SPECIAL = [
    0.0,
    -0.0,
    5e-324,
    -5e-324,
    1e-300,
    1.0,
    -1.0,
    math.pi,
    6248.123456789,
    -6.0e11,
    1.7e308,
    -1.7e308,
    math.inf,
    -math.inf,
]


def test_limits_off_is_the_identity_bit_for_bit():
    rng = random.Random(1)
    values = (
        SPECIAL
        + [rng.uniform(-1e7, 1e7) for _ in range(500)]
        + [rng.gauss(0, 1) * 10 ** rng.randint(-30, 30) for _ in range(500)]
    )
    act = Actuators(NO_LIMITS)
    assert NO_LIMITS.ideal and not NO_LIMITS.rudder_dynamic and not NO_LIMITS.thrust_dynamic
    for T_c in values:
        for d_c in (values[0], values[7], T_c):
            T_u, T_r = act.actual(T_c, d_c)
            assert bits(T_u) == bits(T_c) and bits(T_r) == bits(d_c)
            out = act.outputs(T_c, d_c)
            assert bits(out.T_u) == bits(T_c) and bits(out.T_r) == bits(d_c)
            assert out.rudder_saturated == out.thrust_saturated == out.rudder_rate_limited == 0.0
            act.advance(T_c, d_c, 0.02)  # no state: nothing changes
    nan = float("nan")
    assert all(math.isnan(v) for v in act.actual(nan, nan))


def test_parameters_with_zero_meaning_off():
    assert limits_from_parameters() == NO_LIMITS
    lim = limits_from_parameters(math.radians(35), math.radians(3), 0.0, -0.5e6, 1e6, 0.0)
    assert lim == RUDDER


def test_validation():
    for bad in (
        dict(rudder_max=0.0),
        dict(rudder_rate=-1.0),
        dict(rudder_time_constant=-0.1),
        dict(rudder_time_constant=INF),
        dict(thrust_min=1.0, thrust_max=1.0),
        dict(rudder_max=float("nan")),
    ):
        with pytest.raises(ValueError):
            ActuatorLimits(**bad).validate()


def fine(x0, target, rate, tau, dt):
    """x' = clip((target - x)/tau, -rate, rate) by a tight RK45 (tau > 0: Lipschitz right-hand side)."""
    sol = solve_ivp(
        lambda t, x: [servo_rate(x[0], target, rate, tau)],
        (0.0, dt),
        [x0],
        rtol=1e-12,
        atol=1e-14,
        max_step=min(dt / 50, tau / 5),
    )
    return sol.y[0, -1]


@pytest.mark.parametrize("seed", range(40))
def test_advance_matches_a_fine_integration(seed):
    rng = random.Random(seed)
    x0 = rng.uniform(-0.6, 0.6)
    target = rng.uniform(-0.6, 0.6)
    rate = rng.choice([math.radians(3), math.radians(2.3), rng.uniform(0.01, 1.0), INF])
    tau = rng.choice([rng.uniform(0.05, 3.0), 0.5])
    dt = rng.choice([0.02, 0.05, rng.uniform(0.001, 40.0)])
    exact = servo_advance(x0, target, rate, tau, dt)
    assert exact == pytest.approx(fine(x0, target, rate, tau, dt), abs=1e-9)


@pytest.mark.parametrize("seed", range(40))
def test_pure_rate_limit_is_a_ramp_that_stops_at_the_target(seed):
    rng = random.Random(100 + seed)
    x0, target = rng.uniform(-0.6, 0.6), rng.uniform(-0.6, 0.6)
    rate, dt = rng.uniform(0.01, 0.2), rng.uniform(0.001, 30.0)
    x = servo_advance(x0, target, rate, 0.0, dt)
    t_arrive = abs(target - x0) / rate
    if dt >= t_arrive:
        assert x == target  # exactly: no chattering about the target
    else:
        assert x == pytest.approx(x0 + math.copysign(rate * dt, target - x0), abs=1e-15)
    # the limit of the first-order servo for tau -> 0
    assert servo_advance(x0, target, rate, 1e-9, dt) == pytest.approx(x, abs=1e-9)
    assert ramp_time(x0, target, rate, 0.0) == pytest.approx(t_arrive)


@pytest.mark.parametrize("seed", range(30))
def test_advance_composes_rate_bound_and_stays_between_start_and_target(seed):
    rng = random.Random(200 + seed)
    x0, target = rng.uniform(-0.6, 0.6), rng.uniform(-0.6, 0.6)
    rate = rng.choice([rng.uniform(0.01, 0.2), INF])
    tau = rng.choice([0.0, rng.uniform(0.05, 3.0)])
    if rate == INF and tau == 0.0:
        tau = 0.3
    dt1, dt2 = rng.uniform(0.0, 5.0), rng.uniform(0.0, 5.0)
    one = servo_advance(x0, target, rate, tau, dt1 + dt2)
    two = servo_advance(servo_advance(x0, target, rate, tau, dt1), target, rate, tau, dt2)
    assert one == pytest.approx(two, abs=1e-12)
    lo, hi = min(x0, target), max(x0, target)
    assert lo - 1e-15 <= one <= hi + 1e-15
    if rate < INF:
        assert abs(one - x0) <= rate * (dt1 + dt2) * (1 + 1e-12) + 1e-15


def test_rudder_channel_saturates_then_ramps():
    act = Actuators(RUDDER)
    assert RUDDER.rudder_dynamic and not RUDDER.thrust_dynamic
    out = act.outputs(3.61e6, -6248.0)  # the paper's t = 0 command of the sine
    assert out.T_u == 1.0e6 and out.thrust_saturated == 1.0 and out.thrust_deficit == pytest.approx(2.61e6)
    assert out.T_r == 0.0 and out.rudder_saturated == 1.0 and out.rudder_rate_limited == 1.0
    assert out.T_r_rate == pytest.approx(-math.radians(3))
    t, h = 0.0, 0.05
    angles = [act.rudder]
    while t < 20.0:
        act.advance(3.61e6, -6248.0, h)
        angles.append(act.rudder)
        t += h
    rates = np.diff(angles) / h
    assert np.all(np.abs(rates) <= math.radians(3) * (1 + 1e-12))
    assert act.rudder == -math.radians(35)  # ramp from 0 to -35 deg took 35/3 = 11.7 s, then it holds exactly
    assert act.outputs(0.0, -6248.0).rudder_rate_limited == 0.0
    assert act.outputs(-2e6, 0.1).T_u == -0.5e6


def test_thrust_lag_and_servo_are_first_order():
    lim = ActuatorLimits(thrust_min=-0.5e6, thrust_max=1e6, thrust_time_constant=2.0, rudder_time_constant=1.0)
    act = Actuators(lim)
    act.advance(4e5, 0.1, 2.0)
    assert act.thrust == pytest.approx(4e5 * (1 - math.exp(-1.0)), rel=1e-14)
    assert act.rudder == pytest.approx(0.1 * (1 - math.exp(-2.0)), rel=1e-14)
    assert act.outputs(4e5, 0.1).rudder_rate_limited == 0.0  # no rate limit configured


def test_initial_state_is_clipped_to_the_limits():
    act = Actuators(RUDDER, rudder0=1.0, thrust0=5e6)
    assert act.rudder == math.radians(35) and act.thrust == 1e6


def test_saturate():
    assert saturate(2.0, -1.0, 1.0) == 1.0 and saturate(-2.0, -1.0, 1.0) == -1.0 and saturate(0.5, -1.0, 1.0) == 0.5


def test_sensitivities_pass_through_an_unsaturated_static_channel_only():
    sens = (11.0, -12.0, 13.0, -14.0)
    assert Actuators().sensitivities(2e6, 1.0, sens) == sens  # the identity: the same floats
    static = Actuators(ActuatorLimits(rudder_max=0.5, thrust_min=-1e5, thrust_max=1e5))
    assert static.sensitivities(5e4, 0.2, sens) == sens
    assert static.sensitivities(2e5, 0.2, sens) == (0.0, 0.0, 0.0, -14.0)  # thrust saturated
    assert static.sensitivities(5e4, -0.7, sens) == (11.0, -12.0, 13.0, 0.0)  # rudder saturated
    # a dynamic channel outputs its state: no instantaneous dependence on the velocities
    assert Actuators(RUDDER).sensitivities(0.0, 0.0, sens) == (11.0, -12.0, 13.0, 0.0)
    lag = Actuators(ActuatorLimits(thrust_time_constant=5.0))
    assert lag.sensitivities(0.0, 0.0, sens) == (0.0, 0.0, 0.0, -14.0)


def _fine_gear(x, c0, slope, rate, lo, hi, dt, n=100_000):
    """The pure rate-limited gear after T(t) = sat(c0 + slope t) by n small steps that stop on the target."""
    h, d = dt / n, x
    for i in range(n):
        e = min(max(c0 + slope * (i + 0.5) * h, lo), hi) - d
        d += math.copysign(min(rate * h, abs(e)), e)
    return d


@pytest.mark.parametrize("seed", range(12))
def test_gear_motion_follows_a_moving_target(seed):
    """gear_motion's pieces and end angle against small steps: catching a target that moves slower than the gear,
    falling behind one that outruns it, a target that saturates or leaves saturation within the horizon."""
    from vesselpf.model.actuators import gear_motion

    rng = random.Random(seed)
    R, lo, hi = math.radians(3), -math.radians(35), math.radians(35)
    x = rng.uniform(lo, hi)
    c0 = rng.choice([x, rng.uniform(-0.8, 0.8)])
    slope = rng.choice([0.0, rng.uniform(-0.03, 0.03), rng.uniform(-0.2, 0.2)])
    dt = rng.uniform(0.1, 15.0)
    pieces, end = gear_motion(x, c0, slope, R, lo, hi, dt)
    assert sum(d for _, d in pieces) == pytest.approx(dt, rel=1e-12)
    assert all(abs(r) <= R for r, _ in pieces)
    assert end == pytest.approx(x + sum(r * d for r, d in pieces), abs=1e-12)
    assert end == pytest.approx(_fine_gear(x, c0, slope, R, lo, hi, dt), abs=2 * R * dt / 100_000 + 1e-12)


def test_held_command_pieces_are_the_ramp_of_before():
    """slope 0: one ramp at R to the held target (T_r_rate, T_r_ramp_time as servo_rate and ramp_time give them)."""
    lim = ActuatorLimits(rudder_max=math.radians(35), rudder_rate=math.radians(3))
    act = Actuators(lim, rudder0=0.1)
    out = act.outputs(0.0, -0.2)
    assert (out.T_r_rate, out.T_r_ramp_time) == (-lim.rudder_rate, ramp_time(0.1, -0.2, lim.rudder_rate, 0.0))
    assert (out.T_r_rate_2, out.T_r_ramp_time_2) == (0.0, 0.0)
    moving = act.outputs(0.0, 0.1, 0.01)  # on the target, which moves at 0.01 rad/s: the gear follows it
    assert moving.T_r_rate == 0.01 and moving.T_r_ramp_time == pytest.approx((lim.rudder_max - 0.1) / 0.01)
