"""The paper's theory on the reference, the co-simulation against the reference, and ``vesselpf verify``."""

import copy

import numpy as np
import pytest

from vesselpf.analysis.reference import solve_reference
from vesselpf.analysis.verify import (
    compare,
    convergence,
    convergence_table,
    fitted_order,
    settled_errors,
    theory_checks,
    zoh_loop,
)
from vesselpf.cases import SINE, ZIGZAG
from vesselpf.cli import main
from vesselpf.runner import simulate

#: accuracy of the co-simulation at the fixed macro step 0.02 s, docs/verification.md: max distance to the
#: reference over the first 300 s of the sine (transient included) and settled path error after 225 s
DEFAULT_STEP_POSITION_ERROR = 3.2  # m (measured 2.65 m: the first second's spin at this step)
DEFAULT_STEP_SETTLED_ERROR = 1e-4  # m (measured 3.7e-5 m, first order in the step)
#: the error-controlled default: max distance to the reference over the first 100 s (where the error is made)
ADAPTIVE_POSITION_ERROR = 0.1  # m (measured 0.086 m)


# the reference solver with LSODA at rtol = atol = 1e-12: 10x cheaper than DOP853 at 1e-10 and within ~1e-8 m of it
# (tests/test_reference.py::test_lsoda_agrees_with_dop853)
@pytest.fixture(scope="module")
def sine300():
    return solve_reference(SINE, stop=300.0, method="LSODA", rtol=1e-12, atol=1e-12)


@pytest.fixture(scope="module")
def zigzag700():
    return solve_reference(ZIGZAG, stop=700.0, method="LSODA", rtol=1e-12, atol=1e-12)


def by_name(checks):
    return {c.name: c for c in checks}


@pytest.mark.parametrize("which", ["sine", "zigzag"])
def test_theory_holds_on_the_reference(which, sine300, zigzag700):
    case, ref = (SINE, sine300) if which == "sine" else (ZIGZAG, zigzag700)
    checks = theory_checks(case, ref)
    assert len(checks) == 5
    for c in checks:
        assert c.passed, f"{c.name}: {c.detail}"


def test_zigzag_observer_reconverges_after_the_switch(zigzag700):
    """W jumps at the current switch (the estimate is suddenly wrong) and decays again on the new interval."""
    c = zigzag700.columns
    sw = c["current.switched"] > 0.5
    i = int(np.flatnonzero(sw)[0])
    vt = np.hypot(c["current.V_x"] - c["observer.Vx_hat"], c["current.V_y"] - c["observer.Vy_hat"])
    assert vt[i - 1] < 1e-6 and vt[i] > 0.5
    assert vt[-1] < 1e-3 * vt[i]


def tampered(result, column, fn):
    r = copy.copy(result)
    r.columns = dict(result.columns)
    r.columns[column] = fn(result.time, np.array(result.columns[column]))
    return r


def test_theory_checks_can_fail(sine300):
    # a late bump of the path error: V rises after the observer has converged
    bump = tampered(sine300, "controller.y_bp", lambda t, y: y + 0.01 * np.exp(-(((t - 250.0) / 5.0) ** 2)))
    assert not by_name(theory_checks(SINE, bump))["V non-increasing after observer convergence"].passed
    # an estimate that overshoots the bound sqrt(k2 max/min) V_max
    over = tampered(sine300, "observer.Vx_hat", lambda t, v: v - 2.0 * np.exp(-(((t - 30.0) / 3.0) ** 2)))
    names = by_name(theory_checks(SINE, over))
    assert not names["||V~_c|| <= sqrt(max k2/min k2) V_max"].passed
    assert not names["W non-increasing"].passed
    # a heading error that does not settle
    wobble = tampered(sine300, "controller.psi_tilde", lambda t, p: p + 1e-4 * np.sin(t))
    assert not by_name(theory_checks(SINE, wobble))["psi~, r~ converge"].passed
    # a current estimate across the path above u_rd
    big = tampered(sine300, "observer.Vy_hat", lambda t, v: v + 6.0 * (t > 100.0))
    assert not by_name(theory_checks(SINE, big))["|V_N_hat| < u_rd"].passed


