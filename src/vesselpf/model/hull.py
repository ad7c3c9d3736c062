"""The 3-DOF hull: matrices M, D, B (``COG_eq:B``), the pivot point and the pivot-point model ``COG-eq:dynsys``.

The pivot point is that of Fredriksen & Pettersen (2004); ``PivotModel`` holds ``F_ur``, ``X``, ``Y``, ``F_r``
(``COG-eq:Xur``, ``COG-eq:Yur``). Plain floats and tuples (no numpy): this code runs inside FMUs on every step.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace

Vec3 = tuple[float, float, float]
Mat3 = tuple[Vec3, Vec3, Vec3]

#: names of the structural nonzeros of M, D (3x3) and B (3x2) of a port-starboard symmetric hull
MATRIX_ENTRIES = ("m11", "m22", "m23", "m32", "m33", "d11", "d22", "d23", "d32", "d33", "b11", "b22", "b32")


class VesselError(ValueError):
    """Hull parameters the model cannot use (non-finite, singular or non-positive mass matrix, no pivot point)."""


@dataclass(frozen=True)
class Vessel:
    """Port-starboard symmetric hull, ``COG_eq:B``: M, D (3x3) and B (3x2) at one body-fixed reference point.

    Defaults: the paper's offshore supply vessel (SI units, at the centre of gravity; source in docs/vessel.md).
    """

    m11: float = 7.22e6
    m22: float = 1.21e7
    m23: float = -3.63e7
    m32: float = -3.63e7
    m33: float = 4.75e9
    d11: float = 95070.0
    d22: float = 4.34e6
    d23: float = -2.27e6
    d32: float = -1.88e7
    d33: float = 7.57e8
    b11: float = 1.0
    b22: float = -1.13e6
    b32: float = 9.63e7

    # -- matrices -----------------------------------------------------------------------------------------------
    @property
    def M(self) -> Mat3:
        return ((self.m11, 0.0, 0.0), (0.0, self.m22, self.m23), (0.0, self.m32, self.m33))

    @property
    def D(self) -> Mat3:
        return ((self.d11, 0.0, 0.0), (0.0, self.d22, self.d23), (0.0, self.d32, self.d33))

    @property
    def B(self) -> tuple[tuple[float, float], ...]:
        return ((self.b11, 0.0), (0.0, self.b22), (0.0, self.b32))

    def as_dict(self) -> dict:
        return {f.name: getattr(self, f.name) for f in fields(self)}

    def validate(self) -> Vessel:
        """Raise :class:`VesselError` naming the entry if the hull cannot be simulated or controlled."""
        for name in MATRIX_ENTRIES:
            value = getattr(self, name)
            if not math.isfinite(value):
                raise VesselError(f"{name} = {value!r} is not finite")
        if not self.m11 > 0:
            raise VesselError(f"m11 = {self.m11!r} must be positive")
        det = self.m22 * self.m33 - self.m23 * self.m32
        if not (self.m22 > 0 and self.m33 > 0 and det > 0):
            raise VesselError(
                f"mass matrix not positive definite: m22 = {self.m22!r}, m33 = {self.m33!r}, "
                f"m22*m33 - m23*m32 = {det!r}"
            )
        if self.b11 == 0:
            raise VesselError("b11 = 0: the surge thrust has no effect")
        return self

    # -- change of reference point ------------------------------------------------------------------------------
    def pivot_offset(self) -> float:
        """eps: distance of the pivot point ahead of this reference point, where the sway row of M^-1 B vanishes.

        With H = I, H[1,2] = -eps: sway row of (H^-1 M^-1 B) = (M^-1 B)[1] + eps (M^-1 B)[2] = 0, i.e.
        eps = -(m33 b22 - m23 b32) / (m22 b32 - m32 b22) (Fredriksen & Pettersen 2004; docs/vessel.md).
        """
        den = self.m22 * self.b32 - self.m32 * self.b22
        if den == 0:
            raise VesselError("the rudder does not act on yaw at any point (m22 b32 - m32 b22 = 0): no pivot point")
        return -(self.m33 * self.b22 - self.m23 * self.b32) / den

    def moved(self, eps: float) -> Vessel:
        """The same hull with the body frame moved ``eps`` ahead along the centre line: H^T M H, H^T D H, H^T B."""

        # H = [[1,0,0],[0,1,-eps],[0,0,1]]; (H^T A H)[1,2] = a12' ...: only the 2x2 sway-yaw block changes.
        def block(a22, a23, a32, a33):
            return (a22, a23 - eps * a22, a32 - eps * a22, a33 - eps * (a23 + a32) + eps * eps * a22)

        m22, m23, m32, m33 = block(self.m22, self.m23, self.m32, self.m33)
        d22, d23, d32, d33 = block(self.d22, self.d23, self.d32, self.d33)
        return replace(
            self, m23=m23, m32=m32, m33=m33, d23=d23, d32=d32, d33=d33, b32=self.b32 - eps * self.b22, m22=m22, d22=d22
        )

    def at_pivot(self) -> Vessel:
        """The hull expressed at its pivot point: the model of ``COG-eq:dynsys``."""
        return self.moved(self.pivot_offset())


# -- pivot-point model COG-eq:dynsys ----------------------------------------------------------------------------
@dataclass(frozen=True)
class PivotModel:
    """Coefficients of ``COG-eq:dynsys`` for a hull expressed at its pivot point.

    u_r' = F_ur(v_r, r) - d11/m11 u_r + tau_u;  v_r' = X(u_r) r + Y(u_r) v_r;  r' = F_r(u_r, v_r, r) + tau_r,
    with X(u) = aX u + bX (``COG-eq:Xur``), Y(u) = aY u + bY (``COG-eq:Yur``), and (tau_u, tau_r) = M^-1 B f.
    """

    hull: Vessel

    def __post_init__(self):
        h = self.hull
        det = h.m22 * h.m33 - h.m23 * h.m32
        object.__setattr__(self, "det", det)
        object.__setattr__(self, "aX", (h.m23 * h.m32 - h.m11 * h.m33) / det)
        object.__setattr__(self, "bX", (h.d33 * h.m23 - h.d23 * h.m33) / det)
        object.__setattr__(self, "aY", (h.m22 - h.m11) * h.m23 / det)
        object.__setattr__(self, "bY", -(h.d22 * h.m33 - h.d32 * h.m23) / det)
        # effect of f = (T_u, T_r) on (u_r', r'): M^-1 B, surge and yaw rows
        object.__setattr__(self, "gain_u", h.b11 / h.m11)
        object.__setattr__(self, "gain_r", (h.m22 * h.b32 - h.m32 * h.b22) / det)
        object.__setattr__(self, "gain_v", (h.m33 * h.b22 - h.m23 * h.b32) / det)

    def X(self, u):
        """Sway coupling to yaw rate, ``COG-eq:Xur``."""
        return self.aX * u + self.bX

    def Y(self, u):
        """Sway damping, ``COG-eq:Yur`` (Assumption 2 asks Y < 0)."""
        return self.aY * u + self.bY

    def F_ur(self, v, r):
        """Surge Coriolis term (m22 v_r + m23 r) r / m11 of ``COG-eq:urdot``."""
        h = self.hull
        return (h.m22 * v + h.m23 * r) * r / h.m11

    def F_r(self, u, v, r):
        """Yaw dynamics without input, ``COG-eq:rdot``."""
        h = self.hull
        return (
            (h.m23 * h.d22 - h.m22 * (h.d32 + (h.m22 - h.m11) * u)) * v
            + (h.m23 * (h.d23 + h.m11 * u) - h.m22 * (h.d33 + h.m23 * u)) * r
        ) / self.det

    def dF_ur(self, v, r) -> tuple[float, float]:
        """(dF_ur/dv_r, dF_ur/dr) of the surge Coriolis term."""
        h = self.hull
        return h.m22 * r / h.m11, (h.m22 * v + 2.0 * h.m23 * r) / h.m11

    def dF_r(self, u, v, r) -> Vec3:
        """(dF_r/du_r, dF_r/dv_r, dF_r/dr) of the yaw dynamics ``COG-eq:rdot``."""
        h = self.hull
        return (
            (-h.m22 * (h.m22 - h.m11) * v + (h.m23 * h.m11 - h.m22 * h.m23) * r) / self.det,
            (h.m23 * h.d22 - h.m22 * (h.d32 + (h.m22 - h.m11) * u)) / self.det,
            (h.m23 * (h.d23 + h.m11 * u) - h.m22 * (h.d33 + h.m23 * u)) / self.det,
        )

    def accelerations(self, u, v, r, tau_u, tau_r) -> Vec3:
        """(u_r', v_r', r') of ``COG-eq:urdot``-``COG-eq:rdot``."""
        h = self.hull
        return (self.F_ur(v, r) - h.d11 / h.m11 * u + tau_u, self.X(u) * r + self.Y(u) * v, self.F_r(u, v, r) + tau_r)

    def allocate(self, tau_u: float, tau_r: float) -> tuple[float, float]:
        """f = (T_u, T_r) that produces the accelerations (tau_u, tau_r); the sway row of M^-1 B is zero here."""
        return tau_u / self.gain_u, tau_r / self.gain_r


# -- reference points --------------------------------------------------------------------------------------------
def cg_to_point(state, eps: float):
    """Plant state at the CG -> the same motion at a point ``eps`` ahead: x + eps cos psi, ..., v_r + eps r."""
    x, y, psi, u, v, r = state
    return (x + eps * math.cos(psi), y + eps * math.sin(psi), psi, u, v + eps * r, r)


def point_to_cg(state, eps: float):
    """Inverse of :func:`cg_to_point`."""
    return cg_to_point(state, -eps)


SUPPLY_VESSEL = Vessel()
