"""Paths parametrised by arc length theta: position, heading gamma_p, curvature kappa.

The paper's path variable theta is the curvilinear abscissa of the path (section "Path Parametrisation"), so every
path here is unit-speed: d(x_p, y_p)/dtheta = (cos gamma_p, sin gamma_p), dgamma_p/dtheta = kappa and
dkappa/dtheta is given for the acceleration feedforward of the yaw controller. Pure ``math``: these run inside FMUs.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import NamedTuple

_TWO_PI = 2 * math.pi


class PathPoint(NamedTuple):
    """Point of a path at one arc length: position, heading, curvature and its arc-length derivative."""

    x: float
    y: float
    gamma: float
    kappa: float
    dkappa: float


class Path:
    """Interface of a path: ``point(theta)``, ``length`` and the arc lengths where gamma_p jumps."""

    #: total arc length of the path the vessel is asked to follow [m]
    length: float = math.inf
    #: arc lengths at which the heading gamma_p is discontinuous (corners), sorted
    corners: tuple[float, ...] = ()
    #: integer code used by the FMU parameter ``path`` to choose this path
    code: int = 0

    def point(self, theta: float) -> PathPoint:  # pragma: no cover - interface
        raise NotImplementedError

    def segment(self, theta: float) -> int:
        """Index of the smooth piece (between corners) that contains ``theta``."""
        return sum(1 for c in self.corners if theta >= c)

    def point_on(self, theta: float, piece: int) -> PathPoint:
        """The point at ``theta`` of smooth piece ``piece`` extended beyond its ends (a path without corners has one
        piece: :meth:`point`)."""
        return self.point(theta)


class SinePath(Path):
    """The paper's sine path y = A sin(pi x / L) for x >= 0, parametrised by its exact arc length from x = 0.

    The arc length s(x) = int_0^x sqrt(1 + (A k cos k t)^2) dt (an elliptic integral) and its inverse x(s) are
    both a linear term plus a periodic analytic function, evaluated as truncated Fourier series whose
    coefficients decay geometrically; one Newton step on s(x) = theta polishes x(theta) to machine precision.
    """

    code = 1
    _N = 64  # samples per period for the Fourier coefficients; terms kept: _N // 2 - 1

    def __init__(self, amplitude: float = 300.0, half_wavelength: float = 800.0, x_end: float = 4800.0):
        if not (amplitude >= 0 and half_wavelength > 0 and x_end > 0):
            raise ValueError(
                f"invalid sine path amplitude={amplitude}, half_wavelength={half_wavelength}, x_end={x_end}"
            )
        self.amplitude = float(amplitude)
        self.k = math.pi / float(half_wavelength)
        self.ak = self.amplitude * self.k
        n = self._N
        # s(x) = s0 * x + sum_j a_j sin(2 j k x): Fourier cosine series of the integrand in w = 2 k x
        samples = [self._speed_w(2 * math.pi * i / n) for i in range(n)]
        self._s0 = sum(samples) / n
        self._a = tuple(
            (2.0 / n) * sum(f * math.cos(j * 2 * math.pi * i / n) for i, f in enumerate(samples)) / (2 * j * self.k)
            for j in range(1, n // 2)
        )
        # x(s) = s / s0 + sum_j b_j sin(2 pi j s / S), S = arc length of one period of w (x period pi / k)
        self._period_s = self._s0 * math.pi / self.k
        xs = [self._invert_newton(self._period_s * i / n) for i in range(n)]
        resid = [x - (self._period_s * i / n) / self._s0 for i, x in enumerate(xs)]
        self._b = tuple(
            (2.0 / n) * sum(r * math.sin(j * 2 * math.pi * i / n) for i, r in enumerate(resid))
            for j in range(1, n // 2)
        )
        # the series converge geometrically: s(x)'s to round-off within ~18 terms (the rest is DFT noise, ~1e-15 m),
        # x(s)'s to 1e-12 of its size before the Newton step (1e-9 left 2e-12 m in point() and V rises of 6e-19 m^2
        # in the reference, beyond round-off: tests/test_verify.py)
        self._a = _leading(self._a, 1e-15)
        self._b = _leading(self._b, 1e-12)
        self.x_end = float(x_end)
        self.length = self.arc_length(self.x_end)
        # constants of point(), each the same product as in the formulas it replaces (identical bits)
        self._two_k = 2.0 * self.k
        self._c2 = -self.amplitude * self.k * self.k  # y'' / sin(k x)
        self._c3 = self._c2 * self.k  # y''' / cos(k x)

    def _speed_w(self, w: float) -> float:
        return math.sqrt(1.0 + self.ak * self.ak * 0.5 * (1.0 + math.cos(w)))

    @staticmethod
    def _sine_series(coeffs: Sequence[float], w: float) -> float:
        """sum_j c_j sin(j w), j = 1.., by the Chebyshev recurrence (one sin and one cos call)."""
        s1, s0 = math.sin(w), 0.0
        c2 = 2.0 * math.cos(w)
        total = 0.0
        for c in coeffs:
            total += c * s1
            s1, s0 = c2 * s1 - s0, s1
        return total

    def arc_length(self, x: float) -> float:
        """Arc length from x = 0 to ``x`` (negative for x < 0)."""
        return self._s0 * x + self._sine_series(self._a, 2.0 * self.k * x)

    def dsdx(self, x: float) -> float:
        c = self.ak * math.cos(self.k * x)
        return math.sqrt(1.0 + c * c)

    def _invert_newton(self, theta: float) -> float:
        x = theta / self._s0
        for _ in range(60):
            dx = (self.arc_length(x) - theta) / self.dsdx(x)
            x -= dx
            if abs(dx) <= 1e-14 * max(1.0, abs(x)):
                break
        return x

    def x_of_theta(self, theta: float) -> float:
        """Inverse of :meth:`arc_length`: series initial guess, then one Newton step."""
        x = theta / self._s0 + self._sine_series(self._b, 2 * math.pi * theta / self._period_s)
        return x - (self.arc_length(x) - theta) / self.dsdx(x)

    def point(self, theta: float) -> PathPoint:
        # x_of_theta, arc_length, dsdx and the series inlined (this runs several times per macro step)
        sin, cos = math.sin, math.cos
        w = _TWO_PI * theta / self._period_s
        s1, s0, c2, total = sin(w), 0.0, 2.0 * cos(w), 0.0
        for coef in self._b:
            total += coef * s1
            s1, s0 = c2 * s1 - s0, s1
        x = theta / self._s0 + total
        w = self._two_k * x
        s1, s0, c2, total = sin(w), 0.0, 2.0 * cos(w), 0.0
        for coef in self._a:
            total += coef * s1
            s1, s0 = c2 * s1 - s0, s1
        ak = self.ak
        d = ak * cos(self.k * x)
        x = x - (self._s0 * x + total - theta) / math.sqrt(1.0 + d * d)
        kx = self.k * x
        s, c = sin(kx), cos(kx)
        d1 = ak * c  # y'
        d2 = self._c2 * s  # y''
        d3 = self._c3 * c  # y'''
        q = 1.0 + d1 * d1
        q15 = q**1.5
        kappa = d2 / q15
        dkappa_dx = d3 / q15 - 3.0 * d1 * d2 * d2 / q**2.5
        return PathPoint(x, self.amplitude * s, math.atan(d1), kappa, dkappa_dx / math.sqrt(q))

    def max_curvature(self) -> float:
        """max |kappa| = A k^2, reached where the sine peaks."""
        return self.amplitude * self.k * self.k


def _leading(coeffs: Sequence[float], rel: float) -> tuple[float, ...]:
    """The leading terms of a series, up to the last one above ``rel`` times the sum of their magnitudes."""
    threshold = rel * sum(abs(c) for c in coeffs)
    keep = max((i + 1 for i, c in enumerate(coeffs) if abs(c) > threshold), default=0)
    return tuple(coeffs[:keep])


class PolylinePath(Path):
    """Straight segments through waypoints; gamma_p jumps at each inner waypoint, kappa = 0 elsewhere.

    Before the first and after the last waypoint the first and last segments are extended, so theta may leave
    [0, length] (the update law COG-eq:teta is global) and the errors stay defined.
    """

    code = 2

    def __init__(self, waypoints: Sequence[tuple[float, float]]):
        pts = [(float(x), float(y)) for x, y in waypoints]
        if len(pts) < 2:
            raise ValueError("a polyline path needs at least two waypoints")
        self.waypoints = tuple(pts)
        starts, headings, total = [], [], 0.0
        for (x0, y0), (x1, y1) in zip(pts, pts[1:]):
            seg = math.hypot(x1 - x0, y1 - y0)
            if not seg > 0:
                raise ValueError(f"repeated waypoint {(x0, y0)}")
            starts.append(total)
            headings.append(math.atan2(y1 - y0, x1 - x0))
            total += seg
        self._starts = tuple(starts)
        self._headings = tuple(headings)
        self.corners = tuple(starts[1:])
        self.length = total

    def point(self, theta: float) -> PathPoint:
        return self.point_on(theta, self.segment(theta))

    def point_on(self, theta: float, piece: int) -> PathPoint:
        g = self._headings[piece]
        x0, y0 = self.waypoints[piece]
        ds = theta - self._starts[piece]
        return PathPoint(x0 + ds * math.cos(g), y0 + ds * math.sin(g), g, 0.0, 0.0)

    def max_curvature(self) -> float:
        return 0.0


def zigzag_path() -> PolylinePath:
    """The paper's zig-zag: y = x on x in [0, 1500], then y = -x + 3000 up to x = 2600."""
    return PolylinePath([(0.0, 0.0), (1500.0, 1500.0), (2600.0, 400.0)])


def make_path(code: int, **options: float) -> Path:
    """Built-in path chosen by the FMU parameter ``path``: 1 = sine, 2 = zig-zag."""
    if code == SinePath.code:
        return SinePath(**options)
    if code == PolylinePath.code:
        return zigzag_path()
    raise ValueError(f"unknown path code {code!r}: 1 = sine, 2 = zig-zag")
