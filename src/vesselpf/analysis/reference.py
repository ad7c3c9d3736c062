"""Monolithic reference solution of the closed loop: plant + observer + path variable as ONE ODE (scipy, DOP853).

Built only from the core functions the FMUs use (``vessel.plant_rhs``, ``observer.observer_rhs``/``estimate``,
``Controller.evaluate``/``theta_rate``), so it differs from the co-simulation only by the co-simulation's zero-order
hold between components and its fixed-step integrators. Default: DOP853 at rtol = atol = 1e-10 (about 1e-9 m,
docs/verification.md); LSODA at 1e-12 is ten times cheaper and within ~1e-8 m.

The vector field is discontinuous where the zig-zag's heading gamma_p jumps (a path corner) and where the current
switches (theta = ``case.switch_theta``): the solve is split there (terminal events on theta) and restarted, and
inside each piece the path is the piece's smooth extension, so no integration step ever straddles a discontinuity.
A corner is a waypoint switch, as in the controller (``Controller.advance_theta``): once theta has reached it, the
loop runs on the new piece and theta does not go back below the corner; where theta' of the new piece points back
across it, theta waits on the corner (mode ``sliding``: the new piece's vector field with theta' = 0) until that
rate turns non-negative (docs/verification.md, "Corners").

With an ``actuators`` component in the case (``CaseStudy.actuator_limits``), the steering gear and propulsion of
``vesselpf.model.actuators`` sit between controller and plant: their dynamic channels are states appended to
:data:`STATE`, a pure rate limit adds the Filippov modes and events of :mod:`vesselpf.analysis.actuated`, and the
samples carry the actuator FMU's outputs (``actuators.T_u``, ``actuators.T_r``, ...).

``plant="pivot"`` replaces the CG-frame plant by the pivot-point model ``COG-eq:dynsys`` (``PivotModel``, tau from
the controller, kinematics of the pivot point): it must reproduce the CG solution after ``cg_to_point`` — an
independent check of the change of reference point used by the controller.
"""

from __future__ import annotations

import math
import time as _time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
from scipy.integrate import BDF, DOP853, LSODA, RK23, RK45, Radau
from scipy.optimize import brentq

from ..cases import CaseStudy
from ..model.actuators import Actuators
from ..model.control import ControlError, Controller, Sensitivity, output_items
from ..model.hull import PivotModel, cg_to_point, point_to_cg
from ..model.observer import estimate, initial_state, lyapunov_W
from ..model.paths import Path, PolylinePath
from ..model.plant import STATE as PLANT_STATE
from ..model.plant import generalized_force, kinematics, plant_rhs
from .actuated import FREE, ActuatorStates

#: state vector layout of the monolithic ODE (with actuators: their dynamic channels follow)
STATE = ("x", "y", "psi", "u_r", "v_r", "r", "x_hat", "y_hat", "Vx_hat", "Vy_hat", "theta")


class ReferenceSolveError(RuntimeError):
    """The reference solve failed (integrator failure or control law undefined); ``result`` holds what was computed."""

    def __init__(self, message: str, result: ReferenceResult):
        super().__init__(message)
        self.result = result


@dataclass
class ReferenceResult:
    """Sampled reference solution, keyed like ``vesselpf.runner.simulate`` results ("plant.x", ...)."""

    time: np.ndarray
    columns: dict[str, np.ndarray]
    complete: bool
    message: str = ""
    nfev: int = 0
    wall_time: float = 0.0
    #: (time, kind, theta) of every restart: "corner+" (theta reaches the next corner), "switch", "slide" (theta
    #: starts waiting on the corner it passed last), "leave+" (it leaves the corner), and the rudder's "reach" and
    #: "leave" (a pure rate limit)
    events: list[tuple[float, str, float]] = field(default_factory=list)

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


def path_pieces(path: Path) -> list[Path]:
    """One smooth path per piece between corners: piece k is segment k extended beyond both its ends.

    A polyline's segment k is rebuilt as the two-waypoint ``PolylinePath`` (whose only segment is extended both
    ways) shifted to its arc length; a path without corners is its own single piece.
    """
    if not path.corners:
        return [path]
    if not isinstance(path, PolylinePath):
        raise ValueError(
            f"{type(path).__name__} has corners but no known smooth pieces: the reference cannot split its solve there"
        )
    starts = (0.0,) + tuple(path.corners)
    wps = path.waypoints
    return [_ShiftedPath(PolylinePath([wps[k], wps[k + 1]]), starts[k]) for k in range(len(starts))]


