"""Actuators between the controller and the hull: steering gear (rudder angle) and propulsion (thrust) with limits.

The controller commands f_c = (T_u_c, T_r_c); the hull receives the actual f = (T_u, T_r) (``COG_eq:B``). The
paper has no actuator limits; this module adds them (docs/actuators.md), for the actuator FMU, the monolithic
reference and the verification alike:

* rudder: the command is saturated to [-delta_max, delta_max], and the steering gear moves the rudder towards it,
  delta' = clip((sat(delta_c) - delta) / T_delta, -R, R): a rate-limited first-order servo. T_delta = 0 is a pure
  rate limit (delta' = R sign(sat(delta_c) - delta) until the rudder arrives, then it stays there);
* thrust: T' = (sat(T_c) - T) / T_T with sat to [T_min, T_max]; T_T = 0 is a pure saturation.

A channel without dynamics (R = inf and T = 0) is static: its output is sat(command), direct feedthrough. With
every limit off (the defaults) both channels return the command itself, bit for bit. A dynamic channel's output
is its state; :meth:`Actuators.advance` moves the state over a step with the commands held, exactly (closed form:
a ramp at the rate limit, then the exponential approach; no substeps, no chattering at the target).

Standard library only: this code runs inside an FMU.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import NamedTuple

INF = math.inf


def saturate(x: float, lo: float, hi: float) -> float:
    """x clipped to [lo, hi] (x itself when inside, so an unbounded channel is the identity)."""
    if x > hi:
        return hi
    if x < lo:
        return lo
    return x


def servo_rate(x: float, target: float, rate: float, tau: float) -> float:
    """x' = clip((target - x) / tau, -rate, rate); for tau = 0 the pure rate limit rate * sign(target - x).

    At tau = 0 the field is discontinuous at x = target: the solution then slides on x = target while the target
    moves slower than ``rate`` (Filippov); the caller handles that mode (the monolithic reference does).
    """
    e = target - x
    if tau > 0:
        return saturate(e / tau, -rate, rate)
    if e == 0:
        return 0.0
    return math.copysign(rate, e)


def servo_advance(x: float, target: float, rate: float, tau: float, dt: float) -> float:
    """Exact x(dt) of x' = clip((target - x) / tau, -rate, rate) from x(0) = ``x`` with ``target`` held.

    While |target - x| > rate * tau the servo ramps at ``rate``; from there on the error decays as exp(-t / tau)
    (its rate is then below ``rate``). tau = 0: the ramp stops exactly at the target. rate = inf: pure first order.
    """
    e = target - x
    if e == 0 or dt <= 0:
        return x if dt <= 0 else target
    a = abs(e)
    if tau > 0:
        band = rate * tau  # error below which the servo is linear (inf * tau = inf when rate is unbounded)
        if a <= band:
            return x - e * math.expm1(-dt / tau)
        t_ramp = (a - band) / rate
        s = math.copysign(1.0, e)
        if dt <= t_ramp:
            return x + s * rate * dt
        e1 = s * band  # error left at the end of the ramp
        return (target - e1) - e1 * math.expm1(-(dt - t_ramp) / tau)
    if rate == INF or rate * dt >= a:
        return target
    return x + math.copysign(rate * dt, e)


def ramp_time(x: float, target: float, rate: float, tau: float) -> float:
    """Time the servo spends at its rate limit from ``x`` towards a held ``target`` (0 if it starts linear)."""
    if rate == INF:
        return 0.0
    return max(0.0, (abs(target - x) - rate * tau) / rate)


#: the longest time [s] a rudder piece of :func:`gear_motion` reports (an output must be finite; longer than any step)
HORIZON = 1e4


def _target_segments(c0: float, slope: float, lo: float, hi: float, horizon: float):
    """T(t) = sat(c0 + slope t, lo, hi) on [0, horizon] as (start, end, T(start), dT/dt) pieces."""
    cuts = sorted(t for t in ((lo - c0) / slope, (hi - c0) / slope) if 0.0 < t < horizon) if slope else []
    bounds = [0.0, *cuts, horizon]
    segments = []
    for a, b in zip(bounds, bounds[1:]):
        inside = lo < c0 + slope * 0.5 * (a + b) < hi
        segments.append((a, b, saturate(c0 + slope * a, lo, hi), slope if inside else 0.0))
    return segments


def gear_motion(x: float, c0: float, slope: float, rate: float, lo: float, hi: float, horizon: float = HORIZON):
    """A pure rate-limited gear, delta' = rate sign(T - delta) (Filippov: delta = T while |T'| <= rate), from
    ``x`` after the target T(t) = sat(c0 + slope t, lo, hi): its motion as (rate, duration) pieces over ``horizon``
    and its angle at the end, exact. slope = 0 (a held command): a ramp at ``rate`` to the target, then rest."""
    pieces, d = [], x

    def add(r: float, dur: float) -> None:
        if dur > 0.0:
            if pieces and pieces[-1][0] == r:
                pieces[-1] = (r, pieces[-1][1] + dur)
            else:
                pieces.append((r, dur))

    for a, b, Ta, q in _target_segments(c0, slope, lo, hi, horizon):
        t = a
        while t < b:
            T = Ta + q * (t - a)
            e = T - d
            if e == 0.0:  # on the target: follow it, or fall behind if it outruns the gear
                r = q if abs(q) <= rate else math.copysign(rate, q)
                add(r, b - t)
                d = Ta + q * (b - a) if r == q else d + r * (b - t)
                break
            r = math.copysign(rate, e)
            closing = rate - math.copysign(1.0, e) * q  # how fast |e| shrinks
            if closing > 0.0 and t + abs(e) / closing < b:
                tc = abs(e) / closing
                add(r, tc)
                t += tc
                d = Ta + q * (t - a)  # caught it, exactly on the target
                continue
            add(r, b - t)
            d += r * (b - t)
            break
    return pieces, d


@dataclass(frozen=True)
class ActuatorLimits:
    """Limits and dynamics of the two actuators; the defaults switch every one off (the paper's ideal actuators)."""

    rudder_max: float = INF  # delta_max [rad]: |rudder angle| <= delta_max
    rudder_rate: float = INF  # R [rad/s]: |rudder rate| <= R (steering gear)
    rudder_time_constant: float = 0.0  # T_delta [s]: first-order servo; 0 = none
    thrust_min: float = -INF  # T_min [N]
    thrust_max: float = INF  # T_max [N]
    thrust_time_constant: float = 0.0  # T_T [s]: first-order lag of the thrust; 0 = none

    def validate(self) -> ActuatorLimits:
        for f in fields(self):
            v = getattr(self, f.name)
            if math.isnan(v):
                raise ValueError(f"{f.name} = {v!r} is not a number")
        for name in ("rudder_max", "rudder_rate"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} = {getattr(self, name)!r} must be positive (inf: no limit)")
        for name in ("rudder_time_constant", "thrust_time_constant"):
            v = getattr(self, name)
            if not (0 <= v < INF):
                raise ValueError(f"{name} = {v!r} must be finite and >= 0 (0: no lag)")
        if not self.thrust_min < self.thrust_max:
            raise ValueError(f"thrust_min = {self.thrust_min!r} must be below thrust_max = {self.thrust_max!r}")
        return self

    @property
    def rudder_dynamic(self) -> bool:
        """The rudder channel has a state (rate limit or servo lag)."""
        return self.rudder_rate < INF or self.rudder_time_constant > 0

    @property
    def thrust_dynamic(self) -> bool:
        return self.thrust_time_constant > 0

    @property
    def ideal(self) -> bool:
        """No limit at all: the actuators are the identity."""
        return (
            self.rudder_max == INF
            and not self.rudder_dynamic
            and self.thrust_min == -INF
            and self.thrust_max == INF
            and not self.thrust_dynamic
        )

    def rudder_target(self, delta_c: float) -> float:
        return saturate(delta_c, -self.rudder_max, self.rudder_max)

    def thrust_target(self, thrust_c: float) -> float:
        return saturate(thrust_c, self.thrust_min, self.thrust_max)


NO_LIMITS = ActuatorLimits()


class ActuatorOutput(NamedTuple):
    """What the hull receives, and how far it is from what the controller asked for."""

    T_u: float  # actual thrust [N]
    T_r: float  # actual rudder angle [rad]
    T_r_rate: float  # actual rudder rate at this instant [rad/s] (right-hand derivative)
    T_r_ramp_time: float  # how long the rudder keeps T_r_rate [s] (0: it rests at once)
    T_r_rate_2: float  # the rudder's rate after that [rad/s] (a pure rate limit following an extrapolated command)
    T_r_ramp_time_2: float  # for how long [s]; then it rests (0: no second piece)
    rudder_saturated: float  # 1 if |command| > delta_max, else 0
    rudder_rate_limited: float  # 1 if the steering gear runs at its rate limit at this instant, else 0
    thrust_saturated: float  # 1 if the thrust command is outside [T_min, T_max], else 0
    rudder_deficit: float  # command - actual rudder angle [rad]
    thrust_deficit: float  # command - actual thrust [N]


class Actuators:
    """Thrust and rudder channels with the state of the dynamic ones; commands in the order of f = (T_u, T_r)."""

    def __init__(self, limits: ActuatorLimits = NO_LIMITS, rudder0: float = 0.0, thrust0: float = 0.0):
        self.limits = limits.validate()
        # the state starts inside the limits (a rudder beyond its stops is not a state the gear can be in)
        self.rudder = limits.rudder_target(float(rudder0))
        self.thrust = limits.thrust_target(float(thrust0))

    def actual(self, thrust_c: float, delta_c: float):
        """(T_u, T_r) the hull receives now: the state of a dynamic channel, sat(command) of a static one."""
        L = self.limits
        T_r = self.rudder if L.rudder_dynamic else L.rudder_target(delta_c)
        T_u = self.thrust if L.thrust_dynamic else L.thrust_target(thrust_c)
        return T_u, T_r

    def rudder_pieces(self, delta_c: float, slope: float = 0.0) -> tuple[float, float, float, float]:
        """The rudder's motion from now as (rate, duration, rate 2, duration 2), then rest: a pure rate limit after
        the command extrapolated at ``slope`` (:func:`gear_motion`); else the ramp at the rate limit to the held
        target (a servo with a lag approaches it exponentially after the ramp: not described)."""
        L = self.limits
        if not L.rudder_dynamic:
            return 0.0, 0.0, 0.0, 0.0
        target = L.rudder_target(delta_c)
        if L.rudder_rate < INF and L.rudder_time_constant == 0.0:
            pieces, _ = gear_motion(self.rudder, delta_c, slope, L.rudder_rate, -L.rudder_max, L.rudder_max)
            if pieces and pieces[-1][0] == 0.0:  # a rest at the end: nothing moves after the moving pieces
                pieces = pieces[:-1]
            (r1, t1), (r2, t2) = (pieces + [(0.0, 0.0), (0.0, 0.0)])[:2]
            return r1, t1, r2, t2
        rate = servo_rate(self.rudder, target, L.rudder_rate, L.rudder_time_constant)
        ramp = ramp_time(self.rudder, target, L.rudder_rate, L.rudder_time_constant)
        return (rate, ramp, 0.0, 0.0) if ramp > 0 else (rate, 0.0, 0.0, 0.0)

    def outputs(self, thrust_c: float, delta_c: float, slope: float = 0.0) -> ActuatorOutput:
        """The outputs now; ``slope``: the rudder command's extrapolation rate (:func:`command_slope`)."""
        L = self.limits
        T_u, T_r = self.actual(thrust_c, delta_c)
        target = L.rudder_target(delta_c)
        if L.rudder_dynamic:
            limited = L.rudder_rate < INF and abs(target - T_r) > L.rudder_rate * L.rudder_time_constant
        else:
            limited = False
        rate, ramp, rate2, ramp2 = self.rudder_pieces(delta_c, slope)
        return ActuatorOutput(
            T_u,
            T_r,
            rate,
            ramp,
            rate2,
            ramp2,
            float(abs(delta_c) > L.rudder_max),
            float(limited),
            float(not L.thrust_min <= thrust_c <= L.thrust_max),
            delta_c - T_r,
            thrust_c - T_u,
        )

    def sensitivities(self, thrust_c: float, delta_c: float, sens):
        """The commands' velocity sensitivities (``plant.SENSITIVITIES``: three of the thrust, one of the rudder) as
        the hull receives them: unchanged through a static channel whose command is inside its limits, else 0 (a
        saturated command, or a channel's state, does not follow the velocities within a step). With the limits
        off: ``sens`` itself."""
        L = self.limits
        thrust = not L.thrust_dynamic and L.thrust_min < thrust_c < L.thrust_max
        rudder = not L.rudder_dynamic and abs(delta_c) < L.rudder_max
        if thrust and rudder:
            return tuple(sens)
        zero = 0.0
        return (*(sens[:3] if thrust else (zero, zero, zero)), sens[3] if rudder else zero)

    def advance(self, thrust_c: float, delta_c: float, dt: float, slope: float = 0.0) -> None:
        """Move the states over ``dt`` with both commands held (exact); a pure rate-limited rudder after its command
        extrapolated at ``slope`` if that is nonzero (:func:`gear_motion`, exact)."""
        L = self.limits
        if slope and L.rudder_rate < INF and L.rudder_time_constant == 0.0:
            self.rudder = gear_motion(self.rudder, delta_c, slope, L.rudder_rate, -L.rudder_max, L.rudder_max, dt)[1]
        elif L.rudder_dynamic:
            self.rudder = servo_advance(
                self.rudder, L.rudder_target(delta_c), L.rudder_rate, L.rudder_time_constant, dt
            )
        if L.thrust_dynamic:
            self.thrust = servo_advance(self.thrust, L.thrust_target(thrust_c), INF, L.thrust_time_constant, dt)


def command_slope(limits: ActuatorLimits, before, t: float, delta_c: float) -> float:
    """The slope at which the rudder command is extrapolated over the next step: that of its last two samples,
    ``before`` = (time, command) and (t, delta_c), when both are inside the rudder limits; else 0 (held: a
    saturated command says nothing about where the target goes)."""
    if before is None or not t > before[0]:
        return 0.0
    c0 = before[1]
    if not (abs(c0) <= limits.rudder_max and abs(delta_c) <= limits.rudder_max):
        return 0.0
    return (delta_c - c0) / (t - before[0])


#: the actuator FMU's parameters that make up :class:`ActuatorLimits` (0 switches a limit off, see below)
LIMIT_PARAMETERS = (
    "rudder_max",
    "rudder_rate",
    "rudder_time_constant",
    "thrust_min",
    "thrust_max",
    "thrust_time_constant",
)


def limits_from_parameters(
    rudder_max: float = 0.0,
    rudder_rate: float = 0.0,
    rudder_time_constant: float = 0.0,
    thrust_min: float = 0.0,
    thrust_max: float = 0.0,
    thrust_time_constant: float = 0.0,
) -> ActuatorLimits:
    """:class:`ActuatorLimits` from FMU-style parameters, where 0 switches a limit off (an FMI start value cannot be
    infinite): rudder_max = 0 or rudder_rate = 0: no such limit; thrust_min = thrust_max = 0: no thrust limits."""
    thrust_off = thrust_min == 0 and thrust_max == 0
    return ActuatorLimits(
        rudder_max=INF if rudder_max == 0 else rudder_max,
        rudder_rate=INF if rudder_rate == 0 else rudder_rate,
        rudder_time_constant=rudder_time_constant,
        thrust_min=-INF if thrust_off else thrust_min,
        thrust_max=INF if thrust_off else thrust_max,
        thrust_time_constant=thrust_time_constant,
    ).validate()
