"""VesselPlant FMU against the core: standalone run, doStep == vessel.integrate(plant_rhs), bad inputs, FMU state."""

import math

import numpy as np
import pytest
from fmpy import simulate_fmu

from vesselpf.model.hull import SUPPLY_VESSEL, Vessel
from vesselpf.model.integrate import integrate
from vesselpf.model.plant import (
    RUDDER_RAMP,
    SENSITIVITIES,
    expanded_commands,
    feedback_rate,
    generalized_force,
    held_rhs,
    plant_rhs,
)

STATE = ["x", "y", "psi", "u_r", "v_r", "r"]


def test_standalone_defaults_accelerate_ahead(built_fmus):
    res = simulate_fmu(str(built_fmus["plant"]), stop_time=100.0, output_interval=1.0)
    assert res["time"][-1] == pytest.approx(100.0)
    assert np.all(np.diff(res["u_r"]) > 0) and np.all(np.diff(res["x"][1:]) > 0)
    assert res["u_r"][-1] > 3.0 and np.all(res["y"] == 0) and np.all(res["psi"] == 0)


def test_do_step_reproduces_the_core(built_fmus, open_fmu):
    fmu = open_fmu(built_fmus["plant"])
    start = dict(x0=10.0, y0=-3.0, psi0=0.4, u0=2.0, v0=-0.1, r0=0.002, max_substep=0.03)
    fmu.initialize(**start)
    inputs = dict(T_u=3e5, T_r=0.05, V_x=-0.4, V_y=1.0)
    fmu.set(**inputs)
    state = tuple(start[k] for k in ("x0", "y0", "psi0", "u0", "v0", "r0"))
    assert fmu.get(*STATE) == list(state)
    force = generalized_force(SUPPLY_VESSEL, inputs["T_u"], inputs["T_r"])
    for h in (0.1, 0.5, 0.02):
        assert fmu.step(h) == 0
        state = integrate(lambda s: plant_rhs(SUPPLY_VESSEL, s, force, (-0.4, 1.0)), state, h, 0.03)
        assert fmu.get(*STATE) == list(state)  # the same code on the same doubles: bit for bit
    assert fmu.errors() == []


def test_hull_parameters_are_used(built_fmus, open_fmu):
    hull = Vessel(m11=5e6, d11=2e5, m33=3e9)
    fmu = open_fmu(built_fmus["plant"])
    fmu.initialize(m11=5e6, d11=2e5, m33=3e9, u0=1.0)
    fmu.set(T_u=1e5, T_r=0.1)
    assert fmu.step(1.0) == 0
    want = integrate(
        lambda s: plant_rhs(hull, s, generalized_force(hull, 1e5, 0.1), (0.0, 0.0)), (0, 0, 0, 1.0, 0, 0), 1.0, 0.1
    )
    assert fmu.get(*STATE) == list(want)  # max_substep 0.1 by default


def test_expanded_commands_within_the_step(built_fmus, open_fmu):
    """With the command sensitivities connected the plant steps held_rhs (commands expanded in its velocities),
    with RK4 substeps short enough for the feedback they add (2.5 / feedback_rate)."""
    fmu = open_fmu(built_fmus["plant"])
    start = dict(x0=10.0, y0=-3.0, psi0=0.4, u0=2.0, v0=-0.1, r0=0.002)
    fmu.initialize(**start)
    sens = dict(dT_u_du_r=-6.3e5, dT_u_dv_r=-1e4, dT_u_dr=2e5, dT_r_dr=-4000.0)
    inputs = dict(T_u=3e5, T_r=0.05, V_x=-0.4, V_y=1.0, **sens)
    fmu.set(**inputs)
    state = tuple(start[k] for k in ("x0", "y0", "psi0", "u0", "v0", "r0"))
    k = tuple(sens[n] for n in SENSITIVITIES)
    substep = min(0.05, 2.5 / feedback_rate(SUPPLY_VESSEL, k))
    assert substep < 0.05
    for h in (0.5, 0.02):
        assert fmu.step(h) == 0
        state = integrate(held_rhs(SUPPLY_VESSEL, 3e5, 0.05, (-0.4, 1.0), k, state), state, h, substep)
        assert fmu.get(*STATE) == list(state)
    assert fmu.errors() == []


def _ramped_reference(state, thrust, rudder, pieces, current, dt, substep=1e-3):
    """The plant over ``dt`` with the rudder angle moving by (rate, duration) ``pieces``, then held: fine RK4 of
    plant_rhs on each smooth piece (independent of plant.plant_step)."""

    def piece(s, rudder0, rate, duration):
        def rhs(z):
            force = generalized_force(SUPPLY_VESSEL, thrust, rudder0 + rate * z[6])
            return (*plant_rhs(SUPPLY_VESSEL, z[:6], force, current), 1.0)

        return integrate(rhs, (*s, 0.0), duration, substep)[:6] if duration > 0 else s

    t, angle = 0.0, rudder
    for rate, duration in pieces:
        duration = min(duration, dt - t)
        state, angle, t = piece(state, angle, rate, duration), angle + rate * duration, t + duration
    return piece(state, angle, 0.0, dt - t)


RATE = -math.radians(3)


