"""Error-controlled macro steps (master/stepping.py, master/adaptive.py): the error estimate on synthetic signals,
step rejection with FMU-state rollback, refused steps retried, the output grid, and the built-in cases' default."""

from __future__ import annotations

import math
import shutil
from pathlib import Path

import numpy as np
import pytest
from helpers.master_fmus import BODIES, build_fmu, write_ssd

from vesselpf.master import Simulation, SimulationError, StepControl
from vesselpf.master.stepping import HoldError, StepLog, output_times

OUT, IN = "output", "input"

# y = u; doStep refuses (fmi2Discard) any step longer than max_dt
BODIES["picky"] = (
    """
        self.u = 0.0
        self.max_dt = 0.05
        self.register_variable(Real("max_dt", causality=Fmi2Causality.parameter,
                                    variability=Fmi2Variability.fixed))
        self.register_variable(Real("u", causality=Fmi2Causality.input))
        self.register_variable(Real("y", causality=Fmi2Causality.output, getter=lambda: self.u))

    def do_step(self, t, dt):
        return dt <= self.max_dt
""",
    {"y": "u"},
)


# x' = u like the integrator, plus 1e-12 times the number of doStep calls so far: a call count its FMU state does not
# hold, so a step repeated after a rollback does not give the same x
_INTEGRATOR, _INTEGRATOR_OUTPUTS = BODIES["integrator"]
_EULER = "        self.x += dt * self.u\n"
assert _INTEGRATOR.count(_EULER) == 1
BODIES["drifting"] = (
    _INTEGRATOR.replace(
        _EULER,
        '        self.__dict__["calls"] = self.__dict__.get("calls", 0) + 1\n'
        '        self.x += dt * self.u + 1e-12 * self.__dict__["calls"]\n',
    ),
    _INTEGRATOR_OUTPUTS,
)


# -- the rules, on synthetic signals ------------------------------------------------------------------------------
def test_hold_error_is_the_largest_scaled_change():
    control = StepControl(tolerance=1e-2, relative_tolerance=1e-3)
    e = HoldError(control, ["a.u", "b.u", "c.u"], [1.0, 100.0, 1.0])
    # changes 0.01 (atol 0.01 + 1e-3 * 1), 0.5 (atol 1 + 1e-3 * 10), 0 -> a: 0.01 / 0.011, b: 0.5 / 1.01
    err, at = e([1.0, 10.0, 5.0], [0.99, 9.5, 5.0])
    assert at == 0 and err == pytest.approx(0.01 / 0.011)
    err, at = e([1.0, 10.0, 5.0], [1.0, 12.0, 5.0])
    assert at == 1 and err == pytest.approx(2.0 / (1.0 + 1e-3 * 12.0))
    assert e([0.0, 0.0, 0.0], [0.0, 0.0, 0.0]) == (0.0, 0)


@pytest.mark.parametrize(
    "settings,word",
    [
        ({"tolerance": 0.0}, "tolerance"),
        ({"relative_tolerance": -1.0}, "relative_tolerance"),
        ({"max_step": 1e-7}, "exceeds"),
        ({"initial_step": math.nan}, "initial_step"),
        ({"growth": 0.5}, "growth"),
        ({"predicted": "observer.x"}, "predicted"),
        ({"checkpoint_interval": 0}, "checkpoint_interval"),
        ({"checkpoint_interval": 2.0}, "checkpoint_interval"),
        ({"excluded": ("a.u",), "predicted": ("a.u", "b.u")}, r"\['a.u'\] are both excluded and predicted"),
        ({"ramped": (("a.u", ("a.rate",)),)}, "ramped entry"),  # a rate without its duration
        ({"ramped": (("a.u", ()),)}, "ramped entry"),
        ({"ramped": ("a.u",)}, "ramped entry"),
        ({"ramped": (("a.u", ("a.rate", "a.time")),), "predicted": ("a.u",)}, "ramped and also excluded or predicted"),
    ],
)
def test_step_control_settings_are_checked(settings, word):
    with pytest.raises(ValueError, match=word):
        StepControl(**settings).check()


