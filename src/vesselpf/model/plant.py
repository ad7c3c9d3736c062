"""The CG-frame plant ``COG_eq:relVelMod``: kinematics, Coriolis and damping forces, the plant's state equation.

Plain floats and tuples (no numpy): this code runs inside the plant FMU on every substep.
"""

from __future__ import annotations

import math

from .hull import Vec3, Vessel
from .integrate import MAX_SUBSTEPS, integrate

#: the plant's state (and its FMU's outputs), at the CG: position, heading, velocity relative to the water
STATE = ("x", "y", "psi", "u_r", "v_r", "r")
#: first-order dependence of the commands on the plant's velocities at the CG (controller outputs, plant inputs)
SENSITIVITIES = ("dT_u_du_r", "dT_u_dv_r", "dT_u_dr", "dT_r_dr")
#: their units (command per velocity)
SENSITIVITY_UNITS = dict(zip(SENSITIVITIES, ("N.s/m", "N.s/m", "N.s", "s"), strict=True))
#: the rudder angle's motion over a step as a rate-limited steering gear knows it (plant inputs, actuator outputs):
#: it moves at T_r_rate for T_r_ramp_time after the communication point, then at T_r_rate_2 for T_r_ramp_time_2,
#: then stays (0: held)
RUDDER_RAMP = ("T_r_rate", "T_r_ramp_time", "T_r_rate_2", "T_r_ramp_time_2")
#: the plant's inputs beyond the commands and the current: 0 (their start value) is the plain hold
COMMAND_MOTION = SENSITIVITIES + RUDDER_RAMP


def kinematics(u, v, psi, Vx, Vy, ops=math):
    """Inertial velocity (x', y') = R(psi) [u_r, v_r] + V_c, ``COG-eq:xdot``-``COG-eq:ydot``."""
    c, s = ops.cos(psi), ops.sin(psi)
    return u * c - v * s + Vx, u * s + v * c + Vy


def coriolis_force(h: Vessel, u: float, v: float, r: float) -> Vec3:
    """C(nu_r) nu_r with C of ``COG_eq:relVelMod`` (built from m11, m22, m23)."""
    return (-(h.m22 * v + h.m23 * r) * r, h.m11 * u * r, (h.m22 * v + h.m23 * r) * u - h.m11 * u * v)


def relative_acceleration(h: Vessel, nu: Vec3, force: Vec3) -> Vec3:
    """nu_r' = M^-1 (force - C(nu_r) nu_r - D nu_r), ``COG_eq:relVelMod`` (force = B f, or any [X, Y, N])."""
    u, v, r = nu
    cu, cv, cr = coriolis_force(h, u, v, r)
    f0 = force[0] - cu - h.d11 * u
    f1 = force[1] - cv - h.d22 * v - h.d23 * r
    f2 = force[2] - cr - h.d32 * v - h.d33 * r
    det = h.m22 * h.m33 - h.m23 * h.m32
    return f0 / h.m11, (h.m33 * f1 - h.m23 * f2) / det, (h.m22 * f2 - h.m32 * f1) / det


def generalized_force(h: Vessel, thrust: float, rudder: float) -> Vec3:
    """B f = [X, Y, N] for f = (T_u, T_r), ``COG_eq:B``."""
    return h.b11 * thrust, h.b22 * rudder, h.b32 * rudder


def plant_rhs(h: Vessel, state, force: Vec3, current: tuple[float, float]):
    """d/dt of the plant state (x, y, psi, u_r, v_r, r) under a held force [X, Y, N] and current (V_x, V_y)."""
    x, y, psi, u, v, r = state
    xd, yd = kinematics(u, v, psi, current[0], current[1])
    du, dv, dr = relative_acceleration(h, (u, v, r), force)
    return (xd, yd, r, du, dv, dr)


def expanded_commands(thrust: float, rudder: float, sens, state, state0) -> tuple[float, float]:
    """(T_u, T_r) held from the last communication point (plant state ``state0``), expanded to first order in the
    change of the velocities since then: T_u + dT_u/du_r du_r + dT_u/dv_r dv_r + dT_u/dr dr, T_r + dT_r/dr dr
    (``sens`` as :data:`SENSITIVITIES`). A plant stepping with it closes the commands' fast velocity feedback
    inside its own step (docs/master.md)."""
    du, dv, dr = state[3] - state0[3], state[4] - state0[4], state[5] - state0[5]
    return thrust + sens[0] * du + sens[1] * dv + sens[2] * dr, rudder + sens[3] * dr


def feedback_rate(h: Vessel, sens) -> float:
    """|rate| [1/s] of the fastest mode the expanded commands add: the yaw-rate feedback (M^-1 B)_r,T_r dT_r/dr and the
    surge feedback b11/m11 dT_u/du_r (RK4 substeps stay stable for rate x substep below 2.78)."""
    det = h.m22 * h.m33 - h.m23 * h.m32
    yaw = (h.m22 * h.b32 - h.m32 * h.b22) / det
    return abs(yaw * sens[3]) + abs(h.b11 / h.m11 * sens[0])


