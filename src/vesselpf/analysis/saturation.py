"""Gains of the guidance-controller for real actuator limits, and the compatibility test of ``vesselpf check``.

The analysis (docs/saturation-design.md) linearises the closed loop at the pivot point on a straight path at
u_r = u_rd, breaks it at the rudder and compares it with what the steering gear can do:

* the rate limit R with the command saturated to +-delta_max acts as a describing function N(x), x = omega A / R,
  A <= delta_max; it is linear for x <= 1 and lags by up to 90 degrees above (:func:`rate_limiter_df`);
* the far-field gains (k1, k2) are a critically damped yaw-error pair whose heading-loop crossover
  sqrt(2 + sqrt 5) omega_0 is the full-scale rate-limit onset R / delta_max;
* the look-ahead constant mu is the smallest whose line-of-sight turn-in asks at most half the rudder angle and
  half the rudder rate (:func:`los_turn_in_demand`);
* near the origin the gains are raised by a bounded boost (``ControllerGains.k1_boost`` ...), for accuracy under
  the co-simulation's sampling; its size is bounded so that its own oscillation at the near-field crossover keeps
  the describing-function phase margin above 45 degrees.

numpy only (never inside an FMU).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from functools import lru_cache

import numpy as np

from ..model.actuators import INF, ActuatorLimits, servo_advance
from ..model.control import ControllerGains
from ..model.hull import PivotModel, Vessel

#: crossover of L(s) = (2 w0 s + w0^2) / s^2 (critically damped yaw-error pair) in units of w0
CROSSOVER_PER_OMEGA = math.sqrt(2.0 + math.sqrt(5.0))


# -- hull at the operating point ---------------------------------------------------------------------------------
@dataclass(frozen=True)
class YawModel:
    """Linear sway-yaw model of ``COG-eq:dynsys`` at u_r = u (pivot point):
    v' = X r + Y v, r' = a_v v - a_r r + b delta."""

    u: float
    X: float
    Y: float
    a_v: float  # dF_r/dv_r [1/(m s)]
    a_r: float  # -dF_r/dr [1/s] (yaw damping, > 0)
    b: float  # yaw acceleration per rad of rudder [1/s^2]
    C_ref: float  # C_r of Condition 1 on the path at v_r = 0: 1 + X(u)/u

    @property
    def a_turn(self) -> float:
        """Yaw damping of a steady turn, sway included: r' = -a_turn r + b delta with v_r = -X r / Y."""
        return self.a_r + self.a_v * self.X / self.Y


def yaw_model(hull_cg: Vessel, u: float) -> YawModel:
    m = PivotModel(hull_cg.at_pivot())
    return YawModel(u, m.X(u), m.Y(u), m.F_r(u, 1.0, 0.0), -m.F_r(u, 0.0, 1.0), m.gain_r, 1.0 + m.X(u) / u)


# -- the linearised loop, broken at the rudder -------------------------------------------------------------------
def loop_matrices(model: YawModel, gains: ControllerGains):
    """(A, B, K): x = (y_b/p, psi, v_r, r) on a straight path without current; delta_c = K x is the paper's law
    (``COG-eq:tau_rgl`` with r_d, its feedforward and the guidance ``COG-eq:psidgl`` linearised, Delta = sqrt(mu))
    with the gains near the origin (k1 + k1_boost, k2 + k2_boost)."""
    u, X, Y, b, C = model.u, model.X, model.Y, model.b, model.C_ref
    D = math.sqrt(gains.mu)
    A = np.array([[0, u, 1, 0], [0, 0, 0, 1], [0, 0, Y, X], [0, 0, model.a_v, -model.a_r]], float)
    B = np.array([0, 0, 0, b], float)
    psi_d = np.array([-1 / D, 0, -1 / u, 0])  # -atan(v/u) - atan(y/Delta)
    A0 = np.array([0, -u / D, -Y / u - 1 / D, 0])  # psi_d' = A0 x + (1 - C) r
    r_d = A0 / C
    r_d_dot = (A0 @ A) / C
    F_r = np.array([0, 0, model.a_v, -model.a_r])
    k1, k2 = gains.k1 + gains.k1_boost, gains.k2 + gains.k2_boost
    K = (-F_r + r_d_dot - k1 * (np.array([0, 0, 0, 1]) - r_d) - k2 * C * (np.array([0, 1, 0, 0]) - psi_d)) / b
    return A, B, K


