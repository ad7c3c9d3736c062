"""Signal adapters between a third-party hull and our plant interface, for what a linear map cannot express.

Our conventions (``docs/own-hull.md``): x north, y east, heading psi from x towards y (clockwise seen from above),
velocities (u_r, v_r, r) through the water at the CG in body axes, the current V = (V_x, V_y) earth-fixed, SI units.
A hull may instead take a polar current, report a wrapped heading, velocities over ground or the motion of another
point of its centre line. One function per conversion; the adapter FMU (``fmus/adapter``) and the Python-side
driver of ``vesselpf identify`` and the probe (``vesselpf.hulls.driver``) both use them, so the two agree exactly.
Plain floats (no numpy): this code runs inside an FMU on every step.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .hull import cg_to_point

TWO_PI = 2.0 * math.pi

#: the zero direction of a polar angle, as an angle in our frame (from north towards east)
ZERO_DIRECTIONS = {"north": 0.0, "east": 0.5 * math.pi}
#: the sense in which a polar angle grows: +1 from north towards east (clockwise seen from above), -1 the other way
SENSES = {"clockwise": 1, "counterclockwise": -1}
#: the range of a wrapped angle: [0, 2 pi) or [-pi, pi)
RANGES = ("positive", "signed")


def wrap(angle: float, signed: bool = False) -> float:
    """``angle`` in [0, 2 pi) (or [-pi, pi) when ``signed``)."""
    if signed:
        return (angle + math.pi) % TWO_PI - math.pi
    a = angle % TWO_PI
    return 0.0 if a == TWO_PI else a


def unwrap(angle: float, previous: float | None) -> float:
    """The continuous heading nearest to ``previous`` that equals ``angle`` modulo 2 pi (``angle`` if no previous).

    Valid while the heading turns less than pi between two samples (one macro step)."""
    if previous is None:
        return angle
    return previous + wrap(angle - previous, signed=True)


@dataclass(frozen=True)
class PolarConvention:
    """How a hull reads a current direction [rad]: the flow's ``toward`` direction or where it comes from, measured
    from the direction ``zero`` (an angle in our frame: 0 north, pi/2 east) in the ``sense`` +1 (north towards east,
    clockwise seen from above) or -1, wrapped into [0, 2 pi) or, if ``signed``, [-pi, pi). A unit factor on the
    connection turns radians into their unit."""

    toward: bool = True
    zero: float = 0.0
    sense: int = 1
    signed: bool = False

    def __post_init__(self):
        if self.sense not in (1, -1):
            raise ValueError(f"current direction sense = {self.sense!r}: expected +1 (clockwise) or -1")
        if not math.isfinite(self.zero):
            raise ValueError(f"current direction zero = {self.zero!r} is not finite")

    @classmethod
    def named(cls, toward: bool = True, zero: str = "north", sense: str = "clockwise", range: str = "positive"):
        """The convention from its names: zero 'north' | 'east', sense 'clockwise' | 'counterclockwise', range
        'positive' | 'signed'."""
        for what, value, allowed in (
            ("zero", zero, ZERO_DIRECTIONS),
            ("sense", sense, SENSES),
            ("range", range, RANGES),
        ):
            if value not in allowed:
                raise ValueError(f"current {what} = {value!r}: expected one of {', '.join(allowed)}")
        return cls(bool(toward), ZERO_DIRECTIONS[zero], SENSES[sense], range == "signed")


def polar_from_current(vx: float, vy: float, c: PolarConvention) -> tuple[float, float]:
    """(speed, direction [rad]) of the current (V_x, V_y) in the hull's convention ``c``.

    Our toward-direction is beta = atan2(V_y, V_x) (from north towards east); theirs is
    sense * (beta + (0 if toward else pi) - zero), wrapped. A zero current has direction 0 (any would do)."""
    speed = math.hypot(vx, vy)
    if speed == 0.0:
        return 0.0, 0.0
    beta = math.atan2(vy, vx) + (0.0 if c.toward else math.pi)
    return speed, wrap(c.sense * (beta - c.zero), c.signed)


def current_from_polar(speed: float, direction: float, c: PolarConvention) -> tuple[float, float]:
    """(V_x, V_y) of a polar current in the convention ``c``: the inverse of :func:`polar_from_current`."""
    beta = c.sense * direction + c.zero - (0.0 if c.toward else math.pi)
    return speed * math.cos(beta), speed * math.sin(beta)


def current_in_body(vx: float, vy: float, psi: float) -> tuple[float, float]:
    """The current in body axes, R(psi)^T (V_x, V_y)."""
    c, s = math.cos(psi), math.sin(psi)
    return c * vx + s * vy, -s * vx + c * vy


def water_from_ground(u: float, v: float, psi: float, vx: float, vy: float) -> tuple[float, float]:
    """Velocity through the water (what a speed log measures) from the velocity over ground, both in body axes:
    nu_r = nu_g - R(psi)^T V_c (``COG_eq:relVelMod``: eta' = R(psi) nu_r + V)."""
    cu, cv = current_in_body(vx, vy, psi)
    return u - cu, v - cv


def ground_from_water(u: float, v: float, psi: float, vx: float, vy: float) -> tuple[float, float]:
    """Velocity over ground from the velocity through the water, both in body axes: the inverse of
    :func:`water_from_ground`."""
    cu, cv = current_in_body(vx, vy, psi)
    return u + cu, v + cv


@dataclass(frozen=True)
class MotionAdapter:
    """The conversion of a hull's measured motion (x, y, psi, u, v, r in SI, their conventions) into ours.

    ``unwrap_heading``: their heading wraps (e.g. [0, 360) deg); ``velocities``: 0 their u, v are through the
    water, 1 over ground (turned into through the water), -1 the reverse (through the water turned into over
    ground); ``ref_offset``: their motion is that of a point this far ahead of the CG, moved here to the CG."""

    unwrap_heading: bool = False
    velocities: int = 0
    ref_offset: float = 0.0

    def __post_init__(self):
        if self.velocities not in VELOCITY_FRAMES:
            raise ValueError(f"velocities = {self.velocities!r}: expected one of {sorted(VELOCITY_FRAMES)}")

    def convert(self, motion, current: tuple[float, float], previous_psi: float | None):
        """Our (x, y, psi, u_r, v_r, r) from theirs; ``previous_psi``: our last heading (for the unwrapping)."""
        x, y, psi, u, v, r = motion
        if self.unwrap_heading:
            psi = unwrap(psi, previous_psi)
        if self.velocities:
            u, v = VELOCITY_FRAMES[self.velocities](u, v, psi, current[0], current[1])
        state = (x, y, psi, u, v, r)
        return cg_to_point(state, -self.ref_offset) if self.ref_offset else state


#: MotionAdapter.velocities -> the conversion
VELOCITY_FRAMES = {0: None, 1: water_from_ground, -1: ground_from_water}
