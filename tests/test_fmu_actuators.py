"""VesselActuators FMU: identity with the start values (bit for bit), the law of model/actuators.py step by step,
a static channel's feedthrough, failures named."""

import math
import random
import struct

import pytest

from vesselpf.model.actuators import ActuatorLimits, Actuators, command_slope
from vesselpf.model.sampled_motion import SampleMemory, previous

OUT = ["T_u", "T_r", "T_r_rate", "T_r_ramp_time", "rudder_saturated", "rudder_rate_limited", "thrust_saturated"]
LIMITS = {"rudder_max": math.radians(35), "rudder_rate": math.radians(3), "thrust_min": -0.5e6, "thrust_max": 1e6}


def bits(x: float) -> bytes:
    return struct.pack("<d", x)


def test_start_values_are_the_identity_bit_for_bit(built_fmus, open_fmu):
    fmu = open_fmu(built_fmus["actuators"])
    fmu.initialize()
    rng = random.Random(2)
    for k in range(200):
        cmd = (rng.uniform(-1e7, 1e7), rng.gauss(0, 1) * 10 ** rng.randint(-20, 4))
        fmu.set(T_u_cmd=cmd[0], T_r_cmd=cmd[1])
        T_u, T_r, rate, ramp, *flags = fmu.get(*OUT)
        assert bits(T_u) == bits(cmd[0]) and bits(T_r) == bits(cmd[1]), k
        assert rate == ramp == 0.0 and flags == [0.0, 0.0, 0.0]
        assert fmu.step(0.02) == 0
    assert fmu.errors() == []


@pytest.mark.parametrize("extrapolation", [0, 1])
def test_the_fmu_is_the_law_step_by_step(built_fmus, open_fmu, extrapolation):
    """A rate-limited rudder, a thrust lag: the outputs after each step are those of model/actuators.py, with the
    rudder command held (command_extrapolation = 0) or extrapolated at the slope of its last two samples (1)."""
    fmu = open_fmu(built_fmus["actuators"])
    params = dict(LIMITS, thrust_time_constant=4.0, rudder0=0.1)
    fmu.initialize(command_extrapolation=extrapolation, **params)
    law = Actuators(ActuatorLimits(**{k: v for k, v in params.items() if k != "rudder0"}), rudder0=0.1)
    rng, memory, h = random.Random(5), SampleMemory(), 0.05
    for k in range(300):
        T_c, d_c = rng.uniform(-2e6, 3e6), rng.choice([-6248.0, 0.3, -0.1, 0.1 + 0.01 * k, rng.uniform(-1, 1)])
        fmu.set(T_u_cmd=T_c, T_r_cmd=d_c)
        memory, before = previous(memory, fmu.time, d_c)  # the time the FMU is stepped from
        slope = command_slope(law.limits, before, fmu.time, d_c) if extrapolation else 0.0
        expected = law.outputs(T_c, d_c, slope)
        assert fmu.get(*OUT) == [getattr(expected, n) for n in OUT], k
        assert fmu.step(h) == 0
        law.advance(T_c, d_c, h, slope)
    assert fmu.errors() == []


def test_a_dynamic_rudder_outputs_its_state_and_a_static_thrust_feeds_through(built_fmus, open_fmu):
    fmu = open_fmu(built_fmus["actuators"])
    fmu.initialize(**LIMITS)
    fmu.set(T_u_cmd=3.6e6, T_r_cmd=-6248.0)  # the paper's first command on the sine
    T_u, T_r, rate, ramp, r_sat, r_lim, t_sat = fmu.get(*OUT)
    assert T_u == 1e6 and t_sat == 1.0  # saturated at once: no state
    assert T_r == 0.0 and rate == -math.radians(3) and r_sat == 1.0 and r_lim == 1.0  # the gear starts to turn
    assert abs(ramp - 35.0 / 3.0) < 1e-12  # it reaches the stop in 35 deg / (3 deg/s): the plant's ramp over its steps
    assert fmu.step(1.0) == 0
    assert fmu.get("T_r")[0] == -math.radians(3)  # one second at 3 deg/s
    for _ in range(11):
        assert fmu.step(1.0) == 0
    assert fmu.get("T_r", "T_r_rate", "rudder_rate_limited") == [-math.radians(35), 0.0, 0.0]  # on the stop


def test_bad_parameter_is_named(built_fmus, open_fmu):
    fmu = open_fmu(built_fmus["actuators"])
    fmu.initialize(rudder_rate=-1.0)
    assert fmu.step(0.1) == 2
    errors = fmu.errors()
    assert len(errors) == 1 and "rudder_rate = -1.0" in errors[0]


def test_the_sensitivities_are_passed_on_as_the_law_says(built_fmus, open_fmu):
    """Identity: the controller's sensitivities bit for bit; with the case's limits the thrust's pass while its
    command is inside the range and the rate-limited rudder's are 0."""
    names = ["dT_u_du_r", "dT_u_dv_r", "dT_u_dr", "dT_r_dr"]
    sens = {f"{n}_cmd": v for n, v in zip(names, (3.1e5, -2.2e4, 1.7e6, -41.0))}
    fmu = open_fmu(built_fmus["actuators"])
    fmu.initialize()
    fmu.set(T_u_cmd=5e6, T_r_cmd=-6248.0, **sens)
    assert [bits(v) for v in fmu.get(*names)] == [bits(v) for v in sens.values()]
    limited = open_fmu(built_fmus["actuators"])
    limited.initialize(**LIMITS)
    limited.set(T_u_cmd=5e5, T_r_cmd=0.01, **sens)
    assert limited.get(*names) == [3.1e5, -2.2e4, 1.7e6, 0.0]
    limited.set(T_u_cmd=5e6)  # saturated: the thrust no longer follows the velocities
    assert limited.get(*names) == [0.0, 0.0, 0.0, 0.0]
    assert fmu.errors() == [] and limited.errors() == []
