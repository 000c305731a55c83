"""``uavma sweep``: a grid over config keys × methods × seeds, locally or on Ray."""

from __future__ import annotations

from pathlib import Path

import click

from uavma.cli.common import config_option, load_config, parse_methods, set_option, with_backend

__all__ = ["COMMANDS"]


@click.command()
@click.option(
    "--grid",
    "grid_items",
    multiple=True,
    required=True,
    metavar="KEY=V1,V2,...",
    help="A swept config key and its values (repeatable); a..b is an integer range, e.g. radio.antennas=2..8.",
)
@click.option(
    "--methods", default="MoE-SAC", show_default=True, help="Comma-separated methods, e.g. MoE-SAC,SAC,Planner,Random."
)
@click.option("--seeds", type=click.IntRange(min=1), default=1, show_default=True)
@click.option(
    "--episodes", type=click.IntRange(min=1), default=200, show_default=True, help="Training episodes per run."
)
@click.option(
    "--planner-restarts", type=click.IntRange(min=1), default=None, help="Restarts of the Planner (default: its own)."
)
@config_option
@set_option
@click.option("--jobs", type=click.IntRange(min=1), default=None, help="Runs at a time (default: one per core).")
@with_backend
@click.option("--out", type=click.Path(file_okay=False, path_type=Path), required=True)
def sweep(
    grid_items: tuple[str, ...],
    methods: str,
    seeds: int,
    episodes: int,
    planner_restarts: int | None,
    config_path: Path | None,
    overrides: tuple[str, ...],
    jobs: int | None,
    backend: str,
    address: str | None,
    out: Path,
) -> None:
    """Run every grid point × method × seed (reusing finished ones) and plot each metric against the swept keys."""
    from uavma.experiments.sweep import parse_grid
    from uavma.experiments.sweep import sweep as run

    base = load_config(config_path, overrides)
    grid = parse_grid(grid_items)
    chosen = parse_methods(methods)
    path = run(
        out,
        grid,
        chosen,
        seeds=seeds,
        episodes=episodes,
        base=base,
        jobs=jobs,
        backend=backend,
        address=address,
        planner_restarts=planner_restarts,
    )
    click.echo(f"wrote {path / 'sweep.csv'} and plots in {path}")


COMMANDS = [sweep]
