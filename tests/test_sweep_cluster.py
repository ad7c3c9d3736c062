"""A sweep on a Dask cluster that loses its only worker (the issue: ``kill`` of the ``dask worker`` process hung the
sweep with no message): it stops after ``worker_timeout`` seconds, naming the lost worker, with the finished rows
kept; exit 1."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from vesselpf.sweep import parse_config, run_study

DASK = Path(sys.executable).with_name("dask")


def _start(*argv, log: Path) -> subprocess.Popen:
    return subprocess.Popen(
        [str(DASK), *argv],
        stdout=open(log, "w"),
        stderr=subprocess.STDOUT,
        start_new_session=True,
    )


def _kill(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(10)


@pytest.mark.skipif(not DASK.exists(), reason="no dask command line")
def test_losing_the_only_worker_stops_the_sweep_with_a_message(tmp_path, capsys):
    sched_file = tmp_path / "scheduler.json"
    scheduler = _start(
        "scheduler",
        "--scheduler-file",
        str(sched_file),
        "--port",
        "0",
        "--no-dashboard",
        log=tmp_path / "scheduler.log",
    )
    worker = None
    try:
        deadline = time.time() + 60
        while not sched_file.exists() and time.time() < deadline:
            time.sleep(0.2)
        address = json.loads(sched_file.read_text())["address"]
        worker = _start(
            "worker", address, "--nthreads", "1", "--no-nanny", "--no-dashboard", log=tmp_path / "worker.log"
        )
        doc = {
            "study": {
                "name": "lost",
                "system": "sine",
                "step": 0.04,
                "substep": "step",
                "stop": 1600.0,
                "output_interval": 4.0,
                "figure": "none",
                "isolation": "worker",
            },
            "grid": {"mu": [1000.0, 1100.0, 1200.0]},
        }
        killer = threading.Timer(6.0, _kill, [worker])  # the worker holds a run by then
        killer.start()
        t0 = time.perf_counter()
        out = run_study(
            parse_config(doc), out_dir=tmp_path / "out", scheduler=address, progress=False, worker_timeout=3.0
        )
        killer.join()
        assert time.perf_counter() - t0 < 90
        assert out.stopped is not None and "no Dask worker for 3 s" in out.stopped
        assert "lost: tcp://" in out.stopped and "run the same command again to resume" in out.stopped
        assert "warning: lost Dask worker tcp://" in capsys.readouterr().err
        m = json.loads(out.manifest.read_text())
        assert m["status"] == "failed" and m["reason"] == out.stopped
        assert out.ran < 3
    finally:
        if worker is not None:
            _kill(worker)
        _kill(scheduler)
