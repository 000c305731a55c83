"""``uavma train``: train an agent on an environment variant, or resume an interrupted run."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import click

from uavma.algorithms import ALGORITHMS
from uavma.cli import UserError
from uavma.cli.common import config_option, load_config, set_option, variant_option

__all__ = ["COMMANDS"]



@click.command()
@click.option("--algo", type=click.Choice(ALGORITHMS), default=None, help="Agent to train (required unless --resume).")
@variant_option
@click.option("--episodes", type=click.IntRange(min=1), default=None,
              help="Episodes of the run [default: 1000; on --resume: the run's].")
@click.option("--seed", type=int, default=0, show_default=True, help="Fixes every random draw of the run.")
@config_option
@set_option
@click.option("--out", type=click.Path(file_okay=False, path_type=Path), default=None, help="Run directory to create.")
@click.option("--resume", "resume_dir", type=click.Path(file_okay=False, path_type=Path), default=None,
              help="Continue the run in this directory from its last checkpoint (a finished run is left alone unless "
              "--episodes is larger).")
@click.option("--hp", "hp_items", multiple=True, metavar="KEY=VALUE",
              help="Override an agent hyperparameter, e.g. --hp aux_coef=0.5 (repeatable; VALUE is YAML).")
@click.option("--threads", type=click.IntRange(min=1), default=1, show_default=True,
              help="torch threads (one per free core; more than free cores is much slower).")
@click.option("--checkpoint-every", type=click.IntRange(min=1), default=25, show_default=True,
              help="Episodes between checkpoints.")
@click.option("--progress/--no-progress", default=True, show_default=True, help="Show the progress bar.")
@click.option("--env-id", default="uavma/CovertWPT-v0", show_default=True, hidden=True,
              help="Gymnasium id to train on instead (e.g. Pendulum-v1, for checks).")
def train(algo: str | None, variant: str, episodes: int | None, seed: int, config_path: Path | None,
          overrides: tuple[str, ...], out: Path | None, resume_dir: Path | None, hp_items: tuple[str, ...],
          threads: int, checkpoint_every: int, progress: bool, env_id: str) -> None:
    """Train --algo on --variant for --episodes into --out (config.yaml, run.json, progress.csv,
    checkpoints/last.pt, policy.pt); or continue a run with --resume DIR.

    Ctrl-C (or kill) stops a run; --resume continues it from its last checkpoint.
    """
    from uavma.training import DEFAULT_EPISODES, RunDir, TrainArgs, run_status
    from uavma.training import train as train_run

    ctx = click.get_current_context()
    hp = _parse_hp(hp_items)
    if resume_dir is not None:
        if out is not None and out.resolve() != resume_dir.resolve():
            raise UserError("--out and --resume name different directories; give only --resume DIR")
        out = resume_dir
        if run_status(out) == "missing":
            raise UserError(f"--resume: {str(out)!r} holds no run (no run.json); start one with --algo ... --out DIR")
        meta = RunDir(out).read_meta()
        given = {"algo": algo, "variant": variant, "seed": seed, "env_id": env_id}
        explicit = {name: value for name, value in given.items() if value is not None and (
            name == "algo" or ctx.get_parameter_source(name) == click.core.ParameterSource.COMMANDLINE)}
        asked = TrainArgs(**{**{k: meta[k] for k in given}, **explicit})  # the run's arguments, as given here
        if (differs := asked.mismatch(meta, tuple(explicit))) is not None:
            name, stored, value = differs
            raise UserError(f"--{name.replace('_', '-')}: the run in {str(out)!r} has {stored!r}, got {value!r}")
        if config_path is not None or overrides:
            raise UserError("--config/--set: a resumed run keeps its own config.yaml")
        algo, variant, seed, env_id = meta["algo"], meta["variant"], meta["seed"], meta["env_id"]
        episodes = episodes if episodes is not None else meta["episodes"]
        config = None
    else:
        if algo is None or out is None:
            raise UserError("give --algo and --out to start a run, or --resume DIR to continue one")
        episodes = episodes if episodes is not None else DEFAULT_EPISODES
        config = load_config(config_path, overrides)
    try:
        path = train_run(algo, out, variant=variant, episodes=episodes, seed=seed, config=config, env_id=env_id,
                         resume=resume_dir is not None, threads=threads, progress=progress, hp=hp,
                         checkpoint_every=checkpoint_every)
    except KeyboardInterrupt:
        done = RunDir(out).read_meta().get("episodes_done", 0) if run_status(out) != "missing" else 0
        click.echo(f"\ninterrupted; last checkpoint after episode {done}. Continue with: uavma train --resume {out}",
                   err=True)
        raise
    _summary(path)


def _parse_hp(items: tuple[str, ...]) -> dict[str, Any] | None:
    from uavma.model.config import parse_assignments

    return parse_assignments(items, "--hp") if items else None


def _summary(path: Path) -> None:
    import csv
    import math

    from uavma.training import RunDir

    meta = RunDir(path).read_meta()
    with open(RunDir(path).progress, encoding="utf-8") as fh:
        rows = list(csv.DictReader(fh))
    last = rows[-10:]

    def mean(key: str) -> float:
        values = [float(r[key]) for r in last if r.get(key) not in (None, "")]
        return sum(values) / len(values) if values else math.nan

    click.echo(f"{meta['algo']} {meta['variant']} seed {meta['seed']}: {meta['episodes_done']} episodes, "
               f"{meta['steps']} steps in {meta['wall_s']:.0f} s "
               f"({meta['threads']} thread(s)); last {len(last)} episodes: reward {mean('reward'):.4g}, arrival "
               f"{mean('reached'):.2f}")
    click.echo(f"run directory: {path}  (evaluate with: uavma evaluate {path})")


COMMANDS = [train]