def loop_response(model: YawModel, gains: ControllerGains, w: np.ndarray) -> np.ndarray:
    """L(j w) with the negative-feedback sign (closed loop 1 + L)."""
    A, B, K = loop_matrices(model, gains)
    eye = np.eye(4)
    return np.array([-(K @ np.linalg.solve(1j * wi * eye - A, B)) for wi in np.atleast_1d(w)])


def crossover(model: YawModel, gains: ControllerGains) -> tuple[float, float]:
    """(omega_c, phase margin [deg]) at the highest gain crossover of L."""
    w = np.logspace(-5, 4, 4000)
    mag = np.abs(loop_response(model, gains, w))
    above = np.nonzero(mag >= 1.0)[0]
    if above.size == 0:
        return 0.0, 180.0
    i = above[-1]
    if i + 1 >= w.size:
        return float(w[-1]), float(180 + np.degrees(np.angle(loop_response(model, gains, w[-1:])[0])))
    lo, hi = math.log(w[i]), math.log(w[i + 1])
    for _ in range(60):  # bisection on log w for |L| = 1
        mid = 0.5 * (lo + hi)
        if abs(loop_response(model, gains, np.array([math.exp(mid)]))[0]) >= 1.0:
            lo = mid
        else:
            hi = mid
    wc = math.exp(0.5 * (lo + hi))
    return wc, float(180.0 + np.degrees(np.angle(loop_response(model, gains, np.array([wc]))[0])))


def closed_loop_poles(model: YawModel, gains: ControllerGains) -> np.ndarray:
    A, B, K = loop_matrices(model, gains)
    return np.sort_complex(np.linalg.eigvals(A + np.outer(B, K)))


# -- the rate limiter as a describing function -------------------------------------------------------------------
@lru_cache(maxsize=4096)
def rate_limiter_df(x: float, samples: int = 2000) -> complex:
    """First-harmonic gain N of a pure rate limit R driven by A sin(w t), as a function of x = w A / R.

    N = 1 for x <= 1. Computed from the periodic steady state of the exact law (:func:`servo_advance`); for
    x >= ~1.9 the output is a triangle wave, |N| = 4/(pi x), arg N = -acos(pi / (2 x)).
    """
    if x <= 1.0:
        return complex(1.0, 0.0)
    rate, h = 1.0 / x, 2.0 * math.pi / samples
    # start on the symmetric periodic solution where the output never catches the input (triangle of amplitude
    # a = pi R / 2, minimum where the rising input crosses -a): the output's mean is only neutrally stable there
    a = 0.5 * math.pi * rate
    y = -a + rate * math.asin(min(1.0, a))
    acc_s, acc_c = 0.0, 0.0
    for k in range(3 * samples):
        y = servo_advance(y, math.sin((k + 0.5) * h), rate, 0.0, h)
        if k >= 2 * samples:
            t = (k + 1) * h
            acc_s += y * math.sin(t)
            acc_c += y * math.cos(t)
    return complex(2.0 / samples * acc_s, 2.0 / samples * acc_c)


def rate_limiter_lag(x: float) -> float:
    """Phase lag [deg] of :func:`rate_limiter_df` (>= 0)."""
    N = rate_limiter_df(round(x, 6))
    return -math.degrees(math.atan2(N.imag, N.real))


def x_for_lag(lag_deg: float) -> float:
    """Largest x = w A / R whose rate-limit lag is at most ``lag_deg``."""
    if lag_deg <= 0:
        return 1.0
    if lag_deg >= 89.9:
        return INF
    lo, hi = 1.0, 2.0
    while rate_limiter_lag(hi) < lag_deg:
        hi *= 2.0
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        if rate_limiter_lag(mid) <= lag_deg:
            lo = mid
        else:
            hi = mid
    return lo


