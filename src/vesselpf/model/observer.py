"""Ocean-current observer ``COG-eq:obs`` (Aguiar & Pascoal; as in Moe et al. 2014), initialised as ``eq:estim``.

The observer runs on the kinematics of whatever point it is fed (the plant's CG here): the current is uniform
and irrotational, so V_x, V_y are the same at every point of the hull.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

from .plant import kinematics
from .sampled_motion import MotionTrend, relative_displacement


@dataclass(frozen=True)
class ObserverGains:
    """Positive gains k_x1, k_y1 (position injection) and k_x2, k_y2 (current estimate) of ``COG-eq:obs``."""

    kx1: float = 1.0
    ky1: float = 1.0
    kx2: float = 0.1
    ky2: float = 0.1

    def validate(self) -> ObserverGains:
        for name in ("kx1", "ky1", "kx2", "ky2"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"observer gain {name} = {value!r} must be finite and positive")
        return self


class CurrentEstimate(NamedTuple):
    """What the controller needs of the observer: the current estimate, its rate and the known part of its second
    derivative (``ddVx_known = -k_x2 k_x1 x~``; the rest, k_x2 V~_x, is unknown). Field names are the FMU variables."""

    Vx_hat: float
    Vy_hat: float
    dVx_hat: float
    dVy_hat: float
    ddVx_known: float
    ddVy_known: float


class Estimate(NamedTuple):
    """Observer outputs: estimates, their rates, and the part of the second derivatives known without V_c.

    dVx = k_x2 x~ is known; ddVx = k_x2 (x' - xhat') = k_x2 (V_x - Vx_hat) - k_x2 k_x1 x~ has the unknown part
    k_x2 V~_x, so ddVx_known = -k_x2 k_x1 x~ (likewise for y). Field names are the observer FMU's outputs.
    """

    x_hat: float
    y_hat: float
    Vx_hat: float
    Vy_hat: float
    dx_hat: float
    dy_hat: float
    dVx_hat: float
    dVy_hat: float
    ddVx_known: float
    ddVy_known: float

    @property
    def current(self) -> CurrentEstimate:
        """The six fields the controller uses."""
        return CurrentEstimate(self.Vx_hat, self.Vy_hat, self.dVx_hat, self.dVy_hat, self.ddVx_known, self.ddVy_known)


def initial_state(x: float, y: float) -> tuple[float, float, float, float]:
    """``eq:estim``: estimate at the measured position, current estimate zero."""
    return (x, y, 0.0, 0.0)


def observer_rhs(k: ObserverGains, state, x, y, psi, u, v):
    """d/dt (xhat, yhat, Vx_hat, Vy_hat), ``COG-eq:obs``, for measured position, heading and relative velocity."""
    xh, yh, Vxh, Vyh = state
    ex, ey = x - xh, y - yh
    xd, yd = kinematics(u, v, psi, Vxh, Vyh)
    return (xd + k.kx1 * ex, yd + k.ky1 * ey, k.kx2 * ex, k.ky2 * ey)


def estimate(k: ObserverGains, state, x, y, psi, u, v) -> Estimate:
    """Outputs of the observer at one instant (see :class:`Estimate`)."""
    xh, yh, Vxh, Vyh = state
    ex, ey = x - xh, y - yh
    dx, dy, dVx, dVy = observer_rhs(k, state, x, y, psi, u, v)
    return Estimate(xh, yh, Vxh, Vyh, dx, dy, dVx, dVy, -k.kx2 * k.kx1 * ex, -k.ky2 * k.ky1 * ey)


def held_turn(psi: float, r: float, dt: float) -> tuple[float, float]:
    """(int cos psi, int sin psi) over [0, dt] for psi(t) = psi + r t: the kinematics at a held yaw rate, in the
    form 2 sin(r dt / 2) / r (cos, sin)(psi + r dt / 2), exact and free of cancellation as r -> 0."""
    half = 0.5 * r * dt
    scale = dt * (math.sin(half) / half if abs(half) > 1e-8 else 1.0 - half * half / 6.0)
    mid = psi + half
    return scale * math.cos(mid), scale * math.sin(mid)


def carried_pose(x, y, psi, u, v, r, Vx, Vy, dt: float) -> tuple[float, float, float]:
    """The measured pose carried forward over ``dt`` by the kinematics at held velocities, yaw rate and current
    (x, y)' = R(psi) [u_r, v_r] + V, psi' = r (for an input that reaches the observer ``dt`` late)."""
    cx, sx = held_turn(psi, r, dt)
    return x + u * cx - v * sx + Vx * dt, y + u * sx + v * cx + Vy * dt, psi + r * dt


def _decay_integrals(k: float, dt: float) -> tuple[float, float, float]:
    """(e^-k dt, int_0^dt e^-k t dt, int_0^dt (1 - e^-k t) dt) without cancellation for small k dt."""
    a = k * dt
    f = math.exp(-a)
    one_minus = -math.expm1(-a)
    rest = (a + math.expm1(-a)) / k if a > 1e-3 else dt * a * (0.5 - a / 6.0 + a * a / 24.0)
    return f, one_minus / k, rest


def predicted_step(k: ObserverGains, state, x, y, psi, u, v, r, dt: float):
    """The observer ``COG-eq:obs`` over one communication step with the measured pose carried along between samples.

    Between samples the measurement is predicted by the observer's own kinematics at the held velocities and yaw
    rate, (x, y)' = R(psi) [u_r, v_r] + V_hat, psi' = r: the prediction and the estimate then move alike, the
    innovation x - x_hat decays as e^(-k_x1 t) and V_hat integrates k_x2 times it, all in closed form. Only the sample
    at the next communication point brings new information, so a long step loses nothing to a held (stale) pose.
    """
    xh, yh, Vxh, Vyh = state
    cx, sx = held_turn(psi, r, dt)
    dx = u * cx - v * sx  # int R(psi) nu_r: x component
    dy = u * sx + v * cx
    ex, ey = x - xh, y - yh
    fx, gx, rx = _decay_integrals(k.kx1, dt)
    fy, gy, ry = _decay_integrals(k.ky1, dt)
    Vx1 = Vxh + k.kx2 * ex * gx
    Vy1 = Vyh + k.ky2 * ey * gy
    x_pred = x + dx + Vxh * dt + k.kx2 * ex * rx / k.kx1  # int V_hat dt = V_hat dt + k_x2 e int (1 - e^-k1 t)/k1
    y_pred = y + dy + Vyh * dt + k.ky2 * ey * ry / k.ky1
    return (x_pred - ex * fx, y_pred - ey * fy, Vx1, Vy1)


def _error_flow(k1: float, k2: float, t: float) -> tuple[float, float, float]:
    """(e^(s t), C, S) with exp(A t) = e^(s t) ((C - s S) I + S A) for A = [[-k1, -1], [k2, 0]], s = -k1 / 2:
    C = cosh(q t), S = sinh(q t) / q with q^2 = k1^2 / 4 - k2 (cos, sin for q^2 < 0; series near q = 0)."""
    s = -0.5 * k1
    q2 = s * s - k2
    z = q2 * t * t
    if abs(z) < 1e-4:
        C, S = 1.0 + z / 2.0 + z * z / 24.0, t * (1.0 + z / 6.0 + z * z / 120.0)
    elif q2 > 0:
        q = math.sqrt(q2)
        C, S = math.cosh(q * t), math.sinh(q * t) / q
    else:
        q = math.sqrt(-q2)
        C, S = math.cos(q * t), math.sin(q * t) / q
    return math.exp(s * t), C, S


def trend_step(k: ObserverGains, state, x, y, psi, u, v, r, trend: MotionTrend, dt: float):
    """The observer ``COG-eq:obs`` over one communication step with the measured pose carried along by the motion
    the last two samples show (:mod:`vesselpf.model.sampled_motion`): velocities extrapolated at their rates, the
    position moved by the current seen, V_seen. The relative motion is common to the prediction and the estimate, so
    the innovation e = x - x_hat and w = V_hat - V_seen obey e' = -k_x1 e - w, w' = k_x2 e: exact in closed form."""
    xh, yh, Vxh, Vyh = state
    dx, dy, _ = relative_displacement(psi, u, v, r, trend.du, trend.dv, trend.dr, dt)
    new = []
    for p, dp, ph, Vh, Vs, k1, k2 in (
        (x, dx, xh, Vxh, trend.Vx, k.kx1, k.kx2),
        (y, dy, yh, Vyh, trend.Vy, k.ky1, k.ky2),
    ):
        f, C, S = _error_flow(k1, k2, dt)
        e0, w0 = p - ph, Vh - Vs
        e1 = f * ((C + 0.5 * k1 * S) * e0 - S * (k1 * e0 + w0))
        w1 = f * ((C + 0.5 * k1 * S) * w0 + S * k2 * e0)
        new.append((p + dp + Vs * dt - e1, Vs + w1))
    (xh1, Vx1), (yh1, Vy1) = new
    return (xh1, yh1, Vx1, Vy1)


def lyapunov_W(k: ObserverGains, state, x, y, Vx, Vy) -> float:
    """W = x~^2 + y~^2 + V~_x^2 / k_x2 + V~_y^2 / k_y2 of section ``COG-subsec:obs`` (non-increasing)."""
    xh, yh, Vxh, Vyh = state
    return (x - xh) ** 2 + (y - yh) ** 2 + (Vx - Vxh) ** 2 / k.kx2 + (Vy - Vyh) ** 2 / k.ky2
