"""Speed and correctness benchmarks behind ``uavma bench`` (never timing asserts in tests)."""

from __future__ import annotations

import contextlib
import os
import platform
from collections.abc import Iterator

__all__ = ["pin_to_cores", "machine_line", "restored_affinity_and_threads"]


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
    """Architecture, CPU model and its widest vector extension (Linux), CPUs, Python: the speed
    and, through the math libraries' kernels, the last bits of the results depend on them."""
    cpu = ""
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as fh:
            # the first CPU
            fields = dict(line.split(":", 1) for line in fh.read().split("\n\n")[0].splitlines() if ":" in line)
        fields = {key.strip(): value.strip() for key, value in fields.items()}
        model, flags = fields.get("model name", ""), set(fields.get("flags", "").split())
        simd = next((name for flag, name in (("amx_tile", "AVX-512/AMX"), ("avx512f", "AVX-512"), ("avx2", "AVX2"))
                     if flag in flags), "")
        cpu = ", ".join(x for x in (model, simd) if x)
    except OSError:
        pass
    return ", ".join(x for x in (platform.processor() or platform.machine(), cpu, f"{os.cpu_count()} CPUs",
                                 f"Python {platform.python_version()}") if x)


def affinity() -> set[int] | None:
    """This process's CPUs, where the OS tells."""
    try:
        return os.sched_getaffinity(0)
    except (AttributeError, OSError):
        return None


def set_affinity(cores: set[int] | None) -> None:
    if cores is not None:
        try:
            os.sched_setaffinity(0, cores)
        except OSError:
            pass


@contextlib.contextmanager
def restored_affinity_and_threads() -> Iterator[None]:
    """Give back the CPUs and torch threads a benchmark pinned, so the next one starts from the same machine."""
    import torch

    cores, threads = affinity(), torch.get_num_threads()
    try:
        yield
    finally:
        set_affinity(cores)
        torch.set_num_threads(threads)