# -- the closed loop ------------------------------------------------------------------------------------------------
class Mode(NamedTuple):
    """Discrete state of the piecewise-smooth loop: path piece, current switched, theta waiting on the corner below
    ``piece`` (``sliding``: theta' of the piece points back across it)."""

    piece: int
    switched: bool
    sliding: bool = False
    rudder: str = FREE  # the rudder's mode with a pure rate limit (vesselpf.analysis.actuated)


class ClosedLoop:
    """The closed loop of one case as an ODE in :data:`STATE` (CG plant) or with the pivot-point plant."""

    def __init__(self, case: CaseStudy, plant: str = "cg", path: Path | None = None):
        if plant not in ("cg", "pivot"):
            raise ValueError(f"plant = {plant!r}: choose 'cg' or 'pivot'")
        self.case, self.plant = case, plant
        self.path = path if path is not None else case.build_path()
        self.hull = case.hull.validate()
        self.obs_gains = case.observer.validate()
        self.current_law = case.current
        self.controllers = [Controller(case.controller_hull, p, case.gains) for p in path_pieces(self.path)]
        self.corners = tuple(self.path.corners)
        self.eps = self.hull.pivot_offset()
        self.pivot = PivotModel(self.hull.moved(self.eps))
        limits = case.actuator_limits
        self.act = None if limits.ideal else ActuatorStates(limits, len(STATE))
        if self.act is not None and plant != "cg":
            raise ValueError("a case with actuator limits needs the CG plant (plant='cg')")
        #: the state's layout: STATE and the actuators' dynamic channels
        self.state_names = STATE + (self.act.names if self.act is not None else ())

    def current(self, switched: bool) -> tuple[float, float]:
        return tuple(self.current_law.velocity(switched))

    def initial_mode(self, theta: float) -> Mode:
        return Mode(self.path.segment(theta), self.current_law.switched(False, theta))

    def start_mode(self, s) -> Mode:
        """The mode at the initial state ``s``: :meth:`initial_mode` and the rudder's mode."""
        mode = self.initial_mode(s[10])
        if self.act is None:
            return mode
        return mode._replace(rudder=self.act.mode_at(self, s, mode.piece, mode.switched))

    def initial_state(self) -> np.ndarray:
        cg = self.case.initial_cg()
        plant = cg_to_point(cg, self.eps) if self.plant == "pivot" else cg
        extra = self.act.initial() if self.act is not None else []
        return np.array(list(plant) + list(initial_state(cg[0], cg[1])) + [self.case.theta0] + extra, dtype=float)

    def measurement(self, s) -> tuple[float, ...]:
        """CG motion (x, y, psi, u_r, v_r, r) that the observer and controller measure."""
        plant = (s[0], s[1], s[2], s[3], s[4], s[5])
        return point_to_cg(plant, self.eps) if self.plant == "pivot" else plant

    def outputs(self, s, mode):
        """(measurement, estimate, ControlOutput) at state ``s``; raises ControlError."""
        meas = self.measurement(s)
        est = estimate(self.obs_gains, (s[6], s[7], s[8], s[9]), *meas[:5])
        return meas, est, self.controllers[mode.piece].evaluate(s[10], meas, est.current)

    def theta_rate(self, s, piece: int) -> float:
        """theta' of ``COG-eq:teta`` at state ``s`` with the path of ``piece`` (the controller's own state equation)."""
        meas = self.measurement(s)
        return self.controllers[piece].theta_rate(s[10], meas, s[8], s[9])

    def _rhs(self, s, piece: int, switched: bool, rudder: str = FREE):
        meas, est, out = self.outputs(s, Mode(piece, switched))
        cur = self.current(switched)
        if self.act is not None:  # the hull gets the actuators' actual thrust and rudder angle
            T_u, T_r = self.act.applied(s, out, rudder)
            d_plant = plant_rhs(self.hull, meas, generalized_force(self.hull, T_u, T_r), cur)
            theta_dot = self.controllers[piece].theta_rate(s[10], meas, est.Vx_hat, est.Vy_hat)
            d = (*d_plant, est.dx_hat, est.dy_hat, est.dVx_hat, est.dVy_hat, theta_dot)
            return d + tuple(self.act.derivatives(s, out, rudder))
        if self.plant == "cg":
            d_plant = plant_rhs(self.hull, meas, generalized_force(self.hull, out.T_u, out.T_r), cur)
        else:
            u, v, r = s[3], s[4], s[5]
            xd, yd = kinematics(u, v, s[2], cur[0], cur[1])
            d_plant = (xd, yd, r) + tuple(self.pivot.accelerations(u, v, r, out.tau_u, out.tau_r))
        theta_dot = self.controllers[piece].theta_rate(s[10], meas, est.Vx_hat, est.Vy_hat)
        return (*d_plant, est.dx_hat, est.dy_hat, est.dVx_hat, est.dVy_hat, theta_dot)

    def rhs(self, t, s, mode: Mode):
        """The closed-loop vector field in ``mode``; waiting on a corner: the piece's field with theta' = 0."""
        f = self._rhs(s, mode.piece, mode.switched, mode.rudder)
        return f[:10] + (0.0,) + f[11:] if mode.sliding else f

    def events(self, mode: Mode) -> list[Callable]:
        """Terminal events of ``mode``, each with ``kind``, ``direction`` and ``level`` (None: not a theta level).

        Smooth piece k: theta reaching the corner at its end, or back at the corner at its start (it waits there),
        and the current switch. Waiting on the corner below piece k: theta' of piece k turning non-negative. The
        rudder's events in both.
        """
        evs = []

        def make(kind, direction, level=None, piece=None):
            if level is not None:

                def ev(t, s):
                    return s[10] - level
            else:

                def ev(t, s):
                    return self.theta_rate(s, piece)

            ev.kind, ev.direction, ev.level = kind, direction, level
            return ev

        k = mode.piece
        if mode.sliding:
            evs.append(make("leave+", 1.0, piece=k))
        else:
            if k < len(self.corners):
                evs.append(make("corner+", 1.0, level=self.corners[k]))
            if k > 0:
                evs.append(make("slide", -1.0, level=self.corners[k - 1]))
            if not mode.switched and self.current_law.can_switch:
                evs.append(make("switch", 1.0, level=self.current_law.switch_theta))
        if self.act is not None:  # the rudder reaching its target or the target outrunning the gear
            evs += self.act.events(self, mode)
        return evs

    # -- sampled diagnostics ------------------------------------------------------------------------------------
    def sample(self, times, states, modes) -> dict[str, np.ndarray]:
        """The FMUs' outputs (named as the model's fields), the pivot point and W at the sampled states."""
        cols: dict[str, list] = {}

        def put(name, value):
            cols.setdefault(name, []).append(value)

        gear = Actuators(self.act.limits) if self.act is not None else None  # passes the sensitivities on
        for s, mode in zip(states.T, modes):
            meas, est, out = self.outputs(s, mode)
            for name, value in zip(PLANT_STATE, meas):
                put("plant." + name, value)
            pv = cg_to_point(meas, self.eps)
            for name, value in zip(("x", "y", "v_r"), (pv[0], pv[1], pv[4])):
                put("pivot." + name, value)
            for name, value in zip(est._fields, est):
                put("observer." + name, value)
            put("controller.theta", s[10])
            for name, value in output_items(out):
                put("controller." + name, value)
            sens = self.controllers[mode.piece].sensitivities(meas)
            for name, value in zip(Sensitivity._fields, sens):
                put("controller." + name, value)
            cur = self.current(mode.switched)
            put("current.V_x", cur[0])
            put("current.V_y", cur[1])
            put("current.switched", 1.0 if mode.switched else 0.0)
            put("reference.sliding", 1.0 if mode.sliding else 0.0)
            put("observer.W", lyapunov_W(self.obs_gains, (s[6], s[7], s[8], s[9]), meas[0], meas[1], *cur))
            if self.act is not None:
                for name, value in self.act.outputs(self, s, out, mode)._asdict().items():
                    put("actuators." + name, value)
                passed = gear.sensitivities(out.T_u, out.T_r, sens)
                for name, value in zip(Sensitivity._fields, passed):
                    put("actuators." + name, value)
        return {k: np.asarray(v, dtype=float) for k, v in cols.items()}


