"""Monolithic reference solution of the closed loop: plant + observer + path variable as ONE ODE, solved by solve_ivp.

Built only from the core functions the FMUs use (``vessel.plant_rhs``, ``observer.observer_rhs``/``estimate``,
``Controller.evaluate``/``theta_rate``), so it differs from the co-simulation only by the co-simulation's zero-order
hold between components and its fixed-step integrators. The vector field is discontinuous where the zig-zag's
heading gamma_p jumps (a path corner) and where the current switches (theta = ``case.switch_theta``): the solve is
split there (terminal events on theta) and restarted, and inside each piece the path is the piece's smooth
extension, so no integration step ever straddles a discontinuity.

``plant="pivot"`` replaces the CG-frame plant by the pivot-point model ``COG-eq:dynsys`` (``PivotModel``, tau from
the controller, kinematics of the pivot point): it must reproduce the CG solution after ``cg_to_point`` — an
independent check of the change of reference point used by the controller.
"""
from __future__ import annotations

import math
import time as _time
from dataclasses import dataclass, field
from typing import Dict, List, Optional, Tuple

import numpy as np
from scipy.integrate import solve_ivp

from .cases import CaseStudy
from .control import ControlError, Controller
from .observer import estimate, initial_state, lyapunov_W
from .paths import Path, PolylinePath, make_path
from .vessel import PivotModel, cg_to_point, generalized_force, kinematics, plant_rhs, point_to_cg

#: state vector layout of the monolithic ODE
STATE = ("x", "y", "psi", "u_r", "v_r", "r", "x_hat", "y_hat", "Vx_hat", "Vy_hat", "theta")

PLANT_OUTPUTS = ("x", "y", "psi", "u_r", "v_r", "r")
OBSERVER_OUTPUTS = ("x_hat", "y_hat", "Vx_hat", "Vy_hat", "dx_hat", "dy_hat", "dVx_hat", "dVy_hat",
                    "ddVx_known", "ddVy_known")
#: controller outputs of docs/fmu-interfaces.md -> ControlOutput field (path point handled separately)
CONTROLLER_OUTPUTS = {"T_u": "T_u", "T_r": "T_r", "X": "X", "Y": "Y", "N": "N", "x_bp": "x_bp", "y_bp": "y_bp",
                      "psi_d": "psi_d", "psi_tilde": "psi_tilde", "r_d": "r_d", "r_tilde": "r_tilde", "C_r": "C_r",
                      "g": "g", "Delta": "delta", "tau_u": "tau_u", "tau_r": "tau_r"}


class ReferenceError(RuntimeError):
    """The reference solve failed (integrator failure or control law undefined); ``result`` holds what was computed."""

    def __init__(self, message: str, result: "ReferenceResult"):
        super().__init__(message)
        self.result = result


@dataclass
class ReferenceResult:
    """Sampled reference solution, keyed like ``vesselpf.runner.simulate`` results ("plant.x", ...)."""

    time: np.ndarray
    columns: Dict[str, np.ndarray]
    complete: bool
    message: str = ""
    nfev: int = 0
    wall_time: float = 0.0
    #: (time, kind, theta) of every restart: kind is "corner+", "corner-" or "switch"
    events: List[Tuple[float, str, float]] = field(default_factory=list)

    def __getitem__(self, name: str) -> np.ndarray:
        return self.columns[name]

    def to_csv(self, path) -> None:
        names = list(self.columns)
        data = np.column_stack([self.time] + [self.columns[n] for n in names])
        np.savetxt(path, data, delimiter=",", header=",".join(["time"] + names), comments="")


# -- pieces of the path --------------------------------------------------------------------------------------------
class _ShiftedPath(Path):
    """``inner`` with its arc length shifted by ``offset``: point(theta) = inner.point(theta - offset)."""

    def __init__(self, inner: Path, offset: float):
        self.inner, self.offset = inner, offset
        self.code = inner.code
        self.length = inner.length + offset

    def point(self, theta: float):
        return self.inner.point(theta - self.offset)


def path_pieces(path: Path) -> List[Path]:
    """One smooth path per piece between corners: piece k is segment k extended beyond both its ends.

    A polyline's segment k is rebuilt as the two-waypoint ``PolylinePath`` (whose only segment is extended both
    ways) shifted to its arc length; a path without corners is its own single piece.
    """
    if not path.corners:
        return [path]
    if not isinstance(path, PolylinePath):
        raise ValueError(f"{type(path).__name__} has corners but no known smooth pieces: the reference cannot "
                         "split its solve there")
    starts = (0.0,) + tuple(path.corners)
    wps = path.waypoints
    return [_ShiftedPath(PolylinePath([wps[k], wps[k + 1]]), starts[k]) for k in range(len(starts))]


