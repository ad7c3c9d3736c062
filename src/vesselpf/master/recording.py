"""Recording: every output of every component at the output interval, streamed to CSV as it is produced.

CSV format (docs/master.md): first header row ``time,<component>.<variable>,...``, second header row the units
(``s`` for time, empty where the FMU declares none), then one row per output time, values in ``repr`` precision.
"""

from __future__ import annotations

import csv
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np


@dataclass
class Result:
    """Recorded time series: ``time``, ``columns['<component>.<variable>']``, ``units``, ``complete``."""

    time: np.ndarray
    columns: dict[str, np.ndarray]
    units: dict[str, str]
    complete: bool
    error: str | None = None
    parameters: dict[str, object] = field(default_factory=dict)
    fmus: dict[str, dict] = field(default_factory=dict)
    step: float | None = None
    stop: float | None = None
    output_interval: float | None = None
    wall_time: float | None = None
    csv_path: Path | None = None
    step_control: object | None = None  #: the ``StepControl`` of an error-controlled run (``step`` is then None)
    step_log: object | None = None  #: its ``StepLog``: every accepted step, the rejections

    def __getitem__(self, name: str) -> np.ndarray:
        return self.time if name == "time" else self.columns[name]

    def at(self, t: float) -> dict[str, float]:
        """Values of every column at the recorded time nearest to ``t``."""
        i = int(np.argmin(np.abs(self.time - t)))
        return {k: float(v[i]) for k, v in self.columns.items()}


def read_csv(path: Path) -> Result:
    """Read a results CSV written by :class:`Recorder` back into a :class:`Result` (``complete`` unknown: True)."""
    with open(path, newline="") as fh:
        rows = csv.reader(fh)
        names = next(rows)
        units = next(rows)
        data = [[float(x) for x in r] for r in rows if r]
    arr = np.array(data, dtype=float).reshape(-1, len(names))
    cols = {n: arr[:, i] for i, n in enumerate(names) if i > 0}
    return Result(arr[:, 0], cols, dict(zip(names[1:], units[1:])), complete=True, csv_path=Path(path))


class Recorder:
    """Collects rows in memory and, if ``csv_path`` is given, writes and flushes each row as it is recorded."""

    def __init__(self, names: Sequence[str], units: Sequence[str], csv_path: Path | None = None):
        self.names = list(names)
        self.units = dict(zip(self.names, units))
        self.rows: list[list[float]] = []
        self.csv_path = Path(csv_path) if csv_path is not None else None
        self._fh = None
        if self.csv_path is not None:
            self.csv_path.parent.mkdir(parents=True, exist_ok=True)
            self._fh = open(self.csv_path, "w", newline="")  # noqa: SIM115 - kept open: rows stream in as recorded
            self._w = csv.writer(self._fh)
            self._w.writerow(["time", *self.names])
            self._w.writerow(["s", *[u or "" for u in units]])
            self._fh.flush()

    def record(self, t: float, values: Sequence[float]) -> None:
        row = [t, *values]
        self.rows.append(row)
        if self._fh is not None:
            self._w.writerow([repr(float(v)) for v in row])
            self._fh.flush()

    def close(self) -> None:
        if self._fh is not None:
            self._fh.close()
            self._fh = None

    def result(self, complete: bool, error: str | None = None) -> Result:
        arr = np.array(self.rows, dtype=float).reshape(-1, len(self.names) + 1)
        cols = {n: arr[:, i + 1].copy() for i, n in enumerate(self.names)}
        return Result(arr[:, 0].copy(), cols, dict(self.units), complete, error, csv_path=self.csv_path)
