"""Shared fixtures."""

from __future__ import annotations

import pytest
import torch

from uavma._procs import one_blas_thread

one_blas_thread()  # as the commands and their workers run: results compared across processes agree


@pytest.fixture
def one_thread():
    """One torch thread: deterministic, and not slowed down by other jobs on the other core."""
    previous = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(previous)
