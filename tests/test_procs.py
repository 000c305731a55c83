"""Worker processes (uavma._procs): what a command's stderr shows when its pool ends."""

from __future__ import annotations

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