def test_excluded_inputs_are_left_out_of_the_estimate():
    control = StepControl(tolerance=1e-2, relative_tolerance=0.0, excluded=("b.u",))
    e = HoldError(control, ["a.u", "b.u", "c.u"], [1.0, 1.0, 1.0])
    # b jumps by 1e4 (100 x any other change): the estimate is c's, with c's index
    assert e([0.0, 0.0, 0.0], [0.001, 1e4, 0.005]) == (pytest.approx(0.5), 2)
    with pytest.raises(ValueError, match="excluded"):
        StepControl(excluded="plant.T_r_rate").check()  # a string, not a list of names


def test_a_predicted_input_counts_with_the_residual_of_its_trend():
    """An input its FMU extrapolates from its last two samples: its error is what that extrapolation misses, from the
    second step on (before, the hold's change); the held inputs keep the hold's change."""
    control = StepControl(tolerance=1e-2, relative_tolerance=0.0, predicted=("b.u",))
    e = HoldError(control, ["a.u", "b.u"], [1.0, 1.0])
    assert e([0.0, 0.0], [0.001, 0.5], 0.5) == (pytest.approx(50.0), 1)  # first step: b's hold change 0.5
    e.accepted([0.0, 0.0], 0.5)
    # b moves on at 1 per s (its trend) and a bit more: only the 0.002 beyond u + h (u - u_prev) / h_prev counts
    err, at = e([0.001, 0.5], [0.002, 0.5 + 0.25 + 0.002], 0.25)
    assert at == 1 and err == pytest.approx(0.2)
    err, at = e([0.001, 0.5], [0.004, 0.75], 0.25)  # b exactly on its trend: a's hold change sets e
    assert at == 0 and err == pytest.approx(0.3)


def test_a_ramped_input_counts_with_what_its_motion_within_the_step_misses():
    """An input its FMU moves within the step at a rate for a duration, then at a second rate (the plant's rudder angle
    behind the rate-limited gear): its error is u(t + h) - [u(t) + the motion over h], each piece cut at the step's
    end; with the rates 0 it is the hold's change."""
    pieces = ("p.rate", "p.time", "p.rate_2", "p.time_2")
    control = StepControl(tolerance=1e-3, relative_tolerance=0.0, ramped=(("p.T", pieces),), excluded=pieces)
    names = ["a.u", "p.T", *pieces]
    e = HoldError(control, names, [1.0] * len(names))
    # at 0.05 /s for 0.2 s, then at -0.02 /s for 1 s: over h = 0.5 s it moves 0.01 - 0.006 = 0.004
    before = [0.0, 0.3, 0.05, 0.2, -0.02, 1.0]
    err, at = e(before, [0.0, 0.3 + 0.004 + 0.0005, 0.05, 0.2, -0.02, 1.0], 0.5)
    assert at == 1 and err == pytest.approx(0.5)  # only the 0.0005 beyond the motion counts
    err, at = e(before, [0.0002, 0.3 + 0.004, 0.0, 0.0, 0.0, 0.0], 0.5)  # on its motion: a's change sets e
    assert at == 0 and err == pytest.approx(0.2)
    # a step shorter than the first piece: only 0.1 s of it, 0.005
    assert e(before, [0.0, 0.305, 0.0, 0.0, 0.0, 0.0], 0.1)[0] == pytest.approx(0.0, abs=1e-9)
    held = [0.0, 0.3, 0.0, 0.0, 0.0, 0.0]  # no motion: the hold's change
    assert e(held, [0.0, 0.302, 0.0, 0.0, 0.0, 0.0], 0.5) == (pytest.approx(2.0), 1)


def test_a_system_nominal_replaces_the_fmi_nominals_of_its_input():
    control = StepControl(tolerance=1e-2, relative_tolerance=0.0, nominals=(("b.u", 0.01),))
    e = HoldError(control, ["a.u", "b.u"], [1.0, 2000.0])
    # b's change 1e-3 against 1e-2 * 0.01 (its own nominal), not against 1e-2 * 2000
    assert e([0.0, 0.0], [0.001, 0.001]) == (pytest.approx(10.0), 1)
    for bad in ((("b.u", 0.0),), (("b.u", math.inf),), (("bu", 1.0),), ("b.u=1",)):
        with pytest.raises(ValueError, match="nominals"):
            StepControl(nominals=bad).check()


