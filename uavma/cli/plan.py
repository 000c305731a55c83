"""``uavma plan``: the model-based reference optimizer (method ``Planner``; see docs/planner.md)."""

from __future__ import annotations

from pathlib import Path

import click

from uavma.cli import UserError
from uavma.cli.common import config_option, load_config, print_metrics, set_option, variant_option

__all__ = ["COMMANDS"]


@click.command()
@config_option
@set_option
@variant_option
@click.option("--restarts", type=click.IntRange(min=1), default=8, show_default=True,
              help="Number of restarts (restart 0 starts from the straight line).")
@click.option("--iterations", type=click.IntRange(min=1), default=None,
              help="Objective+gradient evaluations per restart  [default: 500].")
@click.option("--seed", type=int, default=0, show_default=True, help="Seed of the random restarts.")
@click.option("--threads", type=click.IntRange(min=1), default=1, show_default=True,
              help="torch.set_num_threads during the optimization (per worker).")
@click.option("--workers", type=click.IntRange(min=1), default=1, show_default=True,
              help="Processes that share the restarts (same plan, less time on more cores).")
@click.option("--out", type=click.Path(file_okay=False, path_type=Path), required=True,
              help="Output folder (finished restarts are reused from it).")
def plan(config_path: Path | None, overrides: tuple[str, ...], variant: str, restarts: int, iterations: int | None,
         seed: int, threads: int, workers: int, out: Path) -> int:
    """Optimize the velocities and antenna positions of all slots at once, each slot's precoders
    solved (uavma.solve_beams), with gradients through the environment's own physics, and save
    plan.npz, metrics.json, trajectory.csv, config.yaml.

    Exit code 0 when the plan is feasible (every slot covert, inside the area, arrived), 1 when it
    is not (the best plan is still saved, with feasible: false). Re-running the same command
    reuses the restarts already finished in OUT.
    """
    from uavma.planner import CheckpointMismatch, save_plan
    from uavma.planner import plan as run_planner

    config = load_config(config_path, overrides)
    if out.exists() and not out.is_dir():
        raise UserError(f"--out: {str(out)!r} exists and is not a folder")
    from uavma._io import folder_lock

    with folder_lock(out):  # one writer per plan folder, through the save
        try:
            result = run_planner(config, variant=variant, restarts=restarts, iterations=iterations, seed=seed,
                                 threads=threads, workers=workers, progress=True, out_dir=out)
        except CheckpointMismatch as exc:
            raise UserError(str(exc)) from None
        save_plan(result, out)
    summary = result.mission.summary()
    summary.update({"wall_s": result.wall_s, "threads": result.threads, "workers": result.workers,
                    "restarts": len(result.restarts), "best_restart": result.best_restart})
    print_metrics(summary)
    click.echo(f"saved plan.npz, metrics.json, trajectory.csv and config.yaml to {out}")
    if not result.mission.plan.feasible:
        click.echo("uavma: plan infeasible: " + "; ".join(result.mission.plan.violated_constraints()), err=True)
        return 1
    return 0


COMMANDS = [plan]
