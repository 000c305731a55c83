"""``uavma bench all``: every benchmark in one run at tiny budgets (numbers are printed, never asserted)."""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest
import torch

from uavma.cli import main


def test_bench_all_reports_every_section_and_gives_back_the_machine(tmp_path: Path, capsys) -> None:
    from uavma.planner import plan

    cores_before, threads_before = os.sched_getaffinity(0), torch.get_num_threads()
    out = tmp_path / "bench" / "all.md"
    args = ["bench", "all", "--steps", "100", "--batch", "64", "--num-envs", "3", "--algos", "sac", "--threads", "1", "--episodes", "1",
            "--together", "2", "--no-sb3", "--planner-seeds", "0", "--planner-restarts", "1", "--planner-iterations", "10", "--out", str(out)]
    assert main(args) == 0
    text = out.read_text()
    for title in ("## Environment and physics", "## Training", "## Planner"):
        assert title in text
    assert text.strip() in capsys.readouterr().out
    results = json.loads(out.with_suffix(".json").read_text())
    assert results["env"]["env_steps_per_s"] > 0 and results["train"]["by_threads"]["1"]["steps_per_s"]["sac"] > 0
    # two seeds trained at once in two worker processes: each timed, the total their sum
    together = results["train"]["together"]
    assert together["runs"] == 2 and len(together["samples"]["sac"]) == 1 and together["per_run_steps_per_s"]["sac"] > 0
    assert together["total_steps_per_s"]["sac"] >= together["per_run_steps_per_s"]["sac"]
    assert "2 seeds of each agent training at once" in text
    # the Planner section is a real plan: the same call gives the same objective
    row = results["planner"]["rows"][0]
    assert row["objective"] == pytest.approx(plan(restarts=1, iterations=10, seed=0, threads=1, progress=False).mission.objective, rel=1e-9)
    # the single-core pinning of bench env is undone
    assert os.sched_getaffinity(0) == cores_before and torch.get_num_threads() == threads_before


def test_bench_bad_seeds_name_the_option(capsys) -> None:
    assert main(["bench", "planner", "--seeds", "0,x"]) == 2
    assert capsys.readouterr().err.startswith("uavma: error: --seeds:")
    assert main(["bench", "all", "--planner-seeds", "-1"]) == 2
    assert capsys.readouterr().err.startswith("uavma: error: --planner-seeds:")
