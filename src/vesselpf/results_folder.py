"""A results folder that never claims what its files do not hold: locked while a run writes, cleared before it does.

The protocol of ``vesselpf run`` and ``vesselpf sweep`` (docs/reliability.md, "Results folders"):

1. :meth:`ResultsFolder.lock`: the folder is created and an exclusive lock file ``.vesselpf.lock`` (pid, host,
   start time, command) is created atomically (a hard link of a finished temporary file, so the lock is never
   seen half written). A lock of a process on this host that no longer exists is stale: it is reclaimed and
   :attr:`ResultsFolder.notes` says so. A live lock is a :class:`FolderInUse` error naming the pid.
2. :meth:`ResultsFolder.begin`: the previous manifest is replaced (atomically) by one saying ``status: "running"``
   (pid, start time), then the files the previous run wrote (those its manifest lists) are removed, before
   anything new is written. A run killed from then on leaves a manifest that says ``running``, never an old
   ``complete: true``. The running manifest reserves room on the disk for the final one.
3. :meth:`ResultsFolder.finish`: the manifest is the last thing written, atomically (temporary file, fsync,
   ``os.replace``), with ``status`` and the reason; on a full disk it is written over the reserved room.
4. :meth:`ResultsFolder.unlock`: the lock file is removed.

Every error of the folder itself (a file in the way, no permission, a read-only or full disk) is a
:class:`FolderError` with one line naming the path and the cause.
"""

from __future__ import annotations

import contextlib
import errno
import json
import os
import socket
import sys
import time
from collections.abc import Iterable
from pathlib import Path

LOCK_NAME = ".vesselpf.lock"
#: bytes the running manifest reserves on the disk for the final one (a sine manifest is about 25 kB)
RESERVE = 128 * 1024

#: the statuses a manifest can have: still writing, and the ways a run ends
STATUSES = ("running", "complete", "failed", "interrupted", "terminated", "timeout")


class FolderError(OSError):
    """The results folder cannot be used (one line: the path and why)."""


class FolderInUse(FolderError):
    """Another live process holds the folder's lock."""


def describe_os_error(exc: OSError) -> str:
    """The cause of an ``OSError`` in words a user acts on (disk full, read-only, permission)."""
    hints = {
        errno.ENOSPC: "no space left on the device (disk full)",
        errno.EDQUOT: "disk quota exceeded",
        errno.EROFS: "read-only file system",
        errno.EACCES: "permission denied",
        errno.EPERM: "operation not permitted",
        errno.ENOTDIR: "a path component is a file, not a folder",
        errno.EEXIST: "exists and is not a folder",
    }
    return hints.get(exc.errno, exc.strerror or str(exc))


def usable_folder(path: Path, option: str = "--out") -> Path:
    """``path`` if it can be a results folder (an existing folder, or none of its ancestors is a file); a
    :class:`FolderError` otherwise. Creates nothing."""
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise FolderError(f"{option} {path}: is a file, not a folder")
    for parent in path.parents:
        if parent.exists():
            if not parent.is_dir():
                raise FolderError(f"{option} {path}: {parent} is a file, not a folder")
            break
    return path


def pid_alive(pid: int) -> bool:
    """Whether a process ``pid`` exists on this host."""
    if pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # exists, owned by someone else
        return True
    return True


def now_iso() -> str:
    return time.strftime("%Y-%m-%dT%H:%M:%S%z")


def write_json_atomic(path: Path, doc: dict, pad: int = 0) -> Path:
    """Write ``doc`` to ``path`` atomically: a temporary file beside it, flushed to disk, then ``os.replace``. On a
    failure the temporary file is removed and the old ``path`` is left as it was. ``pad``: blanks after the JSON
    up to this many bytes (valid JSON; room reserved on the disk)."""
    path = Path(path)
    tmp = path.with_name(path.name + f".tmp{os.getpid()}")
    text = json.dumps(doc, indent=2, sort_keys=False) + "\n"
    try:
        with open(tmp, "w") as fh:
            fh.write(text + " " * max(0, pad - len(text.encode())))
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise
    return path


