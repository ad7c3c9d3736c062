"""A results folder never claims what its files do not hold (docs/reliability.md, "Results folders"): a run locks its
folder, marks it running and clears the previous results before it writes, writes every CSV row whole, handles
SIGTERM like Ctrl-C, and writes the manifest last with its status and the reason; a full disk gives one error line."""

from __future__ import annotations

import argparse
import errno
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from helpers.faulty_fmus import system

from vesselpf.master import recording
from vesselpf.master.recording import read_csv
from vesselpf.runner import run_command

ROOT = Path(__file__).resolve().parents[1]
LOCK_NAME = ".vesselpf.lock"


def args_for(folder: Path, out: Path, **kw) -> argparse.Namespace:
    return argparse.Namespace(
        system=str(folder),
        step=kw.get("step", 0.1),
        stop=kw.get("stop"),
        output_interval=kw.get("output_interval"),
        out=str(out),
        no_plots=True,
        quiet=True,
        timeout=kw.get("timeout"),
    )


def manifest(out: Path) -> dict:
    return json.loads((out / "manifest.json").read_text())


def data_rows(out: Path) -> int:
    text = (out / "results.csv").read_text()
    assert text.endswith("\n"), "the last row is cut short"
    return len(text.splitlines()) - 2


def old_results(out: Path) -> None:
    """What a finished earlier run left: a complete manifest with 201 rows, its CSV and a figure."""
    out.mkdir(parents=True)
    (out / "manifest.json").write_text(json.dumps({"status": "complete", "complete": True, "rows": 201}))
    (out / "results.csv").write_text("time,x\ns,m\n" + "".join(f"{i},0\n" for i in range(201)))
    (out / "path.png").write_bytes(b"old figure")


def dead_pid() -> int:
    p = subprocess.Popen([sys.executable, "-c", "pass"])
    p.wait()
    return p.pid


def env() -> dict:
    return dict(os.environ, PYTHONPATH=str(ROOT / "src") + os.pathsep + os.environ.get("PYTHONPATH", ""))


# -- the lock ---------------------------------------------------------------------------------------------------------
def test_a_folder_locked_by_a_live_run_is_refused_and_left_alone(tmp_path, faulty_fmus, capsys):
    folder = system(tmp_path / "s", faulty_fmus, "sleeper", {})
    out = tmp_path / "out"
    old_results(out)
    (out / LOCK_NAME).write_text(json.dumps({"pid": os.getpid(), "host": os.uname().nodename, "started": "x"}))
    assert run_command(args_for(folder, out)) == 2
    err = capsys.readouterr().err
    assert f"in use by another run (pid {os.getpid()}" in err and err.count("error:") == 1
    assert manifest(out)["rows"] == 201 and (out / "path.png").exists()  # untouched
    assert (out / LOCK_NAME).exists()


def test_a_stale_lock_is_reclaimed_with_a_note(tmp_path, faulty_fmus, capsys):
    folder = system(tmp_path / "s", faulty_fmus, "sleeper", {})
    out = tmp_path / "out"
    out.mkdir()
    pid = dead_pid()
    (out / LOCK_NAME).write_text(json.dumps({"pid": pid, "host": os.uname().nodename, "started": "then"}))
    assert run_command(args_for(folder, out)) == 0
    err = capsys.readouterr().err
    assert f"note: {out}: the run that held this folder (pid {pid}, started then) no longer exists" in err
    m = manifest(out)
    assert m["status"] == "complete" and m["complete"] is True and m["rows"] == data_rows(out) == 21
    assert not (out / LOCK_NAME).exists()


def test_the_lock_is_created_whole_and_only_once(tmp_path):
    from vesselpf.results_folder import ResultsFolder

    a, b = ResultsFolder(tmp_path / "r"), ResultsFolder(tmp_path / "r")
    a.lock("first")
    holder = json.loads((tmp_path / "r" / LOCK_NAME).read_text())
    assert holder["pid"] == os.getpid() and holder["command"] == "first"
    with pytest.raises(OSError, match="in use by another run"):
        b.lock("second")
    a.unlock()
    b.lock("second")
    b.unlock()
    assert sorted(p.name for p in (tmp_path / "r").iterdir()) == []


