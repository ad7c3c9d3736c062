"""The actuators' part of the monolithic reference: the states, vector field, modes and events of the steering gear
and propulsion of ``vesselpf.model.actuators``, for :class:`vesselpf.analysis.reference.ClosedLoop`.

* rudder with a first-order servo (T_delta > 0): delta' = clip((sat(delta_c) - delta) / T_delta, -R, R), a
  Lipschitz right-hand side integrated with the rest (mode ``free``);
* rudder with a pure rate limit (T_delta = 0, R finite): delta' = R sign(sat(delta_c) - delta) is discontinuous on
  delta = sat(delta_c). Its Filippov solution has two modes: *ramp* (delta' = +-R until delta reaches the target:
  event ``reach``) and *track* (delta = sat(delta_c(x)) while |d sat(delta_c)/dt| <= R: event ``leave`` when the
  target moves faster than R, then ramp again). d sat(delta_c)/dt is a central difference along the vector field,
  also while theta waits on a corner (the loop is then on the new piece);
* static channels (no rate limit, no lag): T = sat(T_c), delta = sat(delta_c), algebraic.

The closed loop is passed in (``loop``): this module knows it only through ``outputs``, ``_rhs`` and its state.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from ..model.actuators import INF, ActuatorLimits, ActuatorOutput, Actuators, servo_rate

#: rudder modes: free (no pure rate limit, or the sampled loop), track / ramp+ / ramp- (pure rate limit)
FREE, TRACK, RAMP_UP, RAMP_DOWN = "free", "track", "ramp+", "ramp-"


class ActuatorStates:
    """The dynamic channels' states appended to the closed loop's state from index ``offset``."""

    def __init__(self, limits: ActuatorLimits, offset: int):
        self.limits = L = limits.validate()
        self.pure_rate = L.rudder_rate < INF and L.rudder_time_constant == 0.0
        self.i_rudder = offset if L.rudder_dynamic else None
        self.i_thrust = (offset + (1 if L.rudder_dynamic else 0)) if L.thrust_dynamic else None
        self.names = tuple(n for n, i in (("rudder", self.i_rudder), ("thrust", self.i_thrust)) if i is not None)

    def initial(self) -> list[float]:
        """Initial values of the states (rudder amidships, no thrust: the actuator FMU's start values)."""
        return self.state_of(Actuators(self.limits))

    def state_of(self, act: Actuators) -> list[float]:
        """The states of an :class:`Actuators` (the sampled loop's), in the layout of this object."""
        return [v for v, i in ((act.rudder, self.i_rudder), (act.thrust, self.i_thrust)) if i is not None]

    def target(self, out) -> float:
        return self.limits.rudder_target(out.T_r)

    def applied(self, s, out, rudder: str) -> tuple[float, float]:
        """(T_u, T_r) the hull receives at state ``s`` with the controller's output ``out``."""
        L = self.limits
        T_r = L.rudder_target(out.T_r) if self.i_rudder is None or rudder == TRACK else s[self.i_rudder]
        T_u = s[self.i_thrust] if self.i_thrust is not None else L.thrust_target(out.T_u)
        return T_u, T_r

    def derivatives(self, s, out, rudder: str) -> list[float]:
        """d/dt of the states in rudder mode ``rudder``."""
        L, d = self.limits, []
        if self.i_rudder is not None:
            x, target = s[self.i_rudder], self.target(out)
            if rudder == FREE:
                d.append(servo_rate(x, target, L.rudder_rate, L.rudder_time_constant))
            elif rudder == TRACK:
                d.append(0.0)  # delta = target(x) algebraically; the state is written back when the mode ends
            else:
                d.append(L.rudder_rate if rudder == RAMP_UP else -L.rudder_rate)
        if self.i_thrust is not None:
            d.append((L.thrust_target(out.T_u) - s[self.i_thrust]) / L.thrust_time_constant)
        return d

    # -- the pure rate limit's modes ---------------------------------------------------------------------------
    def target_rate(self, loop, s, piece: int, switched: bool, eps: float = 1e-4) -> float:
        """d sat(delta_c)/dt along the vector field in mode track (central difference)."""
        f = np.asarray(loop._rhs(s, piece, switched, TRACK), dtype=float)
        vals = []
        for sign in (1.0, -1.0):
            z = np.asarray(s, dtype=float) + sign * eps * f
            vals.append(self.target(loop.outputs(z, _At(piece, switched))[2]))
        return (vals[0] - vals[1]) / (2 * eps)

    def mode_at(self, loop, s, piece: int, switched: bool) -> str:
        """The rudder mode that starts at state ``s``: ramp towards the target, or track it while it moves slower
        than R."""
        if not self.pure_rate:
            return FREE
        e = self.target(loop.outputs(s, _At(piece, switched))[2]) - s[self.i_rudder]
        if e != 0:
            return RAMP_UP if e > 0 else RAMP_DOWN
        rate = self.target_rate(loop, s, piece, switched)
        if abs(rate) > self.limits.rudder_rate:
            return RAMP_UP if rate > 0 else RAMP_DOWN
        return TRACK

    def events(self, loop, mode) -> list[Callable]:
        """Terminal events of the rudder in ``mode`` (pure rate limit): reach, leave."""
        if not self.pure_rate:
            return []
        i, at = self.i_rudder, _At(mode.piece, mode.switched)
        if mode.rudder in (RAMP_UP, RAMP_DOWN):

            def ev(t, s):
                return self.target(loop.outputs(s, at)[2]) - s[i]

            ev.kind, ev.direction = "reach", -1.0 if mode.rudder == RAMP_UP else 1.0
        else:

            def ev(t, s):
                return abs(self.target_rate(loop, s, mode.piece, mode.switched)) - self.limits.rudder_rate

            ev.kind, ev.direction = "leave", 1.0
        ev.level = None
        return [ev]

    def restart(self, loop, s, before, after, kinds: set) -> str:
        """The rudder mode after the events ``kinds`` that took ``before`` to the (piece, switched) of ``after``;
        writes a tracked or reached angle into the state ``s``."""
        if not self.pure_rate:
            return FREE
        i = self.i_rudder
        if before.rudder == TRACK:  # the tracked angle into the state before leaving the mode
            s[i] = self.target(loop.outputs(s, _At(before.piece, before.switched))[2])
        if "reach" in kinds:
            s[i] = self.target(loop.outputs(s, _At(after.piece, after.switched))[2])
        if "leave" in kinds and after.piece == before.piece:
            # the target outruns the gear: ramp after it (at the root |rate| = R, so do not test it again)
            return RAMP_UP if self.target_rate(loop, s, after.piece, after.switched) > 0 else RAMP_DOWN
        return self.mode_at(loop, s, after.piece, after.switched)

    # -- diagnostics -------------------------------------------------------------------------------------------
    def outputs(self, loop, s, out, mode) -> ActuatorOutput:
        """The actuator FMU's outputs at state ``s`` (its rudder rate: the mode's, the target's rate while tracking)."""
        act = Actuators(self.limits)
        act.rudder, act.thrust = self.applied(s, out, mode.rudder)[::-1]
        o = act.outputs(out.T_u, out.T_r)
        if mode.rudder == TRACK:
            o = o._replace(
                T_r_rate=self.target_rate(loop, s, mode.piece, mode.switched),
                T_r_ramp_time=0.0,
                rudder_rate_limited=0.0,
            )
        return o


class _At:
    """A (piece, switched) for ``ClosedLoop.outputs``, which reads only those two fields of a mode."""

    def __init__(self, piece: int, switched: bool):
        self.piece, self.switched = piece, switched
