"""``uavma reproduce``: the paper's whole evaluation in one command."""

from __future__ import annotations

from pathlib import Path

import click

from uavma.cli.common import experiment_options, load_config, parse_methods

__all__ = ["COMMANDS"]


@click.command()
@experiment_options(
    quick="Every method, 1 seed, 125 episodes (default; about 14 min on 2 cores of an AMD EPYC).",
    full="The paper's budget: 3 seeds, 1000 episodes per run.",
    seeds="Seeds per method (default: 1 quick, 3 full).",
    episodes="Training episodes per run (default: 125 quick, 1000 full).",
    own=[click.option("--methods", default=None,
                      help="Comma-separated subset, e.g. MoE-SAC,SAC,Random (default: all)."),
         click.option("--layers", default="paper,path", show_default=True,
                      help="Action layers (action.layer: paper, feasible, solved, path) to train and evaluate every "
                      "method under (FT has no action under path).")],
    jobs="Parallel training processes (default: one per core; torch threads are split between them).",
    out="Output folder; re-running reuses finished runs and resumes interrupted ones.",
)
def reproduce(mode: str, seeds: int | None, episodes: int | None, jobs: int | None, methods: str | None, layers: str,
              backend: str, address: str | None, config_path: Path | None, overrides: tuple[str, ...],
              out: Path) -> None:
    """Train every method, evaluate the final policies, and write figures, tables and report.md into --out."""
    from uavma.experiments.reproduce import reproduce as run

    config = load_config(config_path, overrides)
    chosen = parse_methods(methods) if methods else None
    chosen_layers = tuple(layer.strip() for layer in layers.split(",") if layer.strip())
    path = run(out, mode=mode, seeds=seeds, episodes=episodes, jobs=jobs, config=config, methods=chosen,
               layers=chosen_layers, backend=backend, address=address)
    click.echo(f"report: {path / 'report.md'}")
    click.echo((path / "results.md").read_text().rstrip())


COMMANDS = [reproduce]
