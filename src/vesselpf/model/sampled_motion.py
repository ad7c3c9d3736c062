"""The vessel's motion between two samples, for components that see the plant only at communication points.

The observer and the controller integrate over a communication step with the measured pose (x, y, psi) and
velocities (u_r, v_r, r) sampled at its start. Carrying the pose along at the held velocities and the *estimated*
current (``predict_pose = 1``) is exact only for a vessel that neither accelerates nor sits in a current other than
the estimate; while the observer converges (V_hat far from V_c) or the thrust is saturated (a long acceleration),
each step then misses (V_c - V_hat) h and a h^2 / 2 of the motion, and the observer's estimate and the path variable
take an error of first order in h (docs/master.md). The last two samples tell both: the velocity rates
(nu_r(t_n) - nu_r(t_n-1)) / h and the current that moved the vessel, V_seen = (p(t_n) - p(t_n-1) - int R(psi)
nu_r dt) / h. :func:`motion_trend` measures them, :func:`relative_displacement` carries the motion on with them
(``predict_pose = 2``, the default).

Plain floats (no numpy): this code runs inside the observer and controller FMUs.
"""

from __future__ import annotations

import math
from typing import NamedTuple

from .plant import kinematics

#: ``predict_pose`` of the observer and controller FMUs that carries the measured motion on over a step by the trend of
#: the last two samples (their default): each of the six inputs then follows the linear extrapolation of its samples
#: to first order, which a master's error estimate can take instead of the hold (``StepControl.predicted``)
PREDICT_BY_TREND = 2
#: largest heading change [rad] over one panel of :func:`relative_displacement`
_TURN_PER_PANEL = 0.2
#: 3-point Gauss-Legendre rule on [0, 1]: nodes and weights (exact for polynomials of degree 5)
_GAUSS = ((0.5 - 0.5 * math.sqrt(0.6), 5.0 / 18.0), (0.5, 8.0 / 18.0), (0.5 + 0.5 * math.sqrt(0.6), 5.0 / 18.0))


class MotionTrend(NamedTuple):
    """What the last two samples show: velocity rates at the CG and the current that moved the vessel."""

    du: float  # du_r/dt [m/s2]
    dv: float  # dv_r/dt [m/s2]
    dr: float  # dr/dt [rad/s2]
    Vx: float  # current seen over the last step [m/s]
    Vy: float


def relative_displacement(psi, u, v, r, du, dv, dr, dt: float) -> tuple[float, float, float]:
    """(int R(psi) [u_r, v_r] dt over [0, dt] (x, y components), psi(dt)) for velocities linear in time from
    (u, v, r) with rates (du, dv, dr), psi(t) = psi + r t + dr t^2 / 2: the vessel's way through the water (Gauss-
    Legendre quadrature, panels of at most 0.2 rad of turn)."""
    turn = max(abs(r), abs(r + dr * dt)) * dt
    n = max(1, math.ceil(turn / _TURN_PER_PANEL))
    h = dt / n
    dx = dy = 0.0
    for i in range(n):
        for node, weight in _GAUSS:
            tau = (i + node) * h
            ex, ey = kinematics(u + du * tau, v + dv * tau, psi + (r + 0.5 * dr * tau) * tau, 0.0, 0.0)
            dx += weight * ex
            dy += weight * ey
    return dx * h, dy * h, psi + (r + 0.5 * dr * dt) * dt


def motion_trend(before, after, dt: float) -> MotionTrend:
    """The trend between the samples ``before`` and ``after`` = (x, y, psi, u_r, v_r, r) at the CG, ``dt`` [s] apart
    (> 0): the velocities' rates, and the current that, with the relative motion interpolated linearly between the
    samples, moved the vessel from one position to the other."""
    du, dv, dr = ((a - b) / dt for a, b in zip(after[3:6], before[3:6]))
    dx, dy, _ = relative_displacement(before[2], before[3], before[4], before[5], du, dv, dr, dt)
    return MotionTrend(du, dv, dr, (after[0] - before[0] - dx) / dt, (after[1] - before[1] - dy) / dt)


class SampleMemory(NamedTuple):
    """The last two samples (time, CG motion) a component stepped from: what :func:`remember` keeps."""

    last: tuple | None = None  # (t, motion)
    before: tuple | None = None


def previous(memory: SampleMemory, t: float, sample) -> tuple[SampleMemory, tuple | None]:
    """The memory after a step from ``t`` with ``sample``, and the (time, sample) before it (None for the first step).
    A step retried from the same ``t`` (after a rejected one) keeps the earlier sample."""
    before = memory.before if memory.last is not None and memory.last[0] == t else memory.last
    new = SampleMemory((t, tuple(sample) if isinstance(sample, (tuple, list)) else sample), before)
    return new, (before if before is not None and t > before[0] else None)


def remember(memory: SampleMemory, t: float, motion) -> tuple[SampleMemory, MotionTrend | None]:
    """:func:`previous` for the CG motion, with the trend from the sample before (None for the first step)."""
    new, before = previous(memory, t, motion)
    if before is None:
        return new, None
    return new, motion_trend(before[1], motion, t - before[0])
