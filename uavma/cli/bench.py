"""``uavma bench``: speed benchmarks (results printed, never asserted in tests)."""

from __future__ import annotations

import json

import click

__all__ = ["COMMANDS", "bench"]


@click.group()
def bench() -> None:
    """Speed benchmarks; each names its thread count."""


@bench.command("env")
@click.option("--steps", type=click.IntRange(min=100), default=20000, show_default=True)
@click.option("--batch", type=click.IntRange(min=1), default=100_000, show_default=True)
@click.option("--num-envs", type=click.IntRange(min=1), default=256, show_default=True, help="Missions per call of the vector environment.")
@click.option("--json", "as_json", is_flag=True, help="Print the raw numbers as JSON.")
def bench_env_cmd(steps: int, batch: int, num_envs: int, as_json: bool) -> None:
    """Environment steps/s (one core): single, vector (K per call) vs SB3's DummyVecEnv, and batched physics."""
    from uavma.bench.env import bench_env, report

    result = bench_env(steps=steps, batch=batch, num_envs=num_envs)
    click.echo(json.dumps(result, indent=2) if as_json else report(result))


@bench.command("train")
@click.option("--algos", default="sac,moe-sac", show_default=True, help="Comma-separated agents to time (any of moe-sac,sac,td3,ddpg).")
@click.option("--threads", "threads_", default="1,2", show_default=True, help="Comma-separated torch thread counts.")
@click.option("--episodes", type=click.IntRange(min=1), default=20, show_default=True, help="Timed training episodes (40 steps each) after the warm-up.")
@click.option("--repeats", type=click.IntRange(min=1), default=1, show_default=True, help="Alternating rounds; the median is reported.")
@click.option("--sb3/--no-sb3", default=True, show_default=True, help="Also time Stable-Baselines3's SAC (the [bench] extra).")
@click.option("--json", "as_json", is_flag=True, help="Print the raw numbers as JSON.")
def bench_train_cmd(algos: str, threads_: str, episodes: int, repeats: int, sb3: bool, as_json: bool) -> None:
    """Training steps/s of SAC and MoE-SAC vs Stable-Baselines3's SAC on uavma/CovertWPT-v0."""
    from uavma.agents import ALGORITHMS
    from uavma.cli import UserError

    names = tuple(a.strip() for a in algos.split(",") if a.strip())
    bad = [a for a in names if a not in ALGORITHMS or a == "random"]
    if bad or not names:
        raise UserError(f"--algos: unknown or untimed {', '.join(bad) or '(none)'}; allowed: moe-sac, sac, td3, ddpg")
    try:
        counts = tuple(int(t) for t in threads_.split(","))
    except ValueError:
        raise UserError(f"--threads: expected comma-separated integers, got {threads_!r}") from None
    if any(t < 1 for t in counts):
        raise UserError(f"--threads: every count must be >= 1, got {threads_!r}")
    from uavma.bench.train import bench_train, report

    result = bench_train(names, counts, episodes, repeats, sb3)
    click.echo(json.dumps(result, indent=2) if as_json else report(result))


COMMANDS = [bench]

