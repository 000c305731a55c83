"""The process tree below a command (Linux /proc), for the tests that stop commands with workers."""

from __future__ import annotations

import os
import time


def proc_stat(pid: int) -> tuple[str, int] | None:
    """``(state, parent pid)`` of a live process, None once it is gone."""
    try:
        with open(f"/proc/{pid}/stat") as fh:
            state, ppid = fh.read().rsplit(")", 1)[1].split()[:2]
    except OSError:
        return None
    return state, int(ppid)


def descendants(pid: int) -> set[int]:
    """Process ids below ``pid``."""
    stats = {int(e): proc_stat(int(e)) for e in os.listdir("/proc") if e.isdigit()}
    parents = {p: st[1] for p, st in stats.items() if st is not None}
    found, frontier = set(), {pid}
    while frontier:
        frontier = {p for p, parent in parents.items() if parent in frontier} - found
        found |= frontier
    return found


def alive(pids: set[int], within_s: float = 0.0) -> set[int]:
    """Those of ``pids`` still running (neither gone nor a zombie) after waiting up to ``within_s``."""
    deadline = time.monotonic() + within_s
    while True:
        running = {p for p in pids if (stat := proc_stat(p)) is not None and stat[0] != "Z"}
        if not running or time.monotonic() >= deadline:
            return running
        time.sleep(0.1)
