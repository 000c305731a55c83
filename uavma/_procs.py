"""Local worker processes, the same way for every command that starts them (experiment jobs, the
Planner's parallel restarts): one start method, and workers that die with their parent."""

from __future__ import annotations

import ctypes
import multiprocessing as mp
import signal
import sys
from typing import Any

__all__ = ["process_context", "init_worker"]


def process_context() -> Any:
    """``forkserver`` on Linux (no fork of a parent whose torch thread pool already runs), else ``spawn``."""
    return mp.get_context("forkserver" if sys.platform.startswith("linux") else "spawn")


def _die_with_parent() -> None:
    """A killed command must not leave its workers running (Linux: PR_SET_PDEATHSIG)."""
    if sys.platform.startswith("linux"):
        try:
            ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGKILL)
        except OSError:
            pass


def init_worker(threads: int) -> None:
    """Initializer of a worker process: die with the parent, use ``threads`` torch threads."""
    _die_with_parent()
    import torch

    torch.set_num_threads(threads)
