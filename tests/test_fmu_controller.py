"""GuidanceController FMU against Controller.evaluate / theta_rate; ModelStructure by perturbation; failures; state."""

import math

import numpy as np
import pytest
from fmpy import simulate_fmu

from vesselpf.model.control import ControlError, Controller, ControllerGains, output_items
from vesselpf.model.hull import SUPPLY_VESSEL
from vesselpf.model.observer import CurrentEstimate
from vesselpf.model.paths import make_path
from vesselpf.model.plant import SENSITIVITIES as SENSITIVITY_NAMES
from vesselpf.model.sampled_motion import SampleMemory, remember

MEAS = ["x", "y", "psi", "u_r", "v_r", "r"]
EST = ["Vx_hat", "Vy_hat", "dVx_hat", "dVy_hat", "ddVx_known", "ddVy_known"]
GENERIC = dict(
    x=12.0,
    y=190.0,
    psi=1.3,
    u_r=3.0,
    v_r=0.3,
    r=0.01,
    Vx_hat=-0.2,
    Vy_hat=0.5,
    dVx_hat=0.01,
    dVy_hat=-0.02,
    ddVx_known=0.003,
    ddVy_known=0.004,
)
#: the core raises ControlError('C_r') here (searched once with the core; checked in the test)
C_R_NEGATIVE = dict(x=-495.3, y=443.3, psi=2.3, u_r=9.7, v_r=-0.7, r=0.9, Vx_hat=3.4, Vy_hat=-2.2)


def core_outputs(ctrl, theta, inputs):
    """The core's value of every output the FMU declares (model names are the FMU's variable names)."""
    est = CurrentEstimate(*(inputs[n] for n in EST))
    meas = tuple(inputs[n] for n in MEAS)
    return dict(output_items(ctrl.evaluate(theta, meas, est))) | ctrl.sensitivities(meas)._asdict()


def test_standalone_defaults(built_fmus):
    res = simulate_fmu(str(built_fmus["controller"]), stop_time=100.0, output_interval=0.5)
    for name in res.dtype.names:
        assert np.all(np.isfinite(res[name])), name
    assert np.all(np.diff(res["theta"]) > 0)


@pytest.mark.parametrize(
    "path,params",
    [(1, {}), (1, dict(sine_amplitude=100.0, sine_half_wavelength=500.0)), (2, dict(mu=500.0, k_delta=2.0))],
)
def test_reproduces_the_core(built_fmus, open_fmu, path, params):
    fmu = open_fmu(built_fmus["controller"])
    fmu.initialize(path=path, theta0=150.0, max_substep=0.05, **params, **GENERIC)
    sine = {k[5:]: v for k, v in params.items() if k.startswith("sine_")}
    gains = ControllerGains(**{k: v for k, v in params.items() if not k.startswith("sine_")})
    ctrl = Controller(SUPPLY_VESSEL, make_path(path, **sine), gains)
    names = [n for n in fmu.outputs() if n != "theta"]
    theta, inputs, memory, t = 150.0, dict(GENERIC), SampleMemory(), 0.0
    for h, new in ((0.02, {}), (0.3, dict(x=12.2, r=0.02)), (0.1, dict(Vy_hat=0.6, u_r=4.9))):
        inputs.update(new)
        fmu.set(**new)
        want = core_outputs(ctrl, theta, inputs)
        assert fmu.get(*names) == [want[n] for n in names]
        assert fmu.get("theta") == [theta]
        assert fmu.step(h) == 0
        meas = tuple(inputs[n] for n in MEAS)
        memory, trend = remember(memory, t, meas)  # predict_pose = 2: the trend from the second step on
        theta = ctrl.advance_theta(theta, meas, inputs["Vx_hat"], inputs["Vy_hat"], h, 0.05, True, trend)
        t += h
    assert fmu.get("theta") == [theta]
    assert fmu.errors() == []


def test_output_dependencies_match_the_control_law(built_fmus, open_fmu):
    """Perturb each input: exactly the outputs whose declared dependencies list it change (lazy feedthrough)."""
    fmu = open_fmu(built_fmus["controller"])
    fmu.initialize(theta0=150.0, **GENERIC)
    declared = {u.variable.name: {d.name for d in u.dependencies} for u in fmu.model_description.outputs}
    outputs = list(declared)
    ref = dict(zip(outputs, fmu.get(*outputs)))
    for name in MEAS + EST:
        fmu.set(**{name: GENERIC[name] * 1.01 + 1e-3})
        now = dict(zip(outputs, fmu.get(*outputs)))
        changed = {k for k in outputs if abs(now[k] - ref[k]) > 1e-9 * (abs(ref[k]) + 1e-6)}
        assert changed == {k for k, deps in declared.items() if name in deps}, name
        fmu.set(**{name: GENERIC[name]})
    assert declared["theta"] == set() and declared["x_path"] == set()


def _one_error(fmu, *words):
    errors = fmu.errors()
    assert len(errors) == 1, errors
    assert all(w in errors[0] for w in words), (words, errors[0])
    assert not any("Traceback" in m or "Fatal" in m for _, m in fmu.messages)


