"""``uavma generalize``: train on random layouts, evaluate on held-out ones against the Planner."""

from __future__ import annotations

from pathlib import Path

import click

from uavma.cli.common import experiment_options, load_config

__all__ = ["COMMANDS"]


@click.command()
@experiment_options(
    quick="150 episodes per policy, the global Planner on each layout (default).",
    full="1000 episodes per policy, the global Planner on each layout.",
    seeds="Training seeds per policy (default 1).",
    episodes="Training episodes per policy.",
    own=[click.option("--layouts", type=click.IntRange(min=1, max=100), default=None,
                      help="How many of the held-out layouts to evaluate on (default 20)."),
         click.option("--planner-restarts", type=click.IntRange(min=1), default=None,
                      help="Planner restarts per layout.")],
    jobs="Parallel processes (default: one per core).",
    out="Output folder; re-running reuses finished work and resumes interrupted runs.",
)
def generalize(mode: str, seeds: int | None, episodes: int | None, layouts: int | None, planner_restarts: int | None,
               jobs: int | None, backend: str, address: str | None, config_path: Path | None,
               overrides: tuple[str, ...], out: Path) -> None:
    """Train MoE-SAC, SAC and FT on random layouts (and MoE-SAC on the config's own layout), all under
    the solved action layer (or feasible, with --set action.layer=feasible); evaluate every final policy, FT and Random
    on the held-out layouts
    against the Planner run on each; write layouts.csv, summary.{csv,md}, report.md and figures."""
    from uavma.experiments.generalize import generalize as run

    config = load_config(config_path, overrides)
    path = run(out, mode=mode, config=config, seeds=seeds, episodes=episodes, layouts=layouts, jobs=jobs,
               planner_restarts=planner_restarts, backend=backend,
               address=address)
    click.echo(f"report: {path / 'report.md'}")
    click.echo((path / "summary.md").read_text().rstrip())


COMMANDS = [generalize]