# -- what the guidance asks of the rudder ------------------------------------------------------------------------
def _los_profile(eta: np.ndarray):
    """d^k psi_d / d tau^k, k = 1..3, of the line-of-sight turn-in onto a straight path, in eta = y/sqrt(mu) and
    tau = t u / sqrt(mu) (Delta = sqrt(mu + y^2) of ``COG-eq:Delta`` at x_b/p = 0, vessel on the LOS course:
    y' = -u y / sqrt(Delta^2 + y^2)); closed forms by sympy."""
    e2 = eta * eta
    p1 = eta / (np.sqrt(e2 + 1) * (2 * e2 + 1) ** 1.5)
    p2 = eta * (6 * e2**2 + 4 * e2 - 1) / ((e2 + 1) ** 1.5 * (2 * e2 + 1) ** 3)
    p3 = eta * (48 * e2**4 + 48 * e2**3 - 22 * e2**2 - 24 * e2 + 1) / ((e2 + 1) ** 2.5 * (2 * e2 + 1) ** 4.5)
    return p1, p2, p3


def los_turn_in_demand(model: YawModel, mu: float) -> tuple[float, float]:
    """(max |rudder| [rad], max |rudder rate| [rad/s]) that a perfect heading loop needs to follow the
    line-of-sight turn-in onto a straight path at speed u: delta = (r' + a r) / b with r = psi_d', a the yaw
    damping (with and without the sway response; the larger demand is returned)."""
    eta = np.linspace(0.0, 30.0, 60001)
    p1, p2, p3 = _los_profile(eta)
    s = model.u / math.sqrt(mu)
    best_d = best_r = 0.0
    for a in (model.a_r, model.a_turn):
        best_d = max(best_d, float(np.max(np.abs(s * s * p2 + a * s * p1))) / model.b)
        best_r = max(best_r, float(np.max(np.abs(s**3 * p3 + a * s * s * p2))) / model.b)
    return best_d, best_r


def smallest_look_ahead(model: YawModel, limits: ActuatorLimits, share: float = 0.5, step: float = 500.0) -> float:
    """Smallest mu (a multiple of ``step`` m^2) whose LOS turn-in needs at most ``share`` of delta_max and of R."""
    mu = step
    while mu < 1e9:
        d, r = los_turn_in_demand(model, mu)
        if d <= share * limits.rudder_max and r <= share * limits.rudder_rate:
            return mu
        mu += step
    return INF


# -- the design ----------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Design:
    """Gains for the limits and the numbers they come from."""

    gains: ControllerGains
    omega_far: float  # double pole of the far-field yaw-error pair [rad/s]
    omega_near: float  # double pole near the origin [rad/s]
    crossover_near: float  # crossover of the loop with the near gains [rad/s]
    pm_near: float  # its phase margin (ideal actuator) [deg]
    boost_accel: float  # bound of the boost's yaw acceleration [rad/s^2]
    mu_min: float  # smallest mu from the LOS turn-in demand [m^2]


