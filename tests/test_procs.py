"""Worker processes (uavma._procs): what a command's stderr shows when its pool ends."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

SCRIPT = textwrap.dedent(
    """
    from uavma._procs import init_worker, process_context

    def work(n):
        from tqdm.auto import tqdm

        with tqdm(total=n, disable=True) as bar:  # what plan(progress=False) does inside a job
            bar.update(n)
        return n

    if __name__ == "__main__":
        with process_context().Pool(1, initializer=init_worker, initargs=(1,)) as pool:  # terminated on exit
            assert pool.apply(work, (3,)) == 3
    """
)


def test_workers_that_made_a_tqdm_bar_leak_no_semaphore(tmp_path: Path) -> None:
    script = tmp_path / "pool.py"
    script.write_text(SCRIPT)
    result = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    assert "leaked semaphore" not in result.stderr, result.stderr


def test_torch_threads_sets_the_count_for_the_block_and_restores_it_after_an_error() -> None:
    import pytest
    import torch

    from uavma._procs import torch_threads

    previous = torch.get_num_threads()
    try:
        torch.set_num_threads(2)
        with pytest.raises(RuntimeError, match="inside"):
            with torch_threads(1):
                assert torch.get_num_threads() == 1
                raise RuntimeError("inside")
        assert torch.get_num_threads() == 2
    finally:
        torch.set_num_threads(previous)


BLAS_SCRIPT = textwrap.dedent(
    """
    import json, sys
    import numpy
    from threadpoolctl import threadpool_info, threadpool_limits
    from uavma._procs import init_worker, process_context

    def blas_threads(_=None):
        import scipy.linalg  # SciPy's library loaded here, after the limit if there is one
        return sorted(i["num_threads"] for i in threadpool_info() if i["user_api"] == "blas")

    if __name__ == "__main__":
        threadpool_limits(2, user_api="blas")  # what an unpinned process on 2 cores has
        with process_context().Pool(1, initializer=init_worker, initargs=(1,)) as pool:
            worker = pool.apply(blas_threads)
        from uavma.cli import main
        assert "scipy.linalg" not in sys.modules
        assert main(["config"]) == 0
        print(json.dumps({"worker": worker, "after_cli": blas_threads()}), file=sys.stderr)
    """
)


def test_the_commands_and_their_workers_run_one_blas_thread(tmp_path: Path) -> None:
    import json

    script = tmp_path / "blas.py"
    script.write_text(BLAS_SCRIPT)
    env = {k: v for k, v in os.environ.items() if k != "OPENBLAS_NUM_THREADS"}  # conftest's limit set it here
    result = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=300, cwd=tmp_path,
                            env=env)
    assert result.returncode == 0, result.stderr
    threads = json.loads(result.stderr.strip().splitlines()[-1])
    assert len(threads["worker"]) == 2  # NumPy's and SciPy's OpenBLAS, both seen
    assert threads["worker"] == [1, 1] and threads["after_cli"] == [1, 1], threads