def _apply_event(mode: Mode, kind: str) -> Mode:
    if kind == "corner+":
        return Mode(mode.piece + 1, mode.switched)
    if kind == "slide":
        return Mode(mode.piece, mode.switched, True)
    if kind == "leave+":
        return Mode(mode.piece, mode.switched)
    return mode._replace(switched=True)


_METHODS = {"DOP853": DOP853, "RK45": RK45, "RK23": RK23, "Radau": Radau, "BDF": BDF, "LSODA": LSODA}


def _crossed(g_old: float, g_new: float, direction: float) -> bool:
    return (g_old < 0 <= g_new) if direction > 0 else (g_old > 0 >= g_new)


class _Samples:
    """The output grid of a solve and the states sampled on it from the integrator's dense output."""

    def __init__(self, stop: float, dt: float, s0, mode0):
        n_out = int(math.floor(stop / dt + 1e-9))
        grid = np.arange(n_out + 1) * dt
        self.grid = np.append(grid, stop) if grid[-1] < stop - 1e-9 * stop else grid
        self.times, self.states, self.modes, self.next = [0.0], [s0.copy()], [mode0], 1

    def due(self, t: float) -> bool:
        """Whether an output time lies at or before ``t``."""
        return self.next < self.grid.size and self.grid[self.next] <= t + 1e-12 * max(1.0, t)

    def take(self, dense, t_end: float, mode) -> None:
        """Sample every output time up to ``t_end`` from ``dense``."""
        while self.due(t_end):
            self.times.append(float(self.grid[self.next]))
            self.states.append(dense(min(self.grid[self.next], t_end)))
            self.modes.append(mode)
            self.next += 1


