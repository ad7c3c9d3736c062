"""Error-controlled macro steps: the step size follows the hold error of the coupling signals (docs/master.md).

Black-box error indicator: over a macro step every connected input is held, so the hold's own error at the end of
the step is the change of the value the input receives, d_i = u_i(t + h) - u_i(t). The step is accepted when

    e = max_i |d_i| / (tol * scale_i + rtol * max(|u_i(t)|, |u_i(t + h)|)) <= 1,

with ``scale_i`` the FMI ``nominal`` of the connection's output and input (the larger; 1 if undeclared), or the
system's own nominal for that input (``StepControl.nominals``); inputs in ``StepControl.excluded`` do not count. d_i is
first order in h, so the next step is h * safety / e, within [shrink, growth] times h and within [min_step,
max_step]; ``max_step`` is the stability ceiling of the sampled loop (a property of the system, declared with its
experiment). A step with e > 1, or one an FMU discards, is rejected: every FMU goes back to its state at t
(fmi2SetFMUstate) and the step is retried shorter. Without fmi2GetFMUstate on every FMU no step can be retried: the
error then only sets the next step. Steps land exactly on the output times (the remaining interval is divided
evenly), so rows are recorded at the same times as with a fixed step. The loop itself is
:class:`vesselpf.master.adaptive.AdaptiveStepper`.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass, field


@dataclass(frozen=True)
class StepControl:
    """Settings of the error-controlled macro step (all times in s)."""

    tolerance: float = 5e-3  #: absolute tolerance of a hold error, per unit of the signal's nominal value
    relative_tolerance: float | None = None  #: relative tolerance (None: the same as ``tolerance``)
    max_step: float = math.inf  #: stability ceiling of the sampled loop
    min_step: float = 1e-6  #: no rejection below this step (a discontinuity is then stepped over)
    initial_step: float = 1e-3
    safety: float = 0.9
    growth: float = 2.0  #: largest increase of the step from one step to the next
    shrink: float = 0.2  #: largest decrease
    #: connected inputs ('<component>.<input>') left out of the error estimate: those that tell an FMU how a held
    #: value moves within the step (the plant's command sensitivities and rudder pieces, ``plant.COMMAND_MOTION``).
    #: Their effect shows in the hold error of the value they move; a jump of theirs (a saturation or the gear's
    #: reversal) is no hold error, and rejecting it bisected the step down to ``min_step`` (docs/master.md)
    excluded: tuple[str, ...] = ()
    #: (connected input, nominal) pairs: the scale of that input's tolerance, instead of the connection's FMI nominals
    #: (a system's own knowledge: the limited cases' rudder angle is an angle, where the plant's T_r nominal is that of
    #: the paper's unlimited, expanded command)
    nominals: tuple[tuple[str, float], ...] = ()
    #: connected inputs whose FMU carries them on over a step by the trend of its last two samples (the observer's and
    #: the controller's measured motion at ``predict_pose = 2``): their error is the residual of that linear
    #: extrapolation, u(t + h) - [u(t) + h (u(t) - u(t_prev)) / (t - t_prev)], not the hold's change (docs/master.md)
    predicted: tuple[str, ...] = ()
    #: connected inputs their FMU moves within a step as other connected inputs say, (input, (rate_1, duration_1,
    #: rate_2, duration_2, ...)): from the communication point at rate_1 for duration_1, then at rate_2, ..., then
    #: held (the plant's rudder angle behind a rate-limited gear, ``plant.RUDDER_RAMP``). Their error is what that
    #: motion misses, u(t + h) - [u(t) + sum_k rate_k x (the part of duration_k within h)], not the hold's change
    #: (docs/master.md); the rate and duration inputs themselves belong in ``excluded``
    ramped: tuple[tuple[str, tuple[str, ...]], ...] = ()
    #: accepted steps between two saves of every FMU's state (1: before every step). A rejected step goes back to the
    #: state saved last and repeats the accepted steps since, checked bit for bit against their first run, before it
    #: is retried shorter: one fmi2GetFMUstate and one fmi2FreeFMUstate per FMU every this many steps instead of
    #: every step, and rejections are rare where the steps are long (docs/master.md)
    checkpoint_interval: int = 8

    @property
    def rtol(self) -> float:
        return self.tolerance if self.relative_tolerance is None else self.relative_tolerance

    def check(self) -> StepControl:
        """ValueError naming the setting that cannot be used."""
        for name in ("tolerance", "max_step", "min_step", "initial_step", "safety", "growth", "shrink"):
            value = getattr(self, name)
            if not (value > 0 and (math.isfinite(value) or name == "max_step")):
                raise ValueError(f"step control: {name} = {value!r} must be positive (and finite)")
        if not (self.rtol >= 0 and math.isfinite(self.rtol)):
            raise ValueError(f"step control: relative_tolerance = {self.relative_tolerance!r} must be >= 0")
        if self.min_step > self.max_step:
            raise ValueError(f"step control: min_step = {self.min_step!r} exceeds max_step = {self.max_step!r}")
        if not (self.safety <= 1 and self.shrink < 1 < self.growth):
            raise ValueError("step control: need safety <= 1, shrink < 1 < growth")
        if not (type(self.checkpoint_interval) is int and self.checkpoint_interval >= 1):
            raise ValueError(
                f"step control: checkpoint_interval = {self.checkpoint_interval!r} must be an integer >= 1"
            )
        for name in ("excluded", "predicted"):
            names = getattr(self, name)
            if isinstance(names, str) or not all(isinstance(n, str) and "." in n for n in names):
                raise ValueError(f"step control: {name} = {names!r} must be '<component>.<input>' names")
        both = sorted(set(self.excluded) & set(self.predicted))
        if both:
            raise ValueError(f"step control: {both} are both excluded and predicted")
        for entry in self.ramped:
            name, pieces = entry if isinstance(entry, tuple) and len(entry) == 2 else (None, None)
            if not (
                isinstance(name, str)
                and "." in name
                and isinstance(pieces, tuple)
                and pieces
                and len(pieces) % 2 == 0
                and all(isinstance(n, str) and "." in n for n in pieces)
            ):
                raise ValueError(
                    f"step control: ramped entry {entry!r} must be ('<component>.<input>', (rate, duration, ...)) "
                    "with '<component>.<input>' names in pairs"
                )
            if name in self.excluded or name in self.predicted:
                raise ValueError(f"step control: {name!r} is ramped and also excluded or predicted")
        for pair in self.nominals:
            name, value = pair if isinstance(pair, tuple) and len(pair) == 2 else (None, None)
            if not (isinstance(name, str) and "." in name and type(value) in (int, float) and 0 < value < math.inf):
                raise ValueError(
                    f"step control: nominals entry {pair!r} must be ('<component>.<input>', a positive finite nominal)"
                )
        return self


@dataclass
class StepLog:
    """Every accepted step (start time, size, error estimate), the rejections, and which input limited the steps."""

    times: list[float] = field(default_factory=list)
    sizes: list[float] = field(default_factory=list)
    errors: list[float] = field(default_factory=list)
    limits: list[int] = field(default_factory=list)  #: index (in ``inputs``) of the input that set each error
    #: what set the size of the step after each accepted one: "error" (its error estimate), "growth" (the growth
    #: limit), "max_step" or "min_step"; only an "error" step is limited by the input of ``limits``
    bounds: list[str] = field(default_factory=list)
    inputs: list[str] = field(default_factory=list)  #: '<component>.<input>' of every error-controlled input
    rejected: int = 0  #: steps retried because the error estimate exceeded 1
    retries: list[tuple[float, float, float, float]] = field(default_factory=list)  #: (t, h tried, e, h next)
    discarded: int = 0  #: steps retried because an FMU refused them (fmi2Discard) or returned non-finite outputs
    rollback: bool = True  #: whether steps could be retried (every FMU can get and set its state)
    saves: int = 0  #: times every FMU's state was saved (``StepControl.checkpoint_interval``)
    repeated: int = 0  #: accepted steps repeated after going back to a saved state
    #: times at which a repeated step's propagated inputs differed from its first run (an FMU that does not repeat
    #: itself exactly); from the first one on, the states are saved before every step
    repeat_mismatches: list[float] = field(default_factory=list)

    @property
    def limiting(self) -> Counter:
        """input -> number of accepted steps whose error estimate, set by that input, set the next step's size (at
        ``max_step`` or the growth limit the largest error limits nothing)."""
        return Counter(self.inputs[i] for i, bound in zip(self.limits, self.bounds) if bound == "error")

    def summary(self) -> dict:
        """The manifest's ``step_control`` record of the steps taken."""
        n = len(self.sizes)
        return {
            "steps": n,
            "rejected": self.rejected,
            "discarded": self.discarded,
            "rollback": self.rollback,
            "state_saves": self.saves,
            "repeated_steps": self.repeated,
            "repeat_mismatches": list(self.repeat_mismatches),
            "min_step_s": min(self.sizes) if n else None,
            "max_step_s": max(self.sizes) if n else None,
            "mean_step_s": (sum(self.sizes) / n) if n else None,
            "max_error_estimate": max(self.errors) if n else None,
            "next_step_set_by": dict(Counter(self.bounds).most_common()),
            "limiting_inputs": dict(self.limiting.most_common(8)),
        }