# -- the closed loop ------------------------------------------------------------------------------------------------
class ClosedLoop:
    """The closed loop of one case as an ODE in :data:`STATE` (CG plant) or with the pivot-point plant."""

    def __init__(self, case: CaseStudy, plant: str = "cg", path: Optional[Path] = None):
        if plant not in ("cg", "pivot"):
            raise ValueError(f"plant = {plant!r}: choose 'cg' or 'pivot'")
        self.case, self.plant = case, plant
        self.path = path if path is not None else make_path(case.path)
        self.hull = case.hull.validate()
        self.obs_gains = case.observer.validate()
        self.controllers = [Controller(self.hull, p, case.gains) for p in path_pieces(self.path)]
        self.corners = tuple(self.path.corners)
        self.eps = self.hull.pivot_offset()
        self.pivot = PivotModel(self.hull.moved(self.eps))

    # mode = (piece index, switched)
    def current(self, switched: bool) -> Tuple[float, float]:
        return tuple(self.case.current2 if switched else self.case.current1)

    def initial_mode(self, theta: float) -> Tuple[int, bool]:
        return self.path.segment(theta), theta >= self.case.switch_theta

    def initial_state(self) -> np.ndarray:
        cg = self.case.initial_cg()
        plant = cg_to_point(cg, self.eps) if self.plant == "pivot" else cg
        return np.array(list(plant) + list(initial_state(cg[0], cg[1])) + [self.case.theta0], dtype=float)

    def measurement(self, s) -> Tuple[float, ...]:
        """CG motion (x, y, psi, u_r, v_r, r) that the observer and controller measure."""
        plant = (s[0], s[1], s[2], s[3], s[4], s[5])
        return point_to_cg(plant, self.eps) if self.plant == "pivot" else plant

    def outputs(self, s, mode):
        """(measurement, estimate, ControlOutput) at state ``s``; raises ControlError."""
        meas = self.measurement(s)
        est = estimate(self.obs_gains, (s[6], s[7], s[8], s[9]), *meas[:5])
        return meas, est, self.controllers[mode[0]].evaluate(s[10], meas, est)

    def rhs(self, t, s, mode):
        meas, est, out = self.outputs(s, mode)
        cur = self.current(mode[1])
        if self.plant == "cg":
            d_plant = plant_rhs(self.hull, meas, generalized_force(self.hull, out.T_u, out.T_r), cur)
        else:
            u, v, r = s[3], s[4], s[5]
            xd, yd = kinematics(u, v, s[2], cur[0], cur[1])
            d_plant = (xd, yd, r) + tuple(self.pivot.accelerations(u, v, r, out.tau_u, out.tau_r))
        theta_dot = self.controllers[mode[0]].theta_rate(s[10], meas, est.Vx, est.Vy)
        return (*d_plant, est.dx, est.dy, est.dVx, est.dVy, theta_dot)

    def events(self, mode):
        """Terminal events of the piece: theta crossing the corners around piece ``mode[0]``, and the switch."""
        evs, kinds = [], []
        k, switched = mode

        def make(level, direction):
            def ev(t, s, *_):
                return s[10] - level
            ev.terminal, ev.direction, ev.level = True, direction, level
            return ev

        if k < len(self.corners):
            evs.append(make(self.corners[k], 1.0)); kinds.append("corner+")
        if k > 0:
            evs.append(make(self.corners[k - 1], -1.0)); kinds.append("corner-")
        if not switched and math.isfinite(self.case.switch_theta) and self.case.switch_theta < 1e299:
            evs.append(make(self.case.switch_theta, 1.0)); kinds.append("switch")
        return evs, kinds

    # -- sampled diagnostics ------------------------------------------------------------------------------------
    def sample(self, times, states, modes) -> Dict[str, np.ndarray]:
        """Every FMU output of docs/fmu-interfaces.md at the sampled states (controller, observer, current)."""
        cols: Dict[str, list] = {}

        def put(name, value):
            cols.setdefault(name, []).append(value)

        for s, mode in zip(states.T, modes):
            meas, est, out = self.outputs(s, mode)
            for name, value in zip(PLANT_OUTPUTS, meas):
                put("plant." + name, value)
            pv = cg_to_point(meas, self.eps)
            for name, value in zip(("x", "y", "v_r"), (pv[0], pv[1], pv[4])):
                put("pivot." + name, value)
            for name, value in zip(OBSERVER_OUTPUTS, (est.x, est.y, est.Vx, est.Vy, est.dx, est.dy,
                                                      est.dVx, est.dVy, est.ddVx, est.ddVy)):
                put("observer." + name, value)
            put("controller.theta", s[10])
            for name, attr in CONTROLLER_OUTPUTS.items():
                put("controller." + name, getattr(out, attr))
            put("controller.x_path", out.path.x)
            put("controller.y_path", out.path.y)
            put("controller.gamma_path", out.path.gamma)
            put("controller.kappa_path", out.path.kappa)
            put("controller.VT_hat", out.VT_hat)
            put("controller.VN_hat", out.VN_hat)
            cur = self.current(mode[1])
            put("current.V_x", cur[0])
            put("current.V_y", cur[1])
            put("current.switched", 1.0 if mode[1] else 0.0)
            put("observer.W", lyapunov_W(self.obs_gains, (s[6], s[7], s[8], s[9]), meas[0], meas[1], *cur))
        return {k: np.asarray(v, dtype=float) for k, v in cols.items()}