class _Piece:
    """One smooth piece of the piecewise-smooth solve: integrate in a mode until an event fires, then restart."""

    def __init__(self, loop: ClosedLoop, method, options: dict, samples: _Samples):
        self.loop, self.method, self.options, self.samples = loop, method, options, samples
        self.nfev, self.evs, self.roots, self.dense = 0, [], {}, None

    def solve(self, mode, s, t: float, stop: float):
        """(ok, message, time of the first event or None, time reached) of the solve from (t, s) in ``mode``."""
        loop, samples = self.loop, self.samples
        self.evs = evs = loop.events(mode)
        solver = self.method(lambda tt, yy, m=mode: loop.rhs(tt, yy, m), t, s, stop, **self.options)
        g_old = [ev(t, s) for ev in evs]
        ok, message, fired_at = True, "", None
        while solver.status == "running":
            try:
                solver.step()
            except ControlError as exc:
                ok, message = False, f"control law undefined after t = {solver.t:.6g} s: {exc}"
                break
            if solver.status == "failed":
                ok, message = False, f"{self.method.__name__} failed after t = {solver.t:.6g} s: {solver.message}"
                break
            t_old, t_new, y_new = solver.t_old, solver.t, solver.y
            g_new = [ev(t_new, y_new) for ev in evs]
            crossed = [i for i, ev in enumerate(evs) if _crossed(g_old[i], g_new[i], ev.direction)]
            g_old = g_new
            if not crossed and not samples.due(t_new):
                continue  # the dense output costs extra evaluations (DOP853): build it only where needed
            self.dense = dense = solver.dense_output()
            self.roots = {
                i: brentq(lambda tt, ev=evs[i], d=dense: ev(tt, d(tt)), t_old, t_new, xtol=1e-13, rtol=1e-15)
                for i in crossed
            }
            t_end = min(self.roots.values()) if self.roots else t_new
            samples.take(dense, t_end, mode)
            if self.roots:
                fired_at = t_end
                break
        self.nfev = solver.nfev
        return ok, message, fired_at, solver.t

    def restart(self, mode, fired_at: float, events: list):
        """(state, mode) after the events at ``fired_at``: every event that fired there applies, and so does every
        theta level reached there (the zig-zag's current switch coincides with its corner); theta is put exactly on
        the level. Entering a piece whose theta' points back across the corner starts waiting on it."""
        s = np.array(self.dense(fired_at), dtype=float)
        before, rudder_events = mode, set()
        fired = {i for i in self.roots if self.roots[i] <= fired_at + 1e-12 * max(1.0, fired_at)}
        # a theta level reached with the one that fired; not when only the rudder's events fired (theta may still
        # sit on the corner it has just left)
        levels = any(self.evs[i].level is not None for i in fired)
        for i, ev in enumerate(self.evs):
            at_level = levels and ev.level is not None and abs(s[10] - ev.level) <= 1e-9 * max(1.0, abs(ev.level))
            if at_level or i in fired:
                if ev.level is not None:
                    s[10] = ev.level
                if ev.kind in ("reach", "leave"):
                    rudder_events.add(ev.kind)
                else:
                    mode = _apply_event(mode, ev.kind)
                events.append((float(fired_at), ev.kind, float(s[10])))
        if mode.piece > before.piece and not mode.sliding and self.loop.theta_rate(s, mode.piece) < 0:
            mode = Mode(mode.piece, mode.switched, True)  # theta' of the new piece back across the corner: wait
            events.append((float(fired_at), "slide", float(s[10])))
        if self.loop.act is not None:
            mode = mode._replace(rudder=self.loop.act.restart(self.loop, s, before, mode, rudder_events))
        return s, mode


