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
                      help="Planner restarts per layout."),
         click.option("--imitation-layouts", type=click.IntRange(min=1), default=None,
                      help="Training layouts of the experts' dataset for BC, DAgger and Learned g + DP under path "
                      "(default 40 quick, 1000 full)."),
         click.option("--slot-model-steps", type=click.IntRange(min=1), default=None,
                      help="Gradient steps of the slot model of 'Learned g + DP' (default 4000 quick, 100000 full)."),
         click.option("--program-grid", type=float, default=None,
                      help="Grid (m) of the program of 'Learned g + DP' at decision time (default 5 quick, "
                      "2.5 full).")],
    jobs="Parallel processes (default: one per core).",
    out="Output folder; re-running reuses finished work and resumes interrupted runs.",
)
def generalize(mode: str, seeds: int | None, episodes: int | None, layouts: int | None, planner_restarts: int | None,
               imitation_layouts: int | None, slot_model_steps: int | None, program_grid: float | None,
               jobs: int | None, backend: str,
               address: str | None,
               config_path: Path | None, overrides: tuple[str, ...], out: Path) -> None:
    """Train MoE-SAC and SAC on random layouts (and MoE-SAC on the config's own layout) under the path
    action layer, BC and DAgger from the global Planner's experts of random training layouts, and the
    program over a slot model fitted to their slot tables (Learned g + DP); fly
    the straight line; evaluate every final policy and Random on the held-out layouts against the global
    Planner on each.  With --set action.layer=solved or feasible: that layer, with FT in place of the
    straight line and the learners from the optimum.  Writes layouts.csv, summary.{csv,md}, report.md
    and figures."""
    from uavma.experiments.generalize import generalize as run

    config = load_config(config_path, overrides)
    path = run(out, mode=mode, config=config, seeds=seeds, episodes=episodes, layouts=layouts, jobs=jobs,
               planner_restarts=planner_restarts, backend=backend, address=address,
               imitation_layouts=imitation_layouts, slot_model_steps=slot_model_steps, program_grid=program_grid)
    click.echo(f"report: {path / 'report.md'}")
    click.echo((path / "summary.md").read_text().rstrip())


COMMANDS = [generalize]