# -- a rerun into a used folder ---------------------------------------------------------------------------------------
def test_a_failing_rerun_leaves_none_of_the_old_results(tmp_path, faulty_fmus):
    folder = system(tmp_path / "s", faulty_fmus, "failing", {"fail_time": 0.3})
    out = tmp_path / "out"
    old_results(out)
    assert run_command(args_for(folder, out)) == 1
    m = manifest(out)
    assert m["status"] == "failed" and m["complete"] is False and "deliberate failure" in m["reason"]
    assert m["rows"] == data_rows(out) == 4  # the new rows, not the old 201
    assert not (out / "path.png").exists()
    assert m["files"] == ["results.csv"] and m["run"]["pid"] == os.getpid()


def test_a_folder_without_our_manifest_loses_nothing(tmp_path, faulty_fmus):
    folder = system(tmp_path / "s", faulty_fmus, "sleeper", {})
    out = tmp_path / "mine"
    out.mkdir()
    (out / "current.png").write_bytes(b"a user's own picture")
    assert run_command(args_for(folder, out)) == 0
    assert (out / "current.png").read_bytes() == b"a user's own picture"
    assert manifest(out)["files"] == ["results.csv"]


def test_what_a_killed_run_left_is_removed_by_the_next(tmp_path, faulty_fmus, capsys):
    folder = system(tmp_path / "s", faulty_fmus, "sleeper", {})
    out = tmp_path / "out"
    out.mkdir()
    pid = dead_pid()
    killed = {"system": "x", "status": "running", "run": {"pid": pid}, "files": ["path.png", "results.csv"]}
    (out / "manifest.json").write_text(json.dumps(killed))
    (out / "path.png").write_bytes(b"half a figure")
    assert run_command(args_for(folder, out)) == 0
    assert f"the previous run (pid {pid}) stopped without finishing (killed?)" in capsys.readouterr().err
    assert not (out / "path.png").exists() and manifest(out)["status"] == "complete"


