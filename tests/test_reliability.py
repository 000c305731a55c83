"""Faults a user can cause (docs/reliability.md): two writers on one folder, ``kill -9`` at any
moment of a long command, a write that fails, files that are not what they should be."""

from __future__ import annotations

import csv
import errno
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from _proctree import alive, descendants

from uavma.cli import main

UAVMA = [sys.executable, "-m", "uavma"]


def _wait_for(path: Path, timeout: float = 60.0) -> None:
    deadline = time.monotonic() + timeout
    while not path.exists():
        assert time.monotonic() < deadline, f"{path} did not appear"
        time.sleep(0.05)


def test_two_trainings_into_one_folder_one_is_refused(tmp_path) -> None:
    """The session of the issue: seeds 0 and 1 into one folder while the first runs (60 episodes, so
    that it still runs when the second starts).  Seed 1 is refused in one line naming the holder;
    seed 0's run is intact."""
    out = tmp_path / "r6"
    first = subprocess.Popen([*UAVMA, "train", "--algo", "sac", "--episodes", "60", "--seed", "0", "--out", str(out)],
                             stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        _wait_for(out / "run.json")
        second = subprocess.run([*UAVMA, "train", "--algo", "sac", "--episodes", "20", "--seed", "1", "--out",
                                 str(out)], capture_output=True, text=True, timeout=120)
        assert second.returncode == 2
        assert (
            second.stderr.strip()
            == f"uavma: error: {out} is in use by process {first.pid} "
            f"(uavma train --algo sac --episodes 60 --seed 0 --out {out})"
        )
        again = subprocess.run(
            [*UAVMA, "train", "--resume", str(out), "--episodes", "80"], capture_output=True, text=True, timeout=120
        )
        assert (
            again.returncode == 2
            and "is in use by process" in again.stderr
            and len(again.stderr.strip().splitlines()) == 1
        )
    finally:
        assert first.wait(timeout=300) == 0, first.stderr.read()
    meta = json.loads((out / "run.json").read_text())
    assert meta["seed"] == 0 and meta["status"] == "finished" and meta["episodes_done"] == 60
    assert sum(1 for _ in (out / "progress.csv").open()) == 61
    # once the holder is gone, the folder is free again: the lock died with its process
    assert main(["train", "--resume", str(out), "--episodes", "61"]) == 0


def test_a_second_reproduce_into_the_same_folder_is_refused(tmp_path) -> None:
    out = tmp_path / "rep"
    args = ["reproduce", "--quick", "--methods", "Random", "--episodes", "2", "--layers", "paper", "--out", str(out)]
    first = subprocess.Popen([*UAVMA, *args], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        _wait_for(out / ".lock")
        time.sleep(0.5)
        second = subprocess.run([*UAVMA, *args], capture_output=True, text=True, timeout=120)
        if first.poll() is None:  # still running: the second must have been refused
            assert second.returncode == 2 and f"{out} is in use by process {first.pid}" in second.stderr
    finally:
        assert first.wait(timeout=300) == 0


def _rows_without_times(path: Path) -> list[dict[str, str]]:
    rows = list(csv.DictReader(path.open()))
    return [{k: v for k, v in r.items() if "wall" not in k and "time" not in k} for r in rows]


@pytest.mark.slow
def test_kill_9_anywhere_then_resume_gives_the_uninterrupted_results(tmp_path) -> None:
    """A tiny reproduction killed with SIGKILL (the command and its workers) at five seeded random
    moments, resumed after each: its results.csv equals an uninterrupted run's, row for row."""
    args = ["reproduce", "--quick", "--methods", "SAC,Random", "--episodes", "40", "--layers", "paper", "--jobs", "1"]
    reference = tmp_path / "reference"
    assert subprocess.run([*UAVMA, *args, "--out", str(reference)], capture_output=True, timeout=600).returncode == 0
    out = tmp_path / "killed"
    rng = np.random.default_rng(2026)
    for moment in rng.uniform(0.5, 12.0, 5):
        proc = subprocess.Popen(
            [*UAVMA, *args, "--out", str(out)],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
            start_new_session=True,
        )
        time.sleep(float(moment))
        tree = descendants(proc.pid)
        os.killpg(proc.pid, signal.SIGKILL)  # the command and every worker, at once
        proc.wait()
        assert not alive(tree, within_s=5.0)
    assert subprocess.run([*UAVMA, *args, "--out", str(out)], capture_output=True, timeout=600).returncode == 0
    assert _rows_without_times(out / "results.csv") == _rows_without_times(reference / "results.csv")
    for run in ("runs/paper/sac/seed0",):
        assert _rows_without_times(out / run / "progress.csv") == _rows_without_times(reference / run / "progress.csv")


def test_a_failed_write_keeps_the_previous_checkpoint_and_says_so_in_one_line(tmp_path, monkeypatch, capsys) -> None:
    """No space left on the device at the second checkpoint: one line, and the first checkpoint
    and the run's files stay usable; the resumed run ends as an uninterrupted one."""
    import torch

    out = tmp_path / "run"
    base = [
        "train",
        "--algo",
        "ddpg",
        "--seed",
        "3",
        "--set",
        "scenario.slots=5",
        "--set",
        "scenario.destination=[60,60]",
    ]
    original = torch.save
    calls = {"n": 0}

    def full_disk(obj, f, *a, **k):
        calls["n"] += 1
        if calls["n"] == 2:  # the checkpoint after episode 50
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(f))
        return original(obj, f, *a, **k)

    with monkeypatch.context() as patch:
        patch.setattr(torch, "save", full_disk)
        code = main([*base, "--episodes", "60", "--out", str(out)])
    # beside the progress bar
    said = [line for line in capsys.readouterr().err.replace("\r", "\n").splitlines() if line.startswith("uavma")]
    assert code == 1 and said == [f"uavma: error: {out / 'checkpoints' / 'last.pt'}: No space left on device"]
    ckpt = torch.load(out / "checkpoints" / "last.pt", weights_only=True)
    assert ckpt["episodes_done"] == 25 and json.loads((out / "run.json").read_text())["episodes_done"] == 25
    assert not [p for p in out.rglob(".*") if p.name != ".lock"]  # no temporary file left behind
    # a progress bar over this run starts from the checkpoint's 25, not from the 50 rows logged
    from uavma.experiments.jobs import checkpointed_episodes, episodes_done

    assert (checkpointed_episodes(out), episodes_done(out)) == (25, 50)
    assert main(["train", "--resume", str(out), "--episodes", "60"]) == 0
    reference = tmp_path / "reference"
    assert main([*base, "--episodes", "60", "--out", str(reference)]) == 0
    assert _rows_without_times(out / "progress.csv") == _rows_without_times(reference / "progress.csv")


@pytest.mark.parametrize("content", [b"\x00\x13garbage" * 100, b""])
def test_a_broken_checkpoint_is_one_line(tmp_path, capsys, content) -> None:
    out = tmp_path / "run"
    args = [
        "train",
        "--algo",
        "random",
        "--episodes",
        "30",
        "--set",
        "scenario.slots=5",
        "--set",
        "scenario.destination=[60,60]",
        "--out",
        str(out),
    ]
    assert main(args) == 0
    (out / "checkpoints" / "last.pt").write_bytes(content)
    (out / "run.json").write_text(json.dumps({**json.loads((out / "run.json").read_text()), "status": "running"}))
    capsys.readouterr()
    assert main(["train", "--resume", str(out), "--episodes", "40"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "last.pt" in err and "corrupt" in err, err
    assert "weights_only" not in err  # torch's advice on its own loader is not about the file


class _Payload:
    """A pickled object whose unpickling would run code (touch a file)."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self):
        return (Path.touch, (self.marker,))


def test_a_checkpoint_holding_a_pickled_object_is_refused_unrun(tmp_path, capsys) -> None:
    """Checkpoints are read weights-only: one holding any other pickled object (a run folder from
    someone else) is refused in one line naming the file, exit 2, and its code never runs."""
    import torch

    out = tmp_path / "run"
    args = ["train", "--algo", "random", "--episodes", "30", "--set", "scenario.slots=5", "--set",
            "scenario.destination=[60,60]", "--out", str(out)]
    assert main(args) == 0
    checkpoint = out / "checkpoints" / "last.pt"
    state = torch.load(checkpoint, weights_only=True)
    marker = tmp_path / "ran"
    torch.save({**state, "extra": _Payload(marker)}, checkpoint)
    (out / "run.json").write_text(json.dumps({**json.loads((out / "run.json").read_text()), "status": "running"}))
    capsys.readouterr()
    assert main(["train", "--resume", str(out), "--episodes", "40"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and str(checkpoint) in err, err
    assert not marker.exists()
