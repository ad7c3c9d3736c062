"""Guidance-controller: surge law, yaw law and allocation give the paper's closed-loop error dynamics."""

import math

import pytest

from vesselpf.model.control import ControlError, Controller, ControllerGains
from vesselpf.model.hull import SUPPLY_VESSEL, cg_to_point
from vesselpf.model.integrate import rk4
from vesselpf.model.observer import ObserverGains, estimate, observer_rhs
from vesselpf.model.paths import SinePath, zigzag_path
from vesselpf.model.plant import generalized_force, plant_rhs

HULL = SUPPLY_VESSEL
GAINS = ControllerGains()
K = ObserverGains()


def closed_loop(ctl, current):
    """Plant + controller + observer with the observer exact (x~ = 0, V_hat = V): a monolithic rhs."""

    def rhs(z):
        s, obs, theta = z[:6], z[6:10], z[10]
        e = estimate(K, obs, *s[:5])
        c = ctl.evaluate(theta, s, e.current)
        return plant_rhs(HULL, s, (c.X, c.Y, c.N), current) + observer_rhs(K, obs, *s[:5]) + (c.theta_dot,)

    return rhs


def start(ctl, current, theta=500.0):
    p = ctl.path.point(theta)
    pivot = (p.x + 20.0, p.y - 35.0, p.gamma + 0.3, 4.0, 0.2, 0.01)
    s = cg_to_point(pivot, -ctl.eps)
    return tuple(s) + (s[0], s[1], current[0], current[1]) + (theta,)


def diag(ctl, z):
    return ctl.evaluate(z[10], z[:6], estimate(K, z[6:10], *z[:5]).current)


@pytest.mark.parametrize("path", [SinePath(), zigzag_path()], ids=["sine", "zigzag"])
def test_error_dynamics_with_exact_observer(path):
    """u~' = -k_u u~ (COG-eq:utild), psi~' = C_r r~ and r~' = -k1 r~ - k2 C_r psi~ (COG-eq:clstaba with V~ = 0)."""
    ctl = Controller(HULL, path, GAINS)
    Vc = (-0.4, 1.0)
    rhs = closed_loop(ctl, Vc)
    z0 = start(ctl, Vc)
    h = 2e-6  # the yaw loop is fast (k1 = 40 /s): keep the O(h^2 k1^3) difference error small
    zp, zm = rk4(rhs, z0, h), rk4(rhs, z0, -h)
    c0, cp, cm = diag(ctl, z0), diag(ctl, zp), diag(ctl, zm)
    u0 = cg_to_point(z0[:6], ctl.eps)[3]
    du = (cg_to_point(zp[:6], ctl.eps)[3] - cg_to_point(zm[:6], ctl.eps)[3]) / (2 * h)
    assert du == pytest.approx(-GAINS.k_u * (u0 - GAINS.u_rd), rel=1e-6)
    assert (cp.psi_tilde - cm.psi_tilde) / (2 * h) == pytest.approx(c0.C_r * c0.r_tilde, abs=1e-7)
    expected = -GAINS.k1 * c0.r_tilde - GAINS.k2 * c0.C_r * c0.psi_tilde
    assert (cp.r_tilde - cm.r_tilde) / (2 * h) == pytest.approx(expected, rel=1e-5, abs=1e-7)
    # and the path-following errors obey COG-eq:39 / COG-eq:dyegl without perturbation terms
    dx = (cp.x_bp - cm.x_bp) / (2 * h)
    assert dx == pytest.approx(
        -GAINS.k_delta * c0.x_bp / math.sqrt(1 + c0.x_bp**2) + c0.theta_dot * c0.path.kappa * c0.y_bp, rel=1e-6
    )