@pytest.mark.parametrize(
    "bad,words",
    [
        (dict(Vy_hat=10.0), ["VN_hat", "g (COG-eq:psidgl) is undefined"]),
        (C_R_NEGATIVE, ["C_r = -", "Condition 1"]),
        (dict(r=math.nan), ["input r = nan"]),
        (dict(ddVy_known=math.inf), ["input ddVy_known = inf"]),
    ],
)
def test_undefined_law_keeps_last_outputs_and_discards(built_fmus, open_fmu, bad, words):
    if "C_r" in words[0]:
        ctrl = Controller(SUPPLY_VESSEL, make_path(1), ControllerGains())
        with pytest.raises(ControlError) as err:
            core_outputs(ctrl, 0.0, dict(GENERIC, **bad))
        assert err.value.variable == "C_r"
    fmu = open_fmu(built_fmus["controller"])
    fmu.initialize(**GENERIC)
    outputs = fmu.outputs()
    assert fmu.step(0.1) == 0
    good = fmu.get(*outputs)
    fmu.set(**bad)
    assert fmu.get(*outputs) == good
    assert fmu.step(0.1) == 2 and fmu.step(0.1) == 2
    assert fmu.get(*outputs) == good
    _one_error(fmu, *words)
    fmu.set(**GENERIC)
    assert fmu.step(0.1) == 0 and fmu.get("theta")[0] > good[outputs.index("theta")]


@pytest.mark.parametrize(
    "params,words",
    [
        (dict(k1=0.0), ["k1 = 0.0"]),
        (dict(mu=math.nan), ["mu = nan"]),
        (dict(path=3), ["path code 3"]),
        (dict(m33=-1.0), ["m33 = -1.0"]),
        (dict(max_substep=-0.1), ["max_substep = -0.1"]),
        (dict(sine_half_wavelength=0.0), ["half_wavelength=0.0"]),
    ],
)
def test_bad_parameters(built_fmus, open_fmu, params, words):
    fmu = open_fmu(built_fmus["controller"])
    fmu.initialize(**params)
    assert fmu.step(0.1) == 2
    assert all(math.isfinite(v) for v in fmu.get(*fmu.outputs()))
    _one_error(fmu, "cannot initialize", *words)


def test_fmu_state_includes_theta_and_cache(built_fmus, open_fmu):
    fmu = open_fmu(built_fmus["controller"])
    fmu.initialize(theta0=20.0, **GENERIC)
    outputs = fmu.outputs()
    for _ in range(3):
        assert fmu.step(0.5) == 0
    saved, t = fmu.fmu.getFMUstate(), fmu.time
    blob = fmu.fmu.serializeFMUstate(saved)
    first = [fmu.get(*outputs)]
    for _ in range(3):
        assert fmu.step(0.5) == 0
        first.append(fmu.get(*outputs))
    fmu.set(x=500.0)
    for state in (saved, fmu.fmu.deSerializeFMUstate(blob)):
        fmu.fmu.setFMUstate(state)
        fmu.time = t  # the next doStep starts at the state's time (the trend of predict_pose = 2 depends on it)
        again = [fmu.get(*outputs)]
        for _ in range(3):
            assert fmu.step(0.5) == 0
            again.append(fmu.get(*outputs))
        assert again == first


def test_transfer_delay_predicts_stale_inputs(built_fmus, open_fmu):
    """Driven as libcosim drives it (step, read the outputs, then set the new inputs): with transfer_delay the
    outputs read after a step are the law at the measurement carried forward over the delay under the commands
    read before the step; with fresh inputs (vesselpf's master) nothing is predicted."""
    h = 0.1
    fmu = open_fmu(built_fmus["controller"])
    fmu.initialize(theta0=150.0, transfer_delay=h, **GENERIC)
    ctrl = Controller(SUPPLY_VESSEL, make_path(1), ControllerGains())
    meas = tuple(GENERIC[n] for n in MEAS)
    fresh = core_outputs(ctrl, 150.0, GENERIC)
    names = ["T_u", "T_r", *SENSITIVITY_NAMES]
    assert fmu.get(*names) == [fresh[n] for n in names]  # inputs set at this communication point: no prediction
    assert fmu.step(h) == 0
    theta = ctrl.advance_theta(150.0, meas, GENERIC["Vx_hat"], GENERIC["Vy_hat"], h, 0.5)
    sens = tuple(fresh[n] for n in SENSITIVITY_NAMES)
    moved = ctrl.predict_measurement(meas, GENERIC["Vx_hat"], GENERIC["Vy_hat"], fresh["T_u"], fresh["T_r"], sens, h)
    want = core_outputs(ctrl, theta, dict(GENERIC, **dict(zip(MEAS, moved))))
    got = fmu.get(*names, "x_bp", "y_bp")
    assert got == [want[n] for n in [*names, "x_bp", "y_bp"]]
    assert moved[0] != meas[0] and moved[2] != meas[2]
    fmu.set(x=GENERIC["x"])  # the host sets the inputs: fresh again, no prediction
    assert fmu.get("x_bp") == [core_outputs(ctrl, theta, GENERIC)["x_bp"]]
