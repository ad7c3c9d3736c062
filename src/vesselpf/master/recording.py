"""Recording: every output of every component at the output interval, streamed to CSV as it is produced.

CSV format (docs/master.md): first header row ``time,<component>.<variable>,...``, second header row the units
(``s`` for time, empty where the FMU declares none), then one row per output time, values in ``repr`` precision.

Every row reaches the file whole or not at all: it is written with one ``write`` of the complete line (unbuffered)
and, if that write fails or is short (a full disk), the file is cut back to the end of the last whole row before
the error is raised (:class:`RecordingError`). :func:`read_csv` refuses a file whose last row is cut short.
"""

from __future__ import annotations

import contextlib
import csv
import io
import os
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


class RecordingError(OSError):
    """The results file could not be written (disk full, ...): the file ends with the last whole row."""

    def __init__(self, code: int | None, message: str):
        super().__init__(message)
        self.errno = code


class TornFileError(ValueError):
    """A results CSV whose last row is cut short or whose rows do not match its header."""


def _line(cells: Sequence[str]) -> bytes:
    buf = io.StringIO()
    csv.writer(buf).writerow(cells)
    return buf.getvalue().encode()


def read_csv(path: Path, rows: int | None = None) -> Result:
    """Read a results CSV written by :class:`Recorder` back into a :class:`Result` (``complete`` unknown: True).

    :class:`TornFileError` if the last row is cut short (the file does not end with a line break), a row has the
    wrong number of cells, or ``rows`` (e.g. the manifest's ``rows``) differs from the number of data rows."""
    path = Path(path)
    text = path.read_bytes().decode()
    if text and not text.endswith("\n"):
        tail = text.rsplit("\n", 1)[-1]
        raise TornFileError(
            f"{path}: the last row is cut short ({len(tail)} characters without a line break, at line "
            f"{text.count(chr(10)) + 1}): the file was not finished by the run that wrote it"
        )
    reader = csv.reader(io.StringIO(text, newline=""))
    names = next(reader)
    units = next(reader)
    data = []
    for i, r in enumerate(reader, start=3):
        if not r:
            continue
        if len(r) != len(names):
            raise TornFileError(f"{path}: line {i} has {len(r)} cells, the header {len(names)}")
        data.append([float(x) for x in r])
    if rows is not None and rows != len(data):
        raise TornFileError(f"{path}: {len(data)} data rows, but {rows} were expected (manifest 'rows')")
    arr = np.array(data, dtype=float).reshape(-1, len(names))
    cols = {n: arr[:, i] for i, n in enumerate(names) if i > 0}
    return Result(arr[:, 0], cols, dict(zip(names[1:], units[1:])), complete=True, csv_path=path)


class Recorder:
    """Collects rows in memory and, if ``csv_path`` is given, writes each row to it whole as it is recorded."""

    def __init__(self, names: Sequence[str], units: Sequence[str], csv_path: Path | None = None):
        self.names = list(names)
        self.units = dict(zip(self.names, units))
        self.rows: list[list[float]] = []
        self.csv_path = Path(csv_path) if csv_path is not None else None
        self._fh = None
        self._size = 0  # bytes of whole lines in the file
        if self.csv_path is not None:
            try:
                self.csv_path.parent.mkdir(parents=True, exist_ok=True)
                self._fh = open(self.csv_path, "wb", buffering=0)  # noqa: SIM115 - kept open: rows stream in
            except OSError as exc:
                raise RecordingError(exc.errno, f"cannot create {self.csv_path}: {exc.strerror or exc}") from None
            self._write(_line(["time", *self.names]) + _line(["s", *[u or "" for u in units]]))

    def _write(self, data: bytes) -> None:
        """One write of whole lines; on failure cut the file back to the last whole line and raise."""
        try:
            n = self._fh.write(data)
            if n != len(data):
                raise OSError(28, f"short write ({n} of {len(data)} bytes)")
        except OSError as exc:
            with contextlib.suppress(OSError):
                self._fh.truncate(self._size)
            self.close()
            cause = os.strerror(exc.errno) if exc.errno else str(exc)
            raise RecordingError(
                exc.errno, f"cannot write {self.csv_path}: {cause}; the file ends with the last whole row"
            ) from None
        self._size += n

    def record(self, t: float, values: Sequence[float]) -> None:
        row = [t, *values]
        if self._fh is not None:
            self._write((",".join([repr(float(v)) for v in row]) + "\r\n").encode())
        self.rows.append(row)  # after the file has it: rows and file agree even when the write fails

    def close(self) -> None:
        """Close the file (never raises: every row was written when it was recorded)."""
        if self._fh is not None:
            fh, self._fh = self._fh, None
            with contextlib.suppress(OSError):
                fh.close()

    def result(self, complete: bool, error: str | None = None) -> Result:
        arr = np.array(self.rows, dtype=float).reshape(-1, len(self.names) + 1)
        cols = {n: arr[:, i + 1].copy() for i, n in enumerate(self.names)}
        return Result(arr[:, 0].copy(), cols, dict(self.units), complete, error, csv_path=self.csv_path)