def design(
    hull_cg: Vessel,
    limits: ActuatorLimits,
    base: ControllerGains,
    omega_near: float = 0.6,
    pm_min: float = 45.0,
    demand_share: float = 0.5,
    mu: float | None = None,
) -> Design:
    """Gains of docs/saturation-design.md for ``limits`` (u_rd, k_u, k_delta taken from ``base``)."""
    model = yaw_model(hull_cg, base.u_rd)
    C, b = model.C_ref, model.b
    if limits.rudder_rate < INF:
        omega_far = limits.rudder_rate / (CROSSOVER_PER_OMEGA * limits.rudder_max)
    else:  # magnitude only: a full-scale swing is possible at any frequency; keep the near-field pair
        omega_far = omega_near
    k1, k2 = 2 * omega_far, omega_far**2 / C**2
    mu_min = smallest_look_ahead(model, limits, demand_share) if limits.rudder_rate < INF else base.mu
    mu = mu_min if mu is None else mu
    K1, K2 = 2 * omega_near, omega_near**2 / C**2
    near = replace(base, k1=k1, k2=k2, mu=mu, k1_boost=max(0.0, K1 - k1), k2_boost=max(0.0, K2 - k2))
    wc, pm = crossover(model, near)
    lag = max(0.0, pm - pm_min - math.degrees(math.atan(wc * limits.rudder_time_constant)))
    x = x_for_lag(lag)
    a_b = min(x * b * limits.rudder_rate / wc, 0.25 * b * limits.rudder_max)
    if not math.isfinite(a_b) or near.k1_boost == 0 or near.k2_boost == 0:
        gains = replace(near, r_layer=INF, psi_layer=INF)
    else:
        gains = replace(near, r_layer=a_b / (2 * near.k1_boost), psi_layer=a_b / (2 * near.k2_boost * C))
    return Design(gains.validate(), omega_far, omega_near, wc, pm, a_b, mu_min)


# -- the check ---------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Compatibility:
    """Numbers of the gains-versus-limits test and a warning per failed item."""

    numbers: dict[str, float]
    warnings: dict[str, str]


def far_gains(gains: ControllerGains) -> ControllerGains:
    """The gains away from the origin (the boost bounded, so it is left out)."""
    return replace(gains, k1_boost=0.0, k2_boost=0.0) if math.isfinite(gains.psi_layer) else gains


def _df_margin(wc: float, pm: float, swing: float, limits: ActuatorLimits) -> tuple[float, float, float]:
    """(x, lag, effective phase margin) of a rudder swing ``swing`` [rad] at the crossover ``wc`` through the rate
    limit (describing function) and the servo lag."""
    x = wc * min(swing, 1e3) / limits.rudder_rate if limits.rudder_rate < INF else 0.0
    lag = rate_limiter_lag(x) if x > 1 else 0.0
    return x, lag, pm - lag - math.degrees(math.atan(wc * limits.rudder_time_constant))


def _far_field(model, gains, limits, pm_min, nums, warn) -> None:
    """(1) the far-field loop with a full-scale rudder swing through the rate limit."""
    wc, pm = crossover(model, far_gains(gains))
    x, lag, pm_eff = _df_margin(wc, pm, limits.rudder_max, limits)
    nums.update(far_crossover=wc, far_phase_margin=pm, far_rate_ratio=x, far_df_lag=lag, far_df_phase_margin=pm_eff)
    if pm_eff < pm_min:
        warn["Actuators: far-field bandwidth"] = (
            f"the yaw loop crosses over at {wc:.4g} rad/s; a full-scale rudder swing there needs "
            f"{x:.3g} x the rate limit, whose lag ({lag:.0f} deg) and the servo's leave a phase margin of "
            f"{pm_eff:.0f} deg < {pm_min:.0f}: expect rate-limit oscillation (lower k1, k2 or raise mu)"
        )


def _look_ahead(model, gains, limits, nums, warn) -> None:
    """(2) the line-of-sight turn-in within delta_max and R."""
    d, r = los_turn_in_demand(model, gains.mu)
    nums.update(los_rudder=d, los_rudder_rate=r)
    if d > limits.rudder_max or r > limits.rudder_rate:
        warn["Actuators: look-ahead"] = (
            f"the line-of-sight turn-in with mu = {gains.mu:.6g} m^2 needs {math.degrees(d):.3g} deg of rudder and "
            f"{math.degrees(r):.3g} deg/s (limits {math.degrees(limits.rudder_max):.3g} deg, "
            f"{math.degrees(limits.rudder_rate):.3g} deg/s): raise mu"
        )