def solve_reference(
    case: CaseStudy,
    stop: float | None = None,
    output_interval: float | None = None,
    rtol: float = 1e-10,
    atol: float = 1e-10,
    method: str = "DOP853",
    plant: str = "cg",
    initial: np.ndarray | None = None,
    raise_on_failure: bool = True,
    max_step: float = np.inf,
) -> ReferenceResult:
    """Solve the closed loop of ``case`` from 0 to ``stop`` (default ``case.stop_time``), sampled every
    ``output_interval`` (default ``case.output_interval``) from the integrator's dense output, restarting at corners
    and at the current switch (the solver is stepped here so that a failure keeps every accepted step).

    ``initial`` overrides the initial state (layout :data:`STATE`, plant part at the CG, or at the pivot for
    ``plant="pivot"``). On failure (ControlError, integrator failure) raises
    :class:`ReferenceSolveError` carrying the partial result, or returns it with ``complete=False`` if
    ``raise_on_failure`` is false.
    """
    stop = float(case.stop_time if stop is None else stop)
    dt = float(case.output_interval if output_interval is None else output_interval)
    if not (stop > 0 and dt > 0 and math.isfinite(stop) and math.isfinite(dt)):
        raise ValueError(f"stop = {stop!r} and output_interval = {dt!r} must be finite and positive")
    if method not in _METHODS:
        raise ValueError(f"method = {method!r}: choose one of {', '.join(_METHODS)}")
    loop = ClosedLoop(case, plant)
    s = loop.initial_state() if initial is None else np.asarray(initial, dtype=float).copy()
    if s.shape != (len(loop.state_names),):
        raise ValueError(
            f"initial state must have {len(loop.state_names)} entries {loop.state_names}, got shape {s.shape}"
        )
    mode = loop.start_mode(s)
    samples = _Samples(stop, dt, s, mode)
    piece = _Piece(loop, _METHODS[method], dict(rtol=rtol, atol=atol, max_step=max_step), samples)
    t, events, nfev, message, ok = 0.0, [], 0, "", True
    start = _time.perf_counter()
    while t < stop and ok:
        ok, message, fired_at, t_reached = piece.solve(mode, s, t, stop)
        nfev += piece.nfev
        if not ok or fired_at is None:
            t = t_reached
            break
        s, mode = piece.restart(mode, fired_at, events)
        t = fired_at
    times, states, modes = samples.times, samples.states, samples.modes
    wall = _time.perf_counter() - start
    tt = np.asarray(times)
    yy = np.array(states).T
    try:
        columns = loop.sample(tt, yy, modes)
    except ControlError as exc:  # cannot happen on accepted states, but never lose the trajectory
        columns = {"state." + n: yy[i] for i, n in enumerate(loop.state_names)}
        ok, message = False, message or f"diagnostics failed: {exc}"
    complete = ok and tt[-1] >= stop - 1e-9 * stop
    result = ReferenceResult(tt, columns, complete, message, nfev, wall, events)
    if not ok and raise_on_failure:
        raise ReferenceSolveError(f"reference of case {case.name!r}: {message}", result)
    return result
