"""``uavma bench all``: every benchmark in one run at tiny budgets (numbers are printed, never asserted)."""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest
import torch

from uavma.cli import main


def test_bench_all_reports_every_section_and_gives_back_the_machine(tmp_path: Path, capsys) -> None:
    from uavma.planner import plan_local

    cores_before, threads_before = os.sched_getaffinity(0), torch.get_num_threads()
    out = tmp_path / "bench" / "all.md"
    args = ["bench", "all", "--steps", "100", "--batch", "64", "--num-envs", "3", "--algos", "sac", "--threads", "1",
            "--episodes", "1", "--together", "2", "--no-sb3", "--planner-method", "local", "--planner-seeds", "0",
            "--planner-restarts", "1",
            "--planner-iterations", "10", "--out", str(out)]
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
    # and their share of two cores' matmul peak is in the JSON, not only in the report
    assert together["matmul_gflops"] == pytest.approx(2 * results["train"]["by_threads"]["1"]["matmul_gflops"])
    assert together["fraction_of_matmul_peak"]["sac"] > 0
    # the Planner section is a real plan: the same call gives the same objective
    row = results["planner"]["rows"][0]
    assert row["objective"] == pytest.approx(plan_local(restarts=1, iterations=10, seed=0, threads=1,
                                                        progress=False).mission.objective, rel=1e-9)
    # the single-core pinning of bench env is undone
    assert os.sched_getaffinity(0) == cores_before and torch.get_num_threads() == threads_before


def test_bench_bad_seeds_name_the_option(capsys) -> None:
    assert main(["bench", "planner", "--seeds", "0,x"]) == 2
    assert capsys.readouterr().err.startswith("uavma: error: --seeds:")
    assert main(["bench", "all", "--planner-seeds", "-1"]) == 2
    assert capsys.readouterr().err.startswith("uavma: error: --planner-seeds:")


def test_train_report_gives_the_share_of_the_peak_a_target_needs() -> None:
    """Hand-made numbers: 1 GFLOP per update, SB3 at 10 steps/s on a 40 GFLOP/s thread, so SAC at
    2x SB3 needs 20 GFLOP/s = 50 % of the peak; three runs at once on two cores (peak 2 x 40) with
    SB3 at 20 steps/s in all: 2 x 20 x 1 / 80 = 50 % again, and MoE-SAC (2 GFLOP) at 1.5x: 75 %."""
    from uavma.bench.train import _add_together_shares, _target_fractions, report

    flops = {"sac": 10**9, "moe-sac": 2 * 10**9}
    one = {"cores": [0], "matmul_gflops": 40.0, "load_average_1min": [0.0],
           "steps_per_s": {"sac": 12.0, "moe-sac": 6.0, "sb3-sac": 10.0}, "ratio_to_sb3": {"sac": 1.2, "moe-sac": 0.6},
           "fraction_of_matmul_peak": {"sac": 0.3, "moe-sac": 0.3},
           "target_fraction_of_matmul_peak": _target_fractions(flops, 10.0, 40.0, ("sac", "moe-sac"))}
    assert one["target_fraction_of_matmul_peak"] == pytest.approx({"sac": 0.5, "moe-sac": 0.75})
    together = {
        "runs": 3,
        "cores": [0, 1],
        "threads_per_run": 1,
        "per_run_steps_per_s": {"sac": 8.0, "moe-sac": 4.0, "sb3-sac": 20 / 3},
        "total_steps_per_s": {"sac": 24.0, "moe-sac": 12.0, "sb3-sac": 20.0},
        "ratio_to_sb3": {"sac": 1.2, "moe-sac": 0.6},
    }
    _add_together_shares(together, one, flops)
    assert together["matmul_gflops"] == 80.0  # three one-thread runs keep both cores busy
    assert together["fraction_of_matmul_peak"] == pytest.approx({"sac": 24 / 80, "moe-sac": 12 * 2 / 80})
    assert together["target_fraction_of_matmul_peak"] == pytest.approx({"sac": 0.5, "moe-sac": 0.75})
    result = {
        "machine": "m",
        "torch": "t",
        "obs_dim": 1,
        "act_dim": 1,
        "episodes": 1,
        "repeats": 1,
        "flops_per_update": flops,
        "by_threads": {"1": one},
        "together": together,
    }
    lines = report(result).splitlines()
    # one thread, and three runs on two cores
    assert lines.count("  target sac x2 SB3 would need 50% of the matmul peak with these FLOPs") == 2
    assert lines.count("  target moe-sac x1.5 SB3 would need 75% of the matmul peak with these FLOPs") == 2
    # 24 x 1 / 80
    assert any(line.startswith("  sac ") and "(24.0 in all)" in line and "30% of that peak" in line for line in lines)
    # one run alone keeps one core busy, so its peak is the one-thread peak: 24 x 1 / 40 = 60 %
    together["runs"] = 1
    _add_together_shares(together, one, flops)
    assert together["matmul_gflops"] == 40.0
    assert any(line.startswith("  sac ") and "60% of that peak" in line for line in report(result).splitlines())


@pytest.mark.parametrize("algo", ["sac", "moe-sac"])
def test_update_flops_equal_the_count_by_hand(algo: str) -> None:
    """Matmul FLOPs of one update against the multiply-adds per state derived by hand
    (docs/agents.md): the target, the critic step and the actor step; MoE-SAC's actor evaluates only
    the K kept experts of each state."""
    from uavma.bench.train import update_flops

    o, a, h, batch = 9, 3, 16, 32
    hp = {"batch_size": batch, "critic_hidden": [h, h]}
    critic = (o + a) * h + h * h + h  # one of the twin critics
    critic_late = h * h + h  # the layers whose input gradients the critic step needs
    if algo == "sac":
        hp["actor_hidden"] = [h, h]
        actor = o * h + h * h + h * 2 * a
        actor_late = h * h + h * 2 * a
    else:
        experts, k = 5, 2
        hp.update(num_experts=experts, top_k=k, expert_hidden=h)
        actor = (o * h + h * experts) + k * (o * h + h * 2 * a)  # router + the kept experts
        actor_late = h * experts + k * h * 2 * a
    target = actor + 2 * critic
    critic_step = 2 * critic * 2 + 2 * critic_late  # forward and weight gradients, input gradients of layers >= 2
    # fwd, critics fwd and input grads, actor weight and input grads
    actor_step = actor + 2 * critic + 2 * critic + actor + actor_late
    assert update_flops(algo, o, a, hp) == 2 * batch * (target + critic_step + actor_step)
