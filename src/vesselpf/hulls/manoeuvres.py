"""The identification manoeuvres of ``vesselpf identify``: step thrust, rudder steps, 10/10 zig-zags, a turning
circle, run on their hull alone through the port map with the case's actuator limits.

Every command is held over an interval of ``hold`` communication steps (the zero-order hold the integral form of
the fit needs: the force impulse over an interval is then exact), saturated to the limits, and the rudder moves at
most ``rudder_rate * interval`` per interval. Thrust follows a PI law on the surge speed where a manoeuvre asks for
a speed; the zig-zag switches its rudder on the heading. The hull runs continuously through all manoeuvres in one
instance (one initialization), from the case's start, in still water.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator
from dataclasses import dataclass

import numpy as np

from ..cases import CaseStudy
from .driver import HullDriver
from .plan import SwapPlan


@dataclass(frozen=True)
class ActuatorLimits:
    """Rudder angle [rad] and rate [rad/s] limits, thrust range [N]."""

    rudder_max: float = math.radians(35.0)
    rudder_rate: float = math.radians(3.0)
    thrust_min: float = -0.5e6
    thrust_max: float = 1.0e6

    def describe(self) -> str:
        return (
            f"rudder +-{math.degrees(self.rudder_max):g} deg at <= {math.degrees(self.rudder_rate):g} deg/s, "
            f"thrust {self.thrust_min / 1e6:g} ... {self.thrust_max / 1e6:g} MN"
        )


def limits_of(case: CaseStudy, default: ActuatorLimits | None = None) -> ActuatorLimits:
    """The case's actuator limits (its ``actuators`` component: rudder_max, rudder_rate, thrust_min, thrust_max; 0
    meaning 'no limit' there), else ``default`` (the limits of the supply vessel, ``docs/own-hull.md``)."""
    base = default or ActuatorLimits()
    act = case.values.get("actuators", {})
    got = {k: float(act[k]) for k in ("rudder_max", "rudder_rate", "thrust_min", "thrust_max") if act.get(k)}
    return ActuatorLimits(**{**base.__dict__, **got})


@dataclass
class Record:
    """The identification data: samples every ``h`` (time, our motion at the CG: x y psi u v r), the input held over
    each interval of ``hold`` samples (T_u, T_r), and where each manoeuvre starts (interval index, name)."""

    h: float
    hold: int
    t: np.ndarray
    motion: np.ndarray
    f: np.ndarray
    segments: list[tuple[int, str]]

    @property
    def duration(self) -> float:
        return float(self.t[-1] - self.t[0])


#: a manoeuvre: (name, command) with command(time in the manoeuvre, motion, memory dict) -> (T_u, T_r) or None (done)
Manoeuvre = tuple[str, Callable]


class _Speed:
    """PI law on the surge speed, normalised by the thrust range (no model needed)."""

    def __init__(self, limits: ActuatorLimits, target: float):
        self.limits, self.target, self.integral = limits, target, 0.0

    def __call__(self, u: float, dt: float) -> float:
        e = self.target - u
        self.integral = max(-1.0, min(1.0, self.integral + 0.01 * e * dt))
        return self.limits.thrust_max * max(-1.0, min(1.0, 0.5 * e + self.integral))


def manoeuvres(limits: ActuatorLimits, u_cruise: float) -> list[Manoeuvre]:
    """The sequence: step thrust (ahead, coast, astern, ahead), rudder steps, 10/10 zig-zags at two speeds, a turning
    circle with the full rudder."""
    deg = math.radians

    def step_thrust(t, m, mem):
        for end, thrust in ((90.0, limits.thrust_max), (150.0, 0.0), (200.0, limits.thrust_min)):
            if t < end:
                return thrust, 0.0
        return (limits.thrust_max, 0.0) if t < 260.0 else None

    def rudder_steps(t, m, mem):
        speed = mem.setdefault("speed", _Speed(limits, u_cruise))
        steps = (deg(10), -deg(10), deg(20), -deg(20), 0.0)
        k = int(t // 30.0)
        return (speed(m[3], mem["dt"]), steps[k]) if k < len(steps) else None

    return [
        ("step thrust", step_thrust),
        ("rudder steps", rudder_steps),
        ("10/10 zig-zag", _zigzag(limits, u_cruise, deg(10), 250.0)),
        ("10/10 zig-zag, half speed", _zigzag(limits, 0.5 * u_cruise, deg(10), 300.0)),
        ("turning circle", _turning_circle(limits, u_cruise)),
    ]


def _zigzag(limits: ActuatorLimits, u: float, angle: float, longest: float) -> Callable:
    """Rudder +angle until the heading has turned +angle, then -angle until -angle, ...; speed held at ``u``."""

    def command(t, m, mem):
        speed = mem.setdefault("speed", _Speed(limits, u))
        psi0 = mem.setdefault("psi0", m[2])
        side = mem.setdefault("side", 1.0)
        if side * (m[2] - psi0) >= angle:
            mem["side"] = side = -side
            mem["switches"] = mem.get("switches", 0) + 1
        if t > longest or mem.get("switches", 0) >= 6:
            return None
        return speed(m[3], mem["dt"]), side * angle

    return command


def _turning_circle(limits: ActuatorLimits, u: float) -> Callable:
    """Full rudder at the thrust held from the approach speed, until the heading has turned a full circle."""

    def command(t, m, mem):
        speed = mem.setdefault("speed", _Speed(limits, u))
        psi0 = mem.setdefault("psi0", m[2])
        if t < 60.0:  # the approach: settle the speed
            mem["thrust"] = speed(m[3], mem["dt"])
            mem["psi0"] = m[2]
            return mem["thrust"], 0.0
        if abs(m[2] - psi0) >= 2 * math.pi or t > 600.0:
            return None
        return mem["thrust"], limits.rudder_max

    return command


def _limited(limits: ActuatorLimits, command, previous_rudder: float, interval: float) -> tuple[float, float]:
    thrust = max(limits.thrust_min, min(limits.thrust_max, command[0]))
    target = max(-limits.rudder_max, min(limits.rudder_max, command[1]))
    step = limits.rudder_rate * interval
    return thrust, previous_rudder + max(-step, min(step, target - previous_rudder))


def _intervals(driver: HullDriver, plan: SwapPlan, limits, u_cruise, h, hold) -> Iterator:
    """(manoeuvre index, name, f, motion samples of the interval) for each interval of every manoeuvre."""
    interval, current = h * hold, (0.0, 0.0)
    m, rudder = driver.motion(current), 0.0
    for k, (name, command) in enumerate(manoeuvres(limits, u_cruise)):
        mem, t = {"dt": interval}, 0.0
        while (c := command(t, m, mem)) is not None:
            f = _limited(limits, c, rudder, interval)
            rudder = f[1]
            driver.set_inputs(f, current)
            samples = [driver.step(h, current) for _ in range(hold)]
            m = samples[-1]
            t += interval
            yield k, name, f, samples


def run_manoeuvres(plan: SwapPlan, case: CaseStudy, limits: ActuatorLimits, h: float = 0.1, hold: int = 2) -> Record:
    """Run every manoeuvre on their hull alone (one instance); the :class:`Record` at the CG, in still water."""
    t, motion, fs, segments = [0.0], [], [], []
    with HullDriver(plan, "identify") as d:
        d.start((0.0, 0.0), (0.0, 0.0))
        d.previous_psi = plan.initial[2]
        d.set_inputs((0.0, 0.0), (0.0, 0.0))
        motion.append(d.step(h, (0.0, 0.0)))  # one step at rest: every hull's outputs are defined after it
        last = None
        for k, name, f, samples in _intervals(d, plan, limits, case.gains.u_rd, h, hold):
            if k != last:
                segments.append((len(fs), name))
                last = k
            fs.append(f)
            motion += samples
            t += [t[-1] + h * (j + 1) for j in range(hold)]
    return Record(h, hold, np.asarray(t), np.asarray(motion), np.asarray(fs), segments)