def _apply_event(loop: ClosedLoop, mode, kind):
    k, switched = mode
    if kind == "corner+":
        return (k + 1, switched)
    if kind == "corner-":
        return (k - 1, switched)
    return (k, True)


def solve_reference(case: CaseStudy, stop: Optional[float] = None, output_interval: Optional[float] = None,
                    rtol: float = 1e-10, atol: float = 1e-10, method: str = "DOP853", plant: str = "cg",
                    initial: Optional[np.ndarray] = None, raise_on_failure: bool = True,
                    max_step: float = np.inf) -> ReferenceResult:
    """Solve the closed loop of ``case`` from 0 to ``stop`` (default ``case.stop_time``), sampled every
    ``output_interval`` (default ``case.output_interval``), restarting at corners and at the current switch.

    ``initial`` overrides the initial state (layout :data:`STATE`, plant part at the CG, or at the pivot for
    ``plant="pivot"``). On failure (ControlError, integrator failure) raises :class:`ReferenceError` carrying the
    partial result, or returns it with ``complete=False`` if ``raise_on_failure`` is false.
    """
    stop = float(case.stop_time if stop is None else stop)
    dt = float(case.output_interval if output_interval is None else output_interval)
    if not (stop > 0 and dt > 0 and math.isfinite(stop) and math.isfinite(dt)):
        raise ValueError(f"stop = {stop!r} and output_interval = {dt!r} must be finite and positive")
    loop = ClosedLoop(case, plant)
    s = loop.initial_state() if initial is None else np.asarray(initial, dtype=float).copy()
    if s.shape != (len(STATE),):
        raise ValueError(f"initial state must have {len(STATE)} entries {STATE}, got shape {s.shape}")
    n_out = int(math.floor(stop / dt + 1e-9))
    grid = np.arange(n_out + 1) * dt
    if grid[-1] < stop - 1e-9 * stop:
        grid = np.append(grid, stop)
    mode = loop.initial_mode(s[10])
    t, times, states, modes, events = 0.0, [], [], [], []
    nfev, message, ok = 0, "", True
    start = _time.perf_counter()
    while t < stop:
        evs, kinds = loop.events(mode)
        pending = grid[grid >= t - 1e-12]
        if times and pending.size and abs(pending[0] - times[-1]) < 1e-12:
            pending = pending[1:]
        try:
            sol = solve_ivp(loop.rhs, (t, stop), s, method=method, t_eval=pending, events=evs, args=(mode,),
                            rtol=rtol, atol=atol, max_step=max_step)
        except ControlError as exc:
            ok, message = False, f"control law undefined in the piece starting at t = {t:.6g} s: {exc}"
            break
        nfev += sol.nfev
        sol_t = np.asarray(sol.t, dtype=float)
        if sol_t.size:
            times.extend(sol_t.tolist()); states.append(np.asarray(sol.y)); modes.extend([mode] * sol_t.size)
        if sol.status == -1:
            ok, message = False, f"solve_ivp failed after t = {t:.6g} s: {sol.message}"
            break
        if sol.status == 0:
            break
        # terminal event: restart at the earliest; every event whose theta level is reached there applies too
        # (the zig-zag's switch coincides with its corner)
        fired = [(te[0], i, ye[0]) for i, (te, ye) in enumerate(zip(sol.t_events, sol.y_events)) if te.size]
        t_e, _, s = min(fired, key=lambda f: f[0])
        s = np.array(s, dtype=float)
        for i, ev in enumerate(evs):
            if abs(s[10] - ev.level) <= 1e-9 * max(1.0, abs(ev.level)):
                mode = _apply_event(loop, mode, kinds[i])
                events.append((float(t_e), kinds[i], float(s[10])))
        if t_e <= t:  # guard against an event re-firing at the restart
            ok, message = False, f"event at t = {t_e:.6g} s did not advance time"
            break
        t = t_e
    wall = _time.perf_counter() - start
    if states:
        tt = np.asarray(times)
        yy = np.concatenate(states, axis=1)
        try:
            columns = loop.sample(tt, yy, modes)
        except ControlError as exc:  # cannot happen on accepted states, but never lose the trajectory
            columns = {"state." + n: yy[i] for i, n in enumerate(STATE)}
            ok, message = False, message or f"diagnostics failed: {exc}"
    else:
        tt, columns = np.zeros(0), {}
    result = ReferenceResult(tt, columns, ok and bool(tt.size) and tt[-1] >= stop - 1e-9 * stop, message, nfev,
                             wall, events)
    if not ok and raise_on_failure:
        raise ReferenceError(f"reference of case {case.name!r}: {message}", result)
    return result