def test_zoh_loop_converges_to_the_reference(sine300):
    """Halving the macro step divides the error by 2 (first order) to 4 (the transient, pre-asymptotic)."""
    e = [compare(zoh_loop(SINE, h, 60.0), sine300)["position"] for h in (0.02, 0.01)]
    assert 1.6 < e[0] / e[1] < 5.0


def test_convergence_study_reports_unstable_steps(sine300):
    # fixed steps up to 0.1 s run the sine (0.125 s fails at t = 0.5 s, docs/verification.md); 1 s blows up at t = 3 s
    rows = convergence(SINE, sine300, steps=(1.0, 0.04, 0.02), stop=30.0, engine="zoh")
    assert [r.complete for r in rows] == [False, True, True]
    assert "not finite" in rows[0].message
    assert rows[1].errors["position"] > rows[2].errors["position"]
    assert fitted_order(rows) > 1.0
    table = convergence_table(rows, settled_errors(sine300, 22.5))
    assert table.count("\n") == len(rows) + 2 and "failed: at t = 3 s" in table


@pytest.mark.slow
def test_cosimulation_at_the_default_step(sine300):
    """The FMU co-simulation at the case's macro step: bit-for-bit the zero-order-hold loop of the core functions,
    and within the accuracy stated in docs/verification.md of the reference."""
    stop = 300.0
    cos = simulate("sine", step=SINE.step, stop=stop)
    assert cos.complete
    zoh = zoh_loop(SINE, SINE.step, stop)
    for name, err in compare(cos, zoh).items():
        assert err <= 1e-9, name
    errs = compare(cos, sine300)
    assert 0.1 < errs["position"] < DEFAULT_STEP_POSITION_ERROR  # the zero-order hold is visible, and bounded
    assert settled_errors(cos, 225.0) < DEFAULT_STEP_SETTLED_ERROR
    assert settled_errors(sine300, 225.0) < 1e-6
    checks = by_name(theory_checks(SINE, cos))
    assert checks["||V~_c|| <= sqrt(max k2/min k2) V_max"].passed
    assert checks["|V_N_hat| < u_rd"].passed


def test_error_controlled_default_is_within_its_stated_accuracy(sine300):
    """The case's default stepping (error-controlled) over the first 100 s, where the error is made: within 0.1 m of
    the reference, with far fewer steps than a fixed step of that accuracy (0.004 s: 25 000)."""
    cos = simulate("sine", stop=100.0)
    assert cos.complete and cos.step is None
    log = cos.step_log
    assert compare(cos, sine300)["position"] < ADAPTIVE_POSITION_ERROR
    assert 1000 < len(log.sizes) < 5000 and max(log.sizes) == pytest.approx(0.5)
    assert min(log.sizes) < 1e-3  # small steps through the first second's spin
    assert sum(log.sizes) == pytest.approx(100.0)


def test_verify_command(capsys):
    # 20 s is too short for the errors to settle: the reference fails "psi~, r~ converge" and verify says so
    assert main(["verify", "sine", "--stop", "20"]) == 1
    out = capsys.readouterr().out
    assert "position (distance)" in out and "y_b/p" in out and "paper's theory on the reference" in out
    assert "[FAIL] psi~, r~ converge" in out and "[ok] W non-increasing" in out
    assert main(["verify", "circle"]) == 2
    assert main(["verify", "sine", "--step", "-1"]) == 2


#: the same for the zig-zag over its first 700 s (corner and current switch included), measured 4.37 m (the spin at
#: this step, as on the sine)
DEFAULT_STEP_POSITION_ERROR_ZIGZAG = 5.0  # m


@pytest.mark.slow
def test_zigzag_cosimulation_at_the_default_step(zigzag700):
    """The zig-zag co-simulation at the default step stays within its stated accuracy, through the switch."""
    cos = simulate("zigzag", step=ZIGZAG.step, stop=700.0)
    assert cos.complete
    errs = compare(cos, zigzag700)
    assert 0.0 < errs["position"] < DEFAULT_STEP_POSITION_ERROR_ZIGZAG, errs
    assert errs["observer.Vx_hat"] < 0.05 and errs["observer.Vy_hat"] < 0.05, errs