def test_an_excluded_name_that_is_no_connected_input_fails_before_the_run(tmp_path, fmus):
    control = StepControl(tolerance=1e-3, excluded=("int.u", "k.nothing"))
    with pytest.raises(ValueError, match=r"excluded: \['k.nothing'\] name no connected input"):
        Simulation(decay(tmp_path / "x", fmus)).run(control, 4.0, 0.5)


def test_output_times_are_computed_and_end_at_stop():
    assert output_times(0.0, 1.0, 0.25) == [0.25, 0.5, 0.75, 1.0]
    assert output_times(0.0, 1.1, 0.5) == [0.5, 1.0, 1.1]
    times = output_times(0.0, 1200.0, 0.1)
    assert len(times) == 12000 and times[-1] == 1200.0 and times[4999] == 5000 * 0.1


def test_step_log_summary():
    log = StepLog(times=[0.0, 0.1], sizes=[0.1, 0.2], errors=[0.5, 0.9], limits=[1, 1], inputs=["a.u", "b.u"])
    log.bounds = ["growth", "error"]
    s = log.summary()
    assert s["steps"] == 2 and s["max_step_s"] == 0.2 and s["max_error_estimate"] == 0.9
    assert s["limiting_inputs"] == {"b.u": 1}  # the first step's successor was set by the growth limit
    assert s["next_step_set_by"] == {"growth": 1, "error": 1}


# -- the loop, on small FMUs ----------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    d = tmp_path_factory.mktemp("fmus")
    return {
        "integrator": build_fmu("integrator", d, state=True),
        "gain": build_fmu("gain", d, state=True),
        "picky": build_fmu("picky", d, state=True),
        "drifting": build_fmu("drifting", d, state=True),
        "integrator_nostate": build_fmu("integrator", d),
        "gain_nostate": build_fmu("gain", d),
    }


def decay(folder: Path, fmus, integrator="integrator", gain="gain", picky=False) -> Path:
    """x' = -x (integrator x0 = 1, gain -1), optionally through the picky pass-through: x_{k+1} = (1 - h_k) x_k."""
    res = folder / "resources"
    res.mkdir(parents=True)
    comps = {"int": (integrator, [("u", IN), ("x", OUT)]), "k": (gain, [("u", IN), ("y", OUT)])}
    wires = [("int", "x", "k", "u", None), ("k", "y", "int", "u", None)]
    if picky:
        comps["p"] = ("picky", [("u", IN), ("y", OUT)])
        wires = [("int", "x", "p", "u", None), ("p", "y", "k", "u", None), ("k", "y", "int", "u", None)]
    docs = {}
    for name, (kind, connectors) in comps.items():
        path, model = fmus[kind]
        shutil.copy(path, res / f"{model}.fmu")
        docs[name] = (model, connectors)
    write_ssd(folder, docs, wires, inline_params={"k": {"k": -1.0}, "int": {"x0": 1.0}}, stop=4.0)
    return folder


def exact(log: StepLog) -> float:
    """x after the accepted steps: the product of (1 - h) (explicit Euler on a held input is the exact step)."""
    return float(np.prod([1.0 - h for h in log.sizes]))


