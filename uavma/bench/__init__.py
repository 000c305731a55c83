"""Speed and correctness benchmarks behind ``uavma bench`` (never timing asserts in tests)."""

from __future__ import annotations

import os
import platform

__all__ = ["pin_to_cores", "machine_line"]


def pin_to_cores(cores: int) -> list[int]:
    """Restrict this process to its first ``cores`` CPUs (where the OS allows); returns them."""
    try:
        available = sorted(os.sched_getaffinity(0))
        chosen = available[:cores]
        os.sched_setaffinity(0, chosen)
        return chosen
    except (AttributeError, OSError):
        return []


def machine_line() -> str:
    return f"{platform.processor() or platform.machine()}, {os.cpu_count()} CPUs, Python {platform.python_version()}"