def _boost_layer(model, gains, limits, pm_min, nums, warn) -> None:
    """(3) the boost's own oscillation through the rate limit, and its share of delta_max."""
    wc1, pm1 = crossover(model, gains)
    a_b = gains.k1_boost * min(gains.r_layer, 1e3) + gains.k2_boost * model.C_ref * min(gains.psi_layer, 1e3)
    x1, _, pm1_eff = _df_margin(wc1, pm1, a_b / model.b, limits)
    nums.update(
        near_crossover=wc1, near_phase_margin=pm1, boost_accel=a_b, near_rate_ratio=x1, near_df_phase_margin=pm1_eff
    )
    if pm1_eff < pm_min:
        warn["Actuators: boost layer"] = (
            f"the boosted loop crosses over at {wc1:.4g} rad/s with a rudder swing of "
            f"{math.degrees(a_b / model.b):.3g} deg ({x1:.3g} x the rate limit): phase margin {pm1_eff:.0f} deg "
            f"< {pm_min:.0f}: narrow r_layer/psi_layer or lower the boost"
        )
    if a_b > 0.5 * model.b * limits.rudder_max:
        warn["Actuators: boost authority"] = (
            f"the boost may ask {math.degrees(a_b / model.b):.3g} deg of rudder, more than half of "
            f"{math.degrees(limits.rudder_max):.3g} deg"
        )


def _budgets(hull_cg, model, gains, limits, kappa_max, V_max, step, nums, warn) -> None:
    """(4) the steady turn on the tightest bend, (5) the thrust budget, (6) the sampling of the fastest yaw mode."""
    r_turn = kappa_max * (gains.u_rd + V_max)  # yaw rate of the tightest bend
    d_turn = model.a_turn * r_turn / model.b
    nums.update(turn_rudder=d_turn)
    if d_turn > 0.5 * limits.rudder_max:
        warn["Actuators: steady turn"] = (
            f"the tightest bend needs {math.degrees(d_turn):.3g} deg of rudder in a steady turn, more than half "
            "the limit"
        )
    # linear surge damping at u_rd plus the surge Coriolis force of that turn
    v_turn = -model.X * r_turn / model.Y
    thrust = hull_cg.d11 * gains.u_rd + abs((hull_cg.m22 * v_turn + hull_cg.m23 * r_turn) * r_turn)
    nums.update(thrust_needed=thrust)
    if thrust > limits.thrust_max:
        warn["Actuators: thrust"] = (
            f"holding u_rd = {gains.u_rd:.3g} m/s (and the turn) needs {thrust:.4g} N "
            f"> thrust_max = {limits.thrust_max:.4g} N"
        )
    if step is not None:
        fast = (gains.k1 + gains.k1_boost) * step
        nums.update(sampling=fast)
        if fast >= 1.0:
            warn["Actuators: sampling"] = (
                f"(k1 + k1_boost) h = {fast:.3g} >= 1: the sampled yaw loop is near its stability limit "
                "(about 2 for the paper's gains)"
            )


def compatibility(
    hull_cg: Vessel,
    gains: ControllerGains,
    limits: ActuatorLimits,
    kappa_max: float = 0.0,
    V_max: float = 0.0,
    step: float | None = None,
    pm_min: float = 30.0,
) -> Compatibility:
    """Predict whether ``gains`` can work with ``limits`` (docs/saturation-design.md, "The check").

    Items: (1) the far-field loop with a full-scale rudder swing through the rate limit keeps a describing-function
    phase margin >= ``pm_min``; (2) the LOS turn-in needs no more than delta_max and R; (3) the boost layer's own
    oscillation keeps the phase margin >= ``pm_min``; (4) the steady turn on the tightest bend needs less than
    delta_max; (5) the thrust covers the steady speed and the turn; (6) sampling: (k1 + k1_boost) h < 1.
    """
    model = yaw_model(hull_cg, gains.u_rd)
    nums: dict[str, float] = {}
    warn: dict[str, str] = {}
    _far_field(model, gains, limits, pm_min, nums, warn)
    _look_ahead(model, gains, limits, nums, warn)
    if gains.boosted:
        _boost_layer(model, gains, limits, pm_min, nums, warn)
    _budgets(hull_cg, model, gains, limits, kappa_max, V_max, step, nums, warn)
    return Compatibility(nums, warn)
