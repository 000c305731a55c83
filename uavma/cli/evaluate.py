"""``uavma evaluate``: run one deterministic episode of a policy and report its metrics."""

from __future__ import annotations

from pathlib import Path

import click

from uavma.cli import UserError
from uavma.cli.common import config_option, load_config, print_metrics, set_option, variant_option

__all__ = ["COMMANDS"]


@click.command()
@click.argument("run_dir", required=False, type=click.Path(path_type=Path))
@click.option("--policy", type=click.Choice(["random"]), default=None,
              help="Evaluate a baseline instead of a trained run.")
@config_option
@set_option
@variant_option
@click.option("--seed", type=int, default=0, show_default=True, help="Seed of the random policy.")
@click.option("--out", type=click.Path(file_okay=False, path_type=Path), default=None,
              help="Also save metrics.json, trajectory.csv and plan.npz here.")
@click.option("--replay", is_flag=True,
              help="Fly RUN_DIR/eval's saved mission again with today's solvers instead of running the policy "
              "(for runs whose policy is not kept, action.layer path or solved); RUN_DIR/eval is rewritten.")
def evaluate(run_dir: Path | None, policy: str | None, config_path: Path | None, overrides: tuple[str, ...],
             variant: str, seed: int, out: Path | None, replay: bool) -> None:
    """Evaluate a trained RUN_DIR (its deterministic policy) or --policy random; print the episode metrics.

    For a run, the results are also saved to RUN_DIR/eval/ (or --out).  With --replay, RUN_DIR/eval's
    mission is re-scored: its velocities (and, under action.layer solved, antennas) flown again and
    the slots' beams (and, under path, antennas) solved anew; a policy's observation under these
    layers does not depend on them, so this is the policy re-evaluated.
    """
    from uavma.env import CovertWPTEnv
    from uavma.env.rollout import run_episode, save_episode

    if (run_dir is None) == (policy is None):
        raise UserError("give either a RUN_DIR or --policy random")
    if policy == "random":
        from uavma.agents.random_agent import RandomPolicy

        config = load_config(config_path, overrides)
        env = CovertWPTEnv(config=config, variant=variant)
        episode = run_episode(env, RandomPolicy(env.action_space, seed=seed), seed=seed)
        extra = {"policy": "random", "variant": variant, "seed": seed}
        if out is not None:
            save_episode(episode, out, extra)
    else:
        if config_path is not None or overrides:
            raise UserError("--config/--set apply to --policy; a run is evaluated on its own resolved config")
        if not (run_dir / "run.json").exists():
            raise UserError(f"{run_dir}: not a training run folder (no run.json)")
        out = out or run_dir / "eval"
        if replay:
            import json

            from uavma.experiments.evaluation import replay_mission
            from uavma.model.config import Config

            if not (run_dir / "eval" / "plan.npz").exists():
                raise UserError(f"{run_dir}: --replay needs a saved evaluation (no eval/plan.npz)")
            meta = json.loads((run_dir / "run.json").read_text())
            try:
                episode = replay_mission(run_dir / "eval", Config.from_file(run_dir / "config.yaml"),
                                         meta.get("variant", "full"), out)
            except ValueError as exc:
                raise UserError(str(exc)) from None
        else:
            from uavma.experiments.evaluation import evaluate_run

            episode = evaluate_run(run_dir, out, {"policy": str(run_dir)})
    print_metrics(episode.summary())
    if out is not None:
        click.echo(f"saved metrics.json, trajectory.csv and plan.npz to {out}")


COMMANDS = [evaluate]