class HoldError:
    """The error estimate e of one step from the connected inputs' values before and after it (and, for the predicted
    inputs, at the communication point before: :meth:`accepted`)."""

    def __init__(self, control: StepControl, names: Sequence[str], scales: Sequence[float]):
        self.names = list(names)
        skip, nominal = set(control.excluded), dict(control.nominals)
        #: (index, absolute tolerance) of every input the estimate takes, held and predicted ones apart
        checked = [
            (i, control.tolerance * nominal.get(n, s)) for i, (n, s) in enumerate(zip(names, scales)) if n not in skip
        ]
        index = {n: i for i, n in enumerate(self.names)}
        moves = dict(control.ramped)
        self.held = [c for c in checked if self.names[c[0]] not in control.predicted and self.names[c[0]] not in moves]
        self.predicted = [c for c in checked if self.names[c[0]] in control.predicted]
        #: (index, absolute tolerance, ((index of rate, index of duration), ...)) of every ramped input
        self.ramped = [
            (i, atol, tuple((index[r], index[d]) for r, d in zip(moves[n][::2], moves[n][1::2])))
            for i, atol in checked
            if (n := self.names[i]) in moves
        ]
        self.rtol = control.rtol
        self._previous: Sequence[float] | None = None  # the inputs at the communication point before the step's start
        self._h_previous = 0.0

    def accepted(self, before: Sequence[float], h: float) -> None:
        """The step of ``h`` from the inputs ``before`` was accepted: the next step's predicted inputs extrapolate from
        them (as the FMUs' sample memories do)."""
        self._previous, self._h_previous = before, h

    def __call__(self, before: Sequence[float], after: Sequence[float], h: float = 0.0) -> tuple[float, int]:
        """(e, index of the input that sets it) of a step of ``h``; the predicted inputs count with the hold's change
        too while no step was accepted before."""
        worst, at, rtol = 0.0, 0, self.rtol
        for i, atol in self.held:
            a, b = before[i], after[i]
            e = abs(b - a) / (atol + rtol * max(abs(a), abs(b)))
            if e > worst:
                worst, at = e, i
        previous = self._previous
        ratio = h / self._h_previous if previous is not None else 0.0
        for i, atol in self.predicted:
            a, b = before[i], after[i]
            d = b - a if previous is None else b - (a + (a - previous[i]) * ratio)
            e = abs(d) / (atol + rtol * max(abs(a), abs(b)))
            if e > worst:
                worst, at = e, i
        for i, atol, pieces in self.ramped:
            a, b = before[i], after[i]
            moved, left = 0.0, h
            for r, d in pieces:  # as the FMU moves it: each piece from where the last ended, cut at the step's end
                span = min(before[d], left) if before[d] > 0 else 0.0
                moved += before[r] * span
                left -= span
            e = abs(b - a - moved) / (atol + rtol * max(abs(a), abs(b)))
            if e > worst:
                worst, at = e, i
        return worst, at


def output_times(start: float, stop: float, interval: float) -> list[float]:
    """t_0 + k * interval up to ``stop`` (computed, not accumulated), and ``stop`` itself."""
    eps = 1e-9 * max(1.0, abs(stop))
    n = int(math.floor((stop - start) / interval + 1e-9))
    times = [start + k * interval for k in range(1, n + 1)]
    if times and abs(times[-1] - stop) <= eps:
        times[-1] = stop
    elif not times or times[-1] < stop:
        times.append(stop)
    return times