def test_steps_follow_the_error_and_land_on_the_output_times(tmp_path, fmus):
    control = StepControl(tolerance=1e-3, relative_tolerance=0.0, initial_step=1e-3, max_step=0.5)
    res = Simulation(decay(tmp_path / "d", fmus)).run(control, 4.0, 0.5)
    log = res.step_log
    assert res.complete and res.step is None and res.output_interval == 0.5
    np.testing.assert_allclose(res.time, np.arange(9) * 0.5, rtol=0, atol=1e-12)
    assert res.time[-1] == 4.0 and sum(log.sizes) == pytest.approx(4.0, abs=1e-12)
    assert max(log.errors) <= 1.0 and log.rollback
    # |dx| = h |x| <= tol: the steps grow as x decays, up to max_step
    assert log.sizes[0] < log.sizes[len(log.sizes) // 2] < log.sizes[-1] <= 0.5
    assert res.columns["int.x"][-1] == pytest.approx(exact(log), rel=1e-12)
    assert set(log.limiting) <= {"k.u", "int.u"}


def test_the_manifest_names_an_input_only_for_the_steps_its_error_set(tmp_path, fmus):
    """At max_step or the growth limit no input limits the step: the manifest said that the input with the largest
    error estimate did (zigzag-limited's manifest: current.theta "limited" 1137 steps that max_step had set)."""
    control = StepControl(tolerance=1.0, initial_step=0.2, max_step=0.5)
    log = Simulation(decay(tmp_path / "d", fmus)).run(control, 4.0, 0.5).step_log
    s = log.summary()
    assert len(log.bounds) == len(log.sizes)
    assert s["next_step_set_by"]["max_step"] >= len(log.sizes) - 3 and "error" not in s["next_step_set_by"]
    assert s["limiting_inputs"] == {}
    tight = StepControl(tolerance=1e-3, relative_tolerance=0.0, initial_step=1e-3, max_step=0.5)
    s = Simulation(decay(tmp_path / "t", fmus)).run(tight, 4.0, 0.5).step_log.summary()
    assert sum(s["limiting_inputs"].values()) == s["next_step_set_by"]["error"] > 0


def test_a_rejected_step_leaves_no_trace(tmp_path, fmus):
    """A step rejected and retried shorter gives the same run, bit for bit, as starting with the shorter step."""
    control = StepControl(tolerance=1e-3, relative_tolerance=0.0, initial_step=0.4, max_step=0.5)
    first = Simulation(decay(tmp_path / "a", fmus)).run(control, 4.0, 0.5)
    log = first.step_log
    at_start = [r for r in log.retries if r[0] == 0.0]
    assert at_start and at_start[0][1] == 0.25  # 0.4, shortened to land on the output time 0.5 in two steps
    retry = at_start[-1][3]
    again = Simulation(decay(tmp_path / "b", fmus)).run(
        StepControl(tolerance=1e-3, relative_tolerance=0.0, initial_step=retry, max_step=0.5), 4.0, 0.5
    )
    assert again.step_log.sizes == log.sizes and again.step_log.rejected == log.rejected - len(at_start)
    for name, col in first.columns.items():
        assert col.tolist() == again.columns[name].tolist(), name
    assert first.columns["int.x"][-1] == pytest.approx(exact(log), rel=1e-12)


def test_saving_the_states_every_few_steps_gives_the_same_run(tmp_path, fmus):
    """With the states saved every 8 accepted steps, a refused step repeats the accepted ones since the last save
    before it is retried: the run is bit for bit the one that saves before every step, with far fewer saves (the
    picky pass-through refuses every step over 0.05 s, and the steps keep growing into that)."""
    runs = {}
    for interval in (1, 8):
        control = StepControl(tolerance=1.0, initial_step=0.2, max_step=0.5, checkpoint_interval=interval)
        runs[interval] = Simulation(decay(tmp_path / f"i{interval}", fmus, picky=True)).run(control, 4.0, 0.5)
    every, few = runs[1].step_log, runs[8].step_log
    assert few.sizes == every.sizes and few.discarded == every.discarded >= 3
    assert few.repeated > 0 and few.saves < every.saves == len(every.sizes) and not few.repeat_mismatches
    for name, col in runs[1].columns.items():
        assert col.tolist() == runs[8].columns[name].tolist(), name


def test_an_fmu_that_does_not_repeat_itself_is_noted(tmp_path, fmus):
    """A repeated step whose inputs differ from its first run (here an FMU whose output drifts with its number of
    doStep calls) is noted with its time, and from then on the states are saved before every step."""
    control = StepControl(tolerance=1.0, initial_step=0.2, max_step=0.5)
    res = Simulation(decay(tmp_path / "drift", fmus, integrator="drifting", picky=True)).run(control, 4.0, 0.5)
    log = res.step_log
    assert res.complete and log.discarded >= 3 and len(log.repeat_mismatches) == 1
    first = log.repeat_mismatches[0]
    after = [t for t in log.times if t >= first]
    assert log.summary()["repeat_mismatches"] == [first]
    assert log.saves >= len(after)  # every step from there on saved


def test_a_refused_step_is_retried_shorter(tmp_path, fmus):
    control = StepControl(tolerance=1.0, initial_step=0.2, max_step=0.5)
    res = Simulation(decay(tmp_path / "p", fmus, picky=True)).run(control, 1.0, 0.5)
    log = res.step_log
    assert res.complete and log.discarded >= 1 and max(log.sizes) <= 0.05
    assert res.columns["int.x"][-1] == pytest.approx(exact(log), rel=1e-12)


def test_without_fmu_state_steps_are_not_retried(tmp_path, fmus):
    control = StepControl(tolerance=1e-3, relative_tolerance=0.0, initial_step=0.4, max_step=0.5)
    res = Simulation(decay(tmp_path / "n", fmus, "integrator_nostate", "gain_nostate")).run(control, 4.0, 0.5)
    log = res.step_log
    assert res.complete and not log.rollback and log.rejected == 0
    assert log.errors[0] > 1.0 and log.sizes[1] < log.sizes[0]  # the error only sets the next step


def test_a_refusal_at_the_smallest_step_stops_the_run(tmp_path, fmus):
    control = StepControl(tolerance=1.0, initial_step=0.2, min_step=0.1, max_step=0.5)
    with pytest.raises(SimulationError, match="fmi2DoStep") as err:
        Simulation(decay(tmp_path / "s", fmus, picky=True)).run(control, 1.0, 0.5)
    assert err.value.result is not None and not err.value.result.complete


# -- the built-in case -----------------------------------------------------------------------------------------
def test_case_rollback_reproduces_the_shorter_first_step():
    """On the sine's four FMUs (fmi2GetFMUstate through pythonfmu): a run whose first step is rejected equals, bit
    for bit, the run that starts with the retried step."""
    from vesselpf.runner import built_case

    control = StepControl(tolerance=2e-3, relative_tolerance=2e-2, initial_step=0.01, max_step=0.5)
    first = Simulation(built_case("sine")).run(control, 2.0, 0.5)
    log = first.step_log
    at_start = [r for r in log.retries if r[0] == 0.0]
    assert at_start and log.rejected >= 1
    again = Simulation(built_case("sine")).run(
        StepControl(tolerance=2e-3, relative_tolerance=2e-2, initial_step=at_start[-1][3], max_step=0.5), 2.0, 0.5
    )
    assert again.step_log.sizes == log.sizes
    for name, col in first.columns.items():
        assert col.tolist() == again.columns[name].tolist(), name


def test_the_rudder_pieces_and_sensitivities_reject_no_step():
    """Reproduction: in sine-limited's first 60 s the rudder pieces' durations (up to actuators.HORIZON = 1e4 s)
    and the sensitivities (0 while a command saturates) jumped, and each jump was rejected and bisected down to
    min_step: 128 rejected steps in its first 100 s. Excluded from the estimate (the case's ``excluded``), they
    reject none; what they move, T_r and T_u, is still estimated."""
    from vesselpf.model.plant import COMMAND_MOTION
    from vesselpf.runner import built_case, stepping_of

    sim = Simulation(built_case("sine-limited"))
    control = stepping_of(sim.spec)
    assert {n.partition(".")[2].removesuffix("_cmd") for n in control.excluded} == set(COMMAND_MOTION)
    assert "plant.T_r" not in control.excluded and "actuators.T_r_cmd" not in control.excluded
    log = sim.run(control, 60.0, 0.5).step_log
    assert log.rejected <= 3, log.retries


@pytest.mark.slow
def test_the_limited_rudder_channel_is_error_controlled_as_an_angle():
    """Reproduction: with the FMI nominal of the paper's unlimited rudder command (2000 rad) the rudder angle behind
    the rate-limited gear never counted in the estimate, and the zig-zag's default steps drifted from the monolithic
    solution where the boost layer takes over (50-150 s): 0.051 m with 0.25 s steps, 0.134 m with 0.5 s. With the
    case's own nominal of 1 rad for the plant's T_r and the actuators' T_r_cmd, 0.5 s steps stay within 0.03 m."""
    from vesselpf.analysis.reference import solve_reference
    from vesselpf.cases import CASES
    from vesselpf.runner import built_case, stepping_of

    case = CASES["zigzag-limited"]
    sim = Simulation(built_case("zigzag-limited"))
    control = stepping_of(sim.spec)
    assert dict(control.nominals) == {"plant.T_r": 1.0, "actuators.T_r_cmd": 1.0} and control.max_step == 0.5
    run = sim.run(control, 150.0, 0.5)
    ref = solve_reference(case, stop=150.0, output_interval=0.5, rtol=1e-8, atol=1e-8)
    eps = case.hull.pivot_offset()
    x = run.columns["plant.x"] + eps * np.cos(run.columns["plant.psi"])
    y = run.columns["plant.y"] + eps * np.sin(run.columns["plant.psi"])
    rx, ry = (np.interp(run.time, ref.time, ref.columns[k]) for k in ("pivot.x", "pivot.y"))
    error = float(np.hypot(x - rx, y - ry).max())
    print(f"zigzag-limited, first 150 s: {error:.4g} m from the monolithic solution in {len(run.step_log.sizes)} steps")
    assert error < 0.04


def _case_with_experiment(tmp_path, **attributes) -> Path:
    """The built sine case unpacked, its experiment annotation's attributes replaced (None: removed)."""
    import zipfile

    from lxml import etree

    from vesselpf.runner import built_case
    from vesselpf.ssp.standard import SSD_NAME, VPF_NS

    folder = tmp_path / "sine"
    with zipfile.ZipFile(built_case("sine")) as z:
        z.extractall(folder)
    tree = etree.parse(str(folder / SSD_NAME))
    (exp,) = tree.iter(f"{{{VPF_NS}}}Experiment")
    for name, value in attributes.items():
        if value is None:
            exp.attrib.pop(name, None)
        else:
            exp.set(name, value)
    tree.write(str(folder / SSD_NAME), xml_declaration=True, encoding="UTF-8")
    return folder


@pytest.mark.parametrize(
    "value,words",
    [("plant.T_r", "is not '<component>.<input>=<nominal>'"), ("plant.T_r=big", "plant.T_r = 'big' is not a number")],
)
def test_a_malformed_input_nominal_names_the_ssd_attribute(tmp_path, value, words):
    from vesselpf.master.errors import SystemStructureError

    with pytest.raises(SystemStructureError, match="inputNominals") as err:
        Simulation(_case_with_experiment(tmp_path, inputNominals=value))
    assert words in str(err.value)


@pytest.mark.parametrize("attribute", ["excludedInputs", "inputNominals", "predictedInputs", "rampedInputs"])
def test_an_ssd_that_names_an_unconnected_input_fails_on_loading(tmp_path, attribute):
    from vesselpf.master.errors import SystemStructureError

    value = {
        "excludedInputs": "plant.dT_u_du_r plant.no_such_input",
        "inputNominals": "plant.T_r=1.0 plant.no_such_input=2.0",
        "predictedInputs": "observer.x plant.no_such_input",
        "rampedInputs": "plant.T_r=plant.T_u,plant.no_such_input",
    }[attribute]
    with pytest.raises(SystemStructureError, match=rf"SystemStructure.ssd.*{attribute}: \['plant.no_such_input'\]"):
        Simulation(_case_with_experiment(tmp_path, **{attribute: value}))


@pytest.mark.slow
def test_the_motion_the_observer_and_controller_extrapolate_limits_no_step():
    """The observer and the controller carry the plant's pose and velocities on over a step by the trend of their last
    two samples (``predict_pose = 2``). Counted with the hold's change, those inputs held the sine's steps below the
    0.5 s ceiling in 52 of them after its first 50 s (of 300 s); counted with the residual of the trend (the case's
    ``predicted``), none, and the run stays within the 0.1 m of the monolithic solution (measured 0.030 m)."""
    import dataclasses

    from vesselpf.analysis.reference import solve_reference
    from vesselpf.cases import CASES
    from vesselpf.model.plant import STATE
    from vesselpf.runner import built_case, stepping_of

    case = CASES["sine"]
    ref = solve_reference(case, stop=300.0, output_interval=0.5, rtol=1e-8, atol=1e-8)
    eps = case.hull.pivot_offset()
    runs = {}
    for predicted in (True, False):
        sim = Simulation(built_case("sine"))
        control = stepping_of(sim.spec)
        assert set(control.predicted) == {f"{c}.{n}" for c in ("observer", "controller") for n in STATE}
        run = sim.run(control if predicted else dataclasses.replace(control, predicted=()), 300.0, 0.5)
        sizes, times = np.array(run.step_log.sizes), np.array(run.step_log.times)
        x = run.columns["plant.x"] + eps * np.cos(run.columns["plant.psi"])
        y = run.columns["plant.y"] + eps * np.sin(run.columns["plant.psi"])
        rx, ry = (np.interp(run.time, ref.time, ref.columns[k]) for k in ("pivot.x", "pivot.y"))
        runs[predicted] = (int(((times > 50.0) & (sizes < 0.499)).sum()), float(np.hypot(x - rx, y - ry).max()))
    print(f"short steps after 50 s, error: predicted {runs[True]}, held {runs[False]}")
    assert runs[True][0] == 0 and runs[False][0] > 20
    assert runs[True][1] < 0.1


def test_a_component_set_to_another_pose_mode_has_no_predicted_inputs():
    """A parameter that makes the observer hold its pose (``predict_pose = 0``) or carry it at the held velocities (1)
    takes its inputs out of ``predicted``: their error is then the hold's change again."""
    from vesselpf.runner import built_case, predictions_in_force, stepping_of

    for mode in (0, 1):
        sim = Simulation(built_case("sine"), {"observer.predict_pose": mode})
        try:
            control = predictions_in_force(stepping_of(sim.spec), sim)
        finally:
            sim.close()
        assert control.predicted and all(n.startswith("controller.") for n in control.predicted)
    sim = Simulation(built_case("sine"), {"observer.predict_pose": 2})
    try:
        assert predictions_in_force(stepping_of(sim.spec), sim) == stepping_of(sim.spec)
    finally:
        sim.close()


def test_the_limited_cases_count_the_gear_command_by_its_trend_and_the_rudder_by_its_motion():
    """Behind the rate-limited gear the actuators carry the rudder command on at the slope of its last two samples and
    the plant moves the rudder angle within its step as the gear does: the limited cases' SSDs declare
    ``actuators.T_r_cmd`` predicted and ``plant.T_r`` ramped. A gear that does not extrapolate (its option off, a servo
    lag, no rate limit) holds the command: the runner then counts it with the hold's change again."""
    from vesselpf.model.plant import RUDDER_RAMP
    from vesselpf.runner import built_case, predictions_in_force, stepping_of

    sim = Simulation(built_case("sine-limited"))
    try:
        control = stepping_of(sim.spec)
        assert "actuators.T_r_cmd" in control.predicted
        assert control.ramped == (("plant.T_r", tuple(f"plant.{n}" for n in RUDDER_RAMP)),)
        assert predictions_in_force(control, sim) == control
    finally:
        sim.close()
    for overrides in (
        {"actuators.command_extrapolation": 0},
        {"actuators.rudder_time_constant": 0.5},
        {"actuators.rudder_rate": 0.0},
    ):
        sim = Simulation(built_case("sine-limited"), overrides)
        try:
            kept = predictions_in_force(stepping_of(sim.spec), sim)
        finally:
            sim.close()
        assert "actuators.T_r_cmd" not in kept.predicted and "controller.x" in kept.predicted, overrides
    sim = Simulation(built_case("sine"))
    try:
        assert stepping_of(sim.spec).ramped == () and not any(
            n.startswith("actuators.") for n in stepping_of(sim.spec).predicted
        )
    finally:
        sim.close()