def test_allocation_reproduces_tau_and_moves_no_sway_at_pivot():
    ctl = Controller(HULL, SinePath(), GAINS)
    m = ctl.model
    T_u, T_r = m.allocate(0.05, -0.002)
    assert (m.gain_u * T_u, m.gain_r * T_r) == pytest.approx((0.05, -0.002))
    X, Y, N = generalized_force(HULL, T_u, T_r)
    assert pytest.approx((HULL.b11 * T_u, HULL.b22 * T_r, HULL.b32 * T_r)) == (X, Y, N)


def test_surge_law_by_hand():
    """COG-eq:tauu (corrected, docs/derivation.md) at a hand-picked state: -F_ur + d11/m11 u_r - k_u (u_r - u_rd)."""
    ctl = Controller(HULL, SinePath(), GAINS)
    p = ctl.path.point(0.0)
    s = cg_to_point((p.x, p.y, p.gamma, 3.0, 0.0, 0.0), -ctl.eps)  # v_p = 0, r = 0 -> F_ur = 0
    c = ctl.evaluate(0.0, s, estimate(K, (s[0], s[1], 0.0, 0.0), *s[:5]).current)
    assert c.tau_u == pytest.approx(95070 / 7.22e6 * 3.0 - 0.1 * (3.0 - 5.0), rel=1e-12)
    assert c.T_u == pytest.approx(c.tau_u * 7.22e6, rel=1e-12)
    assert (c.x_bp, c.y_bp) == pytest.approx((0.0, 0.0), abs=1e-9)


def test_undefined_g_is_an_error_naming_the_estimate():
    ctl = Controller(HULL, zigzag_path(), GAINS)
    p = ctl.path.point(100.0)
    s = cg_to_point((p.x, p.y, p.gamma, 5.0, 0.0, 0.0), -ctl.eps)
    # a current estimate of 6 m/s across the path (> u_td = 5 m/s)
    VN = 6.0
    e = estimate(K, (s[0], s[1], -VN * math.sin(p.gamma), VN * math.cos(p.gamma)), *s[:5])
    with pytest.raises(ControlError, match="VN_hat") as info:
        ctl.evaluate(100.0, s, e.current)
    assert info.value.variable == "VN_hat" and info.value.value == pytest.approx(VN)


def test_non_positive_Cr_is_an_error():
    """C_r = 1 + X(u) u_rd/(u_rd^2 + v^2) + ... < 0 at u_r = 10 m/s for this hull."""
    ctl = Controller(HULL, zigzag_path(), GAINS)
    p = ctl.path.point(100.0)
    s = cg_to_point((p.x, p.y, p.gamma, 10.0, 0.0, 0.0), -ctl.eps)
    with pytest.raises(ControlError, match="C_r"):
        ctl.evaluate(100.0, s, estimate(K, (s[0], s[1], 0.0, 0.0), *s[:5]).current)


@pytest.mark.parametrize("name", ["u_rd", "k1", "mu", "k_delta"])
def test_invalid_gains_are_named(name):
    with pytest.raises(ControlError, match=name):
        Controller(HULL, SinePath(), ControllerGains(**{name: -1.0}))


def test_the_delay_prediction_refuses_absurd_sensitivities_naming_them():
    """The controller's prediction over a transfer delay integrates the plant's expanded commands as the plant does:
    a sensitivity that would need more RK4 substeps than the work bound is named, as the plant names it."""
    ctl = Controller(HULL, SinePath(), GAINS)
    meas = (0.0, 0.0, 0.1, 5.0, 0.0, 0.0)
    sane = ctl.predict_measurement(meas, 0.0, 0.0, 1e5, 0.01, ctl.sensitivities(meas), 0.02)
    assert all(math.isfinite(v) for v in sane)
    with pytest.raises(ValueError, match=r"dT_r_dr = -1e\+25\).*stable at RK4 substeps up to") as info:
        ctl.predict_measurement(meas, 0.0, 0.0, 1e5, 0.01, (0.0, 0.0, 0.0, -1e25), 0.02)
    assert "max_substep" not in str(info.value)