@pytest.mark.parametrize(
    "ramp", [(RATE, 0.3, 0.0, 0.0), (RATE, 2.0, 0.0, 0.0), (RATE, 0.3, 0.01, 0.4), (RATE, 0.3, 0.01, 5.0)]
)
def test_the_rudder_ramps_within_the_step(built_fmus, open_fmu, ramp):
    """T_r_rate, T_r_ramp_time, T_r_rate_2, T_r_ramp_time_2 (a rate-limited steering gear): the rudder angle moves at
    the first rate for the first time within the step (shorter or longer than the step), then at the second, then
    stays; the next step starts from the new T_r."""
    fmu = open_fmu(built_fmus["plant"])
    start = dict(x0=10.0, y0=-3.0, psi0=0.4, u0=2.0, v0=-0.1, r0=0.002, max_substep=0.05)
    fmu.initialize(**start)
    fmu.set(T_u=3e5, T_r=0.05, V_x=-0.4, V_y=1.0, **dict(zip(RUDDER_RAMP, ramp)))
    state = tuple(start[k] for k in ("x0", "y0", "psi0", "u0", "v0", "r0"))
    assert fmu.step(1.0) == 0
    want = _ramped_reference(state, 3e5, 0.05, [ramp[:2], ramp[2:]], (-0.4, 1.0), 1.0)
    assert fmu.get(*STATE) == pytest.approx(want, rel=1e-9, abs=1e-9)
    held = integrate(held_rhs(SUPPLY_VESSEL, 3e5, 0.05, (-0.4, 1.0)), state, 1.0, 0.05)
    assert abs(fmu.get("r")[0] - held[5]) > 1e-6  # the ramp changes the step (it is not the hold)
    assert fmu.errors() == []


def test_held_rhs_is_plant_rhs_bit_for_bit():
    """held_rhs is the composition plant_rhs(generalized_force(expanded_commands)) with the calls removed."""
    rng = np.random.default_rng(3)
    for i in range(2000):
        s = tuple(rng.uniform(-3, 3, 6) * (1000, 1000, 1, 1, 1, 1))
        s0 = tuple(rng.uniform(-3, 3, 6))
        thrust, rudder, cur = rng.uniform(-1e7, 1e7), rng.uniform(-100, 100), tuple(rng.uniform(-1, 1, 2))
        sens = tuple(rng.uniform(-1e6, 1e6, 3)) + (rng.uniform(-3e3, 0),) if i % 2 else None
        commands = expanded_commands(thrust, rudder, sens, s, s0) if sens else (thrust, rudder)
        want = plant_rhs(SUPPLY_VESSEL, s, generalized_force(SUPPLY_VESSEL, *commands), cur)
        assert held_rhs(SUPPLY_VESSEL, thrust, rudder, cur, sens, s0)(s) == want


def _assert_one_error(fmu, *words):
    errors = fmu.errors()
    assert len(errors) == 1, errors
    for w in words:
        assert w in errors[0], (w, errors[0])
    assert not any("Traceback" in m or "Fatal" in m for _, m in fmu.messages)


@pytest.mark.parametrize("name,value", [("T_u", math.nan), ("T_r", math.inf), ("V_y", -math.inf)])
def test_bad_input_discards_the_step_and_keeps_outputs(built_fmus, open_fmu, name, value):
    fmu = open_fmu(built_fmus["plant"])
    fmu.initialize()
    assert fmu.step(1.0) == 0
    good = fmu.get(*STATE)
    fmu.set(**{name: value})
    assert fmu.step(1.0) == 2 and fmu.step(0.5) == 2  # fmi2Discard, twice, one message
    assert fmu.get(*STATE) == good
    _assert_one_error(fmu, name, repr(value))
    fmu.set(**{name: 0.0})
    assert fmu.step(1.0) == 0 and fmu.get("x")[0] > good[0]


@pytest.mark.parametrize(
    "params,words",
    [
        ({"m11": math.nan}, ["m11", "nan"]),
        ({"m11": -1.0}, ["m11", "-1.0"]),
        ({"m22": 1e7, "m33": 1.0, "m23": -3.63e7, "m32": -3.63e7}, ["m22", "m33", "not positive definite"]),
        ({"x0": math.inf}, ["x0", "inf"]),
        ({"max_substep": 0.0}, ["max_substep", "0.0"]),
    ],
)
def test_bad_parameters(built_fmus, open_fmu, params, words):
    fmu = open_fmu(built_fmus["plant"])
    fmu.initialize(**params)
    assert fmu.step(0.1) == 2 and fmu.step(0.1) == 2
    values = fmu.get(*STATE)
    assert all(math.isfinite(v) for v in values)
    _assert_one_error(fmu, *words)


def test_blow_up_is_discarded_with_the_state_named(built_fmus, open_fmu):
    """A huge step of a stiff hull overflows the RK4 state: discard (a smaller step may help), outputs kept."""
    fmu = open_fmu(built_fmus["plant"])
    fmu.initialize(d11=1e12, max_substep=10.0, u0=1.0)
    good = fmu.get(*STATE)
    assert fmu.step(1e3) == 2
    assert fmu.get(*STATE) == good
    _assert_one_error(fmu, "not finite", "smaller step")


def test_fmu_state_save_restore_and_serialize(built_fmus, open_fmu):
    fmu = open_fmu(built_fmus["plant"])
    fmu.initialize(u0=3.0)
    fmu.set(T_u=2e5, T_r=0.1)
    for _ in range(5):
        assert fmu.step(0.2) == 0
    saved = fmu.fmu.getFMUstate()
    blob = fmu.fmu.serializeFMUstate(saved)
    first = []
    for _ in range(5):
        assert fmu.step(0.2) == 0
        first.append(fmu.get(*STATE))
    fmu.set(T_u=-1e6)  # restoring must also restore the inputs
    for state in (saved, fmu.fmu.deSerializeFMUstate(blob)):
        fmu.fmu.setFMUstate(state)
        fmu.time = 1.0
        again = []
        for _ in range(5):
            assert fmu.step(0.2) == 0
            again.append(fmu.get(*STATE))
        assert again == first
    fmu.fmu.freeFMUstate(saved)
