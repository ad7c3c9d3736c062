"""FMU state of all five FMUs (docs/reliability.md): save, step with changing inputs, restore (live, deserialized,
and into a fresh instance), step again with the same inputs: every output equal bit for bit, the current's switch
latch included."""

from __future__ import annotations

import math

import pytest
from conftest import FMU_KEYS

H = 0.1
N_BEFORE, N_AFTER = 3, 6


def schedule(fmu, key, k: int) -> dict:
    """Input values at step ``k``: each input walks away from its start value (theta crosses the switch)."""
    if key == "current":
        return {"theta": 8.0 + 0.5 * k}  # switch_theta = 10: crossed at k = 4, after the save at k = 3
    values = {}
    for name, v in fmu.variables.items():
        if v.causality == "input":
            start = float(v.start or 0.0)
            values[name] = start * (1 + 0.002 * k) if start else 0.01 * k
    return values


def advance(fmu, key, k0: int, n: int):
    rows = []
    for k in range(k0, k0 + n):
        fmu.set(**schedule(fmu, key, k))
        assert fmu.step(H) == 0, fmu.errors()
        rows.append(fmu.get(*fmu.outputs()))
    return rows


@pytest.mark.parametrize("key", FMU_KEYS)
def test_save_step_restore_step(built_fmus, open_fmu, key):
    params = {"switch_theta": 10.0} if key == "current" else {}
    if key == "actuators":  # both channels dynamic, so that the state matters
        params = {"rudder_max": 0.05, "rudder_rate": 0.01, "thrust_min": -1.0, "thrust_max": 1.0}
        params["thrust_time_constant"] = 0.5
    fmu = open_fmu(built_fmus[key])
    fmu.initialize(**params)
    advance(fmu, key, 0, N_BEFORE)
    t_saved = fmu.time
    state = fmu.fmu.getFMUstate()
    blob = fmu.fmu.serializeFMUstate(state)
    first = advance(fmu, key, N_BEFORE, N_AFTER)
    assert len({tuple(r) for r in first}) > 1  # the outputs do change over the replayed steps
    assert all(math.isfinite(v) for r in first for v in r)
    if key == "current":
        assert first[0][2] == 0.0 and first[-1][2] == 1.0  # unlatched at the save, latched at the end

    # live state and deserialized state into the same instance, after scrambling its inputs
    for restored in (state, fmu.fmu.deSerializeFMUstate(blob)):
        fmu.set(**{n: -123.0 for n in schedule(fmu, key, 0)})
        fmu.fmu.setFMUstate(restored)
        fmu.time = t_saved
        assert advance(fmu, key, N_BEFORE, N_AFTER) == first
    fmu.fmu.freeFMUstate(state)

    # a fresh instance (other parameters) takes the whole state
    fresh = open_fmu(built_fmus[key], "fresh")
    fresh.initialize()
    fresh.fmu.setFMUstate(fresh.fmu.deSerializeFMUstate(blob))
    fresh.time = t_saved
    assert advance(fresh, key, N_BEFORE, N_AFTER) == first
    assert fmu.errors() == [] and fresh.errors() == []
