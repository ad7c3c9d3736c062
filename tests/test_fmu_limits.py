"""Our FMUs refuse what they cannot do, with a message (docs/fmus.md, docs/reliability.md): a communication step that
would take unbounded work, another FMU's saved state. (The master's side: test_run_initialization.py; separate
processes, as pythonfmu 0.7.0 instances freed by this harness corrupt the heap for later ones, docs/master.md.)"""

from __future__ import annotations

import re
import time

import pytest

#: a doStep over this long must be refused (1e7 RK4 substeps of the plant's 0.1 s, 2e6 of theta's 0.5 s), and quickly
HUGE_STEP = 1e6


@pytest.mark.parametrize("key", ["plant", "observer", "controller"])
def test_a_step_beyond_the_work_bound_is_refused_at_once(built_fmus, open_fmu, key):
    fmu = open_fmu(built_fmus[key])
    # the observer's default step is closed-form (its pose carried along: no substeps); held, it integrates by RK4
    fmu.initialize(**({"predict_pose": 0} if key == "observer" else {}))
    t0 = time.perf_counter()
    assert fmu.step(HUGE_STEP) == 2  # fmi2Discard
    assert time.perf_counter() - t0 < 5
    (msg,) = fmu.errors()
    m = re.search(r"step size = 1000000.0 s needs (\S+) RK4 substeps of at most max_substep = (\S+) s", msg)
    assert m and float(m[1]) == pytest.approx(HUGE_STEP / float(m[2])) and float(m[1]) > 1e5, msg
    assert "more than the bound of 100000" in msg
    assert fmu.step(0.02) == 0  # the instance goes on with a sensible step


def test_a_step_made_too_stiff_by_the_command_sensitivities_is_refused_naming_them(built_fmus, open_fmu):
    """A diverging loop hands the plant absurd sensitivities (the zig-zag at a fixed 0.1 s: dT_r/dr ~ 1e25 s after
    its corner); the refusal names them and the substep they allow, not the max_substep parameter (0.1 s)."""
    plant = open_fmu(built_fmus["plant"])
    plant.initialize(dT_r_dr=-1e25)
    assert plant.step(0.1) == 2  # fmi2Discard
    (msg,) = plant.errors()
    assert "dT_r_dr = -1e+25" in msg and "max_substep = " not in msg, msg
    m = re.search(r"stable at RK4 substeps up to (\S+) s", msg)
    assert m and 0 < float(m[1]) < 1e-15, msg
    assert "more than the bound of 100000" in msg
    plant.set(dT_r_dr=0.0)
    assert plant.step(0.1) == 0  # the instance goes on once the sensitivities are sane


def test_a_state_of_another_format_is_refused(built_fmus, open_fmu):
    """A state names its FMU and its format (another FMU's state: tests/test_pythonfmu_quirks.py)."""
    import json

    from fmpy.fmi1 import FMICallException

    from vesselpf.fmu.shell import STATE_FORMAT

    ctl = open_fmu(built_fmus["controller"], "controller")
    ctl.initialize()
    doc = json.loads(ctl.fmu.serializeFMUstate(ctl.fmu.getFMUstate()))
    assert (doc["fmu"], doc["format"]) == ("GuidanceController", STATE_FORMAT)
    doc["format"] = STATE_FORMAT + 1
    with pytest.raises(FMICallException) as info:
        ctl.fmu.setFMUstate(ctl.fmu.deSerializeFMUstate(json.dumps(doc).encode()))
    assert info.value.status == 4  # fmi2Fatal: the one non-OK status pythonfmu 0.7.0 lets Python give
    refused = f"a state of format {STATE_FORMAT + 1}, not this GuidanceController's format {STATE_FORMAT}"
    assert any(refused in m for m in ctl.errors()), ctl.errors()
    assert ctl.step(0.02) == 0  # unchanged and usable


@pytest.mark.parametrize("key", ["observer", "controller"])
def test_a_negative_transfer_delay_is_refused_and_named(built_fmus, open_fmu, key):
    fmu = open_fmu(built_fmus[key])
    fmu.initialize(transfer_delay=-0.02)
    assert fmu.step(0.02) == 2
    errors = fmu.errors()
    assert len(errors) == 1 and "transfer_delay = -0.02 must be finite and non-negative" in errors[0], errors
