"""Errors of the master: a bad system structure (before any step) and a failed run (carrying partial results)."""

from __future__ import annotations


class SystemStructureError(ValueError):
    """The SSD, an SSV, an FMU or a connection cannot be used; the message names the file/element/variable."""


class SimulationError(RuntimeError):
    """A run stopped: ``component``, FMI ``call`` and simulation ``time`` named; ``result`` holds what was recorded;
    ``kind``: why, as a manifest status: ``failed`` (a call or the disk failed), ``interrupted`` (Ctrl-C) or
    ``timeout`` (the wall-clock limit)."""

    def __init__(
        self,
        message: str,
        result=None,
        component: str | None = None,
        call: str | None = None,
        time: float | None = None,
        kind: str = "failed",
    ):
        super().__init__(message)
        self.kind = kind
        self.result = result
        self.component = component
        self.call = call
        self.time = time


class WallClockExceeded(Exception):
    """Internal: the run's wall-clock limit passed (raised by the master's watchdog; becomes a SimulationError)."""

    def __init__(self, limit: float):
        super().__init__(f"the wall-clock limit of {limit:g} s was exceeded")
        self.limit = limit
