"""The guidance-controller: surge law ``COG-eq:tauu``, yaw law ``COG-eq:tau_rgl`` and thrust allocation.

The controller measures the plant at its CG, moves the measurement to the pivot point (where the paper's model
``COG-eq:dynsys`` holds), evaluates the generated guidance / yaw-rate reference of :mod:`vesselpf.model.yaw_terms`
and allocates (tau_u, tau_r) to thrust and rudder angle f = (T_u, T_r).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

from .guidance import current_in_path_frame, path_errors, theta_rate, wrap_angle
from .hull import PivotModel, Vessel, cg_to_point
from .integrate import integrate
from .observer import CurrentEstimate
from .paths import Path, PathPoint
from .plant import generalized_force, held_rhs, kinematics, stable_substep
from .sampled_motion import MotionTrend
from .yaw_terms import yaw_terms

#: longest RK4 substep [s] of ``Controller.predict_measurement`` (the plant's own default)
_PREDICTION_SUBSTEP = 0.05


class ControlError(ValueError):
    """The control law cannot be evaluated; ``variable`` and ``value`` name the cause."""

    def __init__(self, variable: str, value: float, message: str):
        super().__init__(f"{variable} = {value!r}: {message}")
        self.variable = variable
        self.value = value


@dataclass(frozen=True)
class ControllerGains:
    """Gains and references of the guidance-controller (paper's case studies; k_delta chosen, see docs)."""

    u_rd: float = 5.0  # desired relative surge speed [m/s], constant (u_rd' = 0)
    k_u: float = 0.1  # surge gain [1/s], COG-eq:tauu
    k1: float = 40.0  # yaw-rate gain [1/s], COG-eq:tau_rgl
    k2: float = 100.0  # yaw-angle gain [1/s^2], COG-eq:tau_rgl
    k_delta: float = 1.0  # path-variable gain [m/s], COG-eq:teta
    mu: float = 1000.0  # look-ahead constant [m^2], COG-eq:Delta
    # saturation-aware yaw feedback (docs/saturation-design.md); the defaults switch it off (the paper's law):
    k1_boost: float = 0.0  # extra yaw-rate gain inside the heading layer [1/s]
    k2_boost: float = 0.0  # extra yaw-angle gain inside the heading layer [1/s^2]
    r_layer: float = math.inf  # width of the bounded yaw-rate boost [rad/s]
    psi_layer: float = math.inf  # width of the heading layer [rad]

    def validate(self) -> ControllerGains:
        for name in PAPER_GAIN_NAMES:
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ControlError(name, value, "must be finite and positive")
        for name in ("k1_boost", "k2_boost"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ControlError(name, value, "must be finite and >= 0 (0: no boost)")
        for name in LAYER_NAMES:
            value = getattr(self, name)
            if not value > 0:  # inf allowed: the boost is then linear (a plain gain increase)
                raise ControlError(name, value, "must be positive (inf: no layer)")
        return self

    @classmethod
    def from_parameters(cls, **values: float) -> ControllerGains:
        """Gains from FMU/SSV parameter values, where a layer width of 0 means "no layer" (an FMI start value
        cannot be infinite); the boost's parameters may be absent (off)."""
        for name in LAYER_NAMES:
            if values.get(name) == 0:
                values[name] = math.inf
        return cls(**values)

    @property
    def boosted(self) -> bool:
        """The yaw feedback has the bounded gain boost near the origin (else it is the paper's, bit for bit)."""
        return self.k1_boost > 0 or self.k2_boost > 0


#: the paper's gains (the controller FMU's parameters) and those of the saturation-aware option
PAPER_GAIN_NAMES = ("u_rd", "k_u", "k1", "k2", "k_delta", "mu")
BOOST_GAIN_NAMES = ("k1_boost", "k2_boost", "r_layer", "psi_layer")
LAYER_NAMES = ("r_layer", "psi_layer")


def _tanh_layer(x: float, width: float) -> float:
    """width * tanh(x / width): slope 1 at 0, bounded by width (x itself for an infinite width)."""
    return x if width == math.inf else width * math.tanh(x / width)


def _sech2_layer(x: float, width: float) -> float:
    """sech^2(x / width) in (0, 1], 1 at 0 (1 everywhere for an infinite width); no overflow for large x."""
    if width == math.inf:
        return 1.0
    e = math.exp(-2.0 * abs(x) / width)
    return 4.0 * e / (1.0 + e) ** 2


def yaw_feedback(gains: ControllerGains, r_tilde: float, psi_tilde: float, C_r: float) -> float:
    """Feedback part of ``COG-eq:tau_rgl``: k1 r~ + k2 C_r psi~, plus the bounded boost near the origin,

    k1_boost phi(psi~) w_r tanh(r~ / w_r) + k2_boost C_r w_psi tanh(psi~ / w_psi),  phi = sech^2(psi~ / w_psi).

    Near the origin the gains are k1 + k1_boost and k2 + k2_boost; for |psi~| >> w_psi they are k1 and k2 plus a
    bounded term. V = r~^2/2 + k2 psi~^2/2 + k2_boost w_psi^2 ln cosh(psi~/w_psi) gives
    V' = -r~ (k1 r~ + k1_boost phi w_r tanh(r~/w_r)) <= -k1 r~^2 on the nominal error dynamics, as the paper's
    V of ``COG-eq:V1thm`` does (docs/saturation-design.md).
    """
    G = gains
    fb = G.k1 * r_tilde + G.k2 * C_r * psi_tilde
    if G.boosted:
        fb += G.k1_boost * _sech2_layer(psi_tilde, G.psi_layer) * _tanh_layer(
            r_tilde, G.r_layer
        ) + G.k2_boost * C_r * _tanh_layer(psi_tilde, G.psi_layer)
    return fb


class ControlOutput(NamedTuple):
    """Actuator commands, generalized force at the CG and every diagnostic of the control law."""

    T_u: float
    T_r: float
    X: float
    Y: float
    N: float
    tau_u: float
    tau_r: float
    theta_dot: float
    x_bp: float
    y_bp: float
    psi_d: float
    psi_tilde: float
    r_d: float
    r_tilde: float
    C_r: float
    g: float
    Delta: float
    VT_hat: float
    VN_hat: float
    path: PathPoint


class Sensitivity(NamedTuple):
    """First-order dependence of the commands on the measured velocities at the CG (:data:`plant.SENSITIVITIES`)."""

    dT_u_du_r: float
    dT_u_dv_r: float
    dT_u_dr: float
    dT_r_dr: float


#: outputs of the path point at theta: ``PathPoint`` field -> output name
PATH_OUTPUTS = {"x": "x_path", "y": "y_path", "gamma": "gamma_path", "kappa": "kappa_path"}


def output_items(out: ControlOutput):
    """(name, value) of every scalar of ``out``: its fields, then the path point's as :data:`PATH_OUTPUTS`."""
    for name, value in zip(ControlOutput._fields[:-1], out[:-1]):
        yield name, value
    for field, name in PATH_OUTPUTS.items():
        yield name, getattr(out.path, field)


class Controller:
    """Guidance-controller for one hull (given at its CG), one path and one set of gains."""

    def __init__(self, hull_cg: Vessel, path: Path, gains: ControllerGains | None = None):
        self.hull = hull_cg.validate()
        self.gains = (gains if gains is not None else ControllerGains()).validate()
        self.path = path
        self.eps = hull_cg.pivot_offset()
        self.model = PivotModel(hull_cg.moved(self.eps))
        self._last_point = (None, None)  # (theta, path point): evaluate and theta's first RK4 stage share theta

    def point(self, theta: float) -> PathPoint:
        """The path's point at ``theta``; the last one is kept (a macro step asks for theta_k twice)."""
        last_theta, p = self._last_point
        if theta != last_theta:
            p = self.path.point(theta)
            self._last_point = (theta, p)
        return p

    def passed_corner(self, theta: float) -> tuple[int, float | None]:
        """(smooth piece of ``theta``, the corner that starts it or None): the last waypoint passed, which theta does
        not go back over (docs/verification.md, "Corners")."""
        piece = self.path.segment(theta) if self.path.corners else 0
        return piece, (self.path.corners[piece - 1] if piece > 0 else None)

    def theta_rate(self, theta: float, meas_cg, Vx_hat: float, Vy_hat: float, piece: int = 0) -> float:
        """theta' of ``COG-eq:teta`` (the controller's own state) at the measured CG motion; below the corner that
        starts ``piece`` on that piece's extension (the leg before it is done)."""
        x, y, psi, u, v, r = cg_to_point(meas_cg, self.eps)
        if piece == 0 or theta >= self.path.corners[piece - 1]:
            p = self.point(theta)
        else:
            p = self.path.point_on(theta, piece)
        x_bp, _ = path_errors(x, y, p.x, p.y, p.gamma)
        VT, _ = current_in_path_frame(Vx_hat, Vy_hat, p.gamma)
        return theta_rate(u, v, psi, p.gamma, x_bp, VT, self.gains.k_delta)

    def advance_theta(
        self,
        theta: float,
        meas_cg,
        Vx_hat: float,
        Vy_hat: float,
        dt: float,
        max_substep: float,
        predict: bool = True,
        trend: MotionTrend | None = None,
    ) -> float:
        """theta after a communication step ``dt`` with the inputs held (RK4 substeps of ``COG-eq:teta``).

        With ``predict`` the measured pose is carried along between samples by the known kinematics,
        (x, y)' = R(psi) [u_r, v_r] + V_hat and psi' = r, at the held velocities; with a ``trend`` as well, at the
        velocities extrapolated at its rates and with the current it saw (:mod:`vesselpf.model.sampled_motion`).
        Without ``predict`` the vessel seems to stand still while the path point advances, which biases x_b/p by
        about -theta' dt / 2 (docs/master.md).

        A corner of the path is a waypoint switch: once theta has passed it, theta' is that of the new leg (extended
        back over the corner) and theta does not go back below it; where theta' of the new leg points back, theta
        waits on the corner (docs/verification.md, "Corners").
        """
        piece, corner = self.passed_corner(theta)
        if predict and trend is not None:
            new = self._advance_theta_on_trend(theta, meas_cg, Vx_hat, Vy_hat, dt, max_substep, trend, piece)
        else:
            new = self._advance_theta_held(theta, meas_cg, Vx_hat, Vy_hat, dt, max_substep, predict, piece)
        return new if corner is None or new >= corner else corner

    def _advance_theta_held(self, theta, meas_cg, Vx_hat, Vy_hat, dt, max_substep, predict: bool, piece: int) -> float:
        """:meth:`advance_theta` with the pose carried along at the held velocities and V_hat (closed form), or held
        (not ``predict``)."""
        x0, y0, psi0, u, v, r = meas_cg
        last = [None, meas_cg]  # (tau, pose) of the last prediction: RK4's two midpoint stages share their tau

        def pose(tau):
            if tau == last[0]:
                return last[1]
            psi = psi0 + r * tau
            # closed-form integral of the kinematics at constant u_r, v_r, r and V_hat
            if abs(r) > 1e-12:
                sx = (math.sin(psi) - math.sin(psi0)) / r
                cx = (math.cos(psi0) - math.cos(psi)) / r
            else:
                sx, cx = tau * math.cos(psi0), tau * math.sin(psi0)
            x = x0 + u * sx - v * cx + Vx_hat * tau
            y = y0 + u * cx + v * sx + Vy_hat * tau
            last[0], last[1] = tau, (x, y, psi, u, v, r)
            return last[1]

        def rate(state):
            tau, th = state
            return (1.0, self.theta_rate(th, pose(tau) if predict else meas_cg, Vx_hat, Vy_hat, piece))

        return integrate(rate, (0.0, theta), dt, max_substep)[1]

    def _advance_theta_on_trend(
        self, theta, meas_cg, Vx_hat, Vy_hat, dt, max_substep, trend: MotionTrend, piece: int = 0
    ) -> float:
        """:meth:`advance_theta` with the pose integrated along (RK4 on (t, theta, x, y, psi)) at the trend's
        velocities and current; the law itself keeps the observer's V_hat."""
        _, _, _, u0, v0, r0 = meas_cg
        du, dv, dr, Vx, Vy = trend

        def rate(s):
            tau, th, x, y, psi = s
            u, v, r = u0 + du * tau, v0 + dv * tau, r0 + dr * tau
            theta_dot = self.theta_rate(th, (x, y, psi, u, v, r), Vx_hat, Vy_hat, piece)
            return (1.0, theta_dot, *kinematics(u, v, psi, Vx, Vy), r)

        return integrate(rate, (0.0, theta, *meas_cg[:3]), dt, max_substep)[1]

    def sensitivities(self, meas_cg) -> Sensitivity:
        """d(T_u, T_r)/d(u_r, v_r, r) at the measured CG motion, for a plant that expands the held commands in its
        velocities within a step (``plant.expanded_commands``). Exact for T_u (``COG-eq:tauu`` depends on the
        velocities only; v_r at the pivot is v_r + eps r). For T_r the part of ``COG-eq:tau_rgl`` that acts on r
        directly, the damping -k1 r and the cancelled -F_r; the guidance terms (r_d, its feedforward, C_r psi~)
        count as held, as they do under a zero-order hold."""
        _, _, _, u, v, r = cg_to_point(meas_cg, self.eps)
        m, eps = self.model, self.eps
        dFu_dv, dFu_dr = m.dF_ur(v, r)
        _, dFr_dv, dFr_dr = m.dF_r(u, v, r)
        return Sensitivity(
            (m.hull.d11 / m.hull.m11 - self.gains.k_u) / m.gain_u,
            -dFu_dv / m.gain_u,
            -(dFu_dr + eps * dFu_dv) / m.gain_u,
            -(dFr_dr + eps * dFr_dv + self.gains.k1) / m.gain_r,
        )

    def predict_measurement(
        self, meas_cg, Vx_hat: float, Vy_hat: float, thrust: float, rudder: float, sens, delay: float
    ) -> tuple[float, ...]:
        """The measured CG motion carried forward over a known transfer delay [s] by the controller's hull model
        (``plant.held_rhs`` at the estimated current), under the commands the plant applies meanwhile: the ones
        the controller gave last, expanded in the velocities with ``sens`` as the plant expands them. For hosts that
        pass values on one macro step late (libcosim, ecos: docs/interoperability.md)."""
        substep = stable_substep(self.hull, sens, _PREDICTION_SUBSTEP, delay)
        rhs = held_rhs(self.hull, thrust, rudder, (Vx_hat, Vy_hat), sens, meas_cg)
        return integrate(rhs, tuple(meas_cg), delay, substep)

    def evaluate(self, theta: float, meas_cg, est: CurrentEstimate) -> ControlOutput:
        """All outputs at one instant; ``meas_cg`` = (x, y, psi, u_r, v_r, r) at the CG, ``est`` the observer's.

        Raises :class:`ControlError` where the law is undefined: u_td^2 <= V_N_hat^2 (g) or C_r <= 0.
        """
        G, m = self.gains, self.model
        x, y, psi, u, v, r = cg_to_point(meas_cg, self.eps)  # pivot point
        p = self.point(theta)
        # surge: COG-eq:tauu, feedback-linearising so that u~' = -k_u u~ (COG-eq:utild); the print has
        # d11/m11 u_rd where d11/m11 u_r cancels the damping (docs/derivation.md); u_rd constant
        tau_u = -m.F_ur(v, r) + m.hull.d11 / m.hull.m11 * u - G.k_u * (u - G.u_rd)
        du = m.F_ur(v, r) - m.hull.d11 / m.hull.m11 * u + tau_u
        _, VN = current_in_path_frame(est.Vx_hat, est.Vy_hat, p.gamma)
        utd_sq = G.u_rd**2 + v**2
        if not utd_sq > VN * VN:
            raise ControlError(
                "VN_hat",
                VN,
                f"current estimate across the path reaches u_td = {math.sqrt(utd_sq):.6g} "
                "m/s: g (COG-eq:psidgl) is undefined",
            )
        known = (est.Vx_hat, est.Vy_hat, est.dVx_hat, est.dVy_hat, est.ddVx_known, est.ddVy_known)
        t = yaw_terms(*p, x, y, psi, u, v, r, du, *known, G.u_rd, G.mu, G.k_delta, m.aX, m.bX, m.aY, m.bY)
        if not math.isfinite(sum(t)):  # finite inputs: a product overflowed (x*x gives inf where x**2 raises)
            raise OverflowError("the guidance terms are not finite")
        if not t.C_r > 0:
            raise ControlError("C_r", t.C_r, "Condition 1 (C_r > 0) fails: the yaw-rate reference is undefined")
        psi_tilde = wrap_angle(psi - t.psi_d)
        r_tilde = r - t.r_d
        # COG-eq:tau_rgl: feedforward = known part of r_d', feedback on r~ and psi~
        if G.boosted:
            tau_r = -m.F_r(u, v, r) + t.r_d_dot - yaw_feedback(G, r_tilde, psi_tilde, t.C_r)
        else:  # the paper's law, evaluated exactly as before (bit for bit)
            tau_r = -m.F_r(u, v, r) + t.r_d_dot - G.k1 * r_tilde - G.k2 * t.C_r * psi_tilde
        T_u, T_r = m.allocate(tau_u, tau_r)
        X, Y, N = generalized_force(self.hull, T_u, T_r)
        forces = (T_u, T_r, X, Y, N, tau_u, tau_r)
        out = ControlOutput(
            *forces, t.theta_dot, t.x_bp, t.y_bp, t.psi_d, psi_tilde, t.r_d, r_tilde, t.C_r, t.g, t.delta, t.VT, t.VN, p
        )
        if not math.isfinite(sum(out[:-1])):  # one test in the usual case; then name the culprit
            for name, value in zip(ControlOutput._fields[:-1], out[:-1]):
                if not math.isfinite(value):
                    raise ControlError(name, value, "not finite")
        return out
