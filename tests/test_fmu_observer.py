"""CurrentObserver FMU against the core: eq:estim start, doStep == integrate(observer_rhs), rates == estimate."""

import math

import numpy as np
import pytest
from fmpy import simulate_fmu

from vesselpf.model.integrate import integrate
from vesselpf.model.observer import (
    ObserverGains,
    carried_pose,
    estimate,
    initial_state,
    observer_rhs,
    predicted_step,
)

STATE = ["x_hat", "y_hat", "Vx_hat", "Vy_hat"]
RATES = ["dx_hat", "dy_hat", "dVx_hat", "dVy_hat", "ddVx_known", "ddVy_known"]
INPUTS = ["x", "y", "psi", "u_r", "v_r"]


def test_standalone_defaults(built_fmus):
    res = simulate_fmu(str(built_fmus["observer"]), stop_time=100.0, output_interval=0.5)
    for name in STATE + RATES:
        assert np.all(np.isfinite(res[name])), name
    # default: fixed position with 1 m/s through the water -> a current of -1 m/s explains it
    assert res["Vx_hat"][-1] == pytest.approx(-1.0, abs=1e-3) and abs(res["Vy_hat"][-1]) < 1e-9


@pytest.mark.parametrize("predict", [0, 1])
def test_reproduces_the_core(built_fmus, open_fmu, predict):
    """doStep is RK4 with the inputs held (predict_pose = 0) or observer.predicted_step (1)."""
    gains = ObserverGains(kx1=0.8, ky1=1.2, kx2=0.2, ky2=0.05)
    fmu = open_fmu(built_fmus["observer"])
    meas = dict(x=12.0, y=190.0, psi=1.2, u_r=4.0, v_r=-0.3)
    fmu.initialize(kx1=0.8, ky1=1.2, kx2=0.2, ky2=0.05, predict_pose=predict, r=0.03, **meas)
    state = initial_state(12.0, 190.0)
    assert fmu.get(*STATE) == list(state)
    for h, new in ((0.02, dict(x=12.5)), (0.5, dict(y=191.0, psi=1.1)), (0.013, dict(u_r=4.2, v_r=0.1))):
        meas.update(new)
        fmu.set(**new)
        want = estimate(gains, state, *(meas[n] for n in INPUTS))
        assert fmu.get(*RATES) == [
            want.dx_hat,
            want.dy_hat,
            want.dVx_hat,
            want.dVy_hat,
            want.ddVx_known,
            want.ddVy_known,
        ]
        assert fmu.step(h) == 0
        if predict:
            state = predicted_step(gains, state, *(meas[n] for n in INPUTS), 0.03, h)
        else:
            state = integrate(lambda s: observer_rhs(gains, s, *(meas[n] for n in INPUTS)), state, h, 0.01)
        assert fmu.get(*STATE) == list(state)
    assert fmu.errors() == []


def test_rates_depend_on_declared_inputs_only(built_fmus, open_fmu):
    """Perturb each input: exactly the outputs whose ModelStructure dependencies list it change."""
    fmu = open_fmu(built_fmus["observer"])
    base = dict(x=12.0, y=190.0, psi=1.2, u_r=4.0, v_r=-0.3)
    fmu.initialize(**base)
    assert fmu.step(0.7) == 0
    declared = {u.variable.name: {d.name for d in u.dependencies} for u in fmu.model_description.outputs}
    ref = dict(zip(STATE + RATES, fmu.get(*STATE + RATES)))
    for name in INPUTS:
        fmu.set(**{name: base[name] + 0.1})
        now = dict(zip(STATE + RATES, fmu.get(*STATE + RATES)))
        changed = {k for k in now if now[k] != ref[k]}
        assert changed == {k for k, deps in declared.items() if name in deps}, name
        fmu.set(**{name: base[name]})


