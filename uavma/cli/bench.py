"""``uavma bench``: speed benchmarks (results printed, never asserted in tests)."""

from __future__ import annotations

import json
from pathlib import Path

import click

__all__ = ["COMMANDS", "bench"]


@click.group()
def bench() -> None:
    """Speed benchmarks; each names its thread count."""


@bench.command("env")
@click.option("--steps", type=click.IntRange(min=100), default=20000, show_default=True)
@click.option("--batch", type=click.IntRange(min=1), default=100_000, show_default=True)
@click.option("--num-envs", type=click.IntRange(min=1), default=256, show_default=True,
              help="Missions per call of the vector environment.")
@click.option("--json", "as_json", is_flag=True, help="Print the raw numbers as JSON.")
def bench_env_cmd(steps: int, batch: int, num_envs: int, as_json: bool) -> None:
    """Environment steps/s (one core): single, vector (K per call) vs SB3's DummyVecEnv, and batched physics."""
    from uavma.bench.env import bench_env, report

    result = bench_env(steps=steps, batch=batch, num_envs=num_envs)
    click.echo(json.dumps(result, indent=2) if as_json else report(result))


@bench.command("train")
@click.option("--algos", default="sac,moe-sac", show_default=True,
              help="Comma-separated agents to time (any of moe-sac,sac,td3,ddpg).")
@click.option("--threads", "threads_", default="1,2", show_default=True, help="Comma-separated torch thread counts.")
@click.option("--episodes", type=click.IntRange(min=1), default=20, show_default=True,
              help="Timed training episodes (40 steps each) after the warm-up.")
@click.option("--repeats", type=click.IntRange(min=1), default=1, show_default=True,
              help="Alternating rounds; the median is reported.")
@click.option("--sb3/--no-sb3", default=True, show_default=True,
              help="Also time Stable-Baselines3's SAC (the [bench] extra).")
@click.option("--together", type=click.IntRange(min=0), default=3, show_default=True,
              help="Also time this many seeds per agent training at once, one thread each (0: skip).")
@click.option("--json", "as_json", is_flag=True, help="Print the raw numbers as JSON.")
def bench_train_cmd(algos: str, threads_: str, episodes: int, repeats: int, sb3: bool, together: int,
                    as_json: bool) -> None:
    """Training steps/s of SAC and MoE-SAC vs Stable-Baselines3's SAC on uavma/CovertWPT-v0."""
    names, counts = _train_args(algos, threads_)
    from uavma.bench.train import bench_train, report

    result = bench_train(names, counts, episodes, repeats, sb3, together=together)
    click.echo(json.dumps(result, indent=2) if as_json else report(result))


def _train_args(algos: str, threads_: str) -> tuple[tuple[str, ...], tuple[int, ...]]:
    """The checked ``--algos`` and ``--threads`` of ``bench train``/``bench all``."""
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
    return names, counts


def _planner_seeds(seeds: str, option: str = "--seeds") -> tuple[int, ...]:
    from uavma.cli import UserError

    try:
        out = tuple(int(s) for s in seeds.split(","))
    except ValueError:
        raise UserError(f"{option}: expected comma-separated integers, got {seeds!r}") from None
    if not out or any(s < 0 for s in out):
        raise UserError(f"{option}: every seed must be >= 0, got {seeds!r}")
    return out


@bench.command("planner")
@click.option("--method", type=click.Choice(["global", "local"]), default="global", show_default=True,
              help="global: one plan from a cold start (no random part); local: one plan per seed.")
@click.option("--grid", type=click.FloatRange(min=0, min_open=True), default=2.5, show_default=True,
              help="Grid spacing of the global method, m.")
@click.option("--seeds", default="0,1,2", show_default=True, help="Comma-separated seeds, one plan each (local).")
@click.option("--restarts", type=click.IntRange(min=1), default=8, show_default=True)
@click.option("--iterations", type=click.IntRange(min=1), default=None,
              help="Evaluations per restart (default: the Planner's).")
