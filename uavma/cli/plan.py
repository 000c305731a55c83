"""``uavma plan``: the model-based reference optimizer (method ``Planner``; see docs/planner.md)."""

from __future__ import annotations

from pathlib import Path

import click

from uavma.cli import UserError
from uavma.cli.common import config_option, load_config, print_metrics, set_option, variant_option, with_backend

__all__ = ["COMMANDS"]


@click.command()
@config_option
@set_option
@variant_option
@click.option("--method", type=click.Choice(["global", "local"]), default="global", show_default=True,
              help="global: the dynamic program over a position grid, each cell's slot solved (uavma.solve_slot), "
              "then the local method from its plan; local: restarts of the gradient method alone.")
@click.option("--grid", type=click.FloatRange(min=0, min_open=True), default=2.5, show_default=True,
              help="Grid spacing of the global method, m (its table of solved slots is kept in OUT and reused by "
              "a rerun and by a grid of half the spacing).")
@click.option("--restarts", type=click.IntRange(min=1), default=8, show_default=True,
              help="Restarts of the local method (restart 0 starts from the straight line; global: one, from the "
              "program's plan).")
@click.option("--iterations", type=click.IntRange(min=1), default=None,
              help="Objective+gradient evaluations per restart of the local method  [default: 500].")
@click.option("--seed", type=int, default=0, show_default=True, help="Seed of the random restarts.")
@click.option("--threads", type=click.IntRange(min=1), default=1, show_default=True,
              help="torch.set_num_threads during the optimization (per worker).")
@click.option("--workers", type=click.IntRange(min=1), default=1, show_default=True,
              help="Processes that share the slot table (global) or the restarts (local): the same plan, less "
              "time on more cores.")
@with_backend
@click.option("--out", type=click.Path(file_okay=False, path_type=Path), required=True,
              help="Output folder (a finished table and finished restarts are reused from it).")
def plan(config_path: Path | None, overrides: tuple[str, ...], variant: str, method: str, grid: float, restarts: int,
         iterations: int | None, seed: int, threads: int, workers: int, backend: str, address: str | None,
         out: Path) -> int:
    """The Planner: the best plan of the mission the model finds, saved as plan.npz, metrics.json,
    trajectory.csv, config.yaml.

    By default (--method global) the mission is a shortest path over positions: a dynamic program on
    a grid of --grid metres, with each cell's antennas and precoders solved (uavma.solve_slot; FAP: the
    beams at the λ/2 ULA; FT: the straight line), then the local method started from its plan; the
    better of the two. --method local runs the gradient method's restarts alone (velocities and
    antennas of all slots at once, each slot's precoders solved).

    Exit code 0 when the plan is feasible (every slot covert, inside the area, arrived), 1 when it
    is not (the best plan is still saved, with feasible: false). Re-running the same command
    reuses what is finished in OUT. With --backend ray the global method's table is solved in Ray
    tasks (--workers CPUs of a local instance, or the cluster at --address), the same table.
    """
    from uavma.planner import CheckpointMismatch, TableMismatch, save_plan
    from uavma.planner import plan as run_planner

    config = load_config(config_path, overrides)
    if backend != "local" and method == "local":
        raise UserError("--backend ray: only the global method's slot table runs on Ray; the local method's "
                        "restarts run in local processes (--backend local)")
    if out.exists() and not out.is_dir():
        raise UserError(f"--out: {str(out)!r} exists and is not a folder")
    from uavma._io import folder_lock

    with folder_lock(out):  # one writer per plan folder, through the save
        try:
            result = run_planner(config, variant=variant, method=method, grid=grid, restarts=restarts,
                                 iterations=iterations, seed=seed, threads=threads, workers=workers, progress=True,
                                 out_dir=out, backend=backend, address=address)
        except (CheckpointMismatch, TableMismatch) as exc:
            raise UserError(str(exc)) from None
        except ValueError as exc:
            if str(exc).startswith("grid:"):
                raise UserError("--" + str(exc)) from None
            raise
        save_plan(result, out)
    summary = result.mission.summary()
    summary.update({"wall_s": result.wall_s, "threads": result.threads, "workers": result.workers,
                    "method": result.method})
    if result.program is not None:
        summary.update({f"program_{k}": v for k, v in result.program.items() if not isinstance(v, dict)})
    else:
        summary.update({"restarts": len(result.restarts), "best_restart": result.best_restart})
    print_metrics(summary)
    click.echo(f"saved plan.npz, metrics.json, trajectory.csv and config.yaml to {out}")
    if not result.mission.plan.feasible:
        click.echo("uavma: plan infeasible: " + "; ".join(result.mission.plan.violated_constraints()), err=True)
        return 1
    return 0


COMMANDS = [plan]
