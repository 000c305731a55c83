"""Local worker processes, the same way for every command that starts them (experiment jobs, the
Planner's parallel restarts): one start method, and workers that leave Ctrl-C to the command and
die with it; the torch thread count of a piece of work (:func:`torch_threads`); and one BLAS thread
per process (:func:`one_blas_thread`)."""

from __future__ import annotations

import ctypes
import multiprocessing as mp
import os
import select
import signal
import sys
import threading
from contextlib import contextmanager
from typing import Any, Iterator

__all__ = ["process_context", "init_worker", "torch_threads", "one_blas_thread", "ray_session", "check_backend"]


@contextmanager
def torch_threads(threads: int) -> Iterator[None]:
    """Run the block with ``torch.set_num_threads(threads)``, then restore the caller's count.

    The count is part of a result, not only of its speed: torch's kernels may split a reduction
    differently with more threads, so the same policy or run gives other last bits.
    """
    import torch

    previous = torch.get_num_threads()
    torch.set_num_threads(threads)
    try:
        yield
    finally:
        torch.set_num_threads(previous)


def one_blas_thread() -> None:
    """NumPy's and SciPy's BLAS (OpenBLAS, one library each) on one thread in this process, for good.

    The solvers' matrices are 5 x 5 to 16 x 16: a second BLAS thread only spins, and two worker
    processes with a thread each per core ran a disc slot table 2.7 x slower (docs/benchmarks.md).
    The count is also part of a result: a slot solved with two BLAS threads differs in its last bits,
    which must not depend on the machine's cores.  The commands and their workers call this; a user
    of the library gets the commands' bits with ``threadpoolctl.threadpool_limits(1, "blas")``.
    The libraries loaded so far are limited in place; the environment variable holds one thread for
    those loaded later (SciPy's, when the kernels load) and for child processes, so a command that
    never solves does not pay for loading SciPy's (about 0.1 s).
    """
    import numpy  # noqa: F401  (its library loaded, so that the limit reaches it)
    from threadpoolctl import threadpool_limits

    threadpool_limits(1, user_api="blas")
    os.environ["OPENBLAS_NUM_THREADS"] = "1"


def check_backend(backend: str) -> None:
    """``backend`` is where a command's pieces of work run: ``local`` processes or ``ray`` tasks."""
    if backend not in ("local", "ray"):
        from uavma.errors import ConfigError

        raise ConfigError(f"--backend: must be 'local' or 'ray', got {backend!r}")


@contextmanager
def ray_session(cpus: int, address: str | None = None) -> Iterator[Any]:
    """Ray for the block: the instance already running in this process, else one started here and
    shut down after the block, on the cluster at ``address`` or, with ``address=None``, a local one
    of ``cpus`` CPUs.  Yields the ``ray`` module."""
    try:
        import ray
    except ImportError:
        from uavma.errors import ConfigError

        raise ConfigError("--backend ray: Ray is not installed; pip install -c constraints.txt 'uavma[ray]'") from None
    started_here = not ray.is_initialized()
    if started_here:
        ray.init(address=address, num_cpus=None if address else max(1, cpus), include_dashboard=False,
                 log_to_driver=False)
    try:
        yield ray
    finally:
        if started_here:
            ray.shutdown()


def process_context() -> Any:
    """``forkserver`` on Linux (no fork of a parent whose torch thread pool already runs), else ``spawn``."""
    return mp.get_context("forkserver" if sys.platform.startswith("linux") else "spawn")


def _die_with_parent() -> None:
    """A killed command must not leave its workers running (Linux).  PR_SET_PDEATHSIG fires when
    the worker's OS parent dies, which under ``forkserver`` is the fork server, and the fork server
    lives as long as any of its workers holds its pipe: so a daemon thread also waits on a pidfd of
    the command that started the worker and kills the worker when the command is gone."""
    if not sys.platform.startswith("linux"):
        return
    try:
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGKILL)
    except OSError:
        pass
    parent = mp.parent_process()
    try:
        pidfd = os.pidfd_open(parent.pid) if parent is not None and parent.pid is not None else None
    except (AttributeError, OSError):  # no pidfd_open (Linux < 5.3), or the command already gone
        pidfd = None
    if pidfd is not None:
        def wait_for_parent() -> None:
            select.select([pidfd], [], [])  # readable once the process has exited
            os.kill(os.getpid(), signal.SIGKILL)

        threading.Thread(target=wait_for_parent, name="uavma-die-with-parent", daemon=True).start()


def init_worker(threads: int) -> None:
    """Initializer of a worker process: die with the command, leave Ctrl-C to the command (it
    terminates its pool), use ``threads`` torch threads."""
    _die_with_parent()
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    import threading

    import torch
    from tqdm import tqdm

    # a worker draws no bar; without this, its first tqdm (even a disabled one) creates a
    # multiprocessing lock that the terminated worker leaks, and the command warns at exit
    tqdm.set_lock(threading.RLock())

    torch.set_num_threads(threads)
    one_blas_thread()
