"""The error-controlled stepping loop (the rules are in :mod:`vesselpf.master.stepping`): step, estimate the hold
error from the propagated inputs, accept or roll every FMU back and retry shorter.

Rollback: every FMU's state is saved every ``StepControl.checkpoint_interval`` accepted steps. A rejected step
restores the saved states, repeats the accepted steps since (the same doStep calls and propagations; each
repetition's inputs are compared bit for bit with the first run's), saves the states at the rejected step's start and
retries from there. An FMU that does not repeat itself exactly is noted in ``StepLog.repeat_mismatches`` and the
states are then saved before every step."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

from .component import ComponentInstance, FMICallFailed
from .propagation import CallSite, Propagation
from .signals import RunSignals
from .stepping import HoldError, StepControl, StepLog, output_times


class AdaptiveStepper:
    """The error-controlled stepping loop of one run (see the module docstring)."""

    def __init__(
        self,
        control: StepControl,
        comps: Sequence[ComponentInstance],
        prop: Propagation,
        site: CallSite,
        signals: RunSignals | None = None,
    ):
        self.control, self.comps, self.prop, self.site = control.check(), list(comps), prop, site
        self.signals = signals
        self.error = HoldError(control, prop.input_names(), prop.input_scales())
        self.log = StepLog(inputs=self.error.names, rollback=all(c.can_roll_back for c in comps))
        self.interval = control.checkpoint_interval
        self._saved_at: float | None = None  # the time of the states saved last
        self._since: list[tuple[float, float, list[float]]] = []  # (t, h, inputs after) of the accepted steps since

    def _attempt(self, t: float, h: float, output_time: bool = False) -> list[float] | None:
        """Step every FMU from t over h and propagate at t + h (fetching the row too at an ``output_time``): the
        inputs' new values, or None if an FMU refused."""
        try:
            self._advance(t, h, output_time)
        except FMICallFailed:
            # Ctrl-C or the time limit interrupted the call, or fmi2Fatal: no retry
            interrupted = self.signals is not None and self.signals.pending()
            if interrupted or any(c.fatal for c in self.comps) or not self.log.rollback or h <= self.control.min_step:
                raise
            return None
        return self.prop.values()

    def _advance(self, t: float, h: float, output_time: bool = False) -> None:
        """Step every FMU from t over h and propagate at t + h."""
        for c in self.comps:
            c.do_step(t, h)
        for c in self.comps:
            c.time = t + h
        self.prop(t + h, record=output_time)

    def _save(self, t: float) -> None:
        for c in self.comps:
            self.site.at(c.name, "fmi2GetFMUstate", t)
            c.save_state()
        self._saved_at, self._since = t, []
        self.log.saves += 1

    def _roll_back(self, t: float, before: list[float]) -> list[float]:
        """Every FMU back to its state at ``t`` (the start of the rejected step): the saved states, then the accepted
        steps since repeated. Returns the inputs at t (``before``, unless a repetition differed)."""
        saved = self._saved_at
        for c in self.comps:
            self.site.at(c.name, "fmi2SetFMUstate", saved)
            c.restore_state()
            c.time = saved
        self.prop(saved)  # the inputs as they were then
        if not self._since:
            return before
        same = True
        for t_k, h, first in self._since:
            self._advance(t_k, h)
            self.log.repeated += 1
            if same and self.prop.values() != first:  # noted once: the states after it follow from it
                same = False
                self.log.repeat_mismatches.append(t_k + h)
                self.interval = 1
        self._save(t)
        return self.prop.values()

    def _next(self, h_used: float, h_nominal: float, err: float) -> tuple[float, str]:
        """The step after an accepted one of ``h_used`` (``h_nominal`` if the output grid did not shorten it), and what
        set it (:attr:`StepLog.bounds`)."""
        c = self.control
        by_error = err > 0 and c.safety / err < c.growth
        factor = max(c.shrink, c.safety / err) if by_error else c.growth
        proposal = h_used * factor
        if h_used < h_nominal and factor >= 1.0:  # shortened to land on an output time: keep the nominal step
            proposal = min(c.growth * h_nominal, max(h_nominal, proposal))
        if proposal >= c.max_step:
            return c.max_step, "max_step"
        if proposal <= c.min_step:
            return c.min_step, "min_step"
        return proposal, "error" if by_error else "growth"

    def run(
        self,
        start: float,
        stop: float,
        interval: float,
        record: Callable[[float], None],
        progress: Callable[[float], None] | None = None,
        checkpoint: Callable[[float], None] | None = None,
    ) -> StepLog:
        """Step from ``start`` (already propagated and recorded) to ``stop``, recording at every output time."""
        c, log, prop = self.control, self.log, self.prop
        t, h = start, min(c.initial_step, c.max_step)
        before = prop.values()
        for t_out in output_times(start, stop, interval):
            while t < t_out:
                if log.rollback and (self._saved_at is None or len(self._since) >= self.interval):
                    self._save(t)
                refused = False
                while True:
                    n = max(1, math.ceil((t_out - t) / h - 1e-9))
                    hh = (t_out - t) / n
                    t_new = t_out if n == 1 else t + hh
                    after = self._attempt(t, hh, n == 1)
                    if after is None:  # refused: back to t, shorter
                        log.discarded += 1
                        refused = True
                        before = self._roll_back(t, before)
                        h = max(c.min_step, hh * c.shrink)
                        log.retries.append((t, hh, math.inf, h))
                        continue
                    err, at = self.error(before, after, hh)
                    if err > 1.0 and log.rollback and hh > c.min_step:
                        log.rejected += 1
                        before = self._roll_back(t, before)
                        h = max(c.min_step, hh * max(c.shrink, c.safety / err))
                        log.retries.append((t, hh, err, h))
                        continue
                    break
                log.times.append(t)
                log.sizes.append(hh)
                log.errors.append(err)
                log.limits.append(at)
                if refused:
                    for comp in self.comps:
                        comp.messages.clear()  # refused attempts logged errors that no longer apply
                self.error.accepted(before, hh)
                if log.rollback:
                    self._since.append((t, hh, after))
                h, bound = self._next(hh, h, err)
                log.bounds.append(bound)
                t, before = t_new, after
                prop.last_good = t
                if checkpoint is not None:
                    checkpoint(t)
            record(t_out)
            if progress is not None:
                progress(t_out)
        return log