@click.option("--workers", type=click.IntRange(min=1), default=2, show_default=True,
              help="Processes sharing the restarts.")
@click.option("--threads", type=click.IntRange(min=1), default=1, show_default=True, help="Torch threads per worker.")
@click.option("--json", "as_json", is_flag=True, help="Print the raw numbers as JSON.")
def bench_planner_cmd(method: str, grid: float, seeds: str, restarts: int, iterations: int | None, workers: int,
                      threads: int, as_json: bool) -> None:
    """Seconds per plan of the Planner on the preset, and the objective it reaches."""
    from uavma.bench.planner import bench_planner, report

    result = bench_planner(_planner_seeds(seeds), restarts, iterations, threads, workers, method, grid)
    click.echo(json.dumps(result, indent=2) if as_json else report(result))


@bench.command("all")
@click.option("--steps", type=click.IntRange(min=100), default=20000, show_default=True,
              help="bench env: single-environment steps.")
@click.option("--batch", type=click.IntRange(min=1), default=100_000, show_default=True,
              help="bench env: slots of the batched physics.")
@click.option("--num-envs", type=click.IntRange(min=1), default=256, show_default=True,
              help="bench env: missions per call of the vector environment.")
@click.option("--algos", default="sac,moe-sac", show_default=True, help="bench train: agents to time.")
@click.option("--threads", "threads_", default="1,2", show_default=True, help="bench train: torch thread counts.")
@click.option("--episodes", type=click.IntRange(min=1), default=20, show_default=True,
              help="bench train: timed episodes.")
@click.option("--repeats", type=click.IntRange(min=1), default=1, show_default=True,
              help="bench train: alternating rounds.")
@click.option("--sb3/--no-sb3", default=True, show_default=True, help="bench train: also time Stable-Baselines3's SAC.")
@click.option("--together", type=click.IntRange(min=0), default=3, show_default=True,
              help="bench train: seeds per agent training at once (0: skip).")
@click.option("--planner-method", type=click.Choice(["global", "local"]), default="global", show_default=True,
              help="bench planner: the method.")
@click.option("--planner-seeds", default="0,1,2", show_default=True, help="bench planner: seeds (local).")
@click.option("--planner-restarts", type=click.IntRange(min=1), default=8, show_default=True)
@click.option("--planner-iterations", type=click.IntRange(min=1), default=None)
@click.option("--out", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="Also write the report (Markdown) and FILE.json here, atomically.")
def bench_all_cmd(steps: int, batch: int, num_envs: int, algos: str, threads_: str, episodes: int, repeats: int,
                  sb3: bool, together: int, planner_method: str, planner_seeds: str, planner_restarts: int,
                  planner_iterations: int | None, out: Path | None) -> None:
    """Every benchmark in one run, side by side: environment (single, vector, batched physics),
    training vs SB3's SAC, and the Planner; each section names its threads."""
    from uavma._io import atomic_write_json, atomic_write_text
    from uavma.bench import env as env_bench
    from uavma.bench import planner as planner_bench
    from uavma.bench import train as train_bench

    names, counts = _train_args(algos, threads_)
    seeds = _planner_seeds(planner_seeds, "--planner-seeds")
    results = {"env": env_bench.bench_env(steps=steps, batch=batch, num_envs=num_envs),
               "train": train_bench.bench_train(names, counts, episodes, repeats, sb3, together=together),
               "planner": planner_bench.bench_planner(seeds, planner_restarts, planner_iterations, threads=1,
                                                      workers=max(counts), method=planner_method)}
    text = "\n\n".join([
        f"## Environment and physics (`uavma bench env`)\n\n```text\n{env_bench.report(results['env'])}\n```",
        f"## Training (`uavma bench train`)\n\n```text\n{train_bench.report(results['train'])}\n```",
        f"## Planner (`uavma bench planner`)\n\n{planner_bench.report(results['planner'])}",
    ])
    click.echo(text)
    if out is not None:
        atomic_write_text(out, text + "\n")
        atomic_write_json(out.with_suffix(".json"), results)


COMMANDS = [bench]

