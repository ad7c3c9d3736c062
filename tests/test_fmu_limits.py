"""Our FMUs refuse what they cannot do, with a message (docs/fmus.md, docs/reliability.md): a communication step that
would take unbounded work, another FMU's saved state. (The master's side: test_run_initialization.py; separate
processes, as pythonfmu 0.7.0 instances freed by this harness corrupt the heap for later ones, docs/master.md.)"""

from __future__ import annotations

import time

import pytest

#: a doStep over this long must be refused (1e8 RK4 substeps of 0.01 s), and quickly
HUGE_STEP = 1e6


@pytest.mark.parametrize("key", ["plant", "observer", "controller"])
def test_a_step_beyond_the_work_bound_is_refused_at_once(built_fmus, open_fmu, key):
    fmu = open_fmu(built_fmus[key])
    fmu.initialize()
    t0 = time.perf_counter()
    assert fmu.step(HUGE_STEP) == 2  # fmi2Discard
    assert time.perf_counter() - t0 < 5
    (msg,) = fmu.errors()
    assert "step size = 1000000.0 s needs 1e+08 RK4 substeps" in msg and "more than the bound of 100000" in msg
    assert fmu.step(0.02) == 0  # the instance goes on with a sensible step


def test_another_fmus_state_is_refused_and_the_instance_keeps_its_own(built_fmus, open_fmu):
    plant = open_fmu(built_fmus["plant"], "plant")
    plant.initialize(m11=1.0e7)
    blob = plant.fmu.serializeFMUstate(plant.fmu.getFMUstate())
    ctl = open_fmu(built_fmus["controller"], "controller")
    ctl.initialize()
    m11 = ctl.get("m11")
    own = ctl.fmu.getFMUstate()
    ctl.fmu.setFMUstate(ctl.fmu.deSerializeFMUstate(blob))  # fmi2OK: pythonfmu 0.7.0 ignores the refusal
    (msg,) = ctl.errors()
    assert "fmi2SetFMUstate refused: it is a state of VesselPlant, not of GuidanceController" in msg
    assert ctl.get("m11") == m11 != [1.0e7]  # nothing was taken from the plant's state
    assert ctl.step(0.02) == 2  # and it will not step on as if restored
    ctl.fmu.setFMUstate(own)
    assert ctl.step(0.02) == 0
    ctl.fmu.setFMUstate(ctl.fmu.deSerializeFMUstate(b"not json"))
    assert "the serialized bytes are not an FMU state (JSONDecodeError" in ctl.errors()[-1]
