"""End-to-end case studies (paper section ``COG-sec:case``) on the four FMUs, full length, fixed macro step 0.02 s,
and the cases' default error-controlled steps.

Claims checked: the path-following errors x_b/p, y_b/p converge (Theorem 1), the current estimate converges to the
true current (``COG-eq:obs``) and re-converges after the zig-zag's switch, u_r -> u_rd, v_r stays bounded and C_r stays
bounded away from zero (Condition 1). The co-simulation holds the commands over each macro step (expanded in the
plant's velocities), so the errors settle at a small residual instead of exactly zero, first order in the step: at
h = 0.02 s the asserted bound is 1 mm over the last 100 s, against initial errors of ~160 m. The error-controlled
default takes steps up to 0.5 s once the loop is quiet: its residual on the sine is larger, 4.0e-3 m at most over
600-1200 s (1e-12 m on the zig-zag's straight last segment); asserted below 5 mm over the last quarter.
"""

from __future__ import annotations

import numpy as np
import pytest

from vesselpf.cases import SINE, ZIGZAG
from vesselpf.runner import simulate

pytestmark = pytest.mark.slow  # full-length runs of both case studies

LAST = 100.0  # [s] window at the end of the run in which the converged bounds are asserted
SETTLED = 1e-3  # [m] bound on |x_b/p|, |y_b/p| over that window (measured ~1e-4 m, see the module docstring)


ADAPTIVE_SETTLED = 5e-3  # [m] bound on |x_b/p|, |y_b/p| over the last quarter, error-controlled default


@pytest.fixture(scope="module")
def sine():
    return simulate("sine", step=SINE.step)


@pytest.fixture(scope="module")
def zigzag():
    return simulate("zigzag", step=ZIGZAG.step)


@pytest.mark.parametrize("case", [SINE, ZIGZAG], ids=["sine", "zigzag"])
def test_default_error_controlled_run(case):
    r = simulate(case.name)
    assert r.complete and r.time[-1] == pytest.approx(case.stop_time) and r.step is None
    log = r.step_log
    assert sum(log.sizes) == pytest.approx(case.stop_time) and len(log.sizes) < 10_000
    last = window(r, 0.75 * case.stop_time)
    xbp, ybp = np.abs(r["controller.x_bp"][last]), np.abs(r["controller.y_bp"][last])
    report(case.name + " error-controlled", max_x_bp=xbp.max(), max_y_bp=ybp.max(), steps=len(log.sizes))
    assert xbp.max() < ADAPTIVE_SETTLED and ybp.max() < ADAPTIVE_SETTLED
    assert r["controller.C_r"].min() > 0.1


def window(res, t0, t1=np.inf):
    return (res.time >= t0) & (res.time <= t1)


def assert_bounded(res, name, case):
    """Bounded, not growing: finite everywhere and the last half of the run never exceeds the first half's peak."""
    v = np.abs(res[name])
    assert np.all(np.isfinite(v))
    half = res.time >= case.stop_time / 2
    assert v[half].max() <= v[~half].max()


def report(name, **values):
    print(f"\n[{name}] " + ", ".join(f"{k} = {v:.4g}" for k, v in values.items()))


def test_sine_full_run(sine):
    r, c = sine, SINE
    assert r.complete and r.time[-1] == pytest.approx(c.stop_time)
    assert r.step == c.step
    end = window(r, c.stop_time - LAST)
    xbp, ybp = np.abs(r["controller.x_bp"]), np.abs(r["controller.y_bp"])
    ex = np.abs(r["observer.Vx_hat"] - r["current.V_x"])
    ey = np.abs(r["observer.Vy_hat"] - r["current.V_y"])
    report(
        "sine",
        x_bp0=xbp[0],
        y_bp0=ybp[0],
        max_x_bp_last100=xbp[end].max(),
        max_y_bp_last100=ybp[end].max(),
        max_current_error_last100=max(ex[end].max(), ey[end].max()),
        max_u_err_last100=np.abs(r["plant.u_r"][end] - c.gains.u_rd).max(),
        max_abs_v_r=np.abs(r["plant.v_r"]).max(),
        min_C_r=r["controller.C_r"].min(),
        wall_time=r.wall_time,
    )
    bound = SETTLED
    assert xbp[0] > 100 and ybp[0] > 100
    assert xbp[end].max() < bound and ybp[end].max() < bound
    np.testing.assert_allclose(r["current.V_x"], c.current1[0])
    assert ex[end].max() < 1e-3 and ey[end].max() < 1e-3
    assert np.abs(r["plant.u_r"][end] - c.gains.u_rd).max() < 1e-2
    assert_bounded(r, "plant.v_r", c)
    assert r["controller.C_r"].min() > 0.1
    assert np.all(np.isfinite(r["controller.theta"])) and np.all(np.diff(r["controller.theta"][end]) > 0)


def test_zigzag_full_run(zigzag):
    r, c = zigzag, ZIGZAG
    assert r.complete and r.time[-1] == pytest.approx(c.stop_time)
    switched = r["current.switched"] > 0.5
    assert switched[-1] and not switched[0]
    t_switch = r.time[np.argmax(switched)]
    theta_at_switch = r["controller.theta"][np.argmax(switched)]
    # the switch happens when theta reaches the corner (latched), within one output interval of travel
    assert theta_at_switch >= c.switch_theta
    assert theta_at_switch - c.switch_theta < 2 * c.gains.u_rd * c.output_interval
    before = window(r, t_switch - 60.0, t_switch - c.output_interval)
    end = window(r, c.stop_time - LAST)
    e1 = np.hypot(r["observer.Vx_hat"] - c.current1[0], r["observer.Vy_hat"] - c.current1[1])
    e2 = np.hypot(r["observer.Vx_hat"] - c.current2[0], r["observer.Vy_hat"] - c.current2[1])
    xbp, ybp = np.abs(r["controller.x_bp"]), np.abs(r["controller.y_bp"])
    report(
        "zigzag",
        t_switch=t_switch,
        theta_end=r["controller.theta"][-1],
        current_error_before_switch=e1[before].max(),
        peak_current_error_after_switch=e2[r.time >= t_switch].max(),
        current_error_last100=e2[end].max(),
        max_x_bp_last100=xbp[end].max(),
        max_y_bp_last100=ybp[end].max(),
        peak_y_bp_after_switch=ybp[r.time >= t_switch].max(),
        max_abs_v_r=np.abs(r["plant.v_r"]).max(),
        min_C_r=r["controller.C_r"].min(),
        wall_time=r.wall_time,
    )
    assert e1[before].max() < 1e-3  # converged to the first current before the switch
    assert e2[r.time >= t_switch].max() > 0.3  # the switch is a real disturbance ...
    assert e2[end].max() < 1e-3  # ... and the estimate re-converges to the second current
    bound = SETTLED
    assert xbp[end].max() < bound and ybp[end].max() < bound
    assert np.abs(r["plant.u_r"][end] - c.gains.u_rd).max() < 1e-2
    assert_bounded(r, "plant.v_r", c)
    assert r["controller.C_r"].min() > 0.1
