"""The motion between two samples (``model.sampled_motion``) and the observer's step on it (``observer.trend_step``)."""

import math

import pytest

from vesselpf.cases import CASES
from vesselpf.model.integrate import integrate
from vesselpf.model.observer import ObserverGains, held_turn, observer_rhs, trend_step
from vesselpf.model.sampled_motion import MotionTrend, SampleMemory, motion_trend, relative_displacement, remember

START = (10.0, -20.0, 0.4, 3.0, 0.3, 0.02)  # x, y, psi, u_r, v_r, r at the CG
RATES = (0.12, -0.03, 0.004)
CURRENT = (-0.4, 1.0)


def vessel_motion(start, rates, current, dt, substep=1e-3):
    """(x, y, psi, u, v, r) after ``dt`` of a vessel whose velocities change at constant rates in a uniform current
    (fine RK4 of the kinematics, independent of the module under test)."""
    du, dv, dr = rates

    def rate(s):
        _, _, psi, u, v, r = s
        c, sn = math.cos(psi), math.sin(psi)
        return (u * c - v * sn + current[0], u * sn + v * c + current[1], r, du, dv, dr)

    return integrate(rate, start, dt, substep)


@pytest.mark.parametrize("dt", [0.02, 0.5, 3.0])
def test_the_trend_of_two_samples_is_the_motion_between_them(dt):
    after = vessel_motion(START, RATES, CURRENT, dt)
    trend = motion_trend(START, after, dt)
    assert trend[:3] == pytest.approx(RATES, rel=1e-9)
    assert trend[3:] == pytest.approx(CURRENT, abs=1e-8)


def test_relative_displacement_at_held_velocities_is_the_closed_form():
    x, y, psi, u, v, r = START
    for dt, turn_rate in ((0.5, r), (4.0, 0.3)):  # a turn of 1.2 rad takes several substeps
        cx, sx = held_turn(psi, turn_rate, dt)
        dx, dy, psi1 = relative_displacement(psi, u, v, turn_rate, 0.0, 0.0, 0.0, dt)
        assert (dx, dy) == pytest.approx((u * cx - v * sx, u * sx + v * cx), rel=1e-6)
        assert psi1 == pytest.approx(psi + turn_rate * dt, rel=1e-12)


@pytest.mark.parametrize("gains", [ObserverGains(), ObserverGains(kx1=0.2, ky1=3.0, kx2=0.01, ky2=2.25)])
def test_trend_step_is_the_observer_on_the_trend(gains):
    """Closed form against fine RK4 of ``COG-eq:obs`` fed the pose the trend predicts; real, repeated (k1^2 = 4 k2)
    and complex eigenvalues of the innovation's dynamics."""
    trend = MotionTrend(*RATES, *CURRENT)
    state, dt = (10.5, -19.0, 0.1, -0.2), 0.7
    x0, y0, psi0, u0, v0, r0 = START

    def rate(s):
        tau, xh, yh, Vx, Vy, x, y, psi = s
        u, v = u0 + trend.du * tau, v0 + trend.dv * tau
        c, sn = math.cos(psi), math.sin(psi)
        obs = observer_rhs(gains, (xh, yh, Vx, Vy), x, y, psi, u, v)
        return (1.0, *obs, u * c - v * sn + trend.Vx, u * sn + v * c + trend.Vy, r0 + trend.dr * tau)

    want = integrate(rate, (0.0, *state, x0, y0, psi0), dt, 1e-3)[1:5]
    assert trend_step(gains, state, *START, trend, dt) == pytest.approx(want, abs=1e-7)


def test_the_observer_on_the_trend_follows_a_vessel_in_an_unknown_current():
    """Samples of an accelerating vessel in a current the observer does not know: stepping on the trend of the
    samples, the estimate is the continuous observer's to second order in the step; carried along at held velocities
    and V_hat (predict_pose = 1) it is off by the current's error times the step (first order)."""
    from vesselpf.model.observer import predicted_step

    k, stop = CASES["sine"].observer, 20.0

    def run(h, mode):
        s, obs, memory = START, (START[0], START[1], 0.0, 0.0), SampleMemory()
        for n in range(round(stop / h)):
            memory, trend = remember(memory, n * h, s)
            if mode == 2 and trend is not None:
                obs = trend_step(k, obs, *s, trend, h)
            else:
                obs = predicted_step(k, obs, *s, h)
            s = vessel_motion(s, RATES, CURRENT, h, 0.01)
        return obs

    def exact(substep=1e-3):
        def rate(z):
            obs, s = z[:4], z[4:]
            return (*observer_rhs(k, obs, *s[:5]), *vessel_motion_rate(s))

        return integrate(rate, (START[0], START[1], 0.0, 0.0, *START), stop, substep)[:4]

    def vessel_motion_rate(s):
        _, _, psi, u, v, r = s
        c, sn = math.cos(psi), math.sin(psi)
        return (u * c - v * sn + CURRENT[0], u * sn + v * c + CURRENT[1], r, *RATES)

    ref = exact()
    err = {(h, m): max(abs(a - b) for a, b in zip(run(h, m), ref)) for h in (0.5, 0.25) for m in (1, 2)}
    print(f"\nestimate error (h, predict_pose): {err}")
    assert err[0.5, 1] / err[0.25, 1] == pytest.approx(2.0, rel=0.15)  # first order
    assert err[0.5, 2] / err[0.25, 2] > 3.5  # second order
    assert err[0.5, 2] < err[0.5, 1] / 100


def test_memory_keeps_the_sample_before_a_retried_step():
    m, trend = remember(SampleMemory(), 0.0, START)
    assert trend is None and m.before is None
    after = vessel_motion(START, RATES, CURRENT, 0.5)
    m1, trend = remember(m, 0.5, after)
    assert trend == motion_trend(START, after, 0.5)
    retried, again = remember(m1, 0.5, after)  # a step from 0.5 again (a host that retries without a restore)
    assert retried == m1 and again == trend
    plain = SampleMemory(*[list(s) if s else s for s in m1])  # a serialized FMU state gives plain sequences back
    t, motion = remember(plain, 1.0, START)[0].before
    assert t == 0.5 and tuple(motion) == after
