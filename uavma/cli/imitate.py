"""``uavma imitate``: behaviour cloning, DAgger and the slot model of "Learned g + DP" from the global
Planner's experts (docs/generalization.md)."""

from __future__ import annotations

from pathlib import Path

import click

from uavma.cli.common import config_option, load_config, set_option, with_backend

__all__ = ["COMMANDS"]


@click.command()
@config_option
@set_option
@click.option("--layouts", type=click.IntRange(min=1), default=200, show_default=True,
              help="Random training layouts in the experts' dataset (never a held-out one).")
@click.option("--grid", type=click.FloatRange(min=0, min_open=True), default=5.0, show_default=True,
              help="Grid spacing of the experts' dynamic program, m.")
@click.option("--rounds", type=click.IntRange(min=0), default=4, show_default=True,
              help="DAgger rounds after behaviour cloning.")
@click.option("--steps", type=click.IntRange(min=1), default=3000, show_default=True,
              help="Gradient steps of the fit per round.")
@click.option("--slot-model-steps", type=click.IntRange(min=1), default=20000, show_default=True,
              help="Gradient steps of the slot model's fit.")
@click.option("--seed", type=int, default=0, show_default=True, help="Seed of the network's initialization.")
@click.option("--workers", type=click.IntRange(min=1), default=1, show_default=True,
              help="Processes that compute the dataset's tables, or CPUs of a local Ray instance (and torch "
              "threads of the fit).")
@with_backend
@click.option("--out", type=click.Path(file_okay=False, path_type=Path), required=True,
              help="Output folder: expert_data/ (reused, extended by a larger --layouts) and "
              "runs/{bc,dagger,learned_g_dp}/seed<k>.")
def imitate(config_path: Path | None, overrides: tuple[str, ...], layouts: int, grid: float, rounds: int, steps: int,
            slot_model_steps: int, seed: int, workers: int, backend: str, address: str | None,
            out: Path) -> None:
    """Compute the experts' dataset of random training layouts (each one's slot table on the grid,
    cached), then fit behaviour cloning (round 0) and DAgger (the later rounds) under the path layer,
    and the slot model whose program is "Learned g + DP".  Interrupted, the same command resumes:
    finished layouts, rounds and fits are reused. With --backend ray each missing layout's table is
    one Ray task (on the cluster at --address): the same dataset."""
    from uavma._procs import torch_threads
    from uavma.experiments.generalize import MODEL_POLICY
    from uavma.imitation import ImitationHP, SlotModelHP, expert_data, fit_slot_model
    from uavma.imitation import imitate as run
    from uavma.reporting.folders import GeneralizationFolder

    config = load_config(config_path, overrides)
    data = expert_data(config, layouts, out / "expert_data", grid=grid, workers=workers, backend=backend,
                       address=address)
    with torch_threads(workers):
        runs = run(data, out / "runs", ImitationHP(rounds=rounds, steps=steps), seed=seed)
        runs["learned_g_dp"] = fit_slot_model(data, GeneralizationFolder(out).run_dir(MODEL_POLICY, seed),
                                              SlotModelHP(steps=slot_model_steps), seed=seed)
    for name, path in runs.items():
        click.echo(f"{name}: {path}")


COMMANDS = [imitate]