def test_sigterm_during_a_rerun_is_reported_and_the_folder_is_consistent(tmp_path, faulty_fmus, capsys):
    """The issue's reproduction: SIGTERM while rerunning into a used folder left the old 'complete: true, rows 201'
    manifest beside the new CSV. Also: a second run on the same folder meanwhile is refused."""
    folder = system(tmp_path / "s", faulty_fmus, "sleeper", {"hang_time": 0.0, "nap": 0.05}, stop=200.0)
    out = tmp_path / "out"
    old_results(out)
    cmd = [sys.executable, "-m", "vesselpf.cli", "run", str(folder), "--out", str(out), "--step", "0.1"]
    proc = subprocess.Popen([*cmd, "--quiet", "--no-plots"], env=env(), stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.time() + 60
        while time.time() < deadline:
            m = json.loads((out / "manifest.json").read_text())
            csv = out / "results.csv"
            if m.get("status") == "running" and csv.exists() and csv.read_text().count("\n") > 5:
                break
            time.sleep(0.1)
        assert m.get("status") == "running" and m["complete"] is False and m["run"]["pid"] == proc.pid
        assert not (out / "path.png").exists()  # the old results went before the new ones were written
        assert run_command(args_for(folder, out)) == 2  # the folder is in use
        assert f"in use by another run (pid {proc.pid}" in capsys.readouterr().err
        proc.send_signal(signal.SIGTERM)
        code = proc.wait(30)
    finally:
        proc.kill()
    err = proc.stderr.read()
    assert code == 143, err
    assert "Traceback" not in err and "error: stopped by SIGTERM" in err
    m = manifest(out)
    assert m["status"] == "terminated" and m["complete"] is False and "SIGTERM" in m["reason"]
    assert m["rows"] == data_rows(out) > 3
    assert not (out / LOCK_NAME).exists()


# -- whole rows and a full disk ---------------------------------------------------------------------------------------
def test_a_torn_last_row_is_detected_not_read(tmp_path):
    from vesselpf.master.recording import TornFileError

    p = tmp_path / "r.csv"
    p.write_text("time,a.y\r\ns,m\r\n0.0,1.0\r\n0.1,2.")
    with pytest.raises(TornFileError, match="the last row is cut short"):
        read_csv(p)
    p.write_text("time,a.y\r\ns,m\r\n0.0,1.0\r\n0.1\r\n")
    with pytest.raises(TornFileError, match="line 4 has 1 cells"):
        read_csv(p)
    p.write_text("time,a.y\r\ns,m\r\n0.0,1.0\r\n")
    with pytest.raises(TornFileError, match="1 data rows, but 3 were expected"):
        read_csv(p, rows=3)
    assert list(read_csv(p, rows=1).time) == [0.0]


class _FillingFile:
    """A file that takes ``room`` bytes, then half of the next write, then fails like a full disk."""

    def __init__(self, fh, room: int):
        self.fh, self.room = fh, room

    def write(self, data: bytes) -> int:
        if len(data) > self.room:
            self.fh.write(data[: len(data) // 2])
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        self.room -= len(data)
        return self.fh.write(data)

    def __getattr__(self, name):
        return getattr(self.fh, name)


def test_a_full_disk_gives_one_error_line_whole_rows_and_a_manifest(tmp_path, faulty_fmus, monkeypatch, capsys):
    folder = system(tmp_path / "s", faulty_fmus, "sleeper", {}, stop=20.0)
    original = recording.Recorder.__init__

    def init(self, *a, **kw):
        original(self, *a, **kw)
        if self._fh is not None:
            self._fh = _FillingFile(self._fh, 2000)

    monkeypatch.setattr(recording.Recorder, "__init__", init)
    out = tmp_path / "out"
    assert run_command(args_for(folder, out)) == 1
    err = capsys.readouterr().err
    assert "Traceback" not in err and err.count("error:") == 1, err
    assert "No space left on device" in err and "the file ends with the last whole row" in err
    m = manifest(out)
    assert m["status"] == "failed" and "No space left on device" in m["reason"]
    assert m["rows"] == data_rows(out) > 10  # every row in the file is whole, and the manifest agrees


def _mount_tmpfs(path: Path, size: str) -> bool:
    path.mkdir()
    if os.geteuid() != 0:
        return False
    return subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(path)]).returncode == 0


def test_a_full_tmpfs_gives_one_error_line_and_a_manifest(tmp_path, faulty_fmus):
    """A real full disk: a 200 kB tmpfs (needs root to mount; skipped otherwise)."""
    disk = tmp_path / "disk"
    if not _mount_tmpfs(disk, "200k"):
        pytest.skip("cannot mount a tmpfs here (not root)")
    try:
        folder = system(tmp_path / "s", faulty_fmus, "sleeper", {}, stop=100000.0)
        out = disk / "out"
        proc = subprocess.run(
            [sys.executable, "-m", "vesselpf.cli", "run", str(folder), "--out", str(out), "--step", "0.1"]
            + ["--quiet", "--no-plots"],
            env=env(),
            capture_output=True,
            text=True,
            timeout=300,
        )
        assert proc.returncode == 1, proc.stderr
        assert "Traceback" not in proc.stderr and proc.stderr.count("error:") == 1, proc.stderr
        assert "No space left on device" in proc.stderr
        m = manifest(out)
        assert m["status"] == "failed" and "No space left on device" in m["reason"]
        assert m["rows"] == data_rows(out) > 1000
        assert not list(out.glob("*.tmp*"))
    finally:
        subprocess.run(["umount", str(disk)])