class ResultsFolder:
    """One results folder and its lock (see the module docstring). ``owned``: names of the files a run writes
    there besides the manifest (removed by :meth:`begin`)."""

    def __init__(
        self,
        path,
        manifest: str = "manifest.json",
        owned: Iterable[str] = (),
        option: str = "--out",
        lock_name: str = LOCK_NAME,
    ):
        self.path = Path(path)
        self.manifest = self.path / manifest
        self.owned = tuple(owned)
        self.option = option
        self.lock_name = lock_name
        self.notes: list[str] = []
        self.run_info: dict = {}
        self._locked = False

    def _cannot(self, what: str, exc: OSError) -> str:
        return f"{self.option} {self.path}: cannot {what}: {describe_os_error(exc)}"

    # -- the lock ---------------------------------------------------------------------------------------------------
    @property
    def lock_file(self) -> Path:
        return self.path / self.lock_name

    def lock(self, command: str = "") -> ResultsFolder:
        """Create the folder if needed and take its lock; :class:`FolderError` / :class:`FolderInUse` if not."""
        usable_folder(self.path, self.option)
        try:
            self.path.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise FolderError(self._cannot("create the folder", exc)) from None
        info = {"pid": os.getpid(), "host": socket.gethostname(), "started": now_iso(), "command": command}
        for _ in range(3):
            if self._try_lock(info):
                self._locked = True
                return self
            holder = self._holder()
            if holder is not None and not self._stale(holder):
                raise FolderInUse(
                    f"{self.option} {self.path}: in use by another run (pid {holder.get('pid')} on "
                    f"{holder.get('host')}, started {holder.get('started')}: {holder.get('command') or '?'}); "
                    f"wait for it to end or choose another folder"
                )
            self._reclaim(holder)
        raise FolderError(f"{self.option} {self.path}: cannot take the lock {self.lock_file} (it keeps changing)")

    def _try_lock(self, info: dict) -> bool:
        """Create the lock file with ``info`` in one step (hard link of a complete temporary file)."""
        tmp = self.path / f"{self.lock_name}.{os.getpid()}.tmp"
        try:
            tmp.write_text(json.dumps(info) + "\n")
            try:
                os.link(tmp, self.lock_file)
            except FileExistsError:
                return False
            except OSError as exc:  # a file system without hard links: exclusive create instead
                if exc.errno not in (errno.EPERM, errno.EOPNOTSUPP, errno.EMLINK):
                    raise
                try:
                    fd = os.open(self.lock_file, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
                except FileExistsError:
                    return False
                with os.fdopen(fd, "w") as fh:
                    fh.write(json.dumps(info) + "\n")
            return True
        except OSError as exc:
            raise FolderError(self._cannot("write in the folder", exc)) from None
        finally:
            with contextlib.suppress(OSError):
                tmp.unlink()

    def _holder(self) -> dict | None:
        """The lock's content, ``{}`` if unreadable, None if the lock is gone."""
        try:
            text = self.lock_file.read_text()
        except FileNotFoundError:
            return None
        except OSError:
            return {}
        try:
            doc = json.loads(text)
        except ValueError:
            return {}
        return doc if isinstance(doc, dict) else {}

    @staticmethod
    def _stale(holder: dict) -> bool:
        """A lock of a dead process on this host (or an unreadable one) is stale; another host's never is."""
        if not holder:
            return True
        if holder.get("host") != socket.gethostname():
            return False
        try:
            return not pid_alive(int(holder.get("pid", -1)))
        except (TypeError, ValueError):
            return True

    def _reclaim(self, holder: dict | None) -> None:
        if holder is None:
            return
        aside = self.path / f"{self.lock_name}.stale{os.getpid()}"
        try:
            os.replace(self.lock_file, aside)  # one process wins; the others find the lock gone or new
            aside.unlink()
        except FileNotFoundError:
            return
        except OSError as exc:
            raise FolderError(self._cannot("remove a stale lock", exc)) from None
        self.notes.append(
            f"{self.path}: the run that held this folder (pid {holder.get('pid', '?')}, started "
            f"{holder.get('started', '?')}) no longer exists; its lock was removed"
        )

    def unlock(self) -> None:
        if self._locked:
            self._locked = False
            with contextlib.suppress(OSError):
                self.lock_file.unlink()

    def __enter__(self) -> ResultsFolder:
        return self

    def __exit__(self, *exc) -> None:
        self.unlock()

    # -- the manifest -----------------------------------------------------------------------------------------------
    def previous(self) -> dict | None:
        """The manifest in the folder before this run (None if none or unreadable)."""
        try:
            doc = json.loads(self.manifest.read_text())
        except (OSError, ValueError):
            return None
        return doc if isinstance(doc, dict) else None

    def begin(self, doc: dict, clear: bool = True) -> None:
        """Mark the folder as being written (``status: running``), then remove the previous run's files.

        The running manifest replaces the old one atomically and lists in ``files`` what is still to be removed, so
        a process killed at any point leaves a manifest that says ``running`` (and the next run finishes the
        clearing; it lists the files this run may write, ``owned``, too). Only files a vesselpf run wrote are
        removed: those the previous manifest lists, or the standard names (``owned``) if it is a manifest of ours
        without a list; a folder without our manifest loses nothing.
        The running manifest is padded to :data:`RESERVE` bytes, the room the final one needs on a disk that
        fills. ``clear=False`` (a resumable study): the previous files are kept, only the manifest is replaced."""
        old = self.previous()
        self.run_info = {"pid": os.getpid(), "started": now_iso()}
        running = {**doc, "status": "running", "complete": False, "run": dict(self.run_info)}
        if not clear:
            self.write_manifest(running, RESERVE)
            return
        if old is not None and old.get("status") == "running":
            self.notes.append(
                f"{self.path}: the previous run (pid {old.get('run', {}).get('pid', '?')}) stopped without finishing "
                f"(killed?); its results are removed"
            )
        ours = old is not None and ("system" in old or "study" in old or "status" in old)
        names = sorted({Path(str(n)).name for n in (old.get("files", self.owned) if ours else ())})
        names = [n for n in names if n not in (self.manifest.name, self.lock_name)]
        may_write = sorted(set(names) | set(self.owned))  # what a killed run may leave: the next run removes it
        try:
            self.write_manifest({**running, "files": may_write}, RESERVE)
        except FolderError:  # no room even for the manifest: free the old results first, then try once more
            self._remove(names)
            self.write_manifest({**running, "files": may_write}, RESERVE)
        self._remove(names)

    def _remove(self, names: Iterable[str]) -> None:
        for name in names:
            p = self.path / name  # plain names inside the folder only
            try:
                if p.is_file() or p.is_symlink():
                    p.unlink()
            except FileNotFoundError:
                pass
            except OSError as exc:
                raise FolderError(f"{p}: cannot remove the previous result: {describe_os_error(exc)}") from None

    def write_manifest(self, doc: dict, pad: int = 0) -> Path:
        """Write the manifest atomically (padded with blanks to ``pad`` bytes); on a full disk, over the reserved
        room of the running manifest in place (not atomic, the one way left to record why the run stopped)."""
        try:
            return write_json_atomic(self.manifest, doc, pad)
        except OSError as exc:
            if exc.errno in (errno.ENOSPC, errno.EDQUOT) and self._write_in_place(doc):
                return self.manifest
            raise FolderError(f"{self.manifest}: cannot write the manifest: {describe_os_error(exc)}") from None

    def _write_in_place(self, doc: dict) -> bool:
        data = (json.dumps(doc, indent=2, sort_keys=False) + "\n").encode()
        try:
            if self.manifest.stat().st_size < len(data):
                return False
            with open(self.manifest, "r+b") as fh:
                fh.write(data)
                fh.truncate(len(data))
                fh.flush()
                os.fsync(fh.fileno())
        except OSError:
            return False
        return True

    def finish(self, doc: dict, files: Iterable[Path | str] = (), list_files: bool = True) -> Path:
        """Write the final manifest (``doc`` with ``files``: what this run wrote, by name, which the next
        :meth:`begin` removes, unless not ``list_files``) atomically."""
        doc = dict(doc)
        doc["run"] = {**self.run_info, **doc.get("run", {}), "finished": now_iso()}
        if list_files:
            doc["files"] = sorted({Path(str(f)).name for f in files})
        return self.write_manifest(doc)


def print_notes(folder: ResultsFolder, stream=None) -> None:
    for note in folder.notes:
        print(f"note: {note}", file=stream or sys.stderr)
    folder.notes.clear()
