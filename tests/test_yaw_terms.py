"""The generated guidance / yaw-rate reference: exact derivatives, checked against finite differences and the print."""

import itertools
import math
import random

import pytest

from vesselpf.derivation import yaw_reference
from vesselpf.derivation.printed import printed_yaw_reference
from vesselpf.model.hull import SUPPLY_VESSEL, PivotModel
from vesselpf.model.paths import SinePath
from vesselpf.model.plant import kinematics
from vesselpf.model.yaw_terms import yaw_terms

MODEL = PivotModel(SUPPLY_VESSEL.at_pivot())
PATH = SinePath()
FIXES = ("kappa_sign", "dVN_sign", "dgdb_factor")


def random_state(rng, theta=None):
    """A state in the controller's domain: theta, pivot motion near the path, observer signals."""
    theta = rng.uniform(0, 5000) if theta is None else theta
    p = PATH.point(theta)
    return dict(
        theta=theta,
        x=p.x + rng.uniform(-80, 80),
        y=p.y + rng.uniform(-80, 80),
        psi=p.gamma + rng.uniform(-1, 1),
        u=rng.uniform(0.5, 6),
        v=rng.uniform(-0.5, 0.5),
        r=rng.uniform(-0.05, 0.05),
        du=rng.uniform(-0.3, 0.3),
        Vx=rng.uniform(-1, 1),
        Vy=rng.uniform(-1, 1),
        dVx=rng.uniform(-0.1, 0.1),
        dVy=rng.uniform(-0.1, 0.1),
        ddVx=rng.uniform(-0.01, 0.01),
        ddVy=rng.uniform(-0.01, 0.01),
    )


PARAMS = dict(u_rd=5.0, mu=1000.0, k_delta=1.0, aX=MODEL.aX, bX=MODEL.bX, aY=MODEL.aY, bY=MODEL.bY)


def terms(s):
    p = PATH.point(s["theta"])
    return yaw_terms(
        p.x,
        p.y,
        p.gamma,
        p.kappa,
        p.dkappa,
        s["x"],
        s["y"],
        s["psi"],
        s["u"],
        s["v"],
        s["r"],
        s["du"],
        s["Vx"],
        s["Vy"],
        s["dVx"],
        s["dVy"],
        s["ddVx"],
        s["ddVy"],
        **PARAMS,
    )


def along_known_flow(s, tau):
    """The state moved by tau along the known closed-loop vector field (true current replaced by its estimate)."""
    t = terms(s)
    xd, yd = kinematics(s["u"], s["v"], s["psi"], s["Vx"], s["Vy"])
    vd = MODEL.X(s["u"]) * s["r"] + MODEL.Y(s["u"]) * s["v"]
    rates = dict(
        theta=t.theta_dot,
        x=xd,
        y=yd,
        psi=s["r"],
        u=s["du"],
        v=vd,
        Vx=s["dVx"],
        Vy=s["dVy"],
        dVx=s["ddVx"],
        dVy=s["ddVy"],
    )
    return {k: s[k] + tau * rates.get(k, 0.0) for k in s}


def ddt(f, s, h=1e-4):
    return (f(along_known_flow(s, h)) - f(along_known_flow(s, -h))) / (2 * h)


@pytest.mark.parametrize("seed", range(8))
def test_heading_error_rate_is_Cr_times_rate_error(seed):
    """psi~' = r - psi_d' = C_r (r - r_d) along the known flow, for any r (Condition 1 and COG-eq:rdgl)."""
    s = random_state(random.Random(seed))
    for r in (s["r"], -0.03, 0.04):
        s["r"] = r
        t = terms(s)
        assert t.C_r > 0
        psi_d_rate = ddt(lambda z: terms(z).psi_d, s)
        assert r - psi_d_rate == pytest.approx(t.C_r * (r - t.r_d), abs=1e-8)


@pytest.mark.parametrize("seed", range(8))
def test_rd_dot_is_the_known_time_derivative_of_rd(seed):
    s = random_state(random.Random(100 + seed))
    t = terms(s)
    assert ddt(lambda z: terms(z).r_d, s) == pytest.approx(t.r_d_dot, rel=1e-6, abs=1e-10)


def test_rd_does_not_depend_on_r_or_accelerations():
    """No algebraic loop: r_d uses no r, u_r', V_hat'' (the feedforward r_d' does)."""
    s = random_state(random.Random(7))
    base = terms(s)
    for key, value in (("r", 0.2), ("du", 1.0), ("ddVx", 0.5), ("ddVy", -0.5)):
        t = terms({**s, key: value})
        assert (t.r_d, t.C_r, t.psi_d) == (base.r_d, base.C_r, base.psi_d)
        assert t.r_d_dot != base.r_d_dot


def test_theta_dot_and_errors_match_guidance():
    s = random_state(random.Random(3))
    t = terms(s)
    p = PATH.point(s["theta"])
    c, sn = math.cos(p.gamma), math.sin(p.gamma)
    assert t.x_bp == pytest.approx(c * (s["x"] - p.x) + sn * (s["y"] - p.y))
    assert t.y_bp == pytest.approx(-sn * (s["x"] - p.x) + c * (s["y"] - p.y))
    assert t.delta == pytest.approx(math.sqrt(1000 + t.x_bp**2 + t.y_bp**2))
    # g solves u_td g / sqrt(Delta^2 + (y + g)^2) = V_N_hat
    utd = math.hypot(5.0, s["v"])
    assert utd * t.g / math.hypot(t.delta, t.y_bp + t.g) == pytest.approx(t.VN, rel=1e-12)
    assert math.copysign(1, t.g) == math.copysign(1, t.VN)


@pytest.mark.parametrize("seed", range(6))
def test_printed_formulas_differ_by_exactly_three_typos(seed):
    """Printed Condition 1 equals the exact C_r; the printed r_d needs all three corrections of docs/derivation.md."""
    s = random_state(random.Random(200 + seed))
    s["psi"] = PATH.point(s["theta"]).gamma + 0.2
    t = terms(s)
    p = PATH.point(s["theta"])
    args = dict(
        xp=p.x,
        yp=p.y,
        gam=p.gamma,
        kap=p.kappa,
        **{k: s[k] for k in ("x", "y", "psi", "u", "v", "Vx", "Vy", "dVx", "dVy")},
        **PARAMS,
    )
    C_r, r_d = printed_yaw_reference(**args, fixes=FIXES)
    assert C_r == pytest.approx(t.C_r, rel=1e-12)
    assert r_d == pytest.approx(t.r_d, rel=1e-9, abs=1e-13)
    for n in range(3):  # any incomplete set of corrections leaves a visible error
        for subset in itertools.combinations(FIXES, n):
            assert abs(printed_yaw_reference(**args, fixes=subset)[1] - t.r_d) > 1e-7


@pytest.mark.slow
def test_generated_module_is_up_to_date():
    """yaw_terms.py is exactly what the derivation produces from guidance.py today (about a second)."""
    assert yaw_reference.generate() == yaw_reference.target().read_text()
