"""``uavma bench``: speed benchmarks (results printed, never asserted in tests)."""

from __future__ import annotations

import importlib
import json

import click

__all__ = ["COMMANDS", "bench"]


@click.group()
def bench() -> None:
    """Speed benchmarks; each names its thread count."""


@bench.command("env")
@click.option("--steps", type=click.IntRange(min=100), default=20000, show_default=True)
@click.option("--batch", type=click.IntRange(min=1), default=100_000, show_default=True)
@click.option("--json", "as_json", is_flag=True, help="Print the raw numbers as JSON.")
def bench_env_cmd(steps: int, batch: int, as_json: bool) -> None:
    """Environment steps/s (one core) and batched slot evaluations/s of the physics."""
    from uavma.benchmarks.env import bench_env, report

    result = bench_env(steps=steps, batch=batch)
    click.echo(json.dumps(result, indent=2) if as_json else report(result))


# further benchmarks (e.g. `bench train`) register themselves from uavma.benchmarks.<name>.COMMAND
for _name in ("train",):
    try:
        _mod = importlib.import_module(f"uavma.benchmarks.{_name}")
    except ModuleNotFoundError as _exc:
        if _exc.name != f"uavma.benchmarks.{_name}":
            raise
        continue
    bench.add_command(_mod.COMMAND)

COMMANDS = [bench]