@pytest.mark.parametrize("name,value", [("psi", math.nan), ("x", math.inf)])
def test_bad_input(built_fmus, open_fmu, name, value):
    fmu = open_fmu(built_fmus["observer"])
    fmu.initialize()
    assert fmu.step(0.5) == 0
    good = fmu.get(*STATE + RATES)
    fmu.set(**{name: value})
    assert fmu.get(*STATE + RATES) == good
    assert fmu.step(0.5) == 2 and fmu.step(0.5) == 2
    assert fmu.get(*STATE + RATES) == good
    errors = fmu.errors()
    assert len(errors) == 1 and f"{name} = {value!r}" in errors[0]
    assert not any("Traceback" in m or "Fatal" in m for _, m in fmu.messages)


@pytest.mark.parametrize(
    "params,words",
    [({"kx1": 0.0}, ["kx1", "0.0"]), ({"ky2": math.nan}, ["ky2", "nan"]), ({"x": math.nan}, ["input x", "nan"])],
)
def test_bad_initialization(built_fmus, open_fmu, params, words):
    fmu = open_fmu(built_fmus["observer"])
    fmu.initialize(**params)
    values = fmu.get(*STATE + RATES)
    assert fmu.step(0.1) == 2
    assert all(math.isfinite(v) for v in values + fmu.get(*STATE + RATES))
    errors = fmu.errors()
    assert len(errors) == 1 and all(w in errors[0] for w in words), errors


def test_fmu_state(built_fmus, open_fmu):
    fmu = open_fmu(built_fmus["observer"])
    fmu.initialize(x=5.0, u_r=3.0, psi=0.3)
    assert fmu.step(0.4) == 0
    saved, t = fmu.fmu.serializeFMUstate(fmu.fmu.getFMUstate()), fmu.time
    fmu.set(x=6.0)
    first = [fmu.get(*STATE + RATES)] + [fmu.get(*STATE + RATES) for _ in range(3) if fmu.step(0.4) == 0]
    fmu.set(x=-100.0)
    fmu.fmu.setFMUstate(fmu.fmu.deSerializeFMUstate(saved))
    fmu.time = t  # the next doStep starts at the state's time (the trend of predict_pose = 2 depends on it)
    fmu.set(x=6.0)
    again = [fmu.get(*STATE + RATES)] + [fmu.get(*STATE + RATES) for _ in range(3) if fmu.step(0.4) == 0]
    assert len(first) == 4 and again == first


def test_transfer_delay_carries_stale_inputs_forward(built_fmus, open_fmu):
    """Read after a step and before the host sets the new inputs (libcosim, ecos), the rates use the measured pose
    carried forward over transfer_delay by the kinematics; right after the inputs are set, the inputs themselves."""
    gains, h = ObserverGains(), 0.2
    meas = dict(x=12.0, y=190.0, psi=1.2, u_r=4.0, v_r=-0.3)
    fmu = open_fmu(built_fmus["observer"])
    fmu.initialize(transfer_delay=h, r=0.03, **meas)
    assert fmu.step(h) == 0
    state = predicted_step(gains, initial_state(12.0, 190.0), *meas.values(), 0.03, h)
    assert fmu.get(*STATE) == list(state)
    pose = carried_pose(*meas.values(), 0.03, state[2], state[3], h)
    want = estimate(gains, state, *pose, meas["u_r"], meas["v_r"])
    assert fmu.get("dVx_hat", "ddVy_known") == [want.dVx_hat, want.ddVy_known]
    fmu.set(x=12.0)
    now = estimate(gains, state, *meas.values())
    assert fmu.get("dVx_hat", "ddVy_known") == [now.dVx_hat, now.ddVy_known]


@pytest.mark.parametrize(
    "key,name,bad",
    [("observer", "predict_pose", 3), ("controller", "predict_pose", -1), ("actuators", "command_extrapolation", 2)],
)
def test_a_mode_outside_its_choices_is_named(built_fmus, open_fmu, key, name, bad):
    """predict_pose (0, 1, 2) and command_extrapolation (0, 1): another value refuses to step, naming it."""
    fmu = open_fmu(built_fmus[key])
    fmu.initialize(**{name: bad})
    assert fmu.step(0.1) == 2
    errors = fmu.errors()
    assert len(errors) == 1 and f"{name} = {bad}" in errors[0] and "must be 0" in errors[0], errors
