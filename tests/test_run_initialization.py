"""The master at an FMU that cannot start (docs/reliability.md): a parameter the FMU cannot use is reported at
initialization, naming it (no zero row, no C_r warning); an overflow names the output and the input; a macro step the
FMUs refuse stops the run at once with their message."""

from __future__ import annotations

import argparse
import json
import time

import pytest

from vesselpf.master import SimulationError
from vesselpf.runner import run_command, simulate


def test_a_master_step_the_fmus_refuse_stops_the_run_with_their_message():
    t0 = time.perf_counter()
    with pytest.raises(SimulationError) as info:
        simulate("sine", step=1e5, stop=1e5, output_interval=1e5)  # the issue's --step 100000
    assert time.perf_counter() - t0 < 30
    assert "fmi2DoStep failed at t = 0 s" in str(info.value) and "more than the bound of 100000" in str(info.value)


def _run_args(out, **kw):
    return argparse.Namespace(
        system="sine",
        step=None,
        stop=1.0,
        output_interval=None,
        out=str(out),
        no_plots=True,
        quiet=True,
        timeout=None,
        **kw,
    )


def test_a_parameter_the_fmu_cannot_use_is_reported_at_initialization(tmp_path, capsys):
    """The issue: reported as 'fmi2DoStep failed' with a zero row and a spurious C_r warning."""
    with pytest.raises(SimulationError) as info:
        simulate("sine", stop=1.0, parameters={"plant.m11": 0.0})
    e = info.value
    assert (e.component, e.call) == ("plant", "fmi2ExitInitializationMode")
    assert "m11 = 0.0 must be positive" in str(e) and "(parameter 'plant.m11' = 0.0 from override)" in str(e)
    assert len(e.result.time) == 0  # no zero row


def test_an_ssv_parameter_error_names_its_file(tmp_path, capsys, monkeypatch):
    from vesselpf.cases import CASES

    bad = CASES["sine"].with_parameters({"observer.kx1": -1.0})
    with pytest.raises(SimulationError) as info:
        simulate(bad, stop=1.0)
    assert "observer gain kx1 = -1.0 must be finite and positive" in str(info.value)
    assert info.value.call == "fmi2ExitInitializationMode"


def test_an_overflow_names_the_output_and_the_input(tmp_path, capsys):
    """x0 = 1e300: was '(34, 'Numerical result out of range')', naming nothing."""
    with pytest.raises(SimulationError) as info:
        simulate("sine", stop=1.0, parameters={"plant.x0": 1e300})
    msg = str(info.value)
    assert info.value.component == "controller" and "initialization" in info.value.call
    assert "cannot be computed: numerical overflow" in msg and "at x = 1e+300" in msg


def test_run_command_at_an_initialization_error_has_no_c_r_warning(tmp_path, capsys, monkeypatch):
    from vesselpf import runner

    real = runner.simulate
    monkeypatch.setattr(runner, "simulate", lambda *a, **kw: real(*a, **kw, parameters={"plant.m11": 0.0}))
    assert run_command(_run_args(tmp_path / "out")) == 1
    err = capsys.readouterr().err
    assert "Condition 1" not in err and "fmi2ExitInitializationMode" in err
    m = json.loads((tmp_path / "out" / "manifest.json").read_text())
    assert m["status"] == "failed" and m["rows"] == 0 and "Condition 1" not in m["warnings"]
