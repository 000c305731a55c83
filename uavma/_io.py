"""Atomic file output (write to a temporary file in the same folder, then rename over the target, so
an interrupted run never leaves a half-written result behind) and one writer per folder
(:func:`folder_lock`).  docs/reliability.md says what is guaranteed and which test shows it."""

from __future__ import annotations

import json
import os
import sys
import tempfile
from contextlib import contextmanager
from pathlib import Path
from typing import Any, Iterator

__all__ = ["atomic_path", "atomic_write_text", "atomic_write_json", "folder_lock", "LOCK_NAME"]

#: The lock file of a folder that a command writes.
LOCK_NAME = ".lock"
#: The folders this process holds, and how deep (the lock is re-entrant within a process).
_HELD: dict[str, list[Any]] = {}


@contextmanager
def folder_lock(folder: str | os.PathLike[str]) -> Iterator[None]:
    """Hold ``folder``'s advisory lock (an exclusive ``fcntl.flock`` on ``folder/.lock``) for the
    block: one writer per folder.  A second process gets a :class:`~uavma.errors.RunError` naming
    the holder, e.g. ``runs/x is in use by process 1234 (uavma train ...)``.  The OS releases the
    lock when its process ends, ``kill -9`` included, so no stale lock is ever left; the file
    itself stays (it holds the last holder's pid and command).  Re-entrant within one process.
    Readers take no lock: every file is replaced atomically (:func:`atomic_path`)."""
    import fcntl

    from uavma.errors import RunError

    path = Path(folder)
    path.mkdir(parents=True, exist_ok=True)
    key = str(path.resolve())
    if key in _HELD:
        _HELD[key][1] += 1
        try:
            yield
        finally:
            _HELD[key][1] -= 1
        return
    handle = open(path / LOCK_NAME, "a+", encoding="utf-8")
    try:
        fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        handle.seek(0)
        holder = handle.read().strip() or "another process"
        handle.close()
        raise RunError(f"{folder} is in use by {holder}") from None
    handle.seek(0)
    handle.truncate()
    handle.write(f"process {os.getpid()} ({_command()})\n")
    handle.flush()
    _HELD[key] = [handle, 1]
    try:
        yield
    finally:
        del _HELD[key]
        handle.close()  # releases the lock


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


_FILE_MODE = 0o666 & ~_umask()  # what open() would give; mkstemp's files are 0600


@contextmanager
def atomic_path(path: str | os.PathLike[str], suffix: str = "") -> Iterator[Path]:
    """Yield a temporary path beside ``path``; on success it is renamed to ``path``.

    ``suffix`` lets writers that insist on a file extension (``np.savez``, matplotlib) see one.
    """
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=suffix or target.suffix, dir=target.parent)
    os.close(fd)
    tmp_path = Path(tmp)
    try:
        yield tmp_path
        os.chmod(tmp_path, _FILE_MODE)
        os.replace(tmp_path, target)
    except OSError as exc:  # name the file being written, not its temporary twin
        raise OSError(exc.errno, exc.strerror, str(target)) from exc
    finally:
        if tmp_path.exists():
            tmp_path.unlink()


def _command() -> str:
    """This process's command line as a user typed it (``uavma ...`` also under ``python -m uavma``)."""
    program = Path(sys.argv[0]) if sys.argv and sys.argv[0] else Path("python")
    name = "uavma" if "uavma" in (program.name, program.parent.name) else program.name
    return " ".join([name, *sys.argv[1:]])


def atomic_write_text(path: str | os.PathLike[str], text: str) -> None:
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding="utf-8")


def atomic_write_json(path: str | os.PathLike[str], data: Any) -> None:
    atomic_write_text(path, json.dumps(data, indent=2, sort_keys=False, default=_json_default) + "\n")


def _json_default(obj: Any) -> Any:
    import numpy as np

    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    raise TypeError(f"not JSON serializable: {type(obj).__name__}")