def stable_substep(h: Vessel, sens, max_substep: float, duration: float | None = None) -> float:
    """The RK4 substep of a plant step: at most ``max_substep``, and short enough for the feedback the expanded
    commands add (``sens``; None or zeros: none) to stay stable, |rate x substep| <= 2.5 < 2.78. With the step's
    ``duration``: ValueError naming the sensitivities if that substep needs more than ``MAX_SUBSTEPS`` of them (an
    absurd sensitivity, from a diverging loop, must not be reported as the ``max_substep`` parameter)."""
    rate = feedback_rate(h, sens) if sens else 0.0
    substep = min(max_substep, 2.5 / rate) if rate > 0 else max_substep
    if duration is not None and substep < max_substep and not duration / substep <= MAX_SUBSTEPS:
        named = ", ".join(f"{n} = {v!r}" for n, v in zip(SENSITIVITIES, sens) if v)
        raise ValueError(
            f"step size = {duration!r} s needs {duration / substep:.3g} RK4 substeps, more than the bound of "
            f"{MAX_SUBSTEPS} per doStep: the command sensitivities ({named}) close a feedback of {rate:.3g} 1/s in "
            f"the plant, stable at RK4 substeps up to {substep:.3g} s: take shorter communication steps (absurd "
            "sensitivities come from a diverging loop)"
        )
    return substep


def _state_equation(h: Vessel, current):
    """``plant_rhs`` as a function of (u_r, v_r, r, X, Y, N, psi), the hull's constants and the current bound."""
    m11, m22, m23, m32, m33 = h.m11, h.m22, h.m23, h.m32, h.m33
    d11, d22, d23, d32, d33 = h.d11, h.d22, h.d23, h.d32, h.d33
    det = m22 * m33 - m23 * m32
    Vx, Vy = current
    cos, sin = math.cos, math.sin

    def accelerations(u, v, r, X, Y, N, psi):
        c, sn = cos(psi), sin(psi)
        a = m22 * v + m23 * r
        f0 = X - (-a * r) - d11 * u
        f1 = Y - m11 * u * r - d22 * v - d23 * r
        f2 = N - (a * u - m11 * u * v) - d32 * v - d33 * r
        return (
            u * c - v * sn + Vx,
            u * sn + v * c + Vy,
            r,
            f0 / m11,
            (m33 * f1 - m23 * f2) / det,
            (m22 * f2 - m32 * f1) / det,
        )

    return accelerations


def held_rhs(h: Vessel, thrust: float, rudder: float, current, sens=None, state0=None):
    """The plant's state equation over one communication step as one function of the state, with the hull's
    constants bound: ``plant_rhs(h, s, generalized_force(h, *commands), current)`` with the held commands, or with
    ``expanded_commands`` if ``sens`` (at ``state0``) is given and nonzero. Same arithmetic, operation for
    operation (identical bits, tested), without the calls: the plant FMU evaluates it four times per RK4 substep."""
    accelerations = _state_equation(h, current)
    b11, b22, b32 = h.b11, h.b22, h.b32
    if sens is None or not any(sens):
        X, Y, N = b11 * thrust, b22 * rudder, b32 * rudder

        def rhs(s):
            return accelerations(s[3], s[4], s[5], X, Y, N, s[2])

        return rhs
    k0, k1, k2, k3 = sens
    u0, v0, r0 = state0[3], state0[4], state0[5]

    def rhs_expanded(s):
        u, v, r = s[3], s[4], s[5]
        du, dv, dr = u - u0, v - v0, r - r0
        tu, tr = thrust + k0 * du + k1 * dv + k2 * dr, rudder + k3 * dr
        return accelerations(u, v, r, b11 * tu, b22 * tr, b32 * tr, s[2])

    return rhs_expanded


def _ramp_rhs(h: Vessel, thrust: float, rudder: float, rate: float, current, sens, state0):
    """``held_rhs`` with the rudder angle rudder + rate t: a function of (state, t), t since the communication
    point (RK4 carries t as a seventh state)."""
    accelerations = _state_equation(h, current)
    b11, b22, b32 = h.b11, h.b22, h.b32
    k0, k1, k2, k3 = sens if sens else (0.0, 0.0, 0.0, 0.0)
    u0, v0, r0 = (state0[3], state0[4], state0[5]) if sens else (0.0, 0.0, 0.0)

    def rhs(s):
        u, v, r = s[3], s[4], s[5]
        du, dv, dr = u - u0, v - v0, r - r0
        tu, tr = thrust + k0 * du + k1 * dv + k2 * dr, rudder + rate * s[6] + k3 * dr
        return (*accelerations(u, v, r, b11 * tu, b22 * tr, b32 * tr, s[2]), 1.0)

    return rhs


def plant_step(h: Vessel, thrust, rudder, current, sens, state, dt: float, max_substep: float, ramp=(0.0,) * 4):
    """The plant's state after a communication step ``dt`` (RK4 substeps, ``stable_substep``): the commands held and
    expanded by ``sens``, the rudder angle moving as ``ramp`` = (T_r_rate, T_r_ramp_time, T_r_rate_2,
    T_r_ramp_time_2) says (:data:`RUDDER_RAMP`), one smooth piece at a time, and held after it (all 0: held, the
    arithmetic of ``held_rhs`` bit for bit)."""
    substep = stable_substep(h, sens, max_substep, dt)
    pieces, t = [], 0.0
    for rate, duration in ((ramp[0], ramp[1]), (ramp[2], ramp[3]) if len(ramp) > 2 else (0.0, 0.0)):
        duration = min(duration, dt - t) if duration > 0 else 0.0
        if duration > 0.0:
            pieces.append((rate, duration))
            t += duration
    if not any(rate for rate, _ in pieces):
        return integrate(held_rhs(h, thrust, rudder, current, sens, state), state, dt, substep)
    if t < dt:
        pieces.append((0.0, dt - t))
    s, angle = tuple(state), rudder
    for rate, duration in pieces:
        rhs = _ramp_rhs(h, thrust, angle, rate, current, sens, state)
        s = integrate(rhs, (*s, 0.0), duration, substep)[:6]
        angle += rate * duration
    return s
