"""Ctrl-C and the wall-clock limit of a run, deferred to the master's checkpoints instead of raised inside FMU code.

Why: Python runs a signal handler in whatever Python code the main thread executes, and during a run that is mostly
the FMUs' own Python (pythonfmu runs its slaves in the host interpreter). A KeyboardInterrupt (or the watchdog's
exception) raised there leaves a pythonfmu callback, which pythonfmu 0.7.0 turns into fmi2Fatal
(PySlaveInstance.cpp:628-660) -- so the master reported "fmi2GetReal failed ... fatal" from whichever FMU happened to
run, and the instance was corrupted (:mod:`vesselpf.fmu.pythonfmu_quirks`). Here the handlers only record the signal;
:meth:`RunSignals.check` raises it between FMI calls, where the master names it correctly.

A second Ctrl-C, or the watchdog once ``grace`` seconds passed after the limit without a checkpoint (an FMU call
that hangs), raises at once, inside the FMU if that is where the main thread is: the call then fails (fmi2Fatal),
the master stops, names the component and call that did not return, and never calls that instance again.
Handlers are installed only in the main thread (Python's rule); elsewhere only the master's per-step clock check
applies.
"""

from __future__ import annotations

import math
import signal
import threading
import time

from .errors import WallClockExceeded


class RunSignals:
    """SIGINT and (with ``limit``) a SIGALRM wall-clock timer for one run; use as a context manager."""

    def __init__(self, limit: float | None = None, grace: float | None = None):
        self.limit = limit
        self.grace = grace if grace is not None else (min(10.0, max(1.0, 0.1 * limit)) if limit else None)
        self.interrupted = False  # Ctrl-C seen (raised at the next checkpoint, or at once the second time)
        self.fired = False  # wall-clock limit passed
        self.hard = False  # raised inside whatever ran (second Ctrl-C, or a call hanging past the grace)
        self.deadline = time.perf_counter() + limit if limit else math.inf
        self._stopping = False
        self._old = {}

    # -- handlers ----------------------------------------------------------------------------------------------------
    def _on_sigint(self, signum, frame) -> None:
        if self.interrupted:
            self.hard = True
            raise KeyboardInterrupt
        self.interrupted = True

    def _on_alarm(self, signum, frame) -> None:
        if self._stopping:  # the master already stops the run
            return
        if self.fired:
            self.hard = True
            raise WallClockExceeded(self.limit)
        self.fired = True
        signal.setitimer(signal.ITIMER_REAL, self.grace)

    # -- checkpoints -------------------------------------------------------------------------------------------------
    def pending(self) -> bool:
        """Whether a checkpoint would raise (Ctrl-C seen, or the limit passed)."""
        return self.interrupted or self.fired or time.perf_counter() > self.deadline

    def check(self) -> None:
        """Raise a pending interrupt (KeyboardInterrupt) or an exceeded limit (WallClockExceeded); call between FMI
        calls."""
        if self.interrupted:
            self._stop()
            raise KeyboardInterrupt
        if self.fired or time.perf_counter() > self.deadline:
            self.fired = True
            self._stop()
            raise WallClockExceeded(self.limit)

    def describe(self, message: str, site) -> str:
        """The message of a failure, rewritten if Ctrl-C or the wall-clock limit caused it (``site``: the master's
        :class:`~vesselpf.master.propagation.CallSite`)."""
        if self.interrupted:
            if self.hard:  # the second Ctrl-C, inside a call that had not returned since the first
                return (
                    f"interrupted at t = {site.time:.6g} s (Ctrl-C twice: component '{site.component}': "
                    f"{site.call} had not returned)"
                )
            return f"interrupted at t = {site.time:.6g} s"
        if self.fired:
            if self.hard:  # the call did not return within the grace time after the limit
                return (
                    f"component '{site.component}': {site.call} exceeded the wall-clock limit of "
                    f"{self.limit:g} s at t = {site.time:.6g} s (it had not returned {self.grace:g} s later; "
                    f"run stopped; the rows recorded so far are kept)"
                )
            return (
                f"the run exceeded the wall-clock limit of {self.limit:g} s at t = {site.time:.6g} s "
                f"(checked after {site.call}; run stopped; the rows recorded so far are kept)"
            )
        return message

    def _stop(self) -> None:
        """The run stops at this checkpoint: the grace timer must not interrupt the closing of the FMUs."""
        self._stopping = True
        if signal.SIGALRM in self._old:
            signal.setitimer(signal.ITIMER_REAL, 0)

    # -- installation ------------------------------------------------------------------------------------------------
    def __enter__(self) -> RunSignals:
        if threading.current_thread() is not threading.main_thread():
            return self
        if signal.getsignal(signal.SIGINT) is not signal.SIG_IGN:  # a background job that ignores Ctrl-C keeps it so
            self._old[signal.SIGINT] = signal.signal(signal.SIGINT, self._on_sigint)
        if self.limit is not None and hasattr(signal, "setitimer"):
            self._old[signal.SIGALRM] = signal.signal(signal.SIGALRM, self._on_alarm)
            signal.setitimer(signal.ITIMER_REAL, self.limit)
        return self

    def __exit__(self, *exc) -> None:
        if signal.SIGALRM in self._old:
            signal.setitimer(signal.ITIMER_REAL, 0)
        for signum, old in self._old.items():
            signal.signal(signum, old if old is not None else signal.SIG_DFL)
        self._old.clear()
